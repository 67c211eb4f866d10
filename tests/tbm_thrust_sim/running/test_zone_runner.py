"""End to end: the embedded runner's bags, read back with a generic MCAP reader.

"Generic" means mcap + mcap-ros2-support only, with the schemas stored in the bag — what any
other tool (Foxglove, rosbag2) would use — not our own reader.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.scenarios.catalog import get as get_scenario

ZONE_TOPICS = {'/tbm/zone_0/state': 'tbm_thrust_msgs/msg/ZoneState',
               '/tbm/zone_0/sensors': 'tbm_thrust_msgs/msg/ZoneSensors',
               '/tbm/zone_0/setpoint': 'tbm_thrust_msgs/msg/ZoneSetpoint',
               '/tbm/zone_0/command': 'tbm_thrust_msgs/msg/ZoneCommand',
               '/tbm/zone_0/controller_state': 'tbm_thrust_msgs/msg/ControllerState'}


def generic_read(bag: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(log_time ns, decoded message)] using only the bag's own schemas."""
    out: dict[str, list[tuple[int, object]]] = {}
    with bag.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema is not None
            assert schema.encoding == 'ros2msg'
            assert channel.message_encoding == 'cdr'
            assert ZONE_TOPICS[channel.topic] == schema.name
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def series(msgs: list[tuple[int, object]], field: str) -> np.ndarray:
    return np.array([getattr(m, field) for _, m in msgs])


@pytest.fixture(scope='module')
def speed_regulation(recorded_run: Callable[[str, str], Path]) -> dict[str, list]:
    return generic_read(recorded_run('speed-regulation', 'pid') / 'speed-regulation.mcap')


def test_bag_has_the_contract_topics_at_100_hz(speed_regulation: dict[str, list]) -> None:
    assert set(speed_regulation) == set(ZONE_TOPICS)
    for msgs in speed_regulation.values():
        assert len(msgs) == 15000  # 150 s at 100 Hz
        stamps = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                           for _, m in msgs])
        log_times = np.array([lt for lt, _ in msgs])
        assert np.array_equal(stamps, log_times)  # log_time = header stamp (sim time)
        assert np.all(np.diff(stamps) == 10_000_000)
    cmds = speed_regulation['/tbm/zone_0/command']
    u = np.concatenate([series(cmds, 'pfcv_input'), series(cmds, 'pprv_input')])
    assert np.all((u >= 0) & (u <= 1))
    assert {m.controller for _, m in speed_regulation['/tbm/zone_0/controller_state']} == {'pid'}


def test_speed_within_2_percent_over_last_10_s_of_each_segment(
        speed_regulation: dict[str, list]) -> None:
    states = speed_regulation['/tbm/zone_0/state']
    t = np.array([lt for lt, _ in states]) * 1e-9
    v = series(states, 'speed')
    P = series(states, 'pressure')
    scen = get_scenario('speed-regulation')
    p = ZoneParams()
    ends = [*scen.boundaries(), scen.duration]
    for seg, t_end in zip(scen.segments, ends, strict=True):
        last = (t >= t_end - 10.0) & (t < t_end)
        assert np.max(np.abs(v[last] - seg.speed)) <= 0.02 * seg.speed
        # the chamber pressure settles on the load line P = (a v + b)/A, not on the set point
        p_load = p.load_pressure(seg.speed, seg.ground.a, seg.ground.b)
        assert np.max(np.abs(P[last] - p_load)) < 0.05e5
        assert p_load < seg.pressure  # relief closed at steady state (docs/MODEL.md)


@pytest.mark.parametrize('scenario', ['load-step', 'load-disturbance'])
def test_other_scenarios_track_speed(recorded_run: Callable[[str, str], Path],
                                     scenario: str) -> None:
    msgs = generic_read(recorded_run(scenario, 'pid') / f'{scenario}.mcap')
    states = msgs['/tbm/zone_0/state']
    t = np.array([lt for lt, _ in states]) * 1e-9
    v = series(states, 'speed')
    scen = get_scenario(scenario)
    ends = [*scen.boundaries(), scen.duration]
    for seg, t_end in zip(scen.segments, ends, strict=True):
        last = (t >= t_end - 10.0) & (t < t_end)
        ripple_allowance = seg.ground.df_amplitude / seg.ground.a  # dF can only move to v or P
        assert np.max(np.abs(v[last] - seg.speed)) <= 0.02 * seg.speed + ripple_allowance
        assert np.all(np.isfinite(v))
