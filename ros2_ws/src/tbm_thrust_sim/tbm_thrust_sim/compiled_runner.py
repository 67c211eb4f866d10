"""The one-zone runner's compiled path: packs the run's objects into the arrays of
:func:`tbm_thrust_sim.zone_loop.run_block`, runs it block by block, hands each block's samples
to the recorder and writes the state back into the objects (controller, sensors, effort
meter, health monitor), so that after :meth:`CompiledZoneRun.run` they are exactly where the
Python loop of :func:`tbm_thrust_sim.runner.simulate` leaves them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tbm_thrust_control.base import (
    ControllerStatus,
    GuardedController,
    ZoneCommandData,
    ZoneEstimate,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_control.estimation import EstimatingController
from tbm_thrust_control.pid import PidController
from tbm_thrust_sim import zone_loop as zl
from tbm_thrust_sim.effort import EffortMeter
from tbm_thrust_sim.health import HealthMonitor
from tbm_thrust_sim.record_blocks import BlockWriter, Sink, record_zone_block
from tbm_thrust_sim.scenarios import Scenario
from tbm_thrust_sim.sensors import SensorBank
from tbm_thrust_sim.zone import _BODY, ZoneModel, ZoneOutputs, ZoneState

BLOCK = SensorBank.BLOCK
"""Steps per compiled block: one block of the sensors' pre-drawn noise."""

Rows = np.ndarray
Publish = Callable[[Rows, 'CompiledZoneRun'], None]


def law_arrays(law: object) -> tuple[int, np.ndarray, np.ndarray] | None:
    """(kernel id, cfg, st) of a law the compiled loop runs, or None."""
    if type(law) is PidController and law.feed is None:
        return zl.LAW_PID, law.cfg, law.st
    return None


def compilable(controller: object) -> bool:
    """Whether the compiled loop can run ``controller`` (a guarded, estimating controller
    whose law has a kernel)."""
    if type(controller) is not GuardedController:
        return False
    inner = controller.inner
    return (type(inner) is EstimatingController and inner.estimator.batch is None
            and law_arrays(inner.law) is not None)


class CompiledZoneRun:
    """One run of :func:`tbm_thrust_sim.runner.simulate` through the compiled loop."""

    def __init__(self, scenario: Scenario, controller: GuardedController, model: ZoneModel,
                 x: ZoneState, bank: SensorBank, effort: EffortMeter,
                 monitor: HealthMonitor, h: float, dec: int) -> None:
        self.scenario, self.controller, self.model = scenario, controller, model
        self.bank, self.effort, self.monitor, self.h, self.dec = bank, effort, monitor, h, dec
        inner = controller.inner
        assert isinstance(inner, EstimatingController)
        self.inner = inner
        arrays = law_arrays(inner.law)
        assert arrays is not None
        self.law, self.lcfg, self.lst = arrays
        self.x = x.x.astype(float).copy()
        self.contact = np.asarray(x.contact, dtype=float).reshape(-1).copy()
        self.held = np.array([float(x.u1), float(x.u2), float(x.rejected), float(x.events)])
        segs = scenario.segments
        self.seg_t = np.array([s.t_start for s in segs])
        self.seg_sp = np.array([[s.speed, s.pressure] for s in segs])
        self.seg_gr = np.array([s.ground.vector for s in segs])
        self.zp = np.ascontiguousarray(model._zp[0])
        self.maps = np.ascontiguousarray(model._maps[0])
        self.maps_half = np.ascontiguousarray(monitor.half._maps[0])
        self.geo, self.body, self.m_ideal = np.zeros((1, 3)), _BODY.copy(), np.zeros(2)
        sp, cmd = controller._setpoint, controller._command
        self.guard = np.array([sp.speed if sp else 0.0, sp.pressure if sp else 0.0,
                               1.0 if sp else 0.0, cmd.pfcv_input, cmd.pprv_input,
                               float(controller.rejected), 0.0])
        self.eout = np.zeros(8)
        self.eff = np.zeros(9)
        self.eff[zl.F_PREV:zl.F_PREV + 2] = effort.prev
        self.eff[zl.F_TV:zl.F_TV + 2] = effort.tv
        self.eff[zl.F_HITS:zl.F_HITS + 2] = effort.at_limit
        self.eff[zl.F_STEPS], self.eff[zl.F_COUNTED] = effort.steps, effort.counted
        self.eff[zl.F_SETTLE] = effort.settle_steps
        hp = monitor.hp
        self.hp = np.array([hp.err_p, hp.err_rel, hp.err_stroke, monitor.max_error])
        self.rows = np.zeros((BLOCK // dec + 2, zl.N_COLUMNS))
        self.before = np.zeros(12)
        self._dummy_noise = np.zeros((1, bank.n_ch))

    def state(self) -> ZoneState:
        """The plant state now, as a ZoneState."""
        return ZoneState(x=self.x.copy(), u1=np.array(self.held[zl.P_U1]),
                         u2=np.array(self.held[zl.P_U2]),
                         rejected=np.array(int(self.held[zl.P_REJ])),
                         contact=self.contact.copy(),
                         events=np.array(int(self.held[zl.P_EVENTS])))

    def run(self, n0: int, n_steps: int, publish: Publish,
            progress: Callable[[float], None] | None = None) -> ZoneState:
        """Steps n0 .. n_steps - 1; every block's samples go to ``publish`` (rows of
        zone_loop COLUMNS) before the health monitor reports a step of that block."""
        bank, n = self.bank, n0
        while n < n_steps:
            if bank.ideal:
                noise = self._dummy_noise
            else:
                bank._noise(n)  # the block of noise that holds step n
                noise = bank.noise
            end = min(n_steps, (n // BLOCK + 1) * BLOCK)
            done, n_rows, report = zl.run_block(
                n, end, self.dec, self.h, self.x, self.contact, self.held,
                self.model.hs, self.model.substeps, self.zp, self.maps, self.maps_half,
                self.geo, self.body, self.m_ideal, self.seg_t, self.seg_sp, self.seg_gr,
                bank.ideal, bank.period, bank.delay, bank.sigma, bank.res, noise,
                bank.history, bank.held, bank.out, bank.out_rate, self.guard,
                self.inner.estimator.cfg, self.inner.estimator.st, self.eout, self.law,
                self.lcfg, self.lst, self.eff, self.monitor.lim, self.hp, self.rows,
                self.before)
            bank._n = done - 1
            self._write_back(done)
            if n_rows:
                publish(self.rows[:n_rows], self)
            if report:
                self._report(done - 1)
            if progress is not None:
                progress((done - 1) * self.h)
            n = done
        return self.state()

    def _write_back(self, done: int) -> None:
        """The objects' state after step ``done`` - 1."""
        g, c = self.guard, self.controller
        if g[zl.G_SP_SET]:
            c._setpoint = ZoneSetpointData(speed=float(g[zl.G_SP_V]),
                                           pressure=float(g[zl.G_SP_P]))
        c._command = ZoneCommandData(pfcv_input=float(g[zl.G_U1]),
                                     pprv_input=float(g[zl.G_U2]))
        c.rejected = int(g[zl.G_REJ])
        if g[zl.G_UPDATED]:
            self.inner.last_estimate = ZoneEstimate(*self.eout.tolist())
        e, f = self.effort, self.eff
        e.prev = f[zl.F_PREV:zl.F_PREV + 2].tolist()
        e.tv = f[zl.F_TV:zl.F_TV + 2].tolist()
        e.at_limit = [int(v) for v in f[zl.F_HITS:zl.F_HITS + 2]]
        e.steps, e.counted = int(f[zl.F_STEPS]), int(f[zl.F_COUNTED])
        m = self.monitor
        m.max_error = float(self.hp[zl.H_MAX])
        m.t_checked = (done - 1) * self.h + m.h

    def _report(self, n: int) -> None:
        """The health monitor's report of step n (HealthMonitor.after_step from the state
        saved before it)."""
        b = self.before
        before = ZoneState(x=b[:7].copy(), u1=np.array(b[8 + zl.P_U1]),
                           u2=np.array(b[8 + zl.P_U2]),
                           rejected=np.array(int(b[8 + zl.P_REJ])),
                           contact=b[7:8].copy(), events=np.array(int(b[8 + zl.P_EVENTS])))
        t = n * self.h
        seg = self.scenario.segment_at(t)
        cmd = self.controller._command
        self.monitor.after_step(t, before, self.state(), cmd.pfcv_input, cmd.pprv_input,
                                seg.ground, estimate=n % self.dec == 0)
        self.hp[zl.H_MAX] = self.monitor.max_error

    def samples(self, r: np.ndarray) -> tuple[int, ZoneOutputs, ZoneSensorsData,
                                              ZoneSetpointData, ZoneCommandData,
                                              ControllerStatus]:
        """One row as the objects :func:`tbm_thrust_sim.runner.publish_zone` takes."""
        y = ZoneOutputs(**dict(zip(_OUTPUTS, r[zl.C_P:zl.C_REJ].tolist(), strict=True)),
                        rejected_commands=int(r[zl.C_REJ]))
        status = self.status_of(r)
        return (int(r[zl.C_N]), y,
                ZoneSensorsData(pressure=float(r[zl.C_SENS_P]), stroke=float(r[zl.C_SENS_S])),
                ZoneSetpointData(speed=float(r[zl.C_SP_V]), pressure=float(r[zl.C_SP_P])),
                ZoneCommandData(pfcv_input=float(r[zl.C_U1]), pprv_input=float(r[zl.C_U2])),
                status)

    def status_of(self, r: np.ndarray) -> ControllerStatus:
        """The ControllerStatus a row holds (the law's layout)."""
        n_surf, n_est = _STATUS_SHAPE[self.law]
        return ControllerStatus(
            sliding_surface=tuple(float(v) for v in r[zl.C_SURF:zl.C_SURF + n_surf]),
            estimates=tuple(float(v) for v in r[zl.C_EST:zl.C_EST + n_est]),
            saturated=bool(r[zl.C_SAT]), rejected=int(r[zl.C_GUARD_REJ]))


def record_rows(sink: BlockWriter | Sink, rows: np.ndarray, h_ns: int, zone_id: int,
                controller: str, law: int) -> None:
    """The five zone topics of a block of published rows (zone_loop columns), as
    :func:`tbm_thrust_sim.runner.publish_zone` writes them sample by sample."""
    n_surf, n_est = _STATUS_SHAPE[law]
    stamps = rows[:, zl.C_N].astype(np.int64) * h_ns
    state = {name: rows[:, zl.C_P + i] for i, name in enumerate(_OUTPUTS)}
    state['rejected_commands'] = rows[:, zl.C_REJ]
    record_zone_block(
        sink, zone_id, controller, stamps, state,
        {'pressure': rows[:, zl.C_SENS_P], 'stroke': rows[:, zl.C_SENS_S]},
        {'speed': rows[:, zl.C_SP_V], 'pressure': rows[:, zl.C_SP_P]},
        {'pfcv_input': rows[:, zl.C_U1], 'pprv_input': rows[:, zl.C_U2]},
        {'sliding_surface': rows[:, zl.C_SURF:zl.C_SURF + n_surf],
         'estimates': rows[:, zl.C_EST:zl.C_EST + n_est],
         'saturated': rows[:, zl.C_SAT], 'rejected_inputs': rows[:, zl.C_GUARD_REJ]})


_OUTPUTS = ('pressure', 'speed', 'stroke', 'pfcv_flow', 'pprv_flow', 'pprv_pressure',
            'load_force', 'pfcv_flow_rate', 'pprv_pressure_rate')
"""ZoneOutputs' float fields, in the order of the columns C_P .. C_P1D."""

_STATUS_SHAPE: dict[int, tuple[int, int]] = {zl.LAW_PID: (0, 2)}
"""(sliding surfaces, estimates) of each law's ControllerStatus."""

