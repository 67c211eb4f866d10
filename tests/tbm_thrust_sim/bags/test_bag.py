"""MCAP bags: round trips, the rosbag2/Foxglove layout (docs/INTERFACE.md), broken files."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tbm_thrust_sim.bags import bag, msgdefs
from tbm_thrust_sim.bags.bag import BagError, BagReader, BagWriter, QosProfile

S = 1_000_000_000  # ns per s


def zone_state(stamp_ns: int, zone: int = 0) -> dict[str, Any]:
    return {'header': bag.header(stamp_ns, 'zone'), 'zone_id': zone, 'pressure': 6.37e6 + zone,
            'speed': 1.5e-4, 'stroke': 0.123456789, 'pfcv_flow': 4.71e-6, 'pprv_flow': 0.0,
            'pprv_pressure': 6.45e6, 'load_force': 2.0e5 + stamp_ns * 1e-9,
            'pfcv_flow_rate': -1.25e-7, 'pprv_pressure_rate': 3.5e4, 'rejected_commands': 7}


def samples(stamp_ns: int) -> list[tuple[str, str, dict[str, Any]]]:
    """(topic, type, message) for every message type of the suite, plus /clock."""
    h = bag.header(stamp_ns)
    t = 'tbm_thrust_msgs/msg/'
    return [
        ('/tbm/zone_1/state', t + 'ZoneState', zone_state(stamp_ns, 1)),
        ('/tbm/zone_1/setpoint', t + 'ZoneSetpoint',
         {'header': h, 'zone_id': 1, 'speed': 1.6e-4, 'pressure': 6.4e6}),
        ('/tbm/zone_1/command', t + 'ZoneCommand',
         {'header': h, 'zone_id': 1, 'pfcv_input': 0.25, 'pprv_input': 1 / 3}),
        ('/tbm/attitude', t + 'ShieldAttitude',
         {'header': h, 'pitch': 0.01018, 'yaw': -0.0139, 'pitch_rate': 1e-9, 'yaw_rate': -2e-9,
          'age': 1.0}),
        ('/tbm/attitude/setpoint', t + 'AttitudeSetpoint',
         {'header': h, 'pitch': 0.00873, 'yaw': 0.0125}),
        ('/tbm/attitude/controller_state', t + 'ControllerState',
         {'header': h, 'zone_id': 255, 'controller': 'attitude_smc',
          'sliding_surface': [0.5, -1e-300], 'estimates': [], 'saturated': True,
          'rejected_inputs': 0}),
        ('/tbm/zone_1/controller_state', t + 'ControllerState',
         {'header': h, 'zone_id': 1, 'controller': 'asmc', 'sliding_surface': [],
          'estimates': [1.0, 2.0, 3.0], 'saturated': False, 'rejected_inputs': 3}),
        ('/clock', 'rosgraph_msgs/msg/Clock', {'clock': h['stamp']}),
    ]


def write_samples(path: Path, steps: int = 3,
                  **kwargs: Any) -> list[tuple[str, str, dict[str, Any], int]]:
    written = []
    with BagWriter(path, **kwargs) as writer:
        for k in range(steps):
            stamp = k * S // 10 + 7
            for topic, msgtype, msg in samples(stamp):
                writer.write(topic, msgtype, msg, stamp)
                written.append((topic, msgtype, msg, stamp))
    return written


def many_states(path: Path, n: int = 3000, chunk_size: int = 2048) -> None:
    with BagWriter(path, chunk_size=chunk_size) as writer:
        for k in range(n):
            writer.write('/tbm/zone_0/state', 'tbm_thrust_msgs/msg/ZoneState',
                         zone_state(k * 1_000_000), k * 1_000_000)


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """Just enough YAML for rosbag2's offered_qos_profiles (a list of flat/nested maps)."""
    profiles: list[dict[str, Any]] = []
    for line in text.split('\n'):
        if line.startswith('- '):
            profiles.append({})
            line = '  ' + line[2:]
        indent = len(line) - len(line.lstrip())
        key, _, value = line.strip().partition(':')
        if indent == 2:
            profiles[-1][key] = value.strip() or {}
            parent = key
        else:
            assert indent == 4
            profiles[-1][parent][key] = int(value)
    return profiles


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_round_trip_every_type_exactly(tmp_path: Path, compression: str) -> None:
    path = tmp_path / 'run.mcap'
    written = write_samples(path, compression=compression)
    read = list(bag.read_messages(path))
    assert [(m.topic, m.msgtype, m.log_time_ns) for m in read] == [
        (t, ty, s) for t, ty, _, s in written]
    for m, (_, _, msg, _) in zip(read, written, strict=True):
        assert bag.to_dict(m.msg) == msg


def test_topic_filter_and_bag_topics(tmp_path: Path) -> None:
    path = tmp_path / 'run.mcap'
    write_samples(path)
    assert bag.bag_topics(path) == {t: ty for t, ty, _ in samples(0)}
    read = list(bag.read_messages(path, topics=['/tbm/attitude', '/clock']))
    assert {m.topic for m in read} == {'/tbm/attitude', '/clock'}
    assert len(read) == 6


def test_generic_decode_with_mcap_only(tmp_path: Path) -> None:
    """Any ros2msg reader can decode the file from the schemas it holds."""
    path = tmp_path / 'run.mcap'
    written = write_samples(path, steps=2)
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    assert len(decoded) == len(written)
    for (schema, channel, message, msg), (topic, msgtype, expected, stamp) in zip(
            decoded, written, strict=True):
        assert channel.topic == topic
        assert schema is not None
        assert schema.name == msgtype
        assert message.log_time == message.publish_time == stamp
        if 'header' in expected:
            assert msg.header.stamp.sec == stamp // S
            assert msg.header.stamp.nanosec == stamp % S
            assert msg.header.frame_id == expected['header']['frame_id']
        for key, value in expected.items():
            if key != 'header':
                assert bag.to_dict(getattr(msg, key)) == value


def test_file_layout_matches_the_ros2_profile(tmp_path: Path) -> None:
    path = tmp_path / 'run.mcap'
    write_samples(path, steps=4)
    with open(path, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
    assert summary is not None
    assert summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == 4 * len(samples(0))
    assert stats.channel_count == len(samples(0))
    assert stats.schema_count == 7  # six types + Clock, ControllerState shared by two topics
    assert stats.message_start_time == 7
    assert stats.message_end_time == 3 * S // 10 + 7
    assert set(stats.channel_message_counts.values()) == {4}
    assert summary.chunk_indexes
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == 'cdr'
        assert schema.encoding == 'ros2msg'
        assert schema.data.decode() == msgdefs.schema_text(schema.name)
        assert schema.name == bag.bag_topics(path)[channel.topic]


def test_qos_metadata_is_rosbag2_jazzy_yaml(tmp_path: Path) -> None:
    path = tmp_path / 'run.mcap'
    clock_qos = QosProfile(reliability='best_effort', depth=1)
    write_samples(path, qos={'/clock': clock_qos})
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    infinite = {'sec': 9223372036, 'nsec': 854775807}
    for channel in summary.channels.values():
        [profile] = parse_qos_yaml(channel.metadata['offered_qos_profiles'])
        assert list(profile) == [
            'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']
        assert profile['reliability'] == (
            'best_effort' if channel.topic == '/clock' else 'reliable')
        assert profile['depth'] == ('1' if channel.topic == '/clock' else '10')
        assert profile['history'] == 'keep_last'
        assert profile['durability'] == 'volatile'
        assert profile['deadline'] == profile['lifespan'] == infinite
        assert profile['liveliness_lease_duration'] == infinite
        assert profile['liveliness'] == 'automatic'
        assert profile['avoid_ros_namespace_conventions'] == 'false'


def test_qos_yaml_exact_text() -> None:
    """Byte for byte what rosbag2 Jazzy's serialize_rclcpp_qos_vector (yaml-cpp) produces."""
    assert bag.qos_yaml([bag.DEFAULT_QOS]) == (
        '- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n'
        '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  liveliness: automatic\n'
        '  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  avoid_ros_namespace_conventions: false')


def test_log_time_override_keeps_publish_time_at_stamp(tmp_path: Path) -> None:
    path = tmp_path / 'rec.mcap'
    with BagWriter(path) as writer:
        writer.write('/tbm/zone_0/state', 'tbm_thrust_msgs/msg/ZoneState', zone_state(5 * S),
                     5 * S, log_time_ns=5 * S + 1234)
    with open(path, 'rb') as f:
        [(_, _, message)] = list(make_reader(f).iter_messages())
    assert (message.log_time, message.publish_time) == (5 * S + 1234, 5 * S)
    assert [m.log_time_ns for m in bag.read_messages(path)] == [5 * S + 1234]


def test_header_helper() -> None:
    assert bag.header(12 * S + 345, 'map') == {
        'stamp': {'sec': 12, 'nanosec': 345}, 'frame_id': 'map'}


def test_writer_rejects_bad_messages(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'x.mcap') as writer:
        msg = zone_state(0)
        del msg['pressure']
        with pytest.raises(ValueError, match='pressure'):
            writer.write('/a', 'tbm_thrust_msgs/msg/ZoneState', msg, 0)
        with pytest.raises(ValueError, match='presure'):
            writer.write('/a', 'tbm_thrust_msgs/msg/ZoneState', {**zone_state(0), 'presure': 1}, 0)
        with pytest.raises(msgdefs.MsgDefError, match='Nope'):
            writer.write('/a', 'tbm_thrust_msgs/msg/Nope', {}, 0)
        writer.write('/a', 'tbm_thrust_msgs/msg/ZoneState', zone_state(0), 0)
        with pytest.raises(ValueError, match='already written as'):
            writer.write('/a', 'tbm_thrust_msgs/msg/ZoneCommand', {}, 0)
        with pytest.raises(ValueError, match='>= 0'):
            writer.write('/a', 'tbm_thrust_msgs/msg/ZoneState', zone_state(0), -1)
    assert bag.bag_topics(tmp_path / 'x.mcap') == {'/a': 'tbm_thrust_msgs/msg/ZoneState'}
    with pytest.raises(ValueError, match='compression'):
        BagWriter(tmp_path / 'y.mcap', compression='gzip')


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / 'nothing.mcap'
    with pytest.raises(BagError, match='no such bag file') as info:
        bag.read_messages(path)
    assert str(path) in str(info.value)
    with pytest.raises(BagError):
        bag.bag_topics(path)


@pytest.mark.parametrize('content', [b'', b'not an mcap file at all, just text\n',
                                     b'\x89MCAP'])
def test_not_an_mcap_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / 'text.mcap'
    path.write_bytes(content)
    with pytest.raises(BagError, match='not an MCAP file') as info:
        bag.read_messages(path)
    assert str(path) in str(info.value)


def test_truncated_file_is_an_error_unless_allowed(tmp_path: Path) -> None:
    full = tmp_path / 'full.mcap'
    many_states(full)
    expected = [(m.log_time_ns, bag.to_dict(m.msg)) for m in bag.read_messages(full)]
    data = full.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])

    with pytest.raises(BagError, match='truncated') as info:
        bag.read_messages(cut)
    assert str(cut) in str(info.value)
    with pytest.raises(BagError, match='truncated'):
        bag.bag_topics(cut)

    with BagReader(cut, allow_truncated=True) as reader:
        assert reader.truncated
        assert reader.topics() == {'/tbm/zone_0/state': 'tbm_thrust_msgs/msg/ZoneState'}
        got = [(m.log_time_ns, bag.to_dict(m.msg)) for m in reader.messages()]
    assert 0 < len(got) < len(expected)
    assert got == expected[:len(got)]
    assert len(got) > len(expected) // 3  # everything up to the last complete chunk

    with pytest.warns(bag.BagTruncatedWarning):
        assert len(list(bag.read_messages(cut, allow_truncated=True))) == len(got)


def test_cut_inside_the_summary_still_yields_all_messages(tmp_path: Path) -> None:
    full = tmp_path / 'full.mcap'
    many_states(full, n=500)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[:-40])
    with BagReader(cut, allow_truncated=True) as reader:
        assert reader.truncated
        assert len(list(reader.messages())) == 500
    with BagReader(full, allow_truncated=True) as reader:
        assert not reader.truncated


def test_crashed_writer_leaves_complete_chunks_on_disk(tmp_path: Path) -> None:
    path = tmp_path / 'crash.mcap'
    writer = BagWriter(path, chunk_size=2048)
    for k in range(1000):
        writer.write('/tbm/zone_0/state', 'tbm_thrust_msgs/msg/ZoneState',
                     zone_state(k * 1000), k * 1000)
    snapshot = tmp_path / 'snapshot.mcap'
    shutil.copy(path, snapshot)  # what a killed process would leave behind
    writer.close()
    with BagReader(snapshot, allow_truncated=True) as reader:
        count = len(list(reader.messages()))
    assert reader.truncated
    assert 900 < count < 1000


def test_flush_leaves_every_message_on_disk(tmp_path: Path) -> None:
    """A recorder flushes on time: with the default 1 MiB chunks a crash would lose every
    message of the open chunk (the issue's 62-byte bag); after flush() it loses none."""
    path = tmp_path / 'flushed.mcap'
    writer = BagWriter(path)
    snapshot = tmp_path / 'snapshot.mcap'
    for k in range(300):
        writer.write('/tbm/zone_0/state', 'tbm_thrust_msgs/msg/ZoneState',
                     zone_state(k * 1000), k * 1000)
    shutil.copy(path, snapshot)
    with BagReader(snapshot, allow_truncated=True) as reader:
        assert list(reader.messages()) == []  # the open chunk is not on disk
    writer.flush()
    writer.flush()  # nothing new: no empty chunk
    shutil.copy(path, snapshot)
    writer.close()
    with BagReader(snapshot, allow_truncated=True) as reader:
        got = [m.log_time_ns for m in reader.messages()]
    assert reader.truncated
    assert got == [k * 1000 for k in range(300)]


def test_corrupt_chunk(tmp_path: Path) -> None:
    path = tmp_path / 'run.mcap'
    many_states(path)
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunk = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    with pytest.raises(BagError, match='corrupt') as info:
        list(bag.read_messages(path))
    assert str(path) in str(info.value)


def test_rosbag2_directory_with_one_file(tmp_path: Path) -> None:
    directory = tmp_path / 'rosbag2_2024_01_01'
    directory.mkdir()
    write_samples(directory / 'rosbag2_2024_01_01_0.mcap', steps=1)
    (directory / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    assert len(list(bag.read_messages(directory))) == len(samples(0))
    (directory / 'other_1.mcap').write_bytes(b'')
    with pytest.raises(BagError, match='exactly one'):
        bag.bag_topics(directory)
