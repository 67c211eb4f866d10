"""Compiled step of the speed-pressure ASMC (seed 000 §3, eqs. 16-57; conventions: kernels/).

:mod:`tbm_thrust_control.laws.asmc` documents the laws, the scaled coordinates (mm/s, MPa, L/min,
s) and the deviations from the paper; this module holds only their arithmetic, term by term in
the order the former Python wrote it, so every caller (the AsmcController wrapper, a compiled
loop) gives the same bits.

``cfg`` (float64[CFG_SIZE], packed by :func:`tbm_thrust_control.laws.asmc.pack_config`): dt (s),
the AsmcParams gains, the prefilter bandwidths actually used (rad/s), the DSC filter's
tau_f (s) and its discrete gain k = 1 - exp(-dt/tau_f), the nominal plant values in scaled
units (As, A_flow, Ctp, E, A, V_dead) and the nominal valve parameters tau_1..8 (eqs. 37, 52).

``st`` (float64[ST_SIZE]): both prefilters (r, r', r'', started flag), the three dirty
derivatives (z, set flag), tau_hat_1..8, d_hat and its set flag, s1, s2, the errors
(e1..e4, e5, e5') and the saturation flag of the last :func:`asmc_step`.

Entry points: :func:`asmc_speed` (PFCV law, scaled inputs), :func:`asmc_pressure` (PPRV law,
scaled inputs), :func:`asmc_step` (both, from SI values: the seed 000 mode for one period).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tbm_thrust_control.kernels.layout import Slots

MM_S = 1e-3  # m/s per mm/s
MPA = 1e6  # Pa per MPa
LPM = 1e-3 / 60.0  # m^3/s per L/min
U_MIN, U_MAX = 0.0, 1.0

# --- cfg slots ---------------------------------------------------------------------------
CFG = Slots('C_', '''
    dt
    h1
    lambda_f
    h2
    kappa
    h3
    rho
    c_s
    t1
    t2
    phi1
    c_s2
    t3
    t4
    phi2
    tau_f
    relief_margin
    estimate_box
    include_q2
    omega_v        Speed prefilter bandwidth (rad/s): omega_ref.
    omega_p        Pressure prefilter bandwidth (rad/s): omega_ref_p, or max(omega_ref_p,
                   3 x the chamber loop's bandwidth) in machine mode.
    dsc_k          1 - exp(-dt/tau_f): the DSC filter's discrete gain.
    as
    a_flow
    ctp
    e
    a
    v_dead
    lambda:8       lambda_1..8 at C_LAMBDA + 0..7.
    tau_nom:8      Nominal tau_1..8: (1/a1, 0, b1/a1, c_v/a1, b2/a2, c_p/a2, 0, 1/a2).
''')
(C_DT, C_H1, C_LAMBDA_F, C_H2, C_KAPPA, C_H3, C_RHO, C_C_S, C_T1, C_T2, C_PHI1, C_C_S2, C_T3, C_T4,
 C_PHI2, C_TAU_F, C_RELIEF_MARGIN, C_ESTIMATE_BOX, C_INCLUDE_Q2, C_OMEGA_V, C_OMEGA_P, C_DSC_K,
 C_AS, C_A_FLOW, C_CTP, C_E, C_A, C_V_DEAD, C_LAMBDA, C_TAU_NOM) = CFG
CFG_SIZE = CFG.size

# --- st slots ----------------------------------------------------------------------------
ST = Slots('S_', '''
    ref_v:4     Speed prefilter: r, r', r'', started at S_REF_V + 0..3.
    ref_p:4     Pressure prefilter: r, r', r'', started at S_REF_P + 0..3.
    d_alpha1:2  DSC filter of alpha1: z, set at S_D_ALPHA1 + 0..1 (likewise alpha2, alpha3).
    d_alpha2:2
    d_alpha3:2
    tau_hat:8   tau_hat_1..8 at S_TAU_HAT + 0..7.
    d_hat
    d_hat_set
    s1
    s2
    errors:6    (e1, e2, e3, e4, e5, e5') at S_ERRORS + 0..5.
    saturated
''')
(S_REF_V, S_REF_P, S_D_ALPHA1, S_D_ALPHA2, S_D_ALPHA3, S_TAU_HAT, S_D_HAT, S_D_HAT_SET, S_S1, S_S2,
 S_ERRORS, S_SATURATED) = ST
ST_SIZE = ST.size
# inside a prefilter block (S_REF_V, S_REF_P) and a DSC filter block (S_D_ALPHA1..3)
PF = Slots('PF_', '''
    r
    rd
    rdd
    started
''')
PF_R, PF_RD, PF_RDD, PF_STARTED = PF
DD = Slots('DD_', '''
    z
    set
''')
DD_Z, DD_SET = DD


@njit(cache=True)
def sat(x: float) -> float:
    """Saturation function replacing sgn: x clipped to [-1, 1]."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


@njit(cache=True)
def clip(x: float, lo: float, hi: float) -> float:
    """x clipped to [lo, hi] (a NaN passes through)."""
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def dead_zone(s: float, phi: float) -> float:
    """s - phi sat(s/phi): zero inside the boundary layer."""
    return s - phi * sat(s / phi)


@njit(cache=True)
def load_estimate_rate(e1: float, lambda_f: float) -> float:
    """d_hat' = -lambda_f e1 (eq. 18, scaled; the 1/M is folded into lambda_f)."""
    return -lambda_f * e1


@njit(cache=True)
def speed_tau_rates(sd: float, e3_dot: float, alpha3_dot: float, x3: float, x4: float,
                    c_s: float, l1: float, l2: float, l3: float,
                    l4: float) -> tuple[float, float, float, float]:
    """tau_hat_1..4' (eq. 42) with sD = s1 outside the boundary layer."""
    return (l1 * sd * (c_s * e3_dot - alpha3_dot), l2 * sd, l3 * sd * x3, l4 * sd * x4)


@njit(cache=True)
def pressure_tau_rates(sd: float, e5_dot: float, x5d_ddot: float, x5: float, x6: float,
                       c_s2: float, l5: float, l6: float, l7: float,
                       l8: float) -> tuple[float, float, float, float]:
    """tau_hat_5..8' (eq. 57) with sD = s2 outside the boundary layer."""
    return (l5 * sd * x5, l6 * sd * x6, l7 * sd, l8 * sd * (c_s2 * e5_dot - x5d_ddot))


@njit(cache=True)
def prefilter(st: np.ndarray, o: int, omega: float, dt: float, r_in: float,
              start: float) -> tuple[float, float, float]:
    """Critically damped set-point filter r'' = w^2 (r_in - r) - 2 w r' over one period dt
    (semi-implicit Euler in n = max(1, ceil(dt w / 0.05)) substeps, w h_sub <= 0.05), its
    state (r, r', r'', started) at st[o:o + 4]; the first call starts at r = ``start``.
    Returns (r, r', r'')."""
    if st[o + PF_STARTED] == 0.0:
        st[o + PF_R] = start
        st[o + PF_STARTED] = 1.0
    w = omega
    n = max(1, math.ceil(dt * w / 0.05))
    hs = dt / n
    r, rd, rdd = st[o + PF_R], st[o + PF_RD], st[o + PF_RDD]
    for _ in range(n):
        rdd = w * w * (r_in - r) - 2.0 * w * rd
        rd += hs * rdd
        r += hs * rd
    st[o + PF_R], st[o + PF_RD], st[o + PF_RDD] = r, rd, rdd
    return r, rd, rdd


@njit(cache=True)
def dirty_derivative(st: np.ndarray, o: int, k: float, tau: float, x: float) -> float:
    """First-order filtered derivative z' = (x - z)/tau, z += k (x - z), k = 1 - exp(-dt/tau);
    state (z, set) at st[o:o + 2]; the first call initialises z = x."""
    if st[o + DD_SET] == 0.0:
        st[o + DD_Z] = x
        st[o + DD_SET] = 1.0
    z = st[o + DD_Z]
    d = (x - z) / tau
    st[o + DD_Z] = z + k * (x - z)
    return d


@njit(cache=True)
def project(cfg: np.ndarray, i: int, value: float) -> float:
    """tau_hat_i (0-based i) kept in [nom/box, nom*box] (sorted), offsets (nominal 0) in
    [-0.5, 0.5]."""
    nom, box = cfg[C_TAU_NOM + i], cfg[C_ESTIMATE_BOX]
    if nom == 0.0:
        return clip(value, -0.5, 0.5)
    lo, hi = nom / box, nom * box
    if hi < lo:
        lo, hi = hi, lo
    return clip(value, lo, hi)


@njit(cache=True)
def g1(cfg: np.ndarray, stroke: float) -> float:
    """E/V in MPa/s per L/min, V = V_dead + A stroke (eq. 9)."""
    return cfg[C_E] / (cfg[C_V_DEAD] + cfg[C_A] * stroke) * LPM / MPA


@njit(cache=True)
def asmc_speed(cfg: np.ndarray, st: np.ndarray, v_set: float, x1: float, x2: float,
               x3: float, x4: float, P1: float, stroke: float,
               q2: float) -> tuple[float, bool]:
    """Speed law (eqs. 16-42) for one period, scaled inputs: set point v_set and speed x1
    (mm/s), chamber pressure x2 and PPRV setting P1 (MPa), PFCV flow x3 (L/min) and its rate
    x4 (L/min/s), stroke (m), relief flow q2 (L/min). Returns (PFCV command in [0, 1], the
    law's output was clipped). Updates the filters, tau_hat_1..4, d_hat, s1, e1..e4."""
    dt = cfg[C_DT]
    if st[S_D_HAT_SET] == 0.0:  # initialise the load estimate from the force balance
        st[S_D_HAT] = cfg[C_AS] * x2
        st[S_D_HAT_SET] = 1.0
    x1d, x1d_dot, _ = prefilter(st, S_REF_V, cfg[C_OMEGA_V], dt, v_set, x1)
    g = g1(cfg, stroke)
    e1 = x1 - x1d
    alpha1 = (st[S_D_HAT] + x1d_dot - cfg[C_H1] * e1) / cfg[C_AS]
    alpha1_dot = dirty_derivative(st, S_D_ALPHA1, cfg[C_DSC_K], cfg[C_TAU_F], alpha1)
    e2 = x2 - alpha1
    alpha2 = ((alpha1_dot - cfg[C_H2] * e2 - cfg[C_KAPPA] * e1) / g + cfg[C_A_FLOW] * x1
              + cfg[C_CTP] * x2 + (q2 if cfg[C_INCLUDE_Q2] != 0.0 else 0.0))
    alpha2_dot = dirty_derivative(st, S_D_ALPHA2, cfg[C_DSC_K], cfg[C_TAU_F], alpha2)
    e3 = x3 - alpha2
    e3_dot = x4 - alpha2_dot
    alpha3 = alpha2_dot - cfg[C_H3] * e3 - cfg[C_RHO] * e2
    alpha3_dot = dirty_derivative(st, S_D_ALPHA3, cfg[C_DSC_K], cfg[C_TAU_F], alpha3)
    e4 = x4 - alpha3
    c_s = cfg[C_C_S]
    s1 = c_s * e3 + e4
    th = S_TAU_HAT
    u = (st[th] * (alpha3_dot - c_s * e3_dot) - st[th + 2] * x3 - st[th + 3] * x4
         - st[th + 1] - cfg[C_T1] * s1 - cfg[C_T2] * sat(s1 / cfg[C_PHI1]))
    u_sat = clip(u, U_MIN, U_MAX)
    saturated = u_sat != u
    if not saturated:  # adaptation (eqs. 18, 42) only while the valve has authority
        lam = C_LAMBDA
        r0, r1, r2, r3 = speed_tau_rates(dead_zone(s1, cfg[C_PHI1]), e3_dot, alpha3_dot, x3,
                                         x4, c_s, cfg[lam], cfg[lam + 1], cfg[lam + 2],
                                         cfg[lam + 3])
        st[th] = project(cfg, 0, st[th] + dt * r0)
        st[th + 1] = project(cfg, 1, st[th + 1] + dt * r1)
        st[th + 2] = project(cfg, 2, st[th + 2] + dt * r2)
        st[th + 3] = project(cfg, 3, st[th + 3] + dt * r3)
        st[S_D_HAT] += dt * load_estimate_rate(e1, cfg[C_LAMBDA_F])
    # projection: never ask for a chamber pressure above the relief setting
    headroom = P1 - cfg[C_RELIEF_MARGIN]
    if headroom < 0.0:  # max(headroom, 0.0) as Python evaluates it
        headroom = 0.0
    st[S_D_HAT] = clip(st[S_D_HAT], 0.0, cfg[C_AS] * headroom)
    st[S_S1] = s1
    st[S_ERRORS], st[S_ERRORS + 1], st[S_ERRORS + 2], st[S_ERRORS + 3] = e1, e2, e3, e4
    return u_sat, saturated


@njit(cache=True)
def asmc_pressure(cfg: np.ndarray, st: np.ndarray, p_set: float, x5: float,
                  x6: float) -> tuple[float, bool]:
    """Pressure law (eqs. 49-57) for one period, scaled inputs: set point p_set and PPRV
    setting x5 (MPa), its rate x6 (MPa/s). Returns (PPRV command in [0, 1], the law's output
    was clipped). Updates the prefilter, tau_hat_5..8, s2, e5, e5'."""
    dt = cfg[C_DT]
    x5d, x5d_dot, x5d_ddot = prefilter(st, S_REF_P, cfg[C_OMEGA_P], dt, p_set, x5)
    e5 = x5 - x5d
    e5_dot = x6 - x5d_dot
    c_s2 = cfg[C_C_S2]
    s2 = c_s2 * e5 + e5_dot
    th = S_TAU_HAT
    u = (st[th + 7] * (x5d_ddot - c_s2 * e5_dot) - st[th + 4] * x5 - st[th + 5] * x6
         - st[th + 6] - cfg[C_T3] * s2 - cfg[C_T4] * sat(s2 / cfg[C_PHI2]))
    u_sat = clip(u, U_MIN, U_MAX)
    saturated = u_sat != u
    if not saturated:  # adaptation (eq. 57)
        lam = C_LAMBDA
        r4, r5, r6, r7 = pressure_tau_rates(dead_zone(s2, cfg[C_PHI2]), e5_dot, x5d_ddot, x5,
                                            x6, c_s2, cfg[lam + 4], cfg[lam + 5],
                                            cfg[lam + 6], cfg[lam + 7])
        st[th + 4] = project(cfg, 4, st[th + 4] + dt * r4)
        st[th + 5] = project(cfg, 5, st[th + 5] + dt * r5)
        st[th + 6] = project(cfg, 6, st[th + 6] + dt * r6)
        st[th + 7] = project(cfg, 7, st[th + 7] + dt * r7)
    st[S_S2] = s2
    st[S_ERRORS + 4], st[S_ERRORS + 5] = e5, e5_dot
    return u_sat, saturated


@njit(cache=True)
def asmc_step(cfg: np.ndarray, st: np.ndarray, v_set: float, p_set: float, pressure: float,
              speed: float, stroke: float, pfcv_flow: float, pprv_flow: float,
              pprv_pressure: float, pfcv_flow_rate: float,
              pprv_pressure_rate: float) -> tuple[float, float]:
    """Seed 000 mode, one period, SI in and out: set points v_set (m/s), p_set (Pa) and the
    ZoneEstimate fields (Pa, m/s, m, m^3/s, m^3/s, Pa, m^3/s^2, Pa/s) -> (PFCV, PPRV
    command). Speed law then pressure law; st[S_SATURATED] = 1.0 if either was clipped."""
    u1, sat1 = asmc_speed(cfg, st, v_set / MM_S, speed / MM_S, pressure / MPA,
                          pfcv_flow / LPM, pfcv_flow_rate / LPM, pprv_pressure / MPA, stroke,
                          pprv_flow / LPM)
    u2, sat2 = asmc_pressure(cfg, st, p_set / MPA, pprv_pressure / MPA,
                             pprv_pressure_rate / MPA)
    st[S_SATURATED] = 1.0 if (sat1 or sat2) else 0.0
    return u1, u2


STATUS_SURFACES, STATUS_ESTIMATES = 2, 9
"""Lengths of ControllerState's sliding_surface and estimates (:func:`asmc_status`)."""


@njit(cache=True)
def asmc_status(cfg: np.ndarray, st: np.ndarray, out: np.ndarray) -> None:
    """ControllerState fields, SI, into out: (s1 m^3/s^2, s2 Pa/s, d_hat as the load force
    N = d_hat / As * MPa * A, tau_hat_1..8 with the flow-side taus per L/min, the
    pressure-side per MPa, tau2 and tau7 dimensionless)."""
    th = S_TAU_HAT
    d_hat = st[S_D_HAT] if st[S_D_HAT_SET] != 0.0 else 0.0
    out[0] = st[S_S1] * LPM
    out[1] = st[S_S2] * MPA
    out[2] = d_hat / cfg[C_AS] * MPA * cfg[C_A]
    out[3] = st[th] / LPM
    out[4] = st[th + 1]
    out[5] = st[th + 2] / LPM
    out[6] = st[th + 3] / LPM
    out[7] = st[th + 4] / MPA
    out[8] = st[th + 5] / MPA
    out[9] = st[th + 6]
    out[10] = st[th + 7] / MPA


def warm_up() -> None:
    """Compile (or load from numba's cache) the three entry points for the argument types the
    wrapper passes (float64[::1] arrays, floats), on scratch arrays: a controller built before
    a real-time loop starts does not stall its first period (~6 s to compile, ~0.2 s to load
    the cache)."""
    cfg, st = np.ones(CFG_SIZE), np.zeros(ST_SIZE)
    asmc_step(cfg, st, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    asmc_speed(cfg, st, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    asmc_pressure(cfg, st, 0.0, 0.0, 0.0)
    asmc_status(cfg, st, np.zeros(STATUS_SURFACES + STATUS_ESTIMATES))
