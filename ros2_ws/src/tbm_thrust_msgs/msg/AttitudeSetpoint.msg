# AttitudeSetpoint: desired shield attitude, published on /tbm/attitude/setpoint by the scenario.
# All fields SI; header.stamp is simulation time.

std_msgs/Header header

float64 pitch                 # rad, pitch set point
float64 yaw                   # rad, yaw set point
