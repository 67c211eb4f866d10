"""Ctrl-C and SIGTERM held back while a bag record is being written.

The CLI turns both signals into ``KeyboardInterrupt`` so a run closes its bag properly. Raised
in the middle of the MCAP writer's bookkeeping (a chunk written but not its message index,
say), it would leave a bag whose footer promises what its chunks do not hold. So the bag
writer marks its record writes as critical (:func:`enter` / :func:`leave`); a signal that
arrives inside one is raised as soon as the write is complete. Without :func:`install`
(e.g. in a ROS node, where rclpy owns the signals) nothing changes.
"""

from __future__ import annotations

import signal
import threading

_depth = 0
_pending = False


def enter() -> None:
    """Start a critical write (nestable)."""
    global _depth
    _depth += 1


def leave() -> None:
    """End a critical write; raise the interrupt that arrived during it, if any."""
    global _depth, _pending
    _depth -= 1
    if _depth == 0 and _pending:
        _pending = False
        raise KeyboardInterrupt


def discard() -> bool:
    """End a critical write and drop the interrupt that arrived during it (the work it
    would have stopped is done); True if there was one."""
    global _depth, _pending
    _depth -= 1
    had = _pending and _depth == 0
    if _depth == 0:
        _pending = False
    return had


def handler(signum: int, frame: object) -> None:
    """SIGINT/SIGTERM: KeyboardInterrupt now, or after the critical write in progress."""
    global _pending
    if _depth > 0:
        _pending = True
        return
    raise KeyboardInterrupt


def install() -> None:
    """:func:`handler` for SIGINT and SIGTERM (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)


def ignore() -> None:
    """Ignore SIGINT and SIGTERM from now on (main thread only): the work is done."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
