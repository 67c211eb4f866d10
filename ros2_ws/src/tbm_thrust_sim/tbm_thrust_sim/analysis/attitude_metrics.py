"""Metrics of a shield run from its bag: tracking of ramp attitude set points, and zone
summaries (docs/MODEL.md, "Reading a shield bag").

A shield run's set points are ramps (seed 001: -0.0833'/min for 60 min) sampled at the
publish rate, so the step metrics of :mod:`tbm_thrust_control.metrics` do not apply. Per plane
(error e = set point - actual, rad):

- ``transient`` (s): the error's settling instant — from there on |e| stays within 1.2x the
  largest |e| of the run's second half (its steady band);
- ``low``, ``high``: the band of e after the transient; ``peak_to_peak`` = high - low;
- ``rms``: RMS of e after the transient; ``peak_initial``: max |e| during the transient;
- ``frequency`` (Hz) and ``amplitude``: the strongest spectral line of e after the
  transient above 0.05 Hz (Hann-windowed FFT, mean removed; slower content is drift), i.e.
  the oscillation if there is one —
  reported with ``explained`` true when it lies within 5 % of a frequency at which the
  scenario forces the shield, and ``forcing`` naming it: ``'disturbance'`` (seed 001:
  w = 20 sin(10 t) kN m, 1.59 Hz) or ``'parameter variation'`` (seed 001's soil stiffness
  Delta k sin(0.6 pi t), 0.30 Hz, acting on the absolute attitude: a moment Delta k_theta
  theta, ~0.8 kN m at theta = 10 mm/m, the shield's forced response, docs/MODEL.md);
  ``''`` and ``explained`` false for a line no forcing explains (the loop's own).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

PAPER_BAND = {'pitch': (-0.03, 0.02), 'yaw': (-0.013, 0.012)}
"""Seed 001's published tracking-error bands (§4), mm/m: the reference of every attitude
band ratio."""


@dataclasses.dataclass(frozen=True)
class PlaneMetrics:
    """Tracking metrics of one plane (rad, s, Hz); definitions in the module docstring."""

    transient: float
    low: float
    high: float
    peak_to_peak: float
    rms: float
    peak_initial: float
    frequency: float
    amplitude: float
    explained: bool
    forcing: str = ''

    def to_dict(self) -> dict[str, float | bool | str]:
        """JSON-ready."""
        return dataclasses.asdict(self)


def settle_index(t: np.ndarray, e: np.ndarray, fraction: float = 0.5) -> int:
    """First sample after which |e| stays within 1.2x the max |e| of the last ``fraction``."""
    steady = float(np.max(np.abs(e[t >= t[0] + (1 - fraction) * (t[-1] - t[0])])))
    outside = np.flatnonzero(np.abs(e) > 1.2 * steady)
    return 0 if outside.size == 0 else int(min(outside[-1] + 1, len(t) - 1))


LINE_FLOOR_HZ = 0.05
"""Spectral lines below this are drift (a set point ramp, a ground change), not oscillation."""


def dominant_line(t: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """(frequency Hz, amplitude) of the strongest spectral line of e above LINE_FLOOR_HZ
    (uniform samples); (0, 0) when there is none."""
    if len(e) < 8:
        return 0.0, 0.0
    dt = float(np.median(np.diff(t)))
    x = e - np.mean(e)
    win = np.hanning(len(x))
    spec = np.abs(np.fft.rfft(x * win)) * 2.0 / np.sum(win)
    freqs = np.fft.rfftfreq(len(x), dt)
    band = freqs >= LINE_FLOOR_HZ
    if not np.any(band):
        return 0.0, 0.0
    k = int(np.flatnonzero(band)[np.argmax(spec[band])])
    return float(freqs[k]), float(spec[k])


def forcing_hz(attitude: Mapping[str, float],
               uncertain: bool = True) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(disturbance, parameter variation) frequencies (Hz) of a run with these attitude
    parameters (tbm_thrust_control.attitude_params names): w_omega / 2 pi, uncertainty_omega /
    2 pi (seed 001: 1.59 Hz, 0.30 Hz); none of a forcing with zero amplitude, none at all
    without the uncertainty."""
    if not uncertain:
        return (), ()
    w = (attitude['w_omega'] / (2 * np.pi),) if attitude['w_amp'] > 0 else ()
    var = ((attitude['uncertainty_omega'] / (2 * np.pi),)
           if attitude['dk_amp'] > 0 or attitude['dzeta_amp'] > 0 else ())
    return w, var


def forcing_of(f: float, disturbance_hz: Sequence[float] = (),
               variation_hz: Sequence[float] = ()) -> str:
    """The forcing a line at f (Hz) is within 5 % of: 'disturbance', 'parameter variation'
    or '' (none)."""
    for name, freqs in (('disturbance', disturbance_hz), ('parameter variation', variation_hz)):
        if any(abs(f - fd) <= 0.05 * fd for fd in freqs if fd > 0):
            return name
    return ''


def plane_metrics(t: np.ndarray, error: np.ndarray, disturbance_hz: Sequence[float] = (),
                  variation_hz: Sequence[float] = ()) -> PlaneMetrics:
    """Metrics of one plane's error (any unit; the result is in the same unit);
    ``disturbance_hz``, ``variation_hz``: the frequencies of the scenario's disturbance
    moment and of its parameter variations (Hz)."""
    i = settle_index(t, error)
    after = error[i:]
    f, amp = dominant_line(t[i:], after)
    forcing = forcing_of(f, disturbance_hz, variation_hz)
    return PlaneMetrics(transient=float(t[i] - t[0]), low=float(after.min()),
                        high=float(after.max()), peak_to_peak=float(np.ptp(after)),
                        rms=float(np.sqrt(np.mean(after**2))),
                        peak_initial=float(np.max(np.abs(error[:i + 1]))), frequency=f,
                        amplitude=amp, explained=bool(forcing), forcing=forcing)
