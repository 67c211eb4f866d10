"""Glue shared by the ROS 2 nodes of tbm_thrust_sim and tbm_thrust_control.

Two halves:

* Pure Python, no rclpy (importable and testable without ROS): topic names relative to the
  node namespace, stamp <-> simulation time, the lockstep input matcher
  :class:`StepInputs`, the plant's :class:`CommandGate`; the attitude controller's per-step
  function :func:`attitude_step` is re-exported from :mod:`tbm_thrust_control.attitude_loop`.
* rclpy helpers (rclpy and the message packages are imported inside the functions, so this
  module imports without ROS): parameter descriptors built from the
  :mod:`tbm_thrust_control.spec` metadata, the QoS of the loop topics, messages filled from the
  dicts of :mod:`tbm_thrust_control.messages`, node creation with one-line configuration errors.

It is in the controller package (``tbm_thrust_sim.nodes.common`` re-exports it): the
controller nodes depend on ``tbm_thrust_msgs`` and this package only, the simulator's nodes on
both.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from tbm_thrust_control import messages as m
from tbm_thrust_control.attitude_loop import AttitudeStepResult, attitude_step  # noqa: F401
from tbm_thrust_control.base import ZoneSensorsData
from tbm_thrust_control.nodes.node_params import CONTROL_PERIOD as CONTROL_PERIOD
from tbm_thrust_control.nodes.node_params import CONTROL_PERIOD_INFO as CONTROL_PERIOD_INFO
from tbm_thrust_control.nodes.node_params import MODES as MODES
from tbm_thrust_control.nodes.node_params import SpecParam as SpecParam
from tbm_thrust_control.nodes.node_params import check_divides as check_divides
from tbm_thrust_control.nodes.node_params import check_mode as check_mode
from tbm_thrust_control.nodes.node_params import controller_change_error as controller_change_error
from tbm_thrust_control.nodes.node_params import declare_control_period as declare_control_period
from tbm_thrust_control.nodes.node_params import declare_spec as declare_spec
from tbm_thrust_control.nodes.node_params import descriptor as descriptor
from tbm_thrust_control.nodes.node_params import overrides_of as overrides_of
from tbm_thrust_control.nodes.node_params import param_prefix as param_prefix
from tbm_thrust_control.nodes.node_params import set_result as set_result
from tbm_thrust_control.nodes.node_params import spec_params as spec_params
from tbm_thrust_control.nodes.node_params import zone_list as zone_list
from tbm_thrust_control.spec import InputError
from tbm_thrust_control.spec import ParamInfo as ParamInfo  # the nodes' descriptors use it

NAMESPACE = '/tbm'
"""Default node namespace; the topics of docs/INTERFACE.md are relative to it."""


CLOCK = 'clock'
"""The lockstep's clock topic, relative: each machine's own (/tbm/clock); the plant publishes
the global /clock for use_sim_time nodes only with ``global_clock``."""

# --------------------------------------------------------------------------------------------
# Pure Python part
# --------------------------------------------------------------------------------------------


def relative(topic: str) -> str:
    """An interface topic relative to the node namespace: '/tbm/zone_0/state' ->
    'zone_0/state'.

    Nodes live in the namespace /tbm by default, so a second machine runs under
    ``--ros-args -r __ns:=/tbm2``.
    """
    prefix = NAMESPACE + '/'
    return topic[len(prefix):] if topic.startswith(prefix) else topic


def zone_topic(zone_id: int, leaf: str) -> str:
    """'zone_<i>/<leaf>', relative to the node namespace."""
    return relative(m.zone_topic(zone_id, leaf))


def period_ns(period_s: float) -> int:
    """A period in integer nanoseconds, as the embedded runner stamps (n * round(h * 1e9))."""
    return round(period_s * 1e9)


def sim_time(stamp_ns: int, h: float) -> float:
    """Simulation time of a stamp: ``n * h`` for stamp ``n * round(h 1e9)``, exactly the float
    the embedded runner passes (t = n h); ``stamp * 1e-9`` for a stamp off that grid."""
    n, rest = divmod(int(stamp_ns), period_ns(h))
    return n * h if rest == 0 else stamp_ns * 1e-9


def stamp_ns(stamped: Any) -> int:
    """Nanoseconds of a std_msgs/Header or a builtin_interfaces/Time."""
    t = getattr(stamped, 'stamp', stamped)
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def cdr_stamp_ns(data: bytes) -> int | None:
    """The first builtin_interfaces/Time of a serialized message — header.stamp of every
    tbm_thrust_msgs message, ``clock`` of rosgraph_msgs/Clock — or None if too short.

    CDR: a 4-byte encapsulation header (byte 1: 0 big endian, 1 little endian), then
    int32 sec and uint32 nanosec.
    """
    if len(data) < 12:
        return None
    order = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


class PeriodWatch:
    """A controller's check of the plant's pace (pure Python; the nodes log what it returns).

    ``observe(stamp, wall)`` once per step answered, stamps and wall time in ns; it returns
    warnings, each kind at most once per ``every`` ns of wall time, for as long as the
    problem lasts:

    * ``period``: the plant's step is not this controller's ``control_period`` — a stamp that
      is not a multiple of it, or a smallest gap between stamps (over at least ``min_steps``
      steps) other than it. A timeout's longer gap alone is no mismatch.
    * ``pace`` (realtime mode only): simulated time advancing at more than twice or less than
      half the wall clock over ``window`` ns — the plant is in lockstep (or overloaded), and
      a realtime controller takes the newest set point instead of the step's.
    """

    def __init__(self, h_ns: int, realtime: bool, every: int = 10_000_000_000,
                 min_steps: int = 10, window: int = 5_000_000_000) -> None:
        self.h_ns, self.realtime, self.every = h_ns, realtime, every
        self.min_steps, self.window = min_steps, window
        self.last: int | None = None
        self.min_gap: int | None = None
        self.gaps = 0
        self.start: tuple[int, int] | None = None
        self.said: dict[str, int] = {}

    def _say(self, kind: str, wall: int, text: str, out: list[str]) -> None:
        if wall - self.said.get(kind, -self.every) >= self.every:
            self.said[kind] = wall
            out.append(text)

    def observe(self, stamp: int, wall: int) -> list[str]:
        """Warnings for this step (usually none)."""
        out: list[str] = []
        h = self.h_ns
        if stamp % h:
            self._say('period', wall, f'the plant stamps t = {stamp * 1e-9:g} s, not a '
                      f'multiple of control_period = {h * 1e-9:g} s: set the same '
                      'control_period on the plant and this controller', out)
        if self.last is not None and stamp > self.last:
            gap = stamp - self.last
            self.min_gap = gap if self.min_gap is None else min(self.min_gap, gap)
            self.gaps += 1
            if self.gaps >= self.min_steps and self.min_gap != h:
                self._say('period', wall, f'the plant steps every {self.min_gap * 1e-9:g} s '
                          f'but control_period = {h * 1e-9:g} s: the controller integrates '
                          'with the wrong dt; set the same control_period on both', out)
        if stamp != self.last:
            self.last = stamp
        if self.realtime:
            if self.start is None or stamp < self.start[0]:
                self.start = (stamp, wall)
            elif wall - self.start[1] >= self.window:
                pace = (stamp - self.start[0]) / (wall - self.start[1])
                if pace > 2.0 or pace < 0.5:
                    self._say('pace', wall, f'states arrive at {pace:.2g}x real time: the '
                              'plant is not in realtime mode (lockstep?); run this '
                              'controller with mode:=lockstep to answer each step with its '
                              'own set point', out)
                self.start = (stamp, wall)
        return out


class StepInputs:
    """The inputs a node needs for one step, matched by header stamp (the lockstep rule), or
    the newest of each (realtime).

    ``add(key, stamp, value)`` returns ``(stamp, {key: value})`` when a step is complete:

    * lockstep: every key has a value with that same stamp. Older stamps are dropped once a
      newer step completes; a stamp at or before the last completed step is ignored (the
      caller answers a repeated one from its cache, see :attr:`done`).
    * realtime: ``key`` is the trigger and every key has had some value: the newest values
      are used whatever their stamps.
    """

    def __init__(self, keys: Iterable[str], lockstep: bool = True, trigger: str | None = None,
                 max_pending: int = 1000) -> None:
        self.keys = frozenset(keys)
        if not self.keys:
            raise ValueError('StepInputs needs at least one key')
        self.lockstep = lockstep
        self.trigger = trigger
        self.max_pending = max_pending
        self.done: int | None = None
        """Stamp of the last completed step (None before the first)."""
        self._pending: dict[int, dict[str, Any]] = {}
        self._latest: dict[str, Any] = {}

    def add(self, key: str, stamp: int, value: Any) -> tuple[int, dict[str, Any]] | None:
        """Record an input; the complete step's inputs if this completes one."""
        if key not in self.keys:
            raise KeyError(f'unexpected input {key!r}; expected {sorted(self.keys)}')
        if not self.lockstep:
            self._latest[key] = value
            triggered = self.trigger is None or key == self.trigger
            if (triggered and len(self._latest) == len(self.keys)
                    and (self.done is None or stamp > self.done)):
                self.done = stamp
                return stamp, dict(self._latest)
            return None
        if self.done is not None and stamp <= self.done:
            return None
        slot = self._pending.setdefault(stamp, {})
        slot[key] = value
        if len(slot) == len(self.keys):
            self.done = stamp
            for s in [s for s in self._pending if s <= stamp]:
                del self._pending[s]
            return stamp, slot
        if len(self._pending) > self.max_pending:
            del self._pending[min(self._pending)]
        return None

    def missing(self, stamp: int) -> list[str]:
        """Keys still missing for ``stamp`` (lockstep)."""
        return sorted(self.keys - set(self._pending.get(stamp, {})))


REJECT_REASONS = {
    'wrong-zone': 'zone_id differs from the topic\'s zone',
    'not-controlled': 'zone not in the plant\'s zones: it holds a zero command',
    'future-stamp': 'stamped after the current step',
    'stale-stamp': 'stamped before the current step: late, or from another run',
    'conflicting': 'a second, different answer to a step already answered',
    'non-finite': 'NaN or inf input: the last valid command is held',
    'unsolicited': 'before the first step was published',
}
"""Why the plant does not apply a command (:class:`CommandGate`)."""


@dataclasses.dataclass(frozen=True)
class CommandVerdict:
    """What the plant does with one command message.

    ``apply``: take ``u1``, ``u2`` (clamped into [0, 1]) as the zone's command; ``answer``: the
    message answers the current step (lockstep); ``reason``: why it was rejected (a key of
    :data:`REJECT_REASONS`), or ``'clamped'``, or None.
    """

    apply: bool
    answer: bool
    u1: float = 0.0
    u2: float = 0.0
    reason: str | None = None


def _same(a: tuple[float, float], b: tuple[float, float]) -> bool:
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))


class CommandGate:
    """Which commands of one zone's topic the plant applies (docs/ROS.md, "Faults").

    Lockstep: only a command from the zone it names, for a zone the plant controls, stamped
    with the current step; its finite inputs are clamped into [0, 1] (counted as
    ``clamped``), a non-finite one answers the step but the last valid command is held. A
    repetition of the applied message (same stamp and inputs, e.g. a re-sent step answered
    from a cache) is ignored silently; anything else is rejected and counted per message in
    :attr:`counts`. Realtime: the newest command not stamped after the current step.
    """

    def __init__(self, zone_id: int, controlled: bool, lockstep: bool) -> None:
        self.zone_id = zone_id
        self.controlled = controlled
        self.lockstep = lockstep
        self.counts: dict[str, int] = {}
        """Reason -> messages (rejections and ``clamped``)."""
        self._last: tuple[int, tuple[float, float]] | None = None

    @property
    def rejected(self) -> int:
        """Commands not applied (every reason but ``clamped``)."""
        return sum(n for r, n in self.counts.items() if r != 'clamped')

    def check(self, zone_id: int, stamp: int, u1: float, u2: float,
              current: int | None) -> CommandVerdict:
        """The verdict on a command message; ``current`` is the stamp of the step the plant
        publishes now (None before the first)."""
        verdict = self._verdict(zone_id, stamp, float(u1), float(u2), current)
        if verdict.reason is not None:
            self.counts[verdict.reason] = self.counts.get(verdict.reason, 0) + 1
        return verdict

    def _verdict(self, zone_id: int, stamp: int, u1: float, u2: float,
                 current: int | None) -> CommandVerdict:
        if zone_id != self.zone_id:
            return CommandVerdict(False, False, reason='wrong-zone')
        if not self.controlled:
            return CommandVerdict(False, False, reason='not-controlled')
        if current is None:
            return CommandVerdict(False, False, reason='unsolicited')
        if self._last is not None and stamp == self._last[0]:
            if _same((u1, u2), self._last[1]):  # the same answer again: harmless
                return CommandVerdict(False, stamp == current and self.lockstep)
            return CommandVerdict(False, False, reason='conflicting')
        if stamp > current:
            return CommandVerdict(False, False, reason='future-stamp')
        if (stamp < current if self.lockstep
                else self._last is not None and stamp < self._last[0]):
            return CommandVerdict(False, False, reason='stale-stamp')
        self._last = (stamp, (u1, u2))
        if not (math.isfinite(u1) and math.isfinite(u2)):
            return CommandVerdict(False, True, reason='non-finite')
        c1, c2 = min(max(u1, 0.0), 1.0), min(max(u2, 0.0), 1.0)
        return CommandVerdict(True, True, c1, c2,
                              'clamped' if (c1, c2) != (u1, u2) else None)

    def summary(self) -> str:
        """'3 rejected (future-stamp 2, wrong-zone 1), 1 clamped' ('' if nothing)."""
        rejected = {r: n for r, n in sorted(self.counts.items()) if r != 'clamped'}
        parts = []
        if rejected:
            parts.append(f'{sum(rejected.values())} rejected ('
                         + ', '.join(f'{r} {n}' for r, n in rejected.items()) + ')')
        if self.counts.get('clamped'):
            parts.append(f'{self.counts["clamped"]} clamped into [0, 1]')
        return ', '.join(parts)


class Throttle:
    """At most one report per key every ``period`` ns (the first at once)."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self._last: dict[Any, int] = {}

    def __call__(self, key: Any, now_ns: int) -> bool:
        last = self._last.get(key)
        if last is not None and now_ns - last < self.period_ns:
            return False
        self._last[key] = now_ns
        return True

    def reset(self, key: Any) -> None:
        """The next report for ``key`` goes out at once."""
        self._last.pop(key, None)


def sensors_from(msg: Any) -> ZoneSensorsData:
    """A ZoneSensors message (or anything with its fields) as a controller's readings."""
    return ZoneSensorsData(pressure=float(msg.pressure), stroke=float(msg.stroke))


# --------------------------------------------------------------------------------------------
# rclpy helpers (imports inside, so that this module imports without ROS)
# --------------------------------------------------------------------------------------------


def loop_qos(depth: int = 10) -> Any:
    """QoS of the loop topics: reliable, volatile, keep last ``depth`` (rclcpp's default
    publisher QoS — what ``ros2 topic pub/echo`` and rosbag2 match without options). The
    lockstep never has more than one sample per topic in flight."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def fill(msg_class: Any, values: Mapping[str, Any]) -> Any:
    """A message of ``msg_class`` filled from a :mod:`tbm_thrust_control.messages` dict (the same
    dicts the embedded runner writes to its bags)."""
    from rosidl_runtime_py.set_message import set_message_fields

    msg = msg_class()
    set_message_fields(msg, values)
    return msg


def diagnostic_array(values: Mapping[str, Any]) -> Any:
    """diagnostic_msgs/DiagnosticArray from a :func:`tbm_thrust_control.messages.diagnostic_array`
    dict (``byte level`` is a one-byte ``bytes`` in rclpy)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    msg = DiagnosticArray()
    set_fields = fill
    msg.header = set_fields(type(msg.header), values['header'])
    for st in values['status']:
        status = DiagnosticStatus(name=st['name'], message=st['message'],
                                  hardware_id=st['hardware_id'],
                                  values=[KeyValue(key=kv['key'], value=kv['value'])
                                          for kv in st['values']])
        status.level = bytes([int(st['level'])])
        msg.status.append(status)
    return msg


def steady_clock() -> Any:
    """A steady (monotonic wall) clock for the nodes' own timers, independent of /clock."""
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def create_node(factory: Callable[[], Any], name: str) -> Any:
    """``factory()``, or — on a configuration error (bad parameter value, unknown scenario or
    controller) — the reason logged on one line and exit status 2, after rclpy.try_shutdown."""
    import rclpy
    from rclpy.exceptions import ParameterException

    try:
        return factory()
    except (InputError, ParameterException, ValueError) as exc:
        rclpy.logging.get_logger(name).fatal(f'{name}: {exc}')
        rclpy.try_shutdown()
        raise SystemExit(2) from None


def non_ros_args(args: Sequence[str] | None) -> list[str]:
    """Command-line arguments that are not ROS arguments, without the program name."""
    import sys

    from rclpy.utilities import remove_ros_args

    return remove_ros_args(args=list(sys.argv if args is None else args))[1:]


