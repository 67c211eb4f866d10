"""``ros2 run tbm_thrust_sim replay BAG [--rate R] [--clock] [--loop]``: play a bag back.

Republishes every message of an MCAP bag (ours, the recorder's, or one from
``ros2 bag record -s mcap``) as recorded — the serialized bytes unchanged — at its recorded
timing (``log_time`` spacing divided by ``rate``), each topic with the QoS its
``offered_qos_profiles`` metadata names (reliable/volatile keep-last 10 without it). With
``publish_clock`` it publishes ``/clock`` = the playback time (the bag's log time) before each
batch of messages, so nodes with ``use_sim_time`` follow the bag, as ``ros2 bag play --clock``.

Parameters (the command-line options set them too): ``bag``, ``rate``, ``publish_clock``,
``loop``, ``topics`` (empty: all), ``delay`` and ``wait_for_subscribers`` (start once every
replayed topic has a matched subscriber).

The process ends after the last message (once the subscribers have acknowledged it), as
``ros2 bag play`` does, unless ``loop``. A truncated bag (the recording was killed) is
replayed up to its last complete chunk, with a warning; a file that is not a readable bag is
refused with the reason in one line.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import rclpy
import yaml
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rosidl_runtime_py.utilities import get_message

from tbm_thrust_control.spec import InputError, ParamInfo
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.nodes import common as c


def qos_from_metadata(metadata: dict[str, str]) -> QoSProfile:
    """The QoS of the first offered profile in a channel's metadata (rosbag2's layout)."""
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    text = metadata.get('offered_qos_profiles', '')
    try:
        profiles = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        profiles = None
    if not profiles or not isinstance(profiles, list) or not isinstance(profiles[0], dict):
        return qos
    p = profiles[0]
    if p.get('reliability') == 'best_effort':
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if p.get('durability') == 'transient_local':
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    if p.get('history') == 'keep_all':
        qos.history = HistoryPolicy.KEEP_ALL
    elif int(p.get('depth') or 0) > 0:
        qos.depth = int(p['depth'])
    return qos


class ReplayNode(Node):
    """Plays ``bag``; ``published`` counts messages sent, ``finished`` after the last one."""

    def __init__(self, *, node_name: str = 'replay', namespace: str = c.NAMESPACE,
                 context: Any = None, parameter_overrides: list[Parameter] | None = None,
                 cli_args: list[str] | None = None) -> None:
        super().__init__(node_name, namespace=namespace, context=context,
                         parameter_overrides=parameter_overrides, cli_args=cli_args)
        path = self.declare_parameter('bag', '', c.descriptor(
            doc='MCAP file or rosbag2 directory holding one', read_only=True)).value
        self.rate = self.declare_parameter('rate', 1.0, c.descriptor(ParamInfo(
            '1', 1e-3, 1e3, 'playback speed factor'), read_only=True)).value
        self.publish_clock = self.declare_parameter('publish_clock', False, c.descriptor(
            doc='publish /clock with the playback time', read_only=True)).value
        self.loop = self.declare_parameter('loop', False, c.descriptor(
            doc='start again at the end', read_only=True)).value
        topics = self.declare_parameter('topics', [''], c.descriptor(
            doc="topics to replay ('' or none: all)", read_only=True)).value
        self.delay = self.declare_parameter('delay', 0.0, c.descriptor(ParamInfo(
            's', 0.0, 3600.0, 'wall time before playback starts'), read_only=True)).value
        self.wait_for_subscribers = self.declare_parameter(
            'wait_for_subscribers', False, c.descriptor(
                doc='start once every replayed topic has a matched subscriber',
                read_only=True)).value
        if not path:
            raise InputError('give the bag: replay BAG (or -p bag:=FILE)')
        try:
            self.reader = bag.BagReader(Path(path), allow_truncated=True)
            channels = self.reader.channels()
        except bag.BagError as exc:
            raise InputError(str(exc)) from None
        self.path = self.reader.path
        if self.reader.truncated:
            self.get_logger().warn(
                f'{self.path} is truncated (no footer: the recording was interrupted); '
                'replaying the messages of its complete chunks')
        wanted = {self.resolve_topic_name(t) for t in topics or [] if t}
        self.publishers_by_channel: dict[int, Any] = {}
        for cid, (channel, schema) in channels.items():
            if wanted and channel.topic not in wanted:
                continue
            if schema is None or channel.message_encoding != 'cdr':
                self.get_logger().warn(f'{channel.topic}: not ros2 CDR; skipped')
                continue
            try:
                msg_class = get_message(schema.name)
            except (AttributeError, ModuleNotFoundError, ValueError) as exc:
                self.get_logger().warn(f'{channel.topic}: type {schema.name} not available '
                                       f'({exc}); skipped')
                continue
            self.publishers_by_channel[cid] = self.create_publisher(
                msg_class, channel.topic, qos_from_metadata(dict(channel.metadata)))
        if not self.publishers_by_channel:
            self.reader.close()
            what = ('holds no complete chunk' if self.reader.truncated and not channels
                    else 'has none of the topics asked for' if wanted and channels
                    else 'has no ROS 2 (CDR) topic')
            raise InputError(f'{self.path}: nothing to replay: the bag {what}')
        self.clock_pub = self.create_publisher(Clock, '/clock', c.loop_qos())
        self.published = 0
        self.finished = False
        self.steady = c.steady_clock()
        self._created = self.steady.now().nanoseconds
        self._start: int | None = None
        self._t0 = 0
        self._messages: Iterator[Any] | None = None
        self._next: Any = None
        self.timer = self.create_timer(0.001, self._tick, clock=self.steady)
        self.get_logger().info(f'replaying {len(self.publishers_by_channel)} topics of '
                               f'{self.path} at rate {self.rate:g}')

    def _open(self) -> None:
        self._messages = (msg for _, _, msg in self.reader.records()
                          if msg.channel_id in self.publishers_by_channel)
        self._next = self._read_next()
        if self._next is None and not self.finished:
            self.finished = True
            self.get_logger().warn(f'{self.path}: no message to replay')
        self._t0 = self._next.log_time if self._next is not None else 0
        self._start = self.steady.now().nanoseconds

    def _read_next(self) -> Any:
        """The next message, or None at the end (or at a corrupt chunk: reported, done)."""
        try:
            return next(self._messages, None) if self._messages is not None else None
        except bag.BagError as exc:
            self.get_logger().error(f'stopping: {exc}')
            self._messages = None
            return None

    def _tick(self) -> None:
        if self.finished:
            return
        now = self.steady.now().nanoseconds
        if self._start is None:
            if now - self._created < self.delay * 1e9:
                return
            if self.wait_for_subscribers and any(
                    p.get_subscription_count() == 0 for p in self.publishers_by_channel.values()):
                return
            self._open()
            if self.finished:
                return
        assert self._start is not None
        playback = self._t0 + int((now - self._start) * self.rate)
        batch = []
        while self._next is not None and self._next.log_time <= playback:
            batch.append(self._next)
            self._next = self._read_next()
        if batch:
            if self.publish_clock:
                sec, nanosec = divmod(batch[-1].log_time, 1_000_000_000)
                self.clock_pub.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
            for msg in batch:
                self.publishers_by_channel[msg.channel_id].publish(bytes(msg.data))
            self.published += len(batch)
        if self._next is None:
            if self.loop and self._messages is not None:
                self._open()
            else:
                self.finished = True
                self.get_logger().info(f'replayed {self.published} messages')

    def wait_for_acks(self, timeout: float = 2.0) -> bool:
        """Wait (at most ``timeout`` s per publisher) until the reliable subscribers hold
        every message sent, so that ending the process loses none."""
        return all([p.wait_for_all_acked(Duration(seconds=timeout))
                    for p in [*self.publishers_by_channel.values(), self.clock_pub]])

    def destroy_node(self) -> None:
        self.reader.close()
        super().destroy_node()


def parse_args(argv: list[str]) -> list[Parameter]:
    """``BAG [--rate R] [--clock] [--loop] [--delay S]`` as parameter overrides."""
    parser = argparse.ArgumentParser(prog='replay', description='Republish an MCAP bag.')
    parser.add_argument('bag', nargs='?', help='MCAP file (or rosbag2 directory)')
    parser.add_argument('--rate', type=float, help='playback speed factor (default 1)')
    parser.add_argument('--clock', action='store_true', help='publish /clock')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--delay', type=float, help='seconds before playback starts')
    ns = parser.parse_args(argv)
    out = []
    if ns.bag:
        out.append(Parameter('bag', value=ns.bag))
    if ns.rate is not None:
        out.append(Parameter('rate', value=float(ns.rate)))
    if ns.clock:
        out.append(Parameter('publish_clock', value=True))
    if ns.loop:
        out.append(Parameter('loop', value=True))
    if ns.delay is not None:
        out.append(Parameter('delay', value=float(ns.delay)))
    return out


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    overrides = parse_args(c.non_ros_args(args))
    node = c.create_node(lambda: ReplayNode(parameter_overrides=overrides), 'replay')
    try:
        while not node.finished:  # loop: until Ctrl-C
            rclpy.spin_once(node, timeout_sec=0.1)
        node.wait_for_acks()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
