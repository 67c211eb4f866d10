"""The attitude loop through the zones, as designed (docs/CONTROL.md, "The cascade"): its
sensitivity peak max|S| (the inverse of the modulus margin) stays at or below 2 over the
whole ring, for the SMC and the PID, with the gains the controllers actually compute.

Linearised pitch plane, discrete at h = 1 ms (zero-order hold): per steering zone (top,
bottom) the PPRV (15 Hz, zeta 0.7), the chamber with its relief open,
(V/E) P' = K_r (P1 - P) - Ctp P - A z theta' (the shield-oil coupling), the zone's PI on the
chamber pressure with the set point fed forward (k_ff), the rigid shield about the tail,
J theta'' = r A (P_top - P_bottom) - C theta' - K theta, and the allocation dP = -/+ M /
(2 r A). The loop is broken at the moment demand.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm

from tbm_thrust_control.estimators.nominal import ZoneNominal
from tbm_thrust_control.laws.attitude_smc import (
    AttitudePid,
    AttitudePidParams,
    AttitudeSmc,
    AttitudeSmcParams,
    nominal_planes,
)
from tbm_thrust_control.laws.pid import PidParams

H = 1e-3
LPM = 1e-3 / 60.0
PLANT = {'A': math.pi / 4 * 0.2**2, 'E': 1.7e9, 'V_dead': 2.5e-3, 'Ctp': 0.4 * LPM / 1e6,
         'K_sv': 20 * LPM, 'K_sp': 315e5, 'K_r': 20 * LPM / 10e5,
         'omega_m': 2 * math.pi * 15, 'zeta_m': 0.7, 'omega_n': 2 * math.pi * 10,
         'zeta_n': 0.7}
BODY = {'m0': 235e3, 'length': 8.5, 'radius': 3.15, 'zeta0': 0.5, 'k0': 120e3,
        'dzeta_amp': 0.15, 'dk_amp': 3e3, 'w_amp': 20e3, 'e_g': 0.02, 'pivot': 4.25}
R_Z = 0.9 * 3.15
BANDWIDTH = 16.0  # the zones-mode scenarios' defaults
C_I = 1.0


def pitch_loop(stroke: float, attitude_gains: tuple[float, float, float], w_c: float,
               k_ff: float, w: np.ndarray) -> np.ndarray:
    """Open-loop frequency response L(e^{j w h}) of the pitch loop at ``stroke``."""
    n_ = ZoneNominal.from_plant(PLANT)
    pitch, _ = nominal_planes(BODY)
    A, r, J = n_.A, R_Z, pitch.J
    g = n_.E / (n_.V_dead + A * stroke)
    wm, zm = n_.omega_m, n_.zeta_m
    # states: (P1, P1', P) top, (P1, P1', P) bottom, theta, theta'; inputs P1* top, bottom
    Ac = np.zeros((8, 8))
    Bc = np.zeros((8, 2))
    for k, (i, z) in enumerate(((0, r), (3, -r))):
        Ac[i, i + 1] = 1.0
        Ac[i + 1, i] = -wm**2
        Ac[i + 1, i + 1] = -2 * zm * wm
        Bc[i + 1, k] = wm**2
        Ac[i + 2, i + 2] = -g * (n_.K_r + n_.Ctp)
        Ac[i + 2, i] = g * n_.K_r
        Ac[i + 2, 7] = -g * A * z
        Ac[7, i + 2] = z * A / J
    Ac[6, 7] = 1.0
    Ac[7, 7] = -pitch.c / J
    Ac[7, 6] = -pitch.k / J
    M = np.zeros((10, 10))
    M[:8, :8] = Ac * H
    M[:8, 8:] = Bc * H
    Md = expm(M)
    Ad, Bd = Md[:8, :8], Md[:8, 8:]
    kp = w_c / n_.relief_pole(stroke)
    # closed zone loops (+ their integrators) driven by the moment demand u
    N = 10
    Acl = np.zeros((N, N))
    Bcl = np.zeros(N)
    Acl[:8, :8] = Ad
    for k, (sign, Pi) in enumerate(((1.0, 2), (-1.0, 5))):
        dP = sign / (2 * r * A)  # set point change per unit moment
        Acl[:8, Pi] -= kp * Bd[:, k]
        Acl[:8, 8 + k] += Bd[:, k]
        Bcl[:8] += (k_ff + kp) * dP * Bd[:, k]
        Acl[8 + k, 8 + k] = 1.0
        Acl[8 + k, Pi] = -H * w_c
        Bcl[8 + k] = H * w_c * dP
    z = np.exp(1j * w * H)
    G_th = np.array([np.linalg.solve(zz * np.eye(N) - Acl, Bcl)[6] for zz in z])
    G_om = np.array([np.linalg.solve(zz * np.eye(N) - Acl, Bcl)[7] for zz in z])
    kp_a, ki_a, kd_a = attitude_gains
    return (kp_a + ki_a * H * z / (z - 1)) * G_th + kd_a * G_om


def smc_gains() -> tuple[float, float, float]:
    """The SMC's linear gains inside its (widened) boundary layer, from the controller, with
    the integral of its sliding surface: M = -(kd theta' + kp theta + ki int theta) with
    kd = J (c + eps) + G/delta - C, kp = c (J eps + G/delta) + J c_i - K,
    ki = c_i (J eps + G/delta), G = J eta + w_max (the nominal C and K cancelled)."""
    p = dataclasses.replace(AttitudeSmcParams(), bandwidth=BANDWIDTH, c_i=C_I)
    planes = nominal_planes(BODY)
    ctrl = AttitudeSmc(p, H, planes)
    n = planes[0]
    G = n.J * p.eta + n.w_max
    lin = n.J * p.eps + G / ctrl.delta[0]
    return p.c * lin + n.J * p.c_i - n.k, p.c_i * lin, n.J * (p.c + p.eps) + G / ctrl.delta[0] - n.c


def pid_gains() -> tuple[float, float, float]:
    """(kp, ki, kd) of the attitude PID with the bandwidth, from the controller."""
    ctrl = AttitudePid(dataclasses.replace(AttitudePidParams(), bandwidth=BANDWIDTH), H,
                       nominal_planes(BODY))
    return ctrl.gains[0]


W = np.logspace(-2, math.log10(0.999 * math.pi / H), 2500)


@pytest.mark.parametrize('stroke', [0.1, 0.5, 1.0, 1.5, 1.9])
@pytest.mark.parametrize('gains', [smc_gains, pid_gains], ids=['smc', 'pid'])
def test_sensitivity_peak_at_most_two_over_the_ring(stroke: float, gains: object) -> None:
    zp = PidParams()
    L = pitch_loop(stroke, gains(), zp.pressure_bandwidth, zp.pressure_feedforward, W)  # type: ignore[operator]
    S = 1.0 / (1.0 + L)
    assert np.max(np.abs(S)) <= 2.0
    # and the loop does reject the 10 rad/s disturbance
    assert abs(S[np.argmin(np.abs(W - 10.0))]) < 0.9


def test_full_feedforward_would_break_the_margin() -> None:
    """The design choice k_ff = 0.5 is load-bearing: with the full set point fed forward the
    peak exceeds 2 along the ring (the review's finding)."""
    L = pitch_loop(0.5, smc_gains(), 30.0, 1.0, W)
    assert np.max(np.abs(1.0 / (1.0 + L))) > 2.0


def _resonant(w: np.ndarray, k: float, phi: float, w0: float,
              washout: float = 0.0) -> np.ndarray:
    """The internal model's discrete transfer function k R(z) (exact zero-order hold, as
    kernels.attitude_kernel.internal_model steps it), behind its input washout
    a (1 - 1/z) / (1 - a/z), a = exp(-w_w h)."""
    c, s = math.cos(w0 * H), math.sin(w0 * H)
    A = np.array([[c, s / w0], [-w0 * s, c]])
    B = np.array([(1 - c) / w0**2, s / w0])
    C = np.array([w0 * math.sin(phi), math.cos(phi)])
    a = math.exp(-washout * H) if washout > 0.0 else 0.0
    hp = [a * (1 - 1 / z) / (1 - a / z) if washout > 0.0 else 1.0 for z in np.exp(1j * w * H)]
    return np.array([k * (C @ np.linalg.solve(z * np.eye(2) - A, B)) * f
                     for z, f in zip(np.exp(1j * w * H), hp, strict=True)])


@pytest.mark.parametrize('gains', [smc_gains, pid_gains], ids=['smc', 'pid'])
def test_the_internal_model_keeps_the_margin_and_rejects_its_frequency(gains: object) -> None:
    """With the zones-mode default (k_r, phi at 10 rad/s) the loop keeps max|S| <= 2 over
    the ring, and |S| at 10 rad/s falls below 0.05 (0.58-0.85 without it)."""
    from tbm_thrust_control.estimators.attitude_observer import AttitudeObserverParams
    from tbm_thrust_control.profiles import ZONES_ATTITUDE_DEFAULTS
    k = dict(ZONES_ATTITUDE_DEFAULTS)['internal_model_gain']
    p = AttitudeObserverParams()
    R = _resonant(W, k, p.internal_model_phase, p.internal_model_omega,
                  p.internal_model_washout)
    zp = PidParams()
    i10 = int(np.argmin(np.abs(W - 10.0)))
    for stroke in (0.1, 0.5, 1.0, 1.5, 1.9):
        L = pitch_loop(stroke, gains(), zp.pressure_bandwidth, zp.pressure_feedforward, W)  # type: ignore[operator]
        G = pitch_loop(stroke, (1.0, 0.0, 0.0), zp.pressure_bandwidth,
                       zp.pressure_feedforward, W)  # moment -> angle
        S = 1.0 / (1.0 + L + R * G)
        assert np.max(np.abs(S)) <= 2.0
        assert abs(S[i10]) < 0.05
