"""Message definitions (.msg text) and MCAP ``ros2msg`` schemas for the suite's types.

The .msg files in ``tbm_thrust_msgs/msg/`` are the single source of truth. They are found in
this order: the directory named by ``$TBM_THRUST_MSGS_DIR``; ``<prefix>/share/tbm_thrust_msgs/msg``
for each prefix in ``$AMENT_PREFIX_PATH``; the source tree next to this package
(``../../tbm_thrust_msgs/msg``, right for an editable install). Other packages' types
(``std_msgs/Header``, ``builtin_interfaces/Time``, ``rosgraph_msgs/Clock``) come from
``$AMENT_PREFIX_PATH`` when ROS is installed, else from copies of the Jazzy definitions below.

:func:`schema_text` builds the complete definition the way rosbag2 does
(``rosbag2_cpp::LocalMessageDefinitionSource::get_full_text``, Jazzy; format described in
rosbag2's ``docs/message_definition_encoding.md``): the type's own text, then for each
dependency (sorted, depth first, each once) a newline, a line of 80 ``=``, a line
``MSG: pkg/Type`` (the name as written in the field) and that type's text.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

PACKAGE = 'tbm_thrust_msgs'
SEPARATOR = '=' * 80

# Jazzy definitions, copied verbatim from ros2/common_interfaces (std_msgs) and
# ros2/rcl_interfaces (builtin_interfaces, rosgraph_msgs), branch jazzy; diagnostic_msgs from
# ros2/common_interfaces 5.3.5 (Jazzy).
EMBEDDED: dict[str, str] = {
    'std_msgs/Header': (
        '# Standard metadata for higher-level stamped data types.\n'
        '# This is generally used to communicate timestamped data\n'
        '# in a particular coordinate frame.\n'
        '\n'
        '# Two-integer timestamp that is expressed as seconds and nanoseconds.\n'
        'builtin_interfaces/Time stamp\n'
        '\n'
        '# Transform frame with which this data is associated.\n'
        'string frame_id\n'
    ),
    'builtin_interfaces/Time': (
        '# This message communicates ROS Time defined here:\n'
        '# https://design.ros2.org/articles/clock_and_time.html\n'
        '\n'
        '# The seconds component, valid over all int32 values.\n'
        'int32 sec\n'
        '\n'
        '# The nanoseconds component, valid in the range [0, 1e9).\n'
        'uint32 nanosec\n'
    ),
    'rosgraph_msgs/Clock': (
        '# This message communicates the current time.\n'
        '#\n'
        '# For more information, see https://design.ros2.org/articles/clock_and_time.html.\n'
        'builtin_interfaces/Time clock\n'
    ),
    'diagnostic_msgs/DiagnosticArray': (
        '# This message is used to send diagnostic information about the state of the robot.\n'
        'std_msgs/Header header # for timestamp\n'
        'DiagnosticStatus[] status # an array of components being reported on\n'
    ),
    'diagnostic_msgs/DiagnosticStatus': (
        '# This message holds the status of an individual component of the robot.\n'
        '\n'
        '# Possible levels of operations.\n'
        'byte OK=0\n'
        'byte WARN=1\n'
        'byte ERROR=2\n'
        'byte STALE=3\n'
        '\n'
        '# Level of operation enumerated above.\n'
        'byte level\n'
        '# A description of the test/component reporting.\n'
        'string name\n'
        '# A description of the status.\n'
        'string message\n'
        '# A hardware unique string.\n'
        'string hardware_id\n'
        '# An array of values associated with the status.\n'
        'KeyValue[] values\n'
        '\n'
    ),
    'diagnostic_msgs/KeyValue': (
        '# What to label this value when viewing.\n'
        'string key\n'
        '# A value to track over time.\n'
        'string value\n'
    ),
    # geometry_msgs and nav_msgs from ros2/common_interfaces, branch jazzy (for /tbm/shield/pose
    # and /tbm/dta)
    'geometry_msgs/PoseStamped': (
        '# A Pose with reference coordinate frame and timestamp\n'
        '\n'
        'std_msgs/Header header\n'
        'Pose pose\n'
    ),
    'geometry_msgs/Pose': (
        '# A representation of pose in free space, composed of position and orientation.\n'
        '\n'
        'Point position\n'
        'Quaternion orientation\n'
    ),
    'geometry_msgs/Point': (
        '# This contains the position of a point in free space\n'
        'float64 x\n'
        'float64 y\n'
        'float64 z\n'
    ),
    'geometry_msgs/Quaternion': (
        '# This represents an orientation in free space in quaternion form.\n'
        '\n'
        'float64 x 0\n'
        'float64 y 0\n'
        'float64 z 0\n'
        'float64 w 1\n'
    ),
    'nav_msgs/Path': (
        '# An array of poses that represents a Path for a robot to follow.\n'
        '\n'
        '# Indicates the frame_id of the path.\n'
        'std_msgs/Header header\n'
        '\n'
        '# Array of poses to follow.\n'
        'geometry_msgs/PoseStamped[] poses\n'
    ),
}

PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})

_TYPE_NAME = re.compile(r'^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$')
_BASE_TYPE = re.compile(r'[A-Za-z0-9_/]+')


class MsgDefError(ValueError):
    """A message type is unknown or its definition cannot be found."""


def msg_dir() -> Path:
    """Directory holding the tbm_thrust_msgs .msg files (search order in the module docstring)."""
    env = os.environ.get('TBM_THRUST_MSGS_DIR')
    if env:
        if not Path(env).is_dir():
            raise MsgDefError(f'TBM_THRUST_MSGS_DIR={env!r} is not a directory')
        return Path(env)
    candidates = [Path(p) / 'share' / PACKAGE / 'msg' for p in _ament_prefixes()]
    candidates.append(Path(__file__).resolve().parents[3] / PACKAGE / 'msg')
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    raise MsgDefError(
        f'cannot find the {PACKAGE} .msg files; looked in: {", ".join(map(str, candidates))}'
        ' (set TBM_THRUST_MSGS_DIR)')


def message_types() -> list[str]:
    """Our message type names, sorted, e.g. ``['tbm_thrust_msgs/msg/AttitudeSetpoint', ...]``."""
    return sorted(f'{PACKAGE}/msg/{p.stem}' for p in msg_dir().glob('*.msg'))


def msg_text(type_name: str) -> str:
    """The .msg text of one type; accepts ``pkg/msg/Type`` or ``pkg/Type``."""
    package, name = _split(type_name)
    if package == PACKAGE:
        path = msg_dir() / f'{name}.msg'
        if path.is_file():
            return path.read_text(encoding='utf-8')
    else:
        for prefix in _ament_prefixes():
            path = Path(prefix) / 'share' / package / 'msg' / f'{name}.msg'
            if path.is_file():
                return path.read_text(encoding='utf-8')
        if f'{package}/{name}' in EMBEDDED:
            return EMBEDDED[f'{package}/{name}']
    raise MsgDefError(f'unknown message type {type_name!r}; known: {", ".join(_known())}')


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, sorted, as written (``pkg/Type``);
    unqualified names are resolved in ``package``."""
    deps = set()
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith('#'):
            continue
        match = _BASE_TYPE.match(line)
        base = match.group(0) if match else ''
        if base and base not in PRIMITIVES:
            deps.add(base if '/' in base else f'{package}/{base}')
    return sorted(deps)


def fields(type_name: str) -> list[tuple[str, str]]:
    """(type, name) of each field of a type, in order (constants left out)."""
    out = []
    for line in msg_text(type_name).splitlines():
        line = line.split('#', 1)[0].strip()
        parts = line.split()
        if len(parts) >= 2 and '=' not in parts[1] and not (len(parts) > 2 and parts[2] == '='):
            out.append((parts[0], parts[1]))
    return out


def schema_text(type_name: str) -> str:
    """Complete ``ros2msg`` definition of a type with all dependencies, in rosbag2's layout."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MsgDefError(f'message definitions of {type_name!r} nest too deeply')
        text = msg_text(name)
        for dep in dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{SEPARATOR}\nMSG: {dep}\n' + append(dep, depth - 1)
        return text

    return append(type_name, 50)


def _split(type_name: str) -> tuple[str, str]:
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise MsgDefError(
            f'message type name {type_name!r} is not of the form pkg/msg/Type;'
            f' known: {", ".join(_known())}')
    return match.group(1), match.group(2)


def _known() -> list[str]:
    try:
        ours = message_types()
    except MsgDefError:
        ours = []
    return ours + [name.replace('/', '/msg/') for name in EMBEDDED]


def _ament_prefixes() -> list[str]:
    return [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
