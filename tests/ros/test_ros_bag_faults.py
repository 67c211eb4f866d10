"""rclpy integration: the recorder and the replay under faults and misuse (docs/ROS.md,
"Faults and misuse"): a flush on time, no silent overwrite, a sample rate off the control
grid, a replay that ends, truncated and broken bags; one-line start-up errors of the nodes
run as processes."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rosutil import params

# isort: split
from tbm_thrust_msgs.msg import ZoneState

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.recorder_node import RecorderNode
from tbm_thrust_sim.nodes.replay_node import ReplayNode

H_NS = 1_000_000
STATE = 'tbm_thrust_msgs/msg/ZoneState'


def state(k: int) -> dict[str, Any]:
    return {'header': bag.header(k * H_NS), 'zone_id': 0, 'pressure': 6.4e6, 'speed': 5e-4,
            'stroke': 1.2, 'pfcv_flow': 1e-5, 'pprv_flow': 0.0, 'pprv_pressure': 6.4e6,
            'load_force': 2e5, 'pfcv_flow_rate': 0.0, 'pprv_pressure_rate': 0.0,
            'rejected_commands': 0}


def states_bag(path: Path, n: int, chunk_size: int = 1024 * 1024) -> None:
    with bag.BagWriter(path, chunk_size=chunk_size) as writer:
        for k in range(n):
            writer.write('/tbm/zone_0/state', STATE, state(k), k * H_NS)


def run_node(module: str, *args: str, domain: int, timeout: float = 60.0
             ) -> subprocess.CompletedProcess[str]:
    """``python -m <module> ARGS`` (a node's main, as ``ros2 run`` starts it)."""
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain)}
    return subprocess.run([sys.executable, '-m', module, *args], env=env, text=True,
                          capture_output=True, timeout=timeout, check=False)


def test_recorder_refuses_an_existing_bag_and_a_sample_rate_off_the_grid(
        tmp_path: Path) -> None:
    """Case 4: an existing output is not overwritten unless asked; sample_rate 30 Hz with a
    1 ms loop (the issue's 11 messages, all at t = 0) is refused with the reason."""
    out = tmp_path / 'run.mcap'
    out.write_bytes(b'precious')
    with rosutil.ros_session() as ros:
        with pytest.raises(InputError, match=r'output .*run.mcap exists; allowed: a new '
                                             r'file, or -p overwrite:=true'):
            RecorderNode(context=ros.context, parameter_overrides=params(output=str(out)))
        assert out.read_bytes() == b'precious'
        with pytest.raises(InputError, match=r'sample_rate = 30 Hz must divide the control '
                                             r'rate 1000 Hz into whole steps'):
            RecorderNode(context=ros.context, parameter_overrides=params(
                output=str(tmp_path / 'new.mcap'), sample_rate=30.0))
        rec = ros.add(RecorderNode(context=ros.context, parameter_overrides=params(
            output=str(out), overwrite=True, sample_rate=40.0)))
        assert rec.period_ns == 25 * H_NS
        rec.close()
    assert bag.bag_topics(out) == {}


def test_recorder_flushes_on_time(tmp_path: Path) -> None:
    """Case 4: the issue's SIGKILL after ~3 s left a 62-byte bag; now a chunk is closed and
    written every flush_period, so what a crash leaves holds every message up to the last
    flush (read with allow_truncated, as analyze --allow-truncated and replay do)."""
    out = tmp_path / 'rec.mcap'
    with rosutil.ros_session() as ros:
        rec = ros.add(RecorderNode(context=ros.context, parameter_overrides=params(
            output=str(out), flush_period=0.2)))
        ros.add(PlantNode(context=ros.context, parameter_overrides=params(
            mode='realtime', startup_delay=0.0)))
        ros.spin_until(lambda: rec.flushes >= 3 and rec.flushed > 100, timeout=30.0,
                       what='three flushes')
        snapshot = tmp_path / 'killed.mcap'
        shutil.copy(out, snapshot)  # what a SIGKILL now would leave behind
        flushed = rec.flushed
        with bag.BagReader(snapshot, allow_truncated=True) as reader:
            on_disk = sum(1 for _ in reader.messages())
        assert reader.truncated
        assert on_disk == flushed


def test_replay_ends_after_the_last_message(tmp_path: Path) -> None:
    """Case 5: replay exits (status 0) after the last message, which every subscriber has
    received (ros2 bag play does the same); with --loop it goes on."""
    src = tmp_path / 'states.mcap'
    states_bag(src, 50)
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/zone_0/state': ZoneState}, qos=1000)
        env = {**os.environ, 'ROS_DOMAIN_ID': str(ros.domain_id)}
        module = 'tbm_thrust_sim.nodes.replay_node'
        proc = subprocess.Popen([sys.executable, '-m', module, str(src), '--rate', '5',
                                 '--ros-args', '-p', 'wait_for_subscribers:=true'],
                                env=env, text=True, stderr=subprocess.PIPE)
        try:
            ros.spin_until(lambda: proc.poll() is not None, timeout=60.0,
                           what='the replay process to end')
            ros.spin_for(0.2)
            assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ''
            assert seen.count('/tbm/zone_0/state') == 50
            looping = subprocess.Popen([sys.executable, '-m', module, str(src), '--rate',
                                        '10', '--loop'], env=env, text=True,
                                       stderr=subprocess.DEVNULL)
            ros.spin_until(lambda: seen.count('/tbm/zone_0/state') > 150, timeout=60.0,
                           what='the loop to replay the bag more than twice')
            assert looping.poll() is None
        finally:
            for p in (proc, locals().get('looping')):
                if p is not None and p.poll() is None:
                    p.terminate()
                    p.wait(timeout=10)


def test_replay_of_a_truncated_bag_plays_its_readable_part(tmp_path: Path) -> None:
    """Case 5: a bag cut short (a killed recorder) replays up to its last complete chunk
    with a warning; a header-only bag and a non-MCAP file are refused in plain words."""
    full = tmp_path / 'full.mcap'
    states_bag(full, 400, chunk_size=4096)
    data = full.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    with bag.BagReader(cut, allow_truncated=True) as reader:
        readable = sum(1 for _ in reader.messages())
    assert 0 < readable < 400
    header_only = tmp_path / 'header_only.mcap'
    header_only.write_bytes(data[:62])
    text = tmp_path / 'notes.mcap'
    text.write_text('not a bag')
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, {'/tbm/zone_0/state': ZoneState}, qos=1000)
        replay = ros.add(ReplayNode(context=ros.context, parameter_overrides=params(
            bag=str(cut), rate=20.0, wait_for_subscribers=True)))
        assert replay.reader.truncated
        ros.spin_until(lambda: replay.finished and seen.count('/tbm/zone_0/state')
                       == readable, timeout=30.0, what='the readable messages')
        assert replay.published == readable
        with pytest.raises(InputError, match='nothing to replay: the bag holds no complete '
                                             'chunk'):
            ReplayNode(context=ros.context, parameter_overrides=params(
                bag=str(header_only)))
        with pytest.raises(InputError, match=r'notes.mcap: not an MCAP file \(bad magic'):
            ReplayNode(context=ros.context, parameter_overrides=params(bag=str(text)))
        with pytest.raises(InputError, match='no such bag file'):
            ReplayNode(context=ros.context, parameter_overrides=params(
                bag=str(tmp_path / 'none.mcap')))


@pytest.mark.parametrize(('module', 'args', 'error'), [
    ('tbm_thrust_sim.nodes.plant_node', ['-p', 'zones:=[]'], 'zones = []; allowed: a '
                                                             'non-empty subset of 0, 1, 2, 3'),
    ('tbm_thrust_sim.nodes.scenario_node', ['-p', 'zones:=[]'], 'zones = []; allowed'),
    ('tbm_thrust_sim.nodes.recorder_node', ['-p', 'topics:=[]', '-p', 'output:=x.mcap'],
     'topics = []; allowed: a non-empty list'),
])
def test_empty_lists_are_one_line_errors(module: str, args: list[str], error: str,
                                         tmp_path: Path) -> None:
    """Case 8: ``-p zones:=[]`` / ``-p topics:=[]`` (an empty list reaches rclpy without a
    type) end the node with one line naming the parameter, status 2, no traceback."""
    with rosutil.ros_session() as ros:
        domain = ros.domain_id
    start = time.monotonic()
    proc = subprocess.run([sys.executable, '-m', module, '--ros-args', *args],
                          env={**os.environ, 'ROS_DOMAIN_ID': str(domain)}, cwd=tmp_path,
                          text=True, capture_output=True, timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr
    assert 'Traceback' not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert error in lines[0]
    assert time.monotonic() - start < 120
    assert not (tmp_path / 'x.mcap').exists()
