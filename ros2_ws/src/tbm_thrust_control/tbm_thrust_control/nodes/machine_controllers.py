"""``ros2 run tbm_thrust_control machine_controllers [--zones 0,1,2,3] [--no-attitude]``: the
machine's controllers in one process.

The same nodes as ``zone_controller I`` (named ``zone_controller_<i>``) and
``attitude_controller``, with the same parameters and topics, hosted by one process and one
:class:`tbm_thrust_control.nodes.executor.LoopExecutor` — as a C++ user would compose them
into one container. Why: a lockstep step of the whole machine passes plant -> scenario ->
attitude controller -> four zone controllers -> plant; in one process the attitude
controller's four zone set points reach the zone controllers without leaving it (Cyclone DDS
delivers to local readers directly), and five processes less wake up per step on a machine
with few cores (docs/ROS.md, "Lockstep speed"). ``machine.launch.py`` starts it (launch
argument ``composed``, default true).

Parameters: per node, as for the separate executables — a ``--params-file`` with a section per
node (``/tbm/zone_controller_0: ros__parameters: ...``; the launch file writes one); ``-p``
applies to every node of the process.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException

from tbm_thrust_control.nodes import common as c
from tbm_thrust_control.nodes.attitude_controller_node import AttitudeControllerNode
from tbm_thrust_control.nodes.executor import spin
from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.spec import InputError

USAGE = 'usage: machine_controllers [--zones 0,1,2,3] [--no-attitude]'


def parse(argv: Sequence[str]) -> tuple[list[int], bool]:
    """(zone ids, with the attitude controller) of the command line; InputError if bad."""
    zones, attitude = [0, 1, 2, 3], True
    args = list(argv)
    while args:
        a = args.pop(0)
        if a == '--no-attitude':
            attitude = False
        elif a == '--zones' and args:
            try:
                zones = c.zone_list([int(z) for z in args.pop(0).split(',') if z != ''],
                                    '--zones')
            except ValueError:
                raise InputError(f'--zones: a comma-separated list of 0..3; {USAGE}') from None
        else:
            raise InputError(f'unexpected argument {a!r}; {USAGE}')
    return zones, attitude


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    argv = c.non_ros_args(args)

    def make() -> list[Any]:
        zones, attitude = parse(argv)
        nodes: list[Any] = [ZoneControllerNode(i) for i in zones]
        if attitude:
            nodes.append(AttitudeControllerNode())
        return nodes

    nodes = c.create_node(make, 'machine_controllers')
    try:
        spin(*nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
