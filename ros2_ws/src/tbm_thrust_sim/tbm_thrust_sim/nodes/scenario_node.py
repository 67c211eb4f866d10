"""``ros2 run tbm_thrust_sim scenario``: a named scenario's set points, driven by the clock.

For every message of the machine's clock (``clock`` in the node namespace, /tbm/clock: each
machine has its own) at time t it publishes, stamped t, the set points the embedded
runner uses at t (:mod:`tbm_thrust_sim.scenarios.catalog`):

* zone scenarios (seed 000 Tables 2-4): ``zone_<i>/setpoint`` for each zone in ``zones``;
* shield scenarios: ``attitude/setpoint``, and in the ``ideal-moment`` actuator mode also the
  zones' advance set points (in the ``zones`` mode the attitude controller's allocation
  publishes those).

The ground is not a topic (the interface has none): the plant takes it from its own ``scenario``
parameter, the same name. This node logs each ground change as the scenario reaches it.
In lockstep the plant publishes the clock every control period, so the set points arrive every
step; in realtime at the plant's publish_rate, and the controllers hold the newest.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from tbm_thrust_msgs.msg import AttitudeSetpoint, ZoneSetpoint

from tbm_thrust_control import messages as m
from tbm_thrust_control import wire
from tbm_thrust_control.base import ZoneSetpointData
from tbm_thrust_control.nodes.executor import run
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.plant.shield import N_ZONES
from tbm_thrust_sim.scenarios import catalog as scenarios


class ScenarioNode(Node):
    """Set points of ``scenario`` at every clock tick; ``last_stamp`` is the newest tick."""

    def __init__(self, *, node_name: str = 'scenario', namespace: str = c.NAMESPACE,
                 context: Any = None, parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        names = ', '.join(sorted([*scenarios.SCENARIOS, *scenarios.SHIELD_SCENARIOS]))
        self.scenario = scenarios.get_any(self.declare_parameter(
            'scenario', 'speed-regulation',
            c.descriptor(doc='scenario whose set points are published', read_only=True,
                         additional_constraints=f'one of: {names}')).value)
        self.h = c.declare_control_period(self, 'control period of the plant (for t = n h)')
        self.zones = c.zone_list(self.declare_parameter(
            'zones', list(range(N_ZONES)),
            c.descriptor(doc='zones whose set points this node publishes (zone scenarios and '
                         'the ideal-moment mode)', read_only=True,
                         additional_constraints='non-empty subset of 0, 1, 2, 3')).value)
        self.shield = isinstance(self.scenario, scenarios.ShieldScenario)
        zone_setpoints = not self.shield or self.scenario.actuators == 'ideal-moment'
        qos = c.loop_qos()
        self.attitude_pub = (self.create_publisher(
            AttitudeSetpoint, c.relative(m.ATTITUDE_SETPOINT_TOPIC), qos)
            if self.shield else None)
        self.zone_pubs = ({i: self.create_publisher(ZoneSetpoint, c.zone_topic(i, 'setpoint'),
                                                    qos) for i in self.zones}
                          if zone_setpoints else {})
        # raw CDR in and out (tbm_thrust_control.wire): rclpy's message conversion is the
        # largest cost of a lockstep step
        self._encode_attitude = wire.encoder(m.ATTITUDE_SETPOINT)
        self._encode_zone = wire.encoder(m.ZONE_SETPOINT)
        self.clock_sub = self.create_subscription(
            Clock, c.CLOCK, lambda data: self._on_clock(wire.decode_clock(data)), qos, raw=True)
        self.last_stamp: int | None = None
        self.jumps_back = 0
        self._segment: Any = None
        self.get_logger().info(f'scenario {self.scenario.name} ({self.scenario.source}): '
                               f'{self.scenario.description}')

    def _on_clock(self, stamp: int) -> None:
        """The set points at the clock's time ``stamp`` (ns)."""
        if self.last_stamp is not None and stamp < self.last_stamp:
            self.jumps_back += 1
            self.get_logger().info(f'time jumped back to {stamp * 1e-9:g} s')
        self.last_stamp = stamp
        t = c.sim_time(stamp, self.h)
        seg = self.scenario.segment_at(t)
        if seg is not self._segment:
            self._segment = seg
            ground = seg.grounds if self.shield else seg.ground
            self.get_logger().info(f't = {t:g} s: segment from {seg.t_start:g} s, '
                                   f'ground {ground}')
        if self.shield:
            pitch_d, yaw_d = self.scenario.attitude_setpoint(t)
            assert self.attitude_pub is not None
            self.attitude_pub.publish(self._encode_attitude(
                m.attitude_setpoint(stamp, pitch_d, yaw_d)))
            sp = ZoneSetpointData(speed=self.scenario.speed, pressure=self.scenario.pressure)
        else:
            sp = ZoneSetpointData(speed=seg.speed, pressure=seg.pressure)
        for i, pub in self.zone_pubs.items():
            pub.publish(self._encode_zone(m.zone_setpoint(stamp, i, sp)))


def main(args: list[str] | None = None) -> None:
    run(ScenarioNode, 'scenario', args)


if __name__ == '__main__':
    main()
