"""The output directory of a command: one result of one kind, and one writer at a time.

A directory given to ``--out`` holds at most one result: a run (``run.json``, a bag), a Monte
Carlo (``montecarlo.json``, ``members.jsonl``, ``runs.csv``) or a report (``report.md``,
``runs/``). :func:`prepare` refuses a directory that holds a result of another kind, also
with ``--overwrite`` (which replaces only a result of the command's own kind: a mistyped
``--out`` never removes a Monte Carlo or a report), and one that holds a result of its own
kind unless ``overwrite`` (then that result's files go first).

While a command writes into the directory it holds ``.tbm-sim.lock`` (an exclusive
``flock``, with the writer's pid and host inside for the message): a second command into
the same directory refuses. The kernel drops the lock when its process ends, however it
ends, so a killed writer does not hold it forever.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import inspect
import os
import shutil
import socket
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import ParamSpec, TypeVar

from tbm_thrust_control.spec import InputError

LOCK = '.tbm-sim.lock'

KINDS: dict[str, tuple[str, tuple[str, ...]]] = {
    'run': ('a run', ('run.json', '*.mcap')),
    'montecarlo': ('a result', ('montecarlo.json', 'members.jsonl', 'runs.csv')),
    'report': ('a report', ('report.md', 'runs')),
}
"""kind: (how a message names it, the names (globs) that mark it)."""

_NOUN = {'run': 'a run', 'montecarlo': 'a Monte Carlo', 'report': 'a report'}

P = ParamSpec('P')
R = TypeVar('R')

_held: dict[Path, int] = {}
"""The directories this process holds the lock of: their lock file's descriptor."""


def held_kinds(out: Path) -> dict[str, str]:
    """The kinds of result in ``out``, each with the first file (or folder) that marks it."""
    found: dict[str, str] = {}
    if not out.is_dir():
        return found
    for kind, (_, marks) in KINDS.items():
        for mark in marks:
            hit = next(iter(sorted(out.glob(mark))), None)
            if hit is not None:
                found[kind] = hit.name
                break
    return found


def prepare(out: Path, kind: str, overwrite: bool, *, keep: bool = False) -> None:
    """Make ``out`` ready for a result of ``kind`` or raise :class:`InputError` (nothing
    touched): it must not be a file nor hold a result of another kind; one of ``kind``
    needs ``overwrite`` (its files are then removed) or ``keep`` (a resumed Monte Carlo:
    kept as it is). Takes the directory's lock (:func:`lock`)."""
    if out.exists() and not out.is_dir():
        raise InputError(f'--out {out}: exists and is not a directory')
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / '.write-test'
        probe.write_bytes(b'')
        probe.unlink()
    except OSError as exc:
        raise InputError(f'--out {out}: not writable ({exc.strerror or exc})') from None
    lock(out)  # first: a writer that ends between our look and our lock cannot be missed
    found = held_kinds(out)
    try:
        for other, mark in found.items():
            if other != kind:
                raise InputError(f'--out {out}: already holds {_what(other, mark)}; a '
                                 'directory holds one result, and --overwrite replaces only '
                                 f'{_NOUN[kind]}: choose another directory')
        if kind in found and not (overwrite or keep):
            raise InputError(f'--out {out}: already holds {_what(kind, found[kind])}; '
                             'choose another directory or pass --overwrite')
    except InputError:
        release(out)
        raise
    if overwrite and kind in found:
        try:
            clear(out, kind)
        except OSError as exc:
            raise InputError(f'--out {out}: cannot remove the earlier result '
                             f'({exc.strerror or exc})') from None


def _what(kind: str, mark: str) -> str:
    label = f'{KINDS[kind][0]} ({mark})'
    return label if KINDS[kind][0] == _NOUN[kind] else f'{label} of {_NOUN[kind]}'


def clear(out: Path, kind: str) -> None:
    """Remove the files of a result of ``kind`` from ``out`` (and their temporary files)."""
    extra = {'run': ('run.json.tmp',), 'montecarlo': ('montecarlo.png',), 'report': ()}
    for mark in (*KINDS[kind][1], *extra[kind]):
        for path in out.glob(mark):
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)


def lock(out: Path) -> None:
    """Hold ``out``'s lock for this process (again: a no-op) or raise :class:`InputError`
    naming the writer that holds it."""
    key = out.resolve()
    if key in _held:
        return
    path = key / LOCK
    for _ in range(5):
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _holder(fd)
            os.close(fd)
            raise InputError(f'--out {out}: another tbm-sim is writing into it ({holder}); '
                             'wait for it to end or choose another directory') from None
        try:  # the file we locked is still the one at the path (not one a releaser removed)
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f'pid {os.getpid()} on {socket.gethostname()}\n'.encode())
            _held[key] = fd
            return
        os.close(fd)
    raise InputError(f'--out {out}: could not take the lock {LOCK}; try again')


def _holder(fd: int) -> str:
    with contextlib.suppress(OSError):
        text = os.pread(fd, 200, 0).decode(errors='replace').strip()
        if text:
            return text
    return 'pid unknown'


def release(out: Path) -> None:
    """Let go of ``out``'s lock (if this process holds it); the lock file goes."""
    fd = _held.pop(out.resolve(), None)
    if fd is None:
        return
    with contextlib.suppress(OSError):
        os.unlink(out.resolve() / LOCK)
    os.close(fd)


@contextlib.contextmanager
def released(out: Path) -> Iterator[None]:
    """Release ``out``'s lock when the block ends, however it ends."""
    try:
        yield
    finally:
        release(out)


def releasing(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorate a function with an argument ``out``, the output directory: its lock is
    released when the function returns or raises."""
    signature = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kw: P.kwargs) -> R:
        out = signature.bind_partial(*args, **kw).arguments.get('out')
        try:
            return fn(*args, **kw)
        finally:
            if isinstance(out, Path):
                release(out)
    return wrapper
