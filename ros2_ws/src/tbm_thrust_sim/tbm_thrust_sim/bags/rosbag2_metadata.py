"""The rosbag2 metadata record of an MCAP bag: what ``ros2 bag info`` reads (ROS distro,
duration, start, message counts per topic) from a bag without ``metadata.yaml``.

rosbag2 Jazzy (rosbag2_storage_mcap, ``MCAPStorage::update_metadata``) writes a Metadata
record named ``rosbag2`` with one key, ``serialized_metadata``: the ``BagMetadata`` (version
9) as ``YAML::Dump`` prints it (rosbag2_storage/yaml.hpp). Its ``SequentialWriter`` writes
one when the bag is opened (no messages yet, the start time ``nanoseconds::max()``) and one
when it is closed (after the last chunk); a reader takes the last. The text below is, for
the same bag, the text rosbag2 0.26.6 writes (tests/tbm_thrust_sim/bags/test_rosbag2_metadata.py
holds one such text as rosbag2 wrote it).
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from typing import NamedTuple

from tbm_thrust_sim.bags.records import QosProfile

NAME = 'rosbag2'
KEY = 'serialized_metadata'
ROS_DISTRO = 'jazzy'
VERSION = 9
NEVER = 2**63 - 1
"""``std::chrono::nanoseconds::max()``: rosbag2's starting time before the first message."""

_PLAIN = re.compile(r'[A-Za-z_/.][A-Za-z0-9_/.\-]*')
_YAML_WORDS = {'true', 'false', 'yes', 'no', 'on', 'off', 'null', 'y', 'n'}


class TopicCount(NamedTuple):
    """One topic of the bag: name, type, the offered QoS kept as channel metadata, and the
    number of messages written."""

    name: str
    msgtype: str
    qos: QosProfile
    messages: int


def _scalar(text: str) -> str:
    """``text`` as yaml-cpp writes a string: plain where it reads back as that string, else
    double-quoted (``""`` for the empty string)."""
    if _PLAIN.fullmatch(text) and text.lower() not in _YAML_WORDS:
        return text
    return json.dumps(text)


def serialized_metadata(file_name: str, topics: Sequence[TopicCount],
                        start_ns: int | None, end_ns: int | None) -> str:
    """The ``serialized_metadata`` text of a bag file ``file_name`` (no directory) holding
    ``topics``, its messages' log times spanning [start_ns, end_ns] (None: no message)."""
    start = NEVER if start_ns is None else start_ns
    duration = 0 if start_ns is None or end_ns is None else end_ns - start_ns
    total = sum(t.messages for t in topics)
    name = _scalar(file_name)
    lines = ['version: 9', 'storage_identifier: mcap', 'duration:',
             f'  nanoseconds: {duration}', 'starting_time:',
             f'  nanoseconds_since_epoch: {start}', f'message_count: {total}',
             'topics_with_message_count:']
    if not topics:
        lines.append('  []')
    for t in topics:
        qos = t.qos.yaml_lines()
        lines += ['  - topic_metadata:', f'      name: {_scalar(t.name)}',
                  f'      type: {_scalar(t.msgtype)}', '      serialization_format: cdr',
                  '      offered_qos_profiles:', '        - ' + qos[0],
                  *['          ' + line for line in qos[1:]],
                  '      type_description_hash: ""', f'    message_count: {t.messages}']
    lines += ['compression_format: ""', 'compression_mode: ""', 'relative_file_paths:',
              f'  - {name}', 'files:', f'  - path: {name}', '    starting_time:',
              f'      nanoseconds_since_epoch: {start}', '    duration:',
              f'      nanoseconds: {duration}', f'    message_count: {total}',
              'custom_data: ~', f'ros_distro: {ROS_DISTRO}']
    return '\n'.join(lines)
