"""rclpy integration: the node suite under faults and misuse (docs/ROS.md, "Faults and
misuse"): commands the lockstep must not apply, two publishers in one role, two machines.
Nodes run in-process in one SingleThreadedExecutor (tests/ros/rosutil.py)."""

from __future__ import annotations

import math

import pytest
import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rosutil import params, stamp

# isort: split
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header
from tbm_thrust_msgs.msg import ZoneCommand, ZoneSensors, ZoneState

from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.scenario_node import ScenarioNode

MM_S = 1e-3
H_NS = 1_000_000


def header(stamp_ns: int) -> Header:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return Header(stamp=Time(sec=sec, nanosec=nanosec))


def command(stamp_ns: int, zone_id: int, u1: float, u2: float) -> ZoneCommand:
    return ZoneCommand(header=header(stamp_ns), zone_id=zone_id, pfcv_input=u1,
                       pprv_input=u2)


def test_lockstep_applies_only_the_answer_to_the_current_step() -> None:
    """Cases 1 and 2: a future stamp, a wrong zone id, a NaN and an out-of-range command
    from the one publisher of zone 0's commands: none takes over; each is counted once (not
    once per held step), logged and on /diagnostics; the NaN answers its step (no timeout)
    with the last valid command held; the out-of-range one is clamped and counted."""
    with rosutil.ros_session() as ros:
        fake = ros.node('fake_controller')
        diag = rosutil.Collector(fake, {'/diagnostics': DiagnosticArray})
        pub = fake.create_publisher(ZoneCommand, '/tbm/zone_0/command', 10)
        fake.create_subscription(Clock, '/tbm/clock', lambda msg: None, 10)  # for ready()
        plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            zones=[0], startup_delay=0.1, timeout=5.0, duration=0.2)))
        s1, s2, s3, s4 = 50 * H_NS, 60 * H_NS, 70 * H_NS, 80 * H_NS
        states: dict[int, ZoneState] = {}
        held: dict[str, tuple[float, float]] = {}

        def reply(msg: ZoneState) -> None:
            s = stamp(msg)
            states[s] = msg
            if s == s1:
                held['before'] = (plant.u1[0], plant.u2[0])
                pub.publish(command(100_000 * 1_000_000_000, 0, 0.0, 0.0))  # the hijack
                pub.publish(command(s, 3, 0.0, 0.0))                        # zone 3 on zone 0
                pub.publish(command(s, 0, math.nan, 0.3))                   # answers s1
            elif s == s1 + H_NS:
                held['after nan'] = (plant.u1[0], plant.u2[0])
                pub.publish(command(s, 0, 0.5, 0.3))
            elif s == s2:
                pub.publish(command(s, 0, 5.0, -3.0))
            elif s == s2 + H_NS:
                held['after clamp'] = (plant.u1[0], plant.u2[0])
                pub.publish(command(s, 0, 0.5, 0.3))
            elif s == s3:
                pub.publish(command(s, 0, 0.5, 0.3))
                pub.publish(command(s, 0, 0.5, 0.3))   # the same answer twice: harmless
            elif s == s4:
                pub.publish(command(s - 5 * H_NS, 0, 0.5, 0.3))  # a stale one
                pub.publish(command(s, 0, 0.5, 0.3))
            else:
                pub.publish(command(s, 0, 0.5, 0.3))
        fake.create_subscription(ZoneState, '/tbm/zone_0/state', reply, 10)
        fake.create_subscription(ZoneSensors, '/tbm/zone_0/sensors', lambda msg: None,
                                 10)  # what a controller reads (the plant waits for it)
        ros.spin_until(lambda: plant.finished, timeout=60.0, what='200 lockstep steps')
        ros.spin_until(lambda: any(st.name == 'tbm/zone_0/command' and len(st.values) == 5
                                   for d in diag.messages['/diagnostics'] for st in d.status),
                       timeout=10.0, what='every command fault on /diagnostics')
        gate = plant.gates[0]
        assert gate.counts == {'future-stamp': 1, 'wrong-zone': 1, 'non-finite': 1,
                               'clamped': 1, 'stale-stamp': 1}
        assert plant.timeouts == 0  # the NaN answered its step
        assert held['before'] == (0.5, 0.3)
        assert held['after nan'] == (0.5, 0.3)  # the last valid command held
        assert held['after clamp'] == (1.0, 0.0)
        assert states[s1].rejected_commands == 0
        assert states[s1 + H_NS].rejected_commands == 3  # future, wrong zone, NaN: once each
        assert states[s2 + H_NS].rejected_commands == 3  # clamped is applied, not rejected
        assert states[s4 + H_NS].rejected_commands == 4
        assert states[199 * H_NS].rejected_commands == 4  # not once per held step
        last = [st for d in diag.messages['/diagnostics'] for st in d.status
                if st.name == 'tbm/zone_0/command'][-1]
        assert last.level == bytes([1])  # WARN
        assert {kv.key: kv.value for kv in last.values} == {
            'clamped': '1', 'future-stamp': '1', 'non-finite': '1', 'stale-stamp': '1',
            'wrong-zone': '1'}


def zone_loop(ros: rosutil.RosSession, duration: float, **plant: object) -> PlantNode:
    ros.add(ZoneControllerNode(0, context=ros.context))
    ros.add(ScenarioNode(context=ros.context))
    return ros.add(PlantNode(context=ros.context, parameter_overrides=params(
        zones=[0], duration=duration, startup_delay=0.2, **plant)))


def test_a_future_stamped_command_does_not_take_over_a_zone() -> None:
    """Case 1 as the issue ran it (`ros2 topic pub --once` of a command stamped 100000 s while
    the loop runs): the second publisher pauses the lockstep, the command is rejected, the
    loop resumes when the publisher is gone and reaches its set point."""
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/zone_0/state': ZoneState})
        plant = zone_loop(ros, duration=2.0, timeout=30.0)
        ros.spin_until(lambda: plant.n >= 300, timeout=60.0, what='the loop to run')
        intruder = ros.node('intruder')
        pub = intruder.create_publisher(ZoneCommand, '/tbm/zone_0/command', 10)
        ros.spin_until(lambda: pub.get_subscription_count() > 0, what='the plant to match')
        pub.publish(command(100_000 * 1_000_000_000, 0, 0.0, 0.0))
        ros.spin_until(lambda: plant.ambiguous != '', timeout=10.0,
                       what='the plant to see two command publishers')
        assert 'more than one node commands zone 0' in plant.ambiguous
        assert '/intruder' in plant.ambiguous
        paused_at = plant.n
        ros.spin_for(0.5)
        assert plant.n == paused_at  # lockstep refuses to run ambiguous
        ros.nodes.remove(intruder)
        ros.executor.remove_node(intruder)
        intruder.destroy_node()
        ros.spin_until(lambda: plant.finished, timeout=120.0, what='the rest of the run')
        assert plant.gates[0].counts.get('future-stamp') == 1
        last = seen.messages['/tbm/zone_0/state'][-1]
        assert stamp(last) == 1999 * H_NS
        assert last.speed == pytest.approx(0.5 * MM_S, rel=0.02)
        assert last.rejected_commands == 1
        assert plant.timeouts == 0


def test_two_controllers_for_one_zone_keep_the_lockstep_from_starting() -> None:
    """Case 3: zone_controller 0 twice (pid and asmc): the plant refuses to start and names
    both; once one is gone it starts."""
    with rosutil.ros_session() as ros:
        ros.add(ZoneControllerNode(0, context=ros.context))
        second = ros.add(ZoneControllerNode(0, node_name='zone_controller_0_asmc',
                                            context=ros.context,
                                            parameter_overrides=params(controller='asmc')))
        ros.add(ScenarioNode(context=ros.context))
        plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            zones=[0], duration=0.1, startup_delay=0.2)))
        ros.spin_until(lambda: 'more than one node commands zone 0' in plant.ambiguous,
                       timeout=10.0, what='the plant to see two controllers')
        assert '/tbm/zone_controller_0' in plant.ambiguous
        assert '/tbm/zone_controller_0_asmc' in plant.ambiguous
        ros.spin_for(1.0)
        assert not plant.started
        ros.nodes.remove(second)
        ros.executor.remove_node(second)
        second.destroy_node()
        ros.spin_until(lambda: plant.finished, timeout=60.0, what='the run without it')
        assert plant.ambiguous == ''
        assert plant.timeouts == 0


def test_a_second_plant_does_not_start_and_pauses_the_first() -> None:
    """Case 3: two plants in /tbm. The second refuses to start; the first pauses while it
    exists and finishes its run once it is gone (the controller never restarts)."""
    with rosutil.ros_session() as ros:
        plant = zone_loop(ros, duration=0.6, timeout=30.0)
        ros.spin_until(lambda: plant.n >= 100, timeout=60.0, what='the loop to run')
        other = ros.add(PlantNode(node_name='plant_2', context=ros.context,
                                  parameter_overrides=params(zones=[0], startup_delay=0.2)))
        ros.spin_until(lambda: plant.ambiguous != '' and other.ambiguous != '',
                       timeout=10.0, what='both plants to see each other')
        assert 'another plant' in other.ambiguous
        assert '/tbm/plant_2' in plant.ambiguous
        ros.spin_for(1.0)
        assert not other.started
        paused_at = plant.n
        ros.spin_for(0.3)
        assert plant.n == paused_at
        ros.nodes.remove(other)
        ros.executor.remove_node(other)
        other.destroy_node()
        ros.spin_until(lambda: plant.finished, timeout=60.0, what='the rest of the run')
        assert plant.timeouts == 0


def test_the_swap_guard_cannot_be_bypassed_through_idle_time() -> None:
    """Case 6: `ros2 param set …/zone_controller_0 idle_time 0.0` mid-run is rejected while
    states arrive, with the reason; `controller pid-paper` is now accepted (a bumpless
    hand-over at the next step)."""
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        client = probe.create_client(SetParameters, '/tbm/zone_controller_0/set_parameters')
        # long enough to be still running at the swap (the lockstep runs faster than real time)
        plant = zone_loop(ros, duration=30.0, timeout=30.0)
        zc = next(n for n in ros.nodes if isinstance(n, ZoneControllerNode))

        def set_param(name: str, value: object) -> tuple[bool, str]:
            return rosutil.set_parameter(ros, client, name, value)

        ros.spin_until(lambda: client.service_is_ready() and plant.n >= 200, timeout=60.0,
                       what='the loop to run')
        ok, reason = set_param('idle_time', 0.0)
        assert not ok
        assert 'range' in reason
        ok, reason = set_param('idle_time', 0.2)
        assert not ok
        assert 'changes only while the loop is idle' in reason
        assert zc.idle_time == 2.0
        assert zc.controller.name == 'pid'
        ok, reason = set_param('controller', 'pid-paper')
        assert ok, reason
        ros.spin_until(lambda: zc.controller.name == 'pid-paper', what='the hand-over')


def test_an_invalid_gain_set_is_refused_at_start_up() -> None:
    """Case 9: a gain set the controller refuses (ASMC Q1 > 0 violated) ends the node at
    start-up, as `ros2 param set` rejects it, also for a controller not active yet."""
    with (rosutil.ros_session() as ros,
          pytest.raises(InputError, match=r'asmc\.\* gains: Q1 is not positive definite')):
        ZoneControllerNode(0, context=ros.context, parameter_overrides=params(asmc__t1=1e-3))


def test_two_machines_keep_their_own_clocks() -> None:
    """Case 7: a second machine in /tbm2 beside /tbm. Each lockstep runs on its namespace's
    clock (no step 0 re-sent to the other machine's scenario node, no time jumping back);
    the global /clock only from a plant asked for it."""
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/clock': Clock, '/tbm/clock': Clock,
                                         '/tbm2/clock': Clock}, qos=1000)
        plants, scenario_nodes = [], []
        for ns, extra in (('/tbm', {'global_clock': True}), ('/tbm2', {})):
            ros.add(ZoneControllerNode(0, namespace=ns, context=ros.context))
            scenario_nodes.append(ros.add(ScenarioNode(namespace=ns, context=ros.context)))
            plants.append(ros.add(PlantNode(namespace=ns, context=ros.context,
                                            parameter_overrides=params(
                                                zones=[0], duration=0.3, startup_delay=0.2,
                                                **extra))))
        ros.spin_until(lambda: all(p.finished for p in plants), timeout=120.0,
                       what='both runs')
        ros.spin_for(0.3)
        assert [p.timeouts for p in plants] == [0, 0]
        assert [s.jumps_back for s in scenario_nodes] == [0, 0]
        assert [p.ambiguous for p in plants] == ['', '']
        for topic in ('/tbm/clock', '/tbm2/clock', '/clock'):
            stamps = [stamp(c) for c in seen.messages[topic]]
            assert stamps == [k * H_NS for k in range(300)], topic  # one run, in order


def test_a_timeout_names_the_node_that_is_missing() -> None:
    """Case 9: the scenario node stops; zone 0's controller is alive but has no set point.
    The timeout warning names the scenario node, not 'command_0'."""
    with rosutil.ros_session() as ros:
        plant = zone_loop(ros, duration=5.0, timeout=0.3)
        ros.spin_until(lambda: plant.n >= 100, timeout=60.0, what='the loop to run')
        scenario = next(n for n in ros.nodes if isinstance(n, ScenarioNode))
        ros.nodes.remove(scenario)
        ros.executor.remove_node(scenario)
        scenario.destroy_node()
        ros.spin_until(lambda: plant.timeouts >= 1, timeout=30.0, what='a timeout')
        assert len(plant.missing_answers) == 1
        assert plant.missing_answers[0].startswith('the scenario node (zone 0 has no set '
                                                   'point')
