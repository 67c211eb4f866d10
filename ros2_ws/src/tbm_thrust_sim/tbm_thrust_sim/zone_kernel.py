"""Compiled inner loop of the zone plant (numba): one substep of the scheme in ``zone.py``.

Plain scalar arithmetic, compiled once per machine (``cache=True``): a Python/numpy version
of the same step cost ~110 us per control step (measured, README "Performance"), this one
~1 us. :mod:`tbm_thrust_sim.zone` documents the equations and the method; this module only
holds the arithmetic, shared by the single-run and the batch entry points.

Packed arguments (built by ``ZoneModel``):
- ``pv``: (A, Ctp, E, V0, M, F_f, K_r) — SI plant parameters;
- ``maps``: 24 floats — PFCV over gamma*hs, PFCV over hs, PPRV over gamma*hs, PPRV over hs,
  each (phi11, phi12, phi21, phi22, gamma1, gamma2) of the exact valve map;
- ground: (a, b, dF amplitude, dF frequency Hz, dF phase rad).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
N_STATE = 7
"""(q1, q1', P1, P1', P, v, stroke)."""


@njit(cache=True)
def _valve(maps: np.ndarray, o: int, y: float, yd: float, u: float) -> tuple[float, float]:
    return (maps[o] * y + maps[o + 1] * yd + maps[o + 4] * u,
            maps[o + 2] * y + maps[o + 3] * yd + maps[o + 5] * u)


@njit(cache=True)
def stage(P_r: float, v_r: float, c: float, g1: float, q1: float, P1: float, d0: float,
          a: float, pv: np.ndarray) -> tuple[float, float]:
    """Solve P = P_r + c g1 (q1+ - q2(P) - A v(P) - Ctp P) exactly, with
    v(P) = max(0, (M v_r + c (A P - d0)) / (M + c a)): implicit Euler of the piston with the
    v >= 0 reaction. The residual in P is increasing, convex and piecewise linear, so Newton
    from P_r ends on the root after a few iterations (docs/MODEL.md).
    """
    A, Ctp, M, K_r = pv[0], pv[1], pv[4], pv[6]
    q1p = max(q1, 0.0)
    P1p = max(P1, 0.0)
    den = M + c * a
    alpha = c * A / den
    beta = (M * v_r - c * d0) / den
    cg = c * g1
    Pk = P_r
    for _ in range(12):
        opened = Pk > P1p
        v_unc = alpha * Pk + beta
        moving = v_unc > 0.0
        q2 = K_r * (Pk - P1p) if opened else 0.0
        vk = v_unc if moving else 0.0
        F = Pk - P_r - cg * (q1p - q2 - A * vk - Ctp * Pk)
        dF = 1.0 + cg * ((K_r if opened else 0.0) + (A * alpha if moving else 0.0) + Ctp)
        step = F / dF
        Pk -= step
        if abs(step) <= 1e-12 * (1.0 + abs(Pk)):
            break
    return Pk, max(alpha * Pk + beta, 0.0)


@njit(cache=True)
def advance(x: np.ndarray, u1: float, u2: float, t: float, hs: float, n_sub: int,
            pv: np.ndarray, maps: np.ndarray, ground: np.ndarray) -> None:
    """Advance the state vector ``x`` (N_STATE floats, in place) by n_sub substeps of hs."""
    A, E, V0, F_f = pv[0], pv[2], pv[3], pv[5]
    a, b, dfa, dff, dfp = ground[0], ground[1], ground[2], ground[3], ground[4]
    c = GAMMA * hs
    q1, q1d, P1, P1d, P, v, s = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
    for k in range(n_sub):
        tk = t + k * hs
        g1 = E / (V0 + A * s)
        q1_a, _ = _valve(maps, 0, q1, q1d, u1)
        q1_b, q1d_b = _valve(maps, 6, q1, q1d, u1)
        P1_a, _ = _valve(maps, 12, P1, P1d, u2)
        P1_b, P1d_b = _valve(maps, 18, P1, P1d, u2)
        d0_a = F_f + b + dfa * math.sin(2.0 * math.pi * dff * (tk + c) + dfp)
        d0_b = F_f + b + dfa * math.sin(2.0 * math.pi * dff * (tk + hs) + dfp)
        Pa, va = stage(P, v, c, g1, q1_a, P1_a, d0_a, a, pv)
        kP = (Pa - P) / c
        kv = (va - v) / c
        Pb, vb = stage(P + (1.0 - GAMMA) * hs * kP, v + (1.0 - GAMMA) * hs * kv, c, g1,
                       q1_b, P1_b, d0_b, a, pv)
        s = s + hs * ((1.0 - GAMMA) * va + GAMMA * vb)
        q1, q1d, P1, P1d, P, v = q1_b, q1d_b, P1_b, P1d_b, Pb, vb
    x[0], x[1], x[2], x[3], x[4], x[5], x[6] = q1, q1d, P1, P1d, P, v, s


@njit(cache=True)
def advance_batch(X: np.ndarray, u1: np.ndarray, u2: np.ndarray, held1: np.ndarray,
                  held2: np.ndarray, rejected: np.ndarray, t: float, hs: float, n_sub: int,
                  PV: np.ndarray, MAPS: np.ndarray, GROUND: np.ndarray) -> None:
    """:func:`advance` for each row of X (n, N_STATE); PV, MAPS, GROUND are per row.

    Commands: a finite pair is clipped to [0, 1] and stored in held1/held2; a non-finite
    one is ignored (the held pair is used) and counted in ``rejected`` (all in place).
    """
    for i in range(X.shape[0]):
        if math.isfinite(u1[i]) and math.isfinite(u2[i]):
            held1[i] = min(max(u1[i], 0.0), 1.0)
            held2[i] = min(max(u2[i], 0.0), 1.0)
        else:
            rejected[i] += 1
        advance(X[i], held1[i], held2[i], t, hs, n_sub, PV[i], MAPS[i], GROUND[i])
