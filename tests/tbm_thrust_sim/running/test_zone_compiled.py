"""The compiled one-zone loop (zone_loop, zone_compiled) against the Python loop of
runner.simulate: the same messages, field for field and bit for bit, the same end-of-run
figures and health report, and the controller objects left in the same state."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tbm_thrust_control.base import GuardedController
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim import api
from tbm_thrust_sim.plant.health import HealthMonitor, HealthParams, HealthViolationError
from tbm_thrust_sim.plant.sensors import sensor_params
from tbm_thrust_sim.running import zone_compiled
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate, zone_model
from tbm_thrust_sim.scenarios.catalog import get as get_scenario


def _run(as_bits: Callable[[Any], Any], compiled: int, scenario: str, controller: str, *,
         duration: float = 12.0,
         overrides: dict[str, float] | None = None, sensors: str = 'ideal',
         seed: int | None = None, health: HealthParams | None = None,
         strict: bool = False,
         publish_rate: float = 100.0) -> tuple[list[Any], dict[str, Any], Any]:
    plant = ZoneParams()
    run = RunParams(duration=duration, compiled=compiled, publish_rate=publish_rate)
    ctrl = build_controller(controller, overrides or {}, plant, run)
    out: list[Any] = []

    def sink(topic: str, msgtype: str, msg: dict, stamp: int) -> None:
        out.append((topic, msgtype, as_bits(msg), stamp))

    monitor = HealthMonitor(zone_model(plant, run), [0], sink, params=health, strict=strict,
                            warn=None)
    try:
        final: dict[str, Any] = simulate(get_scenario(scenario), ctrl, plant, run, sink,
                                         health=monitor, sensors=sensor_params(sensors, {}),
                                         seed=seed)
    except HealthViolationError as exc:
        final = {'stopped': exc.entry, **monitor.summary(), 't': monitor.t_checked}
    return out, final, ctrl


CASES = [
    ('speed-regulation', 'pid', {}, 'ideal', None),
    ('load-step', 'pid', {}, 'realistic', 3),  # noise blocks of 4096 steps crossed
    ('load-disturbance', 'pid', {'speed_observer_load_line': 0}, 'ideal', None),  # dF(t)
    ('speed-regulation', 'pid', {'pressure_feedback': 1, 'speed_kd': 5.0}, 'realistic', 8),
    ('speed-regulation', 'asmc', {}, 'ideal', None),
    ('load-step', 'asmc', {}, 'realistic', 4),
    ('load-disturbance', 'asmc', {'lambda_1': 0.5, 'lambda_5': 0.5, 'include_q2': 1},
     'realistic', 6),  # the adaptation moving the tau estimates
    ('load-step', 'pid', {'machine_mode': 1}, 'realistic', 9),  # the cascade's zone part
    ('load-step', 'asmc', {'machine_mode': 1}, 'ideal', None),
]


@pytest.mark.parametrize(('scenario', 'controller', 'overrides', 'sensors', 'seed'), CASES)
def test_compiled_loop_gives_the_python_loops_messages_bit_for_bit(
        scenario: str, controller: str, overrides: dict[str, float], sensors: str,
        seed: int | None,
        as_bits: Callable[[Any], Any]) -> None:
    fast, fast_final, fast_ctrl = _run(as_bits, 1, scenario, controller, overrides=overrides,
                                       sensors=sensors, seed=seed)
    slow, slow_final, slow_ctrl = _run(as_bits, 0, scenario, controller, overrides=overrides,
                                       sensors=sensors, seed=seed)
    assert zone_compiled.compilable(fast_ctrl)
    assert len(fast) == len(slow) == 5 * 1200
    for a, b in zip(fast, slow, strict=True):
        assert a == b
    assert as_bits(fast_final) == as_bits(slow_final)
    # the objects are where the Python loop leaves them: the next update agrees
    assert isinstance(fast_ctrl, GuardedController)
    assert isinstance(slow_ctrl, GuardedController)
    assert fast_ctrl.rejected == slow_ctrl.rejected
    assert fast_ctrl._command == slow_ctrl._command
    assert fast_ctrl.inner.last_estimate == slow_ctrl.inner.last_estimate  # type: ignore
    assert np.array_equal(fast_ctrl.inner.estimator.st,  # type: ignore[attr-defined]
                          slow_ctrl.inner.estimator.st)  # type: ignore[attr-defined]
    assert fast_ctrl.status() == slow_ctrl.status()


def test_health_reports_from_the_compiled_loop_equal_the_python_loops(
        as_bits: Callable[[Any], Any]) -> None:
    """A tolerance the integrator cannot meet: the compiled loop hands every such step to the
    monitor; its diagnostics, counts and first violations are the Python loop's."""
    tight = HealthParams(err_p=1e-3, err_rel=0.0)
    fast, fast_final, _ = _run(as_bits, 1, 'speed-regulation', 'pid', duration=3.0, health=tight)
    slow, slow_final, _ = _run(as_bits, 0, 'speed-regulation', 'pid', duration=3.0, health=tight)
    assert slow_final['violation_steps']['integrator-error'] > 10
    assert [m for m in fast if m[0] == '/diagnostics']  # reported on /diagnostics
    assert fast == slow
    assert as_bits(fast_final) == as_bits(slow_final)


def test_a_strict_run_stops_at_the_same_step_with_the_same_record(
        as_bits: Callable[[Any], Any]) -> None:
    tight = HealthParams(err_p=1e-3, err_rel=0.0)
    fast, fast_final, _ = _run(as_bits, 1, 'speed-regulation', 'pid', duration=3.0, health=tight,
                               strict=True)
    slow, slow_final, _ = _run(as_bits, 0, 'speed-regulation', 'pid', duration=3.0, health=tight,
                               strict=True)
    assert 'stopped' in slow_final
    assert fast == slow
    assert as_bits(fast_final) == as_bits(slow_final)


def test_an_invariant_violation_is_reported_alike(as_bits: Callable[[Any], Any]) -> None:
    """No margin on the valve ratings: the valves' overshoot violates them at the start."""
    strict_valves = HealthParams(valve_margin=0.0, speed_margin=0.0)
    fast, fast_final, _ = _run(as_bits, 1, 'speed-regulation', 'pid', duration=3.0,
                               health=strict_valves)
    slow, slow_final, _ = _run(as_bits, 0, 'speed-regulation', 'pid', duration=3.0,
                               health=strict_valves)
    kinds = set(slow_final['violation_steps'])
    assert kinds - {'integrator-error'}, kinds
    assert fast == slow
    assert as_bits(fast_final) == as_bits(slow_final)


def test_what_the_compiled_loop_does_not_know_runs_the_python_loop() -> None:
    plant, run = ZoneParams(), RunParams(duration=1.0)
    ctrl = build_controller('pid', {}, plant, run)
    assert zone_compiled.compilable(ctrl)
    assert isinstance(ctrl, GuardedController)
    unguarded = ctrl.inner  # no input guard: not the loop the compiled kernels mirror
    assert not zone_compiled.compilable(unguarded)
    assert math.isfinite(simulate(get_scenario('speed-regulation'), unguarded, plant, run,
                                  lambda *a: None)['pressure'])


def test_a_recorded_run_writes_the_same_bag_bytes_either_way(tmp_path: Path,
        as_bits: Callable[[Any], Any]) -> None:
    """`tbm-sim run` records the compiled loop's samples a block at a time
    (BagWriter.write_blocks): the MCAP file is the Python loop's, byte for byte."""
    bags = []
    for compiled in (1, 0):
        result = api.run_scenario('load-step', 'pid', tmp_path / str(compiled), progress=False,
                                  sensors='realistic', seed=2,
                                  sets=['run.duration=6', f'run.compiled={compiled}'])
        assert result.status == 'complete'
        bags.append(result.bag.read_bytes())
    assert len(bags[0]) > 10_000
    assert bags[0] == bags[1]
