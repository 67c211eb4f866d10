"""Thrust allocation: pitch/yaw moment demands + advance speed -> four zones' set points.

Zones 0 top, 1 right, 2 bottom, 3 left; forces act at radius r_z; REP-103 moments
M_pitch = (F0 - F2) r_z, M_yaw = (F1 - F3) r_z (tbm_thrust_sim.machine).

The four jacks push one rigid shield, so the allocation sets what each zone can own:
its chamber pressure (docs/CONTROL.md, "The cascade").

1. Common base force: the shield advances at v when sum F_i = sum (a_i v + b_i), so every
   zone gets Fb = a_i v + mean(b_hat): the mean of the zones' load estimates. Differences
   between the sectors' loads (a stratified face), the soil's rotational reaction and the
   weight's moment are moments, left to the attitude controller, so they are not counted
   twice.
2. Opposite pairs share the moment: F0 = Fb0 + dp, F2 = Fb2 - dp with
   (F0 - F2) r_z = M_pitch, i.e. dp = (M_pitch / r_z - (Fb0 - Fb2)) / 2; likewise dy for yaw.
   Each pair's sum, hence the total thrust, is unchanged; with no limit binding the moments
   are reproduced exactly.
3. Limits: every zone's pressure F_i/A in [p_min, p_max] and |P_top - P_bottom|,
   |P_right - P_left| <= dp_max (practice: ~100 bar). dp and dy are clipped to the interval
   these allow — a predictable saturation, reported, never hidden.
4. Set points: pressure F_i/A + margin, speed v for every zone (the jacks share the
   advance; a zone controller in the machine mode feeds its PFCV for it).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from tbm_thrust_control.spec import InputError, param, validate

BAR = 1e5


@dataclasses.dataclass(frozen=True)
class AllocationParams:
    """Limits and geometry of the allocation (SI)."""

    r_z: float = param(0.9 * 3.15, 'm', 0.1, 10.0, 'radius of the zone force resultants')
    area: float = param(0.0314159, 'm^2', 1e-4, 10.0, 'effective piston area per zone')
    p_min: float = param(0.0, 'Pa', 0.0, 1e9, 'lowest zone pressure')
    p_max: float = param(300 * BAR, 'Pa', 1e5, 1e9, 'highest zone pressure')
    dp_max: float = param(100 * BAR, 'Pa', 0.0, 1e9,
                          'largest pressure difference between opposite zones')
    margin: float = param(0.0, 'Pa', 0.0, 1e8,
                          'pressure set point above the allocated pressure')

    def __post_init__(self) -> None:
        validate(self, 'allocation.')
        if self.p_min >= self.p_max:
            raise InputError(f'allocation.p_min = {self.p_min:g} Pa must be below '
                             f'allocation.p_max = {self.p_max:g} Pa')


@dataclasses.dataclass(frozen=True)
class ZoneLoad:
    """A zone's (estimated) load model F = a v + b: a in N/(m/s), b in N."""

    a: float
    b: float


@dataclasses.dataclass(frozen=True)
class Allocation:
    """Result: per-zone forces (N), speed (m/s) and pressure (Pa) set points, achieved moments
    (N m), and whether a limit bound (pitch, yaw)."""

    forces: tuple[float, float, float, float]
    speeds: tuple[float, float, float, float]
    pressures: tuple[float, float, float, float]
    moments: tuple[float, float]
    saturated: tuple[bool, bool]


def _pair_interval(fb_plus: float, fb_minus: float,
                   p: AllocationParams) -> tuple[float, float]:
    """Interval of d with F+ = fb_plus + d and F- = fb_minus - d inside every limit."""
    A = p.area
    f_lo = p.p_min * A
    lo = max(f_lo - fb_plus, fb_minus - p.p_max * A,
             (fb_minus - fb_plus - p.dp_max * A) / 2)
    hi = min(p.p_max * A - fb_plus, fb_minus - f_lo,
             (fb_minus - fb_plus + p.dp_max * A) / 2)
    return lo, hi


def allocate(m_pitch: float, m_yaw: float, speed: float, loads: Sequence[ZoneLoad],
             p: AllocationParams) -> Allocation:
    """Zone set points for moment demands (N m) at advance speed ``speed`` (m/s)."""
    b_mean = sum(ld.b for ld in loads) / len(loads)
    fb = [ld.a * speed + b_mean for ld in loads]
    f = list(fb)
    saturated = []
    moments = []
    for plus, minus, m in ((0, 2, m_pitch), (1, 3, m_yaw)):
        d = (m / p.r_z - (fb[plus] - fb[minus])) / 2
        lo, hi = _pair_interval(fb[plus], fb[minus], p)
        if lo > hi:  # no feasible split: keep the base forces, report saturation
            d_c = 0.0
            saturated.append(True)
        else:
            d_c = min(max(d, lo), hi)
            saturated.append(d_c != d)
        f[plus], f[minus] = fb[plus] + d_c, fb[minus] - d_c
        moments.append((f[plus] - f[minus]) * p.r_z)
    speeds = (speed,) * 4
    pressures = tuple(fi / p.area + p.margin for fi in f)
    return Allocation(forces=(f[0], f[1], f[2], f[3]),
                      speeds=(speeds[0], speeds[1], speeds[2], speeds[3]),
                      pressures=(pressures[0], pressures[1], pressures[2], pressures[3]),
                      moments=(moments[0], moments[1]),
                      saturated=(saturated[0], saturated[1]))
