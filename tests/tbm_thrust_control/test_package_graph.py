"""The package graph has no cycle: tbm_thrust_control (core and nodes) never imports
tbm_thrust_sim, and what the simulator shares with it agrees with the simulator's own data.

Runs without ROS: a static scan of every import in the package (module level and inside
functions) and an import of every ROS-free module in a subprocess whose import system refuses
tbm_thrust_sim. The node modules themselves (they import rclpy) are imported the same way in
tests/ros/test_ros_isolated.py.
"""

from __future__ import annotations

import ast
import dataclasses
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

from tbm_thrust_control import profiles, registry
from tbm_thrust_control.attitude_loop import N_ZONES as CONTROL_N_ZONES
from tbm_thrust_control.nodes import common as c
from tbm_thrust_control.spec import info
from tbm_thrust_sim.plant import sensors
from tbm_thrust_sim.plant.shield import N_ZONES
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios import catalog as scenarios

PKG = Path(registry.__file__).parent
SRC = PKG.parent

BLOCK = textwrap.dedent('''
    import importlib.abc, sys
    class Refuse(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == 'tbm_thrust_sim' or name.startswith('tbm_thrust_sim.'):
                raise ImportError(f'{name} imported from tbm_thrust_control')
            return None
    sys.meta_path.insert(0, Refuse())
''')


RCLPY_MODULES = ('executor', 'machine_controllers')
"""Modules of ``nodes/`` besides the ``*_node`` ones that import rclpy (the nodes' executor, the
process hosting the machine's controllers; tests/ros/test_ros_isolated.py imports them)."""


def _modules(ros: bool) -> list[str]:
    out = []
    for path in sorted(PKG.rglob('*.py')):
        rel = path.relative_to(SRC).with_suffix('')
        name = '.'.join(rel.parts).removesuffix('.__init__')
        is_node = rel.parts[-2] == 'nodes' and (rel.name.endswith('_node')
                                                or rel.name in RCLPY_MODULES)
        if is_node == ros:
            out.append(name)
    return out


def test_no_module_of_the_controller_package_imports_the_simulator() -> None:
    offenders = []
    for path in sorted(PKG.rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f'{path.relative_to(SRC)}:{node.lineno}: {n}' for n in names
                          if n.split('.')[0] == 'tbm_thrust_sim']
    assert offenders == []


def test_ros_free_modules_import_with_the_simulator_refused() -> None:
    mods = _modules(ros=False)
    assert 'tbm_thrust_control.nodes.common' in mods
    assert len(mods) > 10
    code = BLOCK + ''.join(f'import {m}\n' for m in mods) + textwrap.dedent('''
        assert not [m for m in sys.modules if m.startswith('tbm_thrust_sim')]
        print('ok')
    ''')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == 'ok'


def test_the_block_refuses_the_simulator() -> None:
    """The import hook of the tests above does what it says: the controller package still
    imports under it, the simulator does not."""
    res = subprocess.run([sys.executable, '-c', BLOCK + 'import tbm_thrust_control.messages\n'
                          'print("control ok", flush=True)\nimport tbm_thrust_sim.plant.shield\n'],
                         capture_output=True, text=True, check=False)
    assert res.stdout.strip() == 'control ok'
    assert res.returncode != 0
    assert 'imported from tbm_thrust_control' in res.stderr


def test_package_xml_declares_no_simulator_and_the_sim_depends_on_control() -> None:
    def deps(pkg: str) -> set[str]:
        root = ET.parse(SRC.parent / pkg / 'package.xml').getroot()
        return {e.text or '' for e in root if e.tag.endswith('depend')}

    control, sim = deps('tbm_thrust_control'), deps('tbm_thrust_sim')
    assert 'tbm_thrust_sim' not in control
    assert {'tbm_thrust_msgs', 'rclpy', 'rcl_interfaces', 'diagnostic_msgs'} <= control
    assert {'tbm_thrust_control', 'launch', 'launch_ros'} <= sim


def test_every_shield_scenario_has_its_controller_profile() -> None:
    assert set(profiles.MACHINE_PROFILES) == set(scenarios.SHIELD_SCENARIOS)
    for name, sc in scenarios.SHIELD_SCENARIOS.items():
        p = profiles.MACHINE_PROFILES[name]
        assert (p.speed, p.actuators, p.zone_defaults, p.attitude_defaults) == (
            sc.speed, sc.actuators, sc.zone_defaults, sc.attitude_defaults), name


def test_every_sensor_preset_has_its_controller_profile() -> None:
    assert set(profiles.SENSOR_PROFILES) == set(sensors.PRESETS)
    for name, pr in sensors.PRESETS.items():
        p = profiles.SENSOR_PROFILES[name]
        assert (p.controller, p.attitude_controller, p.allocation) == (
            pr.controller, pr.attitude_controller, pr.allocation), name


def test_control_period_and_zone_count_agree_with_the_simulator() -> None:
    assert RunParams.control_period == c.CONTROL_PERIOD
    assert dataclasses.replace(c.CONTROL_PERIOD_INFO, doc='') == dataclasses.replace(
        info(RunParams, 'control_period'), doc='')
    assert CONTROL_N_ZONES == N_ZONES
