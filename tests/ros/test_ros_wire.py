"""The nodes' CDR codec (tbm_thrust_control.wire) gives exactly rclpy's serialization (what
rmw_cyclonedds puts on the wire) for every loop message type, and rclpy reads its bytes."""

from __future__ import annotations

import random
import sys
from pathlib import Path

import pytest
import rosutil  # noqa: F401  (first: loopback DDS environment, skip without ROS)
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from rosidl_runtime_py.convert import message_to_ordereddict
from rosidl_runtime_py.set_message import set_message_fields
from rosidl_runtime_py.utilities import get_message

from tbm_thrust_control import wire

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tbm_thrust_control'))
from test_wire import sample


def _plain(d: object) -> object:
    """An ordered dict of a message as plain dicts and lists."""
    if isinstance(d, dict):
        return {k: _plain(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)) or type(d).__name__ == 'array':
        return [_plain(v) for v in d]  # type: ignore[union-attr]
    return d


@pytest.mark.parametrize('type_name', sorted(wire.FIELDS))
def test_bytes_equal_rclpy_serialization(type_name: str) -> None:
    cls = get_message(type_name)
    encode, decode = wire.encoder(type_name), wire.decoder(type_name)
    rng = random.Random(5)
    for k in range(100):
        values = sample(type_name, rng, frame_id=['', 'map'][k % 2])
        msg = cls()
        set_message_fields(msg, values)
        ours = encode(values)
        assert ours == serialize_message(msg)
        assert _plain(message_to_ordereddict(deserialize_message(ours, cls))) == values
        assert decode(serialize_message(msg))['stamp'] == (
            values['header']['stamp']['sec'] * 1_000_000_000
            + values['header']['stamp']['nanosec'])


def test_clock() -> None:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 42, 1_000_000
    assert wire.encode_clock(42_001_000_000) == serialize_message(msg)
    assert wire.decode_clock(serialize_message(msg)) == 42_001_000_000
