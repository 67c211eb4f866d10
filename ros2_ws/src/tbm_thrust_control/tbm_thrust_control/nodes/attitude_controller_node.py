"""``ros2 run tbm_thrust_control attitude_controller``: shield steering (pitch and yaw).

For each ``attitude/measured`` sample (the guidance system's reading; with
``attitude/setpoint`` and, in the ``zones`` actuator mode, the four ``zone_<i>/sensors`` of
the same stamp in lockstep; the newest ones in realtime) it
steps the attitude controller chosen by ``controller``
(:data:`tbm_thrust_control.registry.ATTITUDE_CONTROLLERS`) and publishes
``attitude/controller_state`` (estimates: the controller's, then M_pitch and M_yaw in N m, as
the embedded runner writes them). In the ``zones`` mode it also turns the moments into the
four zones' set points with the load estimators and the thrust allocation
(``zone_<i>/setpoint``); in the ``ideal-moment`` mode the plant applies the moments directly.

``scenario`` (a shield scenario) gives the advance speed and the actuator mode; the nominal
models are ``attitude.<name>`` and ``plant.<name>``, the allocation ``allocation.<name>``, the
gains ``<controller>.<name>``; ``sensors`` names the plant's sensor preset, whose estimator
settings (rate observer, loop bandwidth, advance observer) are the defaults beneath them, as
in the embedded runner. The models, the allocation and the preset are read-only;
``controller`` and the gains change while running: the node builds the new controller and
hands over at the next step through its ``initialize`` hook (rate observers taken over,
set-point filters seeded, each plane's integrator solved so that the moment is the applied
one) — the same hand-over as ``tbm-sim run --swap T=attitude:CONTROLLER`` (docs/ROS.md).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from tbm_thrust_msgs.msg import (
    AttitudeSetpoint,
    ControllerState,
    ShieldAttitude,
    ZoneSensors,
    ZoneSetpoint,
)

from tbm_thrust_control import messages as m
from tbm_thrust_control import registry, wire
from tbm_thrust_control.allocation import AllocationParams
from tbm_thrust_control.attitude_loop import (
    N_ZONES,
    AllocationEstimator,
    AttitudeReadings,
    LoadEstimateParams,
    allocation_params,
    load_kernels,
    observer_rates,
    scenario_defaults,
)
from tbm_thrust_control.attitude_params import AttitudeParams
from tbm_thrust_control.base import ZoneSensorsData
from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion, FusionParams
from tbm_thrust_control.nodes import common as c
from tbm_thrust_control.nodes.executor import run
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.profiles import MACHINE_PROFILES, SENSOR_PROFILES
from tbm_thrust_control.spec import InputError, with_overrides


class AttitudeControllerNode(Node):
    """The attitude controller and, in the zones mode, the allocation."""

    def __init__(self, *, node_name: str = 'attitude_controller',
                 namespace: str = c.NAMESPACE, context: Any = None,
                 parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        names = ', '.join(sorted(MACHINE_PROFILES))
        scenario_name = self.declare_parameter(
            'scenario', 'attitude-rectification-zones',
            c.descriptor(doc='shield scenario: advance speed and actuator mode',
                         read_only=True, additional_constraints=f'one of: {names}')).value
        if scenario_name not in MACHINE_PROFILES:
            raise InputError(f'scenario = {scenario_name!r}; allowed: {names}')
        self.scenario = MACHINE_PROFILES[scenario_name]
        self.mode = c.check_mode(self.declare_parameter(
            'mode', 'lockstep', c.descriptor(doc='lockstep | realtime', read_only=True,
                                             additional_constraints='lockstep or realtime')
        ).value)
        self.h = c.declare_control_period(self, "controller dt = the plant's control period")
        att_spec = c.spec_params(AttitudeParams(), 'attitude')
        self.attitude_params = with_overrides(AttitudeParams(), c.overrides_of(
            att_spec, c.declare_spec(self, att_spec, read_only=True)), 'attitude.')
        plant_spec = c.spec_params(ZoneParams(), 'plant')
        self.plant = with_overrides(ZoneParams(), c.overrides_of(
            plant_spec, c.declare_spec(self, plant_spec, read_only=True)), 'plant.')
        alloc_spec = (c.spec_params(LoadEstimateParams(), 'allocation')
                      + c.spec_params(AllocationParams(r_z=self.attitude_params.r_z,
                                                       area=self.plant.A),
                                      'allocation', skip=('r_z', 'area')))
        preset_name = self.declare_parameter(
            'sensors', 'ideal', c.descriptor(
                doc="the plant's sensor preset (its estimator settings are the defaults)",
                read_only=True,
                additional_constraints='one of: ' + ', '.join(sorted(SENSOR_PROFILES)))).value
        if preset_name not in SENSOR_PROFILES:
            raise InputError(f'unknown sensor preset {preset_name!r}; allowed: '
                             + ', '.join(sorted(SENSOR_PROFILES)))
        preset = SENSOR_PROFILES[preset_name]
        self.alloc_p, self.est_p = allocation_params({**dict(preset.allocation), **c.overrides_of(
            alloc_spec, c.declare_spec(self, alloc_spec, read_only=True))},
            self.attitude_params, self.plant)
        ctrl_names = ', '.join(sorted(registry.ATTITUDE_CONTROLLERS))
        # every registered controller's gains, the scenario's and the preset's defaults
        # beneath them (a loop designed for the zones), as the embedded runner builds them
        self.own_defaults = {name: scenario_defaults((*self.scenario.attitude_defaults,
                                                      *preset.attitude_controller),
                                                     entry.defaults)
                             for name, entry in registry.ATTITUDE_CONTROLLERS.items()}
        self.gain_specs = {name: c.spec_params(
            with_overrides(entry.defaults, self.own_defaults[name], 'attitude_controller.'),
            c.param_prefix(name)) for name, entry in registry.ATTITUDE_CONTROLLERS.items()}
        self.values: dict[str, float] = {}
        for specs in self.gain_specs.values():
            self.values.update(c.declare_spec(self, specs, read_only=False))
        self.controller_name = self.declare_parameter(
            'controller', 'smc', c.descriptor(
                doc='attitude controller (registry name); changeable while running '
                    '(bumpless hand-over at the next step)',
                additional_constraints=f'one of: {ctrl_names}')).value
        if self.controller_name not in registry.ATTITUDE_CONTROLLERS:
            raise InputError(f'controller = {self.controller_name!r}; allowed: {ctrl_names}')
        for name in registry.ATTITUDE_CONTROLLERS:  # as ros2 param set would: every gain set
            try:
                self._build(name, self.values)
            except InputError as exc:
                raise InputError(f'{c.param_prefix(name)}.* gains: {exc}') from None
        self.controller = self._build(self.controller_name, self.values)
        self._pending: Any = None
        """The incoming controller of a change while running: takes over at the next step."""
        self._last_step: tuple[float, float, float, float, float, tuple[float, float]] | None
        self._last_step = None
        """(t, pitch_d, yaw_d, pitch, yaw, moments) of the last step: the hand-over's start."""
        self.zones_mode = self.scenario.actuators == 'zones'
        self.estimator = (AllocationEstimator(self.est_p, self.alloc_p.area, self.h, N_ZONES)
                          if self.zones_mode else None)
        fusion0 = with_overrides(FusionParams(stroke_max=self.plant.s_max),
                                 dict(preset.fusion), 'fusion.')
        fusion_spec = c.spec_params(fusion0, 'fusion')
        self.fusion_params = with_overrides(fusion0, c.overrides_of(
            fusion_spec, c.declare_spec(self, fusion_spec, read_only=True)), 'fusion.')
        self.fusion = self._fusion()
        self._fix_taken: list[float] = [-math.inf, -math.inf]
        """Stamps (ns) the last guidance fix and inclinometer reading were taken at: a
        reading is fresh when taken after the one before (stamp - age)."""
        load_kernels()  # compiled (or loaded) now, not in the first step or a hand-over

        qos = c.loop_qos()
        self.status_pub = self.create_publisher(
            ControllerState, c.relative(m.ATTITUDE_CONTROLLER_STATE), qos)
        self.setpoint_pubs = ([self.create_publisher(ZoneSetpoint, c.zone_topic(i, 'setpoint'),
                                                     qos) for i in range(N_ZONES)]
                              if self.zones_mode else [])
        self.use_inclinometer = self.fusion is not None and self.fusion_params.inclinometer != 0
        keys = ['attitude', 'setpoint'] + ([f'state_{i}' for i in range(N_ZONES)]
                                           if self.zones_mode else []) + (
            ['inclinometer'] if self.use_inclinometer else [])
        self.inputs = c.StepInputs(keys, lockstep=self.mode == 'lockstep', trigger='attitude')
        # raw CDR in and out (tbm_thrust_control.wire): rclpy's message conversion is the
        # largest cost of a lockstep step
        dec_att = wire.decoder(m.SHIELD_ATTITUDE)
        dec_sp = wire.decoder(m.ATTITUDE_SETPOINT)
        dec_zone = wire.decoder(m.ZONE_SENSORS)
        self._encode_setpoint = wire.encoder(m.ZONE_SETPOINT)
        self._encode_status = wire.encoder(m.CONTROLLER_STATE)
        self.attitude_sub = self.create_subscription(
            ShieldAttitude, c.relative(m.ATTITUDE_MEASURED),
            lambda data: self._on_input('attitude', dec_att(data)), qos, raw=True)
        self.inclinometer_sub = (self.create_subscription(
            ShieldAttitude, c.relative(m.ATTITUDE_INCLINOMETER),
            lambda data: self._on_input('inclinometer', dec_att(data)), qos, raw=True)
            if self.use_inclinometer else None)
        self.estimate_pub = self.create_publisher(ShieldAttitude,
                                                  c.relative(m.ATTITUDE_ESTIMATE), qos)
        self._encode_attitude = wire.encoder(m.SHIELD_ATTITUDE)
        self.setpoint_sub = self.create_subscription(
            AttitudeSetpoint, c.relative(m.ATTITUDE_SETPOINT_TOPIC),
            lambda data: self._on_input('setpoint', dec_sp(data)), qos, raw=True)
        self.state_subs = ([self.create_subscription(
            ZoneSensors, c.zone_topic(i, 'sensors'),
            lambda data, i=i: self._on_input(f'state_{i}', dec_zone(data)), qos, raw=True)
            for i in range(N_ZONES)] if self.zones_mode else [])
        self._last: list[Any] = []
        self.steady = c.steady_clock()
        self.period_watch = c.PeriodWatch(c.period_ns(self.h), realtime=self.mode == 'realtime')
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'{self.controller_name}, scenario {self.scenario.name} '
            f'({self.scenario.actuators}), {self.mode}, dt = {self.h:g} s')

    def _fusion(self) -> AttitudeFusion | None:
        """A fresh fused attitude estimator (zones mode: the jacks' strokes are read)."""
        return (AttitudeFusion(self.fusion_params, self.h, self.attitude_params.r_z)
                if self.zones_mode else None)

    def _fresh(self, k: int, msg: dict[str, Any]) -> bool:
        """Whether reading ``msg`` (0 guidance, 1 inclinometer) was taken after the last."""
        taken = msg['stamp'] - round(msg['age'] * 1e9)
        if taken > self._fix_taken[k]:
            self._fix_taken[k] = taken
            return True
        return False

    def _build(self, name: str, values: dict[str, float]) -> Any:
        """Attitude controller ``name`` with the gains in ``values`` (InputError if invalid)."""
        registry.attitude_entry(name)
        return registry.make_attitude(name, {**self.own_defaults[name],
                                             **c.overrides_of(self.gain_specs[name], values)},
                                      self.h, dataclasses.asdict(self.attitude_params))

    def _check_parameters(self, params: list[Parameter]) -> Any:
        """Reject an unknown controller and gains the controller refuses, with the reason."""
        error = c.controller_change_error(params, self.values, self.controller_name,
                                          self.gain_specs, self._build)
        if error is not None:
            return c.set_result(False, error)
        return c.set_result(True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        """A new controller (name or gains of the active one): handed over at the next step
        (``initialize``: rate observers, set-point filters, integrators seeded so that its
        first moments continue the applied ones); before the first step it simply starts."""
        rebuild = False
        for p in params:
            if p.name == 'controller' and p.value != self.controller_name:
                self.controller_name = p.value
                rebuild = True
            elif p.name in self.values and self.values[p.name] != float(p.value):
                self.values[p.name] = float(p.value)
                rebuild = rebuild or any(s.name == p.name
                                         for s in self.gain_specs[self.controller_name])
        if not rebuild:
            return
        if self._last_step is not None:
            self._pending = self._build(self.controller_name, self.values)
            self.get_logger().info(f'hands over to {self.controller_name} at the next step '
                                   '(bumpless)')
        else:
            self.controller = self._build(self.controller_name, self.values)
            self.get_logger().info(f'{self.controller_name} starts with the next step')

    def _restart(self, why: str) -> None:
        """Fresh controller, load estimators and inputs (a new run of the plant)."""
        self.controller = self._build(self.controller_name, self.values)
        self._pending = None
        self._last_step = None
        self.estimator = (AllocationEstimator(self.est_p, self.alloc_p.area, self.h, N_ZONES)
                          if self.zones_mode else None)
        self.fusion = self._fusion()
        self._fix_taken = [-math.inf, -math.inf]
        self.inputs = c.StepInputs(self.inputs.keys, lockstep=self.mode == 'lockstep',
                                   trigger='attitude')
        self._last = []
        self.get_logger().info(f'{why}; restarting {self.controller_name}')

    def _on_input(self, key: str, msg: dict[str, Any]) -> None:
        stamp = msg['stamp']
        if key == 'attitude':
            done = self.inputs.done
            if done is not None and stamp < done:
                self._restart(f'time went back to {stamp * 1e-9:g} s (a new run)')
            elif self.inputs.lockstep and stamp == done:
                for out in self._last:  # the plant re-sent a step we answered: again
                    out[0].publish(out[1])
                return
        step = self.inputs.add(key, stamp, msg)
        if step is not None:
            self._step(*step)

    def _step(self, stamp: int, inputs: dict[str, Any]) -> None:
        for text in self.period_watch.observe(stamp, self.steady.now().nanoseconds):
            self.get_logger().warn(text)
        sp = inputs['setpoint']
        zones = ([ZoneSensorsData(pressure=inputs[f'state_{i}']['pressure'],
                                  stroke=inputs[f'state_{i}']['stroke'])
                  for i in range(N_ZONES)] if self.zones_mode else None)
        att = inputs['attitude']
        t = c.sim_time(stamp, self.h)
        if self._pending is not None and self._last_step is not None:
            self._pending.initialize(*self._last_step, previous=self.controller)
            self.controller, self._pending = self._pending, None
        readings = None
        if self.fusion is not None:
            incl = inputs.get('inclinometer')
            readings = AttitudeReadings(
                att['pitch'], att['yaw'], att['age'], self._fresh(0, att),
                incl['pitch'] if incl is not None else math.nan,
                incl is not None and self._fresh(1, incl))
        res = c.attitude_step(self.controller, self.estimator, self.alloc_p,
                              self.scenario.speed, t, sp['pitch'], sp['yaw'], att['pitch'],
                              att['yaw'], zones, self.fusion, readings)
        self._last_step = (t, sp['pitch'], sp['yaw'], *res.attitude, res.moments)
        out: list[Any] = []
        if res.setpoints is not None:
            for i, zsp in enumerate(res.setpoints):
                out.append((self.setpoint_pubs[i],
                            self._encode_setpoint(m.zone_setpoint(stamp, i, zsp))))
        out.append((self.estimate_pub, self._encode_attitude(m.shield_attitude(
            stamp, *res.attitude, *observer_rates(self.controller)))))
        out.append((self.status_pub, self._encode_status(m.controller_state(
            stamp, m.ATTITUDE_CONTROLLER_ID, self.controller.name, res.status))))
        for pub, msg in out:
            pub.publish(msg)
        self._last = out


def main(args: list[str] | None = None) -> None:
    run(AttitudeControllerNode, 'attitude_controller', args)


if __name__ == '__main__':
    main()
