"""Guidance quantities against hand-computed cases, the pose integration, the guidance sensor
and the tolerance bands."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tbm_thrust_control.laws.steering import GuidanceData
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.scenarios import alignment
from tbm_thrust_sim.scenarios import guidance as gd

L = 8.5


def test_offset_and_rotated_shield_on_a_straight() -> None:
    dta = alignment.load('straight')
    pitch, yaw = 1e-3, 2e-3  # 1 mm/m nose down, 2 mm/m nose left
    pose = gd.ShieldPose.on_axis(dta, 50.0, L, dev_h=0.030, dev_v=0.020)
    head, tail = pose.ends(pitch, yaw)
    g = gd.guidance_of(dta, head, tail, pose.yaw_ref)
    # by hand: the ends move by (L/2) d with d = (cos p cos y, cos p sin y, -sin p)
    dy = 4.25 * math.cos(pitch) * math.sin(yaw)
    dz = -4.25 * math.sin(pitch)
    assert g.station == pytest.approx(50.0 + 4.25 * math.cos(pitch) * math.cos(yaw), abs=1e-9)
    assert g.dev_h_head == pytest.approx(0.030 - dy, abs=1e-12)   # right +: left motion -
    assert g.dev_h_tail == pytest.approx(0.030 + dy, abs=1e-12)
    assert g.dev_v_head == pytest.approx(0.020 + dz, abs=1e-12)
    assert g.dev_v_tail == pytest.approx(0.020 - dz, abs=1e-12)
    assert g.trend_h == pytest.approx(-2 * dy / L, abs=1e-12)    # ~ -yaw
    assert g.trend_v == pytest.approx(2 * dz / L, abs=1e-12)     # ~ -pitch
    assert g.design_pitch == 0.0
    assert g.design_yaw == 0.0
    # numbers: 21.5 mm / 38.5 mm horizontally, 15.75 / 24.25 mm vertically
    assert 1e3 * g.dev_h_head == pytest.approx(21.5, abs=1e-4)
    assert 1e3 * g.dev_v_tail == pytest.approx(24.25, abs=1e-4)


def test_shield_on_the_chord_of_a_circle_and_offset_outward() -> None:
    dta = alignment.load('s-curve-300')  # left arc R 300 m over stations 30 .. 50
    r = 300.0
    a = dta.at(40.0)
    centre = np.array([a.x - r * math.sin(a.bearing), a.y + r * math.cos(a.bearing), 0.0])
    half = math.asin(L / (2 * r))                  # half the angle the chord subtends
    p1, p2 = dta.at(40.0 - r * half), dta.at(40.0 + r * half)
    tail, head = p1.xyz, p2.xyz
    assert np.linalg.norm(head - tail) == pytest.approx(L, abs=1e-9)
    g = gd.guidance_of(dta, head, tail)
    assert g.dev_h_head == pytest.approx(0.0, abs=1e-9)
    assert g.dev_h_tail == pytest.approx(0.0, abs=1e-9)
    assert g.trend_h == pytest.approx(0.0, abs=1e-12)
    assert g.design_yaw == pytest.approx(a.bearing, abs=1e-9)  # the chord's direction
    # 10 mm outward (to the right of a left curve) along the normal at the middle
    out = -np.array([-math.sin(a.bearing), math.cos(a.bearing), 0.0]) * 0.010
    g2 = gd.guidance_of(dta, head + out, tail + out)
    expected = np.linalg.norm(head + out - centre) - r        # by hand: radial distance
    assert g2.dev_h_head == pytest.approx(expected, abs=1e-9)
    assert expected == pytest.approx(0.010 * math.cos(half), abs=1e-7)
    assert g2.dev_h_tail == pytest.approx(g2.dev_h_head, abs=1e-9)
    # the same shield yawed 1 mm/m to the left about its middle: head left, tail right
    mid = 0.5 * (head + tail)
    rot = np.array([[math.cos(1e-3), -math.sin(1e-3), 0], [math.sin(1e-3), math.cos(1e-3), 0],
                    [0, 0, 1]])
    g3 = gd.guidance_of(dta, mid + rot @ (head - mid), mid + rot @ (tail - mid))
    assert g3.trend_h == pytest.approx(-1e-3, rel=1e-3)
    assert g3.design_yaw == pytest.approx(a.bearing, abs=1e-5)


def test_sag_chord_has_no_vertical_deviation() -> None:
    dta = alignment.load('sag')
    p1, p2 = dta.at(45.0), dta.at(45.0 + L)
    g = gd.guidance_of(dta, p2.xyz, p1.xyz)
    assert g.dev_v_head == pytest.approx(0.0, abs=1e-12)
    assert g.dev_v_tail == pytest.approx(0.0, abs=1e-12)
    # design pitch: nose up (negative) where the profile climbs... here it still falls
    rise = p2.z - p1.z
    assert g.design_pitch == pytest.approx(-math.atan2(rise, L), abs=1e-9)


def test_pose_integration_and_quaternion() -> None:
    dta = alignment.load('straight')
    pose = gd.ShieldPose.on_axis(dta, 10.0, L)
    for _ in range(1000):
        pose.advance(1e-3, 2e-3, -1e-3)
    d = gd.axis(2e-3, -1e-3)
    assert pose.centre == pytest.approx(np.array([10.0, 0.0, 0.0]) + d, abs=1e-12)
    # the quaternion rotates +x onto the axis
    x, y, z, w = gd.quaternion(0.3, -0.7)
    q = np.array([x, y, z])
    v = np.array([1.0, 0.0, 0.0])
    rotated = v + 2 * w * np.cross(q, v) + 2 * np.cross(q, np.cross(q, v))
    assert rotated == pytest.approx(gd.axis(0.3, -0.7), abs=1e-12)


def _reading(dev: float) -> GuidanceData:
    return GuidanceData(station=1.0, dev_h_head=0.0, dev_v_head=0.0, dev_h_tail=dev,
                        dev_v_tail=0.0, trend_h=0.0, trend_v=0.0, design_pitch=0.0,
                        design_yaw=0.0)


def test_tolerance_events_exactly_at_the_band_crossings() -> None:
    p = gd.GuidanceParams()  # 25 / 50 mm
    mon = gd.ToleranceMonitor(p)
    devs = [0.0, 0.0249, 0.025, -0.0499, -0.050, 0.060, 0.0301, 0.0229, -0.0001]
    changes = [mon.update(float(k), _reading(d))[1] for k, d in enumerate(devs)]
    assert changes == [None, None, 1, None, 2, None, 1, 0, None]
    assert [e['t'] for e in mon.transitions] == [2.0, 4.0, 6.0, 7.0]
    g, _ = mon.update(9.0, _reading(0.07))
    assert g.level == 2
    with pytest.raises(InputError, match=r'guidance\.warn'):
        gd.GuidanceParams(warn=0.06)


@pytest.mark.parametrize(('hysteresis', 'transitions'), [(0.002, 1), (0.0, 10)])
def test_a_level_does_not_flap_on_readings_around_a_band_edge(hysteresis: float,
                                                              transitions: int) -> None:
    """Readings alternating 0.5 mm above and below the warning band: one warning (the
    band is left only 2 mm inside it), not one transition per reading; it clears below
    23 mm exactly."""
    mon = gd.ToleranceMonitor(gd.GuidanceParams(hysteresis=hysteresis))
    for k in range(10):
        mon.update(float(k), _reading(0.0255 if k % 2 == 0 else -0.0245))
    assert len(mon.transitions) == transitions
    if hysteresis:
        assert mon.update(10.0, _reading(0.0231))[1] is None
        assert mon.update(11.0, _reading(0.0229))[1] == 0


def test_tolerance_bands_are_parameters() -> None:
    mon = gd.ToleranceMonitor(gd.GuidanceParams(warn=0.010, alarm=0.020))
    assert [mon.update(0.0, _reading(d))[0].level for d in (0.009, 0.010, 0.019, 0.020)] \
        == [0, 1, 1, 2]


def test_guidance_sensor_rate_delay_noise() -> None:
    sensor = gd.GuidanceSensor(gd.GuidanceParams(rate=1.0, delay=1.0, sigma=0.002), seed=3)
    h = 0.1
    got = []
    for n in range(50):
        t = n * h
        if sensor.due(t):
            sensor.measure(t, dataclasses.replace(_reading(0.0), station=t), L)
        r = sensor.available(t)
        if r is not None:
            got.append((t, r[0], r[1]))
    # one reading per second, each 1 s after it was taken
    assert [round(tm, 6) for _, tm, _ in got] == [0.0, 1.0, 2.0, 3.0]
    assert all(abs(ta - tm - 1.0) < 1e-6 for ta, tm, _ in got)
    noisy = [g.dev_h_tail for _, _, g in got]
    assert all(abs(v) > 0.0 for v in noisy)
    assert max(abs(v) for v in noisy) < 0.02
    assert all(g.trend_h == pytest.approx((g.dev_h_head - g.dev_h_tail) / L) for *_, g in got)
