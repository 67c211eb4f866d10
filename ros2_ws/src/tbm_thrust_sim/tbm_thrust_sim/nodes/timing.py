"""The plant's wall-clock bookkeeping (pure Python: no rclpy; the plant node logs and publishes
what it returns): lockstep pace, realtime deadline misses and a step-latency histogram.

Realtime mode, control period h, steps due at t0 + n h of wall time:

* **step latency** of a published step n: wall time from its due time to its publication
  (the timer's lateness plus the integration and the publishing), a histogram with
  :data:`EDGES_MS` bin edges;
* **deadline miss**: a step integrated but never published, because the plant came to it
  after the next one was due (the controllers never answered it: commands held), counted
  per step;
* **answer latency**: wall time from the publication of step n to the arrival of the first
  command stamped n (plant -> controller -> plant); an answer that comes after step n + 1
  was due acts a step later than in lockstep: a **late answer**.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

EDGES_MS: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
"""Upper bin edges of the latency histograms, ms (a last bin holds everything above)."""


class Histogram:
    """Counts of values (ms) per bin of ``edges``: ``counts[k]`` holds edges[k-1] < x <=
    edges[k] (``counts[0]``: x <= edges[0]; the last: x > edges[-1])."""

    def __init__(self, edges: Sequence[float] = EDGES_MS) -> None:
        self.edges = tuple(edges)
        self.counts = [0] * (len(self.edges) + 1)
        self.n = 0
        self.max = 0.0
        self.total = 0.0

    def add(self, x_ms: float) -> None:
        self.counts[bisect.bisect_left(self.edges, x_ms)] += 1
        self.n += 1
        self.total += x_ms
        self.max = max(self.max, x_ms)

    def above(self, x_ms: float) -> int:
        """Values above the bin edge ``x_ms`` (one of :attr:`edges`)."""
        return sum(self.counts[self.edges.index(x_ms) + 1:])

    def text(self) -> str:
        """'<=0.1 ms: 12, 0.1-0.2 ms: 40, ..., >100 ms: 0 (mean 0.31 ms, max 4.2 ms)'."""
        labels = ([f'<={self.edges[0]:g}']
                  + [f'{a:g}-{b:g}' for a, b in zip(self.edges, self.edges[1:], strict=False)]
                  + [f'>{self.edges[-1]:g}'])
        parts = [f'{lab} ms: {n}' for lab, n in zip(labels, self.counts, strict=True) if n]
        mean = self.total / self.n if self.n else 0.0
        return (', '.join(parts) or 'none') + f' (mean {mean:.3g} ms, max {self.max:.3g} ms)'


class RealtimeStats:
    """Deadline misses and latencies of a realtime plant (module docstring); times in ns."""

    def __init__(self, h_ns: int) -> None:
        self.h_ns = h_ns
        self.step_latency = Histogram()
        self.answer_latency = Histogram()
        self.deadline_misses = 0
        self.late_answers = 0
        self.published = 0
        self._sent: dict[int, int] = {}   # stamp -> wall time of publication
        self._answered: set[int] = set()

    def published_step(self, n: int, skipped: int, t0: int, now: int) -> None:
        """Step ``n`` published at wall time ``now`` (``t0``: wall time of step 0), after
        ``skipped`` steps integrated without publication."""
        self.deadline_misses += skipped
        self.published += 1
        self.step_latency.add((now - (t0 + n * self.h_ns)) * 1e-6)
        stamp = n * self.h_ns
        self._sent[stamp] = now
        if len(self._sent) > 64:  # answers older than that count as never
            for s in sorted(self._sent)[:-64]:
                del self._sent[s]
                self._answered.discard(s)

    def answer(self, stamp: int, now: int) -> None:
        """A command stamped ``stamp`` arrived at ``now`` (only the first per step counts)."""
        sent = self._sent.get(stamp)
        if sent is None or stamp in self._answered:
            return
        self._answered.add(stamp)
        latency = now - sent
        self.answer_latency.add(latency * 1e-6)
        if latency > self.h_ns:
            self.late_answers += 1

    def summary(self) -> str:
        """One paragraph for the log."""
        return (f'{self.published} steps published, {self.deadline_misses} deadline misses '
                f'(steps never published: the plant came to them after the next was due), '
                f'{self.late_answers} answers later than one period; step latency (due -> '
                f'published): {self.step_latency.text()}; answer latency (published -> '
                f'command): {self.answer_latency.text()}')

    def values(self) -> dict[str, str]:
        """Key-values for /diagnostics."""
        return {'published': str(self.published),
                'deadline_misses': str(self.deadline_misses),
                'late_answers': str(self.late_answers),
                'step_latency_ms': self.step_latency.text(),
                'answer_latency_ms': self.answer_latency.text(),
                'histogram_edges_ms': ','.join(f'{e:g}' for e in EDGES_MS),
                'step_latency_counts': ','.join(map(str, self.step_latency.counts)),
                'answer_latency_counts': ','.join(map(str, self.answer_latency.counts))}


def pace(steps: int, h_ns: int, wall_ns: int) -> str:
    """'2000 steps in 2.10 s of wall time: 1.05 ms per step, 0.95x real time'."""
    if steps <= 0 or wall_ns <= 0:
        return f'{steps} steps'
    per = wall_ns / steps
    return (f'{steps} steps in {wall_ns * 1e-9:.2f} s of wall time: {per * 1e-6:.3f} ms per '
            f'step, {h_ns / per:.2f}x real time')
