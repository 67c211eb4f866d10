"""Compiled steps of a zone's part in the machine's cascade (tbm_thrust_control.laws.machine_mode).

    PFCV feed    u1 = min(max((A v_sp+ + Ctp P+ + q_m) / K_sv, 0), 1)
    relief open  P - P1_hat > 0.25 q_m / K_r           (the controller's PPRV model)
    target       P1* = k_ff P_sp - q_m/K_r + kp e + I,  kp = w_c / p_c(s),  e = P_sp - P
                 (relief closed: P_sp - q_m/K_r),  p_c = K_r E / (V_dead + A s+)
    commit       I += dt w_c e unless blocked (target beyond [0, K_sp] in e's direction, or
                 the relief closed); the PPRV model advances with min(max(P1*/K_sp, 0), 1)

``cfg`` (CFG_SIZE,) holds the nominal values and gains, ``st`` (ST_SIZE,) the state (the
integrator, its "set" flag, the flags of the last step, the PPRV model's (y, y')).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tbm_thrust_control.kernels import estimator_kernel, refresh_cache
from tbm_thrust_control.kernels.estimator_kernel import clip01, valve_step
from tbm_thrust_control.kernels.layout import Slots

# cfg slots
CFG = Slots('', '''
    a
    ctp
    k_sv
    k_sp
    k_r
    e
    v_dead
    margin
    w_c
    k_ff
    dt
    pprv_map:6  six entries
''')
A, CTP, K_SV, K_SP, K_R, E, V_DEAD, MARGIN, W_C, K_FF, DT, PPRV_MAP = CFG
CFG_SIZE = CFG.size
# st slots
ST = Slots('', '''
    integral
    integral_set
    saturated
    relief_open
    pprv_y
    pprv_yd
''')
INTEGRAL, INTEGRAL_SET, SATURATED, RELIEF_OPEN, PPRV_Y, PPRV_YD = ST
ST_SIZE = ST.size


@njit(cache=True)
def flow_feed(cfg: np.ndarray, speed_sp: float, pressure: float) -> float:
    """PFCV input in [0, 1] for the set speed (m/s) at the measured pressure (Pa)."""
    v = 0.0 if speed_sp < 0.0 else speed_sp
    p = 0.0 if pressure < 0.0 else pressure
    q = cfg[A] * v + cfg[CTP] * p + cfg[MARGIN]
    return clip01(q / cfg[K_SV])


@njit(cache=True)
def relief_pole(cfg: np.ndarray, stroke: float) -> float:
    """p_c = K_r E / (V_dead + A s), 1/s."""
    s = 0.0 if stroke < 0.0 else stroke
    return cfg[K_R] * cfg[E] / (cfg[V_DEAD] + cfg[A] * s)


@njit(cache=True)
def chamber_target(cfg: np.ndarray, st: np.ndarray, pressure_sp: float, pressure: float,
                   stroke: float) -> float:
    """The relief setting target P1* (Pa) for [t, t + dt) (ChamberPressureLoop.target)."""
    if st[INTEGRAL_SET] == 0.0:  # start as if at steady state: P1* = P_sp - q_m/K_r
        st[INTEGRAL], st[INTEGRAL_SET] = (1.0 - cfg[K_FF]) * pressure_sp, 1.0
    is_open = pressure - st[PPRV_Y] > 0.25 * cfg[MARGIN] / cfg[K_R]
    st[RELIEF_OPEN] = 1.0 if is_open else 0.0
    if not is_open:
        return pressure_sp - cfg[MARGIN] / cfg[K_R]
    e = pressure_sp - pressure
    kp = cfg[W_C] / relief_pole(cfg, stroke)
    return cfg[K_FF] * pressure_sp - cfg[MARGIN] / cfg[K_R] + kp * e + st[INTEGRAL]


@njit(cache=True)
def chamber_commit(cfg: np.ndarray, st: np.ndarray, pressure_sp: float, pressure: float,
                   target: float) -> None:
    """Integrate unless blocked; advance the PPRV model with the command sent."""
    e = pressure_sp - pressure
    u = target / cfg[K_SP]
    st[SATURATED] = 1.0 if (u > 1.0 or u < 0.0) else 0.0
    blocked = (u > 1.0 and e > 0.0) or (u < 0.0 and e < 0.0) or st[RELIEF_OPEN] == 0.0
    if not blocked and st[INTEGRAL_SET] != 0.0:
        st[INTEGRAL] += cfg[DT] * cfg[W_C] * e
    valve_step(cfg[PPRV_MAP:PPRV_MAP + 6], st, PPRV_Y, clip01(u))


refresh_cache(globals(), [estimator_kernel])
