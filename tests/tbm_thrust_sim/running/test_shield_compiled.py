"""The compiled whole-machine loop (shield_loop, shield_compiled) against the Python loop of
shield_runner.simulate_shield: the same messages bit for bit, the same end-of-run figures,
health reports and events, in both actuator modes, with every zone and attitude law."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim import api
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.health import HealthMonitor, HealthParams
from tbm_thrust_sim.plant.sensors import sensor_params
from tbm_thrust_sim.running import shield_compiled
from tbm_thrust_sim.running.shield_runner import (
    allocation_params,
    shield_controllers,
    shield_model,
    simulate_shield,
)
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios.catalog import ShieldScenario, get_any


def _run(bits: Callable[[Any], Any], compiled: int, scenario: str, zone: str, att: str, *,
         duration: float = 6.0, sensors: str = 'ideal', seed: int | None = None,
         health: HealthParams | None = None) -> tuple[list[Any], dict[str, Any], bool]:
    sc = get_any(scenario)
    assert isinstance(sc, ShieldScenario)
    plant, attitude = ZoneParams(), AttitudeParams()
    run = RunParams(duration=duration, compiled=compiled, publish_rate=20.0)
    zcs, att_ctrl = shield_controllers(sc, zone, att, plant, attitude, run)
    out: list[Any] = []

    def sink(topic: str, msgtype: str, msg: dict, stamp: int) -> None:
        out.append((topic, msgtype, bits(msg), stamp))

    monitor = HealthMonitor(shield_model(sc, plant, attitude, run), list(range(4)), sink,
                            params=health, warn=None)
    final = simulate_shield(sc, zcs, att_ctrl, plant, attitude,
                            allocation_params({}, attitude, plant), run, sink,
                            health=monitor, sensors=sensor_params(sensors, {}), seed=seed)
    return out, final, shield_compiled.compilable(zcs, att_ctrl)


CASES = [
    ('attitude-rectification-zones', 'pid', 'smc', 'ideal', None),
    ('attitude-rectification-zones', 'asmc', 'pid', 'realistic', 5),  # noise blocks crossed
    ('attitude-rectification', 'pid', 'smc', 'ideal', None),  # ideal-moment mode
    ('combined', 'asmc', 'smc', 'realistic', 2),
]


@pytest.mark.parametrize(('scenario', 'zone', 'att', 'sensors', 'seed'), CASES)
def test_compiled_shield_loop_gives_the_python_loops_messages_bit_for_bit(
        scenario: str, zone: str, att: str, sensors: str, seed: int | None,
        as_bits: Callable[[Any], Any]) -> None:
    fast, fast_final, ok = _run(as_bits, 1, scenario, zone, att, sensors=sensors, seed=seed)
    slow, slow_final, _ = _run(as_bits, 0, scenario, zone, att, sensors=sensors, seed=seed)
    assert ok
    assert len(fast) == len(slow) > 24 * 100
    for a, b in zip(fast, slow, strict=True):
        assert a == b
    assert as_bits(fast_final) == as_bits(slow_final)


def test_health_reports_from_the_compiled_shield_loop_are_the_python_loops(
        as_bits: Callable[[Any], Any]) -> None:
    """A tolerance the integrator cannot meet: every such step reported alike."""
    tight = HealthParams(err_p=1e-3, err_rel=0.0)
    fast, fast_final, _ = _run(as_bits, 1, 'attitude-rectification-zones', 'pid', 'smc',
                               duration=2.0, health=tight)
    slow, slow_final, _ = _run(as_bits, 0, 'attitude-rectification-zones', 'pid', 'smc',
                               duration=2.0, health=tight)
    assert slow_final['violation_steps'].get('integrator-error', 0) > 5
    assert fast == slow
    assert as_bits(fast_final) == as_bits(slow_final)


def test_a_recorded_shield_run_writes_the_same_bag_bytes_either_way(tmp_path: Path) -> None:
    bags = []
    for compiled in (1, 0):
        result = api.run_scenario('combined', 'pid', tmp_path / str(compiled), progress=False,
                                  sensors='realistic', seed=3,
                                  sets=['run.duration=5', f'run.compiled={compiled}'])
        assert result.status == 'complete'
        bags.append(result.bag.read_bytes())
    assert len(bags[0]) > 10_000
    assert bags[0] == bags[1]


def _fused(bits: Callable[[Any], Any], compiled: int, zone: str, att: str, sensors: str,
           extra: tuple[str, ...] = ()) -> tuple[list[Any], dict[str, Any]]:
    """A run through the CLI's setup (sensor preset, fusion and internal-model defaults)."""
    from tbm_thrust_sim.running import run_record, runsetup
    groups = run_record.parse_sets(['run.duration=3.0', f'run.compiled={compiled}', *extra])
    setup = runsetup.prepare('attitude-rectification-zones', zone, groups,
                             attitude_controller=att, sensors=sensors, seed=7)
    sc, attitude, allocation = setup.shield_parts()
    zcs, att_ctrl = setup.shield_controllers()
    out: list[Any] = []

    def sink(topic: str, msgtype: str, msg: dict, stamp: int) -> None:
        out.append((topic, msgtype, bits(msg), stamp))

    final = simulate_shield(sc, zcs, att_ctrl, setup.plant, attitude, allocation, setup.run,
                            sink, health=setup.health, sensors=setup.sensors, seed=7,
                            fusion=setup.fusion())
    return out, final


@pytest.mark.parametrize(('zone', 'att', 'sensors', 'extra'), [
    ('pid', 'smc', 'realistic', ()),
    ('asmc', 'pid', 'ideal', ()),
    ('pid', 'pid', 'realistic', ('sensors.inclinometer=1', 'fusion.inclinometer=1')),
])
def test_compiled_loop_with_the_fused_attitude_is_the_python_loop(
        as_bits: Callable[[Any], Any], zone: str, att: str, sensors: str,
        extra: tuple[str, ...]) -> None:
    """The fused estimator, the readings' ages and freshness, the inclinometer and the
    internal model step alike in both loops: every message of /tbm/attitude/estimate and the
    rest bit for bit."""
    py, f_py = _fused(as_bits, 0, zone, att, sensors, extra)
    cc, f_cc = _fused(as_bits, 1, zone, att, sensors, extra)
    topics = {m[0] for m in py}
    assert '/tbm/attitude/estimate' in topics
    # the realistic sensor set fits an inclinometer (the estimator uses it only when asked)
    assert ('/tbm/attitude/inclinometer' in topics) == (sensors == 'realistic')
    assert len(py) == len(cc)
    assert py == cc
    assert as_bits(f_py['pitch']) == as_bits(f_cc['pitch'])


def test_the_bore_following_the_shield_steps_alike_in_both_loops(
        as_bits: Callable[[Any], Any]) -> None:
    """attitude.bore_memory > 0 (the drives' soil reaction): the bore's direction is updated
    after each step in both loops alike, and it has moved towards the shield's attitude."""
    extra = ('attitude.bore_memory=0.002',)  # a short memory: the bore moves within 3 s
    py, f_py = _fused(as_bits, 0, 'pid', 'smc', 'ideal', extra)
    cc, f_cc = _fused(as_bits, 1, 'pid', 'smc', 'ideal', extra)
    base, f_base = _fused(as_bits, 1, 'pid', 'smc', 'ideal')
    assert py == cc
    assert as_bits(f_py['bore']) == as_bits(f_cc['bore'])
    sc = get_any('attitude-rectification-zones')
    assert isinstance(sc, ShieldScenario)
    start = (sc.pitch[0], sc.yaw[0])
    # it followed the shield: the advance over the 3 s (0.5 mm/s, L_b = 2 mm) leaves at most
    # ~exp(-0.75) of the lag: the bore goes well over a third of the way the shield turned
    turned = (f_cc['pitch'] - start[0], f_cc['yaw'] - start[1])
    moved = (f_cc['bore'][0] - start[0], f_cc['bore'][1] - start[1])
    k = 0 if abs(turned[0]) > abs(turned[1]) else 1
    assert abs(turned[k]) > 1e-5
    assert moved[k] / turned[k] > 1 / 3
    assert f_base['bore'] == start  # ... which it does not with bore_memory = 0
    assert cc != base  # and the shield felt it


def test_a_start_at_long_stroke_from_zero_pressure_does_not_wind_up(tmp_path: Path) -> None:
    """The internal model waits for every jack on the ring, then takes the error in over its
    ramp: a push from 1.7 m of stroke with the chambers at 0 bar (1.5-3 s to pressurise)
    with the pid attitude controller — which limit-cycled at 10 rad/s (0.4-0.5 mm/m) when
    the model integrated the start's transient — settles inside 0.05 mm/m p-p (the paper's
    pitch band width) with no health event."""
    from tbm_thrust_sim.analysis import bag_analysis as analysis
    res = api.run_scenario('attitude-rectification-zones', 'pid', tmp_path,
                           attitude_controller='pid', sensors='realistic', seed=7,
                           sets=['run.duration=60', 'plant.stroke_init=1.7'], progress=False)
    assert res.status == 'complete', res.violations
    records, _ = analysis.load_attitude_runs(res.bag)
    for plane in ('pitch', 'yaw'):
        rec = records[0]
        err = getattr(rec, f'{plane}_sp') - getattr(rec, plane)
        tail = err[rec.t > 30.0]
        assert tail.max() - tail.min() < 0.05e-3, plane
