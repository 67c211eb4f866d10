# ShieldGuidance: what the guidance system shows, the shield against the designed tunnel axis
# (DTA), published on /tbm/guidance at each reading. All fields SI; header.stamp is the time
# the reading was taken (simulation time), header.frame_id "tunnel".
# Deviations are measured at the point's own station: horizontal in plan, perpendicular to
# the alignment, positive to the RIGHT looking in the drive direction; vertical against the
# profile's elevation, positive UP (docs/STEERING.md). Angles REP-103 (pitch positive nose
# down, yaw positive nose left) in the attitude reference of /tbm/attitude.

std_msgs/Header header

float64 station               # m, chainage of the cutterhead centre's projection on the DTA
float64 dev_h_head            # m, horizontal deviation of the cutterhead centre
float64 dev_v_head            # m, vertical deviation of the cutterhead centre
float64 dev_h_tail            # m, horizontal deviation of the shield tail centre
float64 dev_v_tail            # m, vertical deviation of the shield tail centre
float64 trend_h               # rad, (dev_h_head - dev_h_tail) / shield length (1e-3 = 1 mm/m)
float64 trend_v               # rad, (dev_v_head - dev_v_tail) / shield length
float64 design_pitch          # rad, mean of the DTA's pitch at the tail's and head's stations
float64 design_yaw            # rad, mean of the DTA's yaw at the tail's and head's stations
uint8 level                   # tolerance of the worst deviation: 0 ok, 1 warning, 2 alarm
