"""``ros2 run tbm_thrust_sim plant``: the four thrust zones and the shield attitude.

A thin adapter over :class:`tbm_thrust_sim.shield.ShieldModel`. Every control period h it
publishes, stamped with simulation time t = n h: ``/clock`` (lockstep: every step; realtime:
at ``publish_rate``), ``zone_<i>/state`` for the four zones and ``attitude``; then it integrates
over [t, t + h) with the last command of each zone held (``zone_<i>/command``) and, in the
``ideal-moment`` actuator mode, the attitude controller's moments (the last two estimates of
``attitude/controller_state``, where the embedded runner writes them too).

Modes (docs/ROS.md, "Lockstep"):

* ``lockstep`` (default): the plant advances only when every zone in ``zones`` (and, in the
  ideal-moment mode, the attitude controller) has answered with the stamp of the current step.
  Step 0 is published once every expected controller is matched, after ``startup_delay``; it
  is re-sent while nobody has answered it. After that, a missing answer for ``timeout``
  seconds of wall time makes the plant hold the last command, warn and go on.
* ``realtime``: the plant follows the steady wall clock, one step per control period, with
  whatever commands have arrived.

The ground comes from the ``scenario`` parameter (the same name the scenario node uses): its
segments' grounds at t, for every zone (zone scenarios) or per zone (shield scenarios).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tbm_thrust_msgs.msg import ControllerState, ShieldAttitude, ZoneCommand, ZoneState

from tbm_thrust_control.spec import InputError, info, with_overrides
from tbm_thrust_sim import messages as m
from tbm_thrust_sim import scenarios
from tbm_thrust_sim.attitude import AttitudeParams, AttitudeState
from tbm_thrust_sim.events import EventLog
from tbm_thrust_sim.health import HealthMonitor
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.runner import RunParams
from tbm_thrust_sim.shield import N_ZONES, ShieldModel, ShieldState, ZoneBank


class PlantNode(Node):
    """The plant; ``n`` is the current step, ``finished`` true after ``duration``."""

    def __init__(self, *, node_name: str = 'plant', namespace: str = c.NAMESPACE,
                 context: Any = None, parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        names = ', '.join(sorted([*scenarios.SCENARIOS, *scenarios.SHIELD_SCENARIOS]))
        self.scenario = scenarios.get_any(self.declare_parameter(
            'scenario', 'speed-regulation',
            c.descriptor(doc='scenario whose ground (and initial attitude) the plant uses',
                         read_only=True, additional_constraints=f'one of: {names}')).value)
        self.mode = c.check_mode(self.declare_parameter(
            'mode', 'lockstep', c.descriptor(doc='lockstep | realtime', read_only=True,
                                             additional_constraints='lockstep or realtime')
        ).value)
        h = c.declare_control_period(self, 'plant and controller step h')
        rate_info = dataclasses.replace(
            info(RunParams, 'publish_rate'),
            doc='/clock rate in realtime mode (lockstep: every control period)')
        rate = self.declare_parameter('publish_rate', RunParams.publish_rate,
                                      c.descriptor(rate_info)).value
        dur_info = dataclasses.replace(info(RunParams, 'duration'),
                                       doc='simulated time; 0 = the scenario duration')
        duration = self.declare_parameter('duration', 0.0,
                                          c.descriptor(dur_info, read_only=True)).value
        c.check_divides(h, rate, 'publish_rate')
        run = RunParams(control_period=h, publish_rate=rate, duration=duration)
        self.zones = sorted(set(self.declare_parameter(
            'zones', list(range(N_ZONES)),
            c.descriptor(doc='zones whose controllers the lockstep waits for', read_only=True,
                         additional_constraints='subset of 0, 1, 2, 3')).value))
        if any(z not in range(N_ZONES) for z in self.zones):
            raise InputError(f'zones = {self.zones}; allowed: a subset of 0, 1, 2, 3')
        self.timeout = self.declare_parameter(
            'timeout', 1.0, c.descriptor(c.ParamInfo(
                's', 1e-3, 3600.0, 'lockstep: wall time to wait for the controllers before '
                'holding the last command'))).value
        self.startup_delay = self.declare_parameter(
            'startup_delay', 1.0, c.descriptor(c.ParamInfo(
                's', 0.0, 3600.0, 'wall time between the controllers being matched and '
                'step 0 (lets discovery settle in every direction)'), read_only=True)).value
        plant_spec = c.spec_params(ZoneParams(), 'plant')
        att_spec = c.spec_params(AttitudeParams(), 'attitude')
        self.plant = with_overrides(ZoneParams(), c.overrides_of(
            plant_spec, c.declare_spec(self, plant_spec, read_only=True)), 'plant.')
        self.attitude_params = with_overrides(AttitudeParams(), c.overrides_of(
            att_spec, c.declare_spec(self, att_spec, read_only=True)), 'attitude.')

        self.shield = isinstance(self.scenario, scenarios.ShieldScenario)
        self.ideal = self.shield and self.scenario.actuators == 'ideal-moment'
        self.h = run.control_period
        self.h_ns = c.period_ns(self.h)
        self.clock_every = c.check_divides(self.h, rate, 'publish_rate')
        self.n_steps = round((run.duration or self.scenario.duration) / self.h)
        sc = self.scenario
        self.model: ShieldModel | ZoneBank = (
            ShieldModel(self.plant, self.attitude_params, self.h, sc.uncertain, sc.actuators,
                        sc.stroke_init, (sc.pitch[0], sc.yaw[0]))
            if isinstance(sc, scenarios.ShieldScenario)
            else ZoneBank(self.plant, self.h, sc.stroke_init))
        pitch0, yaw0 = ((self.scenario.pitch[0], self.scenario.yaw[0]) if self.shield
                        else (0.0, 0.0))
        self.x = self.model.initial_state(pitch0, yaw0)
        self.n = 0
        self._events_logged = 0
        self.finished = False
        self.started = False
        self.timeouts = 0
        self.u1 = [0.0] * N_ZONES
        self.u2 = [0.0] * N_ZONES
        self.command_stamp = [-1] * N_ZONES
        self.moments = (0.0, 0.0)
        self.lockstep = self.mode == 'lockstep'
        keys = [f'command_{i}' for i in self.zones] + (['moments'] if self.ideal else [])
        self.inputs = c.StepInputs(keys) if keys else None
        self._waiting_since: int | None = None
        self._ready_since: int | None = None
        self._t0: int | None = None
        self._clock_tick: int | None = None

        qos = c.loop_qos()
        self.clock_pub = self.create_publisher(Clock, '/clock', qos)
        self.state_pubs = [self.create_publisher(ZoneState, c.zone_topic(i, 'state'), qos)
                           for i in range(N_ZONES)]
        self.attitude_pub = self.create_publisher(ShieldAttitude, c.relative(m.ATTITUDE), qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, m.DIAGNOSTICS, 10)
        self.events = EventLog(lambda topic, msgtype, values, stamp: self.diag_pub.publish(
            c.diagnostic_array(values)), list(range(N_ZONES)))
        self.health = HealthMonitor(self.model, list(range(N_ZONES)),
                                    lambda topic, msgtype, values, stamp: self.diag_pub.publish(
                                        c.diagnostic_array(values)),
                                    warn=lambda text: self.get_logger().error(text))
        self.command_subs = [
            self.create_subscription(ZoneCommand, c.zone_topic(i, 'command'),
                                     lambda msg, i=i: self._on_command(i, msg), qos)
            for i in range(N_ZONES)]
        self.moment_sub = (self.create_subscription(
            ControllerState, c.relative(m.ATTITUDE_CONTROLLER_STATE), self._on_moments, qos)
            if self.ideal else None)
        self.steady = c.steady_clock()
        period = min(self.h, 0.01) if not self.lockstep else 0.01
        self.timer = self.create_timer(period, self._tick, clock=self.steady)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'{self.mode} plant, scenario {self.scenario.name}, h = {self.h:g} s, '
            f'{self.n_steps} steps; waiting for the controllers of zones {self.zones}'
            + (' and the attitude controller' if self.shield else ''))

    # -- parameters ---------------------------------------------------------------------------

    def _check_parameters(self, params: list[Parameter]) -> Any:
        for p in params:
            if p.name == 'publish_rate':
                try:
                    c.check_divides(self.h, p.value, 'publish_rate')
                except InputError as exc:
                    return c.set_result(False, str(exc))
        return c.set_result(True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        for p in params:
            if p.name == 'publish_rate':
                self.clock_every = c.check_divides(self.h, p.value, 'publish_rate')
            elif p.name == 'timeout':
                self.timeout = p.value

    # -- the loop -----------------------------------------------------------------------------

    def _now(self) -> int:
        return self.steady.now().nanoseconds

    def _grounds_at(self, t: float) -> Any:
        seg = self.scenario.segment_at(t)
        return seg.grounds if self.shield else (seg.ground,) * N_ZONES

    def ready(self) -> list[str]:
        """What the lockstep start still waits for (empty when every endpoint is matched)."""
        missing = [f'zone {i} controller' for i in self.zones
                   if self.state_pubs[i].get_subscription_count() == 0
                   or self.command_subs[i].get_publisher_count() == 0]
        if self.clock_pub.get_subscription_count() == 0:
            missing.append('a /clock subscriber (scenario node)')
        if self.shield and self.attitude_pub.get_subscription_count() == 0:
            missing.append('the attitude controller')
        if self.moment_sub is not None and self.moment_sub.get_publisher_count() == 0:
            missing.append("the attitude controller's moments")
        return missing

    def _publish_step(self) -> None:
        """Outputs at t = n h: /clock, the zones' states, the attitude."""
        t = self.n * self.h
        stamp = self.n * self.h_ns
        ys = self.model.outputs(self.x, self._grounds_at(t), t)
        tick = self.n // self.clock_every  # realtime: the first step of each /clock period
        if self.lockstep or self._clock_tick is None or tick > self._clock_tick:
            self._clock_tick = tick
            sec, nanosec = divmod(stamp, 1_000_000_000)
            self.clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
        for i in range(N_ZONES):
            self.state_pubs[i].publish(c.fill(ZoneState, m.zone_state(stamp, i, ys[i])))
        a = self.x.attitude if isinstance(self.x, ShieldState) else AttitudeState(0.0, 0.0)
        self.attitude_pub.publish(c.fill(ShieldAttitude, m.shield_attitude(
            stamp, a.pitch, a.yaw, a.pitch_rate, a.yaw_rate)))
        self._waiting_since = self._now()

    def _advance(self) -> None:
        """Integrate [t, t + h) with the held commands; publish the next step."""
        t = self.n * self.h
        before, grounds = self.x, self._grounds_at(t)
        moments = self.moments if self.ideal else None
        self.x = self.model.step(self.x, self.u1, self.u2, grounds, t, moments=moments)
        self.health.after_step(t, before, self.x, self.u1, self.u2, grounds, moments,
                               estimate=self.n % self.clock_every == 0)
        if isinstance(self.x, ShieldState) and self.x.last_events:
            self.events.record_step(t + self.h, self.x.last_events,
                                    self.model.machine,  # type: ignore[union-attr]
                                    self.x.machine)
            for ev in self.events.log[self._events_logged:]:
                self.get_logger().warn(f'plant event: {ev}')
            self._events_logged = len(self.events.log)
        self.n += 1
        if self.n >= self.n_steps:
            self.finished = True
            self._waiting_since = None
            self.get_logger().info(f'scenario {self.scenario.name} done at t = '
                                   f'{self.n * self.h:g} s ({self.timeouts} timeouts)')
            return
        if self.lockstep:
            self._publish_step()

    def _on_command(self, i: int, msg: ZoneCommand) -> None:
        s = c.stamp_ns(msg.header)
        if s >= self.command_stamp[i]:
            self.command_stamp[i] = s
            self.u1[i], self.u2[i] = msg.pfcv_input, msg.pprv_input
        self._answer(f'command_{i}', s)

    def _on_moments(self, msg: ControllerState) -> None:
        if len(msg.estimates) < 2:
            self.get_logger().warn('attitude controller_state without moments (estimates '
                                   'must end with M_pitch, M_yaw)', throttle_duration_sec=5.0)
            return
        self.moments = (float(msg.estimates[-2]), float(msg.estimates[-1]))
        self._answer('moments', c.stamp_ns(msg.header))

    def _answer(self, key: str, stamp: int) -> None:
        if (not self.lockstep or self.inputs is None or self.finished
                or self._waiting_since is None or stamp != self.n * self.h_ns):
            return
        if key in self.inputs.keys and self.inputs.add(key, stamp, None) is not None:
            self._advance()

    def _tick(self) -> None:
        if self.finished:
            return
        now = self._now()
        if not self.started:
            self._start(now)
            return
        if not self.lockstep:
            self._realtime(now)
            return
        if self._waiting_since is None or now - self._waiting_since < self.timeout * 1e9:
            if self.inputs is None:  # nothing to wait for: free-running as fast as the timer
                self._advance()
            return
        missing = self.inputs.missing(self.n * self.h_ns) if self.inputs else []
        if self.n == 0:
            self.get_logger().warn(f'no answer to step 0 from {missing}; re-sending it',
                                   throttle_duration_sec=5.0)
            self._publish_step()
            return
        self.timeouts += 1
        self.get_logger().warn(
            f't = {self.n * self.h:g} s: no answer from {missing} within {self.timeout:g} s; '
            f'holding the last command ({self.timeouts} timeouts so far)',
            throttle_duration_sec=2.0)
        if self.inputs is not None:
            self.inputs.done = self.n * self.h_ns  # a late answer for this step is stale
        self._advance()

    def _start(self, now: int) -> None:
        missing = self.ready() if self.lockstep else []
        if missing:
            self._ready_since = None
            self.get_logger().info(f'waiting for {", ".join(missing)}',
                                   throttle_duration_sec=5.0)
            return
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < self.startup_delay * 1e9:
            return
        self.started = True
        self._t0 = now
        self.get_logger().info('starting at t = 0')
        self._publish_step()

    def _realtime(self, now: int) -> None:
        """Catch up with the wall clock (commands held), then publish the newest step."""
        assert self._t0 is not None
        due = min((now - self._t0) // self.h_ns, self.n_steps)
        if due <= self.n:
            return
        while self.n < due and not self.finished:
            self._advance()
        if not self.finished:
            self._publish_step()
            stale = [i for i in self.zones
                     if self.n * self.h_ns - self.command_stamp[i] > self.timeout * 1e9]
            if stale:
                self.get_logger().warn(f'no command from zones {stale} for more than '
                                       f'{self.timeout:g} s; holding the last one',
                                       throttle_duration_sec=5.0)


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = c.create_node(PlantNode, 'plant')
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
