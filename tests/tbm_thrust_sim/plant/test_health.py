"""The plant's health monitor: each invariant, its report (run.json, /diagnostics, stderr),
--strict, and the cross-parameter ratings checked before a run."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tbm_thrust_control import messages
from tbm_thrust_control.params import BAR, ZoneParams, overshoot
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.analysis.trace import Trace
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.cli import main
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.health import (
    HealthMonitor,
    HealthParams,
    HealthViolationError,
)
from tbm_thrust_sim.plant.shield import ShieldModel, ShieldState, ZoneBank
from tbm_thrust_sim.plant.zone import Ground, ZoneModel, ZoneState
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate
from tbm_thrust_sim.scenarios import catalog as scenarios

# the issue's case: a huge relief gain on a tiny dead volume at the start of the stroke
# drives the chamber below 0 bar (the integrator cannot follow its 1e7 1/s pole); the CLI
# refuses it up front (run.control_period against the chamber's time constant), the library
# runner reports it at run time
BROKEN_PLANT = {'K_r': 1e-6, 'V_dead': 1e-4, 'omega_m': 1e4, 'stroke_init': 0.0}
# accepted by the CLI, outside the model at run time: a 10 ms step the integrator's error
# estimate does not accept
COARSE = ['--set', 'run.control_period=0.01', '--set', 'run.duration=1']
Sunk = list[tuple[str, str, dict, int]]


def monitor(p: ZoneParams | None = None, **kw: Any) -> tuple[HealthMonitor, Sunk]:
    sunk: Sunk = []
    model = ZoneModel(p or ZoneParams(), 1e-3)
    mon = HealthMonitor(model, [2], lambda *a: sunk.append(a), warn=None, **kw)
    return mon, sunk


def state(p: ZoneParams | None = None, **values: float) -> ZoneState:
    p = p or ZoneParams()
    base = {'q1': 0.3 * p.K_sv, 'q1d': 0.0, 'P1': 80 * BAR, 'P1d': 0.0, 'P': 64 * BAR,
            'v': 0.5e-3, 'stroke': 1.2}
    return ZoneState.of(**{**base, **values})


P_ATM = 101325.0  # Pa: the gauge's zero; the oil cavitates near 0 bar absolute


@pytest.mark.parametrize(('values', 'kind', 'limit'), [
    ({'P': -2 * BAR}, 'cavitation', -P_ATM),
    ({'P': 330 * BAR}, 'relief-rating', 325 * BAR + 0.05 * BAR),
    ({'P': 360 * BAR}, 'cylinder-rating', 350 * BAR + 0.05 * BAR),
    ({'stroke': -0.01}, 'stroke-range', 0.0),
    ({'v': 0.02}, 'speed-capacity', 1.5 * ZoneParams().K_sv / ZoneParams().A),
    ({'q1': 1.2 * ZoneParams().K_sv}, 'pfcv-rating', 1.1 * ZoneParams().K_sv),
    ({'P1': 350 * BAR}, 'pprv-rating', 1.1 * ZoneParams().K_sp),
    ({'P': float('nan')}, 'non-finite', float('nan')),
])
def test_each_invariant_is_reported_with_time_value_and_limit(
        values: dict[str, float], kind: str, limit: float) -> None:
    mon, sunk = monitor()
    ok = state()
    mon.after_step(0.5, ok, ok, 0.3, 0.25, Ground(), estimate=False)
    assert mon.summary()['violations'] == []
    bad = state(**values)
    mon.after_step(0.5, ok, bad, 0.3, 0.25, Ground(), estimate=False)
    first = {v['kind']: v for v in mon.summary()['violations']}
    assert kind in first
    v = first[kind]
    assert v['t'] == pytest.approx(0.501)
    assert v['zone'] == 2
    if np.isnan(limit):
        assert np.isnan(v['value'])
    else:
        assert v['limit'] == pytest.approx(limit)
        assert v['value'] == pytest.approx(next(iter(values.values())))
    # one DiagnosticArray at the onset, level ERROR, named after the zone
    diags = [s for s in sunk if s[0] == messages.DIAGNOSTICS]
    assert diags
    status = diags[0][2]['status'][0]
    assert status['level'] == messages.DIAG_ERROR
    assert status['name'] == 'tbm/zone_2/health'
    # the same violation on the next step is counted, not re-announced
    mon.after_step(0.501, bad, bad, 0.3, 0.25, Ground(), estimate=False)
    assert mon.summary()['violation_steps'][kind] == 2
    assert len([s for s in sunk if s[0] == messages.DIAGNOSTICS]) == len(diags)
    assert first[kind]['t'] == pytest.approx(0.501)


def test_strict_raises_at_the_first_violation() -> None:
    mon, _ = monitor(strict=True)
    with pytest.raises(HealthViolationError) as err:
        mon.after_step(0.0, state(), state(P=-2 * BAR), 0.3, 0.25, Ground())
    assert err.value.entry['kind'] == 'cavitation'


def test_cavitation_is_at_the_vapour_pressure_not_at_zero_gauge() -> None:
    """Oil cavitates near 0 bar absolute (its vapour pressure), i.e. at -(p_atm - p_vapour)
    gauge; -0.5 bar gauge is 0.51 bar absolute: no cavitation (but a jack that pulls)."""
    mon, _ = monitor()
    ok = state()
    mon.after_step(0.0, ok, state(P=-0.5 * BAR), 0.3, 0.25, Ground())
    kinds = {v['kind'] for v in mon.summary()['violations']}
    assert 'cavitation' not in kinds
    assert kinds == {'jack-pulls'}
    # the onset follows the parameters: 0.3 bar absolute (gaseous cavitation) flags it
    mon, _ = monitor(params=HealthParams(p_vapour=0.3 * BAR))
    mon.after_step(0.0, ok, state(P=-0.8 * BAR), 0.3, 0.25, Ground())
    first = {v['kind']: v for v in mon.summary()['violations']}
    assert first['cavitation']['limit'] == pytest.approx(-(P_ATM - 0.3 * BAR))
    mon, _ = monitor(params=HealthParams(p_vapour=0.3 * BAR))
    mon.after_step(0.0, ok, state(P=-0.6 * BAR), 0.3, 0.25, Ground())
    assert 'cavitation' not in {v['kind'] for v in mon.summary()['violations']}


def test_a_jack_pulling_on_the_ring_is_reported_with_its_force() -> None:
    """F = A P - F_f < 0 on the ring is a pull the shoe cannot exert: 'jack-pulls', value
    and limit in N (the limit -A p_tol); off the ring (at its end stop) the jack pushes
    nothing, and a pressure within the tolerance is no pull."""
    p = ZoneParams(F_f=5e3)
    hp = HealthParams()
    mon, sunk = monitor(p)
    ok = state(p)
    mon.after_step(0.0, ok, state(p, P=0.9 * p.F_f / p.A), 0.3, 0.25, Ground())
    first = {v['kind']: v for v in mon.summary()['violations']}
    assert set(first) == {'jack-pulls'}
    v = first['jack-pulls']
    assert v['unit'] == 'N'
    assert v['value'] == pytest.approx(-0.1 * p.F_f)
    assert v['limit'] == pytest.approx(-p.A * hp.p_tol)
    assert any('jack force' in s[2]['status'][0]['message'] for s in sunk)
    # within the tolerance: no pull
    mon, _ = monitor()
    mon.after_step(0.0, state(), state(P=-0.5 * hp.p_tol), 0.3, 0.25, Ground())
    assert mon.summary()['violations'] == []
    # the shoe off the ring: nothing to pull on
    off = state(P=-0.5 * BAR)
    off = dataclasses.replace(off, contact=np.zeros_like(off.contact))
    mon, _ = monitor()
    mon.after_step(0.0, state(), off, 0.3, 0.25, Ground())
    assert mon.summary()['violations'] == []


def test_step_doubling_flags_an_integrator_that_cannot_follow() -> None:
    ground = Ground()
    # healthy: the default plant in smooth motion (estimate well below the tolerance)
    p = ZoneParams()
    mon, _ = monitor(p)
    model = ZoneModel(p, 1e-3)
    x = state(p)
    for n in range(50):
        nxt = model.step(x, 0.3, 0.25, ground, n * 1e-3)
        mon.after_step(n * 1e-3, x, nxt, 0.3, 0.25, ground, estimate=True)
        x = nxt
    assert mon.summary()['violations'] == []
    assert 0.0 < mon.max_error < 0.1 * HealthParams().err_p
    # the issue's plant: the relief's pole at 1.7e7 1/s with 1 ms steps
    bad = dataclasses.replace(p, K_r=1e-6, V_dead=1e-4, omega_m=1e4)
    mon, _ = monitor(bad)
    model = ZoneModel(bad, 1e-3)
    x = state(bad, P=60 * BAR, stroke=0.0, P1=0.0, v=0.0)
    for n in range(20):
        nxt = model.step(x, 0.3, 0.1, ground, n * 1e-3)
        mon.after_step(n * 1e-3, x, nxt, 0.3, 0.1, ground, estimate=True)
        x = nxt
    kinds = {v['kind'] for v in mon.summary()['violations']}
    assert 'integrator-error' in kinds


def test_shield_monitor_names_the_zone() -> None:
    att = AttitudeParams()
    model = ShieldModel(ZoneParams(), att, 1e-3)
    sunk: Sunk = []
    mon = HealthMonitor(model, [0, 1, 2, 3], lambda *a: sunk.append(a), warn=None)
    x = model.initial_state()
    mon.after_step(0.0, x, x, [0.0] * 4, [0.0] * 4, [Ground()] * 4, estimate=True)
    assert mon.summary()['violations'] == []
    Z = x.machine.Z.copy()
    Z[3, 4] = 400 * BAR  # zone 3 (left) above both ratings
    bad = ShieldState(machine=dataclasses.replace(x.machine, Z=Z))
    mon.after_step(0.0, x, bad, [0.0] * 4, [0.0] * 4, [Ground()] * 4)
    first = {v['kind']: v for v in mon.summary()['violations']}
    assert first['cylinder-rating']['zone'] == 3
    assert first['relief-rating']['value'] == 400 * BAR


def test_issue_case_reports_cavitation(capsys: pytest.CaptureFixture[str]) -> None:
    plant = ZoneParams(**BROKEN_PLANT)
    run = RunParams(duration=1.0, publish_rate=1000.0)
    trace = Trace()
    result = simulate(scenarios.get('speed-regulation'),
                      build_controller('pid', {}, plant, run), plant, run, trace)
    first = {v['kind']: v for v in result['violations']}
    assert first['cavitation']['value'] < first['cavitation']['limit'] < 0.0
    assert 0.0 < first['cavitation']['t'] <= 1.0
    assert 'integrator-error' in first
    assert 'cavitation' in capsys.readouterr().err
    # the recorded pressure really went below 0 (the report is not a false alarm)
    assert float(np.min(trace.record().pressure)) < first['cavitation']['limit']


def test_coarse_run_is_complete_with_violations(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'coarse'
    assert main(['run', 'speed-regulation', '--out', str(out), '--quiet', *COARSE]) == 0
    err = capsys.readouterr().err
    assert 'tbm-sim: warning:' in err
    assert 'integrator-error' in err
    info = json.loads((out / 'run.json').read_text())
    assert info['status'] == 'complete-with-violations'
    first = info['violations'][0]
    assert first['kind'] == 'integrator-error'
    assert first['value'] > first['limit'] > 0.0
    assert 0.0 < first['t'] <= 1.0
    assert info['t_reached'] == pytest.approx(1.0)
    assert info['parameters']['health'] == dataclasses.asdict(HealthParams())
    with bag.BagReader(out / 'speed-regulation.mcap') as reader:
        diags = list(reader.messages([messages.DIAGNOSTICS]))
    assert diags
    assert {s.name for d in diags for s in d.msg.status} == {'tbm/zone_0/health'}


def test_strict_stops_the_run_with_exit_3(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'strict'
    assert main(['run', 'speed-regulation', '--out', str(out), '--quiet', '--strict',
                 *COARSE]) == 3
    info = json.loads((out / 'run.json').read_text())
    assert info['status'] == 'stopped-on-violation'
    assert len(info['violations']) == 1
    assert info['t_reached'] == pytest.approx(info['violations'][0]['t'])
    assert info['t_reached'] < 1.0
    with bag.BagReader(out / 'speed-regulation.mcap') as reader:  # closed properly
        assert any(True for _ in reader.messages(['/tbm/zone_0/state']))


def test_a_healthy_run_is_complete(tmp_path: Path) -> None:
    out = tmp_path / 'ok'
    assert main(['run', 'load-step', '--out', str(out), '--quiet', '--strict',
                 '--set', 'run.duration=2']) == 0
    info = json.loads((out / 'run.json').read_text())
    assert info['status'] == 'complete'
    assert info['violations'] == []
    assert 0.0 < info['max_integrator_error_pa'] < HealthParams().err_p


@pytest.mark.parametrize(('override', 'field'), [
    ({'K_sv': 1.0}, 'plant.K_sv = 1 m^3/s'),
    ({'zeta_m': 0.05}, 'plant.zeta_m = 0.05'),
    ({'P_init': 1e9}, 'plant.P_init = 10000 bar'),
    ({'K_sp': 400 * BAR}, 'plant.K_sp = 400 bar'),
])
def test_ratings_are_input_errors(override: dict[str, float], field: str) -> None:
    with pytest.raises(InputError, match='allowed') as err:
        ZoneParams(**override)
    assert str(err.value).startswith(field)
    assert '\n' not in str(err.value)


def test_rating_bounds_are_tight() -> None:
    """The allowed bound printed for zeta_m is the one the check accepts."""
    with pytest.raises(InputError) as err:
        ZoneParams(zeta_m=0.3)
    zeta = float(str(err.value).split('zeta_m >= ')[1].split()[0])
    ZoneParams(zeta_m=zeta)  # accepted
    p = ZoneParams(zeta_m=zeta)
    peak = p.K_sp * (1 + overshoot(zeta)) + p.K_sv * (1 + overshoot(p.zeta_n)) / p.K_r
    assert peak <= p.P_rated


def test_zone_bank_monitor_as_the_plant_node_uses_it() -> None:
    """The plant node's zone scenarios step a ZoneBank (four benches) and call the monitor
    the same way (nodes/plant_node.py)."""
    p = ZoneParams()
    bank = ZoneBank(p, 1e-3)
    sunk: Sunk = []
    mon = HealthMonitor(bank, [0, 1, 2, 3], lambda *a: sunk.append(a), warn=None)
    x = bank.initial_state()
    grounds = (Ground(),) * 4
    u1, u2 = [0.3, 0.3, 0.3, 1.0], [0.25, 0.25, 0.25, 0.25]
    for n in range(200):
        nxt = bank.step(x, u1, u2, grounds, n * 1e-3)
        mon.after_step(n * 1e-3, x, nxt, u1, u2, grounds, estimate=n % 10 == 0)
        x = nxt
    assert mon.summary()['violations'] == []
    assert mon.max_error > 0.0
    X = x.x.copy()
    X[1, 4] = -2 * BAR
    mon.after_step(0.2, x, dataclasses.replace(x, x=X), u1, u2, grounds)
    assert [(v['kind'], v['zone']) for v in mon.summary()['violations']] == [
        ('cavitation', 1), ('jack-pulls', 1)]


@pytest.mark.parametrize('scenario', ['speed-regulation', 'attitude-rectification-zones'])
def test_the_compiled_runs_report_a_pulling_jack(tmp_path: Path, scenario: str) -> None:
    """Seal friction F_f > A P at the start from rest: the model's jack force A P - F_f is a
    pull on the ring; the bench's and the shield's compiled loops hand it to the monitor."""
    out = tmp_path / 'ff'
    assert main(['run', scenario, '--out', str(out), '--quiet', '--set', 'run.duration=0.5',
                 '--set', 'plant.F_f=10000']) == 0
    info = json.loads((out / 'run.json').read_text())
    first = {v['kind']: v for v in info['violations']}
    assert 'jack-pulls' in first
    assert first['jack-pulls']['value'] < first['jack-pulls']['limit'] < 0.0
    assert first['jack-pulls']['unit'] == 'N'
    assert 'cavitation' not in first
