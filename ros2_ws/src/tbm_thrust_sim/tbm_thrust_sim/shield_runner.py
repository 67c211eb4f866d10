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
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from tbm_thrust_control import registry
from tbm_thrust_control.allocation import AllocationParams, ZoneLoad, allocate
from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneController,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_control.estimation import AlphaBetaObserver
from tbm_thrust_control.spec import InputError, param, validate, with_overrides
from tbm_thrust_sim import messages as m
from tbm_thrust_sim.attitude import AttitudeParams
from tbm_thrust_sim.effort import EffortMeter
from tbm_thrust_sim.events import EventLog
from tbm_thrust_sim.health import HealthMonitor, HealthParams
from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.runner import (
    Progress,
    RunParams,
    Sink,
    build_controller,
    publish_zone,
)
from tbm_thrust_sim.scenarios import ShieldScenario
from tbm_thrust_sim.sensors import SensorBank, SensorParams
from tbm_thrust_sim.shield import N_ZONES, ShieldModel, ShieldState
from tbm_thrust_sim.zone import ZoneOutputs


@dataclasses.dataclass(frozen=True)
class LoadEstimateParams:
    """The allocation's load model per zone: a known, b estimated from the zone's force."""

    a_nominal: float = param(2.0e8, 'N/(m/s)', 1e3, 1e12,
                             'stratigraphic coefficient the allocation assumes')
    b_initial: float = param(100e3, 'N', 0.0, 1e9, 'initial estimate of the constant load b')
    tau: float = param(5.0, 's', 1e-3, 1e5, 'low-pass time constant of the b estimate')
    advance_observer_bandwidth: float = param(
        0.0, 'rad/s', 0.0, 1e5,
        'observer on the mean measured stroke for the advance (0: deadbeat, backward '
        'difference)')

    def __post_init__(self) -> None:
        validate(self, 'allocation.')


class LoadEstimator:
    """b_hat' = (P A - a v - b_hat)/tau while the machine advances (v > 0; the zone's relief
    may be open: on the machine the zones run in pressure control)."""

    def __init__(self, p: LoadEstimateParams, area: float, dt: float) -> None:
        self.p, self.area, self.k = p, area, dt / (p.tau + dt)
        self.b_hat = p.b_initial

    def update(self, pressure: float, speed: float) -> ZoneLoad:
        """The load model after this sample (a nominal, b estimated)."""
        if speed > 0.0:
            b_obs = pressure * self.area - self.p.a_nominal * speed
            self.b_hat += self.k * (b_obs - self.b_hat)
        return ZoneLoad(a=self.p.a_nominal, b=self.b_hat)


class AllocationEstimator:
    """The allocation's view of the four zones from their sensors: the advance from the mean
    measured stroke (the rotation's shares cancel for a symmetric ring) through an
    alpha-beta observer, and each zone's load estimate."""

    def __init__(self, p: LoadEstimateParams, area: float, dt: float, n_zones: int) -> None:
        self.loads = [LoadEstimator(p, area, dt) for _ in range(n_zones)]
        self.advance = AlphaBetaObserver(p.advance_observer_bandwidth, dt)
        self.speed = 0.0

    def update(self, zones: Sequence[ZoneSensorsData]) -> list[ZoneLoad]:
        """Load models of the zones after this sample."""
        self.speed = float(self.advance.update(sum(z.stroke for z in zones) / len(zones)))
        return [e.update(z.pressure, self.speed)
                for e, z in zip(self.loads, zones, strict=True)]


@dataclasses.dataclass(frozen=True)
class AttitudeStepResult:
    """One step of the attitude controller: moment demands (N m), the four zones' set
    points (None in the ideal-moment mode) and the ControllerState content."""

    moments: tuple[float, float]
    setpoints: list[ZoneSetpointData] | None
    status: ControllerStatus


def attitude_step(att_ctrl: Any, estimator: AllocationEstimator | None,
                  alloc_p: AllocationParams, speed: float, t: float, pitch_d: float,
                  yaw_d: float, pitch: float, yaw: float,
                  zones: Sequence[ZoneSensorsData] | None) -> AttitudeStepResult:
    """The attitude-controller part of one step of
    :func:`tbm_thrust_sim.shield_runner.simulate_shield`, in its order: moments from the
    controller given the guidance system's pitch and yaw (rad); in the zones mode
    (``estimator`` given) the load estimates from the four zones' sensor readings and the
    allocation to zone set points. The ControllerState estimates are the controller's
    followed by the two moments, as the embedded runner writes them.

    The embedded loop and the ROS attitude controller node both call this, so the two paths
    share it by construction.
    """
    moments = att_ctrl.update(t, pitch_d, yaw_d, pitch, yaw)
    saturated = False
    setpoints = None
    if estimator is not None:
        if zones is None:
            raise ValueError('the zones mode needs the four zones\' sensor readings')
        loads = estimator.update(zones)
        alloc = allocate(moments[0], moments[1], speed, loads, alloc_p)
        setpoints = [ZoneSetpointData(speed=v, pressure=p)
                     for v, p in zip(alloc.speeds, alloc.pressures, strict=True)]
        saturated = any(alloc.saturated)
    st = att_ctrl.status()
    status = ControllerStatus(sliding_surface=st.sliding_surface,
                              estimates=(*st.estimates, *moments), saturated=saturated)
    return AttitudeStepResult(moments=(float(moments[0]), float(moments[1])),
                              setpoints=setpoints, status=status)


def allocation_params(overrides: Mapping[str, float], attitude: AttitudeParams,
                      plant: ZoneParams) -> tuple[AllocationParams, LoadEstimateParams]:
    """Validated allocation settings (``--set allocation.<name>``); geometry from the plant."""
    est_names = {f.name for f in dataclasses.fields(LoadEstimateParams)}
    alloc_names = {f.name for f in dataclasses.fields(AllocationParams)} - {'r_z', 'area'}
    unknown = set(overrides) - est_names - alloc_names
    if unknown:
        raise InputError(f'unknown parameter allocation.{sorted(unknown)[0]}; allowed: '
                         + ', '.join(f'allocation.{n}' for n in sorted(est_names | alloc_names)))
    est = with_overrides(LoadEstimateParams(),
                         {k: v for k, v in overrides.items() if k in est_names}, 'allocation.')
    alloc = with_overrides(AllocationParams(r_z=attitude.r_z, area=plant.A),
                           {k: v for k, v in overrides.items() if k in alloc_names},
                           'allocation.')
    return alloc, est


def scenario_defaults(defaults: Sequence[tuple[str, float]], params: Any) -> dict[str, float]:
    """The scenario defaults a controller's parameter set has (the others are not its)."""
    return {k: v for k, v in defaults if hasattr(params, k)}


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
                    t0: float = 0.0, reference: Any = None) -> dict[str, Any]:
    """Run the closed loop of the whole thrust system; returns end-of-run figures and the
    health monitor's summary.

    The controllers read the sensors only (``sensors``, ideal when None; noise from
    ``seed``): the zones' pressure and stroke, the guidance system's pitch and yaw.
    ``observer(t, state, outputs)``, if given, sees every step (soak checks, diagnostics).
    ``health``: the monitor's tolerances, or a monitor built for :func:`shield_model`'s model.
    ``t0`` (s): simulation time of the first step (a drive's later rings; stamps follow it).
    ``reference``, if given, replaces the scenario's attitude set points: each step
    ``reference.setpoint(n, t, state, publish)`` -> (pitch_d, yaw_d), then
    ``reference.feedback(saturated)`` (the steering outer loop, tbm_thrust_sim.drive).
    """
    h = run.control_period
    h_ns = round(h * 1e9)
    model = shield_model(scenario, plant, attitude, run)
    monitor = (health if isinstance(health, HealthMonitor)
               else HealthMonitor(model, list(range(N_ZONES)), sink, params=health))
    zcs = list(zone_controllers)
    alloc_p, est_p = allocation
    estimator = AllocationEstimator(est_p, alloc_p.area, h, N_ZONES)
    bank = SensorBank(sensors or SensorParams(), h, range(N_ZONES), True, seed)
    effort = EffortMeter(N_ZONES, h)
    zones_mode = scenario.actuators == 'zones'
    x = model.initial_state(scenario.pitch[0], scenario.yaw[0])
    duration = run.duration or scenario.duration
    n_steps = round(duration / h)
    dec = run.decimation
    saturations = 0
    events = EventLog(sink, list(range(N_ZONES)))
    t0_ns = round(t0 * 1e9)
    for n in range(n_steps):
        t = t0 + n * h
        grounds = scenario.segment_at(t).grounds
        ys = model.outputs(x, grounds, t)
        if observer is not None:
            observer(t, x, ys)
        att = x.attitude
        bank.read(n, [v for y in ys for v in (float(y.pressure), float(y.stroke))]
                  + [att.pitch, att.yaw])
        sensed = bank.zones()
        guidance = bank.attitude()
        pitch_d, yaw_d = (scenario.attitude_setpoint(t) if reference is None
                          else reference.setpoint(n, t, x, n % dec == 0))
        res = attitude_step(att_ctrl, estimator if zones_mode else None, alloc_p,
                            scenario.speed, t, pitch_d, yaw_d, guidance[0], guidance[1],
                            sensed)
        moments = res.moments
        sps = res.setpoints or [ZoneSetpointData(speed=scenario.speed,
                                                 pressure=scenario.pressure)] * N_ZONES
        saturations += res.status.saturated
        if reference is not None:
            reference.feedback(res.status.saturated)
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
            sink(m.ATTITUDE_MEASURED, m.SHIELD_ATTITUDE, m.shield_attitude(stamp, *guidance),
                 stamp)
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
    if progress is not None:
        progress.done()
    a = x.attitude
    return {'t_end': n_steps * h, 'pitch': a.pitch, 'yaw': a.yaw,
            'strokes': [float(s) for s in model.machine.strokes(x.machine)],
            'allocation_saturated_steps': saturations,
            'rejected_commands': [int(r) for r in x.rejected], 'valve_effort': effort.summary(),
            **events.summary(),
            **monitor.summary()}


def shield_model(scenario: ShieldScenario, plant: ZoneParams, attitude: AttitudeParams,
                 run: RunParams) -> ShieldModel:
    """The plant model :func:`simulate_shield` steps."""
    return ShieldModel(plant, attitude, run.control_period, scenario.uncertain,
                       scenario.actuators, scenario.stroke_init,
                       (scenario.pitch[0], scenario.yaw[0]))
