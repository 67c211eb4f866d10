"""rclpy integration: the plant publishes, the lockstep protocol, a closed loop, the controller
swap by parameter. Nodes run in-process in one SingleThreadedExecutor (tests/ros/rosutil.py).
"""

from __future__ import annotations

import math

import pytest
import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rosutil import params, stamp

# isort: split
from rcl_interfaces.srv import SetParameters
from rosgraph_msgs.msg import Clock
from tbm_thrust_msgs.msg import (
    ControllerState,
    ShieldAttitude,
    ZoneCommand,
    ZoneSensors,
    ZoneState,
)

from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.scenario_node import ScenarioNode
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate
from tbm_thrust_sim.scenarios import catalog as scenarios

MM_S, BAR = 1e-3, 1e5


def zone_loop(ros: rosutil.RosSession, duration: float, controller: str = 'pid',
              **plant: object) -> tuple[PlantNode, ZoneControllerNode]:
    """Plant (zone 0 controlled) + scenario + zone controller 0, lockstep, speed-regulation."""
    zc = ros.add(ZoneControllerNode(0, context=ros.context,
                                    parameter_overrides=params(controller=controller)))
    ros.add(ScenarioNode(context=ros.context))
    p = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
        zones=[0], duration=duration, startup_delay=0.2, **plant)))
    return p, zc


def test_plant_publishes_states_attitude_and_clock() -> None:
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        topics = {f'/tbm/zone_{i}/state': ZoneState for i in range(4)}
        topics |= {'/tbm/attitude': ShieldAttitude, '/tbm/clock': Clock}
        seen = rosutil.Collector(probe, topics)
        plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            mode='realtime', startup_delay=0.0, publish_rate=100.0)))
        ros.spin_until(lambda: all(seen.count(t) >= 30 for t in topics if t != '/tbm/clock')
                       and seen.count('/tbm/clock') >= 2, what='30 samples on every topic')
        h_ns = 1_000_000
        for i in range(4):
            msgs = seen.messages[f'/tbm/zone_{i}/state']
            assert {msg.zone_id for msg in msgs} == {i}
            stamps = [stamp(msg) for msg in msgs]
            assert all(s % h_ns == 0 for s in stamps)
            assert stamps == sorted(stamps)
            assert len(set(stamps)) == len(stamps)
            assert all(math.isfinite(msg.pressure) and msg.speed >= 0.0 for msg in msgs)
        first = seen.messages['/tbm/zone_0/state'][0]
        assert first.pressure == plant.plant.P_init
        # stroke_init = -1 (the default) stands for the scenario's initial stroke
        assert first.stroke == plant.plant.initial_stroke(plant.scenario.stroke_init)
        clocks = [stamp(c) for c in seen.messages['/tbm/clock']]  # 100 Hz: one per 10 ms
        assert len({s // (10 * h_ns) for s in clocks}) == len(clocks)


def test_lockstep_waits_for_every_controller_then_times_out() -> None:
    """The plant advances only when every expected zone answered with the step's stamp; a
    missing answer after start-up makes it hold the last command after ``timeout``."""
    with rosutil.ros_session() as ros:
        fake = ros.node('fake_controllers')
        states = rosutil.Collector(fake, {f'/tbm/zone_{i}/state': ZoneState for i in (0, 1)})
        clock = rosutil.Collector(fake, {'/tbm/clock': Clock})
        pubs = {i: fake.create_publisher(ZoneCommand, f'/tbm/zone_{i}/command', 10)
                for i in (0, 1)}
        plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            zones=[0, 1], startup_delay=0.1, timeout=0.3)))
        answer = {0: True, 1: True}

        def reply(i: int, msg: ZoneSensors) -> None:  # a controller answers its sensors
            if answer[i]:
                pubs[i].publish(ZoneCommand(header=msg.header, zone_id=i, pfcv_input=0.5,
                                            pprv_input=0.3))
        for i in (0, 1):
            fake.create_subscription(ZoneSensors, f'/tbm/zone_{i}/sensors',
                                     lambda msg, i=i: reply(i, msg), 10)
        ros.spin_until(lambda: plant.n >= 50, what='50 lockstep steps')
        assert clock.count('/tbm/clock') >= 50  # the clock every step in lockstep
        answer[1] = False
        n0 = plant.n
        ros.spin_until(lambda: plant.timeouts >= 2, timeout=10.0, what='two timeouts')
        assert plant.n - n0 <= plant.timeouts + 1  # one step per timeout, no more
        assert plant.u1[1] == 0.5  # zone 1's last command held
        assert plant.u2[1] == 0.3
        answer[1] = True
        n1 = plant.n
        ros.spin_until(lambda: plant.n >= n1 + 50, what='the loop to resume')
        stamps = [stamp(m) for m in states.messages['/tbm/zone_0/state']]
        assert stamps == sorted(stamps)


def test_closed_loop_reaches_its_set_point() -> None:
    """speed-regulation, first 2 s: the PID brings zone 0 to 0.5 mm/s and the relief to
    64 bar (embedded runner: 0.5016 mm/s, P1 = 64.0 bar at t = 2 s)."""
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/zone_0/state': ZoneState})
        plant, _ = zone_loop(ros, duration=2.0)
        ros.spin_until(lambda: plant.finished, timeout=120.0, what='2 s of simulated time')
        last = seen.messages['/tbm/zone_0/state'][-1]
        assert stamp(last) == 1999 * 1_000_000
        assert last.speed == pytest.approx(0.5 * MM_S, rel=0.02)
        assert last.pprv_pressure == pytest.approx(64 * BAR, rel=0.01)
        assert plant.timeouts == 0


def test_controller_swap_by_parameter() -> None:
    """`ros2 param set /tbm/zone_controller_0 controller asmc`: bad values are rejected with a
    reason; while states arrive it is accepted and handed over at the next step (bumpless,
    tests/ros/test_ros_swap.py); the next run (a new plant, time back to 0) starts a fresh
    instance of the new controller."""
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/zone_0/controller_state': ControllerState,
                                         '/tbm/zone_0/state': ZoneState})
        client = probe.create_client(SetParameters, '/tbm/zone_controller_0/set_parameters')
        zc = ros.add(ZoneControllerNode(0, context=ros.context,
                                        parameter_overrides=params(idle_time=0.5)))
        ros.add(ScenarioNode(context=ros.context))

        def plant_run(duration: float) -> PlantNode:
            return ros.add(PlantNode(context=ros.context, parameter_overrides=params(
                zones=[0], duration=duration, startup_delay=0.2, timeout=30.0)))

        def set_param(name: str, value: object) -> tuple[bool, str]:
            return rosutil.set_parameter(ros, client, name, value)

        plant = plant_run(duration=10.0)  # still running at the swap: faster than real time
        ros.spin_until(lambda: client.service_is_ready() and plant.n >= 200, timeout=60.0,
                       what='the loop to run')
        ok, reason = set_param('controller', 'no-such')
        assert not ok
        assert 'allowed' in reason
        assert 'asmc' in reason
        ok, reason = set_param('control_period', 0.002)
        assert not ok
        assert 'read-only' in reason
        ok, reason = set_param('pid.speed_kp', -1.0)
        assert not ok
        assert 'range' in reason
        ok, reason = set_param('asmc.h1', 2.0)  # an inactive controller's gain: any time
        assert ok, reason
        assert zc.controller.name == 'pid'
        ok, reason = set_param('controller', 'asmc')  # while running: a hand-over
        assert ok, reason
        ros.spin_until(lambda: zc.controller.name == 'asmc', what='the hand-over')

        ros.spin_until(lambda: plant.finished, timeout=120.0, what='the end of the first run')
        ros.nodes.remove(plant)
        ros.executor.remove_node(plant)
        plant.destroy_node()
        ros.spin_until(lambda: not zc.running(), timeout=10.0, what='the loop to go idle')
        ok, reason = set_param('controller', 'asmc')
        assert ok, reason
        assert zc.controller.name == 'asmc'
        first_run = len(seen.messages['/tbm/zone_0/state'])

        plant = plant_run(duration=0.5)
        ros.spin_until(lambda: plant.finished, timeout=120.0, what='the second run')
        states = seen.messages['/tbm/zone_0/controller_state']
        ros.spin_until(lambda: len(states) == 10500, what='the last controller states')
        split = next(k for k in range(1, len(states))
                     if stamp(states[k]) < stamp(states[k - 1]))  # time back to 0
        assert split == first_run == 10000
        names = [m.controller for m in states[:split]]
        k = names.index('asmc')
        assert set(names[:k]) == {'pid'}
        assert set(names[k:]) == {'asmc'}
        second = states[split:]
        assert {m.controller for m in second} == {'asmc'}
        assert stamp(second[0]) == 0
        # the new controller is a fresh asmc with the gains set: the embedded runner's
        # asmc (h1 = 2) gives the same commands
        run = RunParams(control_period=1e-3, publish_rate=1000.0, duration=0.5)
        expected: dict[int, dict] = {}
        simulate(scenarios.get('speed-regulation'),
                 build_controller('asmc', {'h1': 2.0}, ZoneParams(), run), ZoneParams(), run,
                 lambda topic, _type, msg, t: expected.__setitem__(t, msg)
                 if topic == '/tbm/zone_0/controller_state' else None)
        assert len(second) == len(expected) == 500
        for msg in second:
            e = expected[stamp(msg)]
            assert list(msg.estimates) == e['estimates']
            assert list(msg.sliding_surface) == e['sliding_surface']
