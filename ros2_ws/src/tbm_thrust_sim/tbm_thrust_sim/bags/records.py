"""The records every bag file shares: its errors, a decoded message, QoS as rosbag2 writes it,
and where a bag file is (docs/INTERFACE.md). :mod:`.writer` writes bags, :mod:`.reader` reads
them; :mod:`.bag` gathers all three."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

MAGIC = b'\x89MCAP0\r\n'
# rmw's RMW_DURATION_INFINITE, (sec, nsec): what rmw reports for an unset deadline/lifespan/lease.
INFINITE = (9223372036, 854775807)


class BagError(Exception):
    """A bag file is missing, not MCAP, truncated or corrupt (message names the file)."""


class BagTruncatedWarning(UserWarning):
    """A truncated bag was read; only the messages of its complete chunks were returned."""


class BagMessage(NamedTuple):
    """One decoded message. ``msg`` is mcap_ros2's decoded object (attributes = fields)."""

    topic: str
    msgtype: str      # e.g. 'tbm_thrust_msgs/msg/ZoneState'
    log_time_ns: int  # ns
    msg: Any


@dataclass(frozen=True)
class QosProfile:
    """Offered QoS of a topic, serialised as rosbag2 Jazzy does (rosbag2_storage/qos.cpp,
    metadata version 9: enums as rmw's string names, durations as {sec, nsec}).

    The default is rclcpp's default publisher QoS: reliable, volatile, keep_last depth 10;
    durations infinite and liveliness automatic, as rmw reports them for such a publisher.
    """

    history: str = 'keep_last'        # keep_last | keep_all | system_default
    depth: int = 10
    reliability: str = 'reliable'     # reliable | best_effort | system_default
    durability: str = 'volatile'      # volatile | transient_local | system_default
    deadline: tuple[int, int] = INFINITE   # (s, ns)
    lifespan: tuple[int, int] = INFINITE   # (s, ns)
    liveliness: str = 'automatic'     # automatic | manual_by_topic | system_default
    liveliness_lease_duration: tuple[int, int] = INFINITE  # (s, ns)
    avoid_ros_namespace_conventions: bool = False

    def yaml_lines(self) -> list[str]:
        """This profile as the lines of one YAML mapping, in rosbag2's key order."""
        def duration(key: str, value: tuple[int, int]) -> list[str]:
            return [f'{key}:', f'  sec: {value[0]}', f'  nsec: {value[1]}']
        return [
            f'history: {self.history}', f'depth: {self.depth}',
            f'reliability: {self.reliability}', f'durability: {self.durability}',
            *duration('deadline', self.deadline), *duration('lifespan', self.lifespan),
            f'liveliness: {self.liveliness}',
            *duration('liveliness_lease_duration', self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions: '
            + ('true' if self.avoid_ros_namespace_conventions else 'false'),
        ]


DEFAULT_QOS = QosProfile()


def qos_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` channel metadata: a YAML list, formatted like yaml-cpp's
    ``YAML::Dump`` output that rosbag2 writes (block style, no trailing newline)."""
    lines = []
    for profile in profiles:
        body = profile.yaml_lines()
        lines += ['- ' + body[0]] + ['  ' + line for line in body[1:]]
    return '\n'.join(lines)


def corrupt(path: Path, where: str, exc: Exception) -> BagError:
    return BagError(f'{path}: corrupt MCAP {where}: {type(exc).__name__}: {exc}')


def bag_file(path: Path) -> Path:
    """``path`` if it is a bag file, else the single ``*.mcap`` in the directory ``path``."""
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if len(files) != 1:
            raise BagError(f'{path}: a bag directory must hold exactly one .mcap file,'
                           f' found {len(files)}')
        return files[0]
    if not path.exists():
        raise BagError(f'{path}: no such bag file')
    return path
