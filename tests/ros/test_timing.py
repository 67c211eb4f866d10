"""The plant's wall-clock bookkeeping (tbm_thrust_sim.nodes.timing; pure Python, runs
everywhere): histogram bins, realtime deadline misses and late answers, the lockstep pace."""

from __future__ import annotations

import pytest

from tbm_thrust_sim.nodes.timing import EDGES_MS, Histogram, RealtimeStats, pace

H_NS = 1_000_000


def test_histogram_bins_and_text() -> None:
    h = Histogram((0.5, 1.0, 2.0))
    for x in (0.1, 0.5, 0.7, 1.0, 1.5, 9.0):
        h.add(x)
    assert h.counts == [2, 2, 1, 1]  # x <= 0.5, 0.5 < x <= 1, 1 < x <= 2, x > 2
    assert h.above(1.0) == 2
    assert h.n == 6
    assert h.max == 9.0
    assert h.text() == ('<=0.5 ms: 2, 0.5-1 ms: 2, 1-2 ms: 1, >2 ms: 1 '
                        '(mean 2.13 ms, max 9 ms)')
    assert Histogram().text().startswith('none')


def test_realtime_stats_count_misses_and_late_answers() -> None:
    rt = RealtimeStats(H_NS)
    t0 = 10_000_000_000
    rt.published_step(1, 0, t0, t0 + H_NS + 300_000)       # 0.3 ms after its due time
    rt.answer(1 * H_NS, t0 + H_NS + 500_000)                # 0.2 ms round trip
    rt.answer(1 * H_NS, t0 + H_NS + 900_000)                # a second answer: not counted
    rt.published_step(4, 2, t0, t0 + 4 * H_NS + 1_500_000)  # steps 2, 3 never published
    rt.answer(4 * H_NS, t0 + 4 * H_NS + 3_000_000)          # 1.5 ms: later than a period
    rt.answer(7 * H_NS, t0 + 8 * H_NS)                      # a step never published
    assert rt.published == 2
    assert rt.deadline_misses == 2
    assert rt.late_answers == 1
    assert rt.answer_latency.n == 2
    assert rt.step_latency.counts[EDGES_MS.index(0.5)] == 1   # 0.2 < 0.3 <= 0.5
    assert rt.step_latency.counts[EDGES_MS.index(2.0)] == 1   # 1 < 1.5 <= 2
    values = rt.values()
    assert values['deadline_misses'] == '2'
    assert values['step_latency_counts'].split(',')[EDGES_MS.index(2.0)] == '1'
    assert '2 deadline misses' in rt.summary()


def test_pace() -> None:
    assert pace(2000, H_NS, 4_000_000_000) == ('2000 steps in 4.00 s of wall time: 2.000 ms '
                                               'per step, 0.50x real time')
    assert pace(0, H_NS, 5) == '0 steps'


@pytest.mark.parametrize('edges', [(0.1, 0.2), EDGES_MS])
def test_every_value_lands_in_one_bin(edges: tuple[float, ...]) -> None:
    h = Histogram(edges)
    for k in range(1000):
        h.add(k * 0.137)
    assert sum(h.counts) == 1000
