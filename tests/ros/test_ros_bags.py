"""rclpy integration: the recorder's bag (generic reader, rosbag2), replay, and a lockstep ROS
run against the embedded runner (same messages, bit for bit)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
import rosutil  # first: sets the loopback DDS environment, skips this module without ROS
from rosutil import params, stamp

# isort: split
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosgraph_msgs.msg import Clock
from rosidl_runtime_py.convert import message_to_ordereddict
from tbm_thrust_msgs.msg import ControllerState, ZoneCommand, ZoneSensors, ZoneSetpoint, ZoneState

from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion
from tbm_thrust_control.nodes.attitude_controller_node import AttitudeControllerNode
from tbm_thrust_control.nodes.zone_controller_node import ZoneControllerNode
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.nodes.plant_node import PlantNode
from tbm_thrust_sim.nodes.recorder_node import RecorderNode
from tbm_thrust_sim.nodes.replay_node import ReplayNode
from tbm_thrust_sim.nodes.scenario_node import ScenarioNode
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.sensors import PRESETS
from tbm_thrust_sim.running.runsetup import fusion_params
from tbm_thrust_sim.running.shield_runner import (
    allocation_params,
    shield_controllers,
    simulate_shield,
)
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller, simulate
from tbm_thrust_sim.scenarios import catalog as scenarios

H = 1e-3


def ros_run(ros: rosutil.RosSession, scenario: str, duration: float, out: Path,
            sample_rate: float = 0.0, sensors: str = 'ideal') -> PlantNode:
    """A lockstep closed loop of ``scenario`` recorded to ``out``: zone scenarios control
    zone 0, shield scenarios all four zones and the attitude; the plant's sensor preset
    ``sensors`` (seed 7)."""
    shield = scenario in scenarios.SHIELD_SCENARIOS
    zones = [0, 1, 2, 3] if shield else [0]
    recorder = ros.add(RecorderNode(context=ros.context, parameter_overrides=params(
        output=str(out), sample_rate=sample_rate)))
    for i in zones:  # a shield scenario's zone-controller defaults, as the embedded runner
        ros.add(ZoneControllerNode(i, context=ros.context, parameter_overrides=params(
            scenario=scenario) if shield else None))
    if shield:
        ros.add(AttitudeControllerNode(context=ros.context, parameter_overrides=params(
            scenario=scenario, sensors=sensors)))
    ros.add(ScenarioNode(context=ros.context, parameter_overrides=params(scenario=scenario)))
    # a shield: + the fused estimate, + the inclinometer of the realistic sensor set
    n_topics = 16 if not shield else 25 + (sensors == 'realistic')
    # the recorder subscribes once the publishers exist: the plant's appear with it, so
    # the plant's start-up delay covers the recorder's discovery of them
    plant = ros.add(PlantNode(context=ros.context, parameter_overrides=params(
        scenario=scenario, zones=zones, duration=duration, startup_delay=1.0,
        sensors=sensors, seed=7)))
    ros.spin_until(lambda: len(recorder.subs) >= n_topics and plant.started, timeout=30.0,
                   what='the recorder to subscribe to every topic')
    steps = round(duration / H)
    ros.spin_until(lambda: plant.finished, timeout=300.0, what=f'{steps} lockstep steps')
    every = round(1 / (sample_rate * H)) if sample_rate else 1
    last = (steps - 1) // every * every * 1_000_000
    ros.spin_until(lambda: all(recorder._last_stamp.get(t) == last for t in recorder.subs),
                   what='the last messages to reach the recorder')
    recorder.close()
    return plant


def embedded_run(scenario: str, duration: float, out: Path, publish_rate: float,
                 sensors: str = 'ideal') -> None:
    """The same scenario on the embedded runner, recorded by BagWriter."""
    preset = PRESETS[sensors]
    sc = scenarios.get_any(scenario)
    plant = ZoneParams()
    run = RunParams(control_period=H, publish_rate=publish_rate, duration=duration)
    with bag.BagWriter(out) as writer:
        if isinstance(sc, scenarios.ShieldScenario):
            attitude = AttitudeParams()
            zcs, att = shield_controllers(sc, 'pid', 'smc', plant, attitude, run,
                                          zone_defaults=preset.controller,
                                          attitude_defaults=preset.attitude_controller)
            fusion = (AttitudeFusion(fusion_params(dict(preset.fusion), plant), H,
                                     attitude.r_z) if sc.actuators == 'zones' else None)
            simulate_shield(sc, zcs, att, plant, attitude,
                            allocation_params(dict(preset.allocation), attitude, plant), run,
                            writer.write, sensors=preset.sensors, seed=7, fusion=fusion)
        else:
            simulate(sc, build_controller('pid', {}, plant, run), plant, run, writer.write,
                     sensors=preset.sensors, seed=7)


def by_topic_and_stamp(path: Path) -> dict[tuple[str, int], dict[str, Any]]:
    out = {}
    for m in bag.read_messages(path):
        d = bag.to_dict(m.msg)
        key = (m.topic, d['header']['stamp']['sec'] * 1_000_000_000
               + d['header']['stamp']['nanosec'])
        assert key not in out, f'duplicate {key}'
        out[key] = d
    return out


@pytest.mark.parametrize(('scenario', 'sensors', 'executor'), [
    ('speed-regulation', 'ideal', 'loop'), ('attitude-rectification', 'ideal', 'loop'),
    ('attitude-rectification-zones', 'ideal', 'loop'),
    ('speed-regulation', 'realistic', 'loop'),
    ('attitude-rectification-zones', 'realistic', 'loop'),
    ('attitude-rectification-zones', 'ideal', 'rclpy')])
def test_lockstep_equals_embedded(scenario: str, sensors: str, executor: str,
                                  tmp_path: Path, as_bits: Any) -> None:
    """0.3 s of each scenario: the recorder at sample_rate 100 Hz (the embedded runner's
    publish_rate) writes exactly the embedded runner's messages, every field identical —
    with the realistic sensors too (the plant node's seeded noise is the runner's); the nodes
    on their LoopExecutor, and once on rclpy's SingleThreadedExecutor."""
    duration = 0.3
    with rosutil.ros_session(rosutil.LoopExecutor if executor == 'loop'
                             else rosutil.SingleThreadedExecutor) as ros:
        plant = ros_run(ros, scenario, duration, tmp_path / 'ros.mcap', sample_rate=100.0,
                        sensors=sensors)
        assert plant.timeouts == 0
    embedded_run(scenario, duration, tmp_path / 'embedded.mcap', publish_rate=100.0,
                 sensors=sensors)
    ros_msgs = by_topic_and_stamp(tmp_path / 'ros.mcap')
    emb_msgs = by_topic_and_stamp(tmp_path / 'embedded.mcap')
    if scenario == 'speed-regulation':  # the embedded zone runner simulates zone 0 only
        ros_msgs = {k: v for k, v in ros_msgs.items() if k[0].startswith('/tbm/zone_0/')}
    assert sorted(ros_msgs) == sorted(emb_msgs)
    assert len(emb_msgs) == 30 * (5 if scenario == 'speed-regulation'
                                  else 25 + (sensors == 'realistic'))
    different = [k for k in emb_msgs if as_bits(ros_msgs[k]) != as_bits(emb_msgs[k])]  # NaN
    assert not different, f'{len(different)} messages differ, first {different[0]}: ' \
        f'{ros_msgs[different[0]]} != {emb_msgs[different[0]]}'


def test_recorder_bag_decodes_with_generic_reader(tmp_path: Path) -> None:
    """Every message of a recorded run decodes with mcap-ros2-support's generic decoder from
    the schemas in the file; channels carry offered_qos_profiles; log time = receive time."""
    out = tmp_path / 'rec.mcap'
    wall0 = time.time_ns()
    with rosutil.ros_session() as ros:
        ros_run(ros, 'speed-regulation', 0.2, out)
    wall1 = time.time_ns()
    decoders = DecoderFactory()
    counts: dict[str, int] = {}
    with open(out, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None
        assert summary.statistics is not None
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == 'ros2msg'
            assert channel.message_encoding == 'cdr'
            assert schema.name.startswith('tbm_thrust_msgs/msg/')
            qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos[0]['reliability'] == 'reliable'
            assert qos[0]['durability'] == 'volatile'
        for schema, channel, message in reader.iter_messages():
            msg = decoders.decoder_for(channel.message_encoding, schema)(message.data)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert wall0 <= message.log_time <= wall1  # receive time, not the sim stamp
            assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec < 2e8
    assert counts['/tbm/zone_0/state'] == counts['/tbm/zone_0/command'] == 200
    assert counts['/tbm/zone_3/setpoint'] == 200
    assert len(counts) == 16  # 4 zone states, sensors, set points; zone 0's command and
    # controller state; the attitude, measured and true, its set point
    rosbag2_py = pytest.importorskip('rosbag2_py', reason='rosbag2 not installed')
    info = rosbag2_py.Info().read_metadata(str(out), 'mcap')
    assert info.message_count == sum(counts.values())
    assert {t.topic_metadata.name for t in info.topics_with_message_count} == set(counts)


def test_replay_republishes_a_bag(tmp_path: Path) -> None:
    """An embedded run's bag (0.2 s at 100 Hz) replayed at half speed with /clock: every
    message arrives unchanged, spread over ~0.38 s of wall time."""
    src = tmp_path / 'embedded.mcap'
    embedded_run('speed-regulation', 0.2, src, publish_rate=100.0)
    expected = by_topic_and_stamp(src)
    topics = {'/tbm/zone_0/state': ZoneState, '/tbm/zone_0/sensors': ZoneSensors,
              '/tbm/zone_0/setpoint': ZoneSetpoint, '/tbm/zone_0/command': ZoneCommand,
              '/tbm/zone_0/controller_state': ControllerState}
    with rosutil.ros_session() as ros:
        probe = ros.node('probe')
        seen = rosutil.Collector(probe, topics)
        clock = rosutil.Collector(probe, {'/clock': Clock})
        arrivals: list[int] = []
        probe.create_subscription(ZoneState, '/tbm/zone_0/state',
                                  lambda _msg: arrivals.append(time.monotonic_ns()), 10)
        replay = ros.add(ReplayNode(context=ros.context, parameter_overrides=params(
            bag=str(src), rate=0.5, publish_clock=True, wait_for_subscribers=True)))
        ros.spin_until(lambda: replay.finished and sum(map(seen.count, topics)) == 100
                       and clock.count('/clock') > 0
                       and stamp(clock.messages['/clock'][-1]) == 190_000_000,
                       what='100 replayed messages and the last /clock')
        assert replay.published == 100
        for topic, msgs in seen.messages.items():
            assert len(msgs) == 20
            for msg in msgs:
                got = dict(message_to_ordereddict(msg))
                want = expected[(topic, stamp(msg))]
                assert got['header']['stamp'] == want['header']['stamp']
                for field, value in want.items():
                    if field != 'header':
                        value = list(value) if isinstance(value, list) else value
                        got_v = got[field]
                        assert (list(got_v) if isinstance(value, list) else got_v) == value
        span = (arrivals[-1] - arrivals[0]) * 1e-9
        assert 0.3 < span < 1.5, f'replay of 0.19 s at rate 0.5 took {span:.3f} s'
        clocks = [stamp(c) for c in clock.messages['/clock']]
        assert clocks == sorted(clocks)
