"""Valve maps against the analytic second-order step response (seed 000 eqs. 1 and 7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tbm_thrust_sim.plant.valves import ValveMap, saturate


def analytic_step(K: float, omega: float, zeta: float, t: np.ndarray) -> np.ndarray:
    """Unit-step response of K / (s^2/w^2 + 2 z s/w + 1), underdamped (z < 1)."""
    wd = omega * math.sqrt(1 - zeta**2)
    return K * (1 - np.exp(-zeta * omega * t)
                * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)))


@pytest.mark.parametrize(('K', 'f_hz', 'zeta'), [(20 / 60e3, 10.0, 0.7), (315e5, 15.0, 0.3)])
def test_step_response_matches_analytic(K: float, f_hz: float, zeta: float) -> None:
    omega = 2 * math.pi * f_hz
    h = 1e-3
    vm = ValveMap.build(K, omega, zeta, h)
    y, yd = np.array(0.0), np.array(0.0)
    ys = []
    for _ in range(500):
        y, yd = vm.apply(y, yd, 1.0)
        ys.append(float(y))
    t = h * np.arange(1, 501)
    expected = analytic_step(K, omega, zeta, t)
    assert np.max(np.abs(np.array(ys) - expected)) < 1e-9 * K
    overshoot = max(ys) / K - 1
    assert overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)),
                                      rel=1e-3)
    t_peak = t[int(np.argmax(ys))]
    assert t_peak == pytest.approx(math.pi / (omega * math.sqrt(1 - zeta**2)), abs=h)


def test_map_composes_exactly() -> None:
    """Two half steps equal one full step (the map is exact, not an approximation)."""
    K, omega, zeta = 1.0, 60.0, 0.7
    half, full = ValveMap.build(K, omega, zeta, 5e-4), ValveMap.build(K, omega, zeta, 1e-3)
    a = half.apply(*half.apply(0.2, 3.0, 0.8), 0.8)
    b = full.apply(0.2, 3.0, 0.8)
    assert np.allclose(a, b, rtol=1e-12, atol=1e-14)


def test_saturation_clips_to_valve_range() -> None:
    assert saturate([-1.0, 0.3, 2.0]).tolist() == [0.0, 0.3, 1.0]
