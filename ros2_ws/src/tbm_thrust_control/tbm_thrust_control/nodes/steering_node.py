"""``ros2 run tbm_thrust_control steering``: the steering outer loop (docs/STEERING.md).

For each ``guidance`` reading (tbm_thrust_msgs/ShieldGuidance, the guidance system's position
against the DTA) it steps the steering controller chosen by ``steering``
(:data:`tbm_thrust_control.laws.steering.STEERING`) and publishes ``attitude/setpoint``
(AttitudeSetpoint, stamped like the reading) for the attitude controller, the inner loop.
``attitude/controller_state`` tells it when the allocation saturates (its ``saturated``
flag): the correction is then frozen. ``attitude/estimate`` (ShieldAttitude, the attitude
controller's fused estimate) predicts the deviation between readings (``lookahead.predict``);
until one arrives the deviation filter is the plain low-pass. Until the first reading it
publishes nothing; the held set point of ``none`` and the start of ``lookahead`` are
``initial_pitch``, ``initial_yaw`` (rad). The steering and its gains (``<steering>.<name>``)
are read-only: the correction's state would restart.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from tbm_thrust_msgs.msg import AttitudeSetpoint, ControllerState, ShieldAttitude, ShieldGuidance

from tbm_thrust_control import messages as m
from tbm_thrust_control.laws import steering
from tbm_thrust_control.nodes import common as c
from tbm_thrust_control.nodes.executor import run

GUIDANCE = '/tbm/guidance'


def guidance_from(msg: Any) -> steering.GuidanceData:
    """The reading of a ShieldGuidance message."""
    return steering.GuidanceData(
        station=msg.station, dev_h_head=msg.dev_h_head, dev_v_head=msg.dev_v_head,
        dev_h_tail=msg.dev_h_tail, dev_v_tail=msg.dev_v_tail, trend_h=msg.trend_h,
        trend_v=msg.trend_v, design_pitch=msg.design_pitch, design_yaw=msg.design_yaw,
        level=int(msg.level))


class SteeringNode(Node):
    """Guidance readings in, attitude set points out."""

    def __init__(self, *, node_name: str = 'steering', namespace: str = c.NAMESPACE,
                 context: Any = None, parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        names = ', '.join(sorted(steering.STEERING))
        self.steering_name = self.declare_parameter(
            'steering', 'lookahead', c.descriptor(doc='steering controller (registry name)',
                                                  read_only=True,
                                                  additional_constraints=f'one of: {names}')
        ).value
        entry = steering.entry(self.steering_name)
        spec = c.spec_params(entry.defaults, c.param_prefix(self.steering_name))
        gains = c.overrides_of(spec, c.declare_spec(self, spec, read_only=True))
        self.controller = steering.make(self.steering_name, gains)
        pitch0 = float(self.declare_parameter(
            'initial_pitch', 0.0, c.descriptor(doc='set point held until the first reading, '
                                               'rad', read_only=True)).value)
        yaw0 = float(self.declare_parameter(
            'initial_yaw', 0.0, c.descriptor(doc='set point held until the first reading, rad',
                                             read_only=True)).value)
        self.controller.reset(pitch0, yaw0)
        self.saturated = False
        qos = c.loop_qos()
        self.setpoint_pub = self.create_publisher(
            AttitudeSetpoint, c.relative(m.ATTITUDE_SETPOINT_TOPIC), qos)
        self.guidance_sub = self.create_subscription(
            ShieldGuidance, c.relative(GUIDANCE), self._on_guidance, qos)
        self.state_sub = self.create_subscription(
            ControllerState, c.relative(m.ATTITUDE_CONTROLLER_STATE), self._on_state, qos)
        self.estimate: tuple[float, float] | None = None
        self.estimate_sub = self.create_subscription(
            ShieldAttitude, c.relative(m.ATTITUDE_ESTIMATE), self._on_estimate, qos)
        self.last_setpoint: tuple[float, float] | None = None
        self.get_logger().info(f'steering {self.steering_name}')

    def _on_state(self, msg: Any) -> None:
        self.saturated = bool(msg.saturated)

    def _on_estimate(self, msg: Any) -> None:
        self.estimate = (float(msg.pitch), float(msg.yaw))

    def _on_guidance(self, msg: Any) -> None:
        pitch, yaw = self.controller.update(guidance_from(msg), self.saturated, self.estimate)
        stamp = c.stamp_ns(msg.header)
        self.setpoint_pub.publish(c.fill(AttitudeSetpoint, m.attitude_setpoint(stamp, pitch,
                                                                                 yaw)))
        self.last_setpoint = (pitch, yaw)


def main(args: list[str] | None = None) -> None:
    run(SteeringNode, 'steering', args)


if __name__ == '__main__':
    main()
