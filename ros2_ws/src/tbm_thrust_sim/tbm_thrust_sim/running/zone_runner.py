"""Embedded runner: plant and zone controller in one process at a fixed control period.

Per control step n (t = n h): the zone's sensor readings at t (tbm_thrust_sim.plant.sensors) and
the scenario's set point go to the controller, whose command is held over [t, t + h) while
the plant integrates — the same sample-and-hold order as a lockstep ROS run. Every
``publish_rate`` tick the five zone topics (state, sensors, setpoint, command,
controller_state; docs/INTERFACE.md) go to a sink, normally the MCAP bag.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any, TextIO

import numpy as np

from tbm_thrust_control import messages as m
from tbm_thrust_control import registry
from tbm_thrust_control.base import (
    ControllerStatus,
    GuardedController,
    ZoneCommandData,
    ZoneController,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError, param, validate
from tbm_thrust_sim.plant.health import HealthMonitor, HealthParams, HealthViolationError
from tbm_thrust_sim.plant.sensors import SensorBank, SensorParams
from tbm_thrust_sim.plant.zone import ZoneModel, ZoneOutputs, ZoneState, initial_state
from tbm_thrust_sim.running import zone_compiled
from tbm_thrust_sim.running.effort import EffortMeter
from tbm_thrust_sim.running.record_blocks import BlockWriter
from tbm_thrust_sim.scenarios.catalog import Scenario


@dataclasses.dataclass(frozen=True)
class RunParams:
    """Runner settings (``--set run.<name>=...``)."""

    control_period: float = param(1e-3, 's', 1e-5, 0.1, 'plant/controller step h')
    publish_rate: float = param(100.0, 'Hz', 0.1, 1e5,
                                'rate of every recorded topic (divides 1/h)')
    duration: float = param(0.0, 's', 0.0, 1e7,
                            'simulated time; 0 = the scenario duration')
    zone_id: float = param(0, '1', 0, 3, 'zone simulated (0 top, 1 right, 2 bottom, 3 left)')
    compiled: float = param(1, '1', 0, 1,
                            '1: the compiled loop where the controller has kernels (the same '
                            'bits), 0: the Python loop')

    def __post_init__(self) -> None:
        validate(self, 'run.')
        ratio = 1.0 / (self.publish_rate * self.control_period)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise InputError(f'run.publish_rate = {self.publish_rate:g} Hz must divide the '
                             f'control rate {1 / self.control_period:g} Hz into whole steps')
        if self.zone_id != int(self.zone_id):
            raise InputError(f'run.zone_id = {self.zone_id:g} must be one of 0, 1, 2, 3')

    @property
    def decimation(self) -> int:
        """Control steps per published sample."""
        return round(1.0 / (self.publish_rate * self.control_period))


Sink = Callable[[str, str, dict, int], None]
"""(topic, message type, message dict, stamp ns) -> None."""


def publish_zone(sink: Sink, stamp_ns: int, zone_id: int, y: ZoneOutputs,
                 sensed: ZoneSensorsData, sp: ZoneSetpointData, cmd: ZoneCommandData,
                 controller: str, st: ControllerStatus) -> None:
    """The five zone topics of one sample (truth, sensors, set point, command, status)."""
    sink(m.zone_topic(zone_id, 'state'), m.ZONE_STATE, m.zone_state(stamp_ns, zone_id, y),
         stamp_ns)
    sink(m.zone_topic(zone_id, 'sensors'), m.ZONE_SENSORS,
         m.zone_sensors(stamp_ns, zone_id, sensed), stamp_ns)
    sink(m.zone_topic(zone_id, 'setpoint'), m.ZONE_SETPOINT,
         m.zone_setpoint(stamp_ns, zone_id, sp), stamp_ns)
    sink(m.zone_topic(zone_id, 'command'), m.ZONE_COMMAND,
         m.zone_command(stamp_ns, zone_id, cmd), stamp_ns)
    sink(m.zone_topic(zone_id, 'controller_state'), m.CONTROLLER_STATE,
         m.controller_state(stamp_ns, zone_id, controller, st), stamp_ns)


class Progress:
    """A throttled progress line on stderr ('\\r' on a terminal, a line every 5 s otherwise)."""

    def __init__(self, label: str, total: float, stream: TextIO | None = None,
                 after: float = 2.0) -> None:
        self.label, self.total = label, total
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.monotonic()
        self.after = after
        self.last = self.start
        self.tty = self.stream.isatty()
        self.shown = False

    def update(self, t: float) -> None:
        """Report simulated time t if enough wall time has passed."""
        now = time.monotonic()
        if now - self.start < self.after or now - self.last < (0.5 if self.tty else 5.0):
            return
        self.last = now
        rtf = t / max(now - self.start, 1e-9)
        text = (f'{self.label}: t = {t:7.1f} / {self.total:.1f} s '
                f'({100 * t / self.total:3.0f} %), {rtf:5.1f}x real time')
        self.stream.write(('\r' + text) if self.tty else text + '\n')
        self.stream.flush()
        self.shown = True

    def done(self) -> None:
        """End the progress line."""
        if self.shown and self.tty:
            self.stream.write('\n')
            self.stream.flush()
        self.shown = False


def simulate(scenario: Scenario, controller: ZoneController, plant: ZoneParams,
             run: RunParams, sink: Sink, progress: Progress | None = None,
             sensors: SensorParams | None = None, seed: int | None = None,
             health: HealthParams | HealthMonitor | None = None,
             blocks: BlockWriter | None = None) -> dict[str, Any]:
    """Run the closed loop of one zone; returns a few end-of-run figures (SI) and the
    health monitor's summary (``health``: its tolerances, or a monitor built for this run's
    model by :func:`zone_model`). ``blocks``: where the compiled loop writes its samples a
    block at a time (a BagWriter's ``write_blocks``; else one message dict at a time to
    ``sink``), the same bytes either way.

    The controller reads the zone's sensors (``sensors``, ideal when None; noise from
    ``seed``), never the plant's state."""
    h = run.control_period
    h_ns = round(h * 1e9)
    zone_id = int(run.zone_id)
    duration = run.duration or scenario.duration
    n_steps = round(duration / h)
    model = zone_model(plant, run)
    monitor = (health if isinstance(health, HealthMonitor)
               else HealthMonitor(model, [zone_id], sink, params=health))
    x = initial_state(plant, stroke=scenario.stroke_init)
    dec = run.decimation
    bank = SensorBank(sensors or SensorParams(), h, [zone_id], False, seed)
    effort = EffortMeter(1, h)
    loop: zone_compiled.CompiledZoneRun | None = None
    try:
        if run.compiled and zone_compiled.compilable(controller):
            assert isinstance(controller, GuardedController)
            loop = zone_compiled.CompiledZoneRun(scenario, controller, model, x, bank, effort,
                                                 monitor, h, dec)

            def publish(rows: np.ndarray, loop: zone_compiled.CompiledZoneRun) -> None:
                zone_compiled.record_rows(blocks if blocks is not None else sink, rows, h_ns,
                                          zone_id, controller.name, loop.law)

            x = loop.run(0, n_steps, publish,
                         progress.update if progress is not None else None)
        else:
            x = _python_loop(scenario, controller, model, x, bank, effort, monitor, sink,
                             progress, n_steps, h, dec, zone_id)
    except (KeyboardInterrupt, HealthViolationError) as exc:  # the state where it stopped
        now = loop.state() if loop is not None else monitor.last
        if isinstance(now, ZoneState):
            final = _final(now, monitor.t_checked, effort, monitor)
            exc.final_state = final  # type: ignore[union-attr]
        raise
    if progress is not None:
        progress.done()
    return _final(x, n_steps * h, effort, monitor)


def _final(x: ZoneState, t_end: float, effort: EffortMeter,
           monitor: HealthMonitor) -> dict[str, Any]:
    """run.json's ``final_state`` of a zone run: the state x at t_end (s), SI."""
    return {'t_end': t_end, 'pressure': float(x.P), 'speed': float(x.v),
            'stroke': float(x.stroke), 'rejected_commands': float(x.rejected),
            'valve_effort': effort.summary()[0],
            **monitor.summary()}


def _python_loop(scenario: Scenario, controller: ZoneController, model: ZoneModel,
                 x: ZoneState, bank: SensorBank, effort: EffortMeter, monitor: HealthMonitor,
                 sink: Sink, progress: Progress | None, n_steps: int, h: float, dec: int,
                 zone_id: int) -> ZoneState:
    """The loop of :func:`simulate` in Python, one object call per step."""
    h_ns = round(h * 1e9)
    for n in range(n_steps):
        t = n * h
        seg = scenario.segment_at(t)
        y = model.outputs(x, seg.ground, t)
        bank.read(n, (float(y.pressure), float(y.stroke)))
        sensed = bank.zones()[0]
        sp = ZoneSetpointData(speed=seg.speed, pressure=seg.pressure)
        cmd = controller.update(t, sp, sensed)
        effort.add((cmd,))
        if n % dec == 0:
            publish_zone(sink, n * h_ns, zone_id, y, sensed, sp, cmd, controller.name,
                         controller.status())
            if progress is not None:
                progress.update(t)
        x_next = model.step(x, cmd.pfcv_input, cmd.pprv_input, seg.ground, t)
        monitor.after_step(t, x, x_next, cmd.pfcv_input, cmd.pprv_input, seg.ground,
                           estimate=n % dec == 0)
        x = x_next
    return x


def zone_model(plant: ZoneParams, run: RunParams) -> ZoneModel:
    """The plant model :func:`simulate` steps."""
    return ZoneModel(plant, run.control_period)


def build_controller(name: str, overrides: Mapping[str, float], nominal: ZoneParams,
                     run: RunParams) -> ZoneController:
    """Controller ``name`` from the registry, given its nominal model of the zone (the
    plant's values unless the user set ``nominal.<name>``)."""
    return registry.make(name, overrides, run.control_period, dataclasses.asdict(nominal))
