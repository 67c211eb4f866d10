"""ROS 2 Jazzy nodes of tbm_thrust_control: zone controller, attitude controller (thin rclpy
adapters over the controller registry; docs/ROS.md)."""
