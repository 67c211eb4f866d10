"""Time series of a bag's topics as arrays, and their split into runs (:func:`split_runs`).

A series is a float64 array (n, 1 + k): column 0 the header stamp (s, sec + 1e-9 nanosec),
then k fields, rows in recording order. Read in bulk from the bag's columns
(:meth:`tbm_thrust_sim.bags.bag.BagReader.columns`) where a topic is flat, else by the
caller message by message; the numbers are the same either way.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from tbm_thrust_sim.bags import bag

Row = tuple[float, ...]

_COLUMNS_CACHE: dict[tuple[str, int, int, tuple[str, ...]],
                     dict[str, dict[str, np.ndarray] | None]] = {}


def bag_columns(reader: bag.BagReader, topics: Sequence[str]
                ) -> dict[str, dict[str, np.ndarray] | None]:
    """``topics`` of the bag as columns (BagReader.columns), kept for the last bag and
    topics read: the analysis and the reports read the same ones several times."""
    st = os.stat(reader.path)
    key = (str(reader.path), st.st_mtime_ns, st.st_size, tuple(topics))
    if key not in _COLUMNS_CACHE:
        _COLUMNS_CACHE.clear()
        _COLUMNS_CACHE[key] = reader.columns(topics)
    return _COLUMNS_CACHE[key]


def series(cols: dict[str, dict[str, np.ndarray] | None], topic: str, names: Sequence[str],
           by_zone: bool = False) -> tuple[int, np.ndarray] | None:
    """(zone id, series (n, 1 + len(names))) of ``topic`` from its columns, or None where
    the topic has none (then the caller decodes messages). ``by_zone``: the topic's
    messages must all carry one zone_id (-1 otherwise)."""
    c = cols.get(topic)
    if c is None or not all(n in c for n in names):
        return None
    zid = -1
    if by_zone:
        ids = np.unique(c['zone_id'])
        if ids.size != 1:
            return None
        zid = int(ids[0])
    return zid, np.column_stack([c['stamp'], *(c[n] for n in names)]).astype(np.float64)


def from_rows(rows: Sequence[Row], width: int) -> np.ndarray:
    """Rows decoded message by message as a series (n, width)."""
    return np.array(rows, dtype=np.float64).reshape(len(rows), width)


def joined(parts: Sequence[np.ndarray], width: int) -> np.ndarray:
    """Series of one signal gathered from several topics, one after the other."""
    return np.concatenate(parts) if parts else np.zeros((0, width))


def split(a: np.ndarray) -> tuple[list[np.ndarray], int]:
    """:func:`split_runs` of a series: the runs as series. A series whose stamps only go
    forward (a run as recorded) is one run, taken as it is."""
    if len(a) >= 2 and bool(np.all(np.diff(a[:, 0]) > 0)):
        return [a], 0
    runs, dropped = split_runs([tuple(r) for r in a.tolist()])
    return [from_rows(r, a.shape[1]) for r in runs], dropped


def split_runs(rows: Sequence[Row]) -> tuple[list[list[Row]], int]:
    """Rows of one topic in recording order (first item: the stamp) split into runs where
    the stamp goes back (a restart); returns the runs and how many rows were dropped: a
    repeated stamp (a re-sent step), a stray message (one out of line with the rows before
    and after it, which are in order: a late message of another run) and runs of a single
    row."""
    runs: list[list[Row]] = [[]]
    hi = -np.inf
    dropped = 0
    for k, row in enumerate(rows):
        t = row[0]
        nxt = rows[k + 1][0] if k + 1 < len(rows) else -np.inf
        in_order_around = nxt > hi  # the rows before and after this one are in order
        if t == hi or (in_order_around and not hi < t < nxt):
            dropped += 1
        elif t > hi:
            runs[-1].append(row)
            hi = t
        else:
            runs.append([row])
            hi = t
    kept = [r for r in runs if len(r) > 1]
    return kept, dropped + sum(len(r) for r in runs if len(r) == 1)
