"""``ros2 run tbm_thrust_sim recorder --ros-args -p output:=run.mcap``: record to an MCAP bag.

Raw (serialized CDR) subscriptions, written unchanged into a bag of docs/INTERFACE.md through
:class:`tbm_thrust_sim.bags.bag.BagWriter` (schemas from the .msg files, ``offered_qos_profiles``
channel metadata with the QoS each publisher offers, Statistics in the summary), so
``ros2 bag info``/``play`` and Foxglove open it, as they open the embedded runner's bags.

As rosbag2 does (rosbag2_transport's recorder, Jazzy): each topic is subscribed once a
publisher appears, with the publishers' reliability and durability; ``log_time`` is the
receive time (the node clock's time under ``use_sim_time``), ``publish_time`` the source
timestamp.

``sample_rate`` (Hz, 0 = every message) keeps only messages whose header stamp lies on the
1/sample_rate grid: with the embedded runner's ``run.publish_rate`` it writes the same
messages the embedded runner writes; it must divide the control rate (``control_period``, the
plant's) into whole steps. ``drop_duplicates`` drops a message whose stamp equals the previous
one on its topic (a lockstep step the plant had to re-send at start-up).

Nothing is lost to a crash: every ``flush_period`` seconds of wall time the chunk being filled
is closed and written, so a SIGKILL leaves a truncated bag whose messages up to the last flush
are readable (``tbm-sim analyze --allow-truncated``, ``replay``). An existing bag is not
replaced unless ``overwrite`` is true (``ros2 bag record`` refuses too).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosidl_runtime_py.utilities import get_message

from tbm_thrust_control import messages as m
from tbm_thrust_control.nodes.executor import run
from tbm_thrust_control.spec import InputError, ParamInfo
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.plant.shield import N_ZONES

DEFAULT_TOPICS = [c.zone_topic(i, leaf) for i in range(N_ZONES)
                  for leaf in ('state', 'sensors', 'setpoint', 'command', 'controller_state')] + [
    c.relative(m.ATTITUDE), c.relative(m.ATTITUDE_MEASURED), c.relative(m.ATTITUDE_INCLINOMETER),
    c.relative(m.ATTITUDE_ESTIMATE), c.relative(m.ATTITUDE_SETPOINT_TOPIC),
    c.relative(m.ATTITUDE_CONTROLLER_STATE)]
"""Every topic of docs/INTERFACE.md but /clock, relative to the node namespace."""


def offered_qos(profile: QoSProfile) -> bag.QosProfile:
    """An rclpy QoS profile (as a publisher offers it) in the bag's metadata form."""
    def duration(d: Any) -> tuple[int, int]:
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return sec, nsec

    return bag.QosProfile(
        history=profile.history.name.lower(), depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(), deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan), liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class RecorderNode(Node):
    """Records ``topics`` to ``output``; ``count`` messages written so far per topic."""

    def __init__(self, *, node_name: str = 'recorder', namespace: str = c.NAMESPACE,
                 context: Any = None, parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        output = self.declare_parameter(
            'output', '', c.descriptor(doc='bag to write: a .mcap file, or a directory that '
                                       'gets DIR/DIR_0.mcap; required',
                                       read_only=True)).value
        topics = self.declare_parameter(
            'topics', DEFAULT_TOPICS,
            c.descriptor(doc="topics to record (relative to the namespace); add 'clock' to "
                         'record the lockstep clock', read_only=True)).value
        self.sample_rate = self.declare_parameter(
            'sample_rate', 0.0, c.descriptor(ParamInfo(
                'Hz', 0.0, 1e9, 'keep only header stamps on the 1/sample_rate grid; '
                '0 = every message'), read_only=True)).value
        h = c.declare_control_period(self, "the plant's control period (sample_rate must "
                                           'divide its rate into whole steps)')
        self.flush_period = self.declare_parameter(
            'flush_period', 1.0, c.descriptor(ParamInfo(
                's', 0.01, 3600.0, 'wall time between flushes: a crash loses at most the '
                'messages of this last period'), read_only=True)).value
        overwrite = self.declare_parameter(
            'overwrite', False, c.descriptor(doc='replace an existing bag', read_only=True)
        ).value
        self.drop_duplicates = self.declare_parameter(
            'drop_duplicates', True, c.descriptor(
                doc='drop a message with the same stamp as the previous one on its topic',
                read_only=True)).value
        compression = self.declare_parameter(
            'compression', 'zstd', c.descriptor(doc='chunk compression: zstd, lz4 or none',
                                                read_only=True)).value
        if not output:
            raise InputError('set the parameter output (the .mcap file to write)')
        if not topics:  # -p topics:=[] arrives as an unset value
            raise InputError('topics = []; allowed: a non-empty list of topic names, e.g. '
                             "-p topics:=['zone_0/state']")
        if self.sample_rate > 0:
            c.check_divides(h, self.sample_rate, 'sample_rate')
        if compression not in ('zstd', 'lz4', 'none'):
            raise InputError(f'compression = {compression!r}; allowed: zstd, lz4, none')
        path = Path(output)
        if path.suffix != '.mcap':  # a directory, as ros2 bag record -o DIR makes it
            path = path / f'{path.name}_0.mcap'
        if path.exists() and not overwrite:
            raise InputError(f'output {path} exists; allowed: a new file, or '
                             '-p overwrite:=true to replace it')
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f'{path.parent}: cannot create directory: {exc.strerror}') from None
        try:
            self.writer: bag.BagWriter | None = bag.BagWriter(path, compression=compression)
        except bag.BagError as exc:
            raise InputError(str(exc)) from None
        self.path = path
        self.topics = [self.resolve_topic_name(t) for t in topics]
        self.period_ns = (c.check_divides(h, self.sample_rate, 'sample_rate')
                          * c.period_ns(h) if self.sample_rate > 0 else 0)
        self.count: dict[str, int] = {}
        self._last_stamp: dict[str, int | None] = {}
        self.subs: dict[str, Any] = {}
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self.timer = self.create_timer(0.1, self._discover, clock=c.steady_clock())
        self._unflushed = 0
        self.flushes = 0
        self.flushed = 0
        """Messages on disk in complete chunks (what a crash now would leave readable)."""
        self.flush_timer = self.create_timer(self.flush_period, self.flush,
                                             clock=c.steady_clock())
        self._discover()
        self.get_logger().info(f'recording {len(self.topics)} topics to {path}')

    def _discover(self) -> None:
        """Subscribe to each wanted topic that has gained a publisher."""
        for topic in self.topics:
            if topic in self.subs:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = infos[0].topic_type
            try:
                msg_class = get_message(msgtype)
            except (AttributeError, ModuleNotFoundError, ValueError) as exc:
                self.get_logger().error(f'{topic}: cannot load type {msgtype}: {exc}',
                                        throttle_duration_sec=10.0)
                continue
            offered = [i.qos_profile for i in infos]
            reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
            latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=1000,
                reliability=(ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                            else DurabilityPolicy.VOLATILE))
            profile = offered_qos(offered[0])
            self.subs[topic] = self.create_subscription(
                msg_class, topic,
                lambda data, info, topic=topic, msgtype=msgtype, profile=profile:
                    self._on_message(topic, msgtype, profile, data, info),
                # no QoS event handlers: the QoS is the publisher's own (incompatibility
                # impossible), and each handler costs a wait-set entry per wake-up
                qos, raw=True,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            self.count.setdefault(topic, 0)
            self.get_logger().info(f'subscribed to {topic} [{msgtype}]')

    def _on_message(self, topic: str, msgtype: str, profile: bag.QosProfile, data: bytes,
                    info: dict[str, int]) -> None:
        if self.writer is None:
            return
        stamp = c.cdr_stamp_ns(data)
        if self.period_ns and (stamp is None or stamp % self.period_ns != 0):
            return
        if self.drop_duplicates and stamp is not None:
            if self._last_stamp.get(topic) == stamp:
                return
            self._last_stamp[topic] = stamp
        log_time = (self.get_clock().now().nanoseconds if self._sim_time
                    else int(info['received_timestamp']))
        self.writer.write_raw(topic, msgtype, bytes(data), log_time,
                              int(info['source_timestamp']), profile)
        self.count[topic] += 1
        self._unflushed += 1

    def flush(self) -> None:
        """Close the chunk being filled and write it (when it holds messages)."""
        if self.writer is not None and self._unflushed:
            self.writer.flush()
            self._unflushed = 0
            self.flushes += 1
            self.flushed = sum(self.count.values())

    def close(self) -> None:
        """Finish the bag (summary, footer); later messages are ignored."""
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            done = f'wrote {sum(self.count.values())} messages to {self.path}'
            if self.context.ok():
                self.get_logger().info(done)
            else:  # after Ctrl-C the context is gone and with it /rosout
                print(f'[recorder] {done}', file=sys.stderr)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run(RecorderNode, 'recorder', args)


if __name__ == '__main__':
    main()
