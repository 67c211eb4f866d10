"""tbm-sim's commands, and every user mistake: one line, exit status 2, nothing damaged."""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from tbm_thrust_sim.cli import main


def digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


def error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith('tbm-sim: error: ')
    return err[0]


@pytest.mark.parametrize(('argv', 'expected'), [
    (['run', 'no-such-scenario'], "unknown scenario 'no-such-scenario'; allowed: attitude-"),
    (['run', 'load-step', '--controller', 'lqr'],
     "unknown controller 'lqr'; allowed: asmc, pid, pid-paper"),
    (['run', 'load-step', '--set', 'plant.nope=1'], "unknown parameter 'plant.nope'"),
    (['run', 'load-step', '--set', 'gains.kp=1'], "unknown group 'gains'"),
    (['run', 'load-step', '--set', 'plant.V_dead'], 'expected KEY=VALUE'),
    (['run', 'load-step', '--set', 'plant.V_dead=big'], "plant.V_dead = 'big' is not a number"),
    (['run', 'load-step', '--set', 'plant.V_dead=-1'],
     'plant.V_dead = -1 is out of range; allowed: 1e-05 .. 1 m^3'),
    (['run', 'load-step', '--set', 'plant.E=nan'], 'plant.E = nan is not finite'),
    (['run', 'load-step', '--set', 'controller.speed_kp=inf'], 'controller.speed_kp = inf'),
    (['run', 'load-step', '--set', 'run.control_period=0.3'], 'run.control_period = 0.3 is out'),
    (['run', 'load-step', '--set', 'run.publish_rate=300'], 'run.publish_rate = 300 Hz must'),
    (['run', 'load-step', '--set', 'run.zone_id=7'], 'run.zone_id = 7 is out of range'),
    (['analyze', '/no/such/bag.mcap'], '/no/such/bag.mcap'),
])
def test_bad_input_is_one_line_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str],
                                      expected: str) -> None:
    assert expected in error_line(capsys, argv)


def test_unwritable_out(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    blocker = tmp_path / 'file'
    blocker.write_text('not a directory')
    line = error_line(capsys, ['run', 'load-step', '--out', str(blocker / 'sub')])
    assert '--out' in line
    assert blocker.read_text() == 'not a directory'


def test_existing_run_is_not_overwritten(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                         recorded_run: Callable[[str, str], Path]) -> None:
    out = tmp_path / 'run'
    shutil.copytree(recorded_run('load-step', 'pid'), out)
    before = digest(out)
    assert 'already holds a run' in error_line(capsys, ['run', 'load-step', '--out', str(out)])
    assert digest(out) == before


def test_bad_bags(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                  recorded_run: Callable[[str, str], Path]) -> None:
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'this is not an mcap file at all')
    assert 'not an MCAP file' in error_line(capsys, ['analyze', str(junk)])
    assert 'not an MCAP file' in error_line(capsys, ['plot', str(junk)])
    full = (recorded_run('load-step', 'pid') / 'load-step.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full[: len(full) * 2 // 3])
    assert 'truncated' in error_line(capsys, ['analyze', str(cut)])
    # the readable part stays analysable, with a warning
    assert main(['analyze', str(cut), '--allow-truncated', '--json']) == 0
    captured = capsys.readouterr()
    assert 'warning' in captured.err
    result = json.loads(captured.out)
    assert result['truncated'] is True
    assert result['zones']['0']['speed'][0]['settling_time'] is not None


def test_analyze_and_plot(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                          recorded_run: Callable[[str, str], Path]) -> None:
    out = tmp_path / 'copy'
    shutil.copytree(recorded_run('load-step', 'pid'), out)
    assert main(['analyze', str(out), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    segments = result['zones']['0']['speed']
    assert [s['t_start'] for s in segments] == pytest.approx([0.0, 50.0, 100.0])
    assert main(['analyze', str(out)]) == 0
    table = capsys.readouterr().out
    assert 'zone 0 speed (mm/s)' in table
    assert 'zone 0 pressure (bar)' in table
    assert main(['plot', str(out)]) == 0
    png = out / 'load-step_zone0.png'
    assert png.stat().st_size > 10_000
    info = json.loads((out / 'run.json').read_text())
    assert info['status'] == 'complete'
    assert info['parameters']['plant']['A'] == pytest.approx(0.0314159, rel=1e-5)
    assert info['parameters']['controller']['speed_kp'] > 0


def test_listing_commands(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['scenarios']) == 0
    assert 'speed-regulation' in capsys.readouterr().out
    assert main(['controllers', '--params']) == 0
    out = capsys.readouterr().out
    assert 'controller.speed_kp' in out
    assert 'plant.V_dead' in out


def test_console_script_exit_status() -> None:
    """The installed entry point (a separate process): no traceback, status 2."""
    venv_exe = Path(sys.executable).with_name('tbm-sim')
    exe = venv_exe if venv_exe.exists() else Path(shutil.which('tbm-sim') or 'tbm-sim')
    proc = subprocess.run([str(exe), 'run', 'nope'], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr
    assert proc.stderr.startswith('tbm-sim: error: unknown scenario')


def test_analyze_imports_only_the_analysis(tmp_path: Path,
                                           recorded_run: Callable[[str, str], Path]) -> None:
    """`tbm-sim analyze` (a separate process) loads neither the runners nor numba, scipy or
    matplotlib: their imports take ~2 s, more than analysing an hour-long bag."""
    run = recorded_run('load-step', 'pid')
    code = ('import sys; from tbm_thrust_sim.cli import main; '
            f'status = main(["analyze", {str(run)!r}, "--json"]); '
            'heavy = [m for m in ("numba", "scipy", "matplotlib", "tbm_thrust_sim.api", '
            '"tbm_thrust_sim.running", "tbm_thrust_sim.plant") if m in sys.modules]; '
            'print("HEAVY", heavy, file=sys.stderr); sys.exit(status)')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)['zones']['0']['speed']
    assert 'HEAVY []' in proc.stderr
