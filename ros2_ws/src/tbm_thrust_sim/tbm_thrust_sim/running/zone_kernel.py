"""The one-zone closed loop compiled: plant, sensors, guard, estimator, law, valve effort and
the health checks stepped by numba from one block of steps to the next.

:func:`run_block` is the body of :func:`tbm_thrust_sim.running.zone_runner.simulate`'s loop, step
for step
and in the same order (readings at t, set point, command held over [t, t + h), the sample
published at every ``dec``-th step, the plant step, the health check), on the arrays of the
Python objects themselves: the plant state, the SensorBank's delay lines, the controller's
kernel states (tbm_thrust_control.kernels). It returns the published samples as rows of
:data:`COLUMNS` for the recorder, and stops early, after the step, when the health monitor has
something to report (a violated invariant, a step-doubling error beyond tolerance): the Python
monitor then reports that step from the saved state before it, as in the Python loop.

Laws compiled: ``pid`` and ``asmc``, in seed 000's mode and in the machine mode (kernel ids
LAW_*); a controller the loop does not know (a user's law, a swap schedule) runs the Python
loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tbm_thrust_control.kernels import asmc_kernel as ak
from tbm_thrust_control.kernels import cascade_kernel as ck
from tbm_thrust_control.kernels import estimator_kernel as ek
from tbm_thrust_control.kernels import pid_kernel as pk
from tbm_thrust_control.kernels import refresh_cache
from tbm_thrust_control.kernels.layout import Slots
from tbm_thrust_sim.plant import health
from tbm_thrust_sim.plant import machine_kernel as mk
from tbm_thrust_sim.plant.health import _check_bench

LAW_PID, LAW_ASMC, LAW_PID_MACHINE, LAW_ASMC_MACHINE = 0, 1, 2, 3

# columns of a published sample
COLUMNS = Slots('C_', '''
    n
    p
    v
    s
    q1
    q2
    p1
    load
    q1d
    p1d
    rej
    sens_p
    sens_s
    sp_v
    sp_p
    u1
    u2
    sat
    guard_rej
    surf:2     two sliding surfaces
    est:9      up to nine estimates
''')
(C_N, C_P, C_V, C_S, C_Q1, C_Q2, C_P1, C_LOAD, C_Q1D, C_P1D, C_REJ, C_SENS_P, C_SENS_S, C_SP_V,
 C_SP_P, C_U1, C_U2, C_SAT, C_GUARD_REJ, C_SURF, C_EST) = COLUMNS
N_COLUMNS = COLUMNS.size

# guard slots: held set point, whether one is held, held command, rejections
GUARD = Slots('G_', '''
    sp_v
    sp_p
    sp_set
    u1
    u2
    rej
    updated
''')
G_SP_V, G_SP_P, G_SP_SET, G_U1, G_U2, G_REJ, G_UPDATED = GUARD
# effort slots of one zone (effort_add with C = 2 channels)
EFFORT = Slots('F_', '''
    prev:2
    tv:2
    hits:2
    steps
    counted
    settle
''')
F_PREV, F_TV, F_HITS, F_STEPS, F_COUNTED, F_SETTLE = EFFORT
EDGE = 1e-9
# health scalars: err_p, err_rel, err_stroke, largest step-doubling error seen
HEALTH = Slots('H_', '''
    err_p
    err_rel
    err_s
    max
''')
H_ERR_P, H_ERR_REL, H_ERR_S, H_MAX = HEALTH
# plant held-command slots: u1, u2, rejected commands, events
HELD = Slots('P_', '''
    u1
    u2
    rej
    events
''')
P_U1, P_U2, P_REJ, P_EVENTS = HELD


@njit(cache=True)
def pymax(a: float, b: float) -> float:
    """max(a, b) as CPython evaluates it: a unless b > a."""
    return b if b > a else a


@njit(cache=True)
def pymin(a: float, b: float) -> float:
    """min(a, b) as CPython evaluates it: a unless b < a."""
    return b if b < a else a


@njit(cache=True)
def npmax(a: float, b: float) -> float:
    """np.maximum(a, b) of two floats: a if a > b or a is NaN, else b (so -0.0 vs 0.0 and
    NaN come out as numpy's)."""
    return a if (a > b or a != a) else b


@njit(cache=True)
def npclip(x: float, lo: float, hi: float) -> float:
    """np.clip(x, lo, hi) of a float (x kept at a bound it equals; NaN stays NaN)."""
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def _read(n: int, truth: np.ndarray, h: float, ideal: bool, period: np.ndarray,
          delay: np.ndarray, sigma: np.ndarray, res: np.ndarray, noise: np.ndarray,
          history: np.ndarray, held: np.ndarray, out: np.ndarray,
          out_rate: np.ndarray) -> None:
    """SensorBank.read of step n into out/out_rate (the noise row of step n given)."""
    nch = truth.shape[0]
    if ideal:
        for c in range(nch):
            prev = out[c] if n > 0 else truth[c]
            out_rate[c] = (truth[c] - prev) / h
            out[c] = truth[c]
        return
    depth = history.shape[0]
    for c in range(nch):
        sample = truth[c] + sigma[c] * noise[c]
        if res[c] > 0.0:
            sample = res[c] * np.rint(sample / res[c])
        if n == 0:
            for k in range(depth):
                history[k, c] = sample
            held[c] = sample
        if n % period[c] == 0:
            held[c] = sample
        history[n % depth, c] = held[c]
        o = history[(n - min(delay[c], n)) % depth, c]
        lagged = history[(n - min(delay[c] + period[c], n)) % depth, c]
        out_rate[c] = (o - lagged) / (period[c] * h)
        out[c] = o


@njit(cache=True)
def zone_law(law: int, lcfg: np.ndarray, lst: np.ndarray, ccfg: np.ndarray, cst: np.ndarray,
             sp_v: float, sp_p: float, e: np.ndarray, cmd: np.ndarray) -> None:
    """The law's command (PFCV, PPRV) into cmd from the estimate e (estimator_kernel E_*):
    PidController.update / AsmcController.update in either mode (machine mode: the flow
    feed and the chamber-pressure loop, kernels.cascade_kernel, on ccfg/cst)."""
    if law == LAW_PID:
        # lcfg: speed loop cfg, pressure loop cfg, pressure_feedback; lst: the two states
        cmd[0] = pk.pid_loop(lcfg[0:6], lst[0:5], sp_v, e[ek.E_V])
        y = e[ek.E_P] if lcfg[12] != 0.0 else e[ek.E_P1]
        cmd[1] = pk.pid_loop(lcfg[6:12], lst[5:10], sp_p, y)
    elif law == LAW_ASMC:
        cmd[0], cmd[1] = ak.asmc_step(lcfg, lst, sp_v, sp_p, e[ek.E_P], e[ek.E_V], e[ek.E_S],
                                      e[ek.E_Q1], e[ek.E_Q2], e[ek.E_P1], e[ek.E_Q1D],
                                      e[ek.E_P1D])
    elif law == LAW_PID_MACHINE:
        cmd[0] = ck.flow_feed(ccfg, sp_v, e[ek.E_P])
        target = ck.chamber_target(ccfg, cst, sp_p, e[ek.E_P], e[ek.E_S])
        ck.chamber_commit(ccfg, cst, sp_p, e[ek.E_P], target)
        cmd[1] = ek.clip01(target / ccfg[ck.K_SP])
    elif law == LAW_ASMC_MACHINE:
        target = ck.chamber_target(ccfg, cst, sp_p, e[ek.E_P], e[ek.E_S])
        u2, sat2 = ak.asmc_pressure(lcfg, lst, target / ak.MPA, e[ek.E_P1] / ak.MPA,
                                    e[ek.E_P1D] / ak.MPA)
        ck.chamber_commit(ccfg, cst, sp_p, e[ek.E_P], target)
        lst[ak.S_SATURATED] = 1.0 if sat2 else 0.0
        cmd[0] = ck.flow_feed(ccfg, sp_v, e[ek.E_P])
        cmd[1] = u2


@njit(cache=True)
def zone_status(law: int, lcfg: np.ndarray, lst: np.ndarray, cst: np.ndarray,
                row: np.ndarray, o: int) -> None:
    """The law's ControllerState fields (saturated, sliding surfaces, estimates) into
    row[o + C_SAT], row[o + C_SURF ...], row[o + C_EST ...] (the classes' status())."""
    if law == LAW_PID:
        row[o + C_EST] = lst[pk.INTEGRAL]
        row[o + C_EST + 1] = lst[5 + pk.INTEGRAL]
        row[o + C_SAT] = 1.0 if (lst[pk.SATURATED] != 0.0
                                 or lst[5 + pk.SATURATED] != 0.0) else 0.0
    elif law in (LAW_ASMC, LAW_ASMC_MACHINE):
        ak.asmc_status(lcfg, lst, row[o + C_SURF:o + C_SURF + ak.STATUS_SURFACES
                                      + ak.STATUS_ESTIMATES])
        row[o + C_SAT] = lst[ak.S_SATURATED]
    elif law == LAW_PID_MACHINE:
        v = cst[ck.INTEGRAL] if cst[ck.INTEGRAL_SET] != 0.0 else 0.0
        row[o + C_EST] = 0.0
        row[o + C_EST + 1] = 0.0 if v == 0.0 else v  # ``integral or 0.0``
        row[o + C_SAT] = cst[ck.SATURATED]


@njit(cache=True)
def effort_add(eff: np.ndarray, us: np.ndarray) -> None:
    """EffortMeter.add of one step's commands us (C channels: zone 0's PFCV, PPRV, zone 1's
    ...); eff holds prev (C), TV (C), hits at a limit (C), steps, counted, settle steps."""
    c = us.shape[0]
    first = eff[3 * c] == 0.0
    counting = eff[3 * c] >= eff[3 * c + 2]
    for j in range(c):
        u = us[j]
        if not first:
            eff[c + j] += abs(u - eff[j])
        if counting and (u <= EDGE or u >= 1.0 - EDGE):
            eff[2 * c + j] += 1.0
        eff[j] = u
    if counting:
        eff[3 * c + 1] += 1.0
    eff[3 * c] += 1.0


@njit(cache=True)
def _plant_step(x: np.ndarray, contact: np.ndarray, held: np.ndarray, u1: float, u2: float,
                t: float, hs: float, n_sub: int, zp: np.ndarray, maps: np.ndarray,
                gr: np.ndarray, geo: np.ndarray, body: np.ndarray,
                m_ideal: np.ndarray) -> None:
    """ZoneModel.step of one run: commands clipped, a non-finite pair rejected (held)."""
    if math.isfinite(u1) and math.isfinite(u2):
        u1 = pymin(pymax(u1, 0.0), 1.0)
        u2 = pymin(pymax(u2, 0.0), 1.0)
    else:
        u1, u2 = held[P_U1], held[P_U2]
        held[P_REJ] += 1.0
    ev = mk.advance_zone(x, contact, u1, u2, t, hs, n_sub, zp, maps, gr, geo, body, m_ideal)
    held[P_U1], held[P_U2] = u1, u2
    held[P_EVENTS] = float(int(held[P_EVENTS]) | ev)


@njit(cache=True)
def run_block(n0: int, n1: int, dec: int, h: float,
              x: np.ndarray, contact: np.ndarray, held: np.ndarray, hs: float, n_sub: int,
              zp: np.ndarray, maps: np.ndarray, maps_half: np.ndarray, geo: np.ndarray,
              body: np.ndarray, m_ideal: np.ndarray,
              seg_t: np.ndarray, seg_sp: np.ndarray, seg_gr: np.ndarray,
              ideal: bool, period: np.ndarray, delay: np.ndarray, sigma: np.ndarray,
              res: np.ndarray, noise: np.ndarray, history: np.ndarray, sheld: np.ndarray,
              sout: np.ndarray, srate: np.ndarray,
              guard: np.ndarray, ecfg: np.ndarray, est: np.ndarray, eout: np.ndarray,
              law: int, lcfg: np.ndarray, lst: np.ndarray, ccfg: np.ndarray,
              cst: np.ndarray,
              eff: np.ndarray, lim: np.ndarray, hp: np.ndarray,
              rows: np.ndarray, before: np.ndarray) -> tuple[int, int, bool]:
    """Steps n0 .. n1 - 1 (module docstring). Returns (the step after the last one done,
    the number of rows written, whether the health monitor must report the last step: its
    state before the step is then in ``before``: x, contact, the held commands))."""
    n_rows = 0
    truth = np.empty(2)
    e = eout
    cmd = np.empty(2)
    us = np.empty(2)
    fine = np.empty(7)
    cfine = np.empty(1)
    half = np.empty(4)
    nseg = seg_t.shape[0]
    for n in range(n0, n1):
        t = n * h
        seg = 0  # Scenario.segment_at: the last segment starting <= t (1 ns tolerance)
        while seg + 1 < nseg and t >= seg_t[seg + 1] - 1e-9:
            seg += 1
        gr = seg_gr[seg:seg + 1]
        sp_v, sp_p = seg_sp[seg, 0], seg_sp[seg, 1]
        # the plant's outputs at t (ZoneModel.outputs)
        q1, q1d, P1, P1d, P, v, s = x[0], x[1], x[2], x[3], x[4], x[5], x[6]
        P1f = pymax(P1, 0.0)
        truth[0] = P
        truth[1] = pymin(pymax(s, 0.0), zp[0, 6])
        # the sensors (SensorBank.read), the noise block row of step n
        _read(n, truth, h, ideal, period, delay, sigma, res, noise[n % noise.shape[0]],
              history, sheld, sout, srate)
        # the guard (GuardedController.update) and the controller
        if math.isfinite(sp_v) and math.isfinite(sp_p):
            guard[G_SP_V], guard[G_SP_P], guard[G_SP_SET] = sp_v, sp_p, 1.0
        else:
            guard[G_REJ] += 1.0
        if guard[G_SP_SET] == 0.0 or not (math.isfinite(sout[0]) and math.isfinite(sout[1])):
            if guard[G_SP_SET] != 0.0:
                guard[G_REJ] += 1.0
            ek.hold(ecfg, est, guard[G_U1], guard[G_U2])
        else:
            ek.estimate(ecfg, est, sout[0], sout[1], e)
            zone_law(law, lcfg, lst, ccfg, cst, guard[G_SP_V], guard[G_SP_P], e, cmd)
            ek.commit(ecfg, est, cmd[0], cmd[1])
            guard[G_U1], guard[G_U2], guard[G_UPDATED] = cmd[0], cmd[1], 1.0
        u1, u2 = guard[G_U1], guard[G_U2]
        us[0], us[1] = u1, u2
        effort_add(eff, us)
        tick = n % dec == 0
        if tick:
            r = rows[n_rows]
            n_rows += 1
            r[:] = 0.0
            r[C_N] = n
            r[C_P], r[C_V], r[C_S] = P, v, truth[1]
            r[C_Q1] = pymax(q1, 0.0)
            r[C_Q2] = zp[0, 5] * pymax(P - P1f, 0.0)
            r[C_P1] = P1f
            r[C_LOAD] = (zp[0, 4] + gr[0, 0] * v + gr[0, 1]
                         + gr[0, 2] * np.sin(2 * np.pi * gr[0, 3] * t + gr[0, 4]))
            r[C_Q1D], r[C_P1D], r[C_REJ] = q1d, P1d, held[P_REJ]
            r[C_SENS_P], r[C_SENS_S] = sout[0], sout[1]
            r[C_SP_V], r[C_SP_P] = sp_v, sp_p
            r[C_U1], r[C_U2] = u1, u2
            zone_status(law, lcfg, lst, cst, r, 0)
            r[C_GUARD_REJ] = guard[G_REJ]
        # the plant step, the health check (HealthMonitor.after_step)
        before[:7] = x
        before[7] = contact[0]
        before[8:12] = held[:4]
        half[:] = held[:4]
        _plant_step(x, contact, held, u1, u2, t, hs, n_sub, zp, maps, gr, geo, body, m_ideal)
        report = _check_bench(x.reshape(1, 7), contact, lim) != 0
        if tick and not report:  # step doubling: the step as two half steps
            fine[:] = before[:7]
            cfine[0] = before[7]
            _plant_step(fine, cfine, half, u1, u2, t, hs / 2, n_sub, zp, maps_half, gr, geo,
                        body, m_ideal)
            _plant_step(fine, cfine, half, u1, u2, t + h / 2, hs / 2, n_sub, zp, maps_half,
                        gr, geo, body, m_ideal)
            err_p = abs(x[4] - fine[4])
            err_s = abs(x[6] - fine[6])
            if err_p == err_p:
                hp[H_MAX] = pymax(hp[H_MAX], err_p)
            tol_p = hp[H_ERR_P] + hp[H_ERR_REL] * abs(x[4])
            report = not (err_p <= tol_p and err_s <= hp[H_ERR_S])
        if report:
            return n + 1, n_rows, True
    return n1, n_rows, False


refresh_cache(globals(), [ak, ck, ek, pk, mk, health])
