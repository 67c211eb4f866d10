"""What every recorded run shares: ``--set`` parsing, the package versions, the result of a
run, the output directory's guard, and the worker processes of a job of many runs.

:func:`tbm_thrust_sim.running.session.run_scenario` and the drives' runner
(:mod:`tbm_thrust_sim.running.drive_runner`) both build on these; the reports and sweeps use
:func:`require_complete`, :func:`prepare_report_dir` and :func:`worker_init`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import platform
import signal
import subprocess
import threading
import time
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from tbm_thrust_control.spec import InputError, parse_number
from tbm_thrust_sim.bags import interrupts
from tbm_thrust_sim.running import outdir, runsetup

GROUPS, SHIELD_ONLY, DRIVE_ONLY = runsetup.GROUPS, runsetup.SHIELD_ONLY, runsetup.DRIVE_ONLY

def parse_sets(items: Sequence[str]) -> dict[str, dict[str, float]]:
    """``['plant.V_dead=0.005', ...]`` -> ``{'plant': {'V_dead': 0.005}, 'controller': {},
    ...}`` (every group of GROUPS present)."""
    groups: dict[str, dict[str, float]] = {g: {} for g in GROUPS}
    for item in items:
        key, sep, value = item.partition('=')
        group, dot, name = key.strip().partition('.')
        if not sep or not dot or not name:
            raise InputError(f'--set {item!r}: expected KEY=VALUE with KEY one of '
                             + ', '.join(f'{g}.<name>' for g in GROUPS))
        if group not in groups:
            raise InputError(f'--set {item!r}: unknown group {group!r}; allowed: '
                             + ', '.join(GROUPS))
        if name in groups[group]:
            raise InputError(f'--set {key.strip()}: given twice; give each key once')
        groups[group][name] = parse_number(key.strip(), value.strip())
    return groups

def versions() -> dict[str, str]:
    """Versions of Python and of the packages a result depends on."""
    out = {'python': platform.python_version()}
    for dist in ('tbm_thrust_sim', 'tbm_thrust_control', 'numpy', 'scipy', 'mcap',
                 'mcap-ros2-support'):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = 'not installed'
    with contextlib.suppress(OSError, subprocess.CalledProcessError):
        out['git'] = subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True,
                                    text=True, check=True,
                                    cwd=Path(__file__).parent).stdout.strip()
    return out

@dataclasses.dataclass(frozen=True)
class RunResult:
    """Where a run wrote its bag and run.json, and how it ended."""

    bag: Path
    run_json: Path
    status: str
    violations: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    warnings: list[str] = dataclasses.field(default_factory=list)
    """What a finished run's user must hear (a drive whose guidance never read, say)."""

def prepare_out_dir(out: Path, overwrite: bool, kind: str = 'run', *,
                    keep: bool = False) -> None:
    """Create ``out`` (writable) and hold its lock, or raise :class:`InputError`; never
    clobber a result silently: ``out`` holding a result of another kind is refused, one of
    ``kind`` (``run``, ``montecarlo``, ``report``) needs ``overwrite`` (it is removed) or
    ``keep`` (:mod:`tbm_thrust_sim.running.outdir`)."""
    outdir.prepare(out, kind, overwrite, keep=keep)

def require_complete(result: RunResult) -> None:
    """For a run inside a larger job (a report): an interrupted run interrupts the job
    (KeyboardInterrupt); one that left the model is an :class:`InputError` naming it."""
    if result.status == 'interrupted':
        raise KeyboardInterrupt
    if result.status != 'complete':
        kinds = ', '.join(v['kind'] for v in result.violations)
        raise InputError(f'{result.run_json}: status {result.status} ({kinds}); a report is '
                         'built from runs inside the model only')

def prepare_report_dir(out: Path, overwrite: bool) -> None:
    """:func:`prepare_out_dir` for a report: ``report.md`` or ``runs/`` in ``out`` (an
    earlier report, finished or not) needs ``overwrite``."""
    outdir.prepare(out, 'report', overwrite)

def worker_init(parent: int) -> None:
    """Initializer of a report's worker processes: SIGTERM interrupts the run like Ctrl-C
    (the bag closed, run.json ``interrupted``), and a worker whose parent died (SIGKILL)
    interrupts itself and exits instead of simulating on as an orphan."""
    interrupts.install()

    def _watch() -> None:
        time.sleep(1.0)
        while os.getppid() == parent:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30.0)  # time to close the bag; then go whatever happens
        os._exit(1)

    threading.Thread(target=_watch, daemon=True, name='parent-watch').start()

def params_dict(obj: Any) -> dict[str, Any] | None:
    return (dataclasses.asdict(obj) if dataclasses.is_dataclass(obj)
            and not isinstance(obj, type) else None)

