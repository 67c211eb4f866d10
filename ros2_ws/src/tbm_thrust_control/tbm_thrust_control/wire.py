"""CDR (the DDS wire format) of the loop messages, in pure Python: the nodes' fast path.

Why: rclpy converts a message object to C and back field by field (nested Header included),
and ``rosidl_runtime_py.set_message_fields`` fills one from a dict with type introspection:
measured on this 2-core machine ~90 us to fill a ZoneState from its dict and ~60-250 us to
publish it, ~50 us to take one — per message, eleven messages per step for the plant. The
nodes instead publish the serialized bytes (``Publisher.publish(bytes)``) and subscribe raw
(``raw=True``): one precompiled :class:`struct.Struct` per shape, a few microseconds.

Encoding: the :mod:`tbm_thrust_control.messages` dicts (the same dicts the embedded runner
writes to its bags) -> bytes, so a node publishes exactly what the embedded runner records.
Decoding: bytes -> a dict with ``stamp`` (header stamp, ns; ``clock`` for
rosgraph_msgs/Clock), ``frame_id`` and the fields by name.

Layout (XCDR1 = plain CDR, what rmw_cyclonedds and rmw_fastrtps put on the wire): a 4-byte
encapsulation header (00 01 00 00: CDR little endian; 00 00: big endian, decoded too), then the
fields in .msg order, each primitive aligned to its size relative to the end of the
encapsulation header; a string is uint32 length (with the NUL) + bytes + NUL; a sequence is
uint32 count + elements. tests/ros/test_ros_wire.py checks the bytes against rclpy's own
serialization for every type, tests/tbm_thrust_control/test_wire.py against the .msg files and
mcap-ros2-support's encoder.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any

ENCAPSULATION_LE = b'\x00\x01\x00\x00'

_PRIM = {'float64': ('d', 8), 'float32': ('f', 4), 'int64': ('q', 8), 'uint64': ('Q', 8),
         'int32': ('i', 4), 'uint32': ('I', 4), 'int16': ('h', 2), 'uint16': ('H', 2),
         'int8': ('b', 1), 'uint8': ('B', 1), 'byte': ('B', 1), 'char': ('B', 1),
         'bool': ('?', 1)}

HEADER = 'std_msgs/Header'
FIELDS: dict[str, tuple[tuple[str, str], ...]] = {
    'tbm_thrust_msgs/msg/ZoneState': (
        (HEADER, 'header'), ('uint8', 'zone_id'), ('float64', 'pressure'),
        ('float64', 'speed'), ('float64', 'stroke'), ('float64', 'pfcv_flow'),
        ('float64', 'pprv_flow'), ('float64', 'pprv_pressure'), ('float64', 'load_force'),
        ('float64', 'pfcv_flow_rate'), ('float64', 'pprv_pressure_rate'),
        ('uint32', 'rejected_commands')),
    'tbm_thrust_msgs/msg/ZoneSensors': (
        (HEADER, 'header'), ('uint8', 'zone_id'), ('float64', 'pressure'),
        ('float64', 'stroke')),
    'tbm_thrust_msgs/msg/ZoneSetpoint': (
        (HEADER, 'header'), ('uint8', 'zone_id'), ('float64', 'speed'),
        ('float64', 'pressure')),
    'tbm_thrust_msgs/msg/ZoneCommand': (
        (HEADER, 'header'), ('uint8', 'zone_id'), ('float64', 'pfcv_input'),
        ('float64', 'pprv_input')),
    'tbm_thrust_msgs/msg/ShieldAttitude': (
        (HEADER, 'header'), ('float64', 'pitch'), ('float64', 'yaw'),
        ('float64', 'pitch_rate'), ('float64', 'yaw_rate'), ('float64', 'age')),
    'tbm_thrust_msgs/msg/AttitudeSetpoint': (
        (HEADER, 'header'), ('float64', 'pitch'), ('float64', 'yaw')),
    'tbm_thrust_msgs/msg/ControllerState': (
        (HEADER, 'header'), ('uint8', 'zone_id'), ('string', 'controller'),
        ('float64[]', 'sliding_surface'), ('float64[]', 'estimates'), ('bool', 'saturated'),
        ('uint32', 'rejected_inputs')),
}
"""Field (type, name) of each message type, in .msg order (a test checks them against the
.msg files)."""

CLOCK = 'rosgraph_msgs/msg/Clock'
_CLOCK = struct.Struct('<4siI')


class _Layout:
    """Struct formats of one type for each shape (lengths of its strings and sequences)."""

    def __init__(self, fields: Sequence[tuple[str, str]]) -> None:
        self.fields = tuple(fields)
        self._cache: dict[tuple[str, tuple[int, ...]], struct.Struct] = {}

    def struct(self, order: str, lengths: tuple[int, ...]) -> struct.Struct:
        """The Struct for byte order ``order`` and the lengths (strings in bytes without the
        NUL, sequences in elements) of the header's frame_id, then each variable field."""
        key = (order, lengths)
        s = self._cache.get(key)
        if s is None:
            s = self._cache[key] = struct.Struct(self._format(order, lengths))
        return s

    def _format(self, order: str, lengths: tuple[int, ...]) -> str:
        fmt = [order, '4s']
        offset = 0
        it = iter(lengths)

        def prim(code: str, size: int) -> None:
            nonlocal offset
            pad = -offset % size
            fmt.append('x' * pad + code)
            offset += pad + size

        def string(n: int) -> None:
            nonlocal offset
            prim('I', 4)
            fmt.append(f'{n}sx')
            offset += n + 1

        for ftype, _ in self.fields:
            if ftype == HEADER:
                prim('i', 4)
                prim('I', 4)
                string(next(it))
            elif ftype == 'string':
                string(next(it))
            elif ftype.endswith('[]'):
                code, size = _PRIM[ftype[:-2]]
                n = next(it)
                prim('I', 4)
                if n:
                    pad = -offset % size
                    fmt.append('x' * pad + code * n)
                    offset += pad + size * n
            else:
                prim(*_PRIM[ftype])
        return ''.join(fmt)


_LAYOUTS = {name: _Layout(fields) for name, fields in FIELDS.items()}


def encoder(type_name: str) -> Callable[[Mapping[str, Any]], bytes]:
    """A function: message dict (:mod:`tbm_thrust_control.messages`) -> CDR bytes (little
    endian) of ``type_name`` (a key of :data:`FIELDS`)."""
    layout = _LAYOUTS[type_name]
    fields = layout.fields[1:]
    variable = [(name, ftype == 'string') for ftype, name in fields
                if ftype == 'string' or ftype.endswith('[]')]
    if not variable:
        names = [name for _, name in fields]
        flat = layout.struct('<', (0,)).pack

        def encode_flat(msg: Mapping[str, Any]) -> bytes:
            h = msg['header']
            frame = h['frame_id'].encode()
            stamp = h['stamp']
            if frame:
                return layout.struct('<', (len(frame),)).pack(
                    ENCAPSULATION_LE, stamp['sec'], stamp['nanosec'], len(frame) + 1, frame,
                    *[msg[n] for n in names])
            return flat(ENCAPSULATION_LE, stamp['sec'], stamp['nanosec'], 1, b'',
                        *[msg[n] for n in names])
        return encode_flat

    def encode(msg: Mapping[str, Any]) -> bytes:
        h = msg['header']
        frame = h['frame_id'].encode()
        lengths = [len(frame)]
        values: list[Any] = [ENCAPSULATION_LE, h['stamp']['sec'], h['stamp']['nanosec'],
                             len(frame) + 1, frame]
        for ftype, name in fields:
            v = msg[name]
            if ftype == 'string':
                b = v.encode()
                lengths.append(len(b))
                values += (len(b) + 1, b)
            elif ftype.endswith('[]'):
                lengths.append(len(v))
                values.append(len(v))
                values += v
            else:
                values.append(v)
        return layout.struct('<', tuple(lengths)).pack(*values)
    return encode


def decoder(type_name: str) -> Callable[[bytes], dict[str, Any]]:
    """A function: CDR bytes of ``type_name`` (either byte order) -> dict with ``stamp`` (ns),
    ``frame_id`` and the fields (sequences as lists). ValueError for bytes that do not hold
    one message of the type."""
    layout = _LAYOUTS[type_name]
    fields = layout.fields[1:]
    flat = not any(t == 'string' or t.endswith('[]') for t, _ in fields)

    def decode(data: bytes) -> dict[str, Any]:
        try:
            order = '<' if data[1] & 1 else '>'
            frame_len = struct.unpack_from(order + 'I', data, 12)[0] - 1
            if flat:
                lengths: tuple[int, ...] = (frame_len,)
            else:
                lengths = _scan(order, data, layout, frame_len)
            s = layout.struct(order, lengths)
            values = s.unpack_from(data, 0)
        except (struct.error, IndexError) as exc:
            raise ValueError(f'not a {type_name}: {exc}') from None
        out: dict[str, Any] = {'stamp': values[1] * 1_000_000_000 + values[2],
                               'frame_id': values[4].decode()}
        i = 5
        it = iter(lengths[1:])
        for (ftype, name) in fields:
            if ftype == 'string':
                next(it)
                out[name] = values[i + 1].decode()
                i += 2
            elif ftype.endswith('[]'):
                n = next(it)
                out[name] = list(values[i + 1:i + 1 + n])
                i += 1 + n
            else:
                out[name] = values[i]
                i += 1
        return out

    return decode


def _scan(order: str, data: bytes, layout: _Layout, frame_len: int) -> tuple[int, ...]:
    """Lengths of the variable fields, read one after the other."""
    lengths = [frame_len]
    offset = 12 + frame_len + 1  # relative to the end of the encapsulation header
    for ftype, _ in layout.fields[1:]:
        if ftype == 'string' or ftype.endswith('[]'):
            offset += -offset % 4
            n = struct.unpack_from(order + 'I', data, 4 + offset)[0]
            offset += 4
            if ftype == 'string':
                lengths.append(n - 1)
                offset += n
            else:
                lengths.append(n)
                if n:
                    size = _PRIM[ftype[:-2]][1]
                    offset += -offset % size + size * n
        else:
            size = _PRIM[ftype][1]
            offset += -offset % size + size
    return tuple(lengths)


def encode_clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock at ``stamp_ns``."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return _CLOCK.pack(ENCAPSULATION_LE, sec, nanosec)


def decode_clock(data: bytes) -> int:
    """The time (ns) of a serialized rosgraph_msgs/Clock."""
    try:
        order = '<' if data[1] & 1 else '>'
        sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    except (struct.error, IndexError) as exc:
        raise ValueError(f'not a {CLOCK}: {exc}') from None
    return sec * 1_000_000_000 + nanosec
