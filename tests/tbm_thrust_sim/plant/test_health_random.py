"""Randomized: parameter sets drawn inside the declared ranges, short runs; every invariant a
published sample violates was reported by the health monitor (none slips through silently).

A seeded generator (numpy), not hypothesis: the draws are reproducible from the seed and the
test needs no shrinking (a failure prints the parameter set).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tbm_thrust_control.params import ZoneParams, check_period
from tbm_thrust_control.spec import InputError, with_overrides
from tbm_thrust_sim.plant.health import HealthParams
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate
from tbm_thrust_sim.scenarios import catalog as scenarios

FIELDS = [f for f in dataclasses.fields(ZoneParams)
          if f.name not in ('substeps', 'stroke_init', 'M')]


def draw(rng: np.random.Generator) -> dict[str, float]:
    """About a third of the plant parameters, log-uniform over wide ranges."""
    over = {}
    for f in FIELDS:
        if rng.random() < 0.35:
            i = f.metadata['info']
            if i.lo > 0 and i.hi / i.lo > 100:
                over[f.name] = float(math.exp(rng.uniform(math.log(i.lo), math.log(i.hi))))
            else:
                over[f.name] = float(rng.uniform(i.lo, i.hi))
    if rng.random() < 0.5:
        over['stroke_init'] = float(rng.uniform(0.0, 1.0))
    return over


def seen(states: list[dict], p: ZoneParams, hp: HealthParams) -> set[str]:
    """Kinds violated by the published samples, computed here from the ratings (not by the
    monitor's code)."""
    pressure = np.array([s['pressure'] for s in states])
    stroke = np.array([s['stroke'] for s in states])
    speed = np.array([s['speed'] for s in states])
    flow = np.array([s['pfcv_flow'] for s in states])
    setting = np.array([s['pprv_pressure'] for s in states])
    kinds = set()
    finite = (np.isfinite(pressure) & np.isfinite(speed) & np.isfinite(flow)
              & np.isfinite(setting))
    if not finite.all():
        kinds.add('non-finite')
    pressure, speed, stroke = pressure[finite], speed[finite], stroke[finite]
    flow, setting = flow[finite], setting[finite]
    if np.any(pressure < -(hp.p_atm - hp.p_vapour)):
        kinds.add('cavitation')
    if np.any((pressure < p.F_f / p.A - hp.p_tol) & (stroke < p.s_max * (1 - 1e-9))):
        kinds.add('jack-pulls')  # a jack on the ring (short of its end stop) pulling
    if np.any(pressure > p.K_sp + p.K_sv / p.K_r + hp.p_tol):
        kinds.add('relief-rating')
    if np.any(pressure > p.P_rated + hp.p_tol):
        kinds.add('cylinder-rating')
    if np.any(np.abs(speed) > (1 + hp.speed_margin) * p.K_sv / p.A):
        kinds.add('speed-capacity')
    if np.any(flow > (1 + hp.valve_margin) * p.K_sv):
        kinds.add('pfcv-rating')
    if np.any(setting > (1 + hp.valve_margin) * p.K_sp):
        kinds.add('pprv-rating')
    return kinds


@pytest.mark.parametrize('controller', ['pid', 'asmc'])
def test_no_violation_goes_unreported(controller: str) -> None:
    rng = np.random.default_rng(13 if controller == 'pid' else 31)
    scenario = scenarios.get('speed-regulation')
    hp = HealthParams()
    accepted = reported = 0
    for _ in range(600):
        over = draw(rng)
        run = RunParams(duration=0.3, publish_rate=1000.0)
        try:
            p = with_overrides(ZoneParams(), over, 'plant.')
            check_period(p, run.control_period, scenario.stroke_init)
            ctrl = build_controller(controller, {}, p, run)
        except InputError:
            continue  # refused up front with one line: fine
        states: list[dict] = []

        def sink(topic: str, msgtype: str, msg: dict, stamp: int,
                 states: list[dict] = states) -> None:
            if topic.endswith('/state'):
                states.append(msg)
        result = simulate(scenario, ctrl, p, run, sink)
        kinds = {v['kind'] for v in result['violations']}
        missing = seen(states, p, hp) - kinds
        assert not missing, f'{missing} not reported for plant overrides {over}'
        accepted += 1
        reported += bool(kinds)
        if accepted >= 25:
            break
    assert accepted >= 25  # enough runs got past the input checks to mean something
    assert reported >= 1  # some draws leave the model: the check is not vacuous
