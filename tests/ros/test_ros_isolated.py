"""The controller package on its own: every node module imports, and both nodes are
constructed, in a process whose import system refuses tbm_thrust_sim (what an isolated
``colcon build --packages-up-to tbm_thrust_control`` gives); and the launch files load."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import rosutil

SRC = Path(__file__).resolve().parents[2] / 'ros2_ws' / 'src'


def test_control_nodes_start_without_the_simulator() -> None:
    code = textwrap.dedent('''
        import importlib.abc, sys
        class Refuse(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] == 'tbm_thrust_sim':
                    raise ImportError(name + ' imported from tbm_thrust_control')
        sys.meta_path.insert(0, Refuse())
        import rclpy
        from rclpy.context import Context
        from tbm_thrust_control.nodes.attitude_controller_node import AttitudeControllerNode
        from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
        import tbm_thrust_control.nodes.machine_controllers  # noqa: F401
        ctx = Context()
        rclpy.init(context=ctx, domain_id=99)
        nodes = [ZoneControllerNode(0, context=ctx), AttitudeControllerNode(context=ctx)]
        print(nodes[0].controller.name, nodes[1].controller.name,
              [m for m in sys.modules if m.startswith('tbm_thrust_sim')])
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown(context=ctx)
    ''')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=False, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split('\n')[0] == 'pid smc []'


@pytest.mark.parametrize(('file', 'composed', 'n_nodes'), [
    ('zone.launch.py', 'true', 4), ('machine.launch.py', 'true', 4),
    ('machine.launch.py', 'false', 8), ('machine.launch.py', 'all', 1)])
def test_launch_files_give_the_nodes(file: str, composed: str, n_nodes: int) -> None:
    launch = pytest.importorskip('launch', reason='needs the ROS launch package')
    from launch_ros.actions import Node

    path = SRC / 'tbm_thrust_sim' / 'launch' / file
    spec = importlib.util.spec_from_file_location(file.replace('.', '_'), path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ld = module.generate_launch_description()
    args = {a.name for a in ld.entities if isinstance(a, launch.actions.DeclareLaunchArgument)}
    assert {'scenario', 'controller', 'attitude_controller', 'mode', 'record',
            'namespace'} <= args
    context = launch.LaunchContext()
    context.launch_configurations.update(
        {a.name: a.default_value[0].perform(context) for a in ld.entities
         if isinstance(a, launch.actions.DeclareLaunchArgument)})
    context.launch_configurations.update({'record': 'runs/x', 'controller': 'asmc',
                                          'composed': composed})
    opaque = next(e for e in ld.entities if isinstance(e, launch.actions.OpaqueFunction))
    actions = opaque.execute(context) or []
    nodes = [a for a in actions if isinstance(a, Node)]
    assert len(nodes) == n_nodes
    if composed == 'all':  # every node in one container process
        assert [n.node_executable for n in nodes] == ['container']
        return
    assert {n.node_package for n in nodes} == {'tbm_thrust_sim', 'tbm_thrust_control'}
    assert 'recorder' in {n.node_executable for n in nodes}
    if file == 'machine.launch.py' and composed == 'true':  # one process, a section per node
        import yaml
        [composite] = [n for n in nodes if n.node_executable == 'machine_controllers']
        [params_file] = composite._Node__parameters  # launch_ros ParameterFile
        sections = yaml.safe_load(params_file.evaluate(context).read_text())
        assert set(sections) == {'/tbm/attitude_controller',
                                 *(f'/tbm/zone_controller_{i}' for i in range(4))}
        assert sections['/tbm/zone_controller_2']['ros__parameters'] == {
            'mode': 'lockstep', 'controller': 'asmc', 'scenario': 'combined'}
        assert sections['/tbm/attitude_controller']['ros__parameters']['controller'] == 'smc'


def test_container_refuses_unknown_nodes() -> None:
    from tbm_thrust_control.spec import InputError
    from tbm_thrust_sim.nodes.container import make_nodes

    for names in ([], ['plant', 'plant'], ['zone_controller_4'], ['planter']):
        with pytest.raises(InputError, match='usage: container NODE'):
            make_nodes(names)


@pytest.mark.parametrize('composed', ['true', 'all'])
def test_machine_launch_runs_to_the_end(composed: str, tmp_path: Path) -> None:
    """``ros2 launch tbm_thrust_sim machine.launch.py`` with the controllers composed (the
    default) and with every node in one container: the run ends by itself, 0 timeouts, and
    leaves a bag with every sampled step."""
    import os
    import shutil

    ros2 = shutil.which('ros2')
    if ros2 is None:
        pytest.skip('needs the ros2 command line (the built workspace sourced)')
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        get_package_share_directory('tbm_thrust_sim')
    except PackageNotFoundError:
        pytest.skip('needs tbm_thrust_sim installed by colcon (its launch files)')
    from tbm_thrust_sim.bags import bag

    out = tmp_path / 'x'
    with rosutil._domain_id() as did:
        res = subprocess.run(
            [ros2, 'launch', 'tbm_thrust_sim', 'machine.launch.py',
             'scenario:=attitude-rectification-zones', 'duration:=0.5', 'controller:=asmc',
             f'composed:={composed}', f'record:={out}'],
            env={**os.environ, 'ROS_DOMAIN_ID': str(did)}, capture_output=True, text=True,
            timeout=300, check=False)
    log = res.stdout + res.stderr
    assert res.returncode == 0, log[-3000:]
    assert 'done at t = 0.5 s (0 timeouts)' in log
    topics = [m.topic for m in bag.read_messages(out / 'x_0.mcap')]
    assert topics.count('/tbm/attitude') == 10  # 20 Hz for 0.5 s
    assert topics.count('/tbm/zone_3/command') == 10
