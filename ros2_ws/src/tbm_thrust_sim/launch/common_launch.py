"""Shared by zone.launch.py and machine.launch.py: arguments, nodes, end of the launch."""

from __future__ import annotations

import json
import tempfile
from typing import Any

import yaml
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription
from tbm_thrust_sim.nodes.launch_plan import ARGUMENTS, plan


def nodes(context: LaunchContext, machine: bool) -> list[Any]:
    """The Node actions of the evaluated arguments, and a shutdown once the plant ends (the
    recorder then closes its bag)."""
    arg = {k: LaunchConfiguration(k).perform(context) for k in ARGUMENTS}
    scenario = arg['scenario'] or ('combined' if machine else 'speed-regulation')
    specs = plan(machine, scenario, arg['controller'], arg['attitude_controller'],
                 arg['mode'], arg['record'], float(arg['duration']), int(arg['zone']),
                 arg['composed'])
    actions: list[Any] = []
    for s in specs:
        if s.node_parameters:  # several nodes in one process: a section per node, no rename
            node = Node(package=s.package, executable=s.executable,
                        namespace=arg['namespace'], arguments=list(s.arguments),
                        parameters=[params_file(arg['namespace'], s.node_parameters)],
                        output='screen')
        else:
            node = Node(package=s.package, executable=s.executable, name=s.name,
                        namespace=arg['namespace'], arguments=list(s.arguments),
                        parameters=[s.parameters], output='screen')
        actions.append(node)
        if s.executable in ('plant', 'container'):  # the container ends with the plant
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(
                    reason='the plant ended'))])))
    return actions


def params_file(namespace: str, node_parameters: dict[str, dict[str, Any]]) -> str:
    """A ROS parameters file with a section per node (``<namespace>/<node>``), written to a
    temporary file (as launch_ros does for the parameter dicts); its path."""
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    sections = {f'{ns}/{name}': {'ros__parameters': params}
                for name, params in node_parameters.items()}
    sections = json.loads(json.dumps(sections))  # no shared objects: rcl refuses YAML aliases
    with tempfile.NamedTemporaryFile('w', prefix='tbm_params_', suffix='.yaml',
                                     delete=False) as f:
        yaml.safe_dump(sections, f)
    return f.name


def description(machine: bool) -> LaunchDescription:
    """Declared arguments, then the nodes."""
    return LaunchDescription(
        [DeclareLaunchArgument(k, default_value=d, description=doc)
         for k, (d, doc) in ARGUMENTS.items()]
        + [OpaqueFunction(function=nodes, args=[machine])])
