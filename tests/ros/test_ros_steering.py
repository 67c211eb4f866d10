"""rclpy integration of the steering node: ShieldGuidance in, AttitudeSetpoint out, the same
numbers as the library's controller; frozen while the allocation saturates."""

from __future__ import annotations

import pytest
import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rosutil import params, stamp

# isort: split
from tbm_thrust_msgs.msg import AttitudeSetpoint, ControllerState, ShieldGuidance

from tbm_thrust_control.laws import steering
from tbm_thrust_control.nodes.steering_node import SteeringNode


def guidance(t_ns: int, station: float, dev_h: float, dev_v: float) -> ShieldGuidance:
    msg = ShieldGuidance()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.header.frame_id = 'tunnel'
    msg.station = station
    msg.dev_h_head = msg.dev_h_tail = dev_h
    msg.dev_v_head = msg.dev_v_tail = dev_v
    msg.design_pitch, msg.design_yaw = 0.001, 0.002
    return msg


def test_steering_node_publishes_the_library_set_points() -> None:
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/attitude/setpoint': AttitudeSetpoint})
        pub = probe.create_publisher(ShieldGuidance, '/tbm/guidance', 10)
        state_pub = probe.create_publisher(ControllerState, '/tbm/attitude/controller_state', 10)
        node = ros.add(SteeringNode(context=ros.context, parameter_overrides=params(
            steering='lookahead', lookahead__lookahead=5.0, lookahead__rate_limit=0.5,
            initial_pitch=0.001, initial_yaw=0.002)))
        ros.spin_until(lambda: seen.matched() and pub.get_subscription_count() > 0
                       and state_pub.get_subscription_count() > 0, what='discovery')
        ref = steering.make('lookahead', {'lookahead': 5.0, 'rate_limit': 0.5})
        ref.reset(0.001, 0.002)
        readings = [(k * 1_000_000_000, 10.0 + 0.5 * k, 0.02 - 0.002 * k, -0.01)
                    for k in range(6)]
        for k, (t, s, dh, dv) in enumerate(readings):
            pub.publish(guidance(t, s, dh, dv))
            ros.spin_until(lambda k=k: seen.count('/tbm/attitude/setpoint') > k,
                           what=f'set point {k}')
        got = seen.messages['/tbm/attitude/setpoint']
        for msg, (t, s, dh, dv) in zip(got, readings, strict=True):
            want = ref.update(steering.GuidanceData(s, dh, dv, dh, dv, 0.0, 0.0, 0.001, 0.002),
                              False)
            assert stamp(msg) == t
            assert (msg.pitch, msg.yaw) == pytest.approx(want, abs=1e-15)
        assert got[-1].yaw > 0.002  # right of the axis: yaw to the left of the design
        # the allocation saturates: the correction holds however the deviation changes
        sat = ControllerState()
        sat.zone_id, sat.saturated = 255, True
        state_pub.publish(sat)
        ros.spin_until(lambda: node.saturated, what='saturation seen')
        before = got[-1].yaw
        pub.publish(guidance(7_000_000_000, 14.0, -0.05, -0.01))
        ros.spin_until(lambda: seen.count('/tbm/attitude/setpoint') > 6, what='frozen')
        assert seen.messages['/tbm/attitude/setpoint'][-1].yaw == pytest.approx(before)


def test_unknown_steering_is_refused() -> None:
    with rosutil.ros_session() as ros, pytest.raises(Exception, match='unknown steering'):
        SteeringNode(context=ros.context, parameter_overrides=params(steering='wobble'))


def test_steering_node_predicts_with_the_attitude_estimate() -> None:
    """An attitude/estimate before the readings: the node's set points are the library's
    with that estimate (the deviation predicted between readings), not those without it."""
    from tbm_thrust_msgs.msg import ShieldAttitude
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/attitude/setpoint': AttitudeSetpoint})
        pub = probe.create_publisher(ShieldGuidance, '/tbm/guidance', 10)
        est_pub = probe.create_publisher(ShieldAttitude, '/tbm/attitude/estimate', 10)
        node = ros.add(SteeringNode(context=ros.context, parameter_overrides=params(
            steering='lookahead', initial_pitch=0.001, initial_yaw=0.002)))
        ros.spin_until(lambda: seen.matched() and pub.get_subscription_count() > 0
                       and est_pub.get_subscription_count() > 0, what='discovery')
        est = ShieldAttitude()
        est.pitch, est.yaw = 0.005, -0.003
        est_pub.publish(est)
        ros.spin_until(lambda: node.estimate is not None, what='estimate seen')
        with_est = steering.make('lookahead', {})
        with_est.reset(0.001, 0.002)
        without = steering.make('lookahead', {})
        without.reset(0.001, 0.002)
        readings = [(k * 1_000_000_000, 10.0 + 0.5 * k, 0.02 - 0.002 * k, -0.01)
                    for k in range(4)]
        for k, (t, s, dh, dv) in enumerate(readings):
            pub.publish(guidance(t, s, dh, dv))
            ros.spin_until(lambda k=k: seen.count('/tbm/attitude/setpoint') > k,
                           what=f'set point {k}')
        got = seen.messages['/tbm/attitude/setpoint'][-1]
        for _t, s, dh, dv in readings:
            g = steering.GuidanceData(s, dh, dv, dh, dv, 0.0, 0.0, 0.001, 0.002)
            want = with_est.update(g, False, (0.005, -0.003))
            plain = without.update(g, False)
        assert (got.pitch, got.yaw) == pytest.approx(want, abs=1e-15)
        assert abs(got.pitch - plain[0]) > 1e-7  # the estimate made a difference
