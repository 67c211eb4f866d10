"""What ``ros2 launch tbm_thrust_sim zone.launch.py`` / ``machine.launch.py`` start: the
nodes, their arguments and parameters, as plain data (testable without ROS; the launch files
in ``launch/`` turn each :class:`NodeSpec` into a ``launch_ros.actions.Node``).

Zone loop: plant (``zones:=[Z]``), scenario, zone_controller Z, and the recorder if
``record`` is given. Whole machine (shield scenarios): plant, scenario, four zone
controllers, the attitude controller, the recorder. The recorder's ``sample_rate`` is the
embedded runner's ``run.publish_rate`` default (100 Hz zone, 20 Hz shield), so its bag holds
the messages ``tbm-sim run`` writes; the launch ends when the plant ends (its scenario done).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from tbm_thrust_control.nodes.common import MODES
from tbm_thrust_control.profiles import MACHINE_PROFILES
from tbm_thrust_control.registry import ATTITUDE_CONTROLLERS, ZONE_CONTROLLERS
from tbm_thrust_control.spec import InputError

ARGUMENTS: dict[str, tuple[str, str]] = {
    'scenario': ('', 'scenario (zone: speed-regulation ...; machine: a shield scenario)'),
    'controller': ('pid', 'zone controller: ' + ', '.join(sorted(ZONE_CONTROLLERS))),
    'attitude_controller': ('smc', 'attitude controller (machine): '
                            + ', '.join(sorted(ATTITUDE_CONTROLLERS))),
    'mode': ('lockstep', 'lockstep or realtime'),
    'record': ('', "bag directory for the recorder ('' = no recorder)"),
    'namespace': ('/tbm', 'namespace of every node (a second machine: /tbm2)'),
    'duration': ('0.0', 'simulated time, s (0 = the scenario\'s)'),
    'zone': ('0', 'zone loop: the zone id 0..3'),
    'composed': ('true', 'all = every node in one process (container); machine: true = the '
                 'attitude and zone controllers in one process (machine_controllers); '
                 'false = one process per node'),
}
"""Launch argument -> (default, description)."""


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node: ``ros2 run PACKAGE EXECUTABLE ARGUMENTS --ros-args -p ...``."""

    package: str
    executable: str
    name: str
    arguments: tuple[str, ...] = ()
    parameters: dict[str, Any] = dataclasses.field(default_factory=dict)
    node_parameters: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    """A process hosting several nodes (``machine_controllers``): node name -> its
    parameters (the launch file writes them as a parameters file, a section per node)."""


def plan(machine: bool, scenario: str, controller: str = 'pid',
         attitude_controller: str = 'smc', mode: str = 'lockstep', record: str = '',
         duration: float = 0.0, zone: int = 0, composed: bool | str = False
         ) -> list[NodeSpec]:
    """The nodes of the zone loop (``machine`` False) or the whole machine; InputError with a
    one-line reason for an argument the nodes would refuse. ``composed``: 'all' = every node in
    one ``container`` process; True or 'true' (machine) = the zone and attitude controllers as
    one ``machine_controllers`` process; False or 'false' = a process per node."""
    modes: dict[str, bool | str] = {'true': True, 'false': False, 'all': 'all'}
    if str(composed).lower() not in modes:
        raise InputError(f'composed:={composed!r}; allowed: true, false, all')
    composed = modes[str(composed).lower()]
    shield = scenario in MACHINE_PROFILES
    if machine and not shield:
        raise InputError(f'scenario:={scenario!r}: machine.launch.py runs a shield scenario: '
                         + ', '.join(sorted(MACHINE_PROFILES)))
    if not machine and shield:
        raise InputError(f'scenario:={scenario!r} is a shield scenario: use machine.launch.py')
    if controller not in ZONE_CONTROLLERS:
        raise InputError(f'controller:={controller!r}; allowed: '
                         + ', '.join(sorted(ZONE_CONTROLLERS)))
    if machine and attitude_controller not in ATTITUDE_CONTROLLERS:
        raise InputError(f'attitude_controller:={attitude_controller!r}; allowed: '
                         + ', '.join(sorted(ATTITUDE_CONTROLLERS)))
    if mode not in MODES:
        raise InputError(f'mode:={mode!r}; allowed: ' + ', '.join(MODES))
    if not machine and zone not in range(4):
        raise InputError(f'zone:={zone}; allowed: 0, 1, 2, 3')
    zones = [0, 1, 2, 3] if machine else [zone]
    loop = {'mode': mode}
    nodes = [NodeSpec('tbm_thrust_sim', 'plant', 'plant',
                      parameters={**loop, 'scenario': scenario, 'zones': zones,
                                  'duration': float(duration), 'exit_when_done': True}),
             NodeSpec('tbm_thrust_sim', 'scenario', 'scenario',
                      parameters={'scenario': scenario, 'zones': zones})]
    for i in zones:
        params: dict[str, Any] = {**loop, 'controller': controller}
        if machine:
            params['scenario'] = scenario
        nodes.append(NodeSpec('tbm_thrust_control', 'zone_controller', f'zone_controller_{i}',
                              (str(i),), params))
    if machine:
        nodes.append(NodeSpec('tbm_thrust_control', 'attitude_controller',
                              'attitude_controller',
                              parameters={**loop, 'scenario': scenario,
                                          'controller': attitude_controller}))
    if record:
        nodes.append(NodeSpec('tbm_thrust_sim', 'recorder', 'recorder',
                              parameters={'output': record,
                                          'sample_rate': 20.0 if machine else 100.0}))
    if composed == 'all':
        nodes = [NodeSpec('tbm_thrust_sim', 'container', 'container',
                          tuple(n.name for n in nodes),
                          node_parameters={n.name: n.parameters for n in nodes})]
    elif machine and composed:
        controllers = [n for n in nodes if n.package == 'tbm_thrust_control']
        nodes = [n for n in nodes if n.package != 'tbm_thrust_control']
        nodes.append(NodeSpec('tbm_thrust_control', 'machine_controllers',
                              'machine_controllers',
                              node_parameters={n.name: n.parameters for n in controllers}))
    return nodes
