"""ROS 2 Jazzy nodes of tbm_thrust_sim: plant, scenario, recorder, replay, the container that
hosts them in one process, and the launch files' node plan (thin rclpy adapters over the core;
docs/ROS.md). Only the node modules import rclpy; ``common``, ``timing`` and ``launch_plan``
import without it.

Imports: :mod:`tbm_thrust_sim.running`, :mod:`tbm_thrust_sim.scenarios`,
:mod:`tbm_thrust_sim.plant`, :mod:`tbm_thrust_sim.bags` and the controller package (its nodes
too); never the analysis, reports, sweeps or the API.
"""
