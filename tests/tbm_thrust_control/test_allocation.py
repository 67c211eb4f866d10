"""Allocation: exact moments when no limit binds, predictable saturation when one does."""

from __future__ import annotations

import pytest

from tbm_thrust_control.allocation import BAR, AllocationParams, ZoneLoad, allocate

P = AllocationParams(r_z=2.835, area=0.0314159)
LOADS = [ZoneLoad(a=2e8, b=100e3), ZoneLoad(a=2e8, b=110e3), ZoneLoad(a=2.5e8, b=130e3),
         ZoneLoad(a=2e8, b=90e3)]


def moments(forces: tuple[float, ...], r_z: float) -> tuple[float, float]:
    return (forces[0] - forces[2]) * r_z, (forces[1] - forces[3]) * r_z


@pytest.mark.parametrize(('m_pitch', 'm_yaw'), [(0.0, 0.0), (50e3, -20e3), (-120e3, 80e3)])
def test_moments_reproduced_exactly_without_limits(m_pitch: float, m_yaw: float) -> None:
    v = 0.5e-3
    res = allocate(m_pitch, m_yaw, v, LOADS, P)
    assert res.saturated == (False, False)
    assert moments(res.forces, P.r_z) == pytest.approx((m_pitch, m_yaw), abs=1e-6)
    assert res.moments == pytest.approx((m_pitch, m_yaw), abs=1e-6)
    # total thrust = sum of the zones' load-model forces at the advance speed
    assert sum(res.forces) == pytest.approx(sum(ld.a * v + ld.b for ld in LOADS))
    # the jacks share the advance: every zone's speed set point is v; pressures F/A + margin
    assert res.speeds == (v, v, v, v)
    for f, p in zip(res.forces, res.pressures, strict=True):
        assert p == pytest.approx(f / P.area + P.margin)
    # the common base force: the pair sums are those of a v + mean(b)
    b_mean = sum(ld.b for ld in LOADS) / 4
    assert res.forces[0] + res.forces[2] == pytest.approx(
        (LOADS[0].a + LOADS[2].a) * v + 2 * b_mean)


def test_p_min_above_p_max_is_refused() -> None:
    from tbm_thrust_control.spec import InputError
    with pytest.raises(InputError, match=r'allocation\.p_min'):
        AllocationParams(p_min=200 * BAR, p_max=100 * BAR)


def test_pressure_difference_limit_saturates_predictably() -> None:
    limit = AllocationParams(r_z=P.r_z, area=P.area, dp_max=10 * BAR)
    demand = 200e3  # N m: would need ~22 bar between top and bottom
    res = allocate(demand, 0.0, 0.5e-3, [ZoneLoad(2e8, 100e3)] * 4, limit)
    assert res.saturated == (True, False)
    dp = (res.forces[0] - res.forces[2]) / limit.area
    assert dp == pytest.approx(10 * BAR)  # on the limit, not beyond
    assert res.moments[0] == pytest.approx(10 * BAR * limit.area * limit.r_z)
    assert res.moments[0] < demand
    # the opposite sign saturates symmetrically
    neg = allocate(-demand, 0.0, 0.5e-3, [ZoneLoad(2e8, 100e3)] * 4, limit)
    assert neg.moments[0] == pytest.approx(-res.moments[0])


def test_no_negative_speed_and_pressure_ceiling() -> None:
    res = allocate(0.0, -5e6, 0.2e-3, LOADS, P)  # huge yaw demand
    assert res.saturated[1]
    assert min(res.speeds) >= -1e-15
    assert max(res.pressures) <= P.p_max + P.margin + 1e-6
    assert abs(res.pressures[1] - res.pressures[3]) <= P.dp_max + 1e-6
