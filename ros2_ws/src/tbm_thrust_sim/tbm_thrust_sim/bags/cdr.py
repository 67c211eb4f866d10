"""Fast CDR encoding for flat messages: a std_msgs/Header with an empty frame_id followed by
fixed-size primitive fields — ZoneState, ZoneSetpoint, ZoneCommand, ShieldAttitude,
AttitudeSetpoint.

Why: mcap-ros2-support's dynamic encoder takes ~18 us per message (54 000 messages/s,
measured), so recording a 60-min four-zone run at 100 Hz (6.8 M messages) would spend
two minutes encoding. One precompiled ``struct`` per type does the same in ~1 us. Anything
else (strings, arrays, a non-empty frame_id) falls back to mcap-ros2-support, and
``tests/tbm_thrust_sim/bags/test_cdr.py`` checks the bytes against it for every flat type.

Layout (XCDR1, little endian): 4-byte encapsulation header 00 01 00 00, then the fields,
each aligned to its size relative to the end of the encapsulation header.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any

ENCAPSULATION = b'\x00\x01\x00\x00'
_PRIMITIVES = {'float64': ('d', 8), 'float32': ('f', 4), 'int64': ('q', 8), 'uint64': ('Q', 8),
               'int32': ('i', 4), 'uint32': ('I', 4), 'int16': ('h', 2), 'uint16': ('H', 2),
               'int8': ('b', 1), 'uint8': ('B', 1), 'byte': ('B', 1), 'char': ('B', 1),
               'bool': ('?', 1)}
HEADER_TYPES = ('std_msgs/Header', 'Header')

Encoder = Callable[[Mapping[str, Any]], bytes]


def flat_encoder(fields: Sequence[tuple[str, str]]) -> tuple[Encoder, list[str]] | None:
    """(encoder, field names) for a flat type, or None if the type is not flat.

    The encoder takes the message dict and returns the CDR bytes, or raises
    :class:`NotFlatError` when the header's frame_id is not empty (the caller falls back).
    """
    if not fields or fields[0][0] not in HEADER_TYPES or any(
            t not in _PRIMITIVES for t, _ in fields[1:]):
        return None
    # header: int32 sec, uint32 nanosec, uint32 string length (1), one NUL byte -> offset 13
    fmt, offset = ['<4siII', 'x'], 13
    names = [name for _, name in fields[1:]]
    for t, _ in fields[1:]:
        code, size = _PRIMITIVES[t]
        pad = -offset % size
        fmt.append('x' * pad + code)
        offset += pad + size
    packer = struct.Struct(''.join(fmt))
    pack = packer.pack

    def encode(msg: Mapping[str, Any]) -> bytes:
        h = msg['header']
        if h['frame_id']:
            raise NotFlatError
        stamp = h['stamp']
        return pack(ENCAPSULATION, stamp['sec'], stamp['nanosec'], 1,
                    *[msg[n] for n in names])

    return encode, [fields[0][1], *names]


class NotFlatError(Exception):
    """This message cannot use the flat encoder (non-empty frame_id)."""
