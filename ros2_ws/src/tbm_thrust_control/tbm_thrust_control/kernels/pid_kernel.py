"""Compiled step of a discrete PID loop (tbm_thrust_control.laws.pid).

    u = kp e + I + D,   I[k+1] = I[k] + dt (ki e + kaw (u_sat - u)),
    D = a D - (1 - a) kd (y - y_prev) / dt,  a = tf / (tf + dt)   (derivative on -y),

u_sat = min(max(u, 0), 1). ``cfg`` (CFG_SIZE,) holds the gains, ``st`` (ST_SIZE,) the state.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tbm_thrust_control.kernels import estimator_kernel, refresh_cache
from tbm_thrust_control.kernels.estimator_kernel import clip01
from tbm_thrust_control.kernels.layout import Slots

# cfg slots
CFG = Slots('', '''
    kp
    ki
    kd
    tf
    kaw
    dt
''')
KP, KI, KD, TF, KAW, DT = CFG
CFG_SIZE = CFG.size
# st slots
ST = Slots('', '''
    integral
    derivative
    y_prev
    y_prev_set
    saturated
''')
INTEGRAL, DERIVATIVE, Y_PREV, Y_PREV_SET, SATURATED = ST
ST_SIZE = ST.size


@njit(cache=True)
def pid_loop(cfg: np.ndarray, st: np.ndarray, r: float, y: float) -> float:
    """Saturated output for reference r and measurement y (same unit)."""
    e = r - y
    dt, kd = cfg[DT], cfg[KD]
    if st[Y_PREV_SET] != 0.0 and kd > 0.0:
        a = cfg[TF] / (cfg[TF] + dt)
        st[DERIVATIVE] = a * st[DERIVATIVE] - (1 - a) * kd * (y - st[Y_PREV]) / dt
    st[Y_PREV], st[Y_PREV_SET] = y, 1.0
    u = cfg[KP] * e + st[INTEGRAL] + st[DERIVATIVE]
    u_sat = clip01(u)
    st[SATURATED] = 1.0 if u_sat != u else 0.0
    st[INTEGRAL] += dt * (cfg[KI] * e + cfg[KAW] * (u_sat - u))
    return u_sat


@njit(cache=True)
def pid_loop_batch(cfg: np.ndarray, st: np.ndarray, r: np.ndarray, y: np.ndarray,
                   out: np.ndarray) -> None:
    """:func:`pid_loop` of every member (st (n, ST_SIZE)) into out (n,)."""
    for i in range(st.shape[0]):
        out[i] = pid_loop(cfg, st[i], r[i], y[i])


refresh_cache(globals(), [estimator_kernel])
