"""Embedded runner of the whole thrust system: four zones, their controllers, the attitude
controller, the allocation and the shield, in one process at one control period.

Per step n (t = n h), in the order a lockstep ROS run uses: sensor readings at t -> attitude
controller (moments) -> allocation (zones mode) or the scenario's advance set points
(ideal-moment) -> four zone controllers -> commands held over [t, t + h) while the plant
integrates. Every publish tick: the four zones' topics, /tbm/attitude (truth),
/tbm/attitude/measured (the guidance system), /tbm/attitude/setpoint and
/tbm/attitude/controller_state (docs/INTERFACE.md). The controllers see the sensors only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from tbm_thrust_control import messages as m
from tbm_thrust_control import registry
from tbm_thrust_control.allocation import AllocationParams
from tbm_thrust_control.attitude_loop import (  # noqa: F401 (re-exported: the old home)
    AllocationEstimator,
    AttitudeReadings,
    AttitudeStepResult,
    LoadEstimateParams,
    LoadEstimator,
    allocation_params,
    attitude_step,
    observer_rates,
    scenario_defaults,
)
from tbm_thrust_control.base import GuardedController, ZoneController, ZoneSetpointData
from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.events import EventLog
from tbm_thrust_sim.plant.health import HealthMonitor, HealthParams, HealthViolationError
from tbm_thrust_sim.plant.sensors import SensorBank, SensorParams, inclinometer_truth
from tbm_thrust_sim.plant.shield import N_ZONES, ShieldModel, ShieldState
from tbm_thrust_sim.plant.zone import ZoneOutputs
from tbm_thrust_sim.running import shield_compiled
from tbm_thrust_sim.running.effort import EffortMeter
from tbm_thrust_sim.running.record_blocks import BlockWriter
from tbm_thrust_sim.running.zone_runner import (
    Progress,
    RunParams,
    Sink,
    build_controller,
    publish_zone,
)
from tbm_thrust_sim.scenarios.catalog import ShieldScenario


def shield_controllers(scenario: ShieldScenario, zone_controller: str, attitude_controller: str,
                       plant: ZoneParams, attitude: AttitudeParams, run: RunParams,
                       zone_overrides: Mapping[str, float] | None = None,
                       attitude_overrides: Mapping[str, float] | None = None,
                       zone_defaults: Sequence[tuple[str, float]] = (),
                       attitude_defaults: Sequence[tuple[str, float]] = ()
                       ) -> tuple[list[ZoneController], Any]:
    """The four zone controllers and the attitude controller of a shield run, with the
    scenario's defaults, then ``*_defaults`` (a sensor preset's), beneath the overrides (the
    zones' machine mode, the attitude loop's bandwidth; docs/CONTROL.md). ``plant`` is the
    controllers' nominal model of a zone."""
    zone_over = {**scenario_defaults((*scenario.zone_defaults, *zone_defaults),
                                     registry.get(zone_controller).defaults),
                 **dict(zone_overrides or {})}
    att_over = {**scenario_defaults((*scenario.attitude_defaults, *attitude_defaults),
                                    registry.attitude_entry(attitude_controller).defaults),
                **dict(attitude_overrides or {})}
    zcs = [build_controller(zone_controller, zone_over, plant, run) for _ in range(N_ZONES)]
    att = registry.make_attitude(attitude_controller, att_over, run.control_period,
                                 dataclasses.asdict(attitude))
    return zcs, att


def simulate_shield(scenario: ShieldScenario, zone_controllers: Sequence[ZoneController],
                    att_ctrl: Any, plant: ZoneParams, attitude: AttitudeParams,
                    allocation: tuple[AllocationParams, LoadEstimateParams], run: RunParams,
                    sink: Sink, progress: Progress | None = None,
                    observer: Callable[[float, ShieldState, list[ZoneOutputs]], None] | None
                    = None, sensors: SensorParams | None = None,
                    seed: int | None = None,
                    health: HealthParams | HealthMonitor | None = None,
                    t0: float = 0.0, reference: Any = None,
                    blocks: BlockWriter | None = None,
                    fusion: AttitudeFusion | None = None) -> dict[str, Any]:
    """Run the closed loop of the whole thrust system; returns end-of-run figures and the
    health monitor's summary.

    The controllers read the sensors only (``sensors``, ideal when None; noise from
    ``seed``): the zones' pressure and stroke, the guidance system's pitch and yaw.
    ``observer(t, state, outputs)``, if given, sees every step (soak checks, diagnostics).
    ``health``: the monitor's tolerances, or a monitor built for :func:`shield_model`'s model.
    ``t0`` (s): simulation time of the first step (a drive's later rings; stamps follow it).
    ``reference``, if given, replaces the scenario's attitude set points: each step
    ``reference.setpoint(n, t, state, publish)`` -> (pitch_d, yaw_d), then
    ``reference.feedback(saturated, attitude)`` (the steering outer loop,
    tbm_thrust_sim.scenarios.drive; the allocation's saturation and the attitude estimate).
    ``blocks``: where the compiled loop (``run.compiled``; without observer, reference and
    t0) writes its samples a block at a time (the same bytes as one message at a time).
    ``fusion``: the attitude side's fused estimator (strokes and guidance fixes,
    tbm_thrust_control.estimators.attitude_fusion); without one the attitude controller
    reads the guidance system as it is.
    """
    h = run.control_period
    h_ns = round(h * 1e9)
    model = shield_model(scenario, plant, attitude, run)
    monitor = (health if isinstance(health, HealthMonitor)
               else HealthMonitor(model, list(range(N_ZONES)), sink, params=health))
    monitor.model = model  # the model that steps: its bore is the one the check must see
    zcs = list(zone_controllers)
    alloc_p, est_p = allocation
    estimator = AllocationEstimator(est_p, alloc_p.area, h, N_ZONES)
    bank = SensorBank(sensors or SensorParams(), h, range(N_ZONES), True, seed)
    effort = EffortMeter(N_ZONES, h)
    x = model.initial_state(scenario.pitch[0], scenario.yaw[0])
    duration = run.duration or scenario.duration
    n_steps = round(duration / h)
    dec = run.decimation
    events = EventLog(sink, list(range(N_ZONES)))
    loop: shield_compiled.CompiledShieldRun | None = None
    try:
        if (run.compiled and observer is None and shield_compiled.compilable(zcs, att_ctrl)
                and (reference is None or hasattr(reference, 'next_event'))):
            guarded = [c for c in zcs if isinstance(c, GuardedController)]
            loop = shield_compiled.CompiledShieldRun(
                scenario, guarded, att_ctrl, estimator, alloc_p.cfg, model, x, bank, effort,
                monitor, events, h, dec, fusion, t0)
            names = [c.name for c in zcs]
            surfaces = shield_compiled.attitude_surfaces(att_ctrl)

            def publish(rows: np.ndarray) -> None:
                shield_compiled.record_rows(blocks if blocks is not None else sink, rows, h_ns,
                                            loop.law, names, att_ctrl.name, surfaces,
                                            bank.inclinometer, round(t0 * 1e9),
                                            pose=reference is not None)

            x, saturations = loop.run(n_steps, publish,
                                      progress.update if progress is not None else None,
                                      reference)
        else:
            x, saturations = _python_loop(scenario, zcs, att_ctrl, fusion, alloc_p,
                                          estimator, model, x, bank, effort, monitor, events,
                                          sink, progress, observer, reference, t0, n_steps,
                                          h, dec)
    except (KeyboardInterrupt, HealthViolationError) as exc:  # the state where it stopped
        now = loop.state() if loop is not None else monitor.last
        if isinstance(now, ShieldState):
            final = _final(now, monitor.t_checked, model, effort, events, monitor, None)
            exc.final_state = final  # type: ignore[union-attr]
        raise
    if progress is not None:
        progress.done()
    return _final(x, n_steps * h, model, effort, events, monitor, saturations)


def _final(x: ShieldState, t_end: float, model: ShieldModel, effort: EffortMeter,
           events: EventLog, monitor: HealthMonitor, saturations: int | None
           ) -> dict[str, Any]:
    """run.json's ``final_state`` of a shield run: the state x at t_end (s), SI
    (``allocation_saturated_steps`` None where the run stopped before counting them)."""
    a = x.attitude
    return {'t_end': t_end, 'pitch': a.pitch, 'yaw': a.yaw, 'bore': model.machine.bore,
            'strokes': [float(s) for s in model.machine.strokes(x.machine)],
            'allocation_saturated_steps': saturations,
            'rejected_commands': [int(r) for r in x.rejected], 'valve_effort': effort.summary(),
            **events.summary(),
            **monitor.summary()}


def _python_loop(scenario: ShieldScenario, zcs: Sequence[ZoneController], att_ctrl: Any,
                 fusion: AttitudeFusion | None,
                 alloc_p: AllocationParams, estimator: AllocationEstimator,
                 model: ShieldModel, x: ShieldState, bank: SensorBank, effort: EffortMeter,
                 monitor: HealthMonitor, events: EventLog, sink: Sink,
                 progress: Progress | None,
                 observer: Callable[[float, ShieldState, list[ZoneOutputs]], None] | None,
                 reference: Any, t0: float, n_steps: int, h: float,
                 dec: int) -> tuple[ShieldState, int]:
    """The loop of :func:`simulate_shield` in Python, one object call per step; returns
    the final state and the allocation's saturated step count."""
    h_ns = round(h * 1e9)
    zones_mode = scenario.actuators == 'zones'
    saturations = 0
    t0_ns = round(t0 * 1e9)
    prev_rate = 0.0
    for n in range(n_steps):
        t = t0 + n * h
        grounds = scenario.segment_at(t).grounds
        ys = model.outputs(x, grounds, t)
        if observer is not None:
            observer(t, x, ys)
        att = x.attitude
        truth = [v for y in ys for v in (float(y.pressure), float(y.stroke))] + [att.pitch,
                                                                               att.yaw]
        if bank.inclinometer:
            acc = (att.pitch_rate - (prev_rate if n else att.pitch_rate)) / h
            truth.append(inclinometer_truth(bank.params, att.pitch, acc))
        prev_rate = att.pitch_rate
        bank.read(n, truth)
        sensed = bank.zones()
        guidance = bank.attitude()
        incl = bank.inclinometer_reading()
        readings = AttitudeReadings(guidance[0], guidance[1], bank.guidance_age(),
                                    bank.fresh(2 * N_ZONES), incl[0],
                                    bank.inclinometer and bank.fresh(2 * N_ZONES + 2))
        pitch_d, yaw_d = (scenario.attitude_setpoint(t) if reference is None
                          else reference.setpoint(n, t, x, n % dec == 0))
        res = attitude_step(att_ctrl, estimator if zones_mode else None, alloc_p,
                            scenario.speed, t, pitch_d, yaw_d, guidance[0], guidance[1],
                            sensed, fusion, readings)
        moments = res.moments
        sps = res.setpoints or [ZoneSetpointData(speed=scenario.speed,
                                                 pressure=scenario.pressure)] * N_ZONES
        saturations += res.status.saturated
        if reference is not None:
            reference.feedback(res.status.saturated, res.attitude)
        cmds = [c.update(t, sp, y) for c, sp, y in zip(zcs, sps, sensed, strict=True)]
        effort.add(cmds)
        if n % dec == 0:
            stamp = t0_ns + n * h_ns
            for i in range(N_ZONES):
                publish_zone(sink, stamp, i, ys[i], sensed[i], sps[i], cmds[i], zcs[i].name,
                             zcs[i].status())
            sink(m.ATTITUDE, m.SHIELD_ATTITUDE,
                 m.shield_attitude(stamp, att.pitch, att.yaw, att.pitch_rate, att.yaw_rate),
                 stamp)
            sink(m.ATTITUDE_MEASURED, m.SHIELD_ATTITUDE,
                 m.shield_attitude(stamp, *guidance, readings.age), stamp)
            if bank.inclinometer:
                k = 2 * N_ZONES + 2
                sink(m.ATTITUDE_INCLINOMETER, m.SHIELD_ATTITUDE,
                     m.shield_attitude(stamp, incl[0], math.nan, float(bank.out_rate[k]),
                                       math.nan, incl[1]), stamp)
            rates = observer_rates(att_ctrl)
            sink(m.ATTITUDE_ESTIMATE, m.SHIELD_ATTITUDE,
                 m.shield_attitude(stamp, *res.attitude, *rates), stamp)
            sink(m.ATTITUDE_SETPOINT_TOPIC, m.ATTITUDE_SETPOINT,
                 m.attitude_setpoint(stamp, pitch_d, yaw_d), stamp)
            sink(m.ATTITUDE_CONTROLLER_STATE, m.CONTROLLER_STATE,
                 m.controller_state(stamp, m.ATTITUDE_CONTROLLER_ID, att_ctrl.name,
                                    res.status), stamp)
            if progress is not None:
                progress.update(t)
        u1, u2 = [c.pfcv_input for c in cmds], [c.pprv_input for c in cmds]
        x_next = model.step(x, u1, u2, grounds, t, moments=None if zones_mode else moments)
        monitor.after_step(t, x, x_next, u1, u2, grounds, None if zones_mode else moments,
                           estimate=n % dec == 0)
        x = x_next
        if x.last_events:
            events.record_step(t + h, x.last_events, model.machine, x.machine)
    return x, saturations


def shield_model(scenario: ShieldScenario, plant: ZoneParams, attitude: AttitudeParams,
                 run: RunParams) -> ShieldModel:
    """The plant model :func:`simulate_shield` steps."""
    return ShieldModel(plant, attitude, run.control_period, scenario.uncertain,
                       scenario.actuators, scenario.stroke_init,
                       (scenario.pitch[0], scenario.yaw[0]), scenario.bore)
