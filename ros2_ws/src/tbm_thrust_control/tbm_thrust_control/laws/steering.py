"""Steering along the designed tunnel axis: the outer loop that turns the guidance system's
deviations into pitch and yaw set points for the attitude controller (docs/STEERING.md).

The cascade: guidance reading (ShieldGuidance) -> steering (this) -> attitude set points ->
attitude controller (smc, pid; unchanged, the inner loop) -> moments -> allocation -> zones.

``lookahead`` (the default for drives), per guidance reading, in each plane:

    e      = (dev_head + dev_tail) / 2                mean deviation of the shield (m)
    e_f   <- e_f - (a - a_d) ds                       predicted with the attitude estimate a
    e_f   <- e_f + ds / (L_f + ds) (e - e_f)          low-pass over L_f of advance (noise)
    c*     = clip(e_f / D + I, -c_max, c_max)         aim at the DTA a look-ahead D ahead
    I     <- I + e_f ds / (D T_i)                     unless c* is clipped, or the rate
                                                      limit binds in the direction I grows
    c     <- c + clip(c* - c, -r ds, r ds)            at most r (rad per m of advance)
    yaw_d  = design_yaw + c_h,   pitch_d = design_pitch + c_v

Signs (REP-103; deviations positive right / up): a shield right of the axis needs yaw to the
left (positive), one above it needs nose down (positive pitch), so c = +e/D in both planes.
With the shield's centre moving along its axis, de/ds = -(attitude - design attitude) = -c
once the inner loop tracks: e'' + e'/D + e/(D T_i) = 0, critically damped for T_i = 4 D, a
correction curve back to the axis over a few D.

The attitude estimate a (the attitude controller's fused estimate from the jacks' strokes
and the guidance, given to :meth:`LookaheadSteering.update`) predicts the deviation between
readings, de/ds = -(a - a_d): the low-pass then only averages the guidance's noise, with no
lag behind a deviation that changes (without it the filter trails a ramp of slope a - a_d by
(a - a_d) L_f: 2 mm at 4 mm/m). Without an estimate (None) the filter is the plain low-pass.

The design attitude (the mean of the DTA's directions at the head's and the tail's
stations) is the feed-forward of the curvature and of its change; the integral I takes what is
left (the inner loop's steady errors).
r = 1.2 mm/m per m (1.8 mm/m per 1.5 m segment) keeps the commanded change inside seed 001's
limit of 2 mm/m per segment with a margin for the inner loop's own excursions. A guidance
system's noise (~2 mm per reading, one reading per ~1 mm of advance) moves e/D by far more
per reading than r allows: unfiltered, the limiter would act on almost every reading and, if
that blocked the integral, the integral would never run; hence the low-pass e_f over L_f
(0.5 m: ~400 readings at 1 Hz and 1.2 mm/s, its lag 0.5 m << D) and the integral blocked only
where integrating would push a bound further. While the allocation saturates (a pressure limit
binds), c is frozen: no new attitude change is demanded that the zones cannot produce.

``none``: no steering; the drive's initial attitude set point is held (the scenario's own
set points, as the attitude scenarios have).

Only measured quantities enter: the guidance reading (station, deviations, design attitude),
the attitude controller's estimate and its allocation's saturation flag.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, Protocol

from tbm_thrust_control.spec import InputError, describe, param, validate, with_overrides

MM_M = 1e-3
"""rad per mm/m."""


@dataclasses.dataclass(frozen=True)
class GuidanceData:
    """One guidance reading (the ShieldGuidance fields, SI): station (m), deviations of the
    cutterhead and tail centres (m; horizontal positive right, vertical positive up), trends
    (rad), design attitude (rad, REP-103) and the tolerance level (0 ok, 1 warning, 2 alarm)."""

    station: float
    dev_h_head: float
    dev_v_head: float
    dev_h_tail: float
    dev_v_tail: float
    trend_h: float
    trend_v: float
    design_pitch: float
    design_yaw: float
    level: int = 0


class SteeringController(Protocol):
    """Outer loop: guidance reading -> (pitch_d, yaw_d) set points (rad)."""

    name: str

    def reset(self, pitch: float, yaw: float) -> None:
        """Start holding the set point (pitch, yaw) (rad) until the first reading."""

    def update(self, g: GuidanceData | None, saturated: bool,
               attitude: tuple[float, float] | None = None) -> tuple[float, float]:
        """Set points after the reading ``g`` (None: no new reading); ``saturated``: the
        allocation bound in its last step; ``attitude``: the attitude estimate (pitch,
        yaw; rad) now, if the steering may use it."""


@dataclasses.dataclass(frozen=True)
class LookaheadParams:
    """The look-ahead steering law (SI; mm/m = 1e-3 rad)."""

    lookahead: float = param(6.0, 'm', 0.5, 500.0,
                             'look-ahead distance D of the correction curve')
    max_correction: float = param(4.0 * MM_M, 'rad', 0.0, 0.05,
                                  'largest attitude correction |c| against the design attitude')
    integral_distance: float = param(24.0, 'm', 0.0, 1e5,
                                     'integral distance T_i of the correction (0: none; 4 D: '
                                     'critically damped)')
    filter_distance: float = param(0.5, 'm', 0.0, 100.0,
                                   'low-pass distance L_f of the deviation (0: none)')
    rate_limit: float = param(1.2 * MM_M, 'rad/m', 1e-6, 1.0,
                              'largest change of the correction per m of advance (1.8 mm/m '
                              'per 1.5 m segment: seed 001\'s 2 mm/m less a margin for the '
                              'inner loop)')
    predict: float = param(1.0, '1', 0.0, 1.0,
                           '1: predict the deviation between readings from the attitude '
                           'estimate (de/ds = -(a - a_d)); 0: the plain low-pass')

    def __post_init__(self) -> None:
        validate(self, 'steering.')
        if self.predict not in (0.0, 1.0):
            raise InputError(f'steering.predict = {self.predict:g}; allowed: 0 or 1')


@dataclasses.dataclass(frozen=True)
class NoParams:
    """No parameters."""


class HoldSteering:
    """``none``: holds the initial set point."""

    name = 'none'

    def __init__(self, params: NoParams) -> None:
        self.params = params
        self.sp = (0.0, 0.0)

    def reset(self, pitch: float, yaw: float) -> None:
        """Hold (pitch, yaw)."""
        self.sp = (pitch, yaw)

    def update(self, g: GuidanceData | None, saturated: bool,
               attitude: tuple[float, float] | None = None) -> tuple[float, float]:
        """The held set point."""
        return self.sp


class LookaheadSteering:
    """``lookahead``: module docstring."""

    name = 'lookahead'

    def __init__(self, params: LookaheadParams) -> None:
        self.params = params
        self.sp = (0.0, 0.0)
        self.c_v = self.c_h = 0.0
        self.i_v = self.i_h = 0.0
        self.station: float | None = None
        self.limited = False
        self.frozen = False
        self.e_f: list[float | None] = [None, None]

    def reset(self, pitch: float, yaw: float) -> None:
        """Hold (pitch, yaw) until the first reading; the correction starts from it then."""
        self.sp = (pitch, yaw)
        self.station = None
        self.e_f = [None, None]

    def _step(self, c: float, integral: float, e: float, ds: float) -> tuple[float, float]:
        p = self.params
        raw = e / p.lookahead + integral
        target = min(max(raw, -p.max_correction), p.max_correction)
        step = min(max(target - c, -p.rate_limit * ds), p.rate_limit * ds)
        rate_bound = step != target - c
        self.limited |= rate_bound or target != raw
        grows_into_bound = rate_bound and (e > 0.0) == (target - c > 0.0)
        if p.integral_distance > 0.0 and target == raw and not grows_into_bound:
            integral += e * ds / (p.lookahead * p.integral_distance)  # conditional
        return c + step, integral

    def _filtered(self, i: int, e: float, ds: float, drift: float | None) -> float:
        """The deviation low-passed over ``filter_distance`` of advance (plane i), predicted
        over ds with de/ds = -``drift`` (the estimated attitude less the design's) if given."""
        lf = self.params.filter_distance
        if self.e_f[i] is None or lf <= 0.0:
            self.e_f[i] = e
        elif ds > 0.0:
            if drift is not None:
                self.e_f[i] -= drift * ds  # type: ignore[operator]
            self.e_f[i] += ds / (lf + ds) * (e - self.e_f[i])  # type: ignore[operator]
        return float(self.e_f[i])  # type: ignore[arg-type]

    def update(self, g: GuidanceData | None, saturated: bool,
               attitude: tuple[float, float] | None = None) -> tuple[float, float]:
        """Set points after reading ``g`` with the attitude estimate ``attitude`` (pitch,
        yaw; rad) or None (module docstring)."""
        if g is None:
            return self.sp
        if self.station is None:  # the first reading: start from the held set point
            self.c_v = self.sp[0] - g.design_pitch
            self.c_h = self.sp[1] - g.design_yaw
            self.station = g.station
        ds = max(g.station - self.station, 0.0)
        self.station = max(self.station, g.station)
        self.limited = False
        self.frozen = saturated
        drift_v = drift_h = None
        if attitude is not None and self.params.predict:
            drift_v, drift_h = attitude[0] - g.design_pitch, attitude[1] - g.design_yaw
        e_v = self._filtered(0, 0.5 * (g.dev_v_head + g.dev_v_tail), ds, drift_v)
        e_h = self._filtered(1, 0.5 * (g.dev_h_head + g.dev_h_tail), ds, drift_h)
        if not saturated:
            self.c_v, self.i_v = self._step(self.c_v, self.i_v, e_v, ds)
            self.c_h, self.i_h = self._step(self.c_h, self.i_h, e_h, ds)
        self.sp = (g.design_pitch + self.c_v, g.design_yaw + self.c_h)
        return self.sp


@dataclasses.dataclass(frozen=True)
class SteeringEntry:
    """A registered steering controller: factory, default parameters, one-line summary."""

    factory: Callable[[Any], SteeringController]
    defaults: Any
    summary: str


STEERING: dict[str, SteeringEntry] = {
    'none': SteeringEntry(HoldSteering, NoParams(),
                          'no steering: the initial attitude set point is held'),
    'lookahead': SteeringEntry(LookaheadSteering, LookaheadParams(),
                               'correction curve to the DTA point a look-ahead ahead, on the '
                               'design attitude, rate-limited per m of advance'),
}


def entry(name: str) -> SteeringEntry:
    """The steering controller registered as ``name``, or :class:`InputError`."""
    try:
        return STEERING[name]
    except KeyError:
        raise InputError(f'unknown steering controller {name!r}; allowed: '
                         + ', '.join(sorted(STEERING))) from None


def make(name: str, overrides: Mapping[str, float]) -> SteeringController:
    """Steering controller ``name`` with validated ``steering.*`` overrides."""
    e = entry(name)
    if not dataclasses.fields(e.defaults) and overrides:
        raise InputError(f'--set steering.{sorted(overrides)[0]}: steering {name!r} has no '
                         'parameters')
    return e.factory(with_overrides(e.defaults, overrides, 'steering.'))


def parameters(name: str) -> list[tuple[str, Any, str, str]]:
    """(name, default, unit [range], doc) of steering ``name``'s parameters."""
    return describe(entry(name).defaults, 'steering.')
