"""The shield runner's compiled path: packs a run's objects into the arrays of
:func:`tbm_thrust_sim.running.shield_kernel.run_block`, runs it block by block, records each block's
samples, hands flagged steps to the health monitor and the event log, and writes the state
back into the objects, so that afterwards they are where the Python loop of
:func:`tbm_thrust_sim.running.shield_runner.simulate_shield` leaves them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from tbm_thrust_control.attitude_loop import AllocationEstimator
from tbm_thrust_control.base import GuardedController
from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion
from tbm_thrust_control.estimators.attitude_observer import MeasuredAttitudeController
from tbm_thrust_sim.bags.columns import Block
from tbm_thrust_sim.plant.events import EventLog
from tbm_thrust_sim.plant.health import HealthMonitor
from tbm_thrust_sim.plant.machine import MachineState
from tbm_thrust_sim.plant.sensors import SensorBank
from tbm_thrust_sim.plant.shield import ShieldModel, ShieldState
from tbm_thrust_sim.running import shield_kernel as sl
from tbm_thrust_sim.running import zone_compiled as cr
from tbm_thrust_sim.running import zone_kernel as zl
from tbm_thrust_sim.running.effort import EffortMeter
from tbm_thrust_sim.running.record_blocks import (
    BlockWriter,
    Sink,
    attitude_blocks,
    record,
    zone_blocks,
)
from tbm_thrust_sim.scenarios import guidance as gd
from tbm_thrust_sim.scenarios.catalog import ShieldScenario

N = sl.N
BLOCK = SensorBank.BLOCK


def compilable(zone_ctrls: Sequence[object], att_ctrl: object) -> bool:
    """Whether the compiled loop can run these controllers: four guarded, estimating zone
    controllers with one compiled law (the same kind in every zone) and a measured attitude
    controller over a law with kernel arrays."""
    if len(zone_ctrls) != N or not all(cr.compilable(c) for c in zone_ctrls):
        return False
    kinds = {cr.law_arrays(c.inner.law)[0]  # type: ignore[attr-defined,index]
             for c in zone_ctrls}
    law = getattr(att_ctrl, 'law', None)
    return (len(kinds) == 1 and type(att_ctrl) is MeasuredAttitudeController
            and isinstance(getattr(law, 'cfg', None), np.ndarray))


class CompiledShieldRun:
    """One run of :func:`tbm_thrust_sim.running.shield_runner.simulate_shield` through the compiled
    loop (no observer), from ``t0`` (a drive's ring), with or without a drive's reference."""

    def __init__(self, scenario: ShieldScenario, zone_ctrls: Sequence[GuardedController],
                 att_ctrl: MeasuredAttitudeController, estimator: AllocationEstimator,
                 alloc_cfg: np.ndarray, model: ShieldModel, x: ShieldState,
                 bank: SensorBank, effort: EffortMeter, monitor: HealthMonitor,
                 events: EventLog, h: float, dec: int,
                 fusion: AttitudeFusion | None = None, t0: float = 0.0) -> None:
        self.scenario, self.zcs, self.att = scenario, list(zone_ctrls), att_ctrl
        self.estimator, self.alloc_cfg, self.model = estimator, alloc_cfg, model
        self.bank, self.effort, self.monitor, self.events = bank, effort, monitor, events
        self.h, self.dec, self.t0 = h, dec, t0
        self.zones_mode = scenario.actuators == 'zones'
        mx, st = model.machine, x.machine
        self.Z, self.S, self.contact = st.Z.copy(), st.S.copy(), st.contact.copy()
        self.held = np.zeros(sl.HELD_SIZE)
        self.held[sl.H_U1:sl.H_U1 + N], self.held[sl.H_U2:sl.H_U2 + N] = st.u1, st.u2
        self.held[sl.H_REJ:sl.H_REJ + N] = st.rejected
        self.held[sl.H_EVENTS], self.held[sl.H_LAST] = float(st.events), float(x.last_events)
        self.m_ideal = mx._m_ideal.copy()
        self.sc = np.array([scenario.speed, scenario.pressure, scenario.pitch[0],
                            scenario.pitch[1], scenario.yaw[0], scenario.yaw[1],
                            scenario.ramp_time, 1.0 if self.zones_mode else 0.0])
        segs = scenario.segments
        self.seg_t = np.array([s.t_start for s in segs])
        self.seg_gr = np.ascontiguousarray(np.stack([np.stack([g.vector for g in s.grounds])
                                                     for s in segs]))
        self.maps_half = np.ascontiguousarray(monitor.half.maps)
        self.inner = [c.inner for c in self.zcs]
        arrays = [cr.law_arrays(i.law) for i in self.inner]  # type: ignore[attr-defined]
        self.law = arrays[0][0]  # type: ignore[index]
        # the zones' arrays stacked (copied in once, copied back after every block)
        self.lcfg = np.stack([a[1] for a in arrays])  # type: ignore[index]
        self.lst = np.stack([a[2] for a in arrays])  # type: ignore[index]
        self.ccfg = np.stack([a[3] for a in arrays])  # type: ignore[index]
        self.cst = np.stack([a[4] for a in arrays])  # type: ignore[index]
        self.ecfg = np.stack([i.estimator.cfg for i in self.inner])  # type: ignore[attr-defined]
        self.est = np.stack([i.estimator.st for i in self.inner])  # type: ignore[attr-defined]
        self.eout = np.zeros((N, 8))
        self.guard = np.stack([cr.guard_array(c) for c in self.zcs])
        self.eff = effort.state_array()
        hp = monitor.hp
        self.hp = np.array([hp.err_p, hp.err_rel, hp.err_stroke, monitor.max_error])
        self.counters = np.zeros(sl.COUNTERS_SIZE)
        self.pose = np.zeros(sl.POSE_SIZE)
        self.rows = np.zeros((BLOCK // dec + 2, sl.ROW))
        self.before = np.zeros(N * 6 + 6 + sl.HELD_SIZE)
        self._dummy_noise = np.zeros((1, bank.n_ch))
        self.fusion = fusion
        on = {} if fusion is None else {
            'on': 1.0, 'bearing_p': fusion.params.bearing_pressure,
            'stroke_lim': fusion.params.stroke_max - fusion.params.stroke_margin}
        self.fu = sl.FUSE.pack(on, incl_bias=bank.params.inclinometer_bias,
                               incl_lever=bank.params.inclinometer_lever)
        self.fcfg = fusion.cfg if fusion is not None else np.zeros(1)
        self.fst = fusion.st if fusion is not None else np.zeros(1)

    def machine_state(self, Z: np.ndarray, S: np.ndarray, contact: np.ndarray,
                      held: np.ndarray) -> MachineState:
        """A MachineState of the loop's arrays (copies)."""
        return MachineState(Z=Z.copy(), S=S.copy(), contact=contact.copy(),
                            u1=held[sl.H_U1:sl.H_U1 + N].copy(),
                            u2=held[sl.H_U2:sl.H_U2 + N].copy(),
                            rejected=held[sl.H_REJ:sl.H_REJ + N].astype(np.int64),
                            events=np.array(int(held[sl.H_EVENTS])))

    def state(self) -> ShieldState:
        """The shield's state now."""
        return ShieldState(machine=self.machine_state(self.Z, self.S, self.contact,
                                                      self.held),
                           last_events=int(self.held[sl.H_LAST]))

    def run(self, n_steps: int, publish: Callable[[np.ndarray], None],
            progress: Callable[[float], None] | None = None,
            reference: Any = None) -> tuple[ShieldState, int]:
        """Steps 0 .. n_steps - 1; returns the final state and the allocation's saturated
        step count. ``reference``: a drive's loop (scenarios.drive.DriveLoop): its Python
        runs at the steps it names (``next_event``), the kernel integrates its pose between
        them and holds its set point; the rows of a noise block are gathered and published
        before anything the drive loop writes (the Python loop's order)."""
        self._publish, self._pending = publish, 0
        n, pose_first = 0, True
        inner_sink = None
        if reference is not None:
            inner_sink = reference.sink

            def sink(*args: Any) -> None:
                self._flush()
                inner_sink(*args)

            reference.sink = sink
        try:
            while n < n_steps:
                n = self._block(n, n_steps, reference, pose_first, progress)
                pose_first = True
            self._flush()
        finally:
            if reference is not None:
                reference.sink = inner_sink
        return self.state(), int(self.counters[sl.K_SATURATIONS])

    def _flush(self) -> None:
        """Publish the rows gathered so far."""
        if self._pending:
            rows, self._pending = self.rows[:self._pending], 0
            self._publish(rows)

    def _block(self, n: int, n_steps: int, reference: Any, pose_first: bool,
               progress: Callable[[float], None] | None) -> int:
        """One call of the kernel from step n: to the end of the noise block, the drive
        loop's next event or a step the health monitor or the event log must see; returns
        the step after the last one done."""
        bank, mx = self.bank, self.model.machine
        att, law = self.att, self.att.law
        if bank.ideal:
            noise = self._dummy_noise
        else:
            bank._noise(n)
            noise = bank.noise
        end = min(n_steps, (n // BLOCK + 1) * BLOCK)
        if reference is not None:
            if reference.next_event(n, self.t0, self.h, self.dec) == n:
                self._reference_step(reference, n)
                pose_first = False  # the drive loop moved the pose to this step
            end = min(end, max(n + 1, reference.next_event(n + 1, self.t0, self.h, self.dec)))
        done, n_rows, why = sl.run_block(
            n, end, self.dec, self.h, self.sc, self.Z, self.S, self.contact, self.held,
            mx.hs, mx.substeps, mx.zp, mx.maps, self.maps_half, mx.geo, mx.body_vec,
            self.m_ideal, self.seg_t, self.seg_gr, bank.ideal, bank.period, bank.delay,
            bank.sigma, bank.res, noise, bank.history, bank.held, bank.out,
            bank.out_rate, att.cfg, att.st, law.cfg, law.st, self.estimator.cfg,
            self.estimator.st, self.alloc_cfg, np.zeros(12), self.guard, self.ecfg,
            self.est, self.eout, self.law, self.lcfg, self.lst, self.ccfg, self.cst,
            self.eff, self.monitor.lim, self.hp, self.counters, self.rows[self._pending:],
            self.before, self.fu, self.fcfg, self.fst, self.t0, self.pose, pose_first)
        block_rows = self.rows[self._pending:self._pending + n_rows]
        self._pending += n_rows
        if reference is not None:
            self._pose_back(reference)
            c = self.counters
            reference.feedback(bool(c[sl.K_LAST_SATURATED]),
                               (float(c[sl.K_LAST_PITCH]), float(c[sl.K_LAST_YAW])))
        bank._n = done - 1
        self._write_back(done)
        if reference is None or why or done % BLOCK == 0:
            self._flush()
        self._note_rejected(done, block_rows)
        if why:
            self._flagged(done - 1, why)
        if progress is not None:
            progress(self.t0 + (done - 1) * self.h)
        return done

    def _reference_step(self, reference: Any, n: int) -> None:
        """The drive loop's Python at step n (DriveLoop.setpoint, as the Python loop calls
        it): its set point held by the kernel from this step on; its pose handed over."""
        # the pose is published with the row of this step (A_POSE), not by the drive loop
        pitch_d, yaw_d = reference.setpoint_of(n, self.t0 + n * self.h, self.S, False)
        self.sc[sl.SC_PITCH0] = self.sc[sl.SC_PITCH1] = pitch_d
        self.sc[sl.SC_YAW0] = self.sc[sl.SC_YAW1] = yaw_d
        prev = reference.prev or (0.0, 0.0, 0.0)
        self.pose[:] = sl.POSE.pack(
            {'on': 1.0, 'yaw_ref': reference.pose.yaw_ref, 'have': reference.prev is not None,
             'adv': prev[0], 'pitch': prev[1], 'yaw': prev[2]},
            centre=reference.pose.centre)

    def _pose_back(self, reference: Any) -> None:
        """The pose the kernel integrated, into the drive loop's objects."""
        reference.pose.centre[:] = self.pose[sl.P_CENTRE:sl.P_CENTRE + 3]
        if self.pose[sl.P_HAVE] != 0.0:
            reference.prev = (float(self.pose[sl.P_ADV]), float(self.pose[sl.P_PITCH]),
                              float(self.pose[sl.P_YAW]))

    def _note_rejected(self, done: int, rows: np.ndarray) -> None:
        """Commands the plant rejected (the controllers diverged) in the block ending at step
        ``done``: to the monitor, timed by the first published sample that counts one."""
        total = self.held[sl.H_REJ:sl.H_REJ + N].copy()
        seen = self.monitor._rejected_seen
        before = np.zeros(N) if seen is None or seen.shape != total.shape else seen
        if not (total > before).any():
            return
        self._flush()  # what the monitor writes comes after the rows before
        t = self.t0 + done * self.h
        for i in range(N):
            later = np.flatnonzero(rows[:, i * sl.ZONE_COLS + zl.C_REJ] > before[i])
            if len(later):
                t = min(t, self.t0 + float(rows[later[0], i * sl.ZONE_COLS + zl.C_N]) * self.h)
        self.monitor.note_rejected(t, total)

    def _write_back(self, done: int) -> None:
        """The objects' state after step ``done`` - 1."""
        for i, (c, inner) in enumerate(zip(self.zcs, self.inner, strict=True)):
            cr.write_guard(c, self.guard[i])
            if self.guard[i, zl.G_UPDATED]:
                inner.last_estimate = cr.estimate_of(self.eout[i])  # type: ignore[attr-defined]
            law_arrays = cr.law_arrays(inner.law)  # type: ignore[attr-defined]
            assert law_arrays is not None
            law_arrays[2][:] = self.lst[i]
            law_arrays[4][:] = self.cst[i]
            inner.estimator.st[:] = self.est[i]  # type: ignore[attr-defined]
        self.effort.load_array(self.eff)
        self.model.machine._m_ideal[:] = self.m_ideal
        m = self.monitor
        m.max_error = float(self.hp[zl.H_MAX])
        m.t_checked = self.t0 + (done - 1) * self.h + m.h

    def _flagged(self, n: int, why: int) -> None:
        """The health report (why & 1) and the events (why & 2) of step n, from the state
        saved before it, as the Python loop makes them."""
        b = self.before
        Zb = b[:N * 5].reshape(N, 5)
        Sb = b[N * 5:N * 5 + 6]
        cb = b[N * 5 + 6:N * 6 + 6]
        hb = b[N * 6 + 6:]
        before = ShieldState(machine=self.machine_state(Zb, Sb, cb, hb),
                             last_events=int(hb[sl.H_LAST]))
        after = self.state()
        t = self.t0 + n * self.h
        grounds = self.scenario.segment_at(t).grounds
        u1 = [float(g[zl.G_U1]) for g in self.guard]
        u2 = [float(g[zl.G_U2]) for g in self.guard]
        moments = None if self.zones_mode else (float(self.m_ideal[0]),
                                                 float(self.m_ideal[1]))
        self.monitor.after_step(t, before, after, u1, u2, grounds, moments,
                                estimate=n % self.dec == 0)
        self.hp[zl.H_MAX] = self.monitor.max_error
        if after.last_events:
            self.events.record_step(t + self.h, after.last_events, self.model.machine,
                                    after.machine)


def record_rows(sink: BlockWriter | Sink, rows: np.ndarray, h_ns: int, law: int,
                names: Sequence[str], att_name: str, att_surfaces: int,
                inclinometer: bool = False, t0_ns: int = 0, pose: bool = False) -> None:
    """The four zones' topics and the attitude topics of a block of rows, in the order the
    Python loop publishes them sample by sample (``inclinometer``: one is fitted; ``t0_ns``:
    the stamp of step 0; ``pose``: a drive's /tbm/shield/pose first, as its loop's set-point
    hook publishes it before the step's other topics)."""
    stamps = t0_ns + rows[:, sl.A_N].astype(np.int64) * h_ns
    blocks = []
    if pose:
        p, q = rows[:, sl.A_POSE:sl.A_POSE + 3], rows[:, sl.A_QUAT:sl.A_QUAT + 4]
        blocks.append(Block(gd.POSE_TOPIC, gd.POSE_STAMPED, {
            'pose.position.x': p[:, 0], 'pose.position.y': p[:, 1],
            'pose.position.z': p[:, 2], 'pose.orientation.x': q[:, 0],
            'pose.orientation.y': q[:, 1], 'pose.orientation.z': q[:, 2],
            'pose.orientation.w': q[:, 3]}, frame_id=gd.FRAME))
    for i in range(N):
        cols = rows[:, i * sl.ZONE_COLS:(i + 1) * sl.ZONE_COLS]
        blocks += zone_blocks(i, names[i], *cr.zone_columns(cols, law))
    r = rows
    blocks += attitude_blocks(
        {'pitch': r[:, sl.A_PITCH], 'yaw': r[:, sl.A_YAW], 'pitch_rate': r[:, sl.A_PITCH_RATE],
         'yaw_rate': r[:, sl.A_YAW_RATE]},
        {'pitch': r[:, sl.A_M_PITCH], 'yaw': r[:, sl.A_M_YAW],
         'pitch_rate': r[:, sl.A_M_PITCH_RATE], 'yaw_rate': r[:, sl.A_M_YAW_RATE],
         'age': r[:, sl.A_M_AGE]},
        {'pitch': r[:, sl.A_SP_PITCH], 'yaw': r[:, sl.A_SP_YAW]}, att_name,
        {'sliding_surface': r[:, sl.A_SURF:sl.A_SURF + att_surfaces],
         'estimates': r[:, sl.A_EST:sl.A_MOMENT2 + 1], 'saturated': r[:, sl.A_SAT],
         'rejected_inputs': 0},
        estimate={'pitch': r[:, sl.A_E_PITCH], 'yaw': r[:, sl.A_E_YAW],
                  'pitch_rate': r[:, sl.A_E_PITCH_RATE], 'yaw_rate': r[:, sl.A_E_YAW_RATE],
                  'age': 0.0},
        inclinometer=({'pitch': r[:, sl.A_INCL], 'yaw': math.nan,
                       'pitch_rate': r[:, sl.A_INCL_RATE], 'yaw_rate': math.nan,
                       'age': r[:, sl.A_INCL_AGE]} if inclinometer else None))
    record(sink, stamps, blocks)


def attitude_surfaces(att_ctrl: Any) -> int:
    """How many sliding surfaces the attitude law reports (SMC 2, PID 0)."""
    return len(att_ctrl.status().sliding_surface)

