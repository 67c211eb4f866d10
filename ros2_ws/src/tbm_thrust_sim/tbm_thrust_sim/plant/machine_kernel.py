"""Compiled step of the whole machine (numba): N thrust zones pushing one rigid shield.

:mod:`tbm_thrust_sim.plant.machine` documents the model and the method; this module holds only the
arithmetic, shared by the four-zone shield, the single-zone bench (N = 1, rotation locked)
and the batch (Monte Carlo) entry points.

Packed arguments (built by :mod:`tbm_thrust_sim.plant.machine`):

- ``Z`` (N, 5): per zone (q1, q1', P1, P1', P) — PFCV flow and rate, PPRV setting and rate,
  chamber pressure (SI);
- ``S`` (6,): shield (x, x', theta, theta', psi, psi') — advance (m), advance speed (m/s,
  the algebraic value of the last stage), pitch (rad), pitch rate, yaw, yaw rate;
- ``contact`` (N,): 1.0 while jack i's shoe bears on the ring (stroke < s_max), else 0.0;
- ``zp`` (N, 7): (A, Ctp, E, V_dead, F_f, K_r, s_max);
- ``maps`` (N, 24): exact valve maps (PFCV over gamma*hs, over hs; PPRV likewise), each
  (phi11, phi12, phi21, phi22, gamma1, gamma2);
- ``gr`` (N, 5): sector ground (a, b, dF amplitude, dF frequency Hz, dF phase rad);
- ``geo`` (N, 3): jack position (y_i, z_i) on the thrust ring and s0_i, its stroke at
  x = theta = psi = 0;
- ``body`` (15,): (J, K0, root = sqrt(K0 J), zeta0, dzeta amplitude, dK amplitude N m/rad,
  Omega of the variations, w amplitude N m, w omega, gravity moment m0 g e_g, uncertain
  flag, rotation mode 0 locked / 1 moments of the zones / 2 ideal moments, the bore's pitch
  and yaw theta_b, psi_b (rad; a slow state, :func:`bore_follow`), 1 / L_b (1/m; 0: the
  bore does not follow, seed 001's setting));
- ``m_ideal`` (2,): the moments (pitch, yaw) applied in rotation mode 2.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
MAX_NEWTON = 40
EVENT_STROKE_END = 1
"""Bit of :func:`advance`'s result: a jack reached the end of its stroke (lost the ring)."""
EVENT_STROKE_START = 2
"""Bit: a jack's kinematic extension went below 0 (fully retracted)."""
EVENT_NEWTON = 4
"""Bit: a stage's active set did not settle within MAX_NEWTON iterations."""
EVENT_CONTACT = 8
"""Bit: a jack's shoe came back onto the ring."""
B_BORE_PITCH, B_BORE_YAW, B_BORE_INV = 12, 13, 14
"""``body`` entries of the bore's direction (rad) and of 1 / bore_memory (1/m)."""


@njit(cache=True)
def _valve(maps: np.ndarray, i: int, o: int, y: float, yd: float,
           u: float) -> tuple[float, float]:
    return (maps[i, o] * y + maps[i, o + 1] * yd + maps[i, o + 4] * u,
            maps[i, o + 2] * y + maps[i, o + 3] * yd + maps[i, o + 5] * u)


@njit(cache=True)
def _solve(Jm: np.ndarray, r: np.ndarray, n: int) -> None:
    """Solve Jm du = r in place (r becomes du): Gaussian elimination, partial pivoting."""
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(Jm[i, k]) > abs(Jm[p, k]):
                p = i
        if p != k:
            for j in range(n):
                Jm[k, j], Jm[p, j] = Jm[p, j], Jm[k, j]
            r[k], r[p] = r[p], r[k]
        piv = Jm[k, k]
        for i in range(k + 1, n):
            f = Jm[i, k] / piv
            if f != 0.0:
                for j in range(k, n):
                    Jm[i, j] -= f * Jm[k, j]
                r[i] -= f * r[k]
    for k in range(n - 1, -1, -1):
        acc = r[k]
        for j in range(k + 1, n):
            acc -= Jm[k, j] * r[j]
        r[k] = acc / Jm[k, k]


@njit(cache=True)
def stage(P_r: np.ndarray, om_r: np.ndarray, th_r: np.ndarray, c: float, g: np.ndarray,
          q1: np.ndarray, P1: np.ndarray, dg: np.ndarray, zp: np.ndarray, gr: np.ndarray,
          geo: np.ndarray, contact: np.ndarray, mode: int, J: float, C: np.ndarray,
          K: np.ndarray, m_ext: np.ndarray, P: np.ndarray, om: np.ndarray) -> tuple[float,
                                                                                   bool]:
    """One implicit stage Y = Y_r + c f(Y) of the machine, solved exactly.

    Unknowns: the chamber pressures P_i and (unless the rotation is locked) the rates
    omega = (theta', psi'). While the shield stands (x' = 0) the ground's static reaction
    equals the jacks' total push and is shared among the sectors in proportion to b_i + dF_i,
    so a stratified face makes no moment the standing ground cannot supply. Algebraic: the
    advance speed
    x' = max(0, (sum_i contact_i (A_i P_i - F_f,i) - sum_i dg_i) / sum_i a_i), dg_i = b_i +
    dF_i(t) (quasi-static axial balance). For a fixed active set (which reliefs are open,
    whether the shield moves) the stage equations are linear; the semi-smooth Newton
    iteration below solves them and stops when the active set at the solution is the one
    it was solved for. Writes P and om; returns (x', converged).
    """
    N = P_r.shape[0]
    rot = mode != 0
    n = N + 2 if rot else N
    Jm = np.empty((n, n))
    r = np.empty(n)
    sum_a = 0.0
    za = 0.0
    ya = 0.0
    D0 = 0.0
    sum_dg = 0.0
    zdg = 0.0
    ydg = 0.0
    for i in range(N):
        sum_a += gr[i, 0]
        za += geo[i, 1] * gr[i, 0]
        ya += geo[i, 0] * gr[i, 0]
        D0 += dg[i] + contact[i] * zp[i, 4]
        sum_dg += dg[i]
        zdg += geo[i, 1] * dg[i]
        ydg += geo[i, 0] * dg[i]
    for i in range(N):
        P[i] = P_r[i]
    om[0] = om_r[0] if rot else 0.0
    om[1] = om_r[1] if rot else 0.0
    prev_key = -1
    converged = False
    xd = 0.0
    for _ in range(MAX_NEWTON):
        # active set at the current iterate
        F = -D0
        for i in range(N):
            F += contact[i] * zp[i, 0] * P[i]
        moving = F > 0.0
        key = 1 if moving else 0
        for i in range(N):
            if P[i] > P1[i]:
                key |= 2 << i
        xd = F / sum_a if moving else 0.0
        if key == prev_key:
            converged = True
            break
        prev_key = key
        dxd = 1.0 / sum_a if moving else 0.0  # d x' / d(sum contact A P)
        # residuals and Jacobian of the stage equations for this active set
        for i in range(N):
            A, Ctp, Kr = zp[i, 0], zp[i, 1], zp[i, 5]
            opened = P[i] > P1[i]
            y, z = geo[i, 0], geo[i, 1]
            v = contact[i] * (xd + z * om[0] - y * om[1])
            q2 = Kr * (P[i] - P1[i]) if opened else 0.0
            cg = c * g[i]
            r[i] = P[i] - P_r[i] - cg * (q1[i] - q2 - A * v - Ctp * P[i])
            for j in range(N):
                Jm[i, j] = cg * A * contact[i] * dxd * contact[j] * zp[j, 0]
            Jm[i, i] += 1.0 + cg * ((Kr if opened else 0.0) + Ctp)
            if rot:
                Jm[i, N] = cg * A * contact[i] * z
                Jm[i, N + 1] = -cg * A * contact[i] * y
        if rot:
            cj = c / J
            m_th = m_ext[0]
            m_ps = m_ext[1]
            # sector grounds: a_i x' + dg_i while moving; at rest the static reaction equals
            # the jacks' total and is shared in proportion to dg_i (lam = total / sum dg)
            lam = 1.0
            if mode == 1:
                jt = 0.0
                for i in range(N):
                    f = contact[i] * (zp[i, 0] * P[i] - zp[i, 4])
                    jt += f
                    m_th += geo[i, 1] * f
                    m_ps -= geo[i, 0] * f
                if not moving and sum_dg > 0.0:
                    lam = jt / sum_dg
                m_th -= lam * zdg + za * xd
                m_ps += lam * ydg + ya * xd
            r[N] = om[0] - om_r[0] - cj * (m_th - C[0] * om[0] - K[0] * (th_r[0] + c * om[0]))
            r[N + 1] = om[1] - om_r[1] - cj * (m_ps - C[1] * om[1]
                                               - K[1] * (th_r[1] + c * om[1]))
            rest = (not moving) and sum_dg > 0.0
            for j in range(N):
                if mode == 1:
                    dA = contact[j] * zp[j, 0]
                    gz = zdg / sum_dg if rest else za * dxd
                    gy = ydg / sum_dg if rest else ya * dxd
                    Jm[N, j] = -cj * (geo[j, 1] * dA - gz * dA)
                    Jm[N + 1, j] = -cj * (-geo[j, 0] * dA + gy * dA)
                else:
                    Jm[N, j] = 0.0
                    Jm[N + 1, j] = 0.0
            Jm[N, N] = 1.0 + cj * (C[0] + c * K[0])
            Jm[N, N + 1] = 0.0
            Jm[N + 1, N] = 0.0
            Jm[N + 1, N + 1] = 1.0 + cj * (C[1] + c * K[1])
        _solve(Jm, r, n)
        for i in range(N):
            P[i] -= r[i]
        if rot:
            om[0] -= r[N]
            om[1] -= r[N + 1]
    if not converged:  # keep x' consistent with the pressures written (reported as an event)
        F = -D0
        for i in range(N):
            F += contact[i] * zp[i, 0] * P[i]
        xd = F / sum_a if F > 0.0 else 0.0
    return xd, converged


@njit(cache=True)
def strokes(S: np.ndarray, geo: np.ndarray, out: np.ndarray) -> None:
    """Kinematic extension e_i = s0_i + x + z_i theta - y_i psi of every jack, m."""
    for i in range(geo.shape[0]):
        out[i] = geo[i, 2] + S[0] + geo[i, 1] * S[2] - geo[i, 0] * S[4]


@njit(cache=True)
def advance(Z: np.ndarray, S: np.ndarray, contact: np.ndarray, u1: np.ndarray,
            u2: np.ndarray, t: float, hs: float, n_sub: int, zp: np.ndarray,
            maps: np.ndarray, gr: np.ndarray, geo: np.ndarray, body: np.ndarray,
            m_ideal: np.ndarray) -> int:
    """Advance the machine (Z, S, contact in place) by n_sub substeps of hs with the
    (already saturated) valve commands u1, u2 held. Returns the EVENT_* bits raised."""
    N = Z.shape[0]
    mode = int(body[11])
    J = body[0]
    unc = body[10] > 0.0
    events = 0
    # scratch rows: extension, E/V, valve values at the stages (clipped for the stage
    # solves), the valves' end-of-step state, ground at both stages, stage pressures
    w = np.empty((15, N))
    e, g, qa, pa, qb, pb, q1n, q1dn, P1n, P1dn, dga, dgb, Pa, Pb, Pr = (
        w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7], w[8], w[9], w[10], w[11], w[12],
        w[13], w[14])
    v2 = np.empty((7, 2))
    oma, omb, omr, thr, C, K, mext = v2[0], v2[1], v2[2], v2[3], v2[4], v2[5], v2[6]
    c = GAMMA * hs
    for k in range(n_sub):
        tk = t + k * hs
        strokes(S, geo, e)
        for i in range(N):
            was = contact[i]
            contact[i] = 1.0 if e[i] < zp[i, 6] else 0.0
            if was > 0.0 and contact[i] == 0.0:
                events |= EVENT_STROKE_END
            elif was == 0.0 and contact[i] > 0.0:
                events |= EVENT_CONTACT
            if e[i] < 0.0:
                events |= EVENT_STROKE_START
            s = min(max(e[i], 0.0), zp[i, 6])
            g[i] = zp[i, 2] / (zp[i, 3] + zp[i, 0] * s)
            q, _ = _valve(maps, i, 0, Z[i, 0], Z[i, 1], u1[i])
            p, _ = _valve(maps, i, 12, Z[i, 2], Z[i, 3], u2[i])
            q1n[i], q1dn[i] = _valve(maps, i, 6, Z[i, 0], Z[i, 1], u1[i])
            P1n[i], P1dn[i] = _valve(maps, i, 18, Z[i, 2], Z[i, 3], u2[i])
            # check valve (PFCV) and no negative relief setting
            qa[i], pa[i] = max(q, 0.0), max(p, 0.0)
            qb[i], pb[i] = max(q1n[i], 0.0), max(P1n[i], 0.0)
            wf = 2.0 * math.pi * gr[i, 3]
            dga[i] = gr[i, 1] + gr[i, 2] * math.sin(wf * (tk + c) + gr[i, 4])
            dgb[i] = gr[i, 1] + gr[i, 2] * math.sin(wf * (tk + hs) + gr[i, 4])
        # ---- stage a over gamma hs from y_n
        _body_terms(body, tk + c, S[2], unc, mode, m_ideal, C, K, mext)
        omr[0], omr[1] = S[3], S[5]
        thr[0], thr[1] = S[2], S[4]
        for i in range(N):
            Pr[i] = Z[i, 4]
        xda, ok_a = stage(Pr, omr, thr, c, g, qa, pa, dga, zp, gr, geo, contact, mode,
                          J, C, K, mext, Pa, oma)
        # ---- stage b over gamma hs from y_n + (1 - gamma) hs k_a
        f = (1.0 - GAMMA) / GAMMA
        for i in range(N):
            Pr[i] = Z[i, 4] + f * (Pa[i] - Z[i, 4])
        omr[0] = S[3] + f * (oma[0] - S[3])
        omr[1] = S[5] + f * (oma[1] - S[5])
        thr[0] = S[2] + (1.0 - GAMMA) * hs * oma[0]
        thr[1] = S[4] + (1.0 - GAMMA) * hs * oma[1]
        _body_terms(body, tk + hs, S[2], unc, mode, m_ideal, C, K, mext)
        xdb, ok_b = stage(Pr, omr, thr, c, g, qb, pb, dgb, zp, gr, geo, contact, mode,
                          J, C, K, mext, Pb, omb)
        if not (ok_a and ok_b):
            events |= EVENT_NEWTON
        # ---- stiffly accurate: y_{n+1} = Y_b; x, theta, psi with the same weights
        S[0] += hs * ((1.0 - GAMMA) * xda + GAMMA * xdb)
        S[1] = xdb
        S[2] += hs * ((1.0 - GAMMA) * oma[0] + GAMMA * omb[0])
        S[3] = omb[0]
        S[4] += hs * ((1.0 - GAMMA) * oma[1] + GAMMA * omb[1])
        S[5] = omb[1]
        for i in range(N):
            Z[i, 0], Z[i, 1], Z[i, 2], Z[i, 3] = q1n[i], q1dn[i], P1n[i], P1dn[i]
            Z[i, 4] = Pb[i]
    return events


@njit(cache=True)
def _body_terms(body: np.ndarray, t: float, theta: float, unc: bool, mode: int,
                m_ideal: np.ndarray, C: np.ndarray, K: np.ndarray,
                mext: np.ndarray) -> None:
    """Seed 001's rotational soil reaction C(t), K(t) and the external moments at t:
    gravity (pitch) and w(t); in mode 2 plus the ideal actuator moments."""
    K0, root, zeta0 = body[1], body[2], body[3]
    if unc:
        zeta = zeta0 + body[4] * math.cos(body[6] * t)
        kk = K0 + body[5] * math.sin(body[6] * t)
        w = body[7] * math.sin(body[8] * t)
    else:
        zeta, kk, w = zeta0, K0, 0.0
    C[0] = C[1] = 2.0 * zeta * root
    K[0] = K[1] = kk
    mext[0] = body[9] * math.cos(theta) + w
    mext[1] = w
    if body[B_BORE_INV] > 0.0:  # K (theta - theta_b): the bore's part as an external moment
        mext[0] += kk * body[B_BORE_PITCH]
        mext[1] += kk * body[B_BORE_YAW]
    if mode == 2:
        mext[0] += m_ideal[0]
        mext[1] += m_ideal[1]


@njit(cache=True)
def bore_follow(body: np.ndarray, dx: float, theta: float, psi: float) -> None:
    """d theta_b / dx = (theta - theta_b) / L_b over an advance dx (m) of one control step
    (explicit: dx / L_b ~ 1e-7 per step); nothing with L_b = 0 (machine docstring)."""
    f = dx * body[B_BORE_INV]
    if f > 0.0:
        body[B_BORE_PITCH] += f * (theta - body[B_BORE_PITCH])
        body[B_BORE_YAW] += f * (psi - body[B_BORE_YAW])


@njit(cache=True)
def advance_batch(Z: np.ndarray, S: np.ndarray, contact: np.ndarray, u1: np.ndarray,
                  u2: np.ndarray, held1: np.ndarray, held2: np.ndarray,
                  rejected: np.ndarray, events: np.ndarray, t: float, hs: float,
                  n_sub: int, ZP: np.ndarray, MAPS: np.ndarray, GR: np.ndarray,
                  GEO: np.ndarray, BODY: np.ndarray, M_IDEAL: np.ndarray) -> None:
    """:func:`advance` for each member b of a batch (leading axis of every array).

    Commands (b, N): a finite pair is clipped to [0, 1] and stored in held1/held2; a
    non-finite one is ignored (the held pair is used) and counted in ``rejected`` (b, N).
    """
    for b in range(Z.shape[0]):
        for i in range(Z.shape[1]):
            if math.isfinite(u1[b, i]) and math.isfinite(u2[b, i]):
                held1[b, i] = min(max(u1[b, i], 0.0), 1.0)
                held2[b, i] = min(max(u2[b, i], 0.0), 1.0)
            else:
                rejected[b, i] += 1
        events[b] |= advance(Z[b], S[b], contact[b], held1[b], held2[b], t, hs, n_sub,
                             ZP[b], MAPS[b], GR[b], GEO[b], BODY[b], M_IDEAL[b])


@njit(cache=True)
def advance_zone(x: np.ndarray, contact: np.ndarray, u1: float, u2: float, t: float,
                 hs: float, n_sub: int, zp: np.ndarray, maps: np.ndarray, gr: np.ndarray,
                 geo: np.ndarray, body: np.ndarray, m_ideal: np.ndarray) -> int:
    """:func:`advance` for the single-zone bench (N = 1 on the axis, rotation locked) whose
    state is one 7-vector x = (q1, q1', P1, P1', P, v, stroke), in place."""
    Z = np.empty((1, 5))
    for k in range(5):
        Z[0, k] = x[k]
    S = np.zeros(6)
    S[0] = x[6]
    S[1] = x[5]
    ua = np.empty(1)
    ub = np.empty(1)
    ua[0] = u1
    ub[0] = u2
    ev = advance(Z, S, contact, ua, ub, t, hs, n_sub, zp, maps, gr, geo, body, m_ideal)
    for k in range(5):
        x[k] = Z[0, k]
    x[5] = S[1]
    x[6] = S[0]
    return ev


@njit(cache=True)
def advance_zone_batch(X: np.ndarray, contact: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                       held1: np.ndarray, held2: np.ndarray, rejected: np.ndarray,
                       events: np.ndarray, t: float, hs: float, n_sub: int, ZP: np.ndarray,
                       MAPS: np.ndarray, GR: np.ndarray, geo: np.ndarray, body: np.ndarray,
                       m_ideal: np.ndarray) -> None:
    """:func:`advance_zone` for each row of X (b, 7); ZP (b, 1, 7), MAPS (b, 1, 24), GR
    (b, 1, 5) per member. Commands as in :func:`advance_batch`."""
    for b in range(X.shape[0]):
        if math.isfinite(u1[b]) and math.isfinite(u2[b]):
            held1[b] = min(max(u1[b], 0.0), 1.0)
            held2[b] = min(max(u2[b], 0.0), 1.0)
        else:
            rejected[b] += 1
        events[b] |= advance_zone(X[b], contact[b], held1[b], held2[b], t, hs, n_sub, ZP[b],
                                  MAPS[b], GR[b], geo, body, m_ideal)
