"""Re-export: the glue shared by the ROS 2 nodes lives in
:mod:`tbm_thrust_control.nodes.common` (the controller nodes must not depend on the
simulator); the simulator's nodes and the tests keep importing it from here."""

from tbm_thrust_control.nodes.common import *  # noqa: F403
