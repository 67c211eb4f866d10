"""Compiled steps of a zone controller's estimator (tbm_thrust_control.estimators.zone_estimation).

One member's estimator is a state ``st`` (float64[ST_SIZE]) and a configuration ``cfg``
(float64[CFG_SIZE]); the observers and valve models of the estimator read fixed slots of
both, and a standalone observer (the attitude controllers' alpha-beta observers, a valve model
of the machine mode) uses the same layout with only its own slots filled.

Equations (estimation.py): alpha-beta observer s- = s_hat + h v_hat, r = s - s-,
s_hat = s- + alpha r, v_hat += (beta/h) r; load-line observer v_m = (P A - F_hat)+/a,
F_hat -= a (beta/h) r (not upwards while standing); valve models (seed 000 eqs. 1, 7) as
their exact zero-order-hold maps y+ = m0 y + m1 y' + m2 u, y'+ = m3 y + m4 y' + m5 u;
the relief flow q2 = K_r (P - P1_hat)+.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tbm_thrust_control.kernels.layout import Slots

# cfg slots
CFG = Slots('', '''
    dt
    k_p
    alpha
    beta
    load_line
    area
    load_a
    k_r
    pfcv_map:6  six entries
    pprv_map:6  six entries
    k_sv
    k_sp
''')
DT, K_P, ALPHA, BETA, LOAD_LINE, AREA, LOAD_A, K_R, PFCV_MAP, PPRV_MAP, K_SV, K_SP = CFG
CFG_SIZE = CFG.size

# st slots
ST = Slots('', '''
    pf
    pf_set
    x
    x_set
    rate
    f_hat
    p_prev
    q1
    q1d
    p1
    p1d      PFCV model (y, y'), PPRV model (y, y')
    last_u1
    last_u2
''')
PF, PF_SET, X, X_SET, RATE, F_HAT, P_PREV, Q1, Q1D, P1, P1D, LAST_U1, LAST_U2 = ST
ST_SIZE = ST.size

# the estimate's fields, in ZoneEstimate order
EST = Slots('E_', '''
    p
    v
    s
    q1
    q2
    p1
    q1d
    p1d
''')
E_P, E_V, E_S, E_Q1, E_Q2, E_P1, E_Q1D, E_P1D = EST
EST_SIZE = EST.size


@njit(cache=True)
def pos(x: float) -> float:
    """x if x > 0 else 0."""
    return x if x > 0.0 else 0.0


@njit(cache=True)
def clip01(u: float) -> float:
    """min(max(u, 0), 1) as Python evaluates it (NaN passes through)."""
    m = 0.0 if u < 0.0 else u
    return 1.0 if m > 1.0 else m


@njit(cache=True)
def valve_step(m: np.ndarray, st: np.ndarray, y: int, u: float) -> None:
    """Advance the valve model whose (y, y') sit at st[y], st[y + 1] by one period, u held."""
    y0, yd0 = st[y], st[y + 1]
    st[y] = m[0] * y0 + m[1] * yd0 + m[2] * u
    st[y + 1] = m[3] * y0 + m[4] * yd0 + m[5] * u


@njit(cache=True)
def ab_update(cfg: np.ndarray, st: np.ndarray, x: float) -> float:
    """Alpha-beta observer: the rate after the sample x (the first sample starts at rest)."""
    if st[X_SET] == 0.0:
        st[X], st[X_SET] = x, 1.0
        st[RATE] = 0.0 * x
        return st[RATE]
    dt, rate = cfg[DT], st[RATE]
    r = x - (st[X] + dt * rate)
    st[X] = st[X] + dt * rate + cfg[ALPHA] * r
    st[RATE] = rate + (cfg[BETA] / dt) * r
    return st[RATE]


@njit(cache=True)
def ab_predict(cfg: np.ndarray, st: np.ndarray) -> float:
    """Alpha-beta observer: advance one period without a sample."""
    if st[X_SET] != 0.0:
        st[X] = st[X] + cfg[DT] * st[RATE]
    return st[RATE]


@njit(cache=True)
def ll_speed(cfg: np.ndarray, st: np.ndarray, pressure: float) -> float:
    """Load line: v = (P A - F_hat)+ / a."""
    v = (pressure * cfg[AREA] - st[F_HAT]) / cfg[LOAD_A]
    return 0.0 if v < 0.0 else v


@njit(cache=True)
def ll_update(cfg: np.ndarray, st: np.ndarray, stroke: float, pressure: float) -> float:
    """Load-line observer: the speed after the readings (LoadLineObserver.update)."""
    if st[X_SET] == 0.0:
        st[X], st[X_SET] = stroke, 1.0
        st[F_HAT] = pressure * cfg[AREA]
        st[P_PREV] = pressure
        return ll_speed(cfg, st, pressure)
    dt = cfg[DT]
    standing = (st[P_PREV] * cfg[AREA] - st[F_HAT]) <= 0.0
    r = stroke - (st[X] + dt * ll_speed(cfg, st, st[P_PREV]))
    st[X] = stroke - r + cfg[ALPHA] * r
    dF = -cfg[LOAD_A] * (cfg[BETA] / dt) * r
    if standing and dF > 0.0:
        dF = 0.0
    st[F_HAT] = st[F_HAT] + dF
    st[P_PREV] = pressure
    return ll_speed(cfg, st, pressure)


@njit(cache=True)
def ll_predict(cfg: np.ndarray, st: np.ndarray) -> float:
    """Load-line observer: advance one period without a reading."""
    if st[X_SET] != 0.0:
        st[X] = st[X] + cfg[DT] * ll_speed(cfg, st, st[P_PREV])
    return ll_speed(cfg, st, st[P_PREV])


@njit(cache=True)
def estimate(cfg: np.ndarray, st: np.ndarray, pressure: float, stroke: float,
             out: np.ndarray) -> None:
    """The estimate at the readings (ZoneEstimator.estimate) into out[EST_SIZE]."""
    p1_hat = pos(st[P1])
    if st[PF_SET] == 0.0:
        st[PF], st[PF_SET] = pressure, 1.0
    else:
        st[PF] = st[PF] + cfg[K_P] * (pressure - st[PF])
    P = st[PF]
    if cfg[LOAD_LINE] != 0.0:
        v = ll_update(cfg, st, stroke, P)
    else:
        v = ab_update(cfg, st, stroke)
    out[E_P], out[E_V], out[E_S] = P, v, stroke
    out[E_Q1] = pos(st[Q1])
    out[E_Q2] = cfg[K_R] * pos(P - p1_hat)
    out[E_P1], out[E_Q1D], out[E_P1D] = p1_hat, st[Q1D], st[P1D]


@njit(cache=True)
def commit(cfg: np.ndarray, st: np.ndarray, u1: float, u2: float) -> None:
    """Advance the valve models with the command sent (clipped; a non-finite one held at the
    last finite command, as the plant holds it)."""
    u1 = clip01(u1)
    u2 = clip01(u2)
    if not math.isfinite(u1):
        u1 = st[LAST_U1]
    if not math.isfinite(u2):
        u2 = st[LAST_U2]
    st[LAST_U1], st[LAST_U2] = u1, u2
    valve_step(cfg[PFCV_MAP:PFCV_MAP + 6], st, Q1, u1)
    valve_step(cfg[PPRV_MAP:PPRV_MAP + 6], st, P1, u2)


@njit(cache=True)
def hold(cfg: np.ndarray, st: np.ndarray, u1: float, u2: float) -> None:
    """A period without a valid reading: the observer predicts; the valves take the held
    command."""
    if cfg[LOAD_LINE] != 0.0:
        ll_predict(cfg, st)
    else:
        ab_predict(cfg, st)
    commit(cfg, st, u1, u2)


# -- a batch of members (Monte Carlo): st (n, ST_SIZE), one cfg ------------------------------

@njit(cache=True)
def estimate_batch(cfg: np.ndarray, st: np.ndarray, pressure: np.ndarray,
                   stroke: np.ndarray, out: np.ndarray) -> None:
    """:func:`estimate` of every member; out (n, EST_SIZE)."""
    for i in range(st.shape[0]):
        estimate(cfg, st[i], pressure[i], stroke[i], out[i])


@njit(cache=True)
def commit_batch(cfg: np.ndarray, st: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> None:
    """:func:`commit` of every member."""
    for i in range(st.shape[0]):
        commit(cfg, st[i], u1[i], u2[i])


@njit(cache=True)
def hold_batch(cfg: np.ndarray, st: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> None:
    """:func:`hold` of every member."""
    for i in range(st.shape[0]):
        hold(cfg, st[i], u1[i], u2[i])


@njit(cache=True)
def ab_update_batch(cfg: np.ndarray, st: np.ndarray, x: np.ndarray) -> None:
    """:func:`ab_update` of every member."""
    for i in range(st.shape[0]):
        ab_update(cfg, st[i], x[i])


@njit(cache=True)
def valve_step_batch(m: np.ndarray, st: np.ndarray, y: int, u: np.ndarray) -> None:
    """:func:`valve_step` of every member."""
    for i in range(st.shape[0]):
        valve_step(m, st[i], y, u[i])
