"""The fused attitude estimator (strokes + delayed guidance fixes + inclinometer) against closed
forms, on a synthetic shield whose attitude is known at every step.

The shield rotates as theta(t) = theta0 + B sin(Omega t) + A sin(omega t) (a steering swing of
1 mm/m over 10 min and the 10 rad/s tone of the cutterhead's moment w(t)), likewise in yaw,
and advances at 1.2 mm/s; its four strokes follow the rigid kinematics
s_i = s0_i + x + z_i theta - y_i psi (jack circle r = r_z = 2.835 m). Sensors as the plant's
``realistic`` preset (tbm_thrust_sim.sensors): strokes 1 um noise, 2 um resolution, 1 ms late;
guidance 1 Hz, 1 s late, 0.01 mm/m resolution, sigma 0.05 mm/m (and 0.1 mm/m, a typical
guidance system's accuracy). Each case is also run through a naive estimator — the held
guidance reading, or this estimator's kernel fed as a naive integration would feed it (flags
ignored, stale fixes as fresh, no fix age) — to show it misses the bound the fused one meets.
Every bound is derived in its test from the physics of the case, not fitted to the result.

1 mm/m = 1e-3 rad. The drivers are compiled loops (not cached: numba's cache would not see a
change of the kernel they inline, which lives in another file).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from numba import njit

from tbm_thrust_control.estimators.attitude_fusion import (
    MM_M,
    AttitudeFusion,
    FusionParams,
    config,
)
from tbm_thrust_control.kernels import fusion_kernel as fk
from tbm_thrust_control.kernels.layout import Slots
from tbm_thrust_control.spec import InputError

H = 1e-3
R_Z = 0.9 * 3.15
K = 1.0 / (2.0 * R_Z)

# -- the synthetic shield and its sensors: a scenario vector -----------------------------------
SC = Slots('SC_', '''
    h
    r
    v           m/s advance
    th:5        theta0, B, Omega, A, omega
    ps:5
    s_sigma
    s_res
    s_delay     steps
    g_sigma
    g_res
    g_period    steps
    g_delay     steps
    out:2       guidance outage [from, to): no fix taken (steps)
    i_on
    i_sigma
    i_period
    i_bias
    ring        step of a ring change (-1: none)
    back        m, strokes back at the ring change
    taper:2     rad, the new ring's taper (pitch, yaw)
    build       steps standing with the jacks off the ring (0: instantaneous)
    press       steps from touching to pressurised (flags back)
    settle      m, the top pad's settling on the new ring ...
    settle_tau  ... decaying over these steps
    jack        zone lifted off the ring (-1: none) ...
    joff:2      ... over [from, to) steps
    lift        m, retracted over the first second
    reseat      m, its stroke offset after it returns
''')
(SC_H, SC_R, SC_V, SC_TH, SC_PS, SC_S_SIGMA, SC_S_RES, SC_S_DELAY, SC_G_SIGMA, SC_G_RES,
 SC_G_PERIOD, SC_G_DELAY, SC_OUT, SC_I_ON, SC_I_SIGMA, SC_I_PERIOD, SC_I_BIAS, SC_RING, SC_BACK,
 SC_TAPER, SC_BUILD, SC_PRESS, SC_SETTLE, SC_SETTLE_TAU, SC_JACK, SC_JOFF, SC_LIFT, SC_RESEAT) = SC
SC_SIZE = SC.size

Y_OF = np.array([0.0, -1.0, 0.0, 1.0])
Z_OF = np.array([1.0, 0.0, -1.0, 0.0])
S_OF = np.array([0.10, 0.12, 0.09, 0.11])  # m, the strokes at x = theta = psi = 0

# what each estimator instance is fed
MODE_FUSED = 0  # the contract: pressurised flags, fresh fixes with their age
MODE_NO_FLAGS = 1  # every jack always bearing (with the jump detector off: no continuity)
MODE_STALE = 2  # the held guidance value fed as fresh on the fix schedule (outage unflagged)
MODE_NO_AGE = 3  # fixes fed as taken now (no delay compensation)
MODE_TOUCH = 4  # flags set at the first touch of the ring, before pressurised

# mem slots of the reading generator
M_HELD = 0  # the guidance's held (pitch, yaw)


def scenario(**kw: float) -> np.ndarray:
    """The realistic scenario vector with ``kw`` overrides (names of SC's slots; tuples for
    the wider ones)."""
    base: dict[str, Any] = {
        'h': H, 'r': R_Z, 'v': 1.2e-3,
        'th': (1.0e-3, 1.0e-3, 2 * math.pi / 600, 3e-5, 10.0),
        'ps': (-2.0e-3, 0.7e-3, 2 * math.pi / 900, 2e-5, 10.0),
        's_sigma': 1e-6, 's_res': 2e-6, 's_delay': 1,
        'g_sigma': 0.05 * MM_M, 'g_res': 0.01 * MM_M, 'g_period': 1000, 'g_delay': 1000,
        'out': (-1, -1), 'i_on': 0, 'i_sigma': 0.1 * MM_M, 'i_period': 100, 'i_bias': 0.0,
        'ring': -1, 'back': 1.5, 'taper': (0.0, 0.0), 'build': 0, 'press': 0,
        'settle': 0.0, 'settle_tau': 300, 'jack': -1, 'joff': (-1, -1), 'lift': 0.05,
        'reseat': 0.0}
    base.update(kw)
    return SC.pack(base)


@njit
def _quant(x: float, res: float) -> float:
    return res * math.floor(x / res + 0.5) if res > 0.0 else x


@njit
def _truth(sc: np.ndarray, n: int) -> tuple[float, float, float]:
    """(theta, psi, x) at step n; the machine stands through a ring build and the
    pressurisation after it."""
    h = sc[SC_H]
    f0 = sc[SC_RING]
    f1 = f0 + sc[SC_BUILD] + sc[SC_PRESS]
    if f0 >= 0.0 and f1 > f0 and n >= f0:
        ta = f0 * h if n < f1 else (n - (f1 - f0)) * h
    else:
        ta = n * h
    th = (sc[SC_TH] + sc[SC_TH + 1] * math.sin(sc[SC_TH + 2] * ta)
          + sc[SC_TH + 3] * math.sin(sc[SC_TH + 4] * ta))
    ps = (sc[SC_PS] + sc[SC_PS + 1] * math.sin(sc[SC_PS + 2] * ta + 1.0)
          + sc[SC_PS + 3] * math.sin(sc[SC_PS + 4] * ta + 0.5))
    return th, ps, sc[SC_V] * ta


@njit
def _true_strokes(sc: np.ndarray, n: int, s: np.ndarray) -> None:
    """The four strokes at step n (m): the rigid kinematics, the ring change, the lifted
    jack."""
    th, ps, x = _truth(sc, n)
    r = sc[SC_R]
    for i in range(4):
        s[i] = S_OF[i] + x + r * Z_OF[i] * th - r * Y_OF[i] * ps
    ring = sc[SC_RING]
    if ring >= 0.0 and n >= ring:
        for i in range(4):
            s[i] -= sc[SC_BACK]
        s[0] += r * sc[SC_TAPER]
        s[2] -= r * sc[SC_TAPER]
        s[1] += r * sc[SC_TAPER + 1]
        s[3] -= r * sc[SC_TAPER + 1]
        touch = ring + sc[SC_BUILD]
        if n < touch:  # retracted, off the ring
            for i in range(4):
                s[i] -= 0.05
        elif sc[SC_SETTLE] != 0.0:
            s[0] += sc[SC_SETTLE] * math.exp(-(n - touch) / sc[SC_SETTLE_TAU])
    j = int(sc[SC_JACK])
    if j >= 0 and n >= sc[SC_JOFF]:
        if n < sc[SC_JOFF + 1]:
            s[j] -= sc[SC_LIFT] * min(1.0, (n - sc[SC_JOFF]) * sc[SC_H])
        else:
            s[j] += sc[SC_RESEAT]


@njit
def _read(sc: np.ndarray, n: int, mem: np.ndarray, s: np.ndarray, flags: np.ndarray,
          touch: np.ndarray, fix: np.ndarray, incl: np.ndarray) -> None:
    """The readings at step n: strokes s (noisy, quantised, s_delay late), the pressurised
    flags and the touching flags, the fix (pitch, yaw, age in steps, fresh; fresh = 2.0
    where a stale value is due on the schedule during an outage) and the inclinometer
    (pitch, fresh). ``mem``: the guidance's held reading."""
    _true_strokes(sc, max(n - int(sc[SC_S_DELAY]), 0), s)
    for i in range(4):
        s[i] = _quant(s[i] + sc[SC_S_SIGMA] * np.random.standard_normal(), sc[SC_S_RES])
        flags[i] = 1.0
        touch[i] = 1.0
    ring = sc[SC_RING]
    if ring >= 0.0 and ring <= n < ring + sc[SC_BUILD] + sc[SC_PRESS]:
        for i in range(4):
            flags[i] = 0.0
            if n < ring + sc[SC_BUILD]:
                touch[i] = 0.0
    j = int(sc[SC_JACK])
    if j >= 0 and sc[SC_JOFF] <= n < sc[SC_JOFF + 1] + sc[SC_PRESS]:
        flags[j] = 0.0
        if n < sc[SC_JOFF + 1]:
            touch[j] = 0.0
    d = int(sc[SC_G_DELAY])
    m = n - d
    fix[2], fix[3] = float(d), 0.0
    if m >= 0 and m % int(sc[SC_G_PERIOD]) == 0:
        if sc[SC_OUT] <= m < sc[SC_OUT + 1]:
            fix[3] = 2.0
        else:
            th, ps, _ = _truth(sc, m)
            mem[M_HELD] = _quant(th + sc[SC_G_SIGMA] * np.random.standard_normal(),
                                 sc[SC_G_RES])
            mem[M_HELD + 1] = _quant(ps + sc[SC_G_SIGMA] * np.random.standard_normal(),
                                     sc[SC_G_RES])
            fix[3] = 1.0
    fix[0], fix[1] = mem[M_HELD], mem[M_HELD + 1]
    incl[1] = 0.0
    if sc[SC_I_ON] != 0.0 and n % int(sc[SC_I_PERIOD]) == 0:
        th, _, _ = _truth(sc, n)
        incl[0] = th + sc[SC_I_BIAS] + sc[SC_I_SIGMA] * np.random.standard_normal()
        incl[1] = 1.0


@njit
def _start_mem(sc: np.ndarray, mem: np.ndarray) -> None:
    """The guidance displays the attitude at t = 0 until its first fix arrives."""
    th, ps, _ = _truth(sc, 0)
    mem[M_HELD], mem[M_HELD + 1] = th, ps


@njit
def simulate(sc: np.ndarray, cfgs: np.ndarray, sts: np.ndarray, modes: np.ndarray,
             seed: int, n_steps: int, dec: int) -> np.ndarray:
    """Run the estimator instances (rows of cfgs, sts, fed per ``modes``) on the scenario;
    every dec-th step a row: each instance's (pitch, yaw) error (rad), then the held
    guidance reading's, then the truth (pitch, yaw)."""
    np.random.seed(seed)
    k = cfgs.shape[0]
    rec = np.zeros((n_steps // dec + 1, 2 * k + 4))
    mem = np.zeros(2)
    _start_mem(sc, mem)
    s = np.zeros(4)
    flags = np.zeros(4)
    touch = np.zeros(4)
    ones = np.ones(4)
    fix = np.zeros(4)
    incl = np.zeros(2)
    j = 0
    for n in range(n_steps):
        _read(sc, n, mem, s, flags, touch, fix, incl)
        th, ps, _ = _truth(sc, n)
        row = n % dec == 0
        for i in range(k):
            mode = modes[i]
            bearing = flags
            if mode == MODE_NO_FLAGS:
                bearing = ones
            elif mode == MODE_TOUCH:
                bearing = touch
            fresh = 1.0 if fix[3] == 1.0 or (mode == MODE_STALE and fix[3] == 2.0) else 0.0
            age = 0.0 if mode == MODE_NO_AGE else fix[2]
            p, y = fk.fusion_step(cfgs[i], sts[i], s, bearing, fix[0], fix[1], age, fresh,
                                  incl[0], incl[1])
            if row:
                rec[j, 2 * i], rec[j, 2 * i + 1] = p - th, y - ps
        if row:
            rec[j, 2 * k], rec[j, 2 * k + 1] = fix[0] - th, fix[1] - ps
            rec[j, 2 * k + 2], rec[j, 2 * k + 3] = th, ps
            j += 1
    return rec[:j]


@njit
def record_inputs(sc: np.ndarray, seed: int, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The fused instance's inputs of every step: (strokes | flags) (n, 8) and (fix pitch,
    yaw, age, fresh, incl, incl fresh) (n, 6)."""
    np.random.seed(seed)
    a = np.zeros((n_steps, 8))
    b = np.zeros((n_steps, 6))
    mem = np.zeros(2)
    _start_mem(sc, mem)
    touch = np.zeros(4)
    fix = np.zeros(4)
    incl = np.zeros(2)
    s = np.zeros(4)
    flags = np.zeros(4)
    for n in range(n_steps):
        _read(sc, n, mem, s, flags, touch, fix, incl)
        a[n, :4], a[n, 4:] = s, flags
        b[n, 0], b[n, 1], b[n, 2] = fix[0], fix[1], fix[2]
        b[n, 3] = 1.0 if fix[3] == 1.0 else 0.0
        b[n, 4], b[n, 5] = incl[0], incl[1]
    return a, b


@njit
def replay(cfg: np.ndarray, st: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The kernel over recorded inputs in a compiled loop; (pitch, yaw) per step."""
    out = np.empty((a.shape[0], 2))
    for n in range(a.shape[0]):
        out[n, 0], out[n, 1] = fk.fusion_step(cfg, st, a[n, :4], a[n, 4:], b[n, 0], b[n, 1],
                                              b[n, 2], b[n, 3], b[n, 4], b[n, 5])
    return out


def run(sc: np.ndarray, setups: list[tuple[FusionParams, int, dict[str, float]]],
        seconds: float, seed: int = 1, dec: int = 1) -> np.ndarray:
    """:func:`simulate`'s record with one instance per (params, mode, cfg slot overrides);
    the instances' final states in ``run.states``."""
    cfgs = []
    for params, _, over in setups:
        cfg = config(params, H, R_Z)
        for slot, value in over.items():
            cfg[getattr(fk, slot)] = value
        cfgs.append(cfg)
    cfg_a = np.array(cfgs)
    sts = np.zeros((len(cfgs), fk.state_size(cfg_a[0])))
    for cfg, st in zip(cfg_a, sts, strict=True):
        fk.fusion_init(cfg, st)
    modes = np.array([m for _, m, _ in setups], dtype=np.int64)
    rec = simulate(sc, cfg_a, sts, modes, seed, round(seconds / H), dec)
    run.states = sts  # type: ignore[attr-defined]
    return rec


def fusion_with(params: FusionParams, st: np.ndarray) -> AttitudeFusion:
    """An estimator of ``params`` in the state ``st`` (for its health)."""
    est = AttitudeFusion(params, H, R_Z)
    est.st[:] = st
    return est


FUSED = FusionParams()
NO_CONTINUITY = {'C_JUMP': 1e9}  # with MODE_NO_FLAGS: every jump and flag ignored


def steady_rms(sigma: float, res: float, tau: float, period: float) -> float:
    """RMS error (rad) of the offset filter at steady state for a constant offset and white
    fix noise: the Riccati prior P- = (Q + sqrt(Q^2 + 4 Q R))/2 with Q = q_b T, gain
    K = P-/(P- + R); the filtered noise's variance K R_e/(2 - K), R_e = sigma^2 + res^2/12
    (the fix's quantisation) — plus the strokes' own white part k^2 2 (sigma_s^2 +
    res_s^2/12) and the 10 rad/s tone's 1 ms stroke lag (A omega h)^2/2 of both planes'
    realistic figures."""
    R = sigma ** 2
    Q = R * period / tau ** 2 * period
    p_minus = (Q + math.sqrt(Q * Q + 4 * Q * R)) / 2
    gain = p_minus / (p_minus + R)
    r_e = R + res ** 2 / 12
    strokes = K ** 2 * 2 * (1e-6 ** 2 + 2e-6 ** 2 / 12)
    lag = (3e-5 * 10.0 * H) ** 2 / 2
    return math.sqrt(gain * r_e / (2 - gain) + strokes + lag)


# -- the cases ---------------------------------------------------------------------------------

def test_pure_rotation_exact_readings_converge_to_rounding() -> None:
    """Exact strokes (no noise, no delay) make c the rotation exactly; an exact fix taken 1 s
    before it arrives, compared with c of its own instant, is b exactly: the only error is
    the filter's start, |b0| R/(R + n P0) after n fixes (q_b only makes the gains larger),
    plus rounding (1e-16 of the strokes' 2 m over 2r ~ 1e-16 rad). From b0 = theta(0) = 1 mm/m
    and P0 = (10 mm/m)^2, R = (0.05 mm/m)^2: 4e-10 rad after 60 fixes, so <= 1e-9 rad from
    t = 60 s. The held reading misses the rotation of the last 1-2 s: ~A = 3e-5 rad."""
    sc = scenario(s_sigma=0.0, s_res=0.0, s_delay=0, g_sigma=0.0, g_res=0.0)
    rec = run(sc, [(FUSED, MODE_FUSED, {})], 120.0)
    t = np.arange(len(rec)) * H
    after = t >= 60.0
    fused = np.abs(rec[after, 0:2]).max()
    held = np.abs(rec[after, 2:4]).max()
    R, P0 = FUSED.guidance_sigma ** 2, FUSED.initial_sigma ** 2
    n_fix = np.floor((t - 1.0) / 1.0) + 1  # fixes used by t (the first arrives at 1 s)
    start_bound = np.where(n_fix >= 1, 1e-3 * R / (R + np.maximum(n_fix, 1) * P0), np.inf)
    assert np.all(np.abs(rec[t >= 1.0, 0]) <= start_bound[t >= 1.0] + 1e-15)
    assert fused <= 1e-9
    assert held > 1e-9 * 1000  # the naive estimate: 1000x the bound and more
    print(f'pure rotation: fused max {fused:.2e} rad, held fix max {held:.2e} rad')


@pytest.mark.parametrize('sigma_mm_m', [0.05, 0.1])
def test_delayed_noisy_fixes_rms_meets_the_filter_theory(sigma_mm_m: float) -> None:
    """Realistic strokes; fixes 1 Hz, 1 s late, 0.01 mm/m resolution, sigma 0.05 mm/m (the
    plant's realistic preset) and 0.1 mm/m (a typical guidance accuracy); tau = 300 s. The
    error RMS after 900 s (3 tau) must stay within 1.3x :func:`steady_rms` (0.0021 and
    0.0041 mm/m): over 4 seeds x 2 planes x 2700 s (L) the variance estimate of an error
    correlated over tau = 300 s has a relative spread sqrt(2 tau / L) = 0.17, so its RMS
    0.083: 1.3x is 3.6 spreads (8 seeds guidance-only gave 1.03 and 0.97x the theory). The
    held reading carries the fix noise itself (RMS >= sigma); fed without its age, the
    steering swing's rate over the 1 s delay biases the offset."""
    sigma = sigma_mm_m * MM_M
    params = dataclasses.replace(FUSED, guidance_sigma=sigma)
    sc = scenario(g_sigma=sigma)
    sq = {'fused': 0.0, 'held': 0.0, 'no_age': 0.0}
    count = 0
    for seed in range(4):
        rec = run(sc, [(params, MODE_FUSED, {}), (params, MODE_NO_AGE, {})], 3600.0,
                  seed=seed + (10 if sigma_mm_m == 0.05 else 20), dec=10)
        keep = np.arange(len(rec)) * 10 * H >= 900.0
        e = rec[keep]
        sq['fused'] += float(np.sum(e[:, 0:2] ** 2))
        sq['no_age'] += float(np.sum(e[:, 2:4] ** 2))
        sq['held'] += float(np.sum(e[:, 4:6] ** 2))
        count += 2 * int(keep.sum())
    rms = {k: math.sqrt(v / count) for k, v in sq.items()}
    theory = steady_rms(sigma, 0.01 * MM_M, params.tau, params.fix_period)
    print(f'sigma {sigma_mm_m} mm/m: RMS fused {rms["fused"] / MM_M:.5f} mm/m (theory '
          f'{theory / MM_M:.5f}), no fix age {rms["no_age"] / MM_M:.5f}, held '
          f'{rms["held"] / MM_M:.4f} mm/m')
    assert rms['fused'] <= 1.3 * theory
    assert rms['held'] > 1.3 * theory
    assert rms['held'] >= sigma


def _moves(rec: np.ndarray, col: int, at: float, window: float) -> tuple[float, float]:
    """(|mean error over 1 s after ``window`` - over the 1 s before ``at``|, max |error -
    mean before| over [at, at + window]) of column ``col``, rad."""
    t = np.arange(len(rec)) * H
    before = rec[(t >= at - 1.0) & (t < at), col].mean()
    after = rec[(t >= at + window) & (t < at + window + 1.0), col].mean()
    spike = np.abs(rec[(t >= at) & (t <= at + window), col] - before).max()
    return abs(after - before), spike


def test_ring_change_does_not_move_the_estimate() -> None:
    """The simulator's ring change: in one step every stroke goes back by 1.5 m onto a new
    ring with an unknown taper (0.3 mm/m pitch, 0.2 mm/m yaw), the flags stay set. Each
    stroke's jump is a discontinuity: the plane is held for that step and re-referenced on
    the new ring at the next, so the estimate moves by one step of rotation (< 1e-9 rad)
    plus the re-reference's stroke noise (k sqrt(2) 1.2 um ~ 3e-7 rad), far inside the
    0.01 mm/m move and 0.02 mm/m spike allowed; the offset filter's own fluctuation over the
    10 s after 200 fixes adds sigma sqrt(1/200 - 1/210) = 0.0008 mm/m. Without continuity the
    taper enters whole."""
    taper = (0.3 * MM_M, 0.2 * MM_M)
    sc = scenario(ring=200_000, taper=taper)
    rec = run(sc, [(FUSED, MODE_FUSED, {}), (FUSED, MODE_NO_FLAGS, NO_CONTINUITY)], 260.0)
    for plane in (0, 1):
        move, spike = _moves(rec, plane, 200.0, 10.0)
        naive, _ = _moves(rec, 2 + plane, 200.0, 10.0)
        print(f'ring change plane {plane}: fused moves {move / MM_M:.5f} mm/m, spike '
              f'{spike / MM_M:.5f}; no continuity {naive / MM_M:.3f} mm/m')
        assert move <= 0.01 * MM_M
        assert spike <= 0.02 * MM_M
        assert naive > 0.01 * MM_M
        assert naive == pytest.approx(taper[plane], rel=0.1)


def test_ring_build_with_pad_settling_is_referenced_once_pressurised() -> None:
    """A machine's ring build: the jacks leave the ring (flags down, strokes retracted) and
    the machine stands 60 s; on the new ring the top pad settles by 1 mm (time constant
    0.3 s), the flags rise when the jacks are pressurised (2 s after the touch, the pad
    within exp(-6.7) of its end) and the machine moves on at once. Both planes are held
    through the build (nothing moves) and through the 0.5 s debounce (blind: the error grows
    by the motion since the pressurisation, to within the one fix's update that may fall in
    the window, K 3 sigma = 3 sigma/263 = 0.0006 mm/m: <= 0.001 mm/m); then they are
    referenced on the strokes of the pressurisation
    instant: the motion since is recovered and the move is the settling left, 1 mm
    exp(-6.7)/(2r) = 2e-7 rad, plus stroke noise (<= 0.01 mm/m; no spike > 0.02 mm/m after
    the debounce). Referenced at the first touch, the settling enters whole: 1 mm/(2 r) =
    0.18 mm/m."""
    sc = scenario(ring=200_000, taper=(0.3 * MM_M, 0.2 * MM_M), build=60_000, press=2000,
                  settle=1e-3)
    touch = dataclasses.replace(FUSED, debounce=0.0)
    rec = run(sc, [(FUSED, MODE_FUSED, {}), (touch, MODE_TOUCH, {})], 300.0)
    n = np.arange(len(rec))
    n_p = 262_000  # pressurised: the ring change at 200 s, 60 s of build, 2 s to pressurise
    n_used = n_p + round(FUSED.debounce / H)  # the flags have held for the debounce
    blind = (n >= n_p) & (n < n_used)
    for plane in (0, 1):
        move, _ = _moves(rec, plane, 200.0, 70.0)
        before = rec[(n >= 199_000) & (n < 200_000), plane].mean()
        motion = rec[blind, 6 + plane] - rec[n_p, 6 + plane]
        held = np.abs(rec[blind, plane] + motion - rec[n_p, plane]).max()
        spike = np.abs(rec[(n >= n_used) & (n <= 270_000), plane] - before).max()
        print(f'ring build plane {plane}: fused moves {move / MM_M:.5f} mm/m, spike after '
              f'the debounce {spike / MM_M:.5f}, blind window: motion up to '
              f'{np.abs(motion).max() / MM_M:.4f} mm/m, error - motion {held / MM_M:.5f}; '
              f'referenced at touch {_moves(rec, 2 + plane, 200.0, 70.0)[0] / MM_M:.4f} mm/m')
        assert move <= 0.01 * MM_M
        assert spike <= 0.02 * MM_M
        assert held <= 0.001 * MM_M
    naive, _ = _moves(rec, 2, 200.0, 70.0)
    assert naive == pytest.approx(1e-3 * K, rel=0.05)


@pytest.mark.parametrize('jack', [0, 1, 2, 3])
def test_one_jack_off_the_ring_for_60_s(jack: int) -> None:
    """Jack ``jack`` leaves the ring (its flag drops, it retracts 50 mm over 1 s), returns
    60 s later with its pad 0.5 mm off its former seat and is pressurised 2 s later. Its
    plane runs on the 3-jack form meanwhile (exact for the rigid ring, noise sqrt(3)x:
    5e-7 rad) and is re-referenced when it is back, on the strokes of its pressurisation: the
    estimate stays within 0.02 mm/m, 6x the offset filter's own fluctuation over those 70 s
    after 100 fixes, sigma sqrt(1/100 - 1/170) = 0.003 mm/m.
    With the flags ignored the retraction reads as rotation: 50 mm/(2r) = 8.8 mm/m."""
    sc = scenario(jack=jack, joff=(100_000, 160_000), reseat=0.5e-3, press=2000)
    rec = run(sc, [(FUSED, MODE_FUSED, {}), (FUSED, MODE_NO_FLAGS, NO_CONTINUITY)], 200.0)
    plane = 0 if jack in (0, 2) else 1
    move, spike = _moves(rec, plane, 100.0, 70.0)
    _, naive = _moves(rec, 2 + plane, 100.0, 70.0)
    print(f'jack {jack} off 60 s: fused moves {move / MM_M:.5f} mm/m, spike '
          f'{spike / MM_M:.5f}; flags ignored {naive / MM_M:.2f} mm/m')
    assert spike <= 0.02 * MM_M
    assert move <= 0.02 * MM_M
    assert naive > 0.02 * MM_M
    assert naive == pytest.approx(0.05 * K, rel=0.05)
    other = 1 - plane  # the other plane keeps its 2-jack form
    assert _moves(rec, other, 100.0, 70.0)[1] <= 0.02 * MM_M


def test_flagged_guidance_outage_drifts_only_by_the_strokes() -> None:
    """No fix is taken for 10 min (flagged: none arrives fresh) while the steering swing
    moves the attitude by up to 2 mm/m: the offset is frozen and the strokes carry the
    estimate; what moves is their white noise and 1 ms lag (3e-7 rad each: the largest of
    60 000 samples ~5 of them, 0.0015 mm/m; <= 0.01 mm/m over the outage). Fed the held
    reading as fresh, the offset is pulled towards the frozen value: the error grows with
    the swing (1 - exp(-t/tau)) of it, far beyond. The health flag shows the outage."""
    sc = scenario(out=(600_000, 1_200_000))
    rec = run(sc, [(FUSED, MODE_FUSED, {}), (FUSED, MODE_STALE, {})], 1220.0, dec=10)
    t = np.arange(len(rec)) * 10 * H
    at = (t >= 600.0) & (t < 601.0)
    during = (t >= 601.0) & (t < 1201.0)  # the first fix after it arrives at 1201 s
    for plane in (0, 1):
        drift = np.abs(rec[during, plane] - rec[at, plane].mean()).max()
        stale = np.abs(rec[during, 2 + plane] - rec[at, 2 + plane].mean()).max()
        print(f'10-min outage plane {plane}: fused drift {drift / MM_M:.5f} mm/m, stale as '
              f'fresh {stale / MM_M:.3f} mm/m')
        assert drift <= 0.01 * MM_M
        assert stale > 0.01 * MM_M
    run(sc, [(FUSED, MODE_FUSED, {})], 700.0, dec=1000)
    health = fusion_with(FUSED, run.states[0]).health()  # type: ignore[attr-defined]
    assert health['no_fix']
    assert health['fix_age'] == pytest.approx(700.0 - 599.0, abs=2 * H)


def test_inclinometer_learns_its_bias_and_only_adds_information() -> None:
    """An inclinometer at 10 Hz, sigma 0.1 mm/m, mounted 1 mm/m off: against the guidance its
    bias becomes observable and is learnt to within 3 of the filter's own sigma (< 0.01
    mm/m). It adds information on b: the offset's variance (a property of the filter, not of
    one noise draw) ends below the guidance-only filter's. Disabled (fusion.inclinometer = 0)
    the readings change nothing, bit for bit."""
    sc = scenario(i_on=1, i_bias=1.0 * MM_M)
    with_incl = dataclasses.replace(FUSED, inclinometer=1)
    rec = run(sc, [(with_incl, MODE_FUSED, {}), (FUSED, MODE_FUSED, {})], 900.0, dec=10)
    states = run.states  # type: ignore[attr-defined]
    keep = np.arange(len(rec)) * 10 * H >= 600.0
    hl = fusion_with(with_incl, states[0]).health()
    plain = fusion_with(FUSED, states[1]).health()
    print(f'inclinometer: pitch RMS {math.sqrt(np.mean(rec[keep, 0] ** 2)) / MM_M:.5f} mm/m '
          f'with, {math.sqrt(np.mean(rec[keep, 2] ** 2)) / MM_M:.5f} without; offset sigma '
          f'{hl["sigma_pitch"] / MM_M:.5f} / {plain["sigma_pitch"] / MM_M:.5f} mm/m; bias '
          f'{hl["inclinometer_bias"] / MM_M:.4f} +- {hl["inclinometer_bias_sigma"] / MM_M:.4f}')
    assert abs(hl['inclinometer_bias'] - 1.0 * MM_M) <= 3 * hl['inclinometer_bias_sigma']
    assert hl['inclinometer_bias_sigma'] < 0.01 * MM_M
    assert hl['sigma_pitch'] < plain['sigma_pitch']
    assert hl['inclinometer_readings'] == 9000
    # disabled: the same bits as without the readings
    off_a, off_b = AttitudeFusion(FUSED, H, R_Z), AttitudeFusion(FUSED, H, R_Z)
    a, b = record_inputs(sc, 1, 20_000)
    out_a = replay(off_a.cfg, off_a.st, a, b)
    b_none = b.copy()
    b_none[:, 4:] = 0.0
    out_b = replay(off_b.cfg, off_b.st, a, b_none)
    np.testing.assert_array_equal(out_a.view(np.int64), out_b.view(np.int64))
    assert off_a.health()['inclinometer_readings'] == 0


def test_compiled_loop_gives_the_classes_bits() -> None:
    """The class's step (Python calling the kernel) and the kernel inlined into a compiled
    loop, on the same readings with every event (a ring change, a jack off the ring, the
    inclinometer), give the same estimates and the same state, bit for bit."""
    sc = scenario(ring=6000, taper=(0.3 * MM_M, 0.2 * MM_M), jack=1, joff=(9000, 12000),
                  press=500, i_on=1, i_bias=0.5 * MM_M)
    params = dataclasses.replace(FUSED, inclinometer=1)
    a, b = record_inputs(sc, 5, 16_000)
    est = AttitudeFusion(params, H, R_Z)
    got = [est.step(a[n, :4], a[n, 4:], b[n, 0], b[n, 1], b[n, 2] * H, bool(b[n, 3]),
                    b[n, 4], bool(b[n, 5])) for n in range(len(a))]
    ref = AttitudeFusion(params, H, R_Z)
    out = replay(ref.cfg, ref.st, a, b)
    np.testing.assert_array_equal(np.array(got).view(np.int64), out.view(np.int64))
    np.testing.assert_array_equal(est.st.view(np.int64), ref.st.view(np.int64))
    assert est.health()['rereferences'] >= 4


# -- the contract's edges ----------------------------------------------------------------------

def _still(fusion: AttitudeFusion, n: int, **kw: Any) -> tuple[float, float]:
    s = np.array([1.0, 1.0, 1.0, 1.0])
    out = (0.0, 0.0)
    for _ in range(n):
        out = fusion.step(s, **kw)
    return out


def test_a_fix_is_used_once_and_only_while_its_odometry_is_kept() -> None:
    f = AttitudeFusion(FUSED, H, R_Z)
    _still(f, 10)
    f.step([1.0] * 4, fix_pitch=1e-3, fix_yaw=-1e-3, fix_age=5 * H, fix_fresh=True)
    assert f.health()['fixes'] == 1
    # the same fix again (taken at the same step) and a fix older than the buffer
    f.step([1.0] * 4, fix_pitch=1e-3, fix_yaw=-1e-3, fix_age=6 * H, fix_fresh=True)
    f.step([1.0] * 4, fix_pitch=1e-3, fix_yaw=-1e-3, fix_age=FUSED.buffer + H,
           fix_fresh=True)
    f.step([1.0] * 4, fix_pitch=math.nan, fix_yaw=0.0, fix_age=0.0, fix_fresh=True)
    hl = f.health()
    assert (hl['fixes'], hl['fixes_rejected']) == (1, 3)
    # not flagged fresh: ignored whatever its value
    before = f.st.copy()
    f.step([1.0] * 4, fix_pitch=5e-3, fix_yaw=5e-3, fix_age=0.0, fix_fresh=False)
    assert f.st[fk.S_B] == before[fk.S_B]
    # a first fix taken before the start (the machine stood still): used against the first
    # sample; a later one that old is refused (test_a_fix_taken_before_the_start_...)
    g = AttitudeFusion(FUSED, H, R_Z)
    _still(g, 3)
    g.step([1.0] * 4, fix_pitch=1e-3, fix_yaw=0.0, fix_age=10 * H, fix_fresh=True)
    assert g.health()['fixes'] == 1
    g.step([1.0] * 4, fix_pitch=1e-3, fix_yaw=0.0, fix_age=20 * H, fix_fresh=True)
    assert g.health()['fixes'] == 1


def test_first_fix_sets_the_offset_and_the_health_reports_it() -> None:
    f = AttitudeFusion(FUSED, H, R_Z)
    assert not f.health()['initialized']
    _still(f, 1000)
    p, y = f.step([1.0] * 4, fix_pitch=2e-3, fix_yaw=-1e-3, fix_age=0.5, fix_fresh=True)
    R, P0 = FUSED.guidance_sigma ** 2, FUSED.initial_sigma ** 2
    P = P0 + R / FUSED.tau ** 2 * FUSED.fix_period * 1.0  # grown over the 1 s since start
    assert p == pytest.approx(2e-3 * P / (P + R), rel=1e-12)
    assert y == pytest.approx(-1e-3 * P / (P + R), rel=1e-12)
    hl = f.health()
    assert hl['initialized']
    assert not hl['no_fix']
    assert hl['fix_latency'] == pytest.approx(0.5)
    assert hl['fix_age'] == pytest.approx(0.5)
    assert hl['innovation_pitch'] == pytest.approx(2e-3)
    assert hl['jacks'] == ('top', 'right', 'bottom', 'left')
    assert hl['sigma_pitch'] == pytest.approx(math.sqrt(P0 * R / (P0 + R)), rel=1e-6)


def test_reset_hands_over_at_a_measured_attitude_and_tracks_the_strokes() -> None:
    f = AttitudeFusion(FUSED, H, R_Z)
    s = np.array([1.0, 1.1, 0.9, 1.2])
    f.reset(1e-3, -2e-3, s)
    assert f.estimate == (1e-3, -2e-3)
    assert f.health()['initialized']
    moved = s + np.array([R_Z, 0.0, -R_Z, 0.0]) * 1e-4  # pitch +0.1 mm/m
    p, y = f.step(moved)
    assert p == pytest.approx(1e-3 + 1e-4, abs=1e-15)
    assert y == pytest.approx(-2e-3, abs=1e-15)


def test_bearing_flags_are_debounced_and_a_dropped_one_acts_at_once() -> None:
    f = AttitudeFusion(FUSED, H, R_Z)
    _still(f, 5)
    off = np.array([0.0, 1.0, 1.0, 1.0])
    f.step([1.0] * 4, off)
    assert f.health()['jacks_pitch'] == ('right', 'bottom', 'left')
    steps = round(FUSED.debounce / H)
    for _ in range(steps):
        f.step([1.0] * 4)
    assert f.health()['jacks_pitch'] == ('right', 'bottom', 'left')  # still settling
    f.step([1.0] * 4)
    assert f.health()['jacks_pitch'] == ('top', 'bottom')
    assert f.health()['rereferences'] == 2


def test_a_bad_stroke_drops_its_jack_and_two_jacks_off_hold_the_odometry() -> None:
    """A NaN stroke is a jack off the ring until it has read again for the debounce (the
    estimate, on the 3-jack form, does not see it); with two adjacent jacks off neither plane
    has an odometry (x, theta, psi from two strokes): both are held, and the rotation in
    the meantime is what the estimate misses until the next fixes."""
    f = AttitudeFusion(FUSED, H, R_Z)
    s = np.array([1.0, 1.1, 0.9, 1.2])
    f.reset(0.0, 0.0, s)
    rot = np.array([R_Z, 0.0, -R_Z, 0.0]) * 1e-5  # pitch +0.01 mm/m
    bad = s + rot
    bad[0] = math.nan
    p, _ = f.step(bad)
    assert p == pytest.approx(1e-5, abs=1e-15)  # the 3-jack form: s_r + s_l - 2 s_b
    assert f.health()['jacks_pitch'] == ('right', 'bottom', 'left')
    p, _ = f.step(s + 2 * rot)
    assert p == pytest.approx(2e-5, abs=1e-15)
    off = np.array([0.0, 0.0, 1.0, 1.0])
    p, y = f.step(s + 3 * rot, off)
    hl = f.health()
    assert (hl['jacks_pitch'], hl['jacks_yaw']) == ((), ())
    held = f.step(s + 4 * rot, off)
    assert held == (p, y)


def test_parameters_are_validated_with_the_fusion_prefix() -> None:
    with pytest.raises(InputError, match=r'fusion\.tau'):
        FusionParams(tau=0.0)
    with pytest.raises(InputError, match=r'fusion\.inclinometer_delay'):
        config(FusionParams(inclinometer_delay=2.0, buffer=1.0), H, R_Z)
    with pytest.raises(InputError, match='whole number'):
        config(FusionParams(inclinometer_delay=1.5e-3), H, R_Z)
    with pytest.raises(InputError, match='radius'):
        AttitudeFusion(FUSED, H, 0.0)


def _standing(params: FusionParams | None = None) -> tuple[AttitudeFusion, list[float]]:
    """A fusion on a standing shield: strokes 1 m +- the rotation since the ring was built
    (pitch 2 mm/m, yaw -1 mm/m: s_top - s_bottom = 2 r theta, s_right - s_left = 2 r psi)."""
    fusion = AttitudeFusion(params or FusionParams(), H, R_Z)
    d_th, d_ps = 2e-3 * R_Z, -1e-3 * R_Z
    return fusion, [1.0 + d_th, 1.0 + d_ps, 1.0 - d_th, 1.0 - d_ps]


def test_a_fix_taken_before_the_start_is_used_against_the_first_sample() -> None:
    """A real guidance system's first fix is already old when the estimator starts (here
    0.7 s, at step 0): the shield stood still, so it is compared with the first odometry
    sample and the estimate is right from the first step (a naive estimator rejects it as
    older than its buffer's start: b = 0 for a whole fix period, 20 mm/m off)."""
    fusion, strokes = _standing()
    truth = (20e-3, -3e-3)  # rad: the ring's taper and the build put the shield there
    out = fusion.step(strokes, [1.0] * 4, *truth, 0.7, True, math.nan, False)
    assert fusion.has_fix()
    assert out[0] == pytest.approx(truth[0], abs=0.02 * MM_M)
    assert out[1] == pytest.approx(truth[1], abs=0.02 * MM_M)
    # the next fix, also before the start (no newer instant to compare): not used twice
    fusion.step(strokes, [1.0] * 4, *truth, 0.8, True, math.nan, False)
    assert fusion.health()['fixes'] == 1


def test_before_any_fix_the_attitude_law_is_given_its_set_point() -> None:
    """No fix yet (the guidance not yet read): the offset b is unknown, so the law must not
    act on b = 0 (a 20 mm/m error would ask for ~100 MN m); it sees its set point until the
    first fix, then the estimate."""
    from tbm_thrust_control.attitude_loop import AllocationParams, AttitudeReadings, attitude_step
    from tbm_thrust_control.base import ControllerStatus

    class Recorder:
        name = 'recorder'

        def __init__(self) -> None:
            self.seen: list[tuple[float, float]] = []

        def update(self, t: float, pd: float, yd: float, p: float, y: float
                   ) -> tuple[float, float]:
            self.seen.append((p, y))
            return (0.0, 0.0)

        def status(self) -> ControllerStatus:
            return ControllerStatus()

    fusion, strokes = _standing()
    law = Recorder()
    zones = [type('Z', (), {'pressure': 100e5, 'stroke': s})() for s in strokes]
    sp = (20.5e-3, -3.2e-3)
    for n, fresh in enumerate((False, False, True)):
        attitude_step(law, None, AllocationParams(), 1e-3, n * H, *sp, math.nan, math.nan,
                      zones, fusion, AttitudeReadings(20e-3, -3e-3, 0.0, fresh))
    assert law.seen[:2] == [sp, sp]
    assert law.seen[2] == pytest.approx((20e-3, -3e-3), abs=0.02 * MM_M)
