"""Drives: the steering closed loop on each shipped DTA (kinematic fast path: the inner loop
tracks the set point), and one short drive on the coupled plant recorded to a bag."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_control.laws import steering
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim import api
from tbm_thrust_sim.analysis import steering_metrics
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.scenarios import alignment, drive
from tbm_thrust_sim.scenarios import guidance as gd

L = 8.5


def kinematic_drive(name: str, law: str, start: float, distance: float, offset_h: float,
                    offset_v: float, step: float = 0.01) -> dict[str, np.ndarray]:
    """The outer loop with an ideal inner loop (attitude = set point, first-order lag over
    0.05 m of advance), the guidance read every 0.1 m."""
    dta = alignment.load(name)
    pose = gd.ShieldPose.on_axis(dta, start, L, offset_h, offset_v)
    pitch, yaw = drive.design_attitude(dta, start, L, pose.yaw_ref)
    ctrl = steering.make(law, {})
    ctrl.reset(pitch, yaw)
    sp = (pitch, yaw)
    rows = []
    for k in range(round(distance / step)):
        if k % 10 == 0:
            g = gd.guidance_of(dta, *pose.ends(pitch, yaw), pose.yaw_ref)
            sp = ctrl.update(g, False)
            rows.append((g.station, g.dev_h_head, g.dev_h_tail, g.dev_v_head, g.dev_v_tail,
                         pitch - g.design_pitch, yaw - g.design_yaw))
        a = step / 0.05
        pitch += a * (sp[0] - pitch)
        yaw += a * (sp[1] - yaw)
        pose.advance(step, pitch, yaw)
    r = np.array(rows)
    return {'station': r[:, 0], 'dev': r[:, 1:5], 'rel': r[:, 5:7]}


@pytest.mark.parametrize(('name', 'start', 'distance'), [
    ('straight', 10.0, 80.0), ('s-curve-300', 10.0, 100.0), ('sag', 10.0, 80.0)])
def test_lookahead_is_stable_on_every_shipped_dta(name: str, start: float,
                                                  distance: float) -> None:
    run = kinematic_drive(name, 'lookahead', start, distance, 0.030, -0.020)
    dev = run['dev']
    # back to the axis (within 2 mm over the last 1 m), bounded on the way
    assert np.abs(dev[-10:]).max() < 2e-3
    assert np.abs(dev).max() < 0.045
    # through the curves: never beyond 12 mm once the start offset is corrected (a clothoid
    # alone splits head and tail by -+ kappa' L^3 / 24 = 8.5 mm here, guidance.py)
    assert np.abs(dev[run['station'] > 40.0]).max() < 0.012
    # the commanded attitude change per 1.5 m segment stays inside 2 mm/m
    for plane in (0, 1):
        assert steering_metrics.max_change_per_segment(run['station'], run['rel'][:, plane],
                                                       1.5) <= 2e-3


def test_without_steering_the_s_curve_leaves_the_tolerance() -> None:
    run = kinematic_drive('s-curve-300', 'none', 15.0, 60.0, 0.0, 0.0)
    assert np.abs(run['dev']).max() > 0.5   # the shield goes straight on


@pytest.fixture(scope='module')
def short_drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('drive')
    result = api.run_scenario('drive-s-curve', 'pid', out, progress=False, sets=[
        'drive.ring_length=0.1', 'drive.rings=1', 'drive.speed=0.002',
        'drive.offset_h=0.030', 'guidance.warn=0.020'])
    assert result.status == 'complete'
    return result.bag


def test_short_drive_bag_topics_and_schemas(short_drive: Path) -> None:
    topics = bag.bag_topics(short_drive)
    assert topics['/tbm/guidance'] == 'tbm_thrust_msgs/msg/ShieldGuidance'
    assert topics['/tbm/shield/pose'] == 'geometry_msgs/msg/PoseStamped'
    assert topics['/tbm/dta'] == 'nav_msgs/msg/Path'
    with bag.BagReader(short_drive) as reader:
        chans = {c.topic: c for c, _ in reader.channels().values()}
        assert 'durability: transient_local' in chans['/tbm/dta'].metadata[
            'offered_qos_profiles']
        dta_msgs = list(reader.messages(['/tbm/dta']))
        assert len(dta_msgs) == 1
        assert dta_msgs[0].log_time_ns == 0
        assert dta_msgs[0].msg.header.frame_id == 'tunnel'
        poses = list(reader.messages(['/tbm/shield/pose']))
        assert poses[0].msg.header.frame_id == 'tunnel'
        diags = [s for rec in reader.messages(['/diagnostics']) for s in rec.msg.status]
    # started 30 mm right: in the warning band (20 mm here) from the first reading on
    tol = [s for s in diags if s.name == 'tbm/guidance/tolerance']
    assert tol
    assert tol[0].level == 1
    assert any(s.name == 'tbm/drive/ring' for s in diags)


def test_guidance_in_bulk_equals_message_by_message(short_drive: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """load_guidance reads its three topics as columns; decoded message by message (a bag
    whose topics are not flat) it gives the same arrays, bit for bit."""
    fast = steering_metrics.load_guidance(short_drive)
    with monkeypatch.context() as patch:
        patch.setattr(bag.BagReader, 'columns',
                      lambda self, topics: dict.fromkeys(topics))
        slow = steering_metrics.load_guidance(short_drive)
    assert fast.keys() == slow.keys()
    assert {'t', 'station', 'level', 'pitch', 'yaw_sp'} <= set(fast)
    for k, v in slow.items():
        assert v.dtype == fast[k].dtype
        assert v.tobytes() == fast[k].tobytes(), k


def test_short_drive_guidance_summary(short_drive: Path) -> None:
    s = steering_metrics.summarize(short_drive, warn=0.020)
    d = s['deviations']
    # the drive starts with the mean of head and tail 30 mm right
    g = steering_metrics.load_guidance(short_drive)
    assert 0.5 * (g['dev_h_head'][0] + g['dev_h_tail'][0]) == pytest.approx(0.030, abs=1e-6)
    assert s['readings'] == 50  # 1 Hz over 50 s
    assert d['dev_h_head']['time_warn'] == pytest.approx(50.0, abs=1.0)
    assert d['dev_h_head']['time_alarm'] == 0.0
    assert s['inside_alarm_every_sample']
    assert s['level_time']['warning'] == pytest.approx(50.0, abs=1.0)


def test_drive_input_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r'drive\.start_station'):
        api.run_scenario('drive-s-curve', 'pid', tmp_path / 'a', progress=False,
                         sets=['drive.start_station=118'])
    with pytest.raises(InputError, match='unknown steering controller'):
        api.run_scenario('drive-sag', 'pid', tmp_path / 'b', progress=False, steering='x')
    with pytest.raises(InputError, match='only for drives'):
        api.run_scenario('load-step', 'pid', tmp_path / 'c', progress=False,
                         sets=['guidance.warn=0.01'])
    with pytest.raises(InputError, match=r'drive\.rings'):
        api.run_scenario('drive-sag', 'pid', tmp_path / 'd', progress=False,
                         sets=['drive.rings=1.5'])
    assert not (tmp_path / 'a').exists()


def test_design_attitude_on_the_arc() -> None:
    dta = alignment.load('s-curve-300')
    pitch, yaw = drive.design_attitude(dta, 40.0, L, 0.0)
    assert yaw == pytest.approx(dta.at(40.0).bearing, abs=1e-7)
    assert pitch == 0.0
    assert math.isfinite(yaw)


LAYOUT = Path(__file__).resolve().parents[3] / 'docs' / 'foxglove' / 'steering.json'
SCHEMAS = {'/tbm/dta': 'nav_msgs/msg/Path', '/tbm/shield/pose': 'geometry_msgs/msg/PoseStamped',
           '/tbm/guidance': 'tbm_thrust_msgs/msg/ShieldGuidance',
           **{f'/tbm/zone_{i}/state': 'tbm_thrust_msgs/msg/ZoneState' for i in range(4)}}


def test_foxglove_layout_topics_decode_with_foxgloves_libraries(short_drive: Path) -> None:
    """Every channel decodes with mcap's reader and mcap_ros2's decoder (Foxglove's own
    Python libraries, independent of our bag reader); every topic and field the layout
    references exists in the bag with the schema the panels need."""
    import json

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    decoded: dict[str, list[object]] = {}
    schemas: dict[str, str] = {}
    with short_drive.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
            schemas[channel.topic] = schema.name if schema else ''
    summary_channels = {c.topic for c in reader.get_summary().channels.values()}
    assert set(decoded) == summary_channels  # every channel decoded
    layout = json.loads(LAYOUT.read_text())
    panels = layout['configById']
    three_d = [cfg for pid, cfg in panels.items() if pid.startswith('3D!')]
    assert three_d
    assert three_d[0]['followTf'] == 'tunnel'
    referenced: dict[str, set[str]] = {t: set() for t in three_d[0]['topics']}
    for pid, cfg in panels.items():
        if pid.startswith('Plot!'):
            for path in cfg['paths']:
                topic, _, field = path['value'].partition('.')
                referenced.setdefault(topic, set()).add(field)
    assert {'/tbm/dta', '/tbm/shield/pose', '/tbm/guidance'} <= set(referenced)
    for topic, fields in referenced.items():
        assert schemas.get(topic) == SCHEMAS[topic], topic
        for field in fields:
            assert hasattr(decoded[topic][-1], field), f'{topic}.{field}'
    path_msg = decoded['/tbm/dta'][0]
    assert path_msg.header.frame_id == 'tunnel'
    assert len(path_msg.poses) > 100
    assert all(p.header.frame_id == 'tunnel' for p in decoded['/tbm/shield/pose'])  # type: ignore[attr-defined]


def test_each_ring_reads_its_own_sensor_noise() -> None:
    from tbm_thrust_sim.running.drive_runner import ring_seed
    seeds = [ring_seed(7, k) for k in range(4)]
    assert seeds[0] == 7
    assert len(set(seeds)) == 4
    assert seeds == [ring_seed(7, k) for k in range(4)]
    assert all(0 <= s < 2**63 for s in seeds)


@pytest.mark.parametrize('sensors', ['ideal', 'realistic'])
def test_a_drive_on_the_compiled_loop_writes_the_python_loops_bag(tmp_path: Path,
                                                                  sensors: str) -> None:
    """Two rings (a ring build, the pose carried, the fused estimate and the steering
    across it; realistic: delayed, noisy 1 Hz fixes): the same bag bytes either way."""
    short = ['drive.rings=2', 'drive.ring_length=0.1', 'drive.speed=0.002',
             'guidance.rate=2']
    bags = []
    for compiled in (1, 0):
        result = api.run_scenario('drive-s-curve', 'pid', tmp_path / str(compiled),
                                  progress=False, sensors=sensors, seed=2,
                                  sets=[*short, f'run.compiled={compiled}'])
        assert result.status == 'complete'
        bags.append(result.bag.read_bytes())
    assert len(bags[0]) > 100_000
    assert bags[0] == bags[1]
    poses = [m for m in bag.read_messages(tmp_path / '1' / 'drive-s-curve.mcap',
                                          [gd.POSE_TOPIC])]
    assert len(poses) == 1000  # 10 Hz over 2 rings of 50 s
