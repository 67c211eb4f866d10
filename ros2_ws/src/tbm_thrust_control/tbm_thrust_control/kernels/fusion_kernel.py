"""Step kernel of the fused attitude estimator (tbm_thrust_control.estimators.attitude_fusion):
the jacks' strokes (every step), the guidance system's delayed fixes and, optionally, an
inclinometer's pitch, per plane (0 pitch, 1 yaw), angles in rad.

Geometry (REP-103, small angles; tbm_thrust_sim.machine): the jack of zone i sits on the thrust
ring at (y_i, z_i), 0 top (0, +r), 1 right (-r, 0), 2 bottom (0, -r), 3 left (+r, 0), and its
stroke is s_i = s0_i + x + z_i theta - y_i psi. So, with k = 1/(2r),

    pitch  d = k (s_top - s_bottom),   yaw  d = k (s_right - s_left),

and a rigid ring gives s_top + s_bottom - s_right - s_left = const: a plane whose pair (a, b)
has lost one jack while both jacks (u, w) of the other pair bear uses the 3-jack form

    a missing: d = k (s_u + s_w - 2 s_b),   b missing: d = k (2 s_a - s_u - s_w)

(pitch: a top, b bottom, u, w right, left; yaw: a right, b left, u, w top, bottom), equal to
the 2-jack form up to a constant. With fewer jacks a plane's odometry is held (HOLD).

Jacks used. Jack i is used at step n when the caller's flag ``bearing[i]`` (it bears on the
ring *and is pressurised*) is set with a finite stroke and has been since at least
``debounce`` steps before n (a flag must hold before its jack is used: no flicker, no sample
where flag and stroke disagree; the step it rose is an event, below), and its stroke moved by
at most ``jump`` (m) since the previous step. A dropped flag removes the jack at once; a
jump (a stroke discontinuity: the simulator's instantaneous ring change, a sensor glitch)
removes it for that step only, so it comes back at the next step with a new reference.

Continuity. Per plane c = d + off. When the set of jacks a plane's form uses changes at step
n, the offset is re-referenced on a sample n_r where every jack of the new form already read
the ring it reads now: off = c_(n_r) - d_new(s_(n_r)), so c carries on without a jump and an
unknown ring taper or re-seating never enters (HOLD: c_n = c_(n-1)). n_r is the last *event*
(a flag that rose, a stroke that jumped: the strokes of all four jacks are kept at it) while
it is inside the buffer (c_(n_r) is read there; an event at n itself: c_(n-1) is taken, one
step of motion), else the previous step (its strokes are kept). So a jack that has waited
out its debounce is referenced on the strokes of the instant it was pressurised, and a jack
that leaves is dropped on strokes read before it was flagged off. A plane held (HOLD) while
its jacks wait out their debounce sees no motion in that window; its re-reference on the
pressurisation's strokes then recovers what moved meanwhile.

Delay compensation. c_n is kept in a ring buffer of ``nbuf`` steps. A fresh fix g taken
``age`` steps ago (a whole number, 0 <= age < nbuf, not before the start, newer than the
last fix used) is compared with the odometry of its own instant: nu = g - (b + c_(n - age)).
A fix not flagged fresh, too old, or not newer than the last one used is never filtered (a
held staircase would be, over and over).

Offset filter. Per plane the state (b, beta): b the slow offset between the odometry and
the attitude, beta the inclinometer's bias (pitch only); both random walks, covariance
P = [[Pbb, Pbx], [Pbx, Pxx]] growing by (q_b dt, q_x dt) over the time dt since the plane's
last update. A scalar measurement y = b + h1 beta + c_m + noise(R) (guidance: h1 = 0,
R = sigma_g^2; inclinometer: h1 = 1, R = sigma_i^2) gives

    nu = y - (b + h1 beta + c_m),  S = H P H' + R,  K = P H' / S,  x += K nu,
    P = (I - K H) P (I - K H)' + R K K'   (Joseph form: symmetric and positive),

and the estimate is theta_hat = b + c_n (pitch), psi_hat = b + c_n (yaw).

Layout (``cfg`` and ``st`` float64 arrays): the slot constants below are declared in order by
:class:`~tbm_thrust_control.kernels.layout.Slots` (module-level ints, folded by numba); a
per-plane quantity sits at SLOT + plane. ``st`` ends with the ring buffer:
``st[S_BUF + 2 k + plane]`` for k in [0, nbuf), so its size is :func:`state_size` of the
configuration. The kernels call no kernel of another file.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tbm_thrust_control.kernels.layout import Slots

PITCH, YAW = 0, 1
TOP, RIGHT, BOTTOM, LEFT = 0, 1, 2, 3

# a plane's odometry form
F_HOLD = 0.0  # too few jacks: odometry held
F_FULL = 1.0  # both jacks of the plane's pair
F_NO_A = 2.0  # the pair's first jack (top / right) missing: 3-jack form
F_NO_B = 3.0  # the pair's second jack (bottom / left) missing: 3-jack form

CFG = Slots('C_', '''
    h         s, control period
    k         1/m, 1/(2 r)
    debounce  steps a bearing flag must hold before the jack is used
    jump      m, largest stroke change per step taken as motion
    nbuf      steps kept in the odometry buffer (largest fix age + 1)
    r_g       rad^2, guidance fix variance sigma_g^2
    q_b       rad^2/s, the offset b's random-walk intensity
    p0_b      rad^2, variance of b before the first fix
    incl      1.0: the inclinometer is used
    r_i       rad^2, inclinometer reading variance sigma_i^2
    q_x       rad^2/s, the inclinometer bias' random-walk intensity
    p0_x      rad^2, variance of the inclinometer bias at the start
    incl_age  steps, age of an inclinometer reading
    timeout   steps without a fix before the no-fix flag
''')
(C_H, C_K, C_DEBOUNCE, C_JUMP, C_NBUF, C_R_G, C_Q_B, C_P0_B, C_INCL, C_R_I, C_Q_X, C_P0_X,
 C_INCL_AGE, C_TIMEOUT) = CFG
CFG_SIZE = CFG.size

ST = Slots('S_', '''
    started     1.0 once the odometry has its reference
    n           index of the next step since the start
    head        buffer index of the next step: n mod nbuf, kept by a wrap
    reset       1.0 once reset to a known attitude (fusion_reset)
    prev:4      m, the previous step’s strokes
    held:4      steps each bearing flag (and a finite stroke) has held
    event_n     step of the last event: a flag rose, a stroke jumped (-1: none)
    event_s:4   m, the four strokes at the last event
    event_head  buffer index of the last event
    mask        jacks used at the last step, bit i = zone i
    form:2      F_* odometry form per plane
    off:2       rad, continuity offset per plane
    c:2         rad, odometry c = d + off at the last step per plane
    b:2         rad, offset estimate b per plane
    x:2         rad, inclinometer bias estimate (pitch; yaw unused)
    pbb:2       rad^2, covariance of b
    pbx:2       rad^2, covariance of b and the bias
    pxx:2       rad^2, covariance of the bias
    t_upd:2     step of the last filter update per plane
    out:2       rad, the last estimate (pitch, yaw)
    nu:2        rad, innovation of the last fix per plane
    nu_i        rad, innovation of the last inclinometer reading
    fix_m       step the last fix used was taken (-1: none)
    fix_age     steps, age of the last fix used when it arrived
    fixes       fixes used
    rejected    fixes flagged fresh but not used (too old, not newer, not finite)
    incl_n      inclinometer readings used
    reref       re-references (odometry form changes) per plane, summed
    all4        1.0 while all four jacks are used
    ring_ref    m, s_top + s_bottom - s_right - s_left when all four jacks were last taken
                into use
    ring_res    rad, k times that sum's change since (0 for a rigid ring)
    buf:0       rad, ring buffer of c: st[S_BUF + 2 k + plane]
''')
(S_STARTED, S_N, S_HEAD, S_RESET, S_PREV, S_HELD, S_EVENT_N, S_EVENT_S, S_EVENT_HEAD, S_MASK,
 S_FORM, S_OFF, S_C, S_B, S_X, S_PBB, S_PBX, S_PXX, S_T_UPD, S_OUT, S_NU, S_NU_I, S_FIX_M,
 S_FIX_AGE, S_FIXES, S_REJECTED, S_INCL_N, S_REREF, S_ALL4, S_RING_REF, S_RING_RES, S_BUF) = ST
ST_FIXED = ST.size


def state_size(cfg: np.ndarray) -> int:
    """Length of the state array of configuration ``cfg`` (the fixed slots, then the ring
    buffer of c for both planes)."""
    return ST_FIXED + 2 * int(cfg[C_NBUF])


@njit(cache=True, inline='always')
def _form(mask: int, a: int, b: int, u: int, w: int) -> float:
    """The odometry form of the plane with the pair (a, b) and the cross pair (u, w) when the
    jacks of ``mask`` are used."""
    has_a = (mask >> a) & 1 != 0
    has_b = (mask >> b) & 1 != 0
    cross = (mask >> u) & 1 != 0 and (mask >> w) & 1 != 0
    if has_a and has_b:
        return F_FULL
    if has_b and cross:
        return F_NO_A
    if has_a and cross:
        return F_NO_B
    return F_HOLD


@njit(cache=True, inline='always')
def _odometry(form: float, s: np.ndarray, a: int, b: int, u: int, w: int, k: float) -> float:
    """d of ``form`` from the strokes s (rad; module docstring); 0 for F_HOLD."""
    if form == F_FULL:
        return k * (s[a] - s[b])
    if form == F_NO_A:
        return k * (s[u] + s[w] - 2.0 * s[b])
    if form == F_NO_B:
        return k * (2.0 * s[a] - s[u] - s[w])
    return 0.0


@njit(cache=True, inline='always')
def _back(head: float, age: float, nbuf: float) -> int:
    """Buffer index of the step ``age`` (0 <= age < nbuf) steps before the one at ``head``."""
    j = head - age
    return int(j if j >= 0.0 else j + nbuf)


@njit(cache=True, inline='always')
def _plane(cfg: np.ndarray, st: np.ndarray, p: int, a: int, b: int, u: int, w: int,
           strokes: np.ndarray, mask: int, slot: int) -> None:
    """Plane p's odometry at this step: the form of the jacks used, a re-reference (on the
    last event's strokes or the previous step's, module docstring) when it changed, c into
    st[S_C + p] and the buffer's ``slot``."""
    k = cfg[C_K]
    form = _form(mask, a, b, u, w)
    if form != st[S_FORM + p]:
        if form != F_HOLD:
            n = st[S_N]
            ev = st[S_EVENT_N]
            if ev >= 0.0 and n - ev < cfg[C_NBUF]:  # on the strokes of the last event
                ref = st[S_EVENT_S:S_EVENT_S + 4]
                c_ref = st[S_BUF + 2 * int(st[S_EVENT_HEAD]) + p] if ev < n else st[S_C + p]
            else:  # on the previous step's
                ref = st[S_PREV:S_PREV + 4]
                c_ref = st[S_C + p]
            st[S_OFF + p] = c_ref - _odometry(form, ref, a, b, u, w, k)
        st[S_FORM + p] = form
        st[S_REREF] += 1.0
    if form != F_HOLD:
        st[S_C + p] = _odometry(form, strokes, a, b, u, w, k) + st[S_OFF + p]
    st[slot + p] = st[S_C + p]


@njit(cache=True, inline='always')
def _update(cfg: np.ndarray, st: np.ndarray, p: int, h1: float, nu: float, R: float,
            n: float) -> None:
    """Measurement update of plane p's (b, beta) with y = b + h1 beta + c_m + noise(R),
    innovation ``nu``, at step n: the covariance first grows over the time since the
    plane's last update (module docstring)."""
    dt = (n - st[S_T_UPD + p]) * cfg[C_H]
    st[S_T_UPD + p] = n
    pbb = st[S_PBB + p] + cfg[C_Q_B] * dt
    pbx = st[S_PBX + p]
    pxx = st[S_PXX + p] + cfg[C_Q_X] * dt if p == PITCH else st[S_PXX + p]
    ph0 = pbb + h1 * pbx
    ph1 = pbx + h1 * pxx
    s = ph0 + h1 * ph1 + R
    k0 = ph0 / s
    k1 = ph1 / s
    st[S_B + p] += k0 * nu
    st[S_X + p] += k1 * nu
    a00 = 1.0 - k0
    a01 = -k0 * h1
    a10 = -k1
    a11 = 1.0 - k1 * h1
    m00 = a00 * pbb + a01 * pbx
    m01 = a00 * pbx + a01 * pxx
    m10 = a10 * pbb + a11 * pbx
    m11 = a10 * pbx + a11 * pxx
    st[S_PBB + p] = m00 * a00 + m01 * a01 + R * k0 * k0
    st[S_PBX + p] = m00 * a10 + m01 * a11 + R * k0 * k1
    st[S_PXX + p] = m10 * a10 + m11 * a11 + R * k1 * k1


@njit(cache=True, inline='always')
def fusion_start(cfg: np.ndarray, st: np.ndarray, strokes: np.ndarray,
                 bearing: np.ndarray) -> None:
    """Take the readings ``strokes`` (m) and flags ``bearing`` as the odometry's reference:
    the flagged jacks with a finite stroke are used at once (they were bearing before), each
    plane's c = 0, the step count and the buffer start empty. The filter's state (b, beta,
    P) is left as it is (fusion_reset, the caller)."""
    mask = 0
    for i in range(4):
        s = strokes[i]
        st[S_PREV + i] = s
        ok = bearing[i] >= 0.5 and math.isfinite(s)
        st[S_HELD + i] = cfg[C_DEBOUNCE] + 1.0 if ok else 0.0
        if ok:
            mask |= 1 << i
    st[S_MASK] = float(mask)
    k = cfg[C_K]
    for p in range(2):
        a, b, u, w = (TOP, BOTTOM, RIGHT, LEFT) if p == PITCH else (RIGHT, LEFT, TOP, BOTTOM)
        form = _form(mask, a, b, u, w)
        st[S_FORM + p] = form
        st[S_OFF + p] = -_odometry(form, strokes, a, b, u, w, k)
        st[S_C + p] = 0.0
        st[S_T_UPD + p] = 0.0
    st[S_N] = 0.0
    st[S_HEAD] = 0.0
    st[S_EVENT_N] = -1.0
    st[S_FIX_M] = -1.0
    st[S_ALL4] = 1.0 if mask == 15 else 0.0
    st[S_RING_REF] = strokes[TOP] + strokes[BOTTOM] - strokes[RIGHT] - strokes[LEFT]
    st[S_RING_RES] = 0.0
    st[S_STARTED] = 1.0


@njit(cache=True, inline='always')
def fusion_reset(cfg: np.ndarray, st: np.ndarray, strokes: np.ndarray, bearing: np.ndarray,
                 pitch: float, yaw: float, var: float) -> None:
    """Start (or hand over) at the attitude (pitch, yaw) (rad) with variance ``var`` (rad^2)
    of each, the odometry referenced on ``strokes`` and ``bearing``; the inclinometer's bias
    keeps its estimate and covariance, decoupled from b."""
    fusion_start(cfg, st, strokes, bearing)
    st[S_RESET] = 1.0
    st[S_B + PITCH], st[S_B + YAW] = pitch, yaw
    for p in range(2):
        st[S_PBB + p] = var
        st[S_PBX + p] = 0.0
        st[S_OUT + p] = st[S_B + p]


@njit(cache=True, inline='always')
def fusion_init(cfg: np.ndarray, st: np.ndarray) -> None:
    """A fresh state: not started, b = beta = 0 with their prior variances."""
    st[:] = 0.0
    for p in range(2):
        st[S_PBB + p] = cfg[C_P0_B]
        st[S_PXX + p] = cfg[C_P0_X] if p == PITCH else 0.0
    st[S_FIX_M] = -1.0


@njit(cache=True, inline='always')
def fusion_step(cfg: np.ndarray, st: np.ndarray, strokes: np.ndarray, bearing: np.ndarray,
                fix_pitch: float, fix_yaw: float, fix_age: float, fix_fresh: float,
                incl_pitch: float, incl_fresh: float) -> tuple[float, float]:
    """One control step: the strokes (m, zones 0 top, 1 right, 2 bottom, 3 left) and bearing
    flags (1.0: the jack bears on the ring, pressurised) read now; a guidance fix (pitch,
    yaw, rad) taken ``fix_age`` steps ago when ``fix_fresh`` is 1.0; an inclinometer pitch
    (rad, lever arm already corrected, ``cfg[C_INCL_AGE]`` steps old) when ``incl_fresh``
    is 1.0. Returns (theta_hat, psi_hat), rad (module docstring)."""
    if st[S_STARTED] == 0.0:
        fusion_start(cfg, st, strokes, bearing)
    n = st[S_N]
    nbuf = cfg[C_NBUF]
    # the jacks used
    mask = 0
    event = False
    for i in range(4):
        s = strokes[i]
        prev = st[S_PREV + i]
        if bearing[i] >= 0.5 and math.isfinite(s):
            st[S_HELD + i] += 1.0
            jump = not abs(s - prev) <= cfg[C_JUMP]  # a NaN before: a jump
            if st[S_HELD + i] == 1.0 or jump:
                event = True
            elif st[S_HELD + i] > cfg[C_DEBOUNCE]:
                mask |= 1 << i
        else:
            st[S_HELD + i] = 0.0
    st[S_MASK] = float(mask)
    if event:
        st[S_EVENT_N] = n
        st[S_EVENT_HEAD] = st[S_HEAD]
        for i in range(4):
            st[S_EVENT_S + i] = strokes[i]
    # odometry per plane, into the buffer
    head = st[S_HEAD]
    slot = S_BUF + 2 * int(head)
    _plane(cfg, st, PITCH, TOP, BOTTOM, RIGHT, LEFT, strokes, mask, slot)
    _plane(cfg, st, YAW, RIGHT, LEFT, TOP, BOTTOM, strokes, mask, slot)
    ring = strokes[TOP] + strokes[BOTTOM] - strokes[RIGHT] - strokes[LEFT]
    if mask == 15:
        if st[S_ALL4] == 0.0:
            st[S_RING_REF] = ring
        st[S_RING_RES] = cfg[C_K] * (ring - st[S_RING_REF])
        st[S_ALL4] = 1.0
    else:
        st[S_ALL4] = 0.0
    for i in range(4):
        st[S_PREV + i] = strokes[i]
    # the guidance fix, compared with the odometry of its own instant
    if fix_fresh != 0.0:
        m = n - fix_age
        if m < 0.0 and st[S_FIXES] == 0.0 and fix_age == math.floor(fix_age):
            # the first fix, taken before the estimator's first step: the machine stood
            # still until then (a start or a ring build), so it is compared with the first
            # odometry sample
            m, fix_age = 0.0, n
        if (fix_age >= 0.0 and fix_age < nbuf and fix_age == math.floor(fix_age)
                and m >= 0.0 and m > st[S_FIX_M]
                and math.isfinite(fix_pitch) and math.isfinite(fix_yaw)):
            old = S_BUF + 2 * _back(head, fix_age, nbuf)
            nu = fix_pitch - (st[S_B + PITCH] + st[old + PITCH])
            st[S_NU + PITCH] = nu
            _update(cfg, st, PITCH, 0.0, nu, cfg[C_R_G], n)
            nu = fix_yaw - (st[S_B + YAW] + st[old + YAW])
            st[S_NU + YAW] = nu
            _update(cfg, st, YAW, 0.0, nu, cfg[C_R_G], n)
            st[S_FIX_M] = m
            st[S_FIX_AGE] = fix_age
            st[S_FIXES] += 1.0
        else:
            st[S_REJECTED] += 1.0
    # the inclinometer: pitch + its bias
    if cfg[C_INCL] != 0.0 and incl_fresh != 0.0 and math.isfinite(incl_pitch):
        m = n - cfg[C_INCL_AGE]
        if m >= 0.0:
            old = S_BUF + 2 * _back(head, cfg[C_INCL_AGE], nbuf)
            nu = incl_pitch - (st[S_B + PITCH] + st[S_X + PITCH] + st[old + PITCH])
            st[S_NU_I] = nu
            _update(cfg, st, PITCH, 1.0, nu, cfg[C_R_I], n)
            st[S_INCL_N] += 1.0
    st[S_N] = n + 1.0
    head += 1.0
    st[S_HEAD] = head if head < nbuf else 0.0
    pitch_hat = st[S_B + PITCH] + st[S_C + PITCH]
    yaw_hat = st[S_B + YAW] + st[S_C + YAW]
    st[S_OUT + PITCH] = pitch_hat
    st[S_OUT + YAW] = yaw_hat
    return pitch_hat, yaw_hat
