# ShieldAttitude: attitude of the TBM shield: the truth on /tbm/attitude (plant), the guidance
# system's reading on /tbm/attitude/measured (plant), the inclinometer's on
# /tbm/attitude/inclinometer (plant; pitch only, yaw NaN), the attitude controller's fused
# estimate on /tbm/attitude/estimate. All fields SI; header.stamp is simulation time.

std_msgs/Header header

float64 pitch                 # rad, rotation in the vertical plane
float64 yaw                   # rad, rotation in the horizontal plane
float64 pitch_rate            # rad/s, time derivative of pitch
float64 yaw_rate              # rad/s, time derivative of yaw
float64 age                   # s, how old the reading is: taken at header.stamp - age (a
                              # sensor's fresh reading has its delay, a held one grows older
                              # each step; 0 for the truth and the estimate)
