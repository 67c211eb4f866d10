"""``ros2 run tbm_thrust_control zone_controller [ZONE_ID]``: one zone's speed-pressure controller.

For each ``zone_<i>/sensors`` (the zone's pressure and stroke readings — never the plant's
``zone_<i>/state``, which is the truth for analysis) it steps the controller chosen by the
``controller`` parameter (any name of :data:`tbm_thrust_control.registry.ZONE_CONTROLLERS`)
with those readings and the zone's set point (``zone_<i>/setpoint``) and publishes
``zone_<i>/command`` and ``zone_<i>/controller_state`` with the readings' stamp. In
``lockstep`` mode the set point must carry the same stamp as the readings (the scenario node or
the attitude controller publishes one per step); in ``realtime`` mode the newest set point is
used. Below, "state" means the readings message that clocks the controller.

Parameters: ``zone_id`` (the node is named ``zone_controller_<i>`` when the id is given on the
command line), ``controller``, ``idle_time``, every registered controller's gains as
``<controller>.<name>`` (``pid_paper.speed_kp`` for ``pid-paper``), the nominal plant model
``plant.<name>`` for model-based controllers, ``control_period`` (the controller's dt, equal to
the plant's) and ``mode``.

``controller`` (and the active controller's gains) can be changed with ``ros2 param set``
at any time. While states arrive the change takes effect at the next step, bumplessly: the
new controller instance is initialised with the last step's set point, readings and applied
command (``initialize``, tbm_thrust_control.base) — the same hand-over as ``tbm-sim run
--swap`` (docs/ROS.md, "Changing the controller while running"). While the loop is idle
(before the first state, or no state for ``idle_time`` seconds) the next run starts with the
new controller. Unknown names and invalid gains are rejected with a reason. A state stamped
earlier than the last one (a new run of the plant) restarts the
controller from its initial state.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from tbm_thrust_msgs.msg import ControllerState, ZoneCommand, ZoneSensors, ZoneSetpoint

from tbm_thrust_control import messages as m
from tbm_thrust_control import registry, swap, wire
from tbm_thrust_control.attitude_loop import scenario_defaults
from tbm_thrust_control.base import (
    ZoneCommandData,
    ZoneController,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_control.nodes import common as c
from tbm_thrust_control.nodes.executor import run
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.profiles import MACHINE_PROFILES
from tbm_thrust_control.spec import InputError, with_overrides


class ZoneControllerNode(Node):
    """Controller of zone ``zone_id``; ``controller`` is the active controller object."""

    def __init__(self, zone_id: int | None = None, *, node_name: str | None = None,
                 namespace: str = c.NAMESPACE, context: Any = None,
                 parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        overrides = list(parameter_overrides or [])
        if zone_id is not None:
            overrides = [p for p in overrides if p.name != 'zone_id']
            overrides.append(Parameter('zone_id', value=int(zone_id)))
        if node_name is None:
            node_name = 'zone_controller' if zone_id is None else f'zone_controller_{zone_id}'
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=overrides, cli_args=cli_args)
        self.zone_id = int(self.declare_parameter(
            'zone_id', 0, c.descriptor(doc='zone: 0 top, 1 right, 2 bottom, 3 left',
                                       read_only=True, integer_range=(0, 3))).value)
        self.mode = c.check_mode(self.declare_parameter(
            'mode', 'lockstep', c.descriptor(doc='lockstep | realtime', read_only=True,
                                             additional_constraints='lockstep or realtime')
        ).value)
        self.h = c.declare_control_period(self, "controller dt = the plant's control period")
        self.h_ns = c.period_ns(self.h)
        self.idle_time = self.declare_parameter(
            'idle_time', 2.0, c.descriptor(c.ParamInfo(
                's', 0.1, 3600.0, 'wall time without states after which the loop counts as '
                'idle and the controller may be changed; changeable only while idle'))).value
        shield_names = ', '.join(sorted(MACHINE_PROFILES))
        scenario_name = self.declare_parameter(
            'scenario', '', c.descriptor(
                doc="a shield scenario whose zone-controller defaults apply (the zones' part "
                    "in the machine's cascade); '' for a zone scenario", read_only=True,
                additional_constraints=f"'' or one of: {shield_names}")).value
        if scenario_name and scenario_name not in MACHINE_PROFILES:
            raise InputError(f"scenario = {scenario_name!r}; allowed: '' or {shield_names}")
        defaults = (MACHINE_PROFILES[scenario_name].zone_defaults
                    if scenario_name else ())
        self.scenario_defaults = {name: scenario_defaults(defaults, entry.defaults)
                                  for name, entry in registry.ZONE_CONTROLLERS.items()}
        self.gain_specs = {name: c.spec_params(
            with_overrides(entry.defaults, self.scenario_defaults[name], 'controller.'),
            c.param_prefix(name)) for name, entry in registry.ZONE_CONTROLLERS.items()}
        self.values: dict[str, float] = {}
        for specs in self.gain_specs.values():
            self.values.update(c.declare_spec(self, specs, read_only=False))
        plant_spec = c.spec_params(ZoneParams(), 'plant')
        self.plant = with_overrides(ZoneParams(), c.overrides_of(
            plant_spec, c.declare_spec(self, plant_spec, read_only=True)), 'plant.')
        names = ', '.join(sorted(registry.ZONE_CONTROLLERS))
        self.controller_name = self.declare_parameter(
            'controller', 'pid', c.descriptor(
                doc='zone controller (registry name); changeable while the loop is idle',
                additional_constraints=f'one of: {names}')).value
        self.controller: ZoneController = self._build(self.controller_name, self.values)
        for name in registry.ZONE_CONTROLLERS:  # as ros2 param set would: every gain set
            try:
                self._build(name, self.values)
            except InputError as exc:
                raise InputError(f'{c.param_prefix(name)}.* gains: {exc}') from None
        self.steady = c.steady_clock()
        self._last_state_time: int | None = None

        qos = c.loop_qos()
        i = self.zone_id
        self.command_pub = self.create_publisher(ZoneCommand, c.zone_topic(i, 'command'), qos)
        self.status_pub = self.create_publisher(ControllerState,
                                                c.zone_topic(i, 'controller_state'), qos)
        self.inputs = c.StepInputs(('state', 'setpoint'), lockstep=self.mode == 'lockstep',
                                   trigger='state')
        # raw CDR in and out (tbm_thrust_control.wire): rclpy's message conversion is the
        # largest cost of a lockstep step
        self._sensors = wire.decoder(m.ZONE_SENSORS)
        self._setpoint = wire.decoder(m.ZONE_SETPOINT)
        self._command = wire.encoder(m.ZONE_COMMAND)
        self._status = wire.encoder(m.CONTROLLER_STATE)
        self.state_sub = self.create_subscription(
            ZoneSensors, c.zone_topic(i, 'sensors'), self._on_sensors, qos, raw=True)
        self.setpoint_sub = self.create_subscription(
            ZoneSetpoint, c.zone_topic(i, 'setpoint'), self._on_setpoint, qos, raw=True)
        self._last: tuple[bytes, bytes] | None = None
        self._last_step: tuple[float, ZoneSetpointData, Any, ZoneCommandData] | None = None
        """(t, set point, readings, command) of the last step: what a hand-over starts from."""
        self._pending: ZoneController | None = None
        """The incoming controller of a change while running: takes over at the next step."""
        self._last_change: tuple[float, float] | None = None
        """|change| of the (PFCV, PPRV) command at the last step (the hand-over's report)."""
        self.period_watch = c.PeriodWatch(self.h_ns, realtime=self.mode == 'realtime')
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(f'zone {i}: {self.controller_name}, {self.mode}, '
                               f'dt = {self.h:g} s')

    # -- controllers and parameters -----------------------------------------------------------

    def _build(self, name: str, values: dict[str, float]) -> ZoneController:
        """Controller ``name`` with the gains in ``values`` (InputError if invalid)."""
        registry.get(name)
        return registry.make(name, {**self.scenario_defaults[name],
                                    **c.overrides_of(self.gain_specs[name], values)}, self.h,
                             dataclasses.asdict(self.plant))

    def running(self) -> bool:
        """States are arriving: one came less than ``idle_time`` seconds (wall) ago."""
        return (self._last_state_time is not None and
                self.steady.now().nanoseconds - self._last_state_time < self.idle_time * 1e9)

    def _check_parameters(self, params: list[Parameter]) -> Any:
        """Reject an unknown controller, gains the controller refuses, and an ``idle_time``
        change while the loop runs, each with the reason."""
        error = c.controller_change_error(params, self.values, self.controller_name,
                                          self.gain_specs, self._build)
        if error is not None:
            return c.set_result(False, error)
        if self.running() and any(p.name == 'idle_time' and p.value != self.idle_time
                                  for p in params):
            return c.set_result(False, (
                f'zone {self.zone_id} is under control by {self.controller_name}: idle_time '
                'decides when the controller may change, so it changes only while the loop is '
                f'idle (no state for {self.idle_time:g} s)'))
        return c.set_result(True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        rebuild = False
        for p in params:
            if p.name == 'controller' and p.value != self.controller_name:
                self.controller_name = p.value
                rebuild = True
            elif p.name in self.values:
                if self.values[p.name] != float(p.value):
                    self.values[p.name] = float(p.value)
                    rebuild = rebuild or any(s.name == p.name
                                             for s in self.gain_specs[self.controller_name])
            elif p.name == 'idle_time':
                self.idle_time = p.value
        if rebuild and self.running() and self._last_step is not None:
            self._pending = self._build(self.controller_name, self.values)
            self.get_logger().info(f'zone {self.zone_id}: hands over to '
                                   f'{self.controller_name} at the next step')
        elif rebuild:
            self._restart(f'controller {self.controller_name}')

    def _restart(self, why: str) -> None:
        """A fresh controller (current name and gains) and empty inputs for the next run."""
        self.controller = self._build(self.controller_name, self.values)
        self.inputs = c.StepInputs(('state', 'setpoint'), lockstep=self.mode == 'lockstep',
                                   trigger='state')
        self._last = None
        self._last_step = None
        self._pending = None
        self._last_change = None
        self.period_watch = c.PeriodWatch(self.h_ns, realtime=self.mode == 'realtime')
        self.get_logger().info(f'zone {self.zone_id}: {why}; starts with the next state')

    # -- the loop -----------------------------------------------------------------------------

    def _on_sensors(self, data: bytes) -> None:
        v = self._sensors(data)
        self._on_input('state', v['stamp'], ZoneSensorsData(pressure=v['pressure'],
                                                            stroke=v['stroke']))

    def _on_setpoint(self, data: bytes) -> None:
        v = self._setpoint(data)
        self._on_input('setpoint', v['stamp'], ZoneSetpointData(speed=v['speed'],
                                                                pressure=v['pressure']))

    def _on_input(self, key: str, stamp: int, value: Any) -> None:
        if key == 'state':
            self._last_state_time = self.steady.now().nanoseconds
            done = self.inputs.done
            if done is not None and stamp < done:
                self._restart(f'time went back to {stamp * 1e-9:g} s (a new run)')
            elif self.inputs.lockstep and stamp == done:
                if self._last is not None:  # the plant re-sent a step we answered: again
                    self.command_pub.publish(self._last[0])
                    self.status_pub.publish(self._last[1])
                return
        step = self.inputs.add(key, stamp, value)
        if step is not None:
            self._step(step[0], step[1]['state'], step[1]['setpoint'])

    def _step(self, stamp: int, y: Any, sp: ZoneSetpointData) -> None:
        for text in self.period_watch.observe(stamp, self.steady.now().nanoseconds):
            self.get_logger().warn(f'zone {self.zone_id}: {text}')
        t = c.sim_time(stamp, self.h)
        last = self._last_step
        handed_over = self._pending is not None and last is not None
        if self._pending is not None and last is not None:
            self._pending.initialize(*last, previous=self.controller)
            self.controller, self._pending = self._pending, None
        cmd = self.controller.update(t, sp, y)
        if last is not None:
            if handed_over:  # what the hand-over did, measured
                self.get_logger().info(swap.handover_report(
                    self.zone_id, self.controller.name, t, last[3], cmd, self._last_change))
            self._last_change = (abs(cmd.pfcv_input - last[3].pfcv_input),
                                 abs(cmd.pprv_input - last[3].pprv_input))
        self._last_step = (t, sp, y, cmd)
        command = self._command(m.zone_command(stamp, self.zone_id, cmd))
        status = self._status(m.controller_state(
            stamp, self.zone_id, self.controller.name, self.controller.status()))
        self.command_pub.publish(command)
        self.status_pub.publish(status)
        self._last = (command, status)


def main(args: list[str] | None = None) -> None:
    def make() -> ZoneControllerNode:
        argv = c.non_ros_args(args)
        if len(argv) > 1 or (argv and argv[0] not in ('0', '1', '2', '3')):
            raise InputError(f'usage: zone_controller [ZONE_ID]; ZONE_ID one of 0, 1, 2, 3, '
                             f'got {" ".join(argv)!r}')
        return ZoneControllerNode(int(argv[0]) if argv else None)

    run(make, 'zone_controller', args)


if __name__ == '__main__':
    main()
