"""The ROS-free fault handling of tbm_thrust_sim.nodes.common (runs without ROS): which
commands the plant applies (CommandGate), the report throttle, zone lists, the period check
(docs/ROS.md, "Faults and misuse")."""

from __future__ import annotations

import math

import pytest

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.nodes import common as c

H_NS = 1_000_000


def test_lockstep_gate_applies_only_the_answer_to_the_current_step() -> None:
    g = c.CommandGate(0, controlled=True, lockstep=True)
    now = 50 * H_NS
    ok = g.check(0, now, 0.5, 0.3, now)
    assert (ok.apply, ok.answer, ok.u1, ok.u2, ok.reason) == (True, True, 0.5, 0.3, None)
    # the hijack: one command stamped far ahead
    future = g.check(0, 100_000 * 1_000_000_000, 0.0, 0.0, now)
    assert (future.apply, future.answer, future.reason) == (False, False, 'future-stamp')
    assert g.check(3, now, 0.1, 0.1, now).reason == 'wrong-zone'
    assert g.check(0, now - 5 * H_NS, 0.1, 0.1, now).reason == 'stale-stamp'
    same = g.check(0, now, 0.5, 0.3, now)  # the same answer again (a re-sent step): silent
    assert (same.apply, same.answer, same.reason) == (False, True, None)
    other = g.check(0, now, 0.9, 0.3, now)  # a different answer to an answered step
    assert (other.apply, other.answer, other.reason) == (False, False, 'conflicting')
    assert g.counts == {'future-stamp': 1, 'wrong-zone': 1, 'stale-stamp': 1,
                        'conflicting': 1}
    assert g.rejected == 4


def test_gate_counts_a_non_finite_command_once_and_clamps_with_a_count() -> None:
    g = c.CommandGate(1, controlled=True, lockstep=True)
    nan = g.check(1, 7 * H_NS, math.nan, 0.2, 7 * H_NS)
    assert (nan.apply, nan.answer, nan.reason) == (False, True, 'non-finite')
    assert g.check(1, 7 * H_NS, math.nan, 0.2, 7 * H_NS).reason is None  # its repetition
    big = g.check(1, 8 * H_NS, 5.0, -3.0, 8 * H_NS)
    assert (big.apply, big.u1, big.u2, big.reason) == (True, 1.0, 0.0, 'clamped')
    assert g.counts == {'non-finite': 1, 'clamped': 1}
    assert g.rejected == 1  # clamped is applied, not rejected
    assert g.summary() == '1 rejected (non-finite 1), 1 clamped into [0, 1]'


def test_gate_of_an_uncontrolled_zone_and_before_the_start() -> None:
    assert c.CommandGate(2, False, True).check(2, 0, 0.5, 0.5, 0).reason == 'not-controlled'
    assert c.CommandGate(2, True, True).check(2, 0, 0.5, 0.5, None).reason == 'unsolicited'


def test_realtime_gate_takes_the_newest_not_from_the_future() -> None:
    g = c.CommandGate(0, controlled=True, lockstep=False)
    assert g.check(0, 3 * H_NS, 0.5, 0.5, 10 * H_NS).apply  # answers an older state: fine
    assert g.check(0, 2 * H_NS, 0.5, 0.4, 10 * H_NS).reason == 'stale-stamp'
    assert g.check(0, 11 * H_NS, 0.5, 0.4, 10 * H_NS).reason == 'future-stamp'
    assert g.check(0, 10 * H_NS, 0.6, 0.4, 10 * H_NS).apply


def test_throttle() -> None:
    t = c.Throttle(5)
    assert t('a', 0)
    assert not t('a', 4)
    assert t('b', 4)
    assert t('a', 5)
    t.reset('a')
    assert t('a', 6)


def test_zone_list() -> None:
    assert c.zone_list([2, 0, 2]) == [0, 2]
    for bad in (None, []):  # -p zones:=[] arrives as an unset value
        with pytest.raises(InputError, match=r'zones = \[\]; allowed: a non-empty subset'):
            c.zone_list(bad)
    with pytest.raises(InputError, match='subset of 0, 1, 2, 3'):
        c.zone_list([4])


def test_period_watch_ignores_a_timeout_but_names_a_real_mismatch() -> None:
    """Issue case 9: a timeout's 2 h gap is no period mismatch; a plant at 2 ms under a 1 ms
    controller is, and keeps being said (throttled); stamps off the grid too."""
    w = c.PeriodWatch(H_NS, realtime=False)
    stamps = [k * H_NS for k in range(20)] + [22 * H_NS] + [k * H_NS for k in range(23, 40)]
    assert not any(w.observe(s, s) for s in stamps)
    w2 = c.PeriodWatch(H_NS, realtime=False, every=10 * 2 * H_NS)
    said = [w2.observe(k * 2 * H_NS, k * 2 * H_NS) for k in range(60)]
    texts = [t for out in said for t in out]
    assert len(texts) >= 4
    assert all('steps every 0.002 s' in t for t in texts)
    w3 = c.PeriodWatch(2 * H_NS, realtime=False)
    assert any('not a multiple' in t for t in w3.observe(3 * H_NS, 0))


def test_period_watch_says_when_a_realtime_controller_meets_a_lockstep_plant() -> None:
    w = c.PeriodWatch(H_NS, realtime=True, window=1_000_000_000)
    # lockstep: 1 ms steps arriving every 3 ms of wall time -> 0.33x real time
    out = [t for k in range(2000) for t in w.observe(k * H_NS, 3 * k * H_NS)]
    assert out
    assert 'mode:=lockstep' in out[0]
    ok = c.PeriodWatch(H_NS, realtime=True, window=1_000_000_000)
    assert not [t for k in range(3000) for t in ok.observe(k * H_NS, k * H_NS)]
