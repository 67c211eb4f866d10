# ZoneSetpoint: set points for one thrust zone, published on /tbm/zone_<i>/setpoint by the
# scenario or by the attitude controller (through the allocation). All fields SI;
# header.stamp is simulation time.

std_msgs/Header header

uint8 zone_id                 # zone number looking in the tunnelling direction: 0 top, 1 right, 2 bottom, 3 left
float64 speed                 # m/s, cylinder extension speed set point
float64 pressure              # Pa, chamber (and PPRV) pressure set point
