"""The defects a hostile new user found (issue 13's list), each tried as that user would."""

from __future__ import annotations

import datetime
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_control import messages as m
from tbm_thrust_control.metrics import segment_metrics
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim import api
from tbm_thrust_sim.bags import bag, runinfo
from tbm_thrust_sim.cli import main
from tbm_thrust_sim.plant.zone import ZoneOutputs
from tbm_thrust_sim.reports import paper000 as report_paper000
from tbm_thrust_sim.reports import paper001 as report_paper001
from tbm_thrust_sim.sweeps.montecarlo import parse_vary

_VENV_TBM_SIM = Path(sys.executable).with_name('tbm-sim')
TBM_SIM = str(_VENV_TBM_SIM) if _VENV_TBM_SIM.exists() else (shutil.which('tbm-sim') or 'tbm-sim')


def error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith('tbm-sim: error: ')
    return err[0]


# -- 1. physically wrong input, now refused up front ------------------------------------------

@pytest.mark.parametrize(('sets', 'expected'), [
    (['plant.K_sv=1'], 'plant.K_sv = 1 m^3/s'),
    (['plant.zeta_m=0.05'], 'plant.zeta_m = 0.05'),
    (['plant.P_init=1e9'], 'plant.P_init = 10000 bar'),
    (['run.control_period=0.1', 'run.publish_rate=10'],
     'run.control_period = 0.1 s is longer than the PPRV time constant'),
    (['plant.omega_m=10000'], 'longer than the PPRV time constant'),
    (['plant.K_r=1e-6', 'plant.V_dead=1e-4', 'plant.stroke_init=0'],
     'longer than the chamber time constant'),
])
def test_rating_and_period_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                  sets: list[str], expected: str) -> None:
    argv = ['run', 'speed-regulation', '--out', str(tmp_path / 'r')]
    for s in sets:
        argv += ['--set', s]
    line = error_line(capsys, argv)
    assert expected in line
    assert 'allowed' in line
    assert not (tmp_path / 'r').exists()


def test_allocation_p_min_above_p_max(capsys: pytest.CaptureFixture[str],
                                      tmp_path: Path) -> None:
    line = error_line(capsys, ['run', 'attitude-rectification', '--out', str(tmp_path / 'r'),
                               '--set', 'allocation.p_min=4e7'])
    assert 'allocation.p_min' in line


# -- 2. report verdicts on runs too short to judge --------------------------------------------

@pytest.mark.parametrize('duration', ['0', '0.01', '-5', 'nan'])
def test_report_duration_too_short(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                   duration: str) -> None:
    line = error_line(capsys, ['report', 'paper-001', '--out', str(tmp_path / 'r'),
                               '--duration', duration])
    assert '--duration' in line
    assert not (tmp_path / 'r').exists()


def _fake_results(duration: float) -> dict:
    plane = {'low': -1e-5, 'high': 1e-5, 'peak_to_peak': 2e-5, 'rms': 5e-6, 'transient': 1.0,
             'peak_initial': 1e-4, 'frequency': 1.59, 'explained': True}
    return {'zones pid+smc': {'duration': duration, 'events': [],
                              'attitude': {'pitch': dict(plane), 'yaw': dict(plane)}}}


def test_report_gives_no_verdict_on_a_short_run() -> None:
    short = report_paper001.render(_fake_results(60.0), 0.03)
    assert 'No verdict' in short
    assert '**met**' not in short
    assert 'over 1.0 min' in short
    full = report_paper001.render(_fake_results(3600.0), 0.03)
    assert '**met**' in full
    assert 'No verdict' not in full


# -- 3. Ctrl-C in reports, orphan workers -----------------------------------------------------

def test_an_interrupted_sub_run_interrupts_the_report(monkeypatch: pytest.MonkeyPatch,
                                                      tmp_path: Path) -> None:
    def interrupted(*args: object, **kw: object) -> api.RunResult:
        return api.RunResult(bag=tmp_path / 'x.mcap', run_json=tmp_path / 'run.json',
                             status='interrupted')
    monkeypatch.setattr(report_paper000.session, 'run_scenario', interrupted)
    with pytest.raises(KeyboardInterrupt):
        report_paper000._run(tmp_path, 'load-step', 'pid')


def test_a_worker_whose_parent_died_interrupts_itself(tmp_path: Path) -> None:
    # parent pid 1 is not the worker's parent: the watch sees a dead parent at once
    code = ('import time\nfrom tbm_thrust_sim import api\napi.worker_init(-1)\n'
            'try:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    print("interrupted")\n')
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=30)
    assert done.stdout.strip() == 'interrupted'
    assert time.monotonic() - t0 < 20


def test_report_refuses_an_earlier_report(capsys: pytest.CaptureFixture[str],
                                          tmp_path: Path) -> None:
    out = tmp_path / 'rep'
    (out / 'runs').mkdir(parents=True)
    (out / 'report.md').write_text('earlier')
    line = error_line(capsys, ['report', 'paper-000', '--out', str(out)])
    assert 'already holds a report' in line
    assert (out / 'report.md').read_text() == 'earlier'


# -- 4. tracebacks instead of the one-line error ----------------------------------------------

@pytest.mark.parametrize('bad', [float('nan'), float('inf'), -float('inf')])
def test_analyze_non_finite_samples(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                    bad: float) -> None:
    with bag.BagWriter(tmp_path / 'x.mcap') as w:
        for n in range(100):
            stamp = n * 10_000_000
            y = ZoneOutputs(pressure=bad if n == 50 else 64e5, speed=5e-4, stroke=1.2,
                            pfcv_flow=1e-4, pprv_flow=0.0, pprv_pressure=8e6,
                            load_force=2e5, pfcv_flow_rate=0.0, pprv_pressure_rate=0.0)
            w.write(m.zone_topic(0, 'state'), m.ZONE_STATE, m.zone_state(stamp, 0, y), stamp)
            sp = m.zone_setpoint(stamp, 0, type('S', (), {'speed': 5e-4, 'pressure': 64e5}))
            w.write(m.zone_topic(0, 'setpoint'), m.ZONE_SETPOINT, sp, stamp)
    line = error_line(capsys, ['analyze', str(tmp_path / 'x.mcap')])
    assert '/tbm/zone_0/state pressure' in line
    assert 't = 0.5 s' in line


def test_montecarlo_negative_seed(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    line = error_line(capsys, ['montecarlo', 'load-step', '--runs', '2', '--seed', '-1',
                               '--vary', 'plant.V_dead=±10%', '--out', str(tmp_path / 'mc')])
    assert '--seed -1' in line


def test_broken_pipe_is_quiet() -> None:
    proc = subprocess.Popen([TBM_SIM, 'controllers', '--params'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    assert proc.stdout is not None
    proc.stdout.readline()
    proc.stdout.close()  # `| head -1`
    _, err = proc.communicate(timeout=60)
    assert b'Traceback' not in err
    assert b'Exception ignored' not in err


# -- 5. stale or overwritten results ----------------------------------------------------------

def test_overwrite_with_another_scenario_leaves_one_bag(tmp_path: Path) -> None:
    out = tmp_path / 'r'
    assert main(['run', 'load-step', '--out', str(out), '--quiet',
                 '--set', 'run.duration=0.5']) == 0
    assert main(['run', 'speed-regulation', '--out', str(out), '--quiet', '--overwrite',
                 '--set', 'run.duration=0.5']) == 0
    assert sorted(p.name for p in out.glob('*.mcap')) == ['speed-regulation.mcap']
    assert main(['analyze', str(out), '--json']) == 0


def test_montecarlo_refuses_an_earlier_result(capsys: pytest.CaptureFixture[str],
                                              tmp_path: Path) -> None:
    out = tmp_path / 'mc'
    out.mkdir()
    (out / 'montecarlo.json').write_text('{"earlier": true}')
    line = error_line(capsys, ['montecarlo', 'load-step', '--runs', '2', '--vary',
                               'plant.V_dead=±10%', '--out', str(out)])
    assert 'already holds a result (montecarlo.json)' in line
    assert json.loads((out / 'montecarlo.json').read_text()) == {'earlier': True}


# -- 6. --vary --------------------------------------------------------------------------------

@pytest.mark.parametrize(('items', 'expected'), [
    (['plant.V_dead=±-20%'], 'expected plant.<name>=±P%'),
    (['plant.V_dead=20%'], 'expected plant.<name>=±P%'),
    (['plant.V_dead=±10%', 'plant.V_dead=±20%'], 'varied twice'),
])
def test_vary_parsing(items: list[str], expected: str) -> None:
    with pytest.raises(InputError, match='--vary') as err:
        parse_vary(items)
    assert expected in str(err.value)


def test_vary_accepts_plus_minus_spellings() -> None:
    assert parse_vary(['plant.V_dead=+-20%', 'ground.b=±5%']) == {
        ('plant', 'V_dead'): 0.2, ('ground', 'b'): 0.05}


# -- 7. run.json: inputs, time reached, heartbeat, died ---------------------------------------

def test_run_json_holds_the_inputs_and_the_time_reached(tmp_path: Path) -> None:
    out = tmp_path / 'r'
    assert main(['run', 'load-step', '--out', str(out), '--quiet',
                 '--set', 'run.duration=0.5']) == 0
    info = json.loads((out / 'run.json').read_text())
    segs = info['scenario_data']['segments']
    assert [s['t_start'] for s in segs] == [0.0, 50.0, 100.0]
    assert segs[1]['ground']['b'] == 130e3
    assert info['t_reached'] == pytest.approx(0.5)
    assert info['writer']['pid'] > 0
    assert 'heartbeat' in info
    assert runinfo.read_status(out)['status'] == 'complete'  # type: ignore[index]


def test_stale_heartbeat_reads_as_died(tmp_path: Path) -> None:
    old = datetime.datetime(2020, 1, 1, tzinfo=datetime.UTC)
    info = {'status': 'running', 'heartbeat': old.isoformat(), 't_reached': 12.0,
            'writer': {'pid': 1, 'host': 'elsewhere'}}
    runinfo.write_json(tmp_path / 'run.json', info)
    status = runinfo.read_status(tmp_path)
    assert status is not None
    assert status['status'] == 'died'
    # a fresh heartbeat from another host is still running
    runinfo.write_json(tmp_path / 'run.json', {**info, 'heartbeat': runinfo.now_iso()})
    assert runinfo.read_status(tmp_path)['status'] == 'running'  # type: ignore[index]


def test_heartbeat_rewrites_run_json(tmp_path: Path) -> None:
    sunk: list[int] = []
    info: dict = {'status': 'running'}
    beat = runinfo.Heartbeat(tmp_path / 'run.json', info, lambda *a: sunk.append(a[3]),
                             every=0.0)
    beat.sink('/x', 't', {}, 2_500_000_000)
    assert sunk == [2_500_000_000]
    assert json.loads((tmp_path / 'run.json').read_text())['t_reached'] == 2.5


# -- 8. help and output -----------------------------------------------------------------------

def test_analyze_states_units_and_band(capsys: pytest.CaptureFixture[str],
                                       tmp_path: Path) -> None:
    out = tmp_path / 'r'
    assert main(['run', 'load-step', '--out', str(out), '--quiet',
                 '--set', 'run.duration=1']) == 0
    capsys.readouterr()
    assert main(['analyze', str(out)]) == 0
    text = capsys.readouterr().out
    assert '±2 %' in text
    assert 'bar·s IAE' in text
    assert 'mm/s·s IAE' in text
    assert 'run: complete' in text


def test_settling_of_an_oscillation_is_not_the_end_of_the_run() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    y = 1.0 + 0.5 * np.cos(2 * np.pi * 0.5 * t) * (t < 9.6)  # inside only for the last 0.4 s
    seg = segment_metrics(t, y, np.ones_like(t))[0]
    assert seg.settling_time is None
    y2 = 1.0 + 0.5 * np.cos(2 * np.pi * 0.5 * t) * (t < 5.0)  # inside for the last half
    assert segment_metrics(t, y2, np.ones_like(t))[0].settling_time == pytest.approx(5.0)


@pytest.mark.parametrize('group', ['attitude.', 'attitude_controller.', 'allocation.',
                                   'ground.', 'health.'])
def test_controllers_params_lists_every_group(capsys: pytest.CaptureFixture[str],
                                              group: str) -> None:
    assert main(['controllers', '--params']) == 0
    assert f'    {group}' in capsys.readouterr().out
