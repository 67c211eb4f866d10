# ZoneCommand: valve commands for one thrust zone, published on /tbm/zone_<i>/command by the
# zone controller. header.stamp is simulation time.

std_msgs/Header header

uint8 zone_id                 # zone number looking in the tunnelling direction: 0 top, 1 right, 2 bottom, 3 left
float64 pfcv_input            # dimensionless, in [0, 1]: PFCV command as a fraction of the valve's rated flow
float64 pprv_input            # dimensionless, in [0, 1]: PPRV command as a fraction of the valve's rated pressure setting
