"""``ros2 run tbm_thrust_sim container NODE...``: several of the suite's nodes in one process.

NODE: ``plant``, ``scenario``, ``recorder``, ``attitude_controller``, ``zone_controller_<i>``
— the same nodes, names, parameters and topics as their own executables, hosted by one
process and one :class:`tbm_thrust_control.nodes.executor.LoopExecutor`, as a C++ user would
load components into one container. Messages between them do not leave the process (Cyclone
DDS delivers to local readers directly) and no process switch separates the steps of a
lockstep: the fastest way to run the whole machine over ROS on a machine with few cores
(docs/ROS.md, "Lockstep speed"; ``machine.launch.py composed:=all``).

Parameters: a ``--params-file`` with a section per node (``/tbm/plant: ros__parameters:
...``; the launch file writes one). With the plant's ``exit_when_done`` the process ends when
the scenario is done, after 0.5 s more for the last messages to reach the recorder (whose bag
is closed as the nodes are destroyed).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException

from tbm_thrust_control.nodes.attitude_controller_node import AttitudeControllerNode
from tbm_thrust_control.nodes.executor import LoopExecutor
from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.recorder_node import RecorderNode
from tbm_thrust_sim.nodes.scenario_node import ScenarioNode

FIXED = {'plant': PlantNode, 'scenario': ScenarioNode, 'recorder': RecorderNode,
         'attitude_controller': AttitudeControllerNode}
USAGE = ('usage: container NODE...; NODE one of plant, scenario, recorder, '
         'attitude_controller, zone_controller_0 .. zone_controller_3')


def make_nodes(names: Sequence[str]) -> list[Any]:
    """The nodes named (InputError for an unknown or repeated name, or none)."""
    if not names or len(set(names)) != len(names):
        raise InputError(USAGE)
    nodes: list[Any] = []
    for name in names:
        if name in FIXED:
            nodes.append(FIXED[name]())
        elif name.startswith('zone_controller_') and name[-1] in '0123' and len(name) == 17:
            nodes.append(ZoneControllerNode(int(name[-1])))
        else:
            raise InputError(f'unknown node {name!r}; {USAGE}')
    return nodes


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    argv = c.non_ros_args(args)
    nodes = c.create_node(lambda: make_nodes(argv), 'container')
    plant = next((n for n in nodes if isinstance(n, PlantNode)), None)
    executor = LoopExecutor(context=nodes[0].context)
    for node in nodes:
        executor.add_node(node)
    try:
        done = plant is not None and plant.exit_when_done
        while rclpy.ok() and not (done and plant.finished):  # type: ignore[union-attr]
            executor.spin_once(0.1 if done else None)
        drain = time.monotonic() + 0.5
        while rclpy.ok() and time.monotonic() < drain:
            executor.spin_once(0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=0.0)
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
