"""Issue 25, defects 1 and 2: one result of one kind per --out directory, one writer at a time."""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tbm_thrust_sim.cli import main
from tbm_thrust_sim.running import outdir

_VENV_TBM_SIM = Path(sys.executable).with_name('tbm-sim')
TBM_SIM = str(_VENV_TBM_SIM) if _VENV_TBM_SIM.exists() else (shutil.which('tbm-sim') or 'tbm-sim')

# one earlier result of each kind, as marker files (each command refuses before it runs)
EARLIER = {'run': {'run.json': '{"status": "complete"}', 'load-step.mcap': 'bag'},
           'montecarlo': {'montecarlo.json': '{"earlier": true}', 'runs.csv': 'member\n'},
           'report': {'report.md': '# earlier', 'runs/load-step-pid/run.json': '{}'}}
COMMANDS = {'run': ['run', 'load-step', '--quiet'],
            'montecarlo': ['montecarlo', 'load-step', '--runs', '2', '--vary',
                           'plant.V_dead=±10%'],
            'report': ['report', 'paper-000']}


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob('*')) if p.is_file()}


def _earlier(out: Path, kind: str) -> None:
    for name, text in EARLIER[kind].items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)


@pytest.mark.parametrize('overwrite', [False, True])
@pytest.mark.parametrize(('held', 'command'), [
    (h, c) for h in EARLIER for c in COMMANDS if h != c])
def test_another_kind_of_result_is_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                           held: str, command: str, overwrite: bool) -> None:
    out = tmp_path / 'out'
    _earlier(out, held)
    before = _digest(out)
    argv = [*COMMANDS[command], '--out', str(out)] + (['--overwrite'] if overwrite else [])
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f'tbm-sim: error: --out {out}: already holds ')
    assert 'one result' in err[0]
    assert _digest(out) == before  # nothing of the earlier result lost
    assert not (out / outdir.LOCK).exists()


@pytest.mark.parametrize('kind', list(EARLIER))
def test_overwrite_clears_its_own_kind(tmp_path: Path, kind: str) -> None:
    out = tmp_path / 'out'
    _earlier(out, kind)
    (out / 'notes.txt').write_text('mine')  # not a result: stays
    outdir.prepare(out, kind, overwrite=True)
    outdir.release(out)
    assert sorted(p.name for p in out.iterdir()) == ['notes.txt']


def test_a_held_directory_is_refused_and_a_dead_writer_holds_nothing(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / 'out'
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time\nfrom pathlib import Path\n'
         'from tbm_thrust_sim import api\n'  # a writer between its --out check and run.json
         'api.prepare_out_dir(Path(sys.argv[1]), False)\nprint("held", flush=True)\n'
         'time.sleep(120)\n', str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None
        assert holder.stdout.readline().strip() == 'held'
        assert main(['run', 'load-step', '--out', str(out), '--quiet']) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, err
        assert 'another tbm-sim is writing into it (pid ' in err[0]
        assert str(holder.pid) in err[0]
    finally:
        holder.send_signal(signal.SIGKILL)  # the writer dies without a word
        holder.wait(timeout=30)
    assert (out / outdir.LOCK).exists()  # left behind by the dead writer ...
    outdir.prepare(out, 'run', False)  # ... but it holds nothing
    outdir.release(out)
    assert not (out / outdir.LOCK).exists()


def test_two_runs_started_together_into_one_out(tmp_path: Path) -> None:
    out = tmp_path / 'out'
    procs = [subprocess.Popen([TBM_SIM, 'run', name, '--quiet', '--set', 'run.duration=3',
                               '--out', str(out)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
             for name in ('load-step', 'speed-regulation')]
    done = [p.communicate(timeout=600) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], done
    err = next(e for p, (_, e) in zip(procs, done, strict=True) if p.returncode == 2)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('tbm-sim: error: --out '), err
    assert 'another tbm-sim is writing' in lines[0] or 'already holds a run' in lines[0]
    assert len(list(out.glob('*.mcap'))) == 1  # one result: one bag, its run.json
    assert sorted(p.name for p in out.iterdir() if p.suffix != '.mcap') == ['run.json']
    assert json.loads((out / 'run.json').read_text())['status'] == 'complete'
    assert main(['analyze', str(out), '--json']) == 0
