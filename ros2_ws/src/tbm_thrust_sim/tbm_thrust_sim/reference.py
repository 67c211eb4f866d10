"""Reference solution of the zone model with scipy's Radau (tests and benchmarks only).

Integrates the same equations as :mod:`tbm_thrust_sim.zone` as one smooth-where-possible ODE
y = (q1, q1', P1, P1', P, v, stroke), each control period separately with the command held,
at tight tolerances. It is the yardstick for the fixed-step integrator, not a runtime path.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.valves import saturate
from tbm_thrust_sim.zone import Ground, ZoneState


def zone_rhs(t: float, y: np.ndarray, u1: float, u2: float, ground: Ground,
             p: ZoneParams) -> np.ndarray:
    """dy/dt of the zone model (module docstring of :mod:`tbm_thrust_sim.zone`)."""
    q1, q1d, P1, P1d, P, v, s = y
    q2 = p.K_r * max(P - max(P1, 0.0), 0.0)
    g1 = p.E / (p.V0 + p.A * s)
    d = p.F_f + ground.a * v + ground.b + float(ground.delta_f(t))
    force = P * p.A - d
    dv = force / p.M
    if v <= 0.0 and dv < 0.0:
        dv = 0.0  # static reaction: the piston does not run backwards
    return np.array([
        q1d,
        p.omega_n**2 * (p.K_sv * u1 - q1) - 2 * p.zeta_n * p.omega_n * q1d,
        P1d,
        p.omega_m**2 * (p.K_sp * u2 - P1) - 2 * p.zeta_m * p.omega_m * P1d,
        g1 * (max(q1, 0.0) - q2 - p.A * v - p.Ctp * P),
        dv,
        v,
    ])


def state_vector(x: ZoneState) -> np.ndarray:
    """(q1, q1', P1, P1', P, v, stroke) of a scalar :class:`ZoneState`."""
    return np.array([float(x.q1), float(x.q1d), float(x.P1), float(x.P1d), float(x.P),
                     float(x.v), float(x.stroke)])


def simulate_reference(p: ZoneParams, x0: ZoneState, commands: Sequence[tuple[float, float]],
                       ground: Ground, h: float, rtol: float = 1e-10) -> np.ndarray:
    """States at the end of each control period (shape (len(commands), 7)), Radau."""
    y = state_vector(x0)
    atol = np.array([1e-12, 1e-10, 1e-3, 1e-1, 1e-3, 1e-13, 1e-12])
    out = np.empty((len(commands), 7))
    for n, (u1, u2) in enumerate(commands):
        t0 = n * h
        u1s, u2s = float(saturate(u1)), float(saturate(u2))
        sol = solve_ivp(zone_rhs, (t0, t0 + h), y, method='Radau', rtol=rtol, atol=atol,
                        args=(u1s, u2s, ground, p))
        if not sol.success:
            raise RuntimeError(f'Radau failed at t = {t0:g} s: {sol.message}')
        y = sol.y[:, -1]
        out[n] = y
    return out
