"""A controller swap by parameter while the lockstep runs equals the embedded runner with the
same swap schedule (``--swap T=CONTROLLER``, ``T=attitude:CONTROLLER``): every command,
controller state and zone set point, bit for bit."""

from __future__ import annotations

import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rclpy.parameter import Parameter
from rosutil import params, stamp
from tbm_thrust_msgs.msg import ControllerState, ZoneCommand, ZoneSetpoint

from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion
from tbm_thrust_control.nodes.attitude_controller_node import AttitudeControllerNode
from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.swap import SwitchingAttitudeController, SwitchingController
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.scenario_node import ScenarioNode
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.sensors import PRESETS
from tbm_thrust_sim.running.runsetup import fusion_params
from tbm_thrust_sim.running.shield_runner import (
    allocation_params,
    shield_controllers,
    simulate_shield,
)
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate
from tbm_thrust_sim.scenarios import catalog as scenarios

H_NS = 1_000_000


def test_lockstep_swap_equals_the_embedded_swap() -> None:
    swaps = [(150, 'asmc'), (300, 'pid-paper')]  # steps: t = 0.15 s, 0.3 s
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/zone_0/controller_state': ControllerState,
                                         '/tbm/zone_0/command': ZoneCommand})
        zc = ros.add(ZoneControllerNode(0, context=ros.context,
                                        parameter_overrides=params(controller='pid')))
        ros.add(ScenarioNode(context=ros.context))
        plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            zones=[0], duration=0.4, startup_delay=0.2, timeout=30.0)))
        for n, name in swaps:  # asked for once step n - 1 is answered: takes over at n
            ros.spin_until(lambda n=n: zc.inputs.done is not None
                           and zc.inputs.done >= (n - 1) * H_NS, timeout=60.0,
                           what=f'step {n - 1}')
            assert zc.inputs.done == (n - 1) * H_NS
            result = zc.set_parameters([Parameter('controller', value=name)])
            assert result[0].successful, result[0].reason
        ros.spin_until(lambda: plant.finished, timeout=120.0, what='the end of the run')
        ros.spin_until(lambda: seen.count('/tbm/zone_0/controller_state') >= 400
                       and seen.count('/tbm/zone_0/command') >= 400,
                       what='the last commands and controller states')
        assert plant.timeouts == 0

    run = RunParams(control_period=1e-3, publish_rate=1000.0, duration=0.4)
    ctrl = SwitchingController(build_controller('pid', {}, ZoneParams(), run), [
        (n, lambda name=name: build_controller(name, {}, ZoneParams(), run))
        for n, name in swaps], 1e-3)
    expected: dict[tuple[str, int], dict] = {}
    simulate(scenarios.get('speed-regulation'), ctrl, ZoneParams(), run,
             lambda topic, _type, msg, t: expected.__setitem__((topic, t), msg))
    states = seen.messages['/tbm/zone_0/controller_state']
    assert [m.controller for m in states[148:152]] == ['pid', 'pid', 'asmc', 'asmc']
    for topic in ('/tbm/zone_0/controller_state', '/tbm/zone_0/command'):
        msgs = seen.messages[topic]
        assert len(msgs) == 400
        for msg in msgs:
            e = expected[(topic, stamp(msg))]
            if topic.endswith('command'):
                assert (msg.pfcv_input, msg.pprv_input) == (e['pfcv_input'], e['pprv_input'])
            else:
                assert msg.controller == e['controller']
                assert list(msg.estimates) == e['estimates']
                assert list(msg.sliding_surface) == e['sliding_surface']


def test_lockstep_attitude_swap_equals_the_embedded_swap() -> None:
    """``ros2 param set /tbm/attitude_controller controller pid`` (then ``smc``) while the
    machine runs equals ``tbm-sim run attitude-rectification-zones --swap T=attitude:pid``:
    every attitude controller state (moments included) and every zone set point of the
    allocation, bit for bit."""
    scenario = 'attitude-rectification-zones'
    swaps = [(150, 'pid'), (300, 'smc')]
    topics = {'/tbm/attitude/controller_state': ControllerState,
              **{f'/tbm/zone_{i}/setpoint': ZoneSetpoint for i in range(4)}}
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, topics)
        for i in range(4):
            ros.add(ZoneControllerNode(i, context=ros.context,
                                       parameter_overrides=params(scenario=scenario)))
        ac = ros.add(AttitudeControllerNode(context=ros.context, parameter_overrides=params(
            scenario=scenario, controller='smc')))
        ros.add(ScenarioNode(context=ros.context, parameter_overrides=params(
            scenario=scenario)))
        plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            scenario=scenario, duration=0.4, startup_delay=0.2, timeout=30.0)))
        for n, name in swaps:  # asked for once step n - 1 is answered: takes over at n
            ros.spin_until(lambda n=n: ac.inputs.done is not None
                           and ac.inputs.done >= (n - 1) * H_NS, timeout=60.0,
                           what=f'step {n - 1}')
            assert ac.inputs.done == (n - 1) * H_NS
            result = ac.set_parameters([Parameter('controller', value=name)])
            assert result[0].successful, result[0].reason
        bad = ac.set_parameters([Parameter('controller', value='asmc')])
        assert not bad[0].successful
        assert 'allowed' in bad[0].reason
        ros.spin_until(lambda: plant.finished, timeout=120.0, what='the end of the run')
        ros.spin_until(lambda: all(seen.count(t) >= 400 for t in topics),
                       what='the last controller states and set points')
        assert plant.timeouts == 0

    sc = scenarios.get_any(scenario)
    run = RunParams(control_period=1e-3, publish_rate=1000.0, duration=0.4)
    plant_p, attitude = ZoneParams(), AttitudeParams()
    zcs, att = shield_controllers(sc, 'pid', 'smc', plant_p, attitude, run)
    att = SwitchingAttitudeController(att, [
        (n, lambda name=name: shield_controllers(sc, 'pid', name, plant_p, attitude, run)[1])
        for n, name in swaps], 1e-3)
    expected: dict[tuple[str, int], dict] = {}
    fusion = AttitudeFusion(fusion_params(dict(PRESETS['ideal'].fusion), plant_p), 1e-3,
                            attitude.r_z)  # the node's, as the embedded runner builds it
    simulate_shield(sc, zcs, att, plant_p, attitude, allocation_params({}, attitude, plant_p),
                    run, lambda topic, _type, msg, t: expected.__setitem__((topic, t), msg),
                    fusion=fusion)
    states = seen.messages['/tbm/attitude/controller_state']
    assert [m.controller for m in states[148:152]] == ['smc', 'smc', 'pid', 'pid']
    assert [m.controller for m in states[298:302]] == ['pid', 'pid', 'smc', 'smc']
    for topic in topics:
        msgs = seen.messages[topic]
        assert len(msgs) == 400
        for msg in msgs:
            e = expected[(topic, stamp(msg))]
            if topic.endswith('setpoint'):
                assert (msg.speed, msg.pressure) == (e['speed'], e['pressure'])
            else:
                assert msg.controller == e['controller']
                assert list(msg.estimates) == e['estimates']
                assert list(msg.sliding_surface) == e['sliding_surface']
