"""Second-order proportional valves, discretised exactly for a held (zero-order-hold) command.

Seed 000 eqs. 1 and 7 model the PFCV (flow q1) and the PPRV (relief setting P1) as

    Y(s) / U(s) = K / (s^2/omega^2 + 2 zeta s/omega + 1),

i.e. y'' = omega^2 (K u - y) - 2 zeta omega y'. A digital controller holds u over a control
period, so the exact discrete map x(t + tau) = Phi(tau) x(t) + Gamma(tau) u, x = (y, y'), is
used: no integration error, stable for any tau. The command is saturated to [0, 1] first.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike

from tbm_thrust_control.estimators.nominal import valve_zoh

U_MIN = 0.0
U_MAX = 1.0
"""Valve command range (dimensionless fraction of the rated flow / pressure)."""


@dataclasses.dataclass(frozen=True)
class ValveMap:
    """Exact ZOH map of y'' = omega^2 (K u - y) - 2 zeta omega y' over a time ``tau`` (s)."""

    tau: float
    phi: tuple[tuple[float, float], tuple[float, float]]
    gamma: tuple[float, float]

    @classmethod
    def build(cls, K: float, omega: float, zeta: float, tau: float) -> ValveMap:
        """Phi = expm(Ac tau), Gamma = int_0^tau expm(Ac s) ds Bc, via one augmented expm
        (the same map the controllers' nominal valve models use)."""
        e = valve_zoh(K, omega, zeta, tau)
        return cls(tau=tau,
                   phi=((float(e[0, 0]), float(e[0, 1])), (float(e[1, 0]), float(e[1, 1]))),
                   gamma=(float(e[0, 2]), float(e[1, 2])))

    def apply(self, y: ArrayLike, yd: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(y, y') after ``tau`` from (y, y') with the command u held (already saturated)."""
        (p11, p12), (p21, p22) = self.phi
        g1, g2 = self.gamma
        y = np.asarray(y, dtype=float)
        yd = np.asarray(yd, dtype=float)
        u = np.asarray(u, dtype=float)
        return p11 * y + p12 * yd + g1 * u, p21 * y + p22 * yd + g2 * u


def saturate(u: ArrayLike) -> np.ndarray:
    """Clip a valve command to [U_MIN, U_MAX]."""
    return np.clip(np.asarray(u, dtype=float), U_MIN, U_MAX)
