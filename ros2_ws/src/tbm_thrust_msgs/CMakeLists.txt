cmake_minimum_required(VERSION 3.8)
project(tbm_thrust_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The .msg files are the interface contract (docs: docs/INTERFACE.md). tbm_thrust_sim's
# msgdefs.py reads the same files to write MCAP schemas, so keep this list and msg/ in step.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ZoneState.msg"
  "msg/ZoneSetpoint.msg"
  "msg/ZoneCommand.msg"
  "msg/ZoneSensors.msg"
  "msg/ShieldAttitude.msg"
  "msg/AttitudeSetpoint.msg"
  "msg/ControllerState.msg"
  "msg/ShieldGuidance.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)

ament_package()
