"""Glue shared by the ROS 2 nodes of tbm_thrust_sim and tbm_thrust_control.

Two halves:

* Pure Python, no rclpy (importable and testable without ROS): topic names relative to the
  node namespace, stamp <-> simulation time, the lockstep input matcher
  :class:`StepInputs` and the attitude controller's per-step function :func:`attitude_step`
  — a piece of the embedded shield loop that the core does not have as a function; it
  belongs in tbm_thrust_sim.shield_runner and is here only until it moves.
* rclpy helpers (rclpy and the message packages are imported inside the functions, so this
  module imports without ROS): parameter descriptors built from the
  :mod:`tbm_thrust_control.spec` metadata, the QoS of the loop topics, messages filled from the
  dicts of :mod:`tbm_thrust_sim.messages`, node creation with one-line configuration errors.
"""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from tbm_thrust_control.base import ZoneSensorsData
from tbm_thrust_control.spec import InputError, ParamInfo, check_value
from tbm_thrust_control.spec import info as spec_info
from tbm_thrust_sim import messages as m
from tbm_thrust_sim.shield_runner import AttitudeStepResult, attitude_step  # noqa: F401

NAMESPACE = '/tbm'
"""Default node namespace; the topics of docs/INTERFACE.md are relative to it."""

MODES = ('lockstep', 'realtime')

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


def sensors_from(msg: Any) -> ZoneSensorsData:
    """A ZoneSensors message (or anything with its fields) as a controller's readings."""
    return ZoneSensorsData(pressure=float(msg.pressure), stroke=float(msg.stroke))


@dataclasses.dataclass(frozen=True)
class SpecParam:
    """One ROS parameter made from a field of a :mod:`tbm_thrust_control.spec` dataclass."""

    name: str       # ROS name, e.g. 'pid.speed_kp' or 'plant.V_dead'
    field: str      # dataclass field name
    value: float
    info: ParamInfo


def param_prefix(name: str) -> str:
    """A registry name as a ROS parameter prefix ('pid-paper' -> 'pid_paper')."""
    return name.replace('-', '_')


def spec_params(obj: Any, prefix: str, skip: Iterable[str] = ()) -> list[SpecParam]:
    """Parameters for every ranged field of the dataclass instance ``obj``: ROS name
    ``<prefix>.<field>``, default the instance's value (a float, so ``ros2 param set`` takes
    ``1.0``-style values), range and unit from the field's ParamInfo."""
    skipped = set(skip)
    out = []
    for f in dataclasses.fields(obj):
        if 'info' in f.metadata and f.name not in skipped:
            out.append(SpecParam(f'{prefix}.{f.name}', f.name, float(getattr(obj, f.name)),
                                 f.metadata['info']))
    return out


def overrides_of(params: Sequence[SpecParam], values: Mapping[str, Any]) -> dict[str, float]:
    """Field -> value for the parameters whose value (by ROS name in ``values``) differs from
    the default."""
    out = {}
    for p in params:
        v = values.get(p.name, p.value)
        if float(v) != p.value:
            out[p.field] = float(v)
    return out


def check_mode(mode: str) -> str:
    """``mode`` if it is lockstep or realtime, else :class:`InputError`."""
    if mode not in MODES:
        raise InputError(f'mode = {mode!r}; allowed: {", ".join(MODES)}')
    return mode


def check_divides(control_period: float, rate: float, what: str) -> int:
    """Control periods per ``1/rate`` (a whole number >= 1), else :class:`InputError`."""
    ratio = 1.0 / (rate * control_period)
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6:
        raise InputError(f'{what} = {rate:g} Hz must divide the control rate '
                         f'{1 / control_period:g} Hz into whole steps')
    return round(ratio)


# --------------------------------------------------------------------------------------------
# rclpy helpers (imports inside, so that this module imports without ROS)
# --------------------------------------------------------------------------------------------


def descriptor(info: ParamInfo | None = None, *, doc: str = '', read_only: bool = False,
               integer_range: tuple[int, int] | None = None,
               additional_constraints: str = '') -> Any:
    """A ParameterDescriptor: description '<doc> [unit]', floating-point range from
    ``info`` (lo .. hi, step 0), or an integer range."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(read_only=read_only)
    if info is not None:
        d.description = f'{info.doc} [{info.unit}]'
        d.floating_point_range = [FloatingPointRange(from_value=float(info.lo),
                                                     to_value=float(info.hi), step=0.0)]
    else:
        d.description = doc
    if integer_range is not None:
        d.integer_range = [IntegerRange(from_value=integer_range[0],
                                        to_value=integer_range[1], step=1)]
    if additional_constraints:
        d.additional_constraints = additional_constraints
    return d


def declare_spec(node: Any, params: Sequence[SpecParam], read_only: bool) -> dict[str, float]:
    """Declare ``params`` on ``node``; ROS name -> value (overrides applied)."""
    values = {}
    for p in params:
        values[p.name] = float(node.declare_parameter(
            p.name, p.value, descriptor(p.info, read_only=read_only)).value)
    return values


def declare_control_period(node: Any, doc: str) -> float:
    """Declare the read-only ``control_period`` (s; range of the embedded runner's
    run.control_period) and return it."""
    from tbm_thrust_sim.runner import RunParams

    pinfo = dataclasses.replace(spec_info(RunParams, 'control_period'), doc=doc)
    h = float(node.declare_parameter('control_period', RunParams.control_period,
                                     descriptor(pinfo, read_only=True)).value)
    check_value('', 'control_period', h, pinfo)
    return h


def loop_qos(depth: int = 10) -> Any:
    """QoS of the loop topics: reliable, volatile, keep last ``depth`` (rclcpp's default
    publisher QoS — what ``ros2 topic pub/echo`` and rosbag2 match without options). The
    lockstep never has more than one sample per topic in flight."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def fill(msg_class: Any, values: Mapping[str, Any]) -> Any:
    """A message of ``msg_class`` filled from a :mod:`tbm_thrust_sim.messages` dict (the same
    dicts the embedded runner writes to its bags)."""
    from rosidl_runtime_py.set_message import set_message_fields

    msg = msg_class()
    set_message_fields(msg, values)
    return msg


def diagnostic_array(values: Mapping[str, Any]) -> Any:
    """diagnostic_msgs/DiagnosticArray from a :func:`tbm_thrust_sim.messages.diagnostic_array`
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


def set_result(ok: bool, reason: str = '') -> Any:
    from rcl_interfaces.msg import SetParametersResult

    return SetParametersResult(successful=ok, reason=reason)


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
