"""The whole machine's closed loop compiled: the shield with its four zones, the sensors and
guidance, the attitude controller, the allocation, the four zone controllers, the valve effort
and the health checks, stepped by numba from one block of steps to the next.

:func:`run_block` is the body of :func:`tbm_thrust_sim.running.shield_runner.simulate_shield`'s
loop,
step for step and in its order (readings at t -> attitude controller -> allocation (zones
mode) or the scenario's set points (ideal-moment) -> zone controllers -> the plant step ->
the health check), on the arrays of the Python objects (shield_compiled packs and unpacks
them). Published samples come back as rows (:data:`ROW` columns: four zone blocks in
zone_kernel's column layout, then the attitude block A_*). It stops after a step that the
health monitor must report or that raised a plant event (the event log records it in
Python), as the Python loop does at that step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tbm_thrust_control.kernels import allocation_kernel as alk
from tbm_thrust_control.kernels import attitude_kernel as atk
from tbm_thrust_control.kernels import estimator_kernel as ek
from tbm_thrust_control.kernels import fusion_kernel as fk
from tbm_thrust_control.kernels import refresh_cache
from tbm_thrust_control.kernels.layout import Slots
from tbm_thrust_sim.plant import health
from tbm_thrust_sim.plant import machine_kernel as mk
from tbm_thrust_sim.plant.health import _check
from tbm_thrust_sim.running import zone_kernel as zl

N = 4
ZONE_COLS = zl.N_COLUMNS
# the attitude block of a row (after the four zones' blocks)
A0 = N * ZONE_COLS
ATTITUDE = Slots('A_', '''
    n
    pitch
    yaw
    pitch_rate
    yaw_rate
    m_pitch
    m_yaw
    m_pitch_rate
    m_yaw_rate
    sp_pitch
    sp_yaw
    surf
    surf2
    est
    est2
    moment
    moment2
    sat
    m_age           s, the guidance reading's age
    incl            rad, the inclinometer's pitch (where fitted)
    incl_rate       rad/s, its trend
    incl_age        s, its age
    e_pitch         rad, the attitude the law was given (the fused estimate)
    e_yaw
    e_pitch_rate    rad/s, the attitude observer's rates
    e_yaw_rate
    pose:3          m, a drive's /tbm/shield/pose: the centre (DriveLoop.setpoint)
    quat:4          its orientation (x, y, z, w; guidance.quaternion)
''', A0)
(A_N, A_PITCH, A_YAW, A_PITCH_RATE, A_YAW_RATE, A_M_PITCH, A_M_YAW, A_M_PITCH_RATE, A_M_YAW_RATE,
 A_SP_PITCH, A_SP_YAW, A_SURF, A_SURF2, A_EST, A_EST2, A_MOMENT, A_MOMENT2, A_SAT, A_M_AGE,
 A_INCL, A_INCL_RATE, A_INCL_AGE, A_E_PITCH, A_E_YAW, A_E_PITCH_RATE, A_E_YAW_RATE, A_POSE,
 A_QUAT) = ATTITUDE
ROW = ATTITUDE.stop

# scenario slots: advance speed and pressure set points, pitch (start, end), yaw (start,
# end), ramp time, zones mode (1) or ideal-moment (0)
SCENARIO = Slots('SC_', '''
    speed
    pressure
    pitch0
    pitch1
    yaw0
    yaw1
    ramp
    zones
''')
SC_SPEED, SC_PRESSURE, SC_PITCH0, SC_PITCH1, SC_YAW0, SC_YAW1, SC_RAMP, SC_ZONES = SCENARIO
# counters: allocation saturated steps; what the last step left for a drive's steering
COUNTERS = Slots('K_', '''
    saturations     allocation saturated steps
    last_saturated  1.0: the allocation saturated in the last step done
    last_pitch      rad, the attitude the controller read in it (the fused estimate)
    last_yaw        rad
''')
K_SATURATIONS, K_LAST_SATURATED, K_LAST_PITCH, K_LAST_YAW = COUNTERS
COUNTERS_SIZE = COUNTERS.size
# a drive's pose (scenarios.drive.DriveLoop, guidance.ShieldPose.advance), integrated at the
# start of every step as the drive loop's set-point hook does in the Python loop
POSE = Slots('P_', '''
    on        1.0: integrate the pose (a drive)
    centre:3  m, the shield's centre in the tunnel frame
    yaw_ref   rad, the heading reference (ShieldPose.yaw_ref)
    have      1.0: the previous step's (advance, pitch, yaw) below are set
    adv       m, the advance at the previous step
    pitch     rad
    yaw       rad
''')
P_ON, P_CENTRE, P_YAW_REF, P_HAVE, P_ADV, P_PITCH, P_YAW = POSE
POSE_SIZE = POSE.size
# plant held values: per zone u1, u2, rejected; events; the last step's events
HELD = Slots('H_', '''
    u1:4    per zone
    u2:4    per zone
    rej:4   rejected commands, per zone
    events
    last
''')
H_U1, H_U2, H_REJ, H_EVENTS, H_LAST = HELD
HELD_SIZE = HELD.size
# the attitude side's fusion settings the loop applies around fusion_kernel.fusion_step
FUSE = Slots('FU_', '''
    on           1.0: the attitude law reads the fused estimate (else the guidance as it is)
    bearing_p    Pa, a jack bears above this chamber pressure (fusion.bearing_pressure)
    stroke_lim   m, and short of this stroke (fusion.stroke_max - fusion.stroke_margin)
    incl_bias    rad, the inclinometer's zero offset (sensors.inclinometer_bias)
    incl_lever   m, its lever arm ahead of the pivot (sensors.inclinometer_lever)
    prev_rate    rad/s, the pitch rate of the step before (its tangential acceleration)
''')
FU_ON, FU_BEARING_P, FU_STROKE_LIM, FU_INCL_BIAS, FU_INCL_LEVER, FU_PREV_RATE = FUSE
FUSE_SIZE = FUSE.size
G = 9.80665


@njit(cache=True)
def _setpoint(sc: np.ndarray, t: float) -> tuple[float, float]:
    """ShieldScenario.attitude_setpoint: linear ramps, then held (rad)."""
    f = zl.pymin(zl.pymax(t / sc[SC_RAMP], 0.0), 1.0)
    return (sc[SC_PITCH0] + f * (sc[SC_PITCH1] - sc[SC_PITCH0]),
            sc[SC_YAW0] + f * (sc[SC_YAW1] - sc[SC_YAW0]))


@njit(cache=True)
def _kinematics(S: np.ndarray, contact: np.ndarray, geo: np.ndarray, e: np.ndarray,
                v: np.ndarray) -> None:
    """MachineModel.extension and jack_speeds: e_i = s0_i + x + z_i theta - y_i psi,
    v_i = contact_i (x' + z_i theta' - y_i psi')."""
    for i in range(geo.shape[0]):
        e[i] = geo[i, 2] + S[0] + geo[i, 1] * S[2] - geo[i, 0] * S[4]
        v[i] = contact[i] * (S[1] + geo[i, 1] * S[3] - geo[i, 0] * S[5])


@njit(cache=True)
def _machine_step(Z: np.ndarray, S: np.ndarray, contact: np.ndarray, held: np.ndarray,
                  u1: np.ndarray, u2: np.ndarray, t: float, hs: float, n_sub: int,
                  zp: np.ndarray, maps: np.ndarray, gr: np.ndarray, geo: np.ndarray,
                  body: np.ndarray, m_ideal: np.ndarray, ua: np.ndarray,
                  ub: np.ndarray) -> int:
    """MachineModel.step: per zone the commands clipped, a non-finite pair rejected (the
    held ones kept, counted); the kernel's step. Returns the events."""
    for i in range(N):
        if math.isfinite(u1[i]) and math.isfinite(u2[i]):
            held[H_U1 + i] = zl.pymin(zl.pymax(u1[i], 0.0), 1.0)
            held[H_U2 + i] = zl.pymin(zl.pymax(u2[i], 0.0), 1.0)
        else:
            held[H_REJ + i] += 1.0
        ua[i], ub[i] = held[H_U1 + i], held[H_U2 + i]
    ev = mk.advance(Z, S, contact, ua, ub, t, hs, n_sub, zp, maps, gr, geo, body, m_ideal)
    held[H_EVENTS] = float(int(held[H_EVENTS]) | ev)
    held[H_LAST] = float(ev)
    return ev


@njit(cache=True)
def pose_advance(pose: np.ndarray, S: np.ndarray) -> None:
    """DriveLoop.setpoint's pose step: the centre moved by the advance since the previous
    step along the axis at the mean (pitch, yaw) (guidance.ShieldPose.advance, axis)."""
    adv, pitch, yaw = S[0], S[2], S[4]
    if pose[P_HAVE] != 0.0:
        dx = adv - pose[P_ADV]
        pm = 0.5 * (pitch + pose[P_PITCH])
        heading = pose[P_YAW_REF] + 0.5 * (yaw + pose[P_YAW])
        ct = math.cos(pm)
        pose[P_CENTRE] += dx * (ct * math.cos(heading))
        pose[P_CENTRE + 1] += dx * (ct * math.sin(heading))
        pose[P_CENTRE + 2] += dx * -math.sin(pm)
    pose[P_ADV], pose[P_PITCH], pose[P_YAW], pose[P_HAVE] = adv, pitch, yaw, 1.0


@njit(cache=True)
def pose_row(pose: np.ndarray, S: np.ndarray, r: np.ndarray) -> None:
    """guidance.pose of the centre at (pitch, yaw_ref + yaw) into the row's A_POSE, A_QUAT
    (guidance.quaternion: Rz(heading) Ry(pitch))."""
    for k in range(3):
        r[A_POSE + k] = pose[P_CENTRE + k]
    heading = pose[P_YAW_REF] + S[4]
    cy, sy = math.cos(heading / 2), math.sin(heading / 2)
    cp, sp = math.cos(S[2] / 2), math.sin(S[2] / 2)
    r[A_QUAT], r[A_QUAT + 1], r[A_QUAT + 2], r[A_QUAT + 3] = -sy * sp, cy * sp, sy * cp, cy * cp


@njit(cache=True)
def attitude_status(acfg: np.ndarray, ast: np.ndarray, row: np.ndarray) -> None:
    """The attitude law's status (AttitudeSmc: sliding surfaces and gains K(t);
    AttitudePid: the integrators) into the row's A_SURF, A_EST columns."""
    if acfg[atk.CFG_LAW] == atk.LAW_SMC:
        row[A_SURF], row[A_SURF2] = ast[atk.ST_S], ast[atk.ST_S + 1]
        row[A_EST], row[A_EST2] = ast[atk.ST_K], ast[atk.ST_K + 1]
    else:
        row[A_EST], row[A_EST2] = ast[atk.ST_INTEGRAL], ast[atk.ST_INTEGRAL + 1]


@njit(cache=True)
def run_block(n0: int, n1: int, dec: int, h: float, sc: np.ndarray,
              Z: np.ndarray, S: np.ndarray, contact: np.ndarray, held: np.ndarray,
              hs: float, n_sub: int, zp: np.ndarray, maps: np.ndarray, maps_half: np.ndarray,
              geo: np.ndarray, body: np.ndarray, m_ideal: np.ndarray,
              seg_t: np.ndarray, seg_gr: np.ndarray,
              ideal: bool, period: np.ndarray, delay: np.ndarray, sigma: np.ndarray,
              res: np.ndarray, noise: np.ndarray, history: np.ndarray, sheld: np.ndarray,
              sout: np.ndarray, srate: np.ndarray,
              mcfg: np.ndarray, mst: np.ndarray, acfg: np.ndarray, ast: np.ndarray,
              est_cfg: np.ndarray, est_st: np.ndarray,
              alloc_cfg: np.ndarray, aout: np.ndarray,
              guard: np.ndarray, ecfg: np.ndarray, est: np.ndarray, eout: np.ndarray,
              law: int, lcfg: np.ndarray, lst: np.ndarray, ccfg: np.ndarray,
              cst: np.ndarray, eff: np.ndarray, lim: np.ndarray, hp: np.ndarray,
              counters: np.ndarray, rows: np.ndarray,
              before: np.ndarray, fu: np.ndarray, fcfg: np.ndarray,
              fst: np.ndarray, t0: float, pose: np.ndarray,
              pose_first: bool) -> tuple[int, int, int]:
    """Steps n0 .. n1 - 1 (module docstring); per zone i the arrays' row i (guard, ecfg,
    est, eout, lcfg, lst, ccfg, cst; eff has 2 N channels). Returns (the step after the
    last one done, rows written, why it stopped: 0 the end of the block, 1 the health
    monitor must report the last step, 2 it raised plant events (3 both)); ``before``
    holds the state before that step: Z (N*5), S (6), contact (N), held. ``fu`` (FUSE
    layout), ``fcfg``, ``fst``: the fused attitude estimator's settings and arrays. ``t0``
    (s): the time of step 0 (a drive's ring); ``pose`` (POSE layout): a drive's pose,
    integrated at the start of each step (not of step n0 unless ``pose_first``: the drive
    loop did it there, in Python)."""
    n_rows = 0
    e_ext = np.empty(N)
    v_jack = np.empty(N)
    nch = period.shape[0]
    truth = np.empty(nch)
    incl = nch > 2 * N + 2  # the inclinometer's channel after the guidance's two
    strokes = np.empty(N)
    bearing = np.empty(N)
    kg, ki = 2 * N, 2 * N + 2
    sp = np.empty((N, 2))
    cmd = np.empty(2)
    u1 = np.empty(N)
    us = np.empty(2 * N)
    u2 = np.empty(N)
    ua = np.empty(N)
    ub = np.empty(N)
    pr = np.empty(N)
    sk = np.empty(N)
    fZ = np.empty((N, 5))
    fS = np.empty(6)
    fc = np.empty(N)
    fheld = np.empty(HELD_SIZE)
    nseg = seg_t.shape[0]
    zones_mode = sc[SC_ZONES] != 0.0
    for n in range(n0, n1):
        t = t0 + n * h
        seg = 0
        while seg + 1 < nseg and t >= seg_t[seg + 1] - 1e-9:
            seg += 1
        gr = seg_gr[seg]
        # the zones' outputs at t (ShieldModel.outputs) and the readings
        _kinematics(S, contact, geo, e_ext, v_jack)
        for i in range(N):
            truth[2 * i] = Z[i, 4]
            truth[2 * i + 1] = zl.npclip(e_ext[i], 0.0, zp[i, 6])  # MachineModel.strokes
        truth[2 * N], truth[2 * N + 1] = S[2], S[4]
        if incl:  # sensors.inclinometer_truth
            acc = (S[3] - (fu[FU_PREV_RATE] if n else S[3])) / h
            truth[ki] = S[2] + fu[FU_INCL_BIAS] + fu[FU_INCL_LEVER] * acc / G
        fu[FU_PREV_RATE] = S[3]
        zl._read(n, truth, h, ideal, period, delay, sigma, res, noise[n % noise.shape[0]],
                 history, sheld, sout, srate)
        # the readings' ages (sensors.reading_age) and freshness (SensorBank.fresh)
        age_g = 0
        fresh_g = True
        age_i = 0
        fresh_i = incl
        if not ideal:
            age_g = n if n < delay[kg] else delay[kg] + (n - delay[kg]) % period[kg]
            fresh_g = n == 0 or (n > delay[kg] and age_g == delay[kg])
            if incl:
                age_i = n if n < delay[ki] else delay[ki] + (n - delay[ki]) % period[ki]
                fresh_i = n == 0 or (n > delay[ki] and age_i == delay[ki])
        # the attitude controller on the fused estimate (attitude_loop.attitude_step), then
        # the allocation
        pitch_m, yaw_m = sout[kg], sout[kg + 1]
        if fu[FU_ON] != 0.0:
            for i in range(N):
                strokes[i] = sout[2 * i + 1]
                bearing[i] = 1.0 if (sout[2 * i] > fu[FU_BEARING_P]
                                     and sout[2 * i + 1] < fu[FU_STROKE_LIM]) else 0.0
            pitch_m, yaw_m = fk.fusion_step(
                fcfg, fst, strokes, bearing, sout[kg], sout[kg + 1], float(age_g),
                1.0 if fresh_g else 0.0, sout[ki] if incl else math.nan,
                1.0 if fresh_i else 0.0)
            # the internal model waits for every jack on the ring (AttitudeFusion.all_jacks)
            mst[atk.MS_IM_HOLD] = 0.0 if int(fst[fk.S_MASK]) == 15 else 1.0
        if pose[P_ON] != 0.0 and (n > n0 or pose_first):
            pose_advance(pose, S)
        pitch_d, yaw_d = _setpoint(sc, t)
        if fu[FU_ON] != 0.0 and fst[fk.S_FIXES] == 0.0:  # AttitudeFusion.has_fix
            pitch_m, yaw_m = pitch_d, yaw_d
        m_pitch, m_yaw = atk.measured_step(mcfg, mst, acfg, ast, pitch_d, yaw_d, pitch_m,
                                           yaw_m)
        saturated = False
        if zones_mode:
            for i in range(N):
                pr[i], sk[i] = sout[2 * i], sout[2 * i + 1]
            alk.estimate_allocate(est_cfg, est_st, alloc_cfg, pr, sk, m_pitch, m_yaw,
                                  sc[SC_SPEED], aout)
            for i in range(N):
                sp[i, 0], sp[i, 1] = sc[SC_SPEED], aout[alk.OUT_PRESSURE + i]
            saturated = (aout[alk.OUT_SATURATED] != 0.0
                         or aout[alk.OUT_SATURATED + 1] != 0.0)
        else:
            for i in range(N):
                sp[i, 0], sp[i, 1] = sc[SC_SPEED], sc[SC_PRESSURE]
        if saturated:
            counters[K_SATURATIONS] += 1.0
        counters[K_LAST_SATURATED] = 1.0 if saturated else 0.0
        counters[K_LAST_PITCH], counters[K_LAST_YAW] = pitch_m, yaw_m
        # the four zone controllers (GuardedController over EstimatingController)
        for i in range(N):
            g = guard[i]
            if math.isfinite(sp[i, 0]) and math.isfinite(sp[i, 1]):
                g[zl.G_SP_V], g[zl.G_SP_P], g[zl.G_SP_SET] = sp[i, 0], sp[i, 1], 1.0
            else:
                g[zl.G_REJ] += 1.0
            if g[zl.G_SP_SET] == 0.0 or not (math.isfinite(sout[2 * i])
                                              and math.isfinite(sout[2 * i + 1])):
                if g[zl.G_SP_SET] != 0.0:
                    g[zl.G_REJ] += 1.0
                ek.hold(ecfg[i], est[i], g[zl.G_U1], g[zl.G_U2])
            else:
                ek.estimate(ecfg[i], est[i], sout[2 * i], sout[2 * i + 1], eout[i])
                zl.zone_law(law, lcfg[i], lst[i], ccfg[i], cst[i], g[zl.G_SP_V],
                            g[zl.G_SP_P], eout[i], cmd)
                ek.commit(ecfg[i], est[i], cmd[0], cmd[1])
                g[zl.G_U1], g[zl.G_U2], g[zl.G_UPDATED] = cmd[0], cmd[1], 1.0
            u1[i], u2[i] = g[zl.G_U1], g[zl.G_U2]
            us[2 * i], us[2 * i + 1] = u1[i], u2[i]
        zl.effort_add(eff, us)
        tick = n % dec == 0
        if tick:
            r = rows[n_rows]
            n_rows += 1
            r[:] = 0.0
            xd = S[1]
            for i in range(N):
                o = i * ZONE_COLS
                r[o + zl.C_N] = n
                r[o + zl.C_P], r[o + zl.C_V] = Z[i, 4], v_jack[i]
                r[o + zl.C_S] = truth[2 * i + 1]
                r[o + zl.C_Q1] = zl.pymax(Z[i, 0], 0.0)
                # MachineModel.relief_flows (numpy's maximum), ShieldModel.outputs (max)
                r[o + zl.C_Q2] = zp[i, 5] * zl.npmax(Z[i, 4] - zl.npmax(Z[i, 2], 0.0), 0.0)
                r[o + zl.C_P1] = zl.pymax(Z[i, 2], 0.0)
                r[o + zl.C_LOAD] = (gr[i, 0] * xd + gr[i, 1]
                                    + gr[i, 2] * np.sin(2 * np.pi * gr[i, 3] * t + gr[i, 4]))
                r[o + zl.C_Q1D], r[o + zl.C_P1D] = Z[i, 1], Z[i, 3]
                r[o + zl.C_REJ] = held[H_REJ + i]
                r[o + zl.C_SENS_P], r[o + zl.C_SENS_S] = sout[2 * i], sout[2 * i + 1]
                r[o + zl.C_SP_V], r[o + zl.C_SP_P] = sp[i, 0], sp[i, 1]
                r[o + zl.C_U1], r[o + zl.C_U2] = u1[i], u2[i]
                zl.zone_status(law, lcfg[i], lst[i], cst[i], r, o)
                r[o + zl.C_GUARD_REJ] = guard[i, zl.G_REJ]
            r[A_N] = n
            r[A_PITCH], r[A_YAW], r[A_PITCH_RATE], r[A_YAW_RATE] = S[2], S[4], S[3], S[5]
            r[A_M_PITCH], r[A_M_YAW] = sout[2 * N], sout[2 * N + 1]
            r[A_M_PITCH_RATE], r[A_M_YAW_RATE] = srate[2 * N], srate[2 * N + 1]
            r[A_SP_PITCH], r[A_SP_YAW] = pitch_d, yaw_d
            attitude_status(acfg, ast, r)
            r[A_MOMENT], r[A_MOMENT2] = m_pitch, m_yaw
            r[A_SAT] = 1.0 if saturated else 0.0
            r[A_M_AGE] = age_g * h
            if incl:
                r[A_INCL], r[A_INCL_RATE], r[A_INCL_AGE] = sout[ki], srate[ki], age_i * h
            r[A_E_PITCH], r[A_E_YAW] = pitch_m, yaw_m
            r[A_E_PITCH_RATE] = mst[atk.MS_RATE]
            r[A_E_YAW_RATE] = mst[atk.MS_RATE + 1]
            if pose[P_ON] != 0.0:
                pose_row(pose, S, r)
        # the plant step; the health check; the events
        if not zones_mode:  # the ideal actuators apply the demanded moments
            m_ideal[0], m_ideal[1] = m_pitch, m_yaw
        before[:N * 5] = Z.ravel()
        before[N * 5:N * 5 + 6] = S
        before[N * 5 + 6:N * 6 + 6] = contact
        before[N * 6 + 6:N * 6 + 6 + HELD_SIZE] = held
        fheld[:] = held
        ev = _machine_step(Z, S, contact, held, u1, u2, t, hs, n_sub, zp, maps, gr, geo,
                           body, m_ideal, ua, ub)
        mk.bore_follow(body, S[0] - before[N * 5], S[2], S[4])  # ShieldModel.step
        _kinematics(S, contact, geo, e_ext, v_jack)
        report = _check(Z[:, 0], Z[:, 2], Z[:, 4], v_jack, e_ext, contact, lim) != 0
        if tick:  # step doubling: the step as two half steps
            fZ[:] = before[:N * 5].reshape(N, 5)
            fS[:] = before[N * 5:N * 5 + 6]
            fc[:] = before[N * 5 + 6:N * 6 + 6]
            _machine_step(fZ, fS, fc, fheld, u1, u2, t, hs / 2, n_sub, zp, maps_half, gr,
                          geo, body, m_ideal, ua, ub)
            _machine_step(fZ, fS, fc, fheld, u1, u2, t + h / 2, hs / 2, n_sub, zp,
                          maps_half, gr, geo, body, m_ideal, ua, ub)
            for i in range(N):
                fs = geo[i, 2] + fS[0] + geo[i, 1] * fS[2] - geo[i, 0] * fS[4]
                err_p = abs(Z[i, 4] - fZ[i, 4])
                err_s = abs(e_ext[i] - fs)
                if err_p == err_p:
                    hp[zl.H_MAX] = zl.pymax(hp[zl.H_MAX], err_p)
                tol_p = hp[zl.H_ERR_P] + hp[zl.H_ERR_REL] * abs(Z[i, 4])
                if not (err_p <= tol_p and err_s <= hp[zl.H_ERR_S]):
                    report = True
        why = (1 if report else 0) | (2 if ev != 0 else 0)
        if why:
            return n + 1, n_rows, why
    return n1, n_rows, 0


refresh_cache(globals(), [alk, atk, ek, fk, mk, zl, health, zl.ak, zl.ck, zl.pk])
