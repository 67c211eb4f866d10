"""The launch files' node plan (tbm_thrust_sim.nodes.launch_plan; the launch files themselves are
loaded in tests/ros/test_ros_launch.py)."""

from __future__ import annotations

import pytest

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.nodes.launch_plan import plan


def test_machine_plan_starts_every_node_with_the_arguments() -> None:
    nodes = plan(True, 'combined', 'asmc', 'pid', 'lockstep', 'runs/x', 60.0)
    by_name = {n.name: n for n in nodes}
    assert set(by_name) == {'plant', 'scenario', 'attitude_controller', 'recorder',
                            *(f'zone_controller_{i}' for i in range(4))}
    assert by_name['plant'].parameters == {'mode': 'lockstep', 'scenario': 'combined',
                                           'zones': [0, 1, 2, 3], 'duration': 60.0,
                                           'exit_when_done': True}
    for i in range(4):
        zc = by_name[f'zone_controller_{i}']
        assert zc.arguments == (str(i),)
        assert zc.parameters == {'mode': 'lockstep', 'controller': 'asmc',
                                 'scenario': 'combined'}
    assert by_name['attitude_controller'].parameters['controller'] == 'pid'
    assert by_name['recorder'].parameters == {'output': 'runs/x', 'sample_rate': 20.0}


def test_zone_plan_without_recorder() -> None:
    nodes = plan(False, 'load-step', 'pid-paper', mode='realtime', zone=2)
    assert [n.name for n in nodes] == ['plant', 'scenario', 'zone_controller_2']
    assert nodes[0].parameters['zones'] == [2]
    assert nodes[2].parameters == {'mode': 'realtime', 'controller': 'pid-paper'}


@pytest.mark.parametrize(('machine', 'kwargs', 'words'), [
    (True, {'scenario': 'speed-regulation'}, 'runs a shield scenario'),
    (False, {'scenario': 'combined'}, 'use machine.launch.py'),
    (False, {'scenario': 'load-step', 'controller': 'lqr'}, "controller:='lqr'"),
    (True, {'scenario': 'combined', 'attitude_controller': 'asmc'}, 'attitude_controller'),
    (False, {'scenario': 'load-step', 'mode': 'fast'}, "mode:='fast'"),
    (False, {'scenario': 'load-step', 'zone': 4}, 'zone:=4'),
])
def test_bad_arguments_are_one_line_errors(machine: bool, kwargs: dict, words: str) -> None:
    with pytest.raises(InputError, match=words) as exc:
        plan(machine, **kwargs)
    assert '\n' not in str(exc.value)


def test_composed_machine_plan_hosts_the_controllers_in_one_process() -> None:
    nodes = plan(True, 'combined', 'asmc', 'pid', 'lockstep', '', 0.0, composed=True)
    assert [n.executable for n in nodes] == ['plant', 'scenario', 'machine_controllers']
    hosted = nodes[-1].node_parameters
    separate = {n.name: n.parameters for n in plan(True, 'combined', 'asmc', 'pid')}
    assert hosted == {k: v for k, v in separate.items()
                      if k.startswith(('zone_controller_', 'attitude_controller'))}
    assert len(hosted) == 5
    # the zone loop has one controller: nothing to compose
    assert [n.executable for n in plan(False, 'load-step', composed=True)] == [
        'plant', 'scenario', 'zone_controller']


def test_machine_plan_all_in_one_container() -> None:
    nodes = plan(True, 'combined', 'asmc', 'pid', record='runs/x', composed='all')
    assert [n.executable for n in nodes] == ['container']
    separate = plan(True, 'combined', 'asmc', 'pid', record='runs/x')
    assert nodes[0].arguments == tuple(n.name for n in separate)
    assert nodes[0].node_parameters == {n.name: n.parameters for n in separate}
    with pytest.raises(InputError, match="composed:='some'; allowed: true, false, all"):
        plan(True, 'combined', composed='some')


def test_zone_plan_all_in_one_container() -> None:
    nodes = plan(False, 'load-step', 'asmc', record='runs/z', zone=1, composed='all')
    assert [n.executable for n in nodes] == ['container']
    assert nodes[0].arguments == ('plant', 'scenario', 'zone_controller_1', 'recorder')
    assert nodes[0].node_parameters['zone_controller_1'] == {'mode': 'lockstep',
                                                             'controller': 'asmc'}
