"""Step-response metrics per set-point segment (docs/INTERFACE.md, "Metrics").

Plain numpy, SI units in and out: times in s, signals and set points in the signal's own unit
(m/s for speed, Pa for pressure). The tracking error is ``e = y - r`` (actual minus desired, the
sign of seed 000's ``e1 = x1 - x1d``).

A *segment* is a maximal run of samples ``[i0, i1)`` over which the set point ``r`` is constant,
further split at ``extra_boundaries`` (e.g. a load step, or the other loop's set-point change).
A segment spans the sample times ``t[i0] .. t[i1 - 1]``; every metric uses only those samples, so
the one sample period between a segment's last sample and the next segment's first is not
counted anywhere. Metrics are sample-exact (no interpolation between samples):

- ``initial``: the previous segment's set point; for the first segment, ``y[0]``.
- ``step = setpoint - initial``. It is "~0" when ``|step| <= 1e-9 * scale`` with
  ``scale = max(|setpoint|, |initial|, max |y|)`` over the segment (same test for ``setpoint``).
- ``settled_offset`` (signal unit, signed): the mean of ``y - r`` over the steady-state window
  (the last ``ss_fraction`` of the segment, the window of ``rms_ss``); ``setpoint +
  settled_offset`` is the *settled value* (e.g. a chamber pressure settling on the load line
  below its set point).
- ``overshoot`` (signal unit, >= 0): for a step, ``max(0, max(sign(step) * (y - setpoint -
  settled_offset)))`` over the transient (the samples before the steady-state window; all of
  them if the window is the whole segment), the peak excursion beyond the settled value in the
  step's direction: the classical overshoot, against the final value (a monotone approach has
  none, exactly; it is the excursion beyond the set point when the signal settles on it).
  A signal that settles off its set point has an offset, not an
  overshoot: a down-step of the pressure set point whose chamber settles 0.34 bar below it on
  the load line shows ``settled_offset`` -0.34 bar and the overshoot of its transient only.
  For a ~0 step (constant set point, a disturbance segment): ``max |y - setpoint|``, the peak
  deviation.
- ``overshoot_pct`` (%): ``100 * overshoot / |step|``; ``None`` for a ~0 step.
- ``settling_time`` (s, from ``t[i0]``): inside the band means ``|y - setpoint| <= w`` with
  ``w = band * |setpoint|`` (``w = abs_band`` when the set point is ~0). If every sample is
  inside: 0. If the signal is not inside for good over at least the steady-state window (the last
  ``ss_fraction`` of the segment, the window of ``rms_ss``) — the last sample outside, or an
  oscillation that merely happens to be inside at the end: ``None`` (not settled within the
  segment). Otherwise the time of the first sample after the last one outside the band, minus
  ``t[i0]``. For a continuous signal the true settling time lies in ``(result - dt, result]``.
- ``iae`` (signal unit * s): ``∫ |y - r| dt`` by the trapezoid rule over the segment's samples.
- ``rms_ss`` (signal unit): over the window of samples with ``t >= t_end - ss_fraction * (t_end -
  t_start)``, ``sqrt(∫ e² dt / (t_end - t_w))`` (trapezoid; ``t_w`` = first window sample); the
  plain ``|e|`` when the window holds a single sample.
- ``peak_error`` (signal unit): ``max |y - r|`` over the segment.
- ``recovery_overshoot`` (signal unit, >= 0): for a ~0 step (a disturbance), the largest
  excursion beyond the set point on the side opposite to the peak error, after the peak — the
  overshoot of the recovery (a load step dips the speed, the controller may overshoot on the
  way back); for a step, ``overshoot`` (the one definition).
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

__all__ = ['SegmentMetrics', 'segment_bounds', 'segment_metrics']

_REL_TOL = 1e-9  # |x| <= _REL_TOL * scale counts as ~0 (relative to the segment's signal scale)


@dataclass(frozen=True)
class SegmentMetrics:
    """Metrics of one set-point segment; definitions and units in the module docstring."""

    t_start: float  # s, first sample of the segment
    t_end: float  # s, last sample of the segment
    setpoint: float  # signal unit
    initial: float  # signal unit, value the step starts from
    step: float  # signal unit, setpoint - initial
    overshoot: float  # signal unit, >= 0
    overshoot_pct: float | None  # % of |step|; None when the step is ~0
    settling_time: float | None  # s from t_start; None when not settled at t_end
    iae: float  # signal unit * s
    rms_ss: float  # signal unit
    peak_error: float  # signal unit
    settled_offset: float = 0.0  # signal unit, signed
    recovery_overshoot: float = 0.0  # signal unit, >= 0

    def to_dict(self) -> dict[str, float | None]:
        """Field name -> value (plain Python floats or None), e.g. for JSON."""
        return asdict(self)


def _as_1d_finite(name: str, values: npt.ArrayLike) -> npt.NDArray[np.float64]:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise ValueError(f'{name} must be 1-D, got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite (no NaN or inf)')
    return array


def _validate_time(t: npt.ArrayLike) -> npt.NDArray[np.float64]:
    t_arr = _as_1d_finite('t', t)
    if t_arr.size < 2:
        raise ValueError(f't must have at least 2 samples, got {t_arr.size}')
    if not np.all(np.diff(t_arr) > 0.0):
        raise ValueError('t must be strictly increasing')
    return t_arr


def _check_same_length(t: np.ndarray, **others: np.ndarray) -> None:
    for name, array in others.items():
        if array.size != t.size:
            raise ValueError(f'{name} must have the same length as t ({t.size}), got {array.size}')


def segment_bounds(
    t: npt.ArrayLike, r: npt.ArrayLike, extra_boundaries: npt.ArrayLike = ()
) -> list[tuple[int, int]]:
    """Index ranges ``[i0, i1)`` over which the set point ``r`` is constant.

    A new segment starts at every sample ``i`` with ``r[i] != r[i-1]`` (exact comparison: set
    points are piecewise constant and copied, not computed) and at the first sample with
    ``t[i] >= b`` for each extra boundary time ``b`` (s); boundaries at or before ``t[0]`` or
    after ``t[-1]`` split nothing. The ranges are ordered, non-empty and cover ``0 .. len(t)``.
    """
    t_arr = _validate_time(t)
    r_arr = _as_1d_finite('r', r)
    _check_same_length(t_arr, r=r_arr)
    extra = _as_1d_finite('extra_boundaries', np.atleast_1d(np.asarray(extra_boundaries, float)))

    starts = {0, *(np.flatnonzero(r_arr[1:] != r_arr[:-1]) + 1).tolist()}
    starts.update(int(i) for i in np.searchsorted(t_arr, extra, side='left') if 0 < i < t_arr.size)
    edges = [*sorted(starts), t_arr.size]
    return [(i0, i1) for i0, i1 in itertools.pairwise(edges)]


# numpy >= 2 names it trapezoid; the numpy 1.26 of Ubuntu 24.04 (ROS 2 Jazzy) only has trapz
trapezoid = getattr(np, 'trapezoid', None) or getattr(np, 'trapz')  # noqa: B009


def _is_negligible(value: float, scale: float) -> bool:
    return abs(value) <= _REL_TOL * scale


def _settling_time(t: np.ndarray, abs_error: np.ndarray, band_width: float,
                   ss_fraction: float) -> float | None:
    outside = np.flatnonzero(abs_error > band_width)
    if outside.size == 0:
        return 0.0
    last_outside = int(outside[-1])
    if last_outside == t.size - 1:
        return None
    settled = float(t[last_outside + 1])
    if settled > t[-1] - ss_fraction * (t[-1] - t[0]):  # inside for less than the window
        return None
    return settled - float(t[0])


def _rms_window(t: np.ndarray, error: np.ndarray, ss_fraction: float) -> float:
    t_cut = t[-1] - ss_fraction * (t[-1] - t[0])
    window = t >= t_cut
    t_w, e_w = t[window], error[window]
    if t_w.size < 2:
        return float(abs(e_w[-1]))
    return float(np.sqrt(trapezoid(e_w**2, t_w) / (t_w[-1] - t_w[0])))


def _one_segment(
    t: np.ndarray, y: np.ndarray, setpoint: float, initial: float,
    band: float, ss_fraction: float, abs_band: float | None,
) -> SegmentMetrics:
    error = y - setpoint
    abs_error = np.abs(error)
    peak_error = float(abs_error.max())
    scale = max(abs(setpoint), abs(initial), float(np.abs(y).max()))
    step = setpoint - initial

    window = t >= t[-1] - ss_fraction * (t[-1] - t[0])
    offset = float(np.mean(error[window]))
    if _is_negligible(step, scale):
        overshoot, overshoot_pct = peak_error, None
        k = int(np.argmax(abs_error))
        recovery = max(0.0, float(np.max(-np.sign(error[k]) * error[k:])))
    else:
        transient = ~window if np.any(~window) else window
        overshoot = max(0.0, float(np.max(np.sign(step) * (error[transient] - offset))))
        overshoot_pct = 100.0 * overshoot / abs(step)
        recovery = overshoot

    if _is_negligible(setpoint, scale):
        if abs_band is None:
            raise ValueError(
                f'abs_band is required: the set point of the segment starting at t={t[0]:g} s is '
                f'~0, so the relative band ±band·|setpoint| is empty')
        band_width = abs_band
    else:
        band_width = band * abs(setpoint)

    return SegmentMetrics(
        t_start=float(t[0]), t_end=float(t[-1]), setpoint=float(setpoint),
        initial=float(initial), step=float(step), overshoot=overshoot,
        overshoot_pct=overshoot_pct,
        settling_time=_settling_time(t, abs_error, band_width, ss_fraction),
        iae=float(trapezoid(abs_error, t)),
        rms_ss=_rms_window(t, error, ss_fraction), peak_error=peak_error,
        settled_offset=offset, recovery_overshoot=recovery,
    )


def segment_metrics(
    t: npt.ArrayLike, y: npt.ArrayLike, r: npt.ArrayLike, *,
    band: float = 0.02, ss_fraction: float = 0.2,
    extra_boundaries: npt.ArrayLike = (), abs_band: float | None = None,
) -> list[SegmentMetrics]:
    """Step-response metrics of signal ``y`` tracking set point ``r``, one per segment.

    Args:
        t: sample times (s), 1-D, finite, strictly increasing, at least 2 samples.
        y: measured signal (any SI unit), same length as ``t``.
        r: set point (same unit as ``y``), same length as ``t``, piecewise constant.
        band: settling band as a fraction of ``|setpoint|``, in (0, 1); docs/INTERFACE.md uses 2 %.
        ss_fraction: trailing fraction of each segment's duration for ``rms_ss``, in (0, 1].
        extra_boundaries: additional segment boundary times (s), see :func:`segment_bounds`.
        abs_band: settling band half-width (signal unit, > 0) used when a set point is ~0;
            required if any segment has a ~0 set point.

    Returns:
        One :class:`SegmentMetrics` per segment, in time order (definitions in the module doc).

    Raises:
        ValueError: naming the offending argument and its allowed range.
    """
    t_arr = _validate_time(t)
    y_arr = _as_1d_finite('y', y)
    r_arr = _as_1d_finite('r', r)
    _check_same_length(t_arr, y=y_arr, r=r_arr)
    if not 0.0 < band < 1.0:
        raise ValueError(f'band must be in (0, 1), got {band}')
    if not 0.0 < ss_fraction <= 1.0:
        raise ValueError(f'ss_fraction must be in (0, 1], got {ss_fraction}')
    if abs_band is not None and not (np.isfinite(abs_band) and abs_band > 0.0):
        raise ValueError(f'abs_band must be finite and > 0 (or None), got {abs_band}')

    results: list[SegmentMetrics] = []
    for i0, i1 in segment_bounds(t_arr, r_arr, extra_boundaries):
        initial = float(r_arr[i0 - 1]) if i0 > 0 else float(y_arr[0])
        results.append(_one_segment(
            t_arr[i0:i1], y_arr[i0:i1], float(r_arr[i0]), initial, band, ss_fraction, abs_band))
    return results
