"""The flat CDR encoder gives the bytes mcap-ros2-support gives, for every flat type."""

from __future__ import annotations

import random

import pytest
from mcap_ros2._dynamic import serialize_dynamic

from tbm_thrust_sim.bags import cdr, msgdefs

FLAT = ['tbm_thrust_msgs/msg/ZoneState', 'tbm_thrust_msgs/msg/ZoneSetpoint',
        'tbm_thrust_msgs/msg/ZoneCommand', 'tbm_thrust_msgs/msg/ShieldAttitude',
        'tbm_thrust_msgs/msg/AttitudeSetpoint']


def sample(type_name: str, rng: random.Random) -> dict:
    msg: dict = {'header': {'stamp': {'sec': rng.randrange(0, 2**31),
                                      'nanosec': rng.randrange(0, 10**9)}, 'frame_id': ''}}
    for t, name in msgdefs.fields(type_name)[1:]:
        msg[name] = (rng.randrange(0, 4) if t == 'uint8' else rng.randrange(0, 2**32)
                     if t == 'uint32' else rng.uniform(-1e7, 1e7))
    return msg


@pytest.mark.parametrize('type_name', FLAT)
def test_bytes_equal_mcap_ros2(type_name: str) -> None:
    flat = cdr.flat_encoder(msgdefs.fields(type_name))
    assert flat is not None
    encode, _ = flat
    dynamic = serialize_dynamic(type_name, msgdefs.schema_text(type_name))[type_name]
    rng = random.Random(7)
    for _ in range(50):
        msg = sample(type_name, rng)
        ours, theirs = encode(msg), dynamic(msg)
        # identical up to trailing alignment padding (mcap-ros2-support pads to 4 bytes)
        assert ours == theirs[: len(ours)]
        assert set(theirs[len(ours):]) <= {0}


def test_not_flat_types_and_frame_ids() -> None:
    assert cdr.flat_encoder(msgdefs.fields('tbm_thrust_msgs/msg/ControllerState')) is None
    encode, _ = cdr.flat_encoder(msgdefs.fields('tbm_thrust_msgs/msg/ZoneCommand')) or (None, [])
    assert encode is not None
    msg = {'header': {'stamp': {'sec': 1, 'nanosec': 2}, 'frame_id': 'shield'}, 'zone_id': 1,
           'pfcv_input': 0.5, 'pprv_input': 0.2}
    with pytest.raises(cdr.NotFlatError):
        encode(msg)
