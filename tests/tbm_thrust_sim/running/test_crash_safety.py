"""A run killed with SIGKILL leaves a bag readable up to its last complete chunk; Ctrl-C
(SIGINT) and SIGTERM close the bag properly and mark run.json interrupted."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.bags import bag, runinfo

_VENV_TBM_SIM = Path(sys.executable).with_name('tbm-sim')
# the venv's console script, else the one on PATH (a colcon install)
TBM_SIM = str(_VENV_TBM_SIM) if _VENV_TBM_SIM.exists() else (shutil.which('tbm-sim') or 'tbm-sim')


def start_run(out: Path) -> subprocess.Popen[bytes]:
    # a long shield run records ~380 messages per simulated second: chunks fill quickly
    return subprocess.Popen([TBM_SIM, 'run', 'attitude-rectification', '--out', str(out),
                             '--set', 'run.publish_rate=100', '--quiet'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def wait_for_bytes(path: Path, n: int, proc: subprocess.Popen[bytes],
                   timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > n:
            return
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ''
        time.sleep(0.2)
    pytest.fail(f'{path} did not reach {n} bytes in {timeout} s')


def test_sigkill_leaves_a_readable_prefix(tmp_path: Path) -> None:
    out = tmp_path / 'killed'
    proc = start_run(out)
    bag_path = out / 'attitude-rectification.mcap'
    wait_for_bytes(bag_path, 3_000_000, proc)
    proc.kill()
    proc.wait(timeout=30)
    with pytest.raises(bag.BagError, match='truncated'):
        bag.BagReader(bag_path)
    with bag.BagReader(bag_path, allow_truncated=True) as reader:
        assert reader.truncated
        n = sum(1 for _ in reader.messages(['/tbm/attitude']))
    assert n > 100
    record = analysis.load_attitude(bag_path, allow_truncated=True)
    assert len(record.t) == n
    assert json.loads((out / 'run.json').read_text())['status'] == 'running'
    # a reader tells the dead run from a running one (its writer's pid is gone)
    status = runinfo.read_status(out)
    assert status is not None
    assert status['status'] == 'died'
    done = subprocess.run([TBM_SIM, 'analyze', str(out), '--allow-truncated'],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0
    assert 'status died' in done.stderr


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_interrupt_closes_the_bag(tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / sig.name
    proc = start_run(out)
    bag_path = out / 'attitude-rectification.mcap'
    wait_for_bytes(bag_path, 1_000_000, proc)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130
    with bag.BagReader(bag_path) as reader:  # complete: summary and footer written
        assert not reader.truncated
        assert sum(1 for _ in reader.messages(['/tbm/attitude'])) > 100
    info = json.loads((out / 'run.json').read_text())
    assert info['status'] == 'interrupted'
    # the time reached is recorded and matches the bag's last attitude sample
    with bag.BagReader(bag_path) as reader:
        last = max(r.log_time_ns for r in reader.messages(['/tbm/attitude'])) * 1e-9
    assert last - 1e-9 <= info['t_reached'] <= last + 0.05  # 1e-9: ns stamps vs n h


def test_an_interrupt_inside_a_record_write_waits_for_the_record(tmp_path: Path) -> None:
    """Ctrl-C arriving while the MCAP writer is in the middle of a record (here: between
    two halves of add_message) is raised once the record is whole; the bag then closes into
    a readable file with every message written (before, it could leave a footer over a
    half-written chunk: 'corrupt MCAP data: EndOfFile')."""
    import os

    from tbm_thrust_control.messages import ATTITUDE, SHIELD_ATTITUDE, shield_attitude
    from tbm_thrust_sim.bags import interrupts
    old = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    interrupts.install()
    path = tmp_path / 'b.mcap'
    try:
        with bag.BagWriter(path, chunk_size=256) as w:
            inner = w._writer.add_message
            done: list[int] = []

            def slow_add(**kw: object) -> None:
                os.kill(os.getpid(), signal.SIGINT)  # arrives now, in the middle
                time.sleep(0.01)
                inner(**kw)  # type: ignore[arg-type]
                done.append(1)
            for k in range(20):
                w.write(ATTITUDE, SHIELD_ATTITUDE, shield_attitude(k, 0.0, 0.0, 0.0, 0.0), k)
            w._writer.add_message = slow_add  # type: ignore[method-assign]
            with pytest.raises(KeyboardInterrupt):
                w.write(ATTITUDE, SHIELD_ATTITUDE, shield_attitude(20, 0.0, 0.0, 0.0, 0.0), 20)
            assert done == [1]  # the record was completed before the interrupt was raised
    finally:
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
    with bag.BagReader(path) as reader:
        assert not reader.truncated
        assert sum(1 for _ in reader.messages([ATTITUDE])) == 21
