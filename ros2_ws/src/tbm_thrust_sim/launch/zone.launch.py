"""``ros2 launch tbm_thrust_sim zone.launch.py scenario:=... controller:=... record:=runs/x``:
the closed loop of one zone (plant, scenario, zone controller),
and the recorder when ``record`` is given (docs/ROS.md)."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from common_launch import description


def generate_launch_description():
    return description(machine=False)
