"""The one-zone runner's compiled path: packs the run's objects into the arrays of
:func:`tbm_thrust_sim.running.zone_kernel.run_block`, runs it block by block, hands each block's
samples
to the recorder and writes the state back into the objects (controller, sensors, effort
meter, health monitor), so that after :meth:`CompiledZoneRun.run` they are exactly where the
Python loop of :func:`tbm_thrust_sim.running.zone_runner.simulate` leaves them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from tbm_thrust_control.base import (
    GuardedController,
    ZoneCommandData,
    ZoneEstimate,
    ZoneSetpointData,
)
from tbm_thrust_control.estimators.zone_estimation import EstimatingController
from tbm_thrust_control.laws.asmc import AsmcController
from tbm_thrust_control.laws.pid import PidController
from tbm_thrust_sim.plant.health import HealthMonitor
from tbm_thrust_sim.plant.sensors import SensorBank
from tbm_thrust_sim.plant.zone import _BODY, ZoneModel, ZoneState
from tbm_thrust_sim.running import zone_kernel as zl
from tbm_thrust_sim.running.effort import EffortMeter
from tbm_thrust_sim.running.record_blocks import BlockWriter, Sink, record_zone_block
from tbm_thrust_sim.scenarios.catalog import Scenario

BLOCK = SensorBank.BLOCK
"""Steps per compiled block: one block of the sensors' pre-drawn noise."""

Rows = np.ndarray
Publish = Callable[[Rows, 'CompiledZoneRun'], None]


def law_arrays(law: object) -> tuple[int, np.ndarray, np.ndarray, np.ndarray,
                                      np.ndarray] | None:
    """(kernel id, cfg, st, chamber cfg, chamber st) of a law the compiled loops run (the
    chamber-pressure loop's arrays in machine mode, else empty ones), or None."""
    if type(law) not in (PidController, AsmcController):
        return None
    assert isinstance(law, (PidController, AsmcController))
    chamber = law.chamber
    pid = type(law) is PidController
    if chamber is None:
        return (zl.LAW_PID if pid else zl.LAW_ASMC), law.cfg, law.st, _EMPTY, _EMPTY
    return ((zl.LAW_PID_MACHINE if pid else zl.LAW_ASMC_MACHINE), law.cfg, law.st,
            chamber.cfg, chamber.st)


_EMPTY = np.zeros(1)


def compilable(controller: object) -> bool:
    """Whether the compiled loop can run ``controller`` (a guarded, estimating controller
    whose law has a kernel)."""
    if type(controller) is not GuardedController:
        return False
    inner = controller.inner
    return (type(inner) is EstimatingController and inner.estimator.batch is None
            and law_arrays(inner.law) is not None)


class CompiledZoneRun:
    """One run of :func:`tbm_thrust_sim.running.zone_runner.simulate` through the compiled loop."""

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
        self.law, self.lcfg, self.lst, self.ccfg, self.cst = arrays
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
        self.guard = guard_array(controller)
        self.eout = np.zeros(8)
        self.eff = effort.state_array()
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
        zone_kernel COLUMNS) before the health monitor reports a step of that block."""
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
                self.lcfg, self.lst, self.ccfg, self.cst, self.eff, self.monitor.lim, self.hp,
                self.rows,
                self.before)
            bank._n = done - 1
            self._write_back(done)
            if n_rows:
                publish(self.rows[:n_rows], self)
            self._note_rejected(done, self.rows[:n_rows])
            if report:
                self._report(done - 1)
            if progress is not None:
                progress((done - 1) * self.h)
            n = done
        return self.state()

    def _note_rejected(self, done: int, rows: np.ndarray) -> None:
        """Commands the plant rejected in the block ending at step ``done``: to the monitor,
        timed by the first published sample that counts them (else the block's end)."""
        total = float(self.held[zl.P_REJ])
        seen = self.monitor._rejected_seen
        if total <= (0.0 if seen is None else float(seen[0])):
            return
        later = np.flatnonzero(rows[:, zl.C_REJ] > (0.0 if seen is None else seen[0]))
        t = rows[later[0], zl.C_N] * self.h if len(later) else done * self.h
        self.monitor.note_rejected(float(t), np.array([total]))

    def _write_back(self, done: int) -> None:
        """The objects' state after step ``done`` - 1."""
        write_guard(self.controller, self.guard)
        if self.guard[zl.G_UPDATED]:
            self.inner.last_estimate = estimate_of(self.eout)
        self.effort.load_array(self.eff)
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


def guard_array(c: GuardedController) -> np.ndarray:
    """A guard's state in zone_kernel's G_* layout."""
    sp, cmd = c._setpoint, c._command
    return np.array([sp.speed if sp else 0.0, sp.pressure if sp else 0.0, 1.0 if sp else 0.0,
                     cmd.pfcv_input, cmd.pprv_input, float(c.rejected), 0.0])


def write_guard(c: GuardedController, g: np.ndarray) -> None:
    """The guard's state back from its G_* array."""
    if g[zl.G_SP_SET]:
        c._setpoint = ZoneSetpointData(speed=float(g[zl.G_SP_V]), pressure=float(g[zl.G_SP_P]))
    c._command = ZoneCommandData(pfcv_input=float(g[zl.G_U1]), pprv_input=float(g[zl.G_U2]))
    c.rejected = int(g[zl.G_REJ])


def estimate_of(e: np.ndarray) -> ZoneEstimate:
    """The ZoneEstimate of an estimator kernel's output array."""
    return ZoneEstimate(*e.tolist())


def zone_columns(rows: np.ndarray, law: int) -> tuple[dict[str, Any], ...]:
    """(state, sensors, setpoint, command, status) columns of one zone's rows (the zone
    loop's C_* layout) for record_blocks.zone_blocks."""
    n_surf, n_est = _STATUS_SHAPE[law]
    state: dict[str, Any] = {name: rows[:, zl.C_P + i] for i, name in enumerate(_OUTPUTS)}
    state['rejected_commands'] = rows[:, zl.C_REJ]
    return (state, {'pressure': rows[:, zl.C_SENS_P], 'stroke': rows[:, zl.C_SENS_S]},
            {'speed': rows[:, zl.C_SP_V], 'pressure': rows[:, zl.C_SP_P]},
            {'pfcv_input': rows[:, zl.C_U1], 'pprv_input': rows[:, zl.C_U2]},
            {'sliding_surface': rows[:, zl.C_SURF:zl.C_SURF + n_surf],
             'estimates': rows[:, zl.C_EST:zl.C_EST + n_est],
             'saturated': rows[:, zl.C_SAT], 'rejected_inputs': rows[:, zl.C_GUARD_REJ]})


def record_rows(sink: BlockWriter | Sink, rows: np.ndarray, h_ns: int, zone_id: int,
                controller: str, law: int) -> None:
    """The five zone topics of a block of published rows (zone_kernel columns), as
    :func:`tbm_thrust_sim.running.zone_runner.publish_zone` writes them sample by sample."""
    stamps = rows[:, zl.C_N].astype(np.int64) * h_ns
    record_zone_block(sink, zone_id, controller, stamps, *zone_columns(rows, law))


_OUTPUTS = ('pressure', 'speed', 'stroke', 'pfcv_flow', 'pprv_flow', 'pprv_pressure',
            'load_force', 'pfcv_flow_rate', 'pprv_pressure_rate')
"""ZoneOutputs' float fields, in the order of the columns C_P .. C_P1D."""

_STATUS_SHAPE: dict[int, tuple[int, int]] = {zl.LAW_PID: (0, 2), zl.LAW_ASMC: (2, 9),
                                              zl.LAW_PID_MACHINE: (0, 2),
                                              zl.LAW_ASMC_MACHINE: (2, 9)}
"""(sliding surfaces, estimates) of each law's ControllerStatus."""

