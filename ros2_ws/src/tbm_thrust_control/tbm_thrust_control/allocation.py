"""Thrust allocation: pitch/yaw moment demands + advance speed -> four zones' set points.

Zones 0 top, 1 right, 2 bottom, 3 left; forces act at radius r_z; REP-103 moments
M_pitch = (F0 - F2) r_z, M_yaw = (F1 - F3) r_z (tbm_thrust_sim.plant.machine).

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

The arithmetic is the compiled kernel :mod:`tbm_thrust_control.kernels.allocation_kernel`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence

import numpy as np

from tbm_thrust_control.kernels import allocation_kernel as alk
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

    @functools.cached_property
    def cfg(self) -> np.ndarray:
        """The kernel's parameter array (kernels.allocation_kernel ALLOC_*), packed once."""
        return alk.ALLOC.pack(r_z=self.r_z, area=self.area, p_min=self.p_min,
                              p_max=self.p_max, dp_max=self.dp_max, margin=self.margin)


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


def allocate(m_pitch: float, m_yaw: float, speed: float, loads: Sequence[ZoneLoad],
             p: AllocationParams) -> Allocation:
    """Zone set points for moment demands (N m) at advance speed ``speed`` (m/s), four
    zones (:func:`tbm_thrust_control.kernels.allocation_kernel.allocate`)."""
    if len(loads) != alk.N_ZONES:
        raise ValueError(f'the allocation needs {alk.N_ZONES} zone loads, got {len(loads)}')
    out = np.empty(alk.OUT_N)
    alk.allocate(p.cfg, np.array([ld.a for ld in loads], dtype=np.float64),
                 np.array([ld.b for ld in loads], dtype=np.float64), m_pitch, m_yaw, speed, out)
    return allocation_of(out, speed)


def allocation_of(out: np.ndarray, speed: float) -> Allocation:
    """The Allocation of a kernel's output array (OUT_* slots) at the speed set point."""
    v = out.tolist()
    f, pr, mo, sat = alk.OUT_FORCE, alk.OUT_PRESSURE, alk.OUT_MOMENT, alk.OUT_SATURATED
    return Allocation(forces=(v[f], v[f + 1], v[f + 2], v[f + 3]),
                      speeds=(speed, speed, speed, speed),
                      pressures=(v[pr], v[pr + 1], v[pr + 2], v[pr + 3]),
                      moments=(v[mo], v[mo + 1]),
                      saturated=(v[sat] != 0.0, v[sat + 1] != 0.0))
