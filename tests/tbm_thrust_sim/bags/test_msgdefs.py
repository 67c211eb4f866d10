"""Message definitions: the .msg contract (docs/INTERFACE.md) and the ros2msg schema layout."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

from tbm_thrust_sim.bags import msgdefs
from tbm_thrust_sim.bags.msgdefs import MsgDefError

MSGS = Path(__file__).resolve().parents[3] / 'ros2_ws' / 'src' / 'tbm_thrust_msgs'
HEADER = ('std_msgs/Header', 'header')

# docs/INTERFACE.md, in order (more fields may only be added at the end).
EXPECTED_FIELDS = {
    'ZoneState': [('uint8', 'zone_id'), ('float64', 'pressure'), ('float64', 'speed'),
                  ('float64', 'stroke'), ('float64', 'pfcv_flow'), ('float64', 'pprv_flow'),
                  ('float64', 'pprv_pressure'), ('float64', 'load_force'),
                  ('float64', 'pfcv_flow_rate'), ('float64', 'pprv_pressure_rate'),
                  ('uint32', 'rejected_commands')],
    'ZoneSensors': [('uint8', 'zone_id'), ('float64', 'pressure'), ('float64', 'stroke')],
    'ZoneSetpoint': [('uint8', 'zone_id'), ('float64', 'speed'), ('float64', 'pressure')],
    'ZoneCommand': [('uint8', 'zone_id'), ('float64', 'pfcv_input'), ('float64', 'pprv_input')],
    'ShieldAttitude': [('float64', 'pitch'), ('float64', 'yaw'), ('float64', 'pitch_rate'),
                       ('float64', 'yaw_rate'), ('float64', 'age')],
    'AttitudeSetpoint': [('float64', 'pitch'), ('float64', 'yaw')],
    'ControllerState': [('uint8', 'zone_id'), ('string', 'controller'),
                        ('float64[]', 'sliding_surface'), ('float64[]', 'estimates'),
                        ('bool', 'saturated'), ('uint32', 'rejected_inputs')],
    'ShieldGuidance': [('float64', 'station'), ('float64', 'dev_h_head'),
                       ('float64', 'dev_v_head'), ('float64', 'dev_h_tail'),
                       ('float64', 'dev_v_tail'), ('float64', 'trend_h'), ('float64', 'trend_v'),
                       ('float64', 'design_pitch'), ('float64', 'design_yaw'),
                       ('uint8', 'level')],
}
SEP = '\n' + '=' * 80 + '\n'


@pytest.fixture(autouse=True)
def _source_tree(monkeypatch: pytest.MonkeyPatch) -> None:
    """Read the source tree's definitions, whatever the environment holds."""
    monkeypatch.delenv('TBM_THRUST_MSGS_DIR', raising=False)
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)


def full(name: str) -> str:
    return f'tbm_thrust_msgs/msg/{name}'


def test_message_types_are_the_seven_of_the_contract() -> None:
    assert msgdefs.message_types() == sorted(full(n) for n in EXPECTED_FIELDS)
    assert msgdefs.msg_dir() == MSGS / 'msg'


@pytest.mark.parametrize('name', sorted(EXPECTED_FIELDS))
def test_fields_in_contract_order_after_header(name: str) -> None:
    assert msgdefs.fields(full(name)) == [HEADER, *EXPECTED_FIELDS[name]]


@pytest.mark.parametrize('name', sorted(EXPECTED_FIELDS))
def test_msg_file_documents_itself_and_each_field(name: str) -> None:
    text = msgdefs.msg_text(full(name))
    assert text.startswith(f'# {name}:')
    body = [line for line in text.splitlines() if line and not line.startswith('#')]
    assert body[0] == 'std_msgs/Header header'
    for line in body[1:]:
        assert '#' in line or '=' in line, f'{name}: field without a comment: {line!r}'
    assert text.isascii()


def test_controller_state_marks_the_attitude_controller() -> None:
    text = msgdefs.msg_text(full('ControllerState'))
    assert 'uint8 ATTITUDE_CONTROLLER=255' in text
    assert '255 for the attitude controller' in text


def test_valve_commands_are_dimensionless_fractions() -> None:
    text = msgdefs.msg_text(full('ZoneCommand'))
    assert re.search(r'pfcv_input .*dimensionless, in \[0, 1\].*rated flow', text)
    assert re.search(r'pprv_input .*dimensionless, in \[0, 1\].*rated pressure', text)


@pytest.mark.parametrize('name', sorted(EXPECTED_FIELDS))
def test_schema_layout_like_rosbag2(name: str) -> None:
    schema = msgdefs.schema_text(full(name))
    parts = schema.split(SEP)
    assert parts[0] == msgdefs.msg_text(full(name))
    assert [p.splitlines()[0] for p in parts[1:]] == [
        'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    embedded = msgdefs.EMBEDDED
    assert parts[1] == 'MSG: std_msgs/Header\n' + embedded['std_msgs/Header']
    assert parts[2] == 'MSG: builtin_interfaces/Time\n' + embedded['builtin_interfaces/Time']
    separators = [line for line in schema.splitlines() if line.startswith('=')]
    assert separators == ['=' * 80] * 2


@pytest.mark.parametrize('type_name', [*map(full, EXPECTED_FIELDS), 'rosgraph_msgs/msg/Clock'])
def test_schema_holds_every_dependency_once(type_name: str) -> None:
    schema = msgdefs.schema_text(type_name)
    sections = schema.split(SEP)
    defined = [s.splitlines()[0].removeprefix('MSG: ') for s in sections[1:]]
    assert len(defined) == len(set(defined))
    package = type_name.split('/')[0]
    for i, section in enumerate(sections):
        context = package if i == 0 else defined[i - 1].split('/')[0]
        body = section if i == 0 else section.split('\n', 1)[1]  # without the MSG: line
        for dep in msgdefs.dependencies(body, context):
            assert dep in defined, f'{type_name}: {dep} has no MSG: section'


def test_clock_schema() -> None:
    schema = msgdefs.schema_text('rosgraph_msgs/msg/Clock')
    assert schema.startswith(msgdefs.EMBEDDED['rosgraph_msgs/Clock'])
    assert schema.endswith(SEP + 'MSG: builtin_interfaces/Time\n'
                           + msgdefs.EMBEDDED['builtin_interfaces/Time'])


def test_short_type_names_accepted() -> None:
    assert msgdefs.schema_text('tbm_thrust_msgs/ZoneState') == msgdefs.schema_text(
        full('ZoneState'))


@pytest.mark.parametrize('bad', ['tbm_thrust_msgs/msg/Nope', 'geometry_msgs/msg/Twist',
                                 'ZoneState', 'a/b/c/d'])
def test_unknown_type_raises_naming_it_and_the_known_ones(bad: str) -> None:
    with pytest.raises(MsgDefError) as info:
        msgdefs.schema_text(bad)
    assert isinstance(info.value, ValueError)
    assert bad in str(info.value)
    assert full('ZoneState') in str(info.value)
    assert 'std_msgs/msg/Header' in str(info.value)


def test_dependencies_parser() -> None:
    text = ('# comment Foo\nstd_msgs/Header header\nPoint[3] points  # x\n'
            'string<=8 name\nuint8 C=1\nother_pkg/msg/Thing[] things\n')
    assert msgdefs.dependencies(text, 'pkg') == [
        'other_pkg/msg/Thing', 'pkg/Point', 'std_msgs/Header']


def test_env_var_directory_wins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shutil.copytree(MSGS / 'msg', tmp_path / 'msg')
    (tmp_path / 'msg' / 'Extra.msg').write_text('std_msgs/Header header\nfloat64 x  # m\n')
    monkeypatch.setenv('TBM_THRUST_MSGS_DIR', str(tmp_path / 'msg'))
    assert full('Extra') in msgdefs.message_types()
    assert msgdefs.fields(full('Extra')) == [HEADER, ('float64', 'x')]


def test_env_var_naming_a_missing_directory_is_an_error(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv('TBM_THRUST_MSGS_DIR', str(tmp_path / 'missing'))
    with pytest.raises(MsgDefError, match='TBM_THRUST_MSGS_DIR'):
        msgdefs.message_types()


def test_ament_prefix_share_dirs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    share = tmp_path / 'install' / 'share'
    (share / 'tbm_thrust_msgs' / 'msg').mkdir(parents=True)
    (share / 'tbm_thrust_msgs' / 'msg' / 'ZoneState.msg').write_text(
        'std_msgs/Header header\nuint8 zone_id  # -\n')
    (share / 'std_msgs' / 'msg').mkdir(parents=True)
    (share / 'std_msgs' / 'msg' / 'Header.msg').write_text(
        'builtin_interfaces/Time stamp\nstring frame_id\n# installed copy\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH',
                       os.pathsep.join([str(tmp_path / 'nothing'), str(tmp_path / 'install')]))
    assert msgdefs.message_types() == [full('ZoneState')]
    schema = msgdefs.schema_text(full('ZoneState'))
    assert '# installed copy' in schema
    assert msgdefs.EMBEDDED['builtin_interfaces/Time'] in schema  # not installed: embedded


def test_embedded_definitions_match_an_installed_ros() -> None:
    """On a machine with ROS Jazzy, the embedded copies must equal the installed files."""
    checked = 0
    for name, text in msgdefs.EMBEDDED.items():
        package, msg = name.split('/')
        path = Path('/opt/ros/jazzy/share') / package / 'msg' / f'{msg}.msg'
        if path.is_file():
            assert path.read_text() == text, name
            checked += 1
    if not checked:
        pytest.skip('no ROS installation to compare against')


def test_build_files_list_every_message() -> None:
    cmake = (MSGS / 'CMakeLists.txt').read_text()
    listed = re.findall(r'"msg/(\w+)\.msg"', cmake)
    assert sorted(listed) == sorted(EXPECTED_FIELDS)
    assert 'DEPENDENCIES std_msgs builtin_interfaces' in cmake
    package = (MSGS / 'package.xml').read_text()
    for needle in ['<package format="3">', '<version>0.1.0</version>',
                   '<license>Apache-2.0</license>',
                   '<buildtool_depend>rosidl_default_generators</buildtool_depend>',
                   '<exec_depend>rosidl_default_runtime</exec_depend>',
                   '<member_of_group>rosidl_interface_packages</member_of_group>']:
        assert needle in package
