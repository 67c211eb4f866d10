"""The nodes' CDR codec (tbm_thrust_control.wire) against the .msg files and
mcap-ros2-support's encoder and decoder, for every loop message type (rclpy's own
serialization: tests/ros/test_ros_wire.py)."""

from __future__ import annotations

import random
import struct
from typing import Any

import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from tbm_thrust_control import wire
from tbm_thrust_sim.bags import msgdefs

TYPES = sorted(wire.FIELDS)


def sample(type_name: str, rng: random.Random, frame_id: str = '') -> dict[str, Any]:
    """A message dict with random values (strings and sequences of random lengths)."""
    msg: dict[str, Any] = {'header': {'stamp': {'sec': rng.randrange(0, 2**31),
                                                'nanosec': rng.randrange(0, 10**9)},
                                      'frame_id': frame_id}}
    for t, name in wire.FIELDS[type_name][1:]:
        msg[name] = (rng.randrange(0, 256) if t == 'uint8' else
                     rng.randrange(0, 2**32) if t == 'uint32' else
                     rng.random() < 0.5 if t == 'bool' else
                     rng.choice(['', 'pid', 'asmc', 'pid-paper']) if t == 'string' else
                     [rng.uniform(-1e7, 1e7) for _ in range(rng.randrange(0, 6))]
                     if t.endswith('[]') else rng.uniform(-1e7, 1e7))
    return msg


@pytest.mark.parametrize('type_name', TYPES)
def test_fields_are_the_msg_files(type_name: str) -> None:
    assert list(wire.FIELDS[type_name]) == msgdefs.fields(type_name)


@pytest.mark.parametrize('type_name', TYPES)
def test_bytes_equal_mcap_ros2_and_decode_back(type_name: str) -> None:
    encode, decode = wire.encoder(type_name), wire.decoder(type_name)
    dynamic = serialize_dynamic(type_name, msgdefs.schema_text(type_name))[type_name]
    rng = random.Random(11)
    for k in range(60):
        msg = sample(type_name, rng, frame_id=['', 'map', 'base_link'][k % 3])
        ours, theirs = encode(msg), dynamic(msg)
        # identical up to trailing alignment padding (mcap-ros2-support pads to 4 bytes)
        assert ours == theirs[: len(ours)]
        assert set(theirs[len(ours):]) <= {0}
        back = decode(ours)
        stamp = msg['header']['stamp']
        assert back['stamp'] == stamp['sec'] * 1_000_000_000 + stamp['nanosec']
        assert back['frame_id'] == msg['header']['frame_id']
        assert {n: back[n] for _, n in wire.FIELDS[type_name][1:]} == {
            n: msg[n] for _, n in wire.FIELDS[type_name][1:]}
        assert decode(theirs) == back  # the padded form decodes alike


@pytest.mark.parametrize('type_name', TYPES)
def test_generic_decoder_reads_our_bytes(type_name: str) -> None:
    msg = sample(type_name, random.Random(3), frame_id='odom')
    schema = msgdefs.schema_text(type_name)
    decoded = generate_dynamic(type_name, schema)[type_name](wire.encoder(type_name)(msg))
    for _, name in wire.FIELDS[type_name][1:]:
        value = getattr(decoded, name)
        assert (list(value) if isinstance(value, (list, tuple)) else value) == msg[name]


def test_big_endian_and_bad_bytes() -> None:
    t = 'tbm_thrust_msgs/msg/ZoneCommand'
    # header 00 00 = CDR big endian: sec, nanosec, frame_id length 1 + NUL, then the fields
    data = (b'\x00\x00\x00\x00' + struct.pack('>iII', 5, 7, 1) + b'\x00' + struct.pack('>B', 2)
            + b'\x00' * 2 + struct.pack('>dd', 0.25, 0.75))
    assert wire.decoder(t)(data) == {'stamp': 5_000_000_007, 'frame_id': '', 'zone_id': 2,
                                     'pfcv_input': 0.25, 'pprv_input': 0.75}
    with pytest.raises(ValueError, match='not a tbm_thrust_msgs/msg/ZoneCommand'):
        wire.decoder(t)(data[:20])
    assert wire.decode_clock(wire.encode_clock(12_000_000_345)) == 12_000_000_345
    with pytest.raises(ValueError, match='not a rosgraph_msgs/msg/Clock'):
        wire.decode_clock(b'\x00\x01')
