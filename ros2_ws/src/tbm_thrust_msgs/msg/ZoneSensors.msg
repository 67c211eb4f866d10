# ZoneSensors: what the machine measures of one thrust zone, published on
# /tbm/zone_<i>/sensors by the plant (its sensor models: noise, resolution, delay, sample
# rate). The zone controllers read this, never ZoneState (the truth, for analysis).
# header.stamp is simulation time.

std_msgs/Header header

uint8 zone_id                 # zone number looking in the tunnelling direction: 0 top, 1 right, 2 bottom, 3 left
float64 pressure              # Pa, gauge: the chamber pressure transducer's reading
float64 stroke                # m: the stroke transducer's reading (cylinder extension)
