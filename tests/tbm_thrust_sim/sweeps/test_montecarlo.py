"""A batch member equals the single run with the same parameters, sample by sample."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.analysis.trace import Trace
from tbm_thrust_sim.running import zone_runner as runner
from tbm_thrust_sim.scenarios import catalog as scenarios
from tbm_thrust_sim.sweeps import montecarlo


@pytest.mark.parametrize('controller', ['pid', 'asmc'])
def test_member_equals_single_run(controller: str) -> None:
    scen = scenarios.compressed(scenarios.get('load-step'), 5.0)
    nominal = ZoneParams()
    vary = montecarlo.parse_vary(['plant.V_dead=±30%', 'plant.E=±20%', 'plant.omega_n=±20%'])
    plants, factors = montecarlo.members(4, vary, seed=3, plant=nominal)
    assert len({p.V_dead for p in plants}) == 4  # the members really differ
    run = runner.RunParams()
    records = montecarlo.simulate_batch(scen, controller, {}, plants, factors, run, nominal)
    for k in (0, 2):
        ctrl = runner.build_controller(controller, {}, nominal, run)
        trace = Trace()
        runner.simulate(scen, ctrl, plants[k], run, trace)
        single = trace.record()
        np.testing.assert_allclose(records[k].speed, single.speed, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(records[k].pressure, single.pressure, rtol=1e-12)
    assert not np.allclose(records[0].pressure, records[2].pressure)


def test_ground_variation_and_summary() -> None:
    scen = scenarios.compressed(scenarios.get('load-step'), 5.0)
    vary = montecarlo.parse_vary(['ground.b=±10%'])
    plants, factors = montecarlo.members(5, vary, seed=1, plant=ZoneParams())
    assert np.all((factors[:, 1] >= 0.9) & (factors[:, 1] <= 1.1))
    records = montecarlo.simulate_batch(scen, 'pid', {}, plants, factors, runner.RunParams(),
                                        ZoneParams())
    s = montecarlo.summary(records)
    first = s['pressure'][0]['settling_time']
    assert first['n'] + first['not_settled'] == 5
    # the load pressure (a v + b)/A differs between members by the spread of b
    late = [r.pressure[-1] for r in records]
    assert np.ptp(late) > 0.05 * 100e3 / (np.pi / 4 * 0.2**2)


@pytest.mark.parametrize('text', ['plant.V_dead=20', 'plant.nope=±5%', 'ground.c=±5%',
                                  'plant.V_dead=±150%'])
def test_bad_vary_is_an_input_error(text: str) -> None:
    with pytest.raises(InputError, match='--vary'):
        montecarlo.parse_vary([text])


def test_members_are_reproducible() -> None:
    vary = {('plant', 'V_dead'): 0.2}
    a, _ = montecarlo.members(3, vary, seed=9, plant=ZoneParams())
    b, _ = montecarlo.members(3, vary, seed=9, plant=ZoneParams())
    assert [dataclasses.asdict(p) for p in a] == [dataclasses.asdict(p) for p in b]


def test_pressure_margin_is_the_set_point_minus_the_load_line() -> None:
    """P_sp - (a v + b)/A per member and segment: 64 bar - (2e8 * 0.5e-3 + 1e5)/A for the
    nominal member of load-step's first segment; a larger b lowers it by db/A."""
    sc = scenarios.get('load-step')
    p = ZoneParams()
    factors = np.array([[1.0, 1.0, 1.0], [1.0, 1.2, 1.0]])
    m = montecarlo.pressure_margins(sc, [p, p], factors)
    assert m.shape == (2, 3)
    assert m[0, 0] == pytest.approx(64e5 - (2e8 * 0.5e-3 + 1e5) / p.A)
    assert m[0, 0] - m[1, 0] == pytest.approx(0.2 * 1e5 / p.A)
    assert m[0, 1] == pytest.approx(74e5 - (2e8 * 0.5e-3 + 1.3e5) / p.A)


def test_montecarlo_writes_one_row_per_member(tmp_path: Path) -> None:
    import csv
    out = tmp_path / 'mc'
    montecarlo.run_montecarlo('load-step', 'pid', 3, ['plant.A=±10%', 'ground.b=±10%'], 5,
                              out, sets=['run.duration=60'], sensors='realistic')
    rows = list(csv.DictReader((out / 'runs.csv').open()))
    assert [r['member'] for r in rows] == ['0', '1', '2']
    assert {'plant.A', 'ground.b_factor', 'pressure_margin_Pa_0', 'speed_settling_s_1'} <= set(
        rows[0])
    plants, _ = montecarlo.members(3, montecarlo.parse_vary(
        ['plant.A=±10%', 'ground.b=±10%']), 5, ZoneParams())
    assert [float(r['plant.A']) for r in rows] == [p.A for p in plants]
    import json
    result = json.loads((out / 'montecarlo.json').read_text())
    assert result['sensors']['preset'] == 'realistic'
    feas = result['speed_where_feasible']
    assert all(s['members'] + s['pressure_limited'] == 3 for s in feas)


@pytest.mark.parametrize('err_p', [1e-3, 5e3])
def test_members_are_checked_like_a_single_run(err_p: float) -> None:
    """The batch's health monitor finds in each member the kinds of violation the single
    run's monitor finds (a tight integrator tolerance: every member; the default: none)."""
    from tbm_thrust_sim.plant.health import HealthMonitor, HealthParams
    scen = scenarios.compressed(scenarios.get('load-step'), 2.0)
    nominal = ZoneParams()
    hp = HealthParams(err_p=err_p, err_rel=0.0 if err_p < 1 else 1e-3)
    plants, factors = montecarlo.members(3, montecarlo.parse_vary(['plant.E=±30%']), 1,
                                         nominal)
    run = runner.RunParams()
    records = montecarlo.simulate_batch(scen, 'pid', {}, plants, factors, run, nominal,
                                        health=hp)
    for k, rec in enumerate(records):
        mon = HealthMonitor(runner.zone_model(plants[k], run), [0], lambda *a: None,
                            params=hp, warn=None)
        runner.simulate(scen, runner.build_controller('pid', {}, nominal, run), plants[k],
                        run, lambda *a: None, health=mon)
        assert rec.violations == tuple(sorted(mon.kinds_by_zone.get(0, ())))
    assert all(r.violations for r in records) == (err_p < 1)
