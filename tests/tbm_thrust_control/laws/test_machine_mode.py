"""The zone controller's part in the machine's cascade: flow feed, chamber-pressure loop
scheduled on the stroke, no wind-up (tbm_thrust_control/laws/machine_mode.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from tbm_thrust_control import registry
from tbm_thrust_control.base import ZoneSensorsData, ZoneSetpointData
from tbm_thrust_control.estimators.nominal import ValveModel, ZoneNominal
from tbm_thrust_control.laws.machine_mode import ChamberPressureLoop, FlowFeed

LPM = 1e-3 / 60.0
PLANT = {'A': math.pi / 4 * 0.2**2, 'M': 58_750.0, 'E': 1.7e9, 'V_dead': 2.5e-3,
         'Ctp': 6.667e-12, 'K_sv': 20 * LPM, 'omega_n': 62.8, 'zeta_n': 0.7, 'K_sp': 315e5,
         'omega_m': 94.2, 'zeta_m': 0.7, 'K_r': 20 * LPM / 10e5}
NOM = ZoneNominal.from_plant(PLANT)


def test_flow_feed_is_the_jacks_need_plus_the_margin() -> None:
    feed = FlowFeed(NOM, 3 * LPM)
    u = feed.command(0.5e-3, 64e5)
    assert u * NOM.K_sv == pytest.approx(NOM.A * 0.5e-3 + NOM.Ctp * 64e5 + 3 * LPM)


def chamber_step(P: float, target: float, stroke: float, q_m: float, dt: float) -> float:
    """The chamber fed with the margin flow beyond the jack's need, (V/E) P' = q_m - K_r
    (P - P1)+, with the PPRV at the target (ideal), over dt (fine Euler substeps)."""
    g = NOM.E / (NOM.V_dead + NOM.A * stroke)
    n = 20
    for _ in range(n):
        P += dt / n * g * (q_m - NOM.K_r * max(P - target, 0.0))
    return P


@pytest.mark.parametrize('stroke', [0.1, 1.0, 1.9])
def test_pressure_loop_response_over_the_stroke(stroke: float) -> None:
    """Small signal, relief open (a 1 bar step down keeps it open; 10 bar steps at the end
    of a ring, where kp = 3.3, swing the PPRV enough to close it for ~40 ms): the chamber is
    P' = p_c (P1 + q_m/K_r - P)
    with p_c = K_r E / V(s), the PPRV G_v = w_m^2 / (s^2 + 2 z_m w_m s + w_m^2). kp = w_c/p_c,
    ki = w_c cancel the chamber pole, so the loop gain is w_c G_v / s at every stroke; with k_ff
    of the set point fed forward the step answers as
    H(s) = w_m^2 (k_ff p_c s + w_c (s + p_c)) / ((s + p_c)(s (s^2 + 2 z_m w_m s + w_m^2)
    + w_m^2 w_c))."""
    w_c, dt, k_ff, q_m = 30.0, 1e-4, 0.5, 3 * LPM
    loop = ChamberPressureLoop(NOM, q_m, w_c, dt, k_ff)
    pprv = ValveModel(NOM.K_sp, NOM.omega_m, NOM.zeta_m, dt)
    p_c = NOM.relief_pole(stroke)
    P = 70e5  # at steady state: the PPRV at P - q_m/K_r, the model too
    pprv.y = loop.pprv.y = P - q_m / NOM.K_r
    t_hist, P_hist = [], []
    closed = 0
    for k in range(int(0.5 / dt)):
        P_sp = 70e5 if k * dt < 0.2 else 69e5  # 1 bar: the attitude loop's modulation
        target = loop.target(P_sp, P, stroke)
        loop.commit(P_sp, P, target)
        P = chamber_step(P, pprv.value, stroke, q_m, dt)
        pprv.update(min(max(target / NOM.K_sp, 0.0), 1.0))
        if k * dt >= 0.2:
            closed += not loop.relief_open
            t_hist.append(k * dt - 0.2)
            P_hist.append(P)
    t, y = np.array(t_hist), np.array(P_hist)
    wm, zm = NOM.omega_m, NOM.zeta_m
    num = np.polymul([wm**2], np.polyadd([k_ff * p_c, 0.0], [w_c, w_c * p_c]))
    den = np.polymul([1, p_c], np.polyadd(np.polymul([1, 0], [1, 2 * zm * wm, wm**2]),
                                          [wm**2 * w_c]))
    _, h = signal.lti(num, den).step(T=t)
    assert closed == 0
    assert np.max(np.abs(y - (70e5 - 1e5 * h))) < 0.02 * 1e5


@pytest.mark.parametrize('stroke', [0.1, 1.9])
def test_pressure_step_up_is_rate_limited_and_does_not_overshoot(stroke: float) -> None:
    """A step up closes the relief: the chamber rises through the margin flow at (E/V) q_m,
    the integral waits, and the loop takes over when the relief reopens. The rise meets the
    relief's pole p_c at the rate (E/V) q_m, a lag of (E/V) q_m / p_c = q_m/K_r (1.5 bar)
    whatever the stroke; with the PPRV's lag the overshoot stays below 2 q_m/K_r (measured
    2.8 bar at the start of a ring, 0.1 bar at its end)."""
    w_c, dt, q_m = 30.0, 1e-4, 3 * LPM
    loop = ChamberPressureLoop(NOM, q_m, w_c, dt)
    pprv = ValveModel(NOM.K_sp, NOM.omega_m, NOM.zeta_m, dt)
    P = 60e5
    pprv.y = loop.pprv.y = P - q_m / NOM.K_r
    peak, closed = 0.0, 0
    for k in range(int(2.0 / dt)):
        P_sp = 60e5 if k * dt < 0.1 else 70e5
        target = loop.target(P_sp, P, stroke)
        loop.commit(P_sp, P, target)
        closed += not loop.relief_open
        P = chamber_step(P, pprv.value, stroke, q_m, dt)
        pprv.update(min(max(target / NOM.K_sp, 0.0), 1.0))
        peak = max(peak, P) if k * dt >= 0.1 else peak
    assert closed > 0  # the relief did close on the way up
    assert peak - 70e5 < 2 * q_m / NOM.K_r
    assert abs(P - 70e5) < 0.01 * 10e5


def test_no_wind_up_beyond_the_pprv_rating() -> None:
    loop = ChamberPressureLoop(NOM, 3 * LPM, 30.0, 1e-3)
    loop.target(300e5, 350e5, 1.0)
    start = loop.integral
    for _ in range(1000):  # relief open (P above the modelled setting), target above K_sp
        target = loop.target(400e5, 350e5, 1.0)
        assert loop.relief_open
        loop.commit(400e5, 350e5, target)
    assert loop.integral == start
    assert loop.saturated


def test_no_wind_up_while_the_relief_is_closed() -> None:
    """Start-up: the chamber fills below the modelled PPRV setting; the loop has no say, the
    integral waits and the PPRV is set for the set point (P_sp - q_m/K_r)."""
    loop = ChamberPressureLoop(NOM, 3 * LPM, 30.0, 1e-3)
    targets = []
    for k in range(300):
        P = k * 1e3  # filling from rest, far below 64 bar
        targets.append(loop.target(64e5, P, 0.1))
        loop.commit(64e5, P, targets[-1])
    assert not loop.relief_open
    assert loop.integral == pytest.approx(0.5 * 64e5)
    assert targets[-1] == pytest.approx(64e5 - 3 * LPM / NOM.K_r)


@pytest.mark.parametrize('name', ['pid', 'pid-paper', 'asmc'])
def test_every_zone_controller_has_the_machine_mode(name: str) -> None:
    ctrl = registry.make(name, {'machine_mode': 1.0}, 1e-3, PLANT)
    y = ZoneSensorsData(pressure=63e5, stroke=0.5)
    cmd = None
    for k in range(200):
        cmd = ctrl.update(k * 1e-3, ZoneSetpointData(speed=0.5e-3, pressure=64e5), y)
    assert cmd is not None
    # the PFCV is fed, not regulated on speed: the same command whatever the measured speed
    q = NOM.A * 0.5e-3 + NOM.Ctp * 63e5 + 3 * LPM
    assert cmd.pfcv_input == pytest.approx(q / NOM.K_sv)
    assert 0.0 < cmd.pprv_input < 1.0
