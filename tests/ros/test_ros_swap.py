"""A controller swap by parameter while the lockstep runs equals the embedded runner with the
same swap schedule (``--swap T=CONTROLLER``): every command and controller state, bit for bit."""

from __future__ import annotations

import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rclpy.parameter import Parameter
from rosutil import params, stamp
from tbm_thrust_msgs.msg import ControllerState, ZoneCommand

from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.swap import SwitchingController
from tbm_thrust_sim import scenarios
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.scenario_node import ScenarioNode
from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.runner import RunParams, build_controller, simulate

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
