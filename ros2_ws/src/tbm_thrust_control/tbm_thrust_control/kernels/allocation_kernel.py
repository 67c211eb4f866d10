"""Step kernels of the allocation (tbm_thrust_control.allocation) and of its view of the
zones (tbm_thrust_control.attitude_loop: the advance observer and the load estimators).

Allocation, zones 0 top, 1 right, 2 bottom, 3 left (pairs (0, 2) pitch, (1, 3) yaw):

    Fb_i = a_i v + mean(b),  d = (M / r_z - (Fb+ - Fb-)) / 2,  d_c = clip(d, lo, hi)
    lo = max(p_min A - Fb+, Fb- - p_max A, (Fb- - Fb+ - dp_max A) / 2)
    hi = min(p_max A - Fb+, Fb- - p_min A, (Fb- - Fb+ + dp_max A) / 2)
    F+ = Fb+ + d_c,  F- = Fb- - d_c,  M_achieved = (F+ - F-) r_z,  P_i = F_i / A + margin

(no feasible d, lo > hi: d_c = 0, saturated). Load estimate per zone, while v > 0:
b <- b + k (P A - a v - b), k = dt/(tau + dt). Advance: an alpha-beta observer on the mean
stroke (estimation.AlphaBetaObserver's arithmetic; the first sample starts at rest).

The module calls no kernel of another file (it has its own alpha-beta step, the
arithmetic of attitude_kernel.alpha_beta): numba's cache of a function is invalidated by
changes of its own file only, so a kernel inlined from another file could stay stale.

Layouts: the constants below (``ALLOC_*`` the allocation's cfg, ``EST_*`` the estimator's
cfg, ``ES_*`` its state, ``OUT_*`` the allocation's output array).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tbm_thrust_control.kernels.layout import Slots

N_ZONES = 4

# allocation cfg (AllocationParams)
ALLOC = Slots('ALLOC_', '''
    r_z     m
    area    m^2
    p_min   Pa
    p_max   Pa
    dp_max  Pa
    margin  Pa
''')
ALLOC_R_Z, ALLOC_AREA, ALLOC_P_MIN, ALLOC_P_MAX, ALLOC_DP_MAX, ALLOC_MARGIN = ALLOC
ALLOC_N = ALLOC.size

# allocation output
OUT = Slots('OUT_', '''
    force:4      N, zones 0..3
    pressure:4   Pa, zones 0..3
    moment:2     N m, achieved (pitch, yaw)
    saturated:2  1.0 where a limit bound (pitch, yaw)
''')
OUT_FORCE, OUT_PRESSURE, OUT_MOMENT, OUT_SATURATED = OUT
OUT_N = OUT.size

# estimator cfg (LoadEstimateParams, the geometry and the period)
EST = Slots('EST_', '''
    dt     s
    k      dt/(tau + dt)
    a      N/(m/s), a_nominal
    area   m^2
    alpha  advance observer gains
    beta
''')
EST_DT, EST_K, EST_A, EST_AREA, EST_ALPHA, EST_BETA = EST
EST_N = EST.size

# estimator state
ES_X = 0  # m, advance observer's position
ES_RATE = 1  # m/s, its rate (the speed)
ES_X_SET = 2  # 1.0 once it has its first sample
ES_B = 3  # N, load estimates b_hat of the zones (3.. 3 + n_zones)


@njit(cache=True, inline='always')
def load_update(cfg: np.ndarray, st: np.ndarray, j: int, pressure: float,
                speed: float) -> float:
    """Load estimate b_hat (N) in ``st[j]`` after a reading (module docstring)."""
    if speed > 0.0:
        b_obs = pressure * cfg[EST_AREA] - cfg[EST_A] * speed
        st[j] += cfg[EST_K] * (b_obs - st[j])
    return st[j]


@njit(cache=True, inline='always')
def advance_update(cfg: np.ndarray, st: np.ndarray, x: float) -> float:
    """The advance observer's rate (m/s) after the mean stroke x (m)."""
    if st[ES_X_SET] == 0.0:
        st[ES_X] = x
        st[ES_RATE] = 0.0 * x
        st[ES_X_SET] = 1.0
        return st[ES_RATE]
    dt = cfg[EST_DT]
    r = x - (st[ES_X] + dt * st[ES_RATE])
    st[ES_X] = st[ES_X] + dt * st[ES_RATE] + cfg[EST_ALPHA] * r
    st[ES_RATE] = st[ES_RATE] + (cfg[EST_BETA] / dt) * r
    return st[ES_RATE]


@njit(cache=True, inline='always')
def estimate(cfg: np.ndarray, st: np.ndarray, pressures: np.ndarray,
             strokes: np.ndarray) -> float:
    """AllocationEstimator.update: the advance (m/s, returned) from the mean stroke, then
    every zone's b_hat in ``st[ES_B + i]``."""
    total = 0.0
    for i in range(strokes.size):
        total += strokes[i]
    speed = advance_update(cfg, st, total / strokes.size)
    for i in range(pressures.size):
        load_update(cfg, st, ES_B + i, pressures[i], speed)
    return speed


@njit(cache=True, inline='always')
def _pair(cfg: np.ndarray, out: np.ndarray, plus: int, minus: int, pair: int, fb_plus: float,
          fb_minus: float, m: float) -> None:
    """One opposite pair's split of the moment m (N m) into ``out`` (module docstring)."""
    r_z, A = cfg[ALLOC_R_Z], cfg[ALLOC_AREA]
    d = (m / r_z - (fb_plus - fb_minus)) / 2
    f_lo = cfg[ALLOC_P_MIN] * A
    lo = f_lo - fb_plus  # max(...) and min(...) as Python evaluates them, left to right
    v = fb_minus - cfg[ALLOC_P_MAX] * A
    if v > lo:
        lo = v
    v = (fb_minus - fb_plus - cfg[ALLOC_DP_MAX] * A) / 2
    if v > lo:
        lo = v
    hi = cfg[ALLOC_P_MAX] * A - fb_plus
    v = fb_minus - f_lo
    if v < hi:
        hi = v
    v = (fb_minus - fb_plus + cfg[ALLOC_DP_MAX] * A) / 2
    if v < hi:
        hi = v
    if lo > hi:  # no feasible split: keep the base forces, report saturation
        d_c = 0.0
        out[OUT_SATURATED + pair] = 1.0
    else:
        d_c = lo if lo > d else d  # max(d, lo)
        d_c = hi if hi < d_c else d_c  # min(max(d, lo), hi)
        out[OUT_SATURATED + pair] = 1.0 if d_c != d else 0.0
    out[OUT_FORCE + plus] = fb_plus + d_c
    out[OUT_FORCE + minus] = fb_minus - d_c
    out[OUT_MOMENT + pair] = (out[OUT_FORCE + plus] - out[OUT_FORCE + minus]) * r_z


@njit(cache=True, inline='always')
def split(cfg: np.ndarray, fb0: float, fb1: float, fb2: float, fb3: float, m_pitch: float,
          m_yaw: float, out: np.ndarray) -> None:
    """The allocation from the zones' base forces Fb_i (N): the pairs' splits of the
    moments (N m) and the pressures, into ``out``."""
    _pair(cfg, out, 0, 2, 0, fb0, fb2, m_pitch)
    _pair(cfg, out, 1, 3, 1, fb1, fb3, m_yaw)
    for i in range(N_ZONES):
        out[OUT_PRESSURE + i] = out[OUT_FORCE + i] / cfg[ALLOC_AREA] + cfg[ALLOC_MARGIN]


@njit(cache=True, inline='always')
def allocate(cfg: np.ndarray, a: np.ndarray, b: np.ndarray, m_pitch: float, m_yaw: float,
             speed: float, out: np.ndarray) -> None:
    """allocation.allocate for loads F_i = a_i v + b_i (four zones): forces, pressures,
    achieved moments and saturation flags into ``out`` (OUT_*); the speed set point of
    every zone is ``speed``."""
    b_mean = (0.0 + b[0] + b[1] + b[2] + b[3]) / N_ZONES  # Python's sum, then / len
    split(cfg, a[0] * speed + b_mean, a[1] * speed + b_mean, a[2] * speed + b_mean,
          a[3] * speed + b_mean, m_pitch, m_yaw, out)


@njit(cache=True, inline='always')
def estimate_allocate(est_cfg: np.ndarray, est_st: np.ndarray, alloc_cfg: np.ndarray,
                      pressures: np.ndarray, strokes: np.ndarray, m_pitch: float,
                      m_yaw: float, speed: float, out: np.ndarray) -> None:
    """The zones-mode part of the attitude step: the load estimates from the zones'
    readings, then the allocation of the moments at the advance speed set point ``speed``
    (m/s; every zone's a = a_nominal) into ``out``."""
    estimate(est_cfg, est_st, pressures, strokes)
    b = est_st[ES_B:ES_B + N_ZONES]
    a = est_cfg[EST_A]
    b_mean = (0.0 + b[0] + b[1] + b[2] + b[3]) / N_ZONES
    split(alloc_cfg, a * speed + b_mean, a * speed + b_mean, a * speed + b_mean,
          a * speed + b_mean, m_pitch, m_yaw, out)
