"""The steering outer loop: signs, correction curve, rate limit per m of advance, freezing on
allocation saturation, registry."""

from __future__ import annotations

import pytest

from tbm_thrust_control.laws import steering
from tbm_thrust_control.laws.steering import GuidanceData, LookaheadParams, LookaheadSteering
from tbm_thrust_control.spec import InputError

MM = 1e-3


def reading(station: float, dev_h: float = 0.0, dev_v: float = 0.0, design_pitch: float = 0.0,
            design_yaw: float = 0.0) -> GuidanceData:
    return GuidanceData(station=station, dev_h_head=dev_h, dev_v_head=dev_v, dev_h_tail=dev_h,
                        dev_v_tail=dev_v, trend_h=0.0, trend_v=0.0, design_pitch=design_pitch,
                        design_yaw=design_yaw)


def test_signs_right_turns_left_and_high_dives() -> None:
    s = LookaheadSteering(LookaheadParams(lookahead=10.0, rate_limit=1.0, integral_distance=0,
                                          filter_distance=0.0))
    s.reset(0.0, 0.0)
    s.update(reading(0.0), False)
    pitch, yaw = s.update(reading(10.0, dev_h=0.010, dev_v=0.010), False)
    assert yaw == pytest.approx(0.010 / 10.0)    # right of the axis -> yaw left (+)
    assert pitch == pytest.approx(0.010 / 10.0)  # above the axis -> nose down (+)
    pitch, yaw = s.update(reading(20.0, dev_h=-0.010, dev_v=-0.010), False)
    assert yaw == pytest.approx(-1e-3)
    assert pitch == pytest.approx(-1e-3)


def test_design_attitude_is_fed_forward() -> None:
    s = LookaheadSteering(LookaheadParams())
    s.reset(0.01, 0.02)
    # the first reading: the correction is what the held set point is against the design
    assert s.update(reading(0.0, design_pitch=0.01, design_yaw=0.02), False) == \
        pytest.approx((0.01, 0.02))
    # on the axis, the set point follows the design attitude as it turns
    assert s.update(reading(0.001, design_pitch=0.011, design_yaw=0.025), False) == \
        pytest.approx((0.011, 0.025))


def test_rate_limit_per_metre_of_advance() -> None:
    p = LookaheadParams(lookahead=1.0, max_correction=0.02, rate_limit=1.2 * MM,
                        integral_distance=0.0, filter_distance=0.0)
    s = LookaheadSteering(p)
    s.reset(0.0, 0.0)
    s.update(reading(0.0), False)
    yaws = [s.update(reading(0.1 * k, dev_h=0.003), False)[1] for k in range(1, 40)]
    steps = [b - a for a, b in zip([0.0, *yaws], yaws, strict=False)]
    assert max(steps) == pytest.approx(1.2 * MM * 0.1)   # per 0.1 m of advance
    assert sum(1 for st in steps if st > 0) == 25         # 3 mm/m at 1.2 mm/m per m: 2.5 m
    assert yaws[-1] == pytest.approx(0.003)               # the target e/D, reached
    # standing still (no advance): no change however large the deviation
    before = s.update(None, False)
    assert s.update(reading(3.9, dev_h=0.3), False) == pytest.approx(before)


def test_correction_is_clipped_and_frozen_while_saturated() -> None:
    s = LookaheadSteering(LookaheadParams(lookahead=1.0, max_correction=2 * MM, rate_limit=1.0,
                                          integral_distance=0.0))
    s.reset(0.0, 0.0)
    s.update(reading(0.0), False)
    assert s.update(reading(1.0, dev_h=0.5), False)[1] == pytest.approx(2 * MM)
    held = s.update(reading(2.0, dev_h=-0.5), True)
    assert held[1] == pytest.approx(2 * MM)
    assert s.frozen
    assert s.update(reading(3.0, dev_h=-0.5), False)[1] == pytest.approx(-2 * MM)


def test_integral_removes_a_constant_drift() -> None:
    # the shield drifts right by 2 mm/m of advance beyond what the correction does (a
    # clothoid's kappa' L^2 / 12); the integral finds the 2 mm/m, the deviation returns to 0
    s = LookaheadSteering(LookaheadParams())
    s.reset(0.0, 0.0)
    e, station = 0.0, 0.0
    s.update(reading(station), False)
    for _ in range(2000):
        yaw = s.update(reading(station, dev_h=e), False)[1]
        e += 0.05 * (2 * MM - yaw)
        station += 0.05
    assert abs(e) < 1e-4
    assert yaw == pytest.approx(2 * MM, abs=1e-5)
    p0 = LookaheadSteering(LookaheadParams(integral_distance=0.0))
    p0.reset(0.0, 0.0)
    e, station = 0.0, 0.0
    for _ in range(2000):
        yaw = p0.update(reading(station, dev_h=e), False)[1]
        e += 0.05 * (2 * MM - yaw)
        station += 0.05
    assert e == pytest.approx(6.0 * 2 * MM, rel=1e-2)    # P only: D times the drift


@pytest.mark.parametrize('sigma', [0.0, 0.5 * MM, 2.0 * MM])
def test_the_integral_finds_a_drift_through_guidance_noise(sigma: float) -> None:
    """A kinematic shield at 1.2 mm of advance per reading drifting 0.5 mm/m beyond the
    correction, read with sigma of noise per deviation: after 60 m the integral holds the
    drift within 20 % and the mean deviation over the last 12 m is within 1 mm (the noise
    made the rate limiter act on almost every reading; it used to block the integral)."""
    import numpy as np
    rng = np.random.default_rng(1)
    s = LookaheadSteering(LookaheadParams())
    s.reset(0.0, 0.0)
    e, station, ds, late = 0.0, 0.0, 1.2e-3, []
    for _ in range(round(60.0 / ds)):
        noisy = e + sigma * rng.standard_normal(2)
        yaw = s.update(GuidanceData(station=station, dev_h_head=noisy[0], dev_v_head=0.0,
                                    dev_h_tail=noisy[1], dev_v_tail=0.0, trend_h=0.0,
                                    trend_v=0.0, design_pitch=0.0, design_yaw=0.0), False)[1]
        e += ds * (0.5 * MM - yaw)
        station += ds
        if station > 48.0:
            late.append(e)
    assert s.i_h == pytest.approx(0.5 * MM, rel=0.2)
    assert abs(float(np.mean(late))) < 1.0 * MM


def test_none_holds_and_registry() -> None:
    s = steering.make('none', {})
    s.reset(0.1, 0.2)
    assert s.update(reading(5.0, dev_h=1.0), False) == (0.1, 0.2)
    assert steering.make('lookahead', {'lookahead': 20.0}).params.lookahead == 20.0
    with pytest.raises(InputError, match="unknown steering controller 'x'"):
        steering.make('x', {})
    with pytest.raises(InputError, match=r'steering\.lookahead'):
        steering.make('lookahead', {'lookahead': 0.0})
    with pytest.raises(InputError, match='has no parameters'):
        steering.make('none', {'lookahead': 1.0})


def _ramp_filter(attitude_given: bool, predict: float = 1.0) -> tuple[float, float]:
    """A straight DTA, the shield's attitude 4 mm/m off the design in both planes: the mean
    deviation is the ramp e(s) = e0 - 4e-3 s exactly; (e_f - e) in each plane after 3 m."""
    from tbm_thrust_control.laws import steering as st
    ctrl = st.make('lookahead', {'max_correction': 0.0, 'predict': predict})
    ctrl.reset(0.0, 0.0)
    off = 4e-3
    e0, ds = 0.010, 1.2e-3
    for k in range(2500):
        s = k * ds
        e = e0 - off * s
        g = st.GuidanceData(station=s, dev_h_head=e, dev_v_head=e, dev_h_tail=e, dev_v_tail=e,
                            trend_h=0.0, trend_v=0.0, design_pitch=0.0, design_yaw=0.0)
        ctrl.update(g, False, (off, off) if attitude_given else None)
    assert isinstance(ctrl, st.LookaheadSteering)
    e_end = e0 - off * 2499 * ds
    return ctrl.e_f[0] - e_end, ctrl.e_f[1] - e_end  # type: ignore[operator]


def test_the_attitude_estimate_removes_the_deviation_filters_lag() -> None:
    """de/ds = -(a - a_d): predicted with the estimate the low-pass has no lag behind the
    ramp; without it (or with steering.predict = 0) it trails by (a - a_d) L_f = 2 mm."""
    lag_v, lag_h = _ramp_filter(True)
    assert abs(lag_v) < 1e-12
    assert abs(lag_h) < 1e-12
    for lag in (_ramp_filter(False), _ramp_filter(True, predict=0.0)):
        assert lag[0] == pytest.approx(4e-3 * 0.5, rel=0.01)  # m: slope x L_f
        assert lag[1] == pytest.approx(4e-3 * 0.5, rel=0.01)
