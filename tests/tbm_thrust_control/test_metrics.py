"""Step-response metrics against independent analytic results on finely sampled signals."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from tbm_thrust_control.metrics import SegmentMetrics, segment_bounds, segment_metrics

DT = 1e-3  # s, sample period of the synthetic signals
BAND = 0.02


def time_grid(t_end: float, dt: float = DT) -> np.ndarray:
    return np.linspace(0.0, t_end, round(t_end / dt) + 1)


def assert_settling_within_one_sample(computed: float | None, exact: float, dt: float = DT) -> None:
    """The metric is the first sample after the last excursion: exact <= computed <= exact + dt."""
    assert computed is not None
    assert exact - 1e-9 <= computed <= exact + dt + 1e-9


# --- second-order helpers (standard form K ωn² / (s² + 2ζωn s + ωn²)) -------------------------

def second_order_error(tau: np.ndarray | float, zeta: float, wn: float) -> np.ndarray | float:
    """(y - r) / (r - y0) of the unit step response: -exp(-ζωn τ) sin(ωd τ + φ) / sqrt(1-ζ²)."""
    wd, phi = wn * math.sqrt(1 - zeta**2), math.acos(zeta)
    return -np.exp(-zeta * wn * tau) * np.sin(wd * tau + phi) / math.sqrt(1 - zeta**2)


def second_order_settling(zeta: float, wn: float, fraction: float) -> float:
    """Last time |error| = fraction·|step|, from the extrema |e(kπ/ωd)| = exp(-kπζ/sqrt(1-ζ²))."""
    wd, phi = wn * math.sqrt(1 - zeta**2), math.acos(zeta)
    decrement = math.pi * zeta / math.sqrt(1 - zeta**2)
    k_last = math.floor(math.log(1 / fraction) / decrement)  # last extremum above the band
    t_peak, t_zero = k_last * math.pi / wd, ((k_last + 1) * math.pi - phi) / wd
    return brentq(lambda s: abs(float(second_order_error(s, zeta, wn))) - fraction, t_peak, t_zero,
                  xtol=1e-12)


def brute_force_settling(t: np.ndarray, abs_error: np.ndarray, width: float) -> float | None:
    """First sample from which the suffix maximum of |e| stays inside the band."""
    suffix_max = np.maximum.accumulate(abs_error[::-1])[::-1]
    inside = np.flatnonzero(suffix_max <= width)
    return None if inside.size == 0 else float(t[inside[0]] - t[0])


# --- single steps ---------------------------------------------------------------------------

def test_first_order_step_matches_analytic() -> None:
    r, tau, t_end = 6.4e6, 1.5, 20.0  # Pa, s, s
    t = time_grid(t_end)
    y = r * (1 - np.exp(-t / tau))
    (seg,) = segment_metrics(t, y, np.full_like(t, r))

    assert (seg.t_start, seg.t_end, seg.setpoint, seg.initial, seg.step) == (0.0, t_end, r, 0.0, r)
    assert seg.overshoot == 0.0
    assert seg.overshoot_pct == 0.0
    assert_settling_within_one_sample(seg.settling_time, tau * math.log(1 / BAND))
    assert seg.iae == pytest.approx(r * tau * (1 - math.exp(-t_end / tau)), rel=1e-6)
    assert seg.peak_error == pytest.approx(r)
    a = t_end - 0.2 * t_end  # window [a, T] of the last 20 %
    decay = math.exp(-2 * a / tau) - math.exp(-2 * t_end / tau)
    mean_square = r**2 * tau / 2 * decay / (t_end - a)
    assert seg.rms_ss == pytest.approx(math.sqrt(mean_square), rel=2e-3)


def test_rms_over_whole_segment_with_ss_fraction_one() -> None:
    r, tau, t_end = 2.0e-4, 0.5, 4.0
    t = time_grid(t_end)
    (seg,) = segment_metrics(t, r * (1 - np.exp(-t / tau)), np.full_like(t, r), ss_fraction=1.0)
    mean_square = r**2 * tau / 2 * (1 - math.exp(-2 * t_end / tau)) / t_end
    assert seg.rms_ss == pytest.approx(math.sqrt(mean_square), rel=1e-5)


def test_first_order_step_on_irregular_samples() -> None:
    r, tau, t_end = 1.0e-3, 1.0, 10.0
    rng = np.random.default_rng(0)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.8, 9999) * DT)])
    t *= t_end / t[-1]
    (seg,) = segment_metrics(t, r * (1 - np.exp(-t / tau)), np.full_like(t, r))
    assert_settling_within_one_sample(seg.settling_time, tau * math.log(1 / BAND),
                                      dt=float(np.diff(t).max()))
    assert seg.iae == pytest.approx(r * tau * (1 - math.exp(-t_end / tau)), rel=1e-5)


@pytest.mark.parametrize('zeta', [0.2, 0.45, 0.7])
def test_underdamped_second_order_step(zeta: float) -> None:
    r, wn, t_end = 2.0e-4, 2.0, 40.0  # m/s, rad/s, s
    t = time_grid(t_end)
    y = r + r * second_order_error(t, zeta, wn)
    (seg,) = segment_metrics(t, y, np.full_like(t, r))

    overshoot_pct = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert seg.overshoot_pct == pytest.approx(overshoot_pct, rel=1e-5)
    assert seg.overshoot == pytest.approx(r * overshoot_pct / 100, rel=1e-5)
    exact = second_order_settling(zeta, wn, BAND)
    assert_settling_within_one_sample(seg.settling_time, exact)
    assert seg.settling_time == brute_force_settling(t, np.abs(y - r), BAND * r)
    envelope = math.log(1 / (BAND * math.sqrt(1 - zeta**2))) / (zeta * wn)
    assert seg.settling_time is not None
    assert seg.settling_time <= envelope + DT
    wd, phi = wn * math.sqrt(1 - zeta**2), math.acos(zeta)
    zeros = [(k * math.pi - phi) / wd for k in range(1, 40) if (k * math.pi - phi) / wd < t_end]
    iae, _ = quad(lambda s: abs(float(second_order_error(s, zeta, wn))), 0, t_end, points=zeros,
                  limit=500, epsabs=1e-13)
    assert seg.iae == pytest.approx(r * iae, rel=1e-6)


def test_down_step_overshoot_is_below_new_setpoint() -> None:
    r_hi, r_lo, t_step, zeta, wn = 9.6e6, 6.4e6, 5.0, 0.3, 1.5  # Pa, Pa, s, -, rad/s
    # long enough that the ringing is gone from the steady-state window (e^-20 at its start):
    # the settled value is then the set point and the overshoot the analytic one
    t = time_grid(60.0)
    r = np.where(t < t_step, r_hi, r_lo)
    tau = np.clip(t - t_step, 0.0, None)
    y = np.where(t < t_step, r_hi, r_lo + (r_lo - r_hi) * second_order_error(tau, zeta, wn))
    hold, down = segment_metrics(t, y, r)

    assert hold.step == 0.0
    assert hold.overshoot == 0.0
    assert hold.overshoot_pct is None
    assert hold.settling_time == 0.0
    assert hold.iae == 0.0
    assert down.t_start == pytest.approx(t_step)
    assert down.initial == r_hi
    assert down.step == r_lo - r_hi
    overshoot_pct = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert down.overshoot_pct == pytest.approx(overshoot_pct, rel=1e-5)
    assert down.overshoot == pytest.approx((r_hi - r_lo) * overshoot_pct / 100, rel=1e-5)
    # Band is ±2 % of the new set point, i.e. a fraction 0.02·r_lo/|step| of the step.
    exact = second_order_settling(zeta, wn, BAND * r_lo / (r_hi - r_lo))
    assert_settling_within_one_sample(down.settling_time, exact)


@pytest.mark.parametrize('amplitude', [-1.5e-4, 1.0e-4])
def test_zero_step_disturbance_segment(amplitude: float) -> None:
    """Constant set point, load change at t_d: y - r = A·x·e^(1-x), x = (t - t_d)/tau, peak A."""
    r0, t_d, tau, t_end = 1.0e-3, 8.0, 0.8, 20.0  # m/s, s, s, s
    t = time_grid(t_end)
    x = np.clip(t - t_d, 0.0, None) / tau
    y = r0 + amplitude * x * np.exp(1 - x)
    before, after = segment_metrics(t, y, np.full_like(t, r0), extra_boundaries=[t_d])

    assert before.peak_error == 0.0
    assert before.settling_time == 0.0
    assert after.t_start == pytest.approx(t_d)
    assert after.initial == r0
    assert after.step == 0.0
    assert after.overshoot_pct is None
    assert after.overshoot == pytest.approx(abs(amplitude), rel=1e-6)
    assert after.peak_error == pytest.approx(abs(amplitude), rel=1e-6)
    fraction = BAND * r0 / abs(amplitude)
    x_settle = brentq(lambda s: s * math.exp(1 - s) - fraction, 1.0, 50.0, xtol=1e-12)
    assert_settling_within_one_sample(after.settling_time, tau * x_settle)
    x_end = (t_end - t_d) / tau
    iae = abs(amplitude) * tau * math.e * (1 - (1 + x_end) * math.exp(-x_end))
    assert after.iae == pytest.approx(iae, rel=1e-6)


# --- several segments -------------------------------------------------------------------------

def test_piecewise_setpoint_with_extra_boundaries() -> None:
    tau, t_end = 1.0, 40.0
    changes = [(0.0, 1.0), (10.0, 2.0), (25.0, 0.5)]  # (time s, set point)
    t = time_grid(t_end)
    r = np.select([t >= c for c, _ in changes[::-1]], [v for _, v in changes[::-1]])
    y = np.empty_like(t)
    y_start = 0.0
    for k, (t_k, r_k) in enumerate(changes):
        t_next = changes[k + 1][0] if k + 1 < len(changes) else np.inf
        piece = (t >= t_k) & (t < t_next)
        y[piece] = r_k + (y_start - r_k) * np.exp(-(t[piece] - t_k) / tau)
        y_start = r_k + (y_start - r_k) * math.exp(-(t_next - t_k) / tau)

    extra = [18.0, 25.0, 18.0004, -5.0, 99.0]  # 25 coincides; 18.0004 is between samples
    bounds = segment_bounds(t, r, extra)
    starts = [t[i0] for i0, _ in bounds]
    assert starts == pytest.approx([0.0, 10.0, 18.0, 18.001, 25.0])
    assert bounds[0][0] == 0
    assert bounds[-1][1] == t.size
    assert all(i1 == j0 for (_, i1), (j0, _) in itertools.pairwise(bounds))

    segs = segment_metrics(t, y, r, extra_boundaries=extra)
    assert [s.setpoint for s in segs] == [1.0, 2.0, 2.0, 2.0, 0.5]
    assert [s.initial for s in segs] == [0.0, 1.0, 2.0, 2.0, 2.0]
    assert [s.step for s in segs] == [1.0, 1.0, 0.0, 0.0, -1.5]
    assert [s.overshoot_pct is None for s in segs] == [False, False, True, True, False]
    for seg, (i0, i1) in zip(segs, bounds, strict=False):
        assert (seg.t_start, seg.t_end) == (t[i0], t[i1 - 1])
        e_start = abs(y[i0] - seg.setpoint)  # first-order decay from the segment's first sample
        iae = e_start * tau * (1 - math.exp(-(seg.t_end - seg.t_start) / tau))
        assert seg.iae == pytest.approx(iae, rel=1e-6, abs=1e-12)
        assert seg.overshoot == pytest.approx(0.0 if seg.step else e_start, abs=1e-12)
    assert_settling_within_one_sample(
        segs[4].settling_time, tau * math.log(abs(y[bounds[4][0]] - 0.5) / (BAND * 0.5)))


def test_segment_bounds_without_changes_is_one_segment() -> None:
    t = time_grid(1.0)
    assert segment_bounds(t, np.ones_like(t)) == [(0, t.size)]
    assert segment_bounds(t, np.ones_like(t), [0.0, 1.5]) == [(0, t.size)]


# --- settling edge cases, zero set point, serialisation --------------------------------------

def test_signal_that_never_settles_gives_none() -> None:
    r, tau = 1.0, 1.5
    t = time_grid(3.0)  # ends at e = r·e^-2 ≈ 0.135 r, outside ±2 %
    (seg,) = segment_metrics(t, r * (1 - np.exp(-t / tau)), np.full_like(t, r))
    assert seg.settling_time is None


def test_signal_always_inside_band_settles_at_zero() -> None:
    t = time_grid(2.0)
    y = 5.0 + 0.05 * np.sin(3 * t)  # |e| <= 1 % of 5
    (seg,) = segment_metrics(t, y, np.full_like(t, 5.0))
    assert seg.settling_time == 0.0


def test_zero_setpoint_uses_abs_band() -> None:
    y0, tau, abs_band = 1.0e-4, 0.5, 2.0e-6
    t = time_grid(5.0)
    y = y0 * np.exp(-t / tau)
    r = np.zeros_like(t)
    (seg,) = segment_metrics(t, y, r, abs_band=abs_band)
    assert seg.step == -y0
    assert_settling_within_one_sample(seg.settling_time, tau * math.log(y0 / abs_band))
    with pytest.raises(ValueError, match='abs_band'):
        segment_metrics(t, y, r)


def test_to_dict_is_json_serialisable() -> None:
    t = time_grid(1.0)
    (seg,) = segment_metrics(t, 1 - np.exp(-t / 0.1), np.ones_like(t))
    d = seg.to_dict()
    assert list(d) == list(SegmentMetrics.__dataclass_fields__)
    assert json.loads(json.dumps(d)) == d


# --- invalid input ----------------------------------------------------------------------------

T3, Y3, R3 = np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.5, 0.9]), np.ones(3)


@pytest.mark.parametrize(('kwargs', 'message'), [
    ({'t': np.zeros((3, 1))}, 't must be 1-D'),
    ({'t': np.array([0.0, np.nan, 0.2])}, 't must be finite'),
    ({'t': np.array([0.0, 0.1, 0.1])}, 't must be strictly increasing'),
    ({'t': [0.0], 'y': [0.0], 'r': [1.0]}, 't must have at least 2 samples'),
    ({'y': np.zeros(2)}, 'y must have the same length as t'),
    ({'r': np.zeros(4)}, 'r must have the same length as t'),
    ({'y': np.array([0.0, np.inf, 1.0])}, 'y must be finite'),
    ({'r': np.ones((1, 3))}, 'r must be 1-D'),
    ({'band': 0.0}, r'band must be in \(0, 1\)'),
    ({'band': 1.0}, r'band must be in \(0, 1\)'),
    ({'ss_fraction': 0.0}, r'ss_fraction must be in \(0, 1\]'),
    ({'ss_fraction': 1.2}, r'ss_fraction must be in \(0, 1\]'),
    ({'abs_band': -1.0}, 'abs_band must be finite and > 0'),
    ({'extra_boundaries': [np.nan]}, 'extra_boundaries must be finite'),
])
def test_invalid_input_raises_naming_the_argument(kwargs: dict, message: str) -> None:
    args = {'t': T3, 'y': Y3, 'r': R3, **kwargs}
    with pytest.raises(ValueError, match=message):
        segment_metrics(args.pop('t'), args.pop('y'), args.pop('r'), **args)


def test_segment_bounds_validates_input() -> None:
    with pytest.raises(ValueError, match='r must have the same length as t'):
        segment_bounds(T3, np.ones(2))
    with pytest.raises(ValueError, match='t must be strictly increasing'):
        segment_bounds(T3[::-1], R3)


def test_recovery_overshoot_of_a_disturbance_and_offset_of_a_settled_signal() -> None:
    """A load-step-like dip of 0.15 below the set point, then 0.02 above on the way back:
    overshoot (peak deviation) 0.15, recovery overshoot 0.02. A down-step that settles 0.3
    below its set point after undershooting it by 0.5: offset -0.3, overshoot 0.2 (beyond
    the settled value: the one definition, that of ``tbm-sim analyze`` and the report)."""
    t = np.linspace(0.0, 10.0, 1001)
    y = np.where(t < 1.0, 1.0, 1.0 - 0.15 * np.exp(-3.0 * (t - 1.0)))
    y = y + 0.02 * np.exp(-(t - 6.0) ** 2)
    (m,) = segment_metrics(t, y, np.ones_like(t))
    assert m.overshoot == pytest.approx(0.15)
    assert m.recovery_overshoot == pytest.approx(0.02, rel=1e-3)
    t2 = np.linspace(0.0, 10.0, 1001)
    y2 = np.where(t2 < 1.0, 2.0, 0.7 - 0.2 * np.exp(-((t2 - 2.0) / 0.3) ** 2))
    r2 = np.where(t2 < 1.0, 2.0, 1.0)
    m2 = segment_metrics(t2, y2, r2)[1]
    assert m2.settled_offset == pytest.approx(-0.3, abs=1e-9)
    assert m2.overshoot == pytest.approx(0.2, rel=1e-3)
    assert m2.overshoot_pct == pytest.approx(20.0, rel=1e-3)
    assert m2.recovery_overshoot == m2.overshoot


def test_a_step_that_settles_off_its_set_point_has_an_offset_not_an_overshoot() -> None:
    """The review's case (load-step's down-step of the pressure set point): the chamber falls
    monotonically onto the load line 0.34 bar below the new set point. Overshoot 0 (it never
    passes its settled value), offset -0.34 bar; an up-step settling 0.3 bar below its set
    point after passing its settled value by 0.1 bar: overshoot 0.1 bar, though it never
    reached the set point."""
    bar = 1e5
    t = np.linspace(0.0, 60.0, 6001)
    r = np.where(t < 10.0, 74 * bar, 64 * bar)
    y = np.where(t < 10.0, 73.7 * bar, 63.66 * bar + 10.04 * bar * np.exp(-(t - 10.0) / 2.0))
    down = segment_metrics(t, y, r)[1]
    assert down.settled_offset == pytest.approx(-0.34 * bar, rel=1e-6)
    assert down.overshoot == 0.0
    assert down.overshoot_pct == 0.0
    r_up = np.where(t < 10.0, 64 * bar, 74 * bar)
    y_up = np.where(t < 10.0, 63.7 * bar,
                    73.7 * bar + 0.1 * bar * np.exp(-((t - 15.0) / 1.0) ** 2)
                    - 10.0 * bar * np.exp(-(t - 10.0) / 0.2))
    up = segment_metrics(t, y_up, r_up)[1]
    assert up.settled_offset == pytest.approx(-0.3 * bar, rel=1e-6)
    assert up.overshoot == pytest.approx(0.1 * bar, rel=1e-3)
