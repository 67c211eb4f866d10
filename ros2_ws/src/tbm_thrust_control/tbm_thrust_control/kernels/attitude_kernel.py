"""Step kernels of the attitude laws (tbm_thrust_control.laws.attitude_smc): seed 001's sliding
mode controller and the PID baseline, per plane (0 pitch, 1 yaw), moments in N m.

Both laws estimate the set point's rate and acceleration by two filtered derivatives
(DSC filter, time constant tau): z' = (x - z)/tau, output (x - z)/tau before the update
z <- z + k (x - z), k = 1 - exp(-dt/tau), and z = x at the first sample.

SMC (seed 001 eqs. 7 and 10, reconstructed; docs/CONTROL.md "Attitude"), per plane:

    e = x_d - x,  e' = x_d' - x',  I <- I + dt e,  s = e' + c e + c_i I
    K = dc_max |x'| + dk_max |x| + w_max,  sat = clip(s / delta, -1, 1)
    M = J (x_d'' + c e' + c_i e + eps s) + c0 v_m + k0 x_m - f0 + (J eta + K) sat

with (x_m, v_m) = (x, x') or, with ``model_from_setpoint``, (x_d, x_d').

PID: I <- I + dt e,  M = kp e + ki I + kd (x_d' - x') - f0.

The measured attitude (attitude_observer.MeasuredAttitudeController): per plane an alpha-beta
observer on the guidance system's angle x_m (estimation.AlphaBetaObserver): predict
x- = x_hat + dt v_hat, r = x_m - x-, x_hat = x- + alpha r, v_hat = v_hat + (beta/dt) r (the
first sample: x_hat = x_m, v_hat = 0); the law runs on (x_hat, v_hat), and a hand-over's
output offset b is added and decays, b <- b exp(-dt/tau_h), while either plane's is non-zero.

Layout (``cfg`` and ``st`` float64 arrays; a per-plane quantity at SLOT + plane): the
constants below. :func:`law_step` runs either law by ``cfg[CFG_LAW]`` (LAW_SMC, LAW_PID), so
one compiled caller serves both.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tbm_thrust_control.kernels.layout import Slots

LAW_SMC = 0.0
LAW_PID = 1.0

# cfg, both laws
CFG = Slots('CFG_', '''
    law
    dt       s
    tau      s, set point derivative filter
    kf       1 - exp(-dt/tau)
    f0:2     N m, per plane (4, 5): known constant moment (gravity in pitch)
    c        1/s
    eps      1/s
    eta      rad/s^2
    ci       1/s^2
    from_sp  1.0: cancel the soil's model at the set point
    j:2      kg m^2, per plane (11, 12)
    c0:2     N m s/rad, per plane
    k0:2     N m/rad, per plane
    dc:2     N m s/rad, per plane (dc_max)
    dk:2     N m/rad, per plane (dk_max)
    w:2      N m, per plane (w_max)
    delta:2  rad/s, per plane (boundary layer)
    kp:2     N m/rad
    ki:2     N m/(rad s)
    kd:2     N m s/rad
    klayer   1/s, the layer integral's rate (SMC; 0: none, seed 001's law)
''')
(CFG_LAW, CFG_DT, CFG_TAU, CFG_KF, CFG_F0, CFG_C, CFG_EPS, CFG_ETA, CFG_CI, CFG_FROM_SP, CFG_J,
 CFG_C0, CFG_K0, CFG_DC, CFG_DK, CFG_W, CFG_DELTA, CFG_KP, CFG_KI, CFG_KD, CFG_KLAYER) = CFG
CFG_N = CFG.size

# st, per plane (SLOT + plane)
ST = Slots('ST_', '''
    integral:2  rad s, int e
    s:2         rad/s, sliding surface (SMC)
    k:2         N m, the time-varying gain K(t) (SMC)
    z1:2        rad, first derivative filter's state
    z1_set:2    1.0 once the first filter has its first sample
    z2:2        rad/s, second derivative filter's state
    z2_set:2
    layer:2     rad/s^2, the layer integral d (SMC): a constant moment J d taken over
''')
ST_INTEGRAL, ST_S, ST_K, ST_Z1, ST_Z1_SET, ST_Z2, ST_Z2_SET, ST_LAYER = ST
ST_N = ST.size

# measured attitude cfg
MC = Slots('MC_', '''
    dt      s
    alpha   observer gains
    beta
    decay   exp(-dt/tau_h), the hand-over offset's decay per step
    im_k    N m/(rad s), the internal model's gain k_r (0: none)
    im_a:4  its exact zero-order-hold transition (a11, a12, a21, a22) over dt
    im_b:2  its input vector
    im_c:2  its output row (w0 sin phi, cos phi)
    im_up   per step, the rise of its input weight once released (dt / ramp time)
    im_hp   its input washout's pole per step, exp(-w_w dt) (0: no washout)
''')
MC_DT, MC_ALPHA, MC_BETA, MC_DECAY, MC_IM_K, MC_IM_A, MC_IM_B, MC_IM_C, MC_IM_UP, MC_IM_HP = MC
MC_N = MC.size
# measured attitude state, per plane (SLOT + plane)
MS = Slots('MS_', '''
    x:2      rad, observer's angle
    rate:2   rad/s, observer's rate
    x_set:2  1.0 once the observer has its first sample
    bias:2   N m, a hand-over's remaining output offset
    im:4     the internal model's state per plane (z1, z2 at MS_IM + 2 plane)
    im_hold  1.0: the internal model held at zero (not every jack bearing on the ring: the
             caller sets it each step; it would wind up on the start's transient)
    im_w     its input weight, 0 .. 1: ramped up once released, so that it starts on a
             loop that has settled
    im_hp:2  per plane the washout's output (the error without its slow part)
    im_e:2   per plane the error of the step before (the washout's input)
''')
MS_X, MS_RATE, MS_X_SET, MS_BIAS, MS_IM, MS_IM_HOLD, MS_IM_W, MS_IM_HP, MS_IM_E = MS
MS_N = MS.size


@njit(cache=True, inline='always')
def _derivative(cfg: np.ndarray, st: np.ndarray, z: int, z_set: int, x: float) -> float:
    """One filtered derivative (asmc.DirtyDerivative): (x - z)/tau, then z <- z + k (x - z)."""
    if st[z_set] == 0.0:
        st[z] = x
        st[z_set] = 1.0
    d = (x - st[z]) / cfg[CFG_TAU]
    st[z] += cfg[CFG_KF] * (x - st[z])
    return d


@njit(cache=True, inline='always')
def setpoint_derivatives(cfg: np.ndarray, st: np.ndarray, i: int,
                         x_d: float) -> tuple[float, float]:
    """(x_d', x_d'') of plane i after the sample x_d."""
    rate = _derivative(cfg, st, ST_Z1 + i, ST_Z1_SET + i, x_d)
    return rate, _derivative(cfg, st, ST_Z2 + i, ST_Z2_SET + i, rate)


@njit(cache=True, inline='always')
def smc_plane(cfg: np.ndarray, st: np.ndarray, i: int, x_d: float, x: float,
              x_rate: float) -> float:
    """The SMC's moment (N m) of plane i (module docstring), state updated."""
    xd_rate, xd_acc = setpoint_derivatives(cfg, st, i, x_d)
    e = x_d - x
    e_rate = xd_rate - x_rate
    st[ST_INTEGRAL + i] += cfg[CFG_DT] * e
    c, c_i, J = cfg[CFG_C], cfg[CFG_CI], cfg[CFG_J + i]
    s = e_rate + c * e + c_i * st[ST_INTEGRAL + i]
    K = cfg[CFG_DC + i] * abs(x_rate) + cfg[CFG_DK + i] * abs(x) + cfg[CFG_W + i]
    v = s / cfg[CFG_DELTA + i]
    v = v if v < 1.0 else 1.0  # min(1.0, v) as Python evaluates it
    sat = v if v > -1.0 else -1.0  # max(-1.0, v)
    st[ST_S + i] = s
    st[ST_K + i] = K
    if cfg[CFG_FROM_SP] != 0.0:
        x_m, v_m = x_d, xd_rate
    else:
        x_m, v_m = x, x_rate
    m = (J * (xd_acc + c * e_rate + c_i * e + cfg[CFG_EPS] * s) + cfg[CFG_C0 + i] * v_m
         + cfg[CFG_K0 + i] * x_m - cfg[CFG_F0 + i] + (J * cfg[CFG_ETA] + K) * sat)
    if cfg[CFG_KLAYER] > 0.0:  # the layer integral: s back inside half the boundary layer
        half = 0.5 * cfg[CFG_DELTA + i]
        excess = s - half if s > half else (s + half if s < -half else 0.0)
        st[ST_LAYER + i] += cfg[CFG_DT] * cfg[CFG_KLAYER] * excess
        m += J * st[ST_LAYER + i]
    return m


@njit(cache=True, inline='always')
def pid_plane(cfg: np.ndarray, st: np.ndarray, i: int, x_d: float, x: float,
              x_rate: float) -> float:
    """The PID's moment (N m) of plane i (module docstring), state updated."""
    xd_rate, _ = setpoint_derivatives(cfg, st, i, x_d)
    e = x_d - x
    st[ST_INTEGRAL + i] += cfg[CFG_DT] * e
    return (cfg[CFG_KP + i] * e + cfg[CFG_KI + i] * st[ST_INTEGRAL + i]
            + cfg[CFG_KD + i] * (xd_rate - x_rate) - cfg[CFG_F0 + i])


@njit(cache=True, inline='always')
def smc_step(cfg: np.ndarray, st: np.ndarray, pitch_d: float, yaw_d: float, pitch: float,
             yaw: float, pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
    """AttitudeSmc.update: (M_pitch, M_yaw), N m, for [t, t + dt)."""
    m_pitch = smc_plane(cfg, st, 0, pitch_d, pitch, pitch_rate)
    return m_pitch, smc_plane(cfg, st, 1, yaw_d, yaw, yaw_rate)


@njit(cache=True, inline='always')
def pid_step(cfg: np.ndarray, st: np.ndarray, pitch_d: float, yaw_d: float, pitch: float,
             yaw: float, pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
    """AttitudePid.update: (M_pitch, M_yaw), N m."""
    m_pitch = pid_plane(cfg, st, 0, pitch_d, pitch, pitch_rate)
    return m_pitch, pid_plane(cfg, st, 1, yaw_d, yaw, yaw_rate)


@njit(cache=True, inline='always')
def law_step(cfg: np.ndarray, st: np.ndarray, pitch_d: float, yaw_d: float, pitch: float,
             yaw: float, pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
    """The law ``cfg[CFG_LAW]`` names (LAW_SMC or LAW_PID): one step, moments in N m."""
    if cfg[CFG_LAW] == LAW_PID:
        return pid_step(cfg, st, pitch_d, yaw_d, pitch, yaw, pitch_rate, yaw_rate)
    return smc_step(cfg, st, pitch_d, yaw_d, pitch, yaw, pitch_rate, yaw_rate)


@njit(cache=True, inline='always')
def alpha_beta(st: np.ndarray, xs: int, rs: int, ss: int, alpha: float, beta: float,
               dt: float, x: float) -> float:
    """estimation.AlphaBetaObserver.update on floats: position in ``st[xs]``, rate in
    ``st[rs]`` (returned), ``st[ss]`` = 1.0 once started (module docstring)."""
    if st[ss] == 0.0:
        st[xs] = x
        st[rs] = 0.0 * x
        st[ss] = 1.0
        return st[rs]
    r = x - (st[xs] + dt * st[rs])
    st[xs] = st[xs] + dt * st[rs] + alpha * r
    st[rs] = st[rs] + (beta / dt) * r
    return st[rs]


@njit(cache=True, inline='always')
def observe(mcfg: np.ndarray, mst: np.ndarray, i: int, x: float) -> float:
    """Plane i's rate estimate (rad/s) after the measured angle x (rad)."""
    return alpha_beta(mst, MS_X + i, MS_RATE + i, MS_X_SET + i, mcfg[MC_ALPHA],
                      mcfg[MC_BETA], mcfg[MC_DT], x)


@njit(cache=True, inline='always')
def internal_model(mcfg: np.ndarray, mst: np.ndarray, i: int, e: float) -> float:
    """Plane i's internal model of a periodic moment at w0: the resonant term
    M_r = k_r R(s) e,  R(s) = (w0 sin phi + s cos phi) / (s^2 + w0^2)  (e = x_d - x_hat, rad),
    whose gain is unbounded at w0, so that a moment at w0 is rejected whatever the loop's
    bandwidth; phi turns its phase so that near w0 it acts as negative feedback through the
    loop's sensitivity-weighted plant (docs/CONTROL.md). Exact for e held over dt: z+ = A z +
    b w e, M_r = k_r c . z (the output taken before the update: a held command). Held at zero
    while ``mst[MS_IM_HOLD]`` is set (the caller: not every jack bears on the ring yet); once
    released its input weight w rises from 0 to 1 over the ramp, so that it does not wind
    up on the start-up transient."""
    k = mcfg[MC_IM_K]
    if k == 0.0:
        return 0.0
    j = MS_IM + 2 * i
    if mst[MS_IM_HOLD] != 0.0:  # held: no output, no integration (no wind-up)
        mst[j] = 0.0
        mst[j + 1] = 0.0
        mst[MS_IM_W] = 0.0
        mst[MS_IM_HP + i] = 0.0
        mst[MS_IM_E + i] = e
        return 0.0
    if i == 0:  # the weight rises once a step (plane 0 steps first)
        mst[MS_IM_W] = min(mst[MS_IM_W] + mcfg[MC_IM_UP], 1.0)
    # the washout s/(s + w_w) on the error: no stiffness at DC (the resonant term alone has
    # k_r sin(phi)/w0 there, a negative one several times the soil's)
    hp = mcfg[MC_IM_HP] * (mst[MS_IM_HP + i] + e - mst[MS_IM_E + i]) if mcfg[MC_IM_HP] > 0.0 \
        else e
    mst[MS_IM_HP + i] = hp
    mst[MS_IM_E + i] = e
    z1, z2 = mst[j], mst[j + 1]
    we = mst[MS_IM_W] * hp
    out = k * (mcfg[MC_IM_C] * z1 + mcfg[MC_IM_C + 1] * z2)
    mst[j] = mcfg[MC_IM_A] * z1 + mcfg[MC_IM_A + 1] * z2 + mcfg[MC_IM_B] * we
    mst[j + 1] = mcfg[MC_IM_A + 2] * z1 + mcfg[MC_IM_A + 3] * z2 + mcfg[MC_IM_B + 1] * we
    return out


@njit(cache=True, inline='always')
def measured_step(mcfg: np.ndarray, mst: np.ndarray, cfg: np.ndarray, st: np.ndarray,
                  pitch_d: float, yaw_d: float, pitch: float,
                  yaw: float) -> tuple[float, float]:
    """MeasuredAttitudeController.update: the observers on the measured pitch and yaw (rad),
    the law (:func:`law_step` on ``cfg``, ``st``) on their estimates, the internal model of
    the periodic moment (:func:`internal_model`, where its gain is set), plus the decaying
    hand-over offset; moments (N m) for [t, t + dt)."""
    rate_pitch = observe(mcfg, mst, 0, pitch)
    rate_yaw = observe(mcfg, mst, 1, yaw)
    m_pitch, m_yaw = law_step(cfg, st, pitch_d, yaw_d, mst[MS_X], mst[MS_X + 1], rate_pitch,
                              rate_yaw)
    if mcfg[MC_IM_K] != 0.0:
        m_pitch = m_pitch + internal_model(mcfg, mst, 0, pitch_d - mst[MS_X])
        m_yaw = m_yaw + internal_model(mcfg, mst, 1, yaw_d - mst[MS_X + 1])
    b_pitch, b_yaw = mst[MS_BIAS], mst[MS_BIAS + 1]
    if b_pitch != 0.0 or b_yaw != 0.0:  # what a hand-over left, decaying
        m_pitch, m_yaw = m_pitch + b_pitch, m_yaw + b_yaw
        mst[MS_BIAS] = b_pitch * mcfg[MC_DECAY]
        mst[MS_BIAS + 1] = b_yaw * mcfg[MC_DECAY]
    return m_pitch, m_yaw
