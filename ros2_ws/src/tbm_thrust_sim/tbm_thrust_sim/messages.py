"""Re-export: the topic names and message dicts live in :mod:`tbm_thrust_control.messages`
(shared by the embedded runner and the ROS nodes; the controller package must not depend on
the simulator, so the definitions are there and this module keeps the old import path)."""

from tbm_thrust_control.messages import *  # noqa: F403
