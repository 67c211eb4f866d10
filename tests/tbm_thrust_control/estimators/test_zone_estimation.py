"""The estimators a controller uses instead of the plant's state, against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tbm_thrust_control.base import ZoneCommandData, ZoneSensorsData
from tbm_thrust_control.estimators.nominal import ZoneNominal
from tbm_thrust_control.estimators.zone_estimation import (
    AlphaBetaObserver,
    LoadLineObserver,
    alpha_beta_gains,
    zone_estimator,
)
from tbm_thrust_control.laws.pid import PidParams

H = 1e-3


def test_deadbeat_observer_is_the_backward_difference() -> None:
    obs = AlphaBetaObserver(0.0, H)
    xs = np.cumsum(np.random.default_rng(0).normal(size=100)) * 1e-6
    rates = [obs.update(x) for x in xs]
    np.testing.assert_allclose(rates[1:], np.diff(xs) / H, rtol=1e-9, atol=1e-15)


def test_observer_poles_sit_together_at_exp_minus_omega_h() -> None:
    """z^2 - (2 - alpha - beta) z + (1 - alpha): a double root at exp(-omega h)."""
    omega = 20.0
    a, b = alpha_beta_gains(omega, H)
    roots = np.roots([1.0, -(2.0 - a - b), 1.0 - a])
    np.testing.assert_allclose(roots, [math.exp(-omega * H)] * 2, rtol=1e-6)


def test_observer_tracks_a_ramp_without_steady_error() -> None:
    obs = AlphaBetaObserver(5.0, H)
    v = 0.5e-3
    for k in range(5000):
        rate = obs.update(0.1 + v * k * H)
    assert rate == pytest.approx(v, rel=1e-9)


def test_load_line_observer_learns_a_load_step_at_its_pole() -> None:
    """Pressure constant, the load jumps by dF: the true speed drops by dF/a at once; the
    estimate, blind to it in the pressure, converges at the double pole exp(-omega h)."""
    A, a, omega = 0.0314, 2e8, 20.0
    P = 64e5
    F0, dF = P * A - a * 0.5e-3, 30e3
    obs = LoadLineObserver(omega, H, A, a)
    s = 0.1
    errs = []
    for k in range(3000):
        F = F0 + (dF if k >= 1000 else 0.0)
        v = (P * A - F) / a
        est = obs.update(s, P)
        errs.append(est - v)
        s += v * H
    assert abs(errs[999]) < 1e-6 * dF / a  # the start (F_hat = P A, at rest) long learnt
    assert errs[1001] == pytest.approx(dF / a, rel=0.05)  # sees nothing yet
    tau = 2.0 / omega  # a double pole: ~2/omega to 1/e and below
    assert abs(errs[1000 + round(5 * tau / H)]) < 0.05 * dF / a
    assert abs(errs[-1]) < 1e-6 * dF / a


PLANT = {'A': math.pi / 4 * 0.2**2, 'E': 1.7e9, 'V_dead': 2.5e-3, 'Ctp': 0.4 / 60e9,
         'K_sv': 20 / 60e3, 'omega_n': 2 * math.pi * 10, 'zeta_n': 0.7, 'K_sp': 315e5,
         'omega_m': 2 * math.pi * 15, 'zeta_m': 0.7, 'K_r': 20 / 60e3 / 10e5}


def test_valve_estimates_follow_the_nominal_second_order_step_response() -> None:
    """q1_hat after a held unit command: K (1 - e^-zw t (cos wd t + zeta/sqrt(1-z^2) sin))."""
    nom = ZoneNominal.from_plant(PLANT)
    est = zone_estimator(PidParams(), nom, H)
    y = ZoneSensorsData(pressure=50e5, stroke=0.1)
    for _ in range(100):
        e = est.estimate(y)
        est.commit(ZoneCommandData(pfcv_input=1.0, pprv_input=0.5))
    e = est.estimate(y)
    w, z, t = nom.omega_n, nom.zeta_n, 100 * H
    wd = w * math.sqrt(1 - z * z)
    q = nom.K_sv * (1 - math.exp(-z * w * t) * (math.cos(wd * t)
                                                + z / math.sqrt(1 - z * z) * math.sin(wd * t)))
    assert e.pfcv_flow == pytest.approx(q, rel=1e-9)
    assert e.pprv_pressure < 0.5 * nom.K_sp * 1.2


def test_batch_estimator_member_equals_the_single_one() -> None:
    nom = ZoneNominal.from_plant(PLANT)
    p = dataclasses.replace(PidParams(), pressure_filter_bandwidth=50.0)
    single = zone_estimator(p, nom, H)
    batch = zone_estimator(p, nom, H, batch=3)
    rng = np.random.default_rng(2)
    for k in range(300):
        P = 60e5 + rng.normal(size=3) * 1e4
        s = 0.1 + 0.5e-3 * k * H + rng.normal(size=3) * 1e-6
        u = rng.uniform(-0.2, 1.2, size=2)
        e1 = single.estimate(ZoneSensorsData(pressure=float(P[1]), stroke=float(s[1])))
        eb = batch.estimate(ZoneSensorsData(pressure=P, stroke=s))  # type: ignore[arg-type]
        for f in dataclasses.fields(e1):
            assert getattr(e1, f.name) == getattr(eb, f.name)[1], f.name
        single.commit(ZoneCommandData(pfcv_input=float(u[0]), pprv_input=float(u[1])))
        batch.commit(ZoneCommandData(pfcv_input=np.full(3, u[0]),  # type: ignore[arg-type]
                                     pprv_input=np.full(3, u[1])))  # type: ignore[arg-type]


def test_a_non_finite_command_leaves_the_valve_models_on_the_held_one() -> None:
    """The plant holds its last valid command when a NaN arrives; so do the valve models."""
    nom = ZoneNominal.from_plant(PLANT)
    a, b = zone_estimator(PidParams(), nom, H), zone_estimator(PidParams(), nom, H)
    y = ZoneSensorsData(pressure=50e5, stroke=0.1)
    for k in range(50):
        a.estimate(y)
        b.estimate(y)
        a.commit(ZoneCommandData(pfcv_input=0.4, pprv_input=0.2))
        bad = math.nan if k >= 20 else 0.4
        b.commit(ZoneCommandData(pfcv_input=bad, pprv_input=0.2))
    ea, eb = a.estimate(y), b.estimate(y)
    assert ea == eb


def test_load_line_observer_does_not_drift_up_while_the_machine_stands() -> None:
    """Below break-away (P A < F) the noisy stroke must not walk F_hat upwards."""
    A, a = 0.0314, 2e8
    obs = LoadLineObserver(20.0, H, A, a)
    rng = np.random.default_rng(4)
    P = 30e5  # P A = 94 kN below a 100 kN load: the machine stands
    obs.update(0.1, P)
    obs.F_hat = 100e3
    for _ in range(20_000):
        obs.update(0.1 + 1e-6 * rng.normal(), P)
    assert obs.F_hat <= 100e3 + 1e-6
