"""The attitude laws' and the allocation's compiled kernels are the classes' arithmetic: a
compiled loop calling the kernels on a recorded input sequence gives the classes' outputs bit
for bit (so a wrapper doing arithmetic of its own would fail here), and both match the
former pure-Python laws term by term. The loops are not cached (numba's cache would not
see a change of the kernels they inline, which live in other files)."""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from numba import njit

from tbm_thrust_control.allocation import AllocationParams, ZoneLoad, allocate
from tbm_thrust_control.attitude_loop import (
    AllocationEstimator,
    LoadEstimateParams,
    LoadEstimator,
    attitude_step,
    load_kernels,
)
from tbm_thrust_control.base import ZoneSensorsData
from tbm_thrust_control.estimators.attitude_observer import (
    HANDOVER_TAU,
    MeasuredAttitudeController,
)
from tbm_thrust_control.estimators.zone_estimation import AlphaBetaObserver
from tbm_thrust_control.kernels import allocation_kernel as alk
from tbm_thrust_control.kernels import attitude_kernel as ak
from tbm_thrust_control.laws.attitude_smc import (
    AttitudePid,
    AttitudePidParams,
    AttitudeSmc,
    AttitudeSmcParams,
    nominal_planes,
)

PLANT = {'m0': 235e3, 'length': 8.5, 'radius': 3.15, 'zeta0': 0.5, 'k0': 120e3,
         'dzeta_amp': 0.15, 'dk_amp': 3e3, 'w_amp': 20e3, 'e_g': 0.02, 'pivot': 0.0}
DT = 1e-3
N = 3000

LAWS = {
    'smc': lambda: AttitudeSmc(AttitudeSmcParams(), DT, nominal_planes(PLANT)),
    'smc-zones': lambda: AttitudeSmc(dataclasses.replace(
        AttitudeSmcParams(), bandwidth=16.0, c_i=1.0, model_from_setpoint=1), DT,
        nominal_planes(PLANT)),
    'pid': lambda: AttitudePid(AttitudePidParams(), DT, nominal_planes(PLANT)),
    'pid-bandwidth': lambda: AttitudePid(dataclasses.replace(AttitudePidParams(),
                                                             bandwidth=16.0), DT,
                                         nominal_planes(PLANT)),
}


def _bits(a: Any) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.int64)


def _record(law: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inputs (pitch_d, yaw_d, pitch, yaw, rates), outputs and status of the class in a
    closed loop on a crude rigid-body plant with noisy measurements."""
    rng = np.random.default_rng(3)
    pitch_n, yaw_n = law.nominal
    x = np.array([10.5e-3, -2e-3])
    v = np.zeros(2)
    inputs, outputs, status = [], [], []
    for n in range(N):
        t = n * DT
        sp = (10.18e-3 - 4e-7 * t + (1e-4 if n > N // 2 else 0.0), -1.9e-3 + 1e-7 * t)
        meas = x + rng.normal(0.0, 2e-6, 2)
        rate = v + rng.normal(0.0, 1e-5, 2)
        row = (sp[0], sp[1], float(meas[0]), float(meas[1]), float(rate[0]), float(rate[1]))
        m = law.update(t, *row)
        st = law.status()
        inputs.append(row)
        outputs.append(m)
        status.append((*st.sliding_surface, *st.estimates))
        for i, pn in enumerate((pitch_n, yaw_n)):
            acc = (m[i] + pn.f0 - pn.c * v[i] - pn.k * x[i]) / pn.J
            v[i] += DT * acc
            x[i] += DT * v[i]
    return np.array(inputs), np.array(outputs), np.array(status)


@njit
def _law_loop(cfg: np.ndarray, st: np.ndarray, inputs: np.ndarray, smc: bool) -> np.ndarray:
    out = np.empty((inputs.shape[0], 2))
    for n in range(inputs.shape[0]):
        r = inputs[n]
        if smc:
            m = ak.smc_step(cfg, st, r[0], r[1], r[2], r[3], r[4], r[5])
        else:
            m = ak.pid_step(cfg, st, r[0], r[1], r[2], r[3], r[4], r[5])
        out[n, 0], out[n, 1] = m
    return out


@njit
def _dispatch_loop(cfg: np.ndarray, st: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    out = np.empty((inputs.shape[0], 2))
    for n in range(inputs.shape[0]):
        r = inputs[n]
        out[n, 0], out[n, 1] = ak.law_step(cfg, st, r[0], r[1], r[2], r[3], r[4], r[5])
    return out


@pytest.mark.parametrize('name', sorted(LAWS))
def test_compiled_loop_gives_the_classes_bits(name: str) -> None:
    law = LAWS[name]()
    fresh = LAWS[name]()
    inputs, outputs, _ = _record(law)
    smc = isinstance(fresh, AttitudeSmc)
    cfg, st = fresh.cfg.copy(), fresh.st.copy()
    got = _law_loop(cfg, st, inputs, smc)
    np.testing.assert_array_equal(_bits(got), _bits(outputs))
    np.testing.assert_array_equal(_bits(st), _bits(law.st))  # the same state after
    got = _dispatch_loop(fresh.cfg.copy(), fresh.st.copy(), inputs)
    np.testing.assert_array_equal(_bits(got), _bits(outputs))
    assert _law_loop.nopython_signatures


class _OldDerivative:
    """asmc.DirtyDerivative, as the laws used it before the kernels."""

    def __init__(self, tau: float, dt: float) -> None:
        self.k, self.tau, self.z = 1.0 - math.exp(-dt / tau), tau, None

    def update(self, x: float) -> float:
        if self.z is None:
            self.z = x
        d = (x - self.z) / self.tau
        self.z += self.k * (x - self.z)
        return d


def _old_law(law: Any) -> Any:
    """The former pure-Python update of ``law``'s class (term by term), same parameters."""
    p, nominal, dt = law.params, law.nominal, law.dt
    d = [(_OldDerivative(p.tau_ref, dt), _OldDerivative(p.tau_ref, dt)) for _ in range(2)]
    integral = [0.0, 0.0]

    def smc_plane(i: int, x_d: float, x: float, x_rate: float) -> float:
        n, delta = nominal[i], law.delta[i]
        xd_rate = d[i][0].update(x_d)
        xd_acc = d[i][1].update(xd_rate)
        e = x_d - x
        e_rate = xd_rate - x_rate
        integral[i] += dt * e
        s = e_rate + p.c * e + p.c_i * integral[i]
        K = n.dc_max * abs(x_rate) + n.dk_max * abs(x) + n.w_max
        sat = max(-1.0, min(1.0, s / delta))
        x_m, v_m = (x_d, xd_rate) if p.model_from_setpoint else (x, x_rate)
        return (n.J * (xd_acc + p.c * e_rate + p.c_i * e + p.eps * s) + n.c * v_m + n.k * x_m
                - n.f0 + (n.J * p.eta + K) * sat)

    def pid_plane(i: int, x_d: float, x: float, x_rate: float) -> float:
        kp, ki, kd = law.gains[i]
        xd_rate = d[i][0].update(x_d)
        d[i][1].update(xd_rate)
        e = x_d - x
        integral[i] += dt * e
        return kp * e + ki * integral[i] + kd * (xd_rate - x_rate) - nominal[i].f0

    plane = smc_plane if isinstance(law, AttitudeSmc) else pid_plane

    def update(r: np.ndarray) -> tuple[float, float]:
        return (plane(0, float(r[0]), float(r[2]), float(r[4])),
                plane(1, float(r[1]), float(r[3]), float(r[5])))
    return update


@pytest.mark.parametrize('name', sorted(LAWS))
def test_kernels_are_the_former_python_laws(name: str) -> None:
    law = LAWS[name]()
    inputs, outputs, _ = _record(law)
    old = _old_law(LAWS[name]())
    expected = np.array([old(r) for r in inputs])
    np.testing.assert_array_equal(_bits(outputs), _bits(expected))


def test_status_and_integral_are_views_of_the_state() -> None:
    law = LAWS['smc-zones']()
    _record(law)
    st = law.status()
    assert st.sliding_surface == (law.st[ak.ST_S], law.st[ak.ST_S + 1])
    assert st.estimates == (law.st[ak.ST_K], law.st[ak.ST_K + 1])
    assert all(type(v) is float for v in (*st.sliding_surface, *st.estimates))
    law.integral = [1.5, -2.5]  # the hand-over's assignment
    assert list(law.integral) == [1.5, -2.5]
    assert law.st[ak.ST_INTEGRAL + 1] == -2.5
    saved = copy.deepcopy(law.__dict__)  # the hand-over's snapshot and restore
    m0 = law.update(0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)
    law.__dict__.update(copy.deepcopy(saved))
    assert law.update(0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0) == m0
    pid = LAWS['pid']()
    _record(pid)
    assert pid.status().estimates == tuple(pid.integral.tolist())


def test_hand_over_into_a_kernel_law_continues_the_applied_moments() -> None:
    """MeasuredAttitudeController.initialize solves the kernel law's integrators (through
    the ``integral`` property) so that its first output is the applied moment."""
    out = MeasuredAttitudeController(LAWS['smc'](), 0.0, DT)
    for n in range(200):
        applied = out.update(n * DT, 1e-3, -1e-3, 0.9e-3 + 1e-7 * n, -1.1e-3)
    incoming = MeasuredAttitudeController(LAWS['pid'](), 0.0, DT)
    t = 200 * DT
    incoming.initialize(t, 1e-3, -1e-3, 0.9e-3 + 1e-7 * 200, -1.1e-3, applied, previous=out)
    assert incoming.bias == (0.0, 0.0)
    law = incoming.law
    assert law.st[ak.ST_Z1_SET] == 1.0
    assert law.st[ak.ST_Z1_SET + 1] == 1.0
    assert np.all(law.integral != 0.0)  # solved for, written into the kernel's state


def _measured_inputs() -> np.ndarray:
    rng = np.random.default_rng(8)
    n = np.arange(N)
    return np.stack([1e-3 + 1e-7 * n, -1e-3 + 0.0 * n,
                     0.9e-3 + 1.2e-7 * n + rng.normal(0, 3e-6, N),
                     -1.1e-3 + rng.normal(0, 3e-6, N)], axis=1)


@njit
def _measured_loop(mcfg: np.ndarray, mst: np.ndarray, cfg: np.ndarray, st: np.ndarray,
                   inputs: np.ndarray) -> np.ndarray:
    out = np.empty((inputs.shape[0], 2))
    for n in range(inputs.shape[0]):
        r = inputs[n]
        out[n, 0], out[n, 1] = ak.measured_step(mcfg, mst, cfg, st, r[0], r[1], r[2], r[3])
    return out


@pytest.mark.parametrize('name', sorted(LAWS))
@pytest.mark.parametrize('bandwidth', [0.0, 30.0])
def test_measured_step_is_the_measured_controller(name: str, bandwidth: float) -> None:
    """A compiled loop over measured_step gives MeasuredAttitudeController.update's bits
    (hand-over offset included), and both are the former Python composition: the
    AlphaBetaObserver class, the law's update, the decaying offset."""
    inputs = _measured_inputs()
    ctrl = MeasuredAttitudeController(LAWS[name](), bandwidth, DT)
    fresh = MeasuredAttitudeController(LAWS[name](), bandwidth, DT)
    ctrl.bias = fresh.bias = (3e4, -2e4)
    want = np.array([ctrl.update(n * DT, *r) for n, r in enumerate(inputs.tolist())])
    got = _measured_loop(fresh.cfg, fresh.st, fresh.law.cfg, fresh.law.st, inputs)
    np.testing.assert_array_equal(_bits(got), _bits(want))
    np.testing.assert_array_equal(_bits(fresh.st), _bits(ctrl.st))
    law = LAWS[name]()
    observers = [AlphaBetaObserver(bandwidth, DT) for _ in range(2)]
    bias, decay = (3e4, -2e4), math.exp(-DT / HANDOVER_TAU)
    old = []
    for n, (pd, yd, pm, ym) in enumerate(inputs.tolist()):
        rates = [o.update(x) for o, x in zip(observers, (pm, ym), strict=True)]
        m = law.update(n * DT, pd, yd, float(observers[0].x), float(observers[1].x),
                       float(rates[0]), float(rates[1]))
        if bias != (0.0, 0.0):
            m = (m[0] + bias[0], m[1] + bias[1])
            bias = (bias[0] * decay, bias[1] * decay)
        old.append(m)
    np.testing.assert_array_equal(_bits(want), _bits(old))
    assert [o.x for o in ctrl.observers] == [o.x for o in observers]
    assert [o.rate for o in ctrl.observers] == [o.rate for o in observers]


def _old_allocate(m_pitch: float, m_yaw: float, speed: float, loads: list[ZoneLoad],
                  p: AllocationParams) -> tuple[list[float], list[float], list[float],
                                                list[bool]]:
    """The former pure-Python allocation (term by term)."""
    b_mean = sum(ld.b for ld in loads) / len(loads)
    fb = [ld.a * speed + b_mean for ld in loads]
    f = list(fb)
    saturated, moments = [], []
    A = p.area
    for plus, minus, m in ((0, 2, m_pitch), (1, 3, m_yaw)):
        d = (m / p.r_z - (fb[plus] - fb[minus])) / 2
        f_lo = p.p_min * A
        lo = max(f_lo - fb[plus], fb[minus] - p.p_max * A,
                 (fb[minus] - fb[plus] - p.dp_max * A) / 2)
        hi = min(p.p_max * A - fb[plus], fb[minus] - f_lo,
                 (fb[minus] - fb[plus] + p.dp_max * A) / 2)
        if lo > hi:
            d_c = 0.0
            saturated.append(True)
        else:
            d_c = min(max(d, lo), hi)
            saturated.append(d_c != d)
        f[plus], f[minus] = fb[plus] + d_c, fb[minus] - d_c
        moments.append((f[plus] - f[minus]) * p.r_z)
    return f, [fi / p.area + p.margin for fi in f], moments, saturated


def _alloc_cases() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moments, speeds and loads from small to beyond every limit (and an infeasible one)."""
    rng = np.random.default_rng(11)
    n = 400
    mom = rng.normal(0.0, 1.0, (n, 2)) * 10.0 ** rng.uniform(3, 8, (n, 2))
    speed = rng.uniform(0.0, 2e-3, n)
    a = rng.uniform(1e8, 3e8, (n, 4))
    b = rng.uniform(0.0, 1.5e6, (n, 4))
    b[::37] = 1e8  # above p_max A: no feasible split
    return mom, speed, np.stack([a, b], axis=2)


@njit
def _alloc_loop(cfg: np.ndarray, mom: np.ndarray, speed: np.ndarray,
                loads: np.ndarray) -> np.ndarray:
    out = np.empty((mom.shape[0], alk.OUT_N))
    for n in range(mom.shape[0]):
        alk.allocate(cfg, loads[n, :, 0].copy(), loads[n, :, 1].copy(), mom[n, 0], mom[n, 1],
                     speed[n], out[n])
    return out


@pytest.mark.parametrize('margin', [0.0, 3e5])
def test_allocation_kernel_is_the_allocation(margin: float) -> None:
    p = AllocationParams(p_min=2e5, margin=margin)
    mom, speed, loads = _alloc_cases()
    got = _alloc_loop(p.cfg, mom, speed, loads)
    saturated = 0
    for n in range(mom.shape[0]):
        zl = [ZoneLoad(float(a), float(b)) for a, b in loads[n]]
        res = allocate(float(mom[n, 0]), float(mom[n, 1]), float(speed[n]), zl, p)
        f, pr, mo, sat = _old_allocate(float(mom[n, 0]), float(mom[n, 1]), float(speed[n]),
                                       zl, p)
        row = got[n]
        for mine, kernel, old in ((res.forces, row[alk.OUT_FORCE:alk.OUT_FORCE + 4], f),
                                  (res.pressures, row[alk.OUT_PRESSURE:alk.OUT_PRESSURE + 4],
                                   pr),
                                  (res.moments, row[alk.OUT_MOMENT:alk.OUT_MOMENT + 2], mo)):
            np.testing.assert_array_equal(_bits(mine), _bits(kernel))
            np.testing.assert_array_equal(_bits(mine), _bits(old))
        assert list(res.saturated) == sat == [bool(v) for v in row[alk.OUT_SATURATED:]]
        assert res.speeds == (float(speed[n]),) * 4
        saturated += any(sat)
    assert 0 < saturated < mom.shape[0]  # both branches ran


@njit
def _estimate_loop(cfg: np.ndarray, st: np.ndarray, pressures: np.ndarray,
                   strokes: np.ndarray) -> np.ndarray:
    out = np.empty((pressures.shape[0], 1 + pressures.shape[1]))
    for n in range(pressures.shape[0]):
        out[n, 0] = alk.estimate(cfg, st, pressures[n], strokes[n])
        out[n, 1:] = st[alk.ES_B:]
    return out


@pytest.mark.parametrize('bandwidth', [0.0, 20.0])
def test_estimator_kernel_is_the_allocation_estimator(bandwidth: float) -> None:
    rng = np.random.default_rng(5)
    p = dataclasses.replace(LoadEstimateParams(), advance_observer_bandwidth=bandwidth)
    area = AllocationParams().area
    steps = 2000
    strokes = 0.1 + 0.5e-3 * DT * np.arange(steps)[:, None] + rng.normal(0, 1e-5, (steps, 4))
    strokes[:300] = 0.1  # standing first: v = 0 freezes the load estimates
    pressures = 60e5 + rng.normal(0, 1e5, (steps, 4))
    est = AllocationEstimator(p, area, DT, 4)
    single = [LoadEstimator(p, area, DT) for _ in range(4)]
    rows = []
    for n in range(steps):
        zones = [ZoneSensorsData(pressure=float(pr), stroke=float(s))
                 for pr, s in zip(pressures[n], strokes[n], strict=True)]
        loads = est.update(zones)
        alone = [e.update(z.pressure, est.speed).b for e, z in zip(single, zones, strict=True)]
        assert [ld.b for ld in loads] == alone == [e.b_hat for e in est.loads]
        rows.append([est.speed, *(ld.b for ld in loads)])
    fresh = AllocationEstimator(p, area, DT, 4)
    got = _estimate_loop(fresh.cfg, fresh.st, pressures, strokes)
    np.testing.assert_array_equal(_bits(got), _bits(rows))
    assert got[-1, 1] != p.b_initial
    assert got[299, 1] == p.b_initial


def test_estimate_allocate_is_update_then_allocate() -> None:
    p, area = LoadEstimateParams(), AllocationParams().area
    alloc_p = AllocationParams()
    one, two = (AllocationEstimator(p, area, DT, 4) for _ in range(2))
    for n in range(500):
        zones = [ZoneSensorsData(pressure=50e5 + 1e4 * i + 1e3 * n, stroke=0.1 + 1e-6 * n)
                 for i in range(4)]
        m = (2e5 * math.sin(n * 0.01), -1e5)
        combined = one.allocate(m[0], m[1], 0.5e-3, zones, alloc_p)
        separate = allocate(m[0], m[1], 0.5e-3, two.update(zones), alloc_p)
        assert combined == separate
    np.testing.assert_array_equal(_bits(one.st), _bits(two.st))


def test_kernels_compile_in_nopython_mode() -> None:
    """Every kernel compiles on its own (called from Python, as the wrappers call them) in
    nopython mode (numba's njit: no object-mode fallback), with float64 arrays and floats."""
    ctrl = MeasuredAttitudeController(LAWS['smc'](), 0.0, DT)
    ctrl.update(0.0, 1e-3, 0.0, 0.0, 0.0)
    law = LAWS['pid']()
    law.update(0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)
    ak.law_step(law.cfg, law.st, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)
    ak.smc_step(ctrl.law.cfg, ctrl.law.st, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)
    est = AllocationEstimator(LoadEstimateParams(), AllocationParams().area, DT, 4)
    zones = [ZoneSensorsData(pressure=50e5, stroke=0.1)] * 4
    est.update(zones)
    est.allocate(1e5, 0.0, 1e-3, zones, AllocationParams())
    allocate(1e5, 0.0, 1e-3, [ZoneLoad(2e8, 1e5)] * 4, AllocationParams())
    LoadEstimator(LoadEstimateParams(), 0.03, DT).update(50e5, 1e-3)
    for kernel in (ak.measured_step, ak.law_step, ak.smc_step, ak.pid_step, alk.estimate,
                   alk.estimate_allocate, alk.allocate, alk.load_update):
        sigs = kernel.nopython_signatures
        assert sigs, kernel
        assert all(str(t) in {'float64', 'array(float64, 1d, C)', 'int64'}
                   for sig in sigs for t in sig.args), (kernel, sigs)


def test_load_kernels_compiles_what_the_classes_call() -> None:
    """After load_kernels (a node's start), a whole step of the attitude side and a
    hand-over compile nothing more: the signatures are the ones the classes use."""
    load_kernels()
    kernels = (ak.measured_step, ak.smc_step, ak.pid_step, ak.observe, alk.estimate_allocate,
               alk.estimate, alk.allocate, alk.load_update)
    before = [len(k.signatures) for k in kernels]
    out = MeasuredAttitudeController(LAWS['smc'](), 0.0, DT)
    est = AllocationEstimator(LoadEstimateParams(), AllocationParams().area, DT, 4)
    zones = [ZoneSensorsData(pressure=50e5, stroke=0.1)] * 4
    for n in range(3):
        res = attitude_step(out, est, AllocationParams(), 1e-3, n * DT, 1e-3, 0.0, 0.0, 0.0,
                            zones)
    incoming = MeasuredAttitudeController(LAWS['pid'](), 0.0, DT)
    incoming.initialize(3 * DT, 1e-3, 0.0, 0.0, 0.0, res.moments, previous=None)
    incoming.update(4 * DT, 1e-3, 0.0, 0.0, 0.0)
    allocate(1e5, 0.0, 1e-3, [ZoneLoad(2e8, 1e5)] * 4, AllocationParams())
    LoadEstimator(LoadEstimateParams(), 0.03, DT).update(50e5, 1e-3)
    est.update(zones)
    assert [len(k.signatures) for k in kernels] == before


def test_a_copied_controller_steps_on_its_own_state() -> None:
    """deepcopy and pickle keep working (the state is arrays; the observers are views of
    their own controller's copy)."""
    import pickle

    ctrl = MeasuredAttitudeController(LAWS['smc-zones'](), 30.0, DT)
    for n in range(50):
        ctrl.update(n * DT, 1e-3, 0.0, 0.9e-3, 1e-4)
    twins = (copy.deepcopy(ctrl), pickle.loads(pickle.dumps(ctrl)))
    want = ctrl.update(0.05, 1e-3, 0.0, 0.9e-3, 1e-4)
    for twin in twins:
        assert twin.observers[0].owner is twin
        assert twin.st is not ctrl.st
        assert twin.update(0.05, 1e-3, 0.0, 0.9e-3, 1e-4) == want
        np.testing.assert_array_equal(twin.st, ctrl.st)
        np.testing.assert_array_equal(twin.law.st, ctrl.law.st)
