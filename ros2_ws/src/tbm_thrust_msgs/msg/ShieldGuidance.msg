# What the guidance system shows: the shield against the designed tunnel axis (DTA).
# Deviations are measured perpendicular to the DTA at the point's own station: horizontal in
# plan, positive to the RIGHT looking in the drive direction; vertical against the profile
# elevation, positive UP (docs/STEERING.md). Angles REP-103 (pitch positive nose down, yaw
# positive nose left), in the attitude reference of /tbm/attitude.
std_msgs/Header header

# Station (chainage) of the cutterhead centre's projection on the DTA, m.
float64 station

# Deviations of the cutterhead centre (head) and the shield tail centre (tail), m.
float64 dev_h_head
float64 dev_v_head
float64 dev_h_tail
float64 dev_v_tail

# Trend: (head deviation - tail deviation) / shield length, rad (m/m; 1e-3 = 1 mm/m).
float64 trend_h
float64 trend_v

# Design attitude: mean of the DTA's directions at the tail's and the head's stations, rad.
float64 design_pitch
float64 design_yaw

# Tolerance level of the worst deviation: 0 ok, 1 warning, 2 alarm.
uint8 level
