"""ROS 2 Jazzy nodes of tbm_thrust_sim: plant, scenario, recorder, replay (thin rclpy adapters
over the core; docs/ROS.md). Only the node modules import rclpy; ``common`` imports without it.
"""
