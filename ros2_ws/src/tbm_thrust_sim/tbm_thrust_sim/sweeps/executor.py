"""Where the members of a sweep run: in this process, or on a Dask cluster.

``tbm-sim montecarlo … --scheduler ADDRESS`` sends chunks of members to the workers of an
existing ``dask.distributed`` scheduler (``tcp://host:8786``; ``local`` starts a LocalCluster
with one single-threaded worker process per core of this machine). Without it the chunks run
here, one after the other. A chunk's result depends on its members only (each member's
parameters are drawn on the client; each member's sensor noise has its own stream keyed by the
member's index), so the result is the same wherever the chunks run (tests check it).

The workers need this package at the same version (checked before anything is sent) and
numba's cache works per worker. ``dask.distributed`` is an optional dependency
(``pip install 'tbm_thrust_sim[distributed]'`` or ``pip install distributed``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
from collections.abc import Callable, Iterator
from typing import Any

from tbm_thrust_control.spec import InputError

CONNECT_TIMEOUT = '10s'


def chunks(n: int, parts: int) -> list[range]:
    """``range(n)`` cut into ``min(parts, n)`` contiguous, nearly equal pieces (n >= 1)."""
    parts = max(1, min(parts, n))
    bounds = [round(k * n / parts) for k in range(parts + 1)]
    return [range(bounds[k], bounds[k + 1]) for k in range(parts)]


def _package_version() -> str:
    from tbm_thrust_sim.running import run_record
    v = run_record.versions()
    return ' '.join(f'{k}={v.get(k, "")}' for k in ('tbm_thrust_sim', 'tbm_thrust_control',
                                                   'numpy', 'git'))


@contextlib.contextmanager
def client(scheduler: str) -> Iterator[Any]:
    """A connected ``dask.distributed.Client`` (``local``: on a new LocalCluster, closed on
    exit); :class:`InputError` if dask is missing, the address is unreachable or the workers
    run another version of this package."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise InputError('--scheduler needs dask.distributed: pip install distributed') from None
    cluster = None
    try:
        if scheduler == 'local':
            # the workers ignore Ctrl-C (they inherit SIG_IGN): the client alone answers it,
            # with one line, and closes them (their tracebacks were ~40 lines)
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1,
                                       processes=True, dashboard_address=None)
            finally:
                signal.signal(signal.SIGINT, previous)
            c = Client(cluster)
        else:
            if '://' not in scheduler:
                raise InputError(f'--scheduler {scheduler!r}: allowed: local or an address '
                                 'like tcp://host:8786')
            try:
                c = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError) as exc:
                raise InputError(f'--scheduler {scheduler}: cannot connect ({exc}); is the '
                                 'scheduler running and reachable?') from None
        with c:
            mine = _package_version()
            theirs = set(c.run(_package_version).values())
            if not theirs:
                raise InputError(f'--scheduler {scheduler}: the cluster has no workers')
            if theirs != {mine}:
                raise InputError(f'--scheduler {scheduler}: workers run tbm_thrust_sim '
                                 f'{sorted(theirs)}, this client {mine}; install the same '
                                 'version on every worker')
            try:
                yield c
            except KeyboardInterrupt:  # pending tasks and closing comms only log noise now
                with contextlib.suppress(Exception):
                    c.run(_quiet_shutdown)
                _quiet_shutdown()
                raise
    finally:
        if cluster is not None:
            cluster.close()


def _quiet_shutdown() -> None:
    """Silence dask's and tornado's loggers for an interrupted sweep's shutdown."""
    for name in ('distributed', 'tornado', 'asyncio'):
        logging.getLogger(name).setLevel(logging.CRITICAL)


ChunkFn = Callable[[range], list[Any]]
Cut = Callable[[int], list[range]]
"""Chunks of members for a number of worker threads (1: in this process)."""
OnDone = Callable[[range, list[Any]], None]


def _in_process(fn: ChunkFn, cut: Cut, on_done: OnDone | None = None) -> list[Any]:
    out = []
    for part in cut(1):
        result = fn(part)
        if on_done is not None:
            on_done(part, result)
        out.extend(result)
    return out


@contextlib.contextmanager
def executor(scheduler: str | None) -> Iterator[Callable[..., list[Any]]]:
    """``run(fn, cut, on_done=None)``: the results of ``fn`` (one list per chunk of
    members) over the chunks ``cut(threads)`` gives, concatenated in chunk order — in this
    process one chunk after the other (``scheduler`` None, threads = 1), or on the Dask
    cluster at ``scheduler`` (threads: the cluster's worker threads), connected and its
    workers checked before the body runs, so a bad address fails before anything is
    written. ``on_done(chunk, result)`` sees each chunk as it finishes (any order on a
    cluster)."""
    if scheduler is None:
        yield _in_process
        return
    with client(scheduler) as c:
        def run(fn: ChunkFn, cut: Cut, on_done: OnDone | None = None) -> list[Any]:
            from dask.distributed import as_completed
            parts = cut(sum(c.nthreads().values()))
            futures = c.map(fn, parts, pure=False)
            index = {f.key: k for k, f in enumerate(futures)}
            results: list[list[Any]] = [[] for _ in parts]
            for fut in as_completed(futures):
                k = index[fut.key]
                results[k] = fut.result()
                if on_done is not None:
                    on_done(parts[k], results[k])
            return [r for part in results for r in part]
        yield run
