"""Issue 25, defects 6 and 7: signals at any moment of a run, and what run.json says after."""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tbm_thrust_sim import api
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.running import zone_compiled

_VENV_TBM_SIM = Path(sys.executable).with_name('tbm-sim')
TBM_SIM = str(_VENV_TBM_SIM) if _VENV_TBM_SIM.exists() else (shutil.which('tbm-sim') or 'tbm-sim')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_start_up_is_one_line_and_exit_130(tmp_path: Path,
                                                           sig: signal.Signals) -> None:
    """Ctrl-C or SIGTERM while tbm-sim imports, parses and validates: one line, status
    130 (README: 130 interrupted), never a traceback nor a run.json left ``running``."""
    for delay in (0.3, 0.8, 1.5, 2.5):
        out = tmp_path / f'{sig.name}-{delay}'
        # long enough to be running still at 2.5 s however fast the start-up
        proc = subprocess.Popen([TBM_SIM, 'run', 'load-step', '--out', str(out), '--quiet',
                                 '--set', 'run.duration=600'],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        proc.send_signal(sig)
        out_text, err = proc.communicate(timeout=300)
        assert 'Traceback' not in err, (delay, err)
        assert proc.returncode == 130, (delay, err)
        if out_text:  # the run had started: it says where its bag is, run.json says why
            assert out_text.startswith('bag: '), (delay, out_text)
            assert err.strip() == '', (delay, err)
        else:  # still starting: one line
            assert err.strip().splitlines() == ['tbm-sim: interrupted'], (delay, err)
        if (out / 'run.json').exists():
            assert json.loads((out / 'run.json').read_text())['status'] == 'interrupted'


def _last_sample_s(path: Path) -> float:
    with bag.BagReader(path) as reader:
        stamps = [r.log_time_ns for r in reader.messages()]
    return max(stamps) * 1e-9 if stamps else 0.0


def test_an_interrupt_before_a_block_is_recorded(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled loop simulates a block (4.096 s) before it records it: interrupted
    there, run.json's t_reached is what the bag holds (it said 4.096 s of a bag holding
    nothing), and final_state is the state where the simulation stopped."""
    def interrupted(*args: object, **kw: object) -> None:
        raise KeyboardInterrupt
    monkeypatch.setattr(zone_compiled, 'record_rows', interrupted)
    result = api.run_scenario('load-step', 'pid', tmp_path / 'r', progress=False)
    assert result.status == 'interrupted'
    info = json.loads(result.run_json.read_text())
    assert info['status'] == 'interrupted'
    assert info['t_reached'] <= _last_sample_s(result.bag) + 1e-9
    final = info['final_state']
    assert final['t_end'] == pytest.approx(4.096)
    assert 0.0 < final['stroke'] < 3.0
    assert math.isfinite(final['pressure'])


def test_a_strict_stop_has_a_final_state(tmp_path: Path) -> None:
    result = api.run_scenario('attitude-rectification', 'pid', tmp_path / 's', progress=False,
                              sensors='realistic', strict=True, sets=['run.duration=2'])
    assert result.status == 'stopped-on-violation'
    info = json.loads(result.run_json.read_text())
    first = info['violations'][0]
    final = info['final_state']
    assert final['t_end'] == pytest.approx(first['t'])
    assert len(final['strokes']) == 4
    assert all(math.isfinite(v) for v in (final['pitch'], final['yaw'], *final['strokes']))
    assert info['t_reached'] == pytest.approx(first['t'])
