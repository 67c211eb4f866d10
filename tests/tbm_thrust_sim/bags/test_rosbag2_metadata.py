"""The rosbag2 metadata record (tbm_thrust_sim.bags.rosbag2_metadata, BagWriter): the text
rosbag2 Jazzy writes, where it writes it, read back by YAML and, where Jazzy is installed,
by rosbag2 itself (what ``ros2 bag info`` shows)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Metadata, Schema
from mcap.stream_reader import StreamReader

from tbm_thrust_control import messages as m
from tbm_thrust_sim.bags import columns, rosbag2_metadata
from tbm_thrust_sim.bags.bag import BagWriter, QosProfile

# What rosbag2 0.26.6 (Jazzy) wrote, SequentialWriter with storage mcap: a bag "bag2" with
# /chatter (std_msgs/msg/String, one offered QoS: rclpy's QoS(10), so durations 0 and
# liveliness system_default) and three messages at 1000, 1010 and 1020 ns; and the record
# it writes on opening a bag "bag" before any message.
JAZZY_CLOSED = '''version: 9
storage_identifier: mcap
duration:
  nanoseconds: 20
starting_time:
  nanoseconds_since_epoch: 1000
message_count: 3
topics_with_message_count:
  - topic_metadata:
      name: /chatter
      type: std_msgs/msg/String
      serialization_format: cdr
      offered_qos_profiles:
        - history: keep_last
          depth: 10
          reliability: reliable
          durability: volatile
          deadline:
            sec: 0
            nsec: 0
          lifespan:
            sec: 0
            nsec: 0
          liveliness: system_default
          liveliness_lease_duration:
            sec: 0
            nsec: 0
          avoid_ros_namespace_conventions: false
      type_description_hash: ""
    message_count: 3
compression_format: ""
compression_mode: ""
relative_file_paths:
  - bag2_0.mcap
files:
  - path: bag2_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1000
    duration:
      nanoseconds: 20
    message_count: 3
custom_data: ~
ros_distro: jazzy'''
JAZZY_OPENED = '''version: 9
storage_identifier: mcap
duration:
  nanoseconds: 0
starting_time:
  nanoseconds_since_epoch: 9223372036854775807
message_count: 0
topics_with_message_count:
  []
compression_format: ""
compression_mode: ""
relative_file_paths:
  - bag_0.mcap
files:
  - path: bag_0.mcap
    starting_time:
      nanoseconds_since_epoch: 9223372036854775807
    duration:
      nanoseconds: 0
    message_count: 0
custom_data: ~
ros_distro: jazzy'''


def test_the_text_is_what_rosbag2_jazzy_writes() -> None:
    qos = QosProfile(deadline=(0, 0), lifespan=(0, 0), liveliness='system_default',
                     liveliness_lease_duration=(0, 0))
    topic = rosbag2_metadata.TopicCount('/chatter', 'std_msgs/msg/String', qos, 3)
    assert rosbag2_metadata.serialized_metadata('bag2_0.mcap', [topic], 1000, 1020) \
        == JAZZY_CLOSED
    assert rosbag2_metadata.serialized_metadata('bag_0.mcap', [], None, None) == JAZZY_OPENED
    assert rosbag2_metadata._scalar('') == '""'
    assert rosbag2_metadata._scalar('a: b.mcap') == '"a: b.mcap"'
    assert yaml.safe_load(rosbag2_metadata.serialized_metadata('true', [], 1, 2))[
        'relative_file_paths'] == ['true']


def write_bag(path: Path) -> None:
    """Messages one at a time and in blocks, log times not in order, two QoS."""
    stamps = np.arange(50, dtype=np.int64) * 10_000_000 + 3
    with BagWriter(path, chunk_size=2000,
                   qos={'/s': QosProfile(durability='transient_local', depth=1)}) as w:
        for k in range(7):
            w.write('/s', m.ATTITUDE_SETPOINT, {'header': m.header(k), 'pitch': 1.0,
                                                'yaw': 2.0}, k, log_time_ns=10**9 - k)
        w.write_blocks(stamps, [columns.Block('/a', m.SHIELD_ATTITUDE, {
            'pitch': stamps * 1e-9, 'yaw': 0.0, 'pitch_rate': 0.0, 'yaw_rate': 0.0,
            'age': 0.0})])


def test_every_bag_says_what_it_is(tmp_path: Path) -> None:
    path = tmp_path / 'run.mcap'
    write_bag(path)
    with open(path, 'rb') as f:
        records = list(StreamReader(f).records)
    kinds = [type(r).__name__ for r in records]
    metas = [r for r in records if isinstance(r, Metadata)]
    assert [r.name for r in metas] == ['rosbag2', 'rosbag2']
    assert all(list(r.metadata) == ['serialized_metadata'] for r in metas)
    # where rosbag2 writes them: on opening (before any schema or channel), and after the
    # last chunk's records (its message indexes), before the data end
    assert kinds[:2] == ['Header', 'Metadata']
    last = len(kinds) - 1 - kinds[::-1].index('Metadata')
    assert kinds[last - 1] == 'MessageIndex'
    assert kinds[last + 1] == 'DataEnd'
    assert not any(isinstance(r, (Schema, Channel)) for r in records[:2])
    opened = yaml.safe_load(metas[0].metadata['serialized_metadata'])
    assert opened['message_count'] == 0
    assert opened['topics_with_message_count'] == []
    assert opened['starting_time']['nanoseconds_since_epoch'] == 2**63 - 1
    closed = yaml.safe_load(metas[1].metadata['serialized_metadata'])
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert summary.statistics is not None
        assert [x.name for x in reader.iter_metadata()] == ['rosbag2', 'rosbag2']
    stats = summary.statistics
    assert stats.metadata_count == 2
    assert closed['version'] == 9
    assert closed['ros_distro'] == 'jazzy'
    assert closed['storage_identifier'] == 'mcap'
    assert closed['message_count'] == stats.message_count == 57
    assert closed['starting_time']['nanoseconds_since_epoch'] == stats.message_start_time == 3
    assert closed['duration']['nanoseconds'] == stats.message_end_time - 3 == 10**9 - 3
    assert closed['relative_file_paths'] == ['run.mcap']
    assert closed['files'] == [{'path': 'run.mcap', 'starting_time': {
        'nanoseconds_since_epoch': 3}, 'duration': {'nanoseconds': 10**9 - 3},
        'message_count': 57}]
    by_topic = {c.topic: c for c in summary.channels.values()}
    topics = closed['topics_with_message_count']
    assert [t['topic_metadata']['name'] for t in topics] == ['/s', '/a']
    for t in topics:
        meta = t['topic_metadata']
        channel = by_topic[meta['name']]
        assert t['message_count'] == stats.channel_message_counts[channel.id]
        assert meta['type'] == summary.schemas[channel.schema_id].name
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'] == ''
        assert meta['offered_qos_profiles'] == yaml.safe_load(
            channel.metadata['offered_qos_profiles'])
    assert topics[0]['topic_metadata']['offered_qos_profiles'][0]['durability'] \
        == 'transient_local'


def jazzy_python() -> list[str] | None:
    """A command running python3 with rosbag2_py (Jazzy sourced), or None."""
    try:
        import rosbag2_py  # noqa: F401
        return ['python3']
    except ImportError:
        pass
    setup = Path('/opt/ros/jazzy/setup.bash')
    if setup.exists() and shutil.which('bash'):
        return ['bash', '-c', f'source {setup} && exec python3 "$@"', 'python3']
    return None


def test_rosbag2_reads_it(tmp_path: Path) -> None:
    """rosbag2 Jazzy's own reader (what ``ros2 bag info`` prints): ROS distro jazzy, the
    duration, start and counts (was "ROS Distro: unknown")."""
    command = jazzy_python()
    if command is None:
        pytest.skip('needs ROS 2 Jazzy (rosbag2_py)')
    path = tmp_path / 'run.mcap'
    write_bag(path)
    code = ('import json, sys, rosbag2_py\n'
            'm = rosbag2_py.Info().read_metadata(sys.argv[1], "mcap")\n'
            'print(json.dumps({"distro": m.ros_distro, "count": m.message_count,'
            ' "start": m.starting_time.nanoseconds, "duration": m.duration.nanoseconds,'
            ' "topics": {t.topic_metadata.name: [t.message_count, '
            'len(t.topic_metadata.offered_qos_profiles)] '
            'for t in m.topics_with_message_count}}))\n')
    env = {k: v for k, v in os.environ.items() if not k.startswith(('PYTHON', 'VIRTUAL_ENV'))}
    proc = subprocess.run([*command, '-c', code, str(path)], capture_output=True, text=True,
                          check=False, env=env, timeout=120)
    if proc.returncode and 'rosbag2_py' in proc.stderr and 'No module' in proc.stderr:
        pytest.skip('needs ROS 2 Jazzy (rosbag2_py)')
    assert proc.returncode == 0, proc.stderr
    got: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got['distro'] == 'jazzy'
    assert got['count'] == 57
    assert got['start'] == 3
    assert got['duration'] == 10**9 - 3
    assert got['topics'] == {'/s': [7, 1], '/a': [50, 1]}
