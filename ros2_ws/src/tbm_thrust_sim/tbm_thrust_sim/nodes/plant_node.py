"""``ros2 run tbm_thrust_sim plant``: the four thrust zones and the shield attitude.

A thin adapter over :class:`tbm_thrust_sim.plant.shield.ShieldModel`. Every control period h it
publishes, stamped with simulation time t = n h: ``clock`` (the machine's own, /tbm/clock;
also the global ``/clock`` with ``global_clock``; lockstep: every step; realtime: at
``publish_rate``), for the four zones ``zone_<i>/state`` (the truth) and ``zone_<i>/sensors``
(what the controllers read: the sensor models of ``sensors``, ``sensors.*``, ``seed``), and
``attitude`` (truth) and ``attitude/measured`` (the guidance system); then it integrates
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

Faults (docs/ROS.md, "Faults and misuse"): a command is applied only as
:class:`tbm_thrust_sim.nodes.common.CommandGate` allows (the step it answers, the zone it names,
clamped into [0, 1]); every other one is counted per message in ``ZoneState.rejected_commands``,
logged (at most every 5 s per zone and reason) and reported on ``/diagnostics``. A second
publisher in a role of the loop (another plant, two controllers of a zone, two set-point
sources) keeps the lockstep from starting, or pauses it, until it is gone.

The ground comes from the ``scenario`` parameter (the same name the scenario node uses): its
segments' grounds at t, for every zone (zone scenarios) or per zone (shield scenarios).
"""

from __future__ import annotations

import math
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tbm_thrust_msgs.msg import (
    ControllerState,
    ShieldAttitude,
    ZoneCommand,
    ZoneSensors,
    ZoneState,
)

from tbm_thrust_control import messages as m
from tbm_thrust_control import wire
from tbm_thrust_control.nodes.executor import spin
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.nodes import plant_params, timing
from tbm_thrust_sim.nodes.plant_graph import LoopGraphWatch
from tbm_thrust_sim.plant.attitude import AttitudeState
from tbm_thrust_sim.plant.events import EventLog
from tbm_thrust_sim.plant.health import HealthMonitor
from tbm_thrust_sim.plant.sensors import SensorBank, inclinometer_truth
from tbm_thrust_sim.plant.shield import N_ZONES, ShieldModel, ShieldState, ZoneBank
from tbm_thrust_sim.scenarios import catalog as scenarios


class PlantNode(LoopGraphWatch, Node):
    """The plant; ``n`` is the current step, ``finished`` true after ``duration``."""

    def __init__(self, *, node_name: str = 'plant', namespace: str = c.NAMESPACE,
                 context: Any = None, parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        cfg = plant_params.declare(self)
        self.scenario, self.mode, self.zones = cfg.scenario, cfg.mode, cfg.zones
        self.exit_when_done, self.global_clock = cfg.exit_when_done, cfg.global_clock
        self.timeout, self.startup_delay = cfg.timeout, cfg.startup_delay
        self.plant, self.attitude_params = cfg.plant, cfg.attitude_params
        self.sensor_params = cfg.sensor_params
        run, rate, seed = cfg.run, cfg.rate, cfg.seed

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
        self.sensors = SensorBank(self.sensor_params, self.h, range(N_ZONES), True, seed)
        self.n = 0
        self._events_logged = 0
        self.finished = False
        self.started = False
        self.timeouts = 0
        self.u1 = [0.0] * N_ZONES
        self.u2 = [0.0] * N_ZONES
        self.command_stamp = [-1] * N_ZONES
        self.gates = [c.CommandGate(i, i in self.zones, self.mode == 'lockstep')
                      for i in range(N_ZONES)]
        self.ambiguous = ''
        """Why the lockstep is paused (two publishers in one role), '' when it is not."""
        self._throttle = c.Throttle(5_000_000_000)
        self._diag_due = False
        self._next_graph_check = 0
        self.missing_answers: list[str] = []
        """Who the last timed-out step waited for (as the warning names them)."""
        self.moments = (0.0, 0.0)
        self.lockstep = self.mode == 'lockstep'
        if not self.lockstep:  # compile/load the kernels now, not in the first deadline
            self.model.outputs(self.x, self._grounds_at(0.0), 0.0)
            self.model.step(self.x, self.u1, self.u2, self._grounds_at(0.0), 0.0,
                            moments=(0.0, 0.0) if self.ideal else None)
        self.realtime_stats = timing.RealtimeStats(self.h_ns)
        """Realtime mode: deadline misses and latency histograms (logged at the end and on
        /diagnostics, ``<ns>/plant/realtime``)."""
        keys = [f'command_{i}' for i in self.zones] + (['moments'] if self.ideal else [])
        self.inputs = c.StepInputs(keys) if keys else None
        self._waiting_since: int | None = None
        self._ready_since: int | None = None
        self._t0: int | None = None
        self._clock_tick: int | None = None

        qos = c.loop_qos()
        self.clock_pub = self.create_publisher(Clock, c.CLOCK, qos)
        self.global_clock_pub = (self.create_publisher(Clock, '/clock', qos)
                                 if self.global_clock else None)
        self.state_pubs = [self.create_publisher(ZoneState, c.zone_topic(i, 'state'), qos)
                           for i in range(N_ZONES)]
        self.sensor_pubs = [self.create_publisher(ZoneSensors, c.zone_topic(i, 'sensors'),
                                                  qos) for i in range(N_ZONES)]
        self.attitude_pub = self.create_publisher(ShieldAttitude, c.relative(m.ATTITUDE), qos)
        self.measured_pub = self.create_publisher(ShieldAttitude,
                                                  c.relative(m.ATTITUDE_MEASURED), qos)
        self.inclinometer_pub = (self.create_publisher(
            ShieldAttitude, c.relative(m.ATTITUDE_INCLINOMETER), qos)
            if self.sensors.inclinometer else None)
        self._incl_n, self._prev_rate, self._incl_truth = -1, 0.0, 0.0
        self.diag_pub = self.create_publisher(DiagnosticArray, m.DIAGNOSTICS, 10)
        self.events = EventLog(lambda topic, msgtype, values, stamp: self.diag_pub.publish(
            c.diagnostic_array(values)), list(range(N_ZONES)))
        self.health = HealthMonitor(self.model, list(range(N_ZONES)),
                                    lambda topic, msgtype, values, stamp: self.diag_pub.publish(
                                        c.diagnostic_array(values)),
                                    warn=lambda text: self.get_logger().error(text))
        # raw CDR in and out (tbm_thrust_control.wire): rclpy's message conversion is the
        # largest cost of a lockstep step
        self._encode_state = wire.encoder(m.ZONE_STATE)
        self._encode_sensors = wire.encoder(m.ZONE_SENSORS)
        self._encode_attitude = wire.encoder(m.SHIELD_ATTITUDE)
        decode_command = wire.decoder(m.ZONE_COMMAND)
        decode_status = wire.decoder(m.CONTROLLER_STATE)
        self.command_subs = [
            self.create_subscription(ZoneCommand, c.zone_topic(i, 'command'),
                                     lambda data, i=i: self._on_command(i, decode_command(data)),
                                     qos, raw=True)
            for i in range(N_ZONES)]
        self.moment_sub = (self.create_subscription(
            ControllerState, c.relative(m.ATTITUDE_CONTROLLER_STATE),
            lambda data: self._on_moments(decode_status(data)), qos, raw=True)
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
                   if self.sensor_pubs[i].get_subscription_count() == 0
                   or self.command_subs[i].get_publisher_count() == 0]
        if self.clock_pub.get_subscription_count() == 0:
            missing.append(f'a {self.clock_pub.topic_name} subscriber (scenario node)')
        if self.shield and self.measured_pub.get_subscription_count() == 0:
            missing.append('the attitude controller')
        if self.moment_sub is not None and self.moment_sub.get_publisher_count() == 0:
            missing.append("the attitude controller's moments")
        return missing

    def _publish_step(self) -> None:
        """Outputs at t = n h: /clock, the zones' states and sensors, the attitude (truth and
        the guidance's reading)."""
        t = self.n * self.h
        stamp = self.n * self.h_ns
        ys = self.model.outputs(self.x, self._grounds_at(t), t)
        tick = self.n // self.clock_every  # realtime: the first step of each /clock period
        if self.lockstep or self._clock_tick is None or tick > self._clock_tick:
            self._clock_tick = tick
            clock = wire.encode_clock(stamp)
            self.clock_pub.publish(clock)
            if self.global_clock_pub is not None:
                self.global_clock_pub.publish(clock)
        a = self.x.attitude if isinstance(self.x, ShieldState) else AttitudeState(0.0, 0.0)
        truth = [v for y in ys for v in (float(y.pressure), float(y.stroke))] + [a.pitch, a.yaw]
        if self.sensors.inclinometer:  # its tangential acceleration (a re-sent step: the same)
            if self.n != self._incl_n:
                acc = (a.pitch_rate - (self._prev_rate if self.n else a.pitch_rate)) / self.h
                self._incl_truth = inclinometer_truth(self.sensor_params, a.pitch, acc)
                self._incl_n, self._prev_rate = self.n, a.pitch_rate
            truth.append(self._incl_truth)
        self.sensors.read(self.n, truth)
        sensed = self.sensors.zones()
        # what the controllers read first (they start while the truth goes out)
        self.measured_pub.publish(self._encode_attitude(m.shield_attitude(
            stamp, *self.sensors.attitude(), self.sensors.guidance_age())))
        if self.inclinometer_pub is not None:
            incl, age = self.sensors.inclinometer_reading()
            rate = float(self.sensors.out_rate[2 * N_ZONES + 2])
            self.inclinometer_pub.publish(self._encode_attitude(m.shield_attitude(
                stamp, incl, math.nan, rate, math.nan, age)))
        for i in range(N_ZONES):
            self.sensor_pubs[i].publish(self._encode_sensors(m.zone_sensors(stamp, i,
                                                                            sensed[i])))
        for i in range(N_ZONES):
            values = m.zone_state(stamp, i, ys[i])
            values['rejected_commands'] += self.gates[i].rejected  # never reached the model
            self.state_pubs[i].publish(self._encode_state(values))
        self.attitude_pub.publish(self._encode_attitude(m.shield_attitude(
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
            faults = '; '.join(f'zone {i} commands: {g.summary()}'
                               for i, g in enumerate(self.gates) if g.counts)
            self.get_logger().info(f'scenario {self.scenario.name} done at t = '
                                   f'{self.n * self.h:g} s ({self.timeouts} timeouts'
                                   + (f'; {faults}' if faults else '') + ')')
            if self._t0 is not None:
                self.get_logger().info(f'{self.mode}: ' + timing.pace(
                    self.n, self.h_ns, self._now() - self._t0))
            if not self.lockstep:
                self.get_logger().info('realtime: ' + self.realtime_stats.summary())
            self._publish_diagnostics()
            return
        if self.lockstep:
            self._publish_step()

    def _on_command(self, i: int, msg: dict[str, Any]) -> None:
        """Apply a command (decoded ZoneCommand) only as :class:`CommandGate` allows; count
        and report the rest."""
        if self.finished:
            return
        s = msg['stamp']
        verdict = self.gates[i].check(msg['zone_id'], s, msg['pfcv_input'], msg['pprv_input'],
                                      self.n * self.h_ns if self.started else None)
        if verdict.apply:
            self.u1[i], self.u2[i] = verdict.u1, verdict.u2
        if verdict.answer:
            self.command_stamp[i] = s
            if not self.lockstep:
                self.realtime_stats.answer(s, self._now())
        if verdict.reason is not None:
            self._diag_due = True
            if self._throttle((i, verdict.reason), self._now()):
                what = ('clamped into [0, 1]' if verdict.reason == 'clamped' else
                        f'rejected: {verdict.reason} ({c.REJECT_REASONS[verdict.reason]})')
                self.get_logger().warn(
                    f'{self.command_subs[i].topic_name} stamped {s * 1e-9:.9g} s, zone_id '
                    f'{msg["zone_id"]}, inputs ({msg["pfcv_input"]:g}, '
                    f'{msg["pprv_input"]:g}) at '
                    f't = {self.n * self.h:g} s {what}; zone {i} so far: '
                    f'{self.gates[i].summary()} (reported every 5 s at most)')
        if verdict.answer:
            self._answer(f'command_{i}', s)

    def _on_moments(self, msg: dict[str, Any]) -> None:
        """The moments of a decoded attitude ControllerState (ideal-moment mode)."""
        estimates = msg['estimates']
        if len(estimates) < 2:
            self.get_logger().warn('attitude controller_state without moments (estimates '
                                   'must end with M_pitch, M_yaw)', throttle_duration_sec=5.0)
            return
        s = msg['stamp']
        moments = (float(estimates[-2]), float(estimates[-1]))
        current = self.n * self.h_ns
        bad = ('non-finite moments' if not all(map(math.isfinite, moments)) else
               'not stamped with the current step' if self.lockstep and s != current else
               'stamped after the current step' if s > current else '')
        if bad or not self.started:
            if bad and self._throttle('moments', self._now()):
                self.get_logger().warn(
                    f'{self.moment_sub.topic_name} stamped {s * 1e-9:.9g} s at t = '
                    f'{self.n * self.h:g} s ignored: {bad} (reported every 5 s at most)')
            return
        self.moments = moments
        self._answer('moments', s)

    def _answer(self, key: str, stamp: int) -> None:
        if (not self.lockstep or self.inputs is None or self.finished or self.ambiguous
                or self._waiting_since is None or stamp != self.n * self.h_ns):
            return
        if key in self.inputs.keys and self.inputs.add(key, stamp, None) is not None:
            self._advance()

    def _tick(self) -> None:
        if self.finished:
            return
        now = self._now()
        if self._diag_due and self._throttle('diagnostics', now):
            self._publish_diagnostics()
        if now >= self._next_graph_check:
            self._next_graph_check = now + 250_000_000
            self._check_graph(now)
        if not self.started:
            self._start(now)
            return
        if not self.lockstep:
            self._realtime(now)
            return
        if self.ambiguous:
            return
        if self._waiting_since is None or now - self._waiting_since < self.timeout * 1e9:
            if self.inputs is None:  # nothing to wait for: free-running as fast as the timer
                self._advance()
            return
        missing = self._suspects(self.inputs.missing(self.n * self.h_ns) if self.inputs
                                 else [])
        self.missing_answers = missing
        if self.n == 0:
            self.get_logger().warn(f'no answer to step 0 from {missing}; re-sending it',
                                   throttle_duration_sec=5.0)
            self._publish_step()
            return
        self.timeouts += 1
        self._diag_due = True
        self.get_logger().warn(
            f't = {self.n * self.h:g} s: no answer from {missing} within {self.timeout:g} s; '
            f'holding the last command ({self.timeouts} timeouts so far)',
            throttle_duration_sec=2.0)
        if self.inputs is not None:
            self.inputs.done = self.n * self.h_ns  # a late answer for this step is stale
        self._advance()

    def _start(self, now: int) -> None:
        if self.ambiguous:
            self._ready_since = None
            return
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
        # realtime: the timer ticks (period h, phase = this tick) fall half a period after
        # each step's due time, so a tick's jitter of up to h/2 neither skips a step nor
        # finds nothing due (t0 = a tick would put the ticks on the due times themselves)
        self._t0 = now if self.lockstep else now - self.h_ns // 2
        self.get_logger().info('starting at t = 0')
        self._publish_step()

    def _publish_diagnostics(self) -> None:
        """/diagnostics: per zone the commands rejected or clamped, and the lockstep's
        state (timeouts, a role with two publishers)."""
        self._diag_due = False
        prefix = self.get_namespace().strip('/')
        statuses = [(m.DIAG_WARN, f'{prefix}/zone_{i}/command', g.summary(),
                     {r: str(n) for r, n in sorted(g.counts.items())})
                    for i, g in enumerate(self.gates) if g.counts]
        level = (m.DIAG_ERROR if self.ambiguous else m.DIAG_WARN if self.timeouts
                 else m.DIAG_OK)
        rt = self.realtime_stats
        if not self.lockstep and rt.deadline_misses and level == m.DIAG_OK:
            level = m.DIAG_WARN
        statuses.append((level, f'{prefix}/plant/lockstep' if self.lockstep
                         else f'{prefix}/plant/realtime',
                         self.ambiguous or (f'{self.timeouts} timeouts' if self.lockstep else
                                            f'{rt.deadline_misses} deadline misses'),
                         {'timeouts': str(self.timeouts), 'step': str(self.n),
                          'ambiguous': self.ambiguous,
                          **({} if self.lockstep else rt.values())}))
        self.diag_pub.publish(c.diagnostic_array(m.diagnostic_array(self.n * self.h_ns,
                                                                    statuses)))

    def _realtime(self, now: int) -> None:
        """Catch up with the wall clock (commands held), then publish the newest step."""
        assert self._t0 is not None
        due = min((now - self._t0) // self.h_ns, self.n_steps)
        if due <= self.n:
            return
        skipped = due - self.n - 1  # integrated, never published: deadline misses
        while self.n < due and not self.finished:
            self._advance()
        if not self.finished:
            self._publish_step()
            self.realtime_stats.published_step(self.n, skipped, self._t0, self._now())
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
        spin(node, until=(lambda: node.finished) if node.exit_when_done else None)
        if node.finished:  # the last /diagnostics (the run's counts) reach the recorder first
            node.diag_pub.wait_for_all_acked(Duration(seconds=1.0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
