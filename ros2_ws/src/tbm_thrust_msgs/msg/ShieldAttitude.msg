# ShieldAttitude: attitude of the TBM shield, published on /tbm/attitude by the plant.
# All fields SI; header.stamp is simulation time.

std_msgs/Header header

float64 pitch                 # rad, rotation in the vertical plane
float64 yaw                   # rad, rotation in the horizontal plane
float64 pitch_rate            # rad/s, time derivative of pitch
float64 yaw_rate              # rad/s, time derivative of yaw
