"""Issue 25, second half: the newer features tried as a hostile new user would (one line for
each mistake, naming the item; no traceback; nothing listed that does not work)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.cli import main
from tbm_thrust_sim.running import runsetup
from tbm_thrust_sim.sweeps import montecarlo, montecarlo_shield


def error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith('tbm-sim: error: ')
    assert 'usage:' not in captured.out + captured.err
    return err[0]


# -- 15. argparse's own errors: one line naming the item --------------------------------------

@pytest.mark.parametrize(('argv', 'expected'), [
    (['run', 'load-step', '--swap', '-1=asmc'], "--swap '-1=asmc': time = -1"),
    (['run', 'load-step', '--set', '-1=2'], "--set '-1=2'"),
    (['montecarlo', 'load-step', '--runs', '2.5'], "--runs: '2.5' is not a whole number"),
    (['run', 'load-step', '--seed', '1.5'], "--seed: '1.5' is not a whole number"),
    (['montecarlo', 'load-step', '--seed', 'x'], "--seed: 'x' is not a whole number"),
    (['report', 'paper-000'], 'required: --out'),
    (['run', 'load-step', '--bogus'], 'unknown option or argument: --bogus'),
    (['frobnicate'], "invalid choice: 'frobnicate'"),
    (['report', 'paper-9', '--out', 'x'], "invalid choice: 'paper-9'"),
])
def test_argparse_errors_are_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch, argv: list[str],
                                      expected: str) -> None:
    monkeypatch.chdir(tmp_path)
    assert expected in error_line(capsys, argv)
    assert not any(tmp_path.iterdir())


def test_help_still_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['run', '--help']) == 0
    assert '--swap' in capsys.readouterr().out


# -- 13. an unknown attitude controller on zone scenarios -------------------------------------

@pytest.mark.parametrize('command', ['run', 'montecarlo'])
def test_unknown_attitude_controller_on_a_zone_scenario(capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path, command: str) -> None:
    line = error_line(capsys, [command, 'load-step', '--attitude-controller', 'lqr',
                               '--out', str(tmp_path / 'r')])
    assert "unknown attitude controller 'lqr'; allowed: pid, smc" in line
    assert not (tmp_path / 'r').exists()


# -- 16. misleading answers --------------------------------------------------------------------

def test_unknown_scenario_lists_the_drives(capsys: pytest.CaptureFixture[str]) -> None:
    line = error_line(capsys, ['run', 'no-such'])
    for name in ('drive-s-curve', 'drive-sag', 'load-step'):
        assert name in line


def test_montecarlo_of_a_drive_says_so(capsys: pytest.CaptureFixture[str],
                                       tmp_path: Path) -> None:
    line = error_line(capsys, ['montecarlo', 'drive-sag', '--out', str(tmp_path / 'r')])
    assert 'montecarlo drive-sag: a drive' in line


def test_the_same_set_key_twice_is_refused(capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path) -> None:
    line = error_line(capsys, ['run', 'load-step', '--out', str(tmp_path / 'r'),
                               '--set', 'plant.V_dead=0.005', '--set', 'plant.V_dead=0.006'])
    assert '--set plant.V_dead: given twice' in line
    assert not (tmp_path / 'r').exists()


def test_vary_spellings_resume_alike() -> None:
    a = montecarlo_shield._definition('attitude-rectification-zones', 'pid', 'smc', 3,
                                      ['attitude.k0=±30%'], 0, [], 'ideal')
    for spelling in ('attitude.k0=+-30%', 'attitude.k0=+/-30%', 'attitude.k0 = ±30.0%'):
        b = montecarlo_shield._definition('attitude-rectification-zones', 'pid', 'smc', 3,
                                          [spelling], 0, [], 'ideal')
        assert a == b, spelling
    assert montecarlo.parse_vary(['plant.V_dead=+-30%']) == montecarlo.parse_vary(
        ['plant.V_dead=±30%'])


@pytest.mark.parametrize('spread', ['99.5', '99.01', '100'])
def test_a_spread_above_99_percent_is_refused(spread: str) -> None:
    with pytest.raises(InputError, match=r'0 \.\. 99 %'):
        montecarlo.parse_vary([f'plant.V_dead=±{spread}%'])
    assert montecarlo.parse_vary(['plant.V_dead=±99%']) == {('plant', 'V_dead'): 0.99}


@pytest.mark.parametrize('kind', ['file', 'result', 'unfinished'])
def test_a_montecarlo_out_mistake_comes_before_the_members(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch,
                                                           kind: str) -> None:
    out = tmp_path / 'mc'
    if kind == 'file':
        out.write_text('a file')
    else:
        out.mkdir()
        if kind == 'result':
            (out / 'montecarlo.json').write_text('{}')
        else:
            (out / montecarlo_shield.MEMBERS).write_text(json.dumps({'sweep': {'runs': 50}})
                                                          + '\n')
    calls: list[str] = []
    real = runsetup.prepare

    def counting(*args: object, **kw: object) -> runsetup.RunSetup:
        calls.append('prepare')
        return real(*args, **kw)  # type: ignore[arg-type]
    monkeypatch.setattr(montecarlo_shield.runsetup, 'prepare', counting)
    with pytest.raises(InputError, match='--out'):
        montecarlo_shield.run_montecarlo_shield('attitude-rectification-zones', 'pid', 'smc',
                                                50, ['plant.V_dead=±20%'], 0, out,
                                                sets=['run.duration=2'])
    assert len(calls) <= 1  # the base setup only, not the 50 members


# -- 5. short shield bags (an early --strict stop): an analysis or one line why not ----------

@pytest.fixture(scope='module')
def short_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from tbm_thrust_sim import api
    out = {}
    for name, duration in (('one', '0.02'), ('two', '0.15')):
        run = tmp_path_factory.mktemp(name) / 'r'
        api.run_scenario('attitude-rectification-zones', 'pid', run, progress=False,
                         sets=[f'run.duration={duration}'])
        out[name] = run
    strict = tmp_path_factory.mktemp('strict') / 'r'  # stopped at t = 1 ms (jack-pulls)
    result = api.run_scenario('attitude-rectification-zones', 'pid', strict, progress=False,
                              strict=True, sets=['health.p_tol=0'])
    assert result.status == 'stopped-on-violation'
    out['strict'] = strict
    return out


@pytest.mark.parametrize('which', ['one', 'strict'])
@pytest.mark.parametrize('command', ['analyze', 'plot'])
def test_a_one_sample_shield_bag_is_one_line(capsys: pytest.CaptureFixture[str],
                                             short_runs: dict[str, Path], command: str,
                                             which: str) -> None:
    line = error_line(capsys, [command, str(short_runs[which])])
    assert '1 /tbm/attitude sample(s): too short to analyse' in line
    assert not list(short_runs[which].glob('*.png'))


def test_a_two_sample_shield_bag_is_analysed(capsys: pytest.CaptureFixture[str],
                                             short_runs: dict[str, Path]) -> None:
    assert main(['analyze', str(short_runs['two']), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['duration'] == pytest.approx(0.1)
    assert main(['plot', str(short_runs['two'])]) == 0
    assert len(list(short_runs['two'].glob('*.png'))) == 2


def test_a_one_sample_zone_bag_is_one_line(capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path) -> None:
    from tbm_thrust_sim import api
    api.run_scenario('load-step', 'pid', tmp_path / 'r', progress=False,
                     sets=['run.duration=0.005'])
    assert 'too short to analyse' in error_line(capsys, ['analyze', str(tmp_path / 'r')])


# -- 9. a foreign bag whose topic has another type ---------------------------------------------

@pytest.mark.parametrize('topic', ['/tbm/zone_0/state', '/tbm/zone_0/setpoint',
                                   '/tbm/attitude'])
def test_a_foreign_type_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                    topic: str) -> None:
    from mcap_ros2.writer import Writer
    path = tmp_path / 'foreign.mcap'
    with path.open('wb') as f:
        writer = Writer(f)
        schema = writer.register_msgdef('std_msgs/msg/String', 'string data')
        for k in range(5):
            writer.write_message(topic, schema, {'data': f'hello {k}'}, log_time=k * 10**8)
        writer.finish()
    line = error_line(capsys, ['analyze', str(path)])
    expected = {'/tbm/attitude': 'ShieldAttitude', '/tbm/zone_0/state': 'ZoneState',
                '/tbm/zone_0/setpoint': 'ZoneSetpoint'}[topic]
    assert f'{topic} has type std_msgs/msg/String; expected tbm_thrust_msgs/msg/{expected}' \
        in line


# -- 16. a truncated bag's error cites the option, and does not guess "interrupted" ------------

def test_a_truncated_bag_cites_the_option(capsys: pytest.CaptureFixture[str],
                                          short_runs: dict[str, Path], tmp_path: Path) -> None:
    whole = next(short_runs['two'].glob('*.mcap')).read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(whole[:len(whole) // 2])
    line = error_line(capsys, ['analyze', str(cut)])
    assert '--allow-truncated' in line
    assert 'allow_truncated=True' not in line
    assert 'interrupted' not in line
    assert 'still being written' in line


# -- 12. a controller swapped in can be tuned; its parameters are in run.json -----------------

def test_a_swapped_in_controller_is_tuned_and_recorded(capsys: pytest.CaptureFixture[str],
                                                       tmp_path: Path) -> None:
    assert main(['run', 'speed-regulation', '--out', str(tmp_path / 'r'), '--quiet',
                 '--swap', '0.5=asmc', '--set', 'controller.h1=500', '--set',
                 'controller.speed_kp=2e-4', '--set', 'run.duration=1']) == 0
    info = json.loads((tmp_path / 'r' / 'run.json').read_text())
    assert 'h1' not in info['parameters']['controller']  # pid's: the first controller
    assert info['parameters']['controller']['speed_kp'] == 2e-4
    assert info['swaps'][0]['controller'] == 'asmc'
    assert info['swaps'][0]['parameters']['h1'] == 500.0
    assert info['swaps'][0]['parameters']['c_s'] > 0  # the whole set, not only the override


@pytest.mark.parametrize(('argv', 'expected'), [
    (['--set', 'controller.h1=500'], "unknown parameter controller.h1 (controllers of this "
                                     "run: pid)"),
    (['--swap', '0.5=asmc', '--set', 'controller.nope=1'],
     'unknown parameter controller.nope (controllers of this run: pid, asmc)'),
    (['--swap', '0.5=asmc', '--set', 'controller.h1=-5'], 'controller.h1 = -5 is out of range'),
])
def test_swapped_in_parameters_are_checked_first(capsys: pytest.CaptureFixture[str],
                                                 tmp_path: Path, argv: list[str],
                                                 expected: str) -> None:
    line = error_line(capsys, ['run', 'speed-regulation', '--out', str(tmp_path / 'r'),
                               '--set', 'run.duration=1', *argv])
    assert expected in line
    assert not (tmp_path / 'r').exists()


def test_a_swapped_in_attitude_controller_is_tuned(tmp_path: Path) -> None:
    assert main(['run', 'attitude-rectification-zones', '--out', str(tmp_path / 'r'),
                 '--quiet', '--swap', '0.1=attitude:pid', '--set', 'attitude_controller.kp=3e8',
                 '--set', 'run.duration=0.2']) == 0
    info = json.loads((tmp_path / 'r' / 'run.json').read_text())
    assert info['swaps'][0]['parameters']['kp'] == 3e8
    assert 'kp' not in info['parameters']['attitude_controller']  # smc's


# -- 11. guidance.rate / guidance.delay: whole control steps, and honoured --------------------

SHORT_DRIVE = ['--set', 'drive.ring_length=0.1', '--set', 'drive.rings=1', '--set',
               'drive.speed=0.002']  # 50 s


@pytest.mark.parametrize(('item', 'expected'), [
    ('guidance.rate=999', 'guidance.rate = 999 Hz must divide the control rate 1000 Hz'),
    ('guidance.rate=0.3', 'guidance.rate = 0.3 Hz must divide'),
    ('guidance.delay=0.0005', 'guidance.delay = 0.0005 s must be a whole number of control'),
])
def test_guidance_timing_off_the_control_step(capsys: pytest.CaptureFixture[str],
                                              tmp_path: Path, item: str,
                                              expected: str) -> None:
    line = error_line(capsys, ['run', 'drive-sag', '--out', str(tmp_path / 'r'),
                               '--set', item])
    assert expected in line
    assert not (tmp_path / 'r').exists()


def test_guidance_rate_is_honoured() -> None:
    from tbm_thrust_sim.scenarios import guidance as gd
    p = gd.GuidanceParams(rate=250.0, delay=0.003)
    assert p.steps(1e-3) == (4, 3)
    sensor = gd.GuidanceSensor(p, seed=0)
    from tbm_thrust_control.laws.steering import GuidanceData
    truth = GuidanceData(station=0.0, dev_h_head=0.0, dev_v_head=0.0, dev_h_tail=0.0,
                         dev_v_tail=0.0, trend_h=0.0, trend_v=0.0, design_pitch=0.0,
                         design_yaw=0.0, level=0)
    taken, got = [], []
    for n in range(1000):  # 1 s of 1 ms steps, as the drive's loop calls it
        t = 1234.0 + n * 1e-3  # a later ring: t0 > 0
        if sensor.due(t):
            sensor.measure(t, truth, 10.0)
            taken.append(n)
        if sensor.available(t) is not None:
            got.append(n)
    assert len(taken) == 250
    assert set(taken) == set(range(0, 1000, 4))
    assert got[:3] == [3, 7, 11]


# -- 16. drives warn when the guidance never reads, or the allocation mostly saturates --------

def test_a_blind_or_saturated_drive_warns(capsys: pytest.CaptureFixture[str],
                                          tmp_path: Path) -> None:
    assert main(['run', 'drive-s-curve', '--out', str(tmp_path / 'blind'), '--quiet',
                 *SHORT_DRIVE, '--set', 'guidance.delay=60', '--set',
                 'allocation.dp_max=1e5']) == 0
    err = capsys.readouterr().err
    assert 'tbm-sim: warning: the guidance delivered no reading' in err
    assert 'tbm-sim: warning: the allocation saturated in' in err
    info = json.loads((tmp_path / 'blind' / 'run.json').read_text())
    assert info['status'] == 'complete'
    assert len(info['warnings']) == 2
    assert info['final_state']['guidance_readings'] == 0


# -- 14. the user's own alignment for a drive: --alignment FILE --------------------------------

def _line(length: float) -> str:
    return (f'name: mine\nmin_radius: 250.0\nhorizontal:\n  start: {{station: 0.0, x: 0.0, '
            f'y: 0.0, bearing: 0.0}}\n  elements:\n    - {{type: line, length: {length}}}\n'
            f'vertical:\n  start: {{station: 0.0, elevation: 0.0, grade: 0.0}}\n  elements:\n'
            f'    - {{type: line, length: {length}}}\n')


class StopHereError(Exception):
    """Not a user mistake: passes through the CLI's handlers."""


def test_a_drive_along_the_users_alignment(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from tbm_thrust_sim.bags import runinfo
    dta = tmp_path / 'mine.yaml'
    dta.write_text(_line(80.0))
    written: list[dict] = []

    def stop(path: Path, info: dict) -> None:
        written.append(dict(info))
        raise StopHereError  # where the run would start
    monkeypatch.setattr(runinfo, 'write_json', stop)
    with pytest.raises(StopHereError):
        main(['run', 'drive-sag', '--out', str(tmp_path / 'r'), '--quiet',
              '--alignment', str(dta)])
    assert written[0]['alignment'] == 'mine'
    assert written[0]['alignment_file'] == str(dta.resolve())


@pytest.mark.parametrize(('content', 'expected'), [
    (b'\xff\xfe\x00bad', 'not UTF-8 text'),
    (b'horizontal: [1, 2', 'not valid YAML/JSON'),
    (_line(10.0).encode(), 'drive.start_station = 29 m: the drive covers'),  # sag's start
    (_line(80.0).replace('type: line', 'type: spiral', 1).encode(),
     "horizontal.elements[0].type = 'spiral'; allowed: line, arc, clothoid"),
    (None, 'neither a shipped one'),
])
def test_a_bad_alignment_file_is_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                          content: bytes | None, expected: str) -> None:
    dta = tmp_path / 'mine.yaml'
    if content is not None:
        dta.write_bytes(content)
    line = error_line(capsys, ['run', 'drive-sag', '--out', str(tmp_path / 'r'),
                               '--alignment', str(dta)])
    assert expected in line
    assert not (tmp_path / 'r').exists()


def test_alignment_is_for_drives_only(capsys: pytest.CaptureFixture[str],
                                      tmp_path: Path) -> None:
    line = error_line(capsys, ['run', 'load-step', '--out', str(tmp_path / 'r'),
                               '--alignment', 'x.yaml'])
    assert '--alignment: only for drives' in line


# -- 16. Ctrl-C of a --scheduler local sweep: one line ------------------------------------------

def test_ctrl_c_of_a_local_dask_sweep_is_one_line(tmp_path: Path) -> None:
    pytest.importorskip('distributed')
    import os
    import signal
    import subprocess
    import sys
    import time
    tbm_sim = str(Path(sys.executable).with_name('tbm-sim'))
    err = tmp_path / 'err.txt'
    with err.open('w') as f:
        proc = subprocess.Popen(
            [tbm_sim, 'montecarlo', 'attitude-rectification-zones', '--runs', '200', '--vary',
             'plant.V_dead=±10%', '--scheduler', 'local', '--set', 'run.duration=200',
             '--out', str(tmp_path / 'mc')], stdout=subprocess.DEVNULL, stderr=f,
            start_new_session=True)  # its own process group: Ctrl-C reaches all of it
        try:
            t0 = time.monotonic()
            while 'member' not in err.read_text() and time.monotonic() - t0 < 240:
                assert proc.poll() is None, err.read_text()
                time.sleep(0.5)
            os.killpg(proc.pid, signal.SIGINT)
            assert proc.wait(timeout=120) == 130
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
    lines = [line for line in err.read_text().splitlines() if ' done (' not in line]
    assert lines == ['tbm-sim: interrupted']
