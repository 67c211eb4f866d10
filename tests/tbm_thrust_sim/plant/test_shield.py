"""Four zones + attitude in one closed loop, both actuator modes, from the bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.api import run_scenario
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.plant.attitude import AttitudeParams, zone_moments

CONTRACT = {'/tbm/attitude': 'tbm_thrust_msgs/msg/ShieldAttitude',
            '/tbm/attitude/measured': 'tbm_thrust_msgs/msg/ShieldAttitude',
            '/tbm/attitude/estimate': 'tbm_thrust_msgs/msg/ShieldAttitude',
            '/tbm/attitude/setpoint': 'tbm_thrust_msgs/msg/AttitudeSetpoint',
            '/tbm/attitude/controller_state': 'tbm_thrust_msgs/msg/ControllerState'}
for _i in range(4):
    CONTRACT.update({f'/tbm/zone_{_i}/state': 'tbm_thrust_msgs/msg/ZoneState',
                     f'/tbm/zone_{_i}/sensors': 'tbm_thrust_msgs/msg/ZoneSensors',
                     f'/tbm/zone_{_i}/setpoint': 'tbm_thrust_msgs/msg/ZoneSetpoint',
                     f'/tbm/zone_{_i}/command': 'tbm_thrust_msgs/msg/ZoneCommand',
                     f'/tbm/zone_{_i}/controller_state': 'tbm_thrust_msgs/msg/ControllerState'})


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = {}
    for name in ('attitude-rectification', 'attitude-rectification-zones'):
        d = tmp_path_factory.mktemp(name)
        out[name] = run_scenario(name, 'pid', d, sets=['run.duration=40'], progress=False).bag
    return out


@pytest.mark.parametrize('name', ['attitude-rectification', 'attitude-rectification-zones'])
def test_contract_topics_in_the_bag(runs: dict[str, Path], name: str) -> None:
    assert bag.bag_topics(runs[name]) == CONTRACT
    with bag.BagReader(runs[name]) as r:
        ids = {m.msg.zone_id for m in r.messages(['/tbm/attitude/controller_state'])}
    assert ids == {255}


def test_ideal_moment_tracks_within_the_papers_band(runs: dict[str, Path]) -> None:
    a = analysis.load_attitude(runs['attitude-rectification'])
    late = a.t > 10.0
    e_pitch = (a.pitch_sp - a.pitch)[late] / 1e-3  # mm/m
    e_yaw = (a.yaw_sp - a.yaw)[late] / 1e-3
    assert e_pitch.min() >= -0.03
    assert e_pitch.max() <= 0.02
    assert e_yaw.min() >= -0.013
    assert e_yaw.max() <= 0.012


def test_zones_mode_steers_with_the_zone_forces(runs: dict[str, Path]) -> None:
    """The attitude is held by the recorded jack forces: at quasi-steady state the mean jack
    moment balances the soil's spring and the weight's moment, M = K theta - m0 g e_g."""
    a = analysis.load_attitude(runs['attitude-rectification-zones'])
    assert np.all(np.isfinite(a.zone_pressure))
    p = AttitudeParams()
    forces = a.zone_pressure * (np.pi / 4 * 0.2**2)
    m_pitch = np.array([zone_moments(tuple(f), p.r_z)[0] for f in forces])
    late = a.t > 20.0
    expected = p.k_theta * np.mean(a.pitch[late]) - p.m0 * 9.80665 * p.e_g
    assert np.mean(m_pitch[late]) == pytest.approx(expected, rel=0.1)
    e_pitch = (a.pitch_sp - a.pitch)[late] / 1e-3
    assert np.max(np.abs(e_pitch)) < 0.05  # the band itself is measured by the report


def test_recorded_strokes_follow_the_shield_rotation(runs: dict[str, Path]) -> None:
    """From the bag alone: s_top - s_bottom = 2 r (theta - theta0) and s_left - s_right =
    -2 r (psi - psi0) at every recorded sample (one rigid shield)."""
    strokes: dict[int, list[float]] = {}
    with bag.BagReader(runs['attitude-rectification-zones']) as r:
        for m in r.messages([f'/tbm/zone_{i}/state' for i in range(4)]):
            strokes.setdefault(m.msg.zone_id, []).append(m.msg.stroke)
    a = analysis.load_attitude(runs['attitude-rectification-zones'])
    s = {k: np.array(v)[:len(a.t)] for k, v in strokes.items()}
    r_z = AttitudeParams().r_z
    top_bottom = s[0] - s[2] - 2 * r_z * (a.pitch - a.pitch[0])
    left_right = s[3] - s[1] + 2 * r_z * (a.yaw - a.yaw[0])
    assert np.ptp(s[0]) > 1e-3  # the shield advanced
    assert np.max(np.abs(top_bottom)) < 1e-12
    assert np.max(np.abs(left_right)) < 1e-12
