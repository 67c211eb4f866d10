"""The shield's attitude from what a shield measures: the jacks' strokes fused with the guidance
system's delayed fixes and, optionally, an inclinometer (``--set fusion.…``).

The guidance system (laser / total station) gives the absolute pitch and yaw once every 1-5 s,
about a second late, to ~0.1 mm/m; the four stroke transducers, read every control step, give
the shield's rotation relative to the ring it pushes on to a fraction of a µrad (SI units
throughout: m, rad, s; 1 mm/m = 1e-3 rad). Per plane:

    odometry      d = (s_top - s_bottom) / (2 r)  (pitch),  d = (s_right - s_left) / (2 r)
                  (yaw); with one jack off the ring the 3-jack form of a rigid ring
                  (s_top + s_bottom - s_right - s_left = const)
    continuity    c = d + off;  off re-referenced at every change of the jacks used, so c
                  does not jump (the unknown taper of a new ring never enters)
    fix           nu = g - (b_hat + c(t_fix)): the odometry of the instant the fix was taken
                  (a ring buffer of c), never a held or stale fix
    offset        b_hat by a Kalman filter: b a random walk of intensity
                  q_b = sigma_g^2 T / tau^2 (T the nominal fix period), R = sigma_g^2; at the
                  nominal rate the filter averages the fixes over ~tau (gain ~T/tau)
    estimate      theta_hat = b_hat + c

The inclinometer (pitch) is a second measurement y = b + beta + c + noise with its own bias
beta (a second random-walk state). Its reading must already be corrected for the lever arm
and the shield's accelerations by the caller (2 m off the pivot, a 10 rad/s oscillation
reads as ~0.65 mm/m of apparent tilt).

The arithmetic is :mod:`tbm_thrust_control.kernels.fusion_kernel` (equations, layouts of
``cfg`` and ``st``); this class packs the parameters, converts seconds to steps and reads the
state back for :meth:`AttitudeFusion.health`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tbm_thrust_control.kernels import fusion_kernel as fk
from tbm_thrust_control.spec import InputError, param, validate

MM_M = 1e-3
"""One mm/m in rad (small angles)."""

ZONES = ('top', 'right', 'bottom', 'left')


@dataclasses.dataclass(frozen=True)
class FusionParams:
    """The fused attitude estimator's settings (``--set fusion.<name>``)."""

    guidance_sigma: float = param(
        0.05 * MM_M, 'rad', 1e-9, 0.01,
        "the guidance fix's noise, 1 sigma (the realistic sensor preset's 0.05 mm/m)")
    tau: float = param(
        300.0, 's', 1.0, 1e6,
        'time constant of the offset filter at the nominal fix period: it averages the '
        'fixes over ~tau')
    fix_period: float = param(
        1.0, 's', 1e-3, 1e3, "the guidance's nominal update interval T (q_b from tau)")
    initial_sigma: float = param(
        0.01, 'rad', 1e-9, 0.1, 'uncertainty of the attitude before the first fix')
    buffer: float = param(
        5.0, 's', 0.0, 60.0, 'odometry kept: the oldest fix that is compensated (older: '
        'rejected)')
    debounce: float = param(
        0.5, 's', 0.0, 60.0, 'a bearing flag must hold this long before its jack is used '
        '(pressurised and settled on the ring)')
    max_stroke_rate: float = param(
        1.0, 'm/s', 1e-3, 1e3, 'a faster stroke change is a discontinuity (a re-seat), '
        'not motion: the jack is re-referenced')
    fix_timeout: float = param(
        10.0, 's', 0.0, 1e5, 'health: no fix taken for longer raises the no-fix flag')
    inclinometer: float = param(0, '1', 0, 1, '1: fuse the inclinometer pitch; 0: ignore it')
    inclinometer_sigma: float = param(
        0.1 * MM_M, 'rad', 1e-9, 0.1, "the inclinometer reading's noise, 1 sigma")
    inclinometer_delay: float = param(
        0.0, 's', 0.0, 10.0, 'age of an inclinometer reading (whole control periods)')
    inclinometer_bias_sigma: float = param(
        0.01, 'rad', 0.0, 0.1, "uncertainty of the inclinometer's bias (mounting) at the "
        'start')
    inclinometer_bias_walk: float = param(
        1e-6, 'rad/s^0.5', 0.0, 1e-2, "random walk of the inclinometer's bias (temperature "
        'drift)')

    bearing_pressure: float = param(
        5e5, 'Pa', 0.0, 1e8, 'a jack counts as bearing on the ring above this chamber '
        'pressure (the caller judges it from the zones\' readings)')
    stroke_max: float = param(2.0, 'm', 0.1, 10.0, "the cylinders' stroke (their end stop)")
    stroke_margin: float = param(
        1e-3, 'm', 0.0, 1.0, 'a jack this close to its end stop counts as off the ring '
        '(the shoe lifts off)')

    def __post_init__(self) -> None:
        validate(self, 'fusion.')


def _steps(name: str, seconds: float, h: float, whole: bool = False) -> int:
    steps = seconds / h
    if whole and abs(steps - round(steps)) > 1e-6:
        raise InputError(f'fusion.{name} = {seconds:g} s must be a whole number of control '
                         f'periods ({h:g} s)')
    return round(steps)


def config(params: FusionParams, h: float, radius: float) -> np.ndarray:
    """The kernel's ``cfg`` (fusion_kernel.CFG layout) for ``params`` at control period h
    (s) and jack-circle radius ``radius`` (m; the zones' resultants, r_z)."""
    validate(params, 'fusion.')
    if not (math.isfinite(h) and 1e-6 <= h <= 1.0):
        raise InputError(f'control period {h!r} s out of range; allowed: 1e-06 .. 1 s')
    if not (math.isfinite(radius) and 0.1 <= radius <= 10.0):
        raise InputError(f'jack-circle radius {radius!r} m out of range; allowed: 0.1 .. 10 m')
    p = params
    cfg = np.zeros(fk.CFG_SIZE)
    cfg[fk.C_H] = h
    cfg[fk.C_K] = 1.0 / (2.0 * radius)
    cfg[fk.C_DEBOUNCE] = _steps('debounce', p.debounce, h)
    cfg[fk.C_JUMP] = p.max_stroke_rate * h
    cfg[fk.C_NBUF] = _steps('buffer', p.buffer, h) + 1
    cfg[fk.C_R_G] = p.guidance_sigma ** 2
    cfg[fk.C_Q_B] = p.guidance_sigma ** 2 * p.fix_period / p.tau ** 2
    cfg[fk.C_P0_B] = p.initial_sigma ** 2
    cfg[fk.C_INCL] = 1.0 if p.inclinometer else 0.0
    cfg[fk.C_R_I] = p.inclinometer_sigma ** 2
    cfg[fk.C_Q_X] = p.inclinometer_bias_walk ** 2
    cfg[fk.C_P0_X] = p.inclinometer_bias_sigma ** 2
    age = _steps('inclinometer_delay', p.inclinometer_delay, h, whole=True)
    if age >= cfg[fk.C_NBUF]:
        raise InputError(f'fusion.inclinometer_delay = {p.inclinometer_delay:g} s exceeds '
                         f'fusion.buffer = {p.buffer:g} s')
    cfg[fk.C_INCL_AGE] = age
    cfg[fk.C_TIMEOUT] = _steps('fix_timeout', p.fix_timeout, h)
    return cfg


def _mask_zones(mask: float) -> tuple[str, ...]:
    m = int(mask)
    return tuple(z for i, z in enumerate(ZONES) if (m >> i) & 1)


PLANE_JACKS = {fk.F_HOLD: (), fk.F_FULL: (0, 2), fk.F_NO_A: (1, 2, 3), fk.F_NO_B: (0, 1, 3)}
"""Zones of the pitch plane's odometry form (yaw: the same with the roles of the pairs
swapped, :data:`YAW_JACKS`)."""
YAW_JACKS = {fk.F_HOLD: (), fk.F_FULL: (1, 3), fk.F_NO_A: (0, 2, 3), fk.F_NO_B: (0, 1, 2)}


class AttitudeFusion:
    """The fused attitude estimator of one shield (module docstring): ``step`` once per
    control period h (s) with the four strokes, their bearing flags and whatever fix or
    inclinometer reading arrived; ``radius`` (m) is the jack circle's (the zones' force
    resultants, r_z). Before its first fix (or :meth:`reset`) the estimate's offset is
    unknown (``health()['initialized']`` False)."""

    def __init__(self, params: FusionParams, h: float, radius: float) -> None:
        self.params, self.h, self.radius = params, float(h), float(radius)
        self.cfg = config(params, self.h, self.radius)
        self.st = np.zeros(fk.state_size(self.cfg))
        fk.fusion_init(self.cfg, self.st)
        self._strokes = np.zeros(4)
        self._bearing = np.ones(4)

    def _load(self, strokes: Sequence[float] | np.ndarray,
              bearing: Sequence[float] | np.ndarray | None) -> None:
        self._strokes[:] = strokes
        self._bearing[:] = 1.0 if bearing is None else bearing

    def step(self, strokes: Sequence[float] | np.ndarray,
             bearing: Sequence[float] | np.ndarray | None = None,
             fix_pitch: float = math.nan, fix_yaw: float = math.nan, fix_age: float = 0.0,
             fix_fresh: bool = False, incl_pitch: float = math.nan,
             incl_fresh: bool = False) -> tuple[float, float]:
        """The estimate (pitch, yaw), rad, after this step's readings.

        ``strokes``: the four strokes, m (zones 0 top, 1 right, 2 bottom, 3 left);
        ``bearing``: 1 where the jack bears on the ring, pressurised (None: all four);
        ``fix_pitch``, ``fix_yaw`` (rad) with ``fix_fresh``: a guidance fix that arrived in
        this step, taken ``fix_age`` s ago (rounded to whole steps); ``incl_pitch`` (rad)
        with ``incl_fresh``: an inclinometer reading (``fusion.inclinometer_delay`` old).
        A reading not flagged fresh is ignored (pass the held value or NaN alike)."""
        self._load(strokes, bearing)
        age = float(round(fix_age / self.h))
        out: tuple[float, float] = fk.fusion_step(
            self.cfg, self.st, self._strokes, self._bearing, float(fix_pitch),
            float(fix_yaw), age, 1.0 if fix_fresh else 0.0, float(incl_pitch),
            1.0 if incl_fresh else 0.0)
        return out

    def reset(self, pitch: float, yaw: float, strokes: Sequence[float] | np.ndarray,
              bearing: Sequence[float] | np.ndarray | None = None,
              sigma: float | None = None) -> None:
        """Start from a known attitude (a hand-over from a controller that measured it):
        theta_hat = ``pitch``, psi_hat = ``yaw`` (rad) at the readings ``strokes`` (m) and
        ``bearing``, each with uncertainty ``sigma`` (rad; default ``guidance_sigma``, one
        fix's). The odometry starts there; fixes taken before are not used."""
        self._load(strokes, bearing)
        s = self.params.guidance_sigma if sigma is None else float(sigma)
        fk.fusion_reset(self.cfg, self.st, self._strokes, self._bearing, float(pitch),
                        float(yaw), s * s)

    def has_fix(self) -> bool:
        """Whether a guidance fix has been used (before it the estimate's offset b is
        unknown: the attitude loop is given its set point, attitude_loop.attitude_step)."""
        return bool(self.st[fk.S_FIXES] > 0.0)

    def all_jacks(self) -> bool:
        """Whether the last step used all four jacks (every one bearing and debounced)."""
        return int(self.st[fk.S_MASK]) == 15

    @property
    def estimate(self) -> tuple[float, float]:
        """The last estimate (pitch, yaw), rad."""
        return float(self.st[fk.S_OUT + fk.PITCH]), float(self.st[fk.S_OUT + fk.YAW])

    def health(self) -> dict[str, Any]:
        """The estimator's state for diagnostics (SI units):

        ``innovation_pitch``, ``innovation_yaw`` (rad): g - (b_hat + c) of the last fix;
        ``innovation_inclinometer`` (rad); ``fix_age`` (s): since the last fix used was
        taken (since the start if none); ``fix_latency`` (s): its age when it arrived;
        ``no_fix``: fix_age > ``fusion.fix_timeout``; ``fixes``, ``fixes_rejected``
        (flagged fresh but too old, not newer or not finite), ``inclinometer_readings``;
        ``jacks``: zones used now; ``jacks_pitch``, ``jacks_yaw``: those of each plane's
        odometry (empty: held); ``rereferences``; ``ring_residual`` (rad):
        (s_top + s_bottom - s_right - s_left)/(2 r) since all four were taken into use (0
        for a rigid ring: what the 3-jack forms assume); ``sigma_pitch``, ``sigma_yaw``
        (rad): the offset's standard deviation now; ``inclinometer_bias`` and its
        ``inclinometer_bias_sigma`` (rad); ``initialized``: a fix was used or the
        estimator was reset."""
        st, cfg, h = self.st, self.cfg, self.h
        n = float(st[fk.S_N])
        fixes = int(st[fk.S_FIXES])
        since = float(n - 1.0 - st[fk.S_FIX_M]) if fixes else n
        age = max(since, 0.0) * h

        def sigma(p: int) -> float:
            grow = (n - 1.0 - st[fk.S_T_UPD + p]) * h
            var = float(st[fk.S_PBB + p] + cfg[fk.C_Q_B] * max(grow, 0.0))
            return math.sqrt(max(var, 0.0))

        return {
            'innovation_pitch': float(st[fk.S_NU + fk.PITCH]),
            'innovation_yaw': float(st[fk.S_NU + fk.YAW]),
            'innovation_inclinometer': float(st[fk.S_NU_I]),
            'fix_age': age,
            'fix_latency': float(st[fk.S_FIX_AGE]) * h if fixes else math.nan,
            'no_fix': bool(age > cfg[fk.C_TIMEOUT] * h),
            'fixes': fixes,
            'fixes_rejected': int(st[fk.S_REJECTED]),
            'inclinometer_readings': int(st[fk.S_INCL_N]),
            'jacks': _mask_zones(st[fk.S_MASK]),
            'jacks_pitch': tuple(ZONES[i] for i in PLANE_JACKS[float(st[fk.S_FORM])]),
            'jacks_yaw': tuple(ZONES[i] for i in YAW_JACKS[float(st[fk.S_FORM + 1])]),
            'rereferences': int(st[fk.S_REREF]),
            'ring_residual': float(st[fk.S_RING_RES]),
            'sigma_pitch': sigma(fk.PITCH),
            'sigma_yaw': sigma(fk.YAW),
            'inclinometer_bias': float(st[fk.S_X + fk.PITCH]),
            'inclinometer_bias_sigma': math.sqrt(max(float(st[fk.S_PXX + fk.PITCH]), 0.0)),
            'initialized': fixes > 0 or st[fk.S_RESET] != 0.0,
        }
