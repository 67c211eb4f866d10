"""``run.json``: written atomically, kept alive by a heartbeat, read back with its status.

A run writes ``run.json`` first with status ``running``, rewrites it every
:data:`HEARTBEAT_S` seconds of wall time with ``heartbeat`` (UTC) and ``t_reached``
(simulated seconds), and at the end with its final status: ``complete``,
``complete-with-violations`` (the health monitor found the run outside the model),
``stopped-on-violation`` (``--strict``) or ``interrupted`` (Ctrl-C, SIGTERM). A reader that
finds ``running`` with a heartbeat older than :data:`STALE_S` (or the writer's process gone,
on the same host) reports ``died``: the writer was killed without a chance to say so.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import socket
import time
from collections.abc import Callable, Mapping, MutableMapping
from pathlib import Path
from typing import Any

HEARTBEAT_S = 5.0
"""Wall seconds between two rewrites of a running run.json."""
STALE_S = 60.0
"""A running run.json whose heartbeat is older than this is from a dead run."""

NO_VIOLATIONS: dict[str, Any] = {'violations': [], 'violation_steps': {},
                                 'max_integrator_error_pa': 0.0}
"""The health summary of a run stopped before its monitor checked a step."""

Sink = Callable[[str, str, dict, int], None]


def now_iso() -> str:
    """The current UTC time, ISO 8601."""
    return datetime.datetime.now(datetime.UTC).isoformat()


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write ``data`` to ``path`` atomically (a reader sees the old or the new file)."""
    tmp = path.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(finite(data), indent=2, allow_nan=False) + '\n')
    tmp.replace(path)


def finite(obj: Any) -> Any:
    """``obj`` made JSON-ready: arrays as lists, a NaN or infinite number as None (JSON has
    none; a diverged run's figures, say)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if hasattr(obj, 'tolist'):  # numpy arrays and scalars
        return finite(obj.tolist())
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    raise TypeError(f'{type(obj).__name__} is not JSON serialisable')


def writer_identity() -> dict[str, Any]:
    """Who writes the run (pid and host), so a reader on the same host can tell it died."""
    return {'pid': os.getpid(), 'host': socket.gethostname()}


class Heartbeat:
    """Wraps a sink: notes the simulated time reached and rewrites run.json now and then."""

    def __init__(self, path: Path, info: MutableMapping[str, Any], sink: Sink,
                 every: float = HEARTBEAT_S,
                 blocks: Callable[..., None] | None = None) -> None:
        self.path, self.info, self.inner, self.every = path, info, sink, every
        self.blocks = blocks
        """The writer's ``write_blocks`` (columns of many samples at once), if any."""
        self.t_reached = 0.0
        self._last = time.monotonic()

    def sink(self, topic: str, msgtype: str, msg: dict, stamp: int) -> None:
        """Pass the message on; beat when it is time."""
        self.inner(topic, msgtype, msg, stamp)
        self._reached(stamp)

    def write_blocks(self, stamps_ns: Any, blocks: Any, *, log_times_ns: Any = None) -> None:
        """Pass a block of samples on (BagWriter.write_blocks); beat when it is time."""
        if self.blocks is None:
            raise TypeError('this heartbeat wraps no block writer')
        try:
            self.blocks(stamps_ns, blocks, log_times_ns=log_times_ns)
        finally:  # what was written whole, also when an interrupt cut the block short
            last = getattr(getattr(self.blocks, '__self__', None), 'last_sample_ns', None)
            if last is not None:
                self._reached(int(last))

    def _reached(self, stamp: int) -> None:
        self.t_reached = max(self.t_reached, stamp * 1e-9)
        now = time.monotonic()
        if now - self._last >= self.every:
            self._last = now
            self.beat()

    def beat(self) -> None:
        """Rewrite run.json with the heartbeat and the time reached."""
        self.info['heartbeat'] = now_iso()
        self.info['t_reached'] = self.t_reached
        write_json(self.path, self.info)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def read_status(run_dir: Path, *, now: datetime.datetime | None = None) -> dict[str, Any] | None:
    """``{'status', 'run_json', ...}`` of the run.json in ``run_dir`` (None without one or
    if it is unreadable); a ``running`` run whose writer is gone reads as ``died``."""
    path = run_dir / 'run.json'
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(info, dict):
        return None
    status = str(info.get('status', 'unknown'))
    out: dict[str, Any] = {'status': status, 'run_json': str(path),
                           't_reached': info.get('t_reached'),
                           'violations': info.get('violations', [])}
    if status != 'running':
        return out
    beat = info.get('heartbeat') or info.get('started')
    now = now or datetime.datetime.now(datetime.UTC)
    try:
        age = (now - datetime.datetime.fromisoformat(str(beat))).total_seconds()
    except ValueError:
        age = float('inf')
    writer = info.get('writer') or {}
    gone = (writer.get('host') == socket.gethostname() and isinstance(writer.get('pid'), int)
            and not _alive(writer['pid']))
    if age > STALE_S or gone:
        out['status'] = 'died'
        out['heartbeat_age_s'] = round(age, 1)
    return out
