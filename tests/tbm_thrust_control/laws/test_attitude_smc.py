"""Seed 001's rectification SMC on the nominal model: the sliding variable enters the
boundary layer in finite time and the tracking error stays within delta/c."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tbm_thrust_control.laws.attitude_smc import AttitudeSmc, AttitudeSmcParams, nominal_planes

PLANT = {'m0': 235e3, 'length': 8.5, 'radius': 3.15, 'zeta0': 0.5, 'k0': 120e3,
         'dzeta_amp': 0.15, 'dk_amp': 3e3, 'w_amp': 20e3, 'e_g': 0.02, 'pivot': 0.0}
DT = 1e-3


@pytest.mark.parametrize('uncertain', [False, True])
def test_error_driven_into_the_boundary_layer(uncertain: bool) -> None:
    pitch_n, _ = nominal_planes(PLANT)
    ctrl = AttitudeSmc(AttitudeSmcParams(), DT, nominal_planes(PLANT))
    p = ctrl.params
    x, xd_rate, x_target = 10.5e-3, -4.04e-7, 10.18e-3  # 0.3 mm/m off a slow ramp
    v = 0.0
    s_hist, e_hist = [], []
    for n in range(60_000):
        t = n * DT
        x_d = x_target + xd_rate * t
        m_p, _ = ctrl.update(t, x_d, 0.0, x, 0.0, v, 0.0)
        c, k, w = pitch_n.c, pitch_n.k, 0.0
        if uncertain:  # the paper's variations, inside the bounds the gain K(t) assumes
            c += pitch_n.dc_max * math.cos(0.6 * math.pi * t)
            k += pitch_n.dk_max * math.sin(0.6 * math.pi * t)
            w = pitch_n.w_max * math.sin(10 * t)
        acc = (m_p + pitch_n.f0 + w - c * v - k * x) / pitch_n.J
        v += DT * acc
        x += DT * v
        s_hist.append(abs(ctrl.s[0]))
        e_hist.append(x_d - x)
    s_a, e_a = np.array(s_hist), np.array(e_hist)
    inside = s_a <= p.delta_pitch * 1.05
    first = int(np.argmax(inside))
    assert not inside[0]
    # reaching: s' <= -eps s - eta sgn s  ->  |s| reaches delta within ln(s0/delta)/eps + ...
    bound = math.log(s_a[0] / p.delta_pitch) / p.eps + s_a[0] / p.eta
    assert first * DT <= bound
    assert np.all(inside[first:])
    # inside the layer: |e| <= delta / c after the surface's own transient (5/c)
    settle = first + int(5 / p.c / DT)
    assert np.max(np.abs(e_a[settle:])) <= p.delta_pitch / p.c * 1.05


@pytest.mark.parametrize('k_layer', [0.0, 10.0])
def test_a_constant_moment_is_taken_over_by_the_layer_integral(k_layer: float) -> None:
    """The zones' setting (c_i 1, bandwidth 16) with a step of constant moment d0 = 85 kN m
    (combined's first ground change) and no variations: the integral brings e to zero either
    way, but without the layer integral s settles where J eps s0 + (J eta + K) = -d0,
    outside the boundary layer; with it s returns inside half the layer."""
    pitch_n, _ = nominal_planes(PLANT)
    params = AttitudeSmcParams(c_i=1.0, bandwidth=16.0, k_layer=k_layer)
    ctrl = AttitudeSmc(params, DT, nominal_planes(PLANT))
    delta = ctrl.delta[0]
    d0 = -85e3
    x = v = 0.0
    for n in range(60_000):
        t = n * DT
        m_p, _ = ctrl.update(t, 0.0, 0.0, x, 0.0, v, 0.0)
        acc = (m_p + pitch_n.f0 + d0 - pitch_n.c * v - pitch_n.k * x) / pitch_n.J
        v += DT * acc
        x += DT * v
    s = float(ctrl.s[0])
    assert abs(x) < 1e-6  # rad: e -> 0 with the integral in both
    K = float(ctrl.K[0])
    if k_layer == 0.0:
        s0 = (-d0 - pitch_n.J * params.eta - K) / (pitch_n.J * params.eps)  # sat = +1
        assert s == pytest.approx(s0, rel=0.02)
        assert abs(s) > 5 * delta
    else:
        assert abs(s) <= 0.5 * delta * 1.001
