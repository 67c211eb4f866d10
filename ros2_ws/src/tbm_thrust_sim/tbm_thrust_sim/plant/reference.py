"""Reference solutions with scipy's Radau (tests and benchmarks only, not a runtime path).

The *full* model of :mod:`tbm_thrust_sim.plant.machine`, written out independently of the compiled
kernel: the axial balance keeps its mass, M x'' = sum F_i - sum F_g,i (with the x' >= 0
reaction), where the plant takes the quasi-static limit; the jacks' contact with the ring is
evaluated continuously. Each control period is integrated separately with the commands held,
at tight tolerances, so the reference is the yardstick both for the fixed-step integrator and
for the quasi-static reduction.

State y = per zone (q1, q1', P1, P1', P), then (x, x', theta, theta', psi, psi').
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant.machine import ROTATION_IDEAL, ROTATION_LOCKED, MachineModel, MachineState
from tbm_thrust_sim.plant.valves import saturate
from tbm_thrust_sim.plant.zone import Ground, ZoneModel, ZoneState


def extensions(y: np.ndarray, model: MachineModel) -> np.ndarray:
    """Kinematic extension e_i of each jack from a reference state vector, m."""
    X, th, ps = y[5 * model.n], y[5 * model.n + 2], y[5 * model.n + 4]
    return np.array([s0 + X + z * th - yy * ps for yy, z, s0 in model.geo])


def machine_rhs(t: float, y: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                model: MachineModel, grounds: Sequence[Ground], mass: float,
                m_ideal: tuple[float, float], contact: np.ndarray) -> np.ndarray:
    """dy/dt of the full machine model (module docstring); ``contact``: which jacks bear
    on the ring (the integration stops at every change, see simulate_machine_reference)."""
    n = model.n
    Z = y[:5 * n].reshape(n, 5)
    X, Xd, th, om, ps, omp = y[5 * n:]
    dy = np.zeros_like(y)
    jack = np.zeros(n)
    ground = np.zeros(n)
    dg = np.zeros(n)
    for i, (p, g) in enumerate(zip(model.params, grounds, strict=True)):
        yi, zi, s0 = model.geo[i]
        e = s0 + X + zi * th - yi * ps
        s = min(max(e, 0.0), p.s_max)
        q1, q1d, P1, P1d, P = Z[i]
        v = contact[i] * (Xd + zi * om - yi * omp)
        q2 = p.K_r * max(P - max(P1, 0.0), 0.0)
        dy[5 * i:5 * i + 5] = (
            q1d, p.omega_n**2 * (p.K_sv * u1[i] - q1) - 2 * p.zeta_n * p.omega_n * q1d,
            P1d, p.omega_m**2 * (p.K_sp * u2[i] - P1) - 2 * p.zeta_m * p.omega_m * P1d,
            p.E / (p.V_dead + p.A * s) * (max(q1, 0.0) - q2 - p.A * v - p.Ctp * P))
        jack[i] = contact[i] * (p.A * P - p.F_f)
        dg[i] = g.b + float(g.delta_f(t))
        ground[i] = g.a * Xd + dg[i]
    F_net = float(np.sum(jack - ground))
    acc = F_net / mass
    if Xd <= 0.0 and acc < 0.0:
        acc = 0.0  # static reaction: the shield does not move backwards
        if np.sum(dg) > 0.0:  # ... equal to the jacks' total, shared like the loads
            ground = dg * np.sum(jack) / np.sum(dg)
    f_net = jack - ground
    m_th = float(np.sum(model.geo[:, 1] * f_net))
    m_ps = float(-np.sum(model.geo[:, 0] * f_net))
    dy[5 * n:5 * n + 2] = (Xd, acc)
    if model.mode != ROTATION_LOCKED:
        b = model.body
        assert b is not None
        unc = model.body_vec[10] > 0.0
        zeta = b.zeta0 + (b.dzeta_amp * math.cos(b.uncertainty_omega * t) if unc else 0.0)
        C = 2 * zeta * math.sqrt(b.k_theta * b.J)
        K = b.k_theta + (b.dk_theta * math.sin(b.uncertainty_omega * t) if unc else 0.0)
        w = b.w_amp * math.sin(b.w_omega * t) if unc else 0.0
        g0 = model.body_vec[9] * math.cos(th)
        if model.mode == ROTATION_IDEAL:
            m_th, m_ps = m_ideal
        dy[5 * n + 2:] = (om, (m_th + g0 + w - C * om - K * th) / b.J,
                          omp, (m_ps + w - C * omp - K * ps) / b.J)
    return dy


_ATOL_ZONE = (1e-12, 1e-10, 1e-3, 1e-1, 1e-3)
_ATOL_BODY = (1e-12, 1e-13, 1e-14, 1e-14, 1e-14, 1e-14)


def machine_vector(x: MachineState) -> np.ndarray:
    """The reference's state vector of a machine state (single run)."""
    return np.concatenate([np.asarray(x.Z, dtype=float).ravel(), np.asarray(x.S, dtype=float)])


def simulate_machine_reference(model: MachineModel, x0: MachineState,
                               commands: Sequence[tuple[Sequence[float], Sequence[float]]],
                               grounds: Sequence[Ground], mass: float,
                               moments: tuple[float, float] = (0.0, 0.0),
                               rtol: float = 1e-10, t_start: float = 0.0) -> np.ndarray:
    """States at the end of each control period from ``t_start``, shape (len(commands),
    5 N + 6), Radau; commands are (u1 per zone, u2 per zone), saturated as the plant does."""
    y = machine_vector(x0)
    atol = np.array(list(_ATOL_ZONE) * model.n + list(_ATOL_BODY))
    out = np.empty((len(commands), y.size))
    h = model.h
    s_max = np.array([p.s_max for p in model.params])
    contact = (extensions(y, model) < s_max).astype(float)
    for k, (u1, u2) in enumerate(commands):
        t0, t1 = t_start + k * h, t_start + (k + 1) * h
        while True:  # end stops: stop at each instant a jack leaves or regains the ring
            events = [_stroke_event(i, model, s_max[i], contact[i] > 0.0)
                      for i in range(model.n)]
            sol = solve_ivp(machine_rhs, (t0, t1), y, method='Radau', rtol=rtol,
                            atol=atol, events=events,
                            args=(saturate(u1), saturate(u2), model, grounds, mass, moments,
                                  contact))
            if not sol.success:
                raise RuntimeError(f'Radau failed at t = {t0:g} s: {sol.message}')
            y = sol.y[:, -1]
            if sol.status != 1:
                break
            t0 = float(sol.t[-1])
            for i, te in enumerate(sol.t_events):
                if len(te):
                    contact[i] = 1.0 - contact[i]
        out[k] = y
    return out


def _stroke_event(i: int, model: MachineModel, s_max: float, touching: bool) -> object:
    """Event of jack i reaching its end stop (``touching``) or coming back (not)."""
    def event(t: float, y: np.ndarray, *args: object) -> float:
        return float(extensions(y, model)[i] - s_max)
    event.terminal = True  # type: ignore[attr-defined]
    event.direction = 1.0 if touching else -1.0  # type: ignore[attr-defined]
    return event


def state_vector(x: ZoneState) -> np.ndarray:
    """(q1, q1', P1, P1', P, v, stroke) of a scalar :class:`ZoneState`."""
    return np.array([float(x.q1), float(x.q1d), float(x.P1), float(x.P1d), float(x.P),
                     float(x.v), float(x.stroke)])


def simulate_reference(p: ZoneParams, x0: ZoneState, commands: Sequence[tuple[float, float]],
                       ground: Ground, h: float, rtol: float = 1e-10) -> np.ndarray:
    """The single-zone bench with its piston mass M: states (q1, q1', P1, P1', P, v, stroke)
    at the end of each control period, shape (len(commands), 7)."""
    ZoneModel(p, h)  # validates h
    model = MachineModel([p], [(0.0, 0.0)], [0.0], h)
    v = state_vector(x0)
    x = model.initial_state()
    x.Z[0] = v[:5]
    x.S[0], x.S[1] = v[6], v[5]
    ref = simulate_machine_reference(model, x, [((u1,), (u2,)) for u1, u2 in commands],
                                     [ground], p.M, rtol=rtol)
    return np.column_stack([ref[:, :5], ref[:, 6], ref[:, 5]])
