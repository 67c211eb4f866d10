"""ASMC (seed 000 §3) on its own nominal model: Lyapunov decrease, adaptation signs, reaching,
saturation, the Q1 condition. Coordinates as in the module: mm/s, MPa, L/min, s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tbm_thrust_control.base import ZoneEstimate, ZoneSetpointData
from tbm_thrust_control.laws.asmc import (
    LPM,
    MM_S,
    MPA,
    AsmcController,
    AsmcParams,
    Nominal,
    load_estimate_rate,
    pressure_tau_rates,
    speed_tau_rates,
)
from tbm_thrust_control.spec import InputError

DT = 1e-3
PLANT = {'A': math.pi / 4 * 0.2**2, 'M': 58_750.0, 'E': 1.7e9, 'V_dead': 0.04,
         'Ctp': 0.4 * LPM / 1e6, 'K_sv': 20 * LPM, 'omega_n': 2 * math.pi * 10,
         'zeta_n': 0.7, 'K_sp': 315e5, 'omega_m': 2 * math.pi * 15, 'zeta_m': 0.7}
NOM = Nominal.from_plant(PLANT)


# gains for the integrator-type nominal model (no load damping), see the Lyapunov test
NOMINAL_GAINS = {'kappa': 0.2, 'rho': NOM.g1(0.0), 'h1': 2.0, 'lambda_f': 200.0, 'h2': 10.0}


def controller(**overrides: float) -> AsmcController:
    return AsmcController(dataclasses.replace(AsmcParams(), **overrides), DT, NOM)


def measurement(v: float = 0.5e-3, P: float = 63.7e5, q1: float = 3.5 * LPM,
                q1d: float = 0.0, P1: float = 64e5, P1d: float = 0.0,
                stroke: float = 0.0) -> ZoneEstimate:
    return ZoneEstimate(pressure=P, speed=v, stroke=stroke, pfcv_flow=q1, pprv_flow=0.0,
                           pprv_pressure=P1, pfcv_flow_rate=q1d,
                           pprv_pressure_rate=P1d)


class NominalModel:
    """Seed 000 eq. 9 (constant d, relief closed) and eq. 44, in SI, RK4 with held u."""

    def __init__(self, d: float, y0: np.ndarray) -> None:
        self.d, self.y = d, y0.astype(float)
        p = PLANT
        self.p = p

    def rhs(self, y: np.ndarray, u1: float, u2: float) -> np.ndarray:
        p = self.p
        v, P, q1, q1d, P1, P1d, s = y
        g1 = p['E'] / (p['V_dead'] + p['A'] * s)
        wn, zn, wm, zm = p['omega_n'], p['zeta_n'], p['omega_m'], p['zeta_m']
        return np.array([(p['A'] * P - self.d) / p['M'],
                         g1 * (q1 - p['A'] * v - p['Ctp'] * P),
                         q1d, wn**2 * (p['K_sv'] * u1 - q1) - 2 * zn * wn * q1d,
                         P1d, wm**2 * (p['K_sp'] * u2 - P1) - 2 * zm * wm * P1d, v])

    def step(self, u1: float, u2: float, n: int = 10) -> None:
        h = DT / n
        for _ in range(n):
            k1 = self.rhs(self.y, u1, u2)
            k2 = self.rhs(self.y + h / 2 * k1, u1, u2)
            k3 = self.rhs(self.y + h / 2 * k2, u1, u2)
            k4 = self.rhs(self.y + h * k3, u1, u2)
            self.y = self.y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def measure(self) -> ZoneEstimate:
        v, P, q1, q1d, P1, P1d, s = self.y
        return measurement(v=v, P=P, q1=q1, q1d=q1d, P1=P1, P1d=P1d, stroke=s)


def test_lyapunov_functions_decrease_on_the_nominal_model() -> None:
    """V4 (eq. 39) and V5 (eq. 54) decrease with the estimates at their true values.

    Weighted V4 = e1^2/2 + d~^2/(2 lambda_f) + e2^2/(2 k2) + e3^2/(2 k3) + s1^2/(2 a1 k3),
    k2 = kappa/As, k3 = rho k2/g1 (docs/CONTROL.md): the cross terms cancel exactly. The gains suit
    this integrator-type nominal model (no load damping); the paper's unweighted kappa = As
    puts a ~530 rad/s loop around a 63 rad/s valve and diverges (docs/CONTROL.md).
    """
    v_d, P_d = 0.5e-3, 70e5
    d = PLANT['A'] * 63.66e5  # load held by the nominal model at equilibrium
    d_s = d / (PLANT['M'] * MM_S)
    kappa, rho, g1 = NOMINAL_GAINS['kappa'], NOMINAL_GAINS['rho'], NOM.g1(0.0)
    k2 = kappa / NOM.As
    k3 = rho * k2 / g1
    lambda_f = NOMINAL_GAINS['lambda_f']
    # tau_f = 10 ms: the DSC filters close to the analytic derivatives the proof uses (the
    # default 50 ms is chosen for measured, noisy signals)
    ctrl = controller(**NOMINAL_GAINS, lambda_2=0.0, lambda_3=0.0, lambda_5=0.0,
                      lambda_7=0.0, tau_f=0.01)
    ctrl.d_hat = d_s  # estimates at their true values
    ctrl.ref_v.r, ctrl.ref_p.r = v_d / MM_S, P_d / MPA  # prefilters settled: x1d, x5d const.
    q_eq = PLANT['A'] * v_d + PLANT['Ctp'] * 63.66e5
    model = NominalModel(d, np.array([0.49e-3, 63.66e5, q_eq, 0.0, 66e5, 0.0, 0.0]))
    sp = ZoneSetpointData(speed=v_d, pressure=P_d)
    V4, V5, s2 = [], [], []
    for _ in range(5000):
        cmd = ctrl.update(0.0, sp, model.measure())
        assert not ctrl.saturated
        e1, e2, e3, _, _, _ = ctrl.errors
        V4.append(0.5 * e1**2 + (d_s - ctrl.d_hat) ** 2 / (2 * lambda_f) + e2**2 / (2 * k2)
                  + e3**2 / (2 * k3) + ctrl.s1**2 / (2 * NOM.a1 * k3))
        V5.append(ctrl.s2**2 / (2 * NOM.a2))
        s2.append(abs(ctrl.s2))
        model.step(cmd.pfcv_input, cmd.pprv_input)
    V4a = np.array(V4[5:])  # skip the derivative filters' first samples
    assert V4a[-1] < 1e-6 * V4a[0]
    assert np.max(np.diff(V4a)) <= 1e-4 * V4a[0]  # dirty-derivative approximation only
    # V5 decreases at every step while s2 is outside the boundary layer, which it enters
    outside = np.array(s2) > ctrl.params.phi2
    n_out = int(np.argmin(outside))
    assert 0 < n_out < 20
    assert np.all(np.diff(np.array(V5[: n_out + 1])) < 0)


def test_adaptation_laws_have_the_papers_signs() -> None:
    """eq. 18: d_hat' = -lambda_f e1; eq. 42: tau' ~ s1 (.); eq. 57: tau' ~ s2 (.)."""
    p = AsmcParams(**{f"lambda_{i}": 1.0 for i in range(1, 9)})
    assert load_estimate_rate(0.1, p.lambda_f) < 0  # too fast: less load, less pressure
    assert load_estimate_rate(-0.1, p.lambda_f) > 0
    for sd in (2.0, -2.0):
        r = speed_tau_rates(sd, e3_dot=0.3, alpha3_dot=-1.0, x3=3.5, x4=-4.0, p=p)
        assert np.sign(r) == pytest.approx(np.sign(sd) * np.sign([0.3 * p.c_s + 1.0, 1, 3.5,
                                                                    -4.0]))
        r = pressure_tau_rates(sd, e5_dot=0.2, x5d_ddot=-1.0, x5=6.4, x6=-0.5, p=p)
        assert np.sign(r) == pytest.approx(np.sign(sd) * np.sign([6.4, -0.5, 1,
                                                                    0.2 * p.c_s2 + 1.0]))


def test_update_applies_the_adaptation_laws() -> None:
    ctrl = controller()
    sp = ZoneSetpointData(speed=0.5e-3, pressure=64e5)
    ctrl.ref_v.r = 0.5  # mm/s: prefilter at the set point
    y = measurement(v=0.5005e-3, P=63.66e5, q1=3.4889 * LPM)
    ctrl.update(0.0, sp, y)
    d0 = ctrl.d_hat
    assert d0 is not None
    ctrl.update(DT, sp, y)
    assert not ctrl.saturated
    assert ctrl.d_hat == pytest.approx(d0 + DT * load_estimate_rate(ctrl.errors[0],
                                                                     ctrl.params.lambda_f))
    assert ctrl.d_hat < d0


def test_no_adaptation_inside_the_boundary_layer() -> None:
    ctrl = controller()
    sp = ZoneSetpointData(speed=0.5e-3, pressure=64e5)
    for k in range(3):
        ctrl.update(k * DT, sp, measurement())
    before = list(ctrl.tau_hat)
    ctrl.update(3 * DT, sp, measurement())
    assert abs(ctrl.s1) < ctrl.params.phi1
    assert ctrl.tau_hat[1:4] == before[1:4]


def test_sliding_variable_reaches_the_boundary_layer_in_finite_time() -> None:
    """From an off-surface start, |s1| <= phi1 is reached within a bound and kept."""
    d = PLANT['A'] * 63.66e5
    ctrl = controller(**NOMINAL_GAINS)
    ctrl.d_hat = d / (PLANT['M'] * MM_S)
    model = NominalModel(d, np.array([0.5e-3, 63.66e5, 6.0 * LPM, 0.0, 64e5, 0.0, 0.0]))
    sp = ZoneSetpointData(speed=0.5e-3, pressure=64e5)
    s = []
    for _ in range(1000):
        cmd = ctrl.update(0.0, sp, model.measure())
        s.append(abs(ctrl.s1))
        model.step(cmd.pfcv_input, cmd.pprv_input)
    s_a = np.array(s)
    inside = s_a <= ctrl.params.phi1
    assert not inside[0]
    first = int(np.argmax(inside))
    # reaching rate a1 t1 ~ 395 1/s: well inside 0.2 s even with the valve's transient
    assert first * DT < 0.2
    assert np.all(inside[first + 50:])


def test_finite_with_a_saturated_valve() -> None:
    """A valve that never responds (stuck shut): commands stay in [0, 1], estimates bounded."""
    ctrl = controller()
    sp = ZoneSetpointData(speed=1.0e-3, pressure=96e5)
    stuck = measurement(v=0.0, P=0.0, q1=0.0, P1=0.0)
    for k in range(20_000):
        cmd = ctrl.update(k * DT, sp, stuck)
        assert 0.0 <= cmd.pfcv_input <= 1.0
        assert 0.0 <= cmd.pprv_input <= 1.0
    assert ctrl.saturated
    st = ctrl.status()
    assert all(math.isfinite(x) for x in (*st.estimates, *st.sliding_surface))
    assert st.estimates[0] == 0.0  # d_hat projected: no pressure target above P1 = 0
    assert ctrl.tau_hat[0] > 0  # tau_hat_1 > 0 always


def test_q1_condition_checked_at_build() -> None:
    with pytest.raises(InputError, match=r'Q1 is not positive definite.*t1 \* \(h3 \+ c_s\)'):
        AsmcParams(t1=1e-3, h3=40.0, c_s=40.0)
    with pytest.raises(InputError, match=r'controller\.t1 = 0 is out of range'):
        AsmcParams(h1=1e-6, t1=0.0)  # t1 = 0 is out of range before Q1 is even looked at
