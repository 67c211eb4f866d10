"""The ROS-free half of tbm_thrust_sim.nodes.common (runs without ROS): stamps and time, the
lockstep input matcher, parameters from the spec metadata, and the attitude step against
the embedded shield runner."""

from __future__ import annotations

import dataclasses
import struct

import pytest

from tbm_thrust_control import messages as m
from tbm_thrust_control import registry
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.running.shield_runner import (
    AllocationEstimator,
    allocation_params,
    shield_controllers,
    simulate_shield,
)
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios import catalog as scenarios


def test_topics_are_relative_to_the_namespace() -> None:
    assert c.zone_topic(2, 'command') == 'zone_2/command'
    assert c.relative(m.ATTITUDE_CONTROLLER_STATE) == 'attitude/controller_state'
    assert c.relative('/clock') == '/clock'


def test_sim_time_is_the_embedded_runners_float() -> None:
    h = 1e-3
    for n in (0, 3, 7, 999, 123457):
        assert c.sim_time(n * c.period_ns(h), h) == n * h  # bit for bit, not n * 1e6 * 1e-9
    assert c.sim_time(1_500_000, 1e-3) == pytest.approx(1.5e-3)


def test_cdr_stamp_of_a_serialized_header() -> None:
    little = b'\x00\x01\x00\x00' + struct.pack('<iI', 12, 345) + b'\x00' * 8
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', 12, 345)
    assert c.cdr_stamp_ns(little) == c.cdr_stamp_ns(big) == 12_000_000_345
    assert c.cdr_stamp_ns(b'\x00\x01') is None


def test_step_inputs_lockstep_matches_by_stamp() -> None:
    s = c.StepInputs(['state', 'setpoint'])
    assert s.add('state', 10, 'y10') is None
    assert s.add('setpoint', 20, 'sp20') is None  # another step's: no match
    assert s.missing(10) == ['setpoint']
    assert s.add('setpoint', 10, 'sp10') == (10, {'state': 'y10', 'setpoint': 'sp10'})
    assert s.done == 10
    assert s.add('state', 10, 'again') is None  # a repeated step is the caller's to answer
    assert s.add('state', 20, 'y20') == (20, {'state': 'y20', 'setpoint': 'sp20'})
    assert s.add('state', 5, 'old') is None


def test_step_inputs_realtime_uses_the_newest() -> None:
    s = c.StepInputs(['state', 'setpoint'], lockstep=False, trigger='state')
    assert s.add('state', 10, 'y10') is None  # no set point yet
    assert s.add('setpoint', 3, 'sp3') is None  # not the trigger
    assert s.add('state', 11, 'y11') == (11, {'state': 'y11', 'setpoint': 'sp3'})
    with pytest.raises(KeyError):
        s.add('command', 12, None)


def test_spec_params_carry_the_range_and_overrides_are_differences() -> None:
    specs = c.spec_params(registry.get('pid-paper').defaults, c.param_prefix('pid-paper'))
    kp = next(p for p in specs if p.name == 'pid_paper.speed_kp')
    assert kp.value == 14.2
    assert (kp.info.lo, kp.info.hi) == (0.0, 1e9)
    assert all(isinstance(p.value, float) for p in specs)  # ros2 param set needs 1.0, not 1
    assert c.overrides_of(specs, {'pid_paper.speed_kp': 20.0, 'pid_paper.kaw': 10.0}) == {
        'speed_kp': 20.0}
    skipped = c.spec_params(ZoneParams(), 'plant', skip=('A',))
    assert 'plant.A' not in {p.name for p in skipped}


def test_checks() -> None:
    assert c.check_mode('realtime') == 'realtime'
    with pytest.raises(InputError, match='lockstep, realtime'):
        c.check_mode('fast')
    assert c.check_divides(1e-3, 100.0, 'publish_rate') == 10
    with pytest.raises(InputError, match='whole steps'):
        c.check_divides(1e-3, 300.0, 'publish_rate')


@pytest.mark.parametrize('scenario', ['attitude-rectification-zones', 'attitude-rectification'])
def test_attitude_step_reproduces_the_embedded_shield_loop(scenario: str) -> None:
    """Driving attitude_step with the embedded run's own messages gives the embedded run's
    zone set points and attitude ControllerState, bit for bit (what the node relies on)."""
    sc = scenarios.SHIELD_SCENARIOS[scenario]
    plant, attitude = ZoneParams(), AttitudeParams()
    h = 1e-3
    run = RunParams(control_period=h, publish_rate=1000.0, duration=0.05)
    recorded: dict[tuple[str, int], dict] = {}
    zcs, att = shield_controllers(sc, 'pid', 'smc', plant, attitude, run)
    simulate_shield(sc, zcs, att, plant, attitude, allocation_params({}, attitude, plant), run,
                    lambda topic, _t, msg, stamp: recorded.__setitem__((topic, stamp), msg))
    alloc_p, est_p = allocation_params({}, attitude, plant)
    ctrl = registry.make_attitude('smc', dict(sc.attitude_defaults), h,
                                  dataclasses.asdict(attitude))
    zones_mode = sc.actuators == 'zones'
    estimator = AllocationEstimator(est_p, alloc_p.area, h, 4) if zones_mode else None

    class Fields:
        def __init__(self, d: dict) -> None:
            self.__dict__.update(d)

    for n in range(50):
        stamp = n * c.period_ns(h)
        att = recorded[(m.ATTITUDE_MEASURED, stamp)]
        sp = recorded[(m.ATTITUDE_SETPOINT_TOPIC, stamp)]
        zones = [c.sensors_from(Fields(recorded[(m.zone_topic(i, 'sensors'), stamp)]))
                 for i in range(4)]
        res = c.attitude_step(ctrl, estimator, alloc_p, sc.speed, c.sim_time(stamp, h),
                              sp['pitch'], sp['yaw'], att['pitch'], att['yaw'], zones)
        got = m.controller_state(stamp, m.ATTITUDE_CONTROLLER_ID, ctrl.name, res.status)
        assert got == recorded[(m.ATTITUDE_CONTROLLER_STATE, stamp)]
        if zones_mode:
            assert res.setpoints is not None
            for i, zsp in enumerate(res.setpoints):
                assert m.zone_setpoint(stamp, i, zsp) == recorded[
                    (m.zone_topic(i, 'setpoint'), stamp)]
        else:
            assert res.setpoints is None
