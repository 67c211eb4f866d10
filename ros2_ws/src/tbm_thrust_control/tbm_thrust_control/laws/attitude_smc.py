"""Attitude-rectification controllers: seed 001's sliding mode controller and a PID baseline.

Seed 001 (Yue et al. 2011) eqs. 7 and 10, reconstructed (its equations are missing from our
copy; docs/CONTROL.md "Attitude"). Per plane, nominal model J0 x'' + c0 x' + k0 x = M + f0 + w:

    e = x_d - x,  s = e' + c e (+ c_i int e)
    K(t) = dc_max |x'| + dk_max |x| + w_max                 (time-varying gain, upper bounds)
    M = J0 (x_d'' + c e' + c_i e + eps s) + c0 x' + k0 x - f0 + (J0 eta + K(t)) sat(s / delta)

so that s s' <= -eps s^2 - eta |s| outside the boundary layer. A constant moment d0 (a
ground change) is met at s0 with J0 eps s0 + (J0 eta + K) sat(s0 / delta) = d0: e -> 0 with
the integral, but s stays off zero, outside the layer once d0 > J0 eps delta + J0 eta + K
(the loop then loses the layer's linear gain: an 85 kN m step in the zones mode left
s = 11 delta and an 8x wider error band); the layer integral (``k_layer`` > 0)

    d += k_layer (s -+ delta/2) dt  while |s| > delta/2,   M += J0 d

takes such a moment over until s is back inside half the layer (nothing inside it).

Seed 001: c = eps = eta = 2 and delta = 0.02 (pitch), 0.01 (yaw), in its units of mm/m
(1 mm/m = 1e-3 rad): here eta = 2e-3 rad/s^2 and delta = 2e-5 / 1e-5 rad/s. x_d' and x_d''
are estimated of the set point by filtered derivatives (time constant tau_ref; a ramp's
slope is exact after a few tau).

The classes are thin wrappers of the compiled step kernels
(:mod:`tbm_thrust_control.kernels.attitude_kernel`): their state lives in the arrays
``cfg`` and ``st`` the kernels step.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from tbm_thrust_control.estimators.attitude_observer import AttitudeObserverParams
from tbm_thrust_control.kernels import attitude_kernel as ak
from tbm_thrust_control.spec import InputError, param, validate

MM_PER_M = 1e-3  # rad per mm/m


@dataclasses.dataclass(frozen=True)
class AttitudeSmcParams(AttitudeObserverParams):
    """Seed 001 §4 gains (SI; the paper's mm/m converted)."""

    c: float = param(2.0, '1/s', 1e-6, 1e4, 'sliding surface slope (seed 001: 2)')
    eps: float = param(2.0, '1/s', 0.0, 1e4, 'proportional reaching rate (seed 001: 2)')
    eta: float = param(2.0 * MM_PER_M, 'rad/s^2', 0.0, 10.0,
                       'switching gain (seed 001: 2 mm/m/s^2)')
    delta_pitch: float = param(0.02 * MM_PER_M, 'rad/s', 1e-9, 1.0,
                               'pitch boundary layer (seed 001: 0.02 mm/m/s)')
    delta_yaw: float = param(0.01 * MM_PER_M, 'rad/s', 1e-9, 1.0,
                             'yaw boundary layer (seed 001: 0.01 mm/m/s)')
    tau_ref: float = param(0.05, 's', 1e-4, 100.0, 'set point derivative filter')
    c_i: float = param(0.0, '1/s^2', 0.0, 1e4,
                       'integral weight of the sliding surface s = e\' + c e + c_i int e (0 = '
                       "seed 001's; the zones-mode scenarios: 1, for the stratified face)")
    bandwidth: float = param(0.0, 'rad/s', 0.0, 1e4,
                             'loop bandwidth the boundary layers are widened to (0 = the '
                             'deltas as given; the zones-mode scenarios: 16, docs/CONTROL.md)')
    model_from_setpoint: float = param(
        0, '1', 0, 1, "1: cancel the soil's c0 x' + k0 x at the set point (x_d', x_d) "
        'instead of the measured attitude (slow, late guidance fixes; the realistic preset)')
    k_layer: float = param(0.0, '1/s', 0.0, 1e3,
                           'rate of the layer integral d += k_layer (|s| - delta/2)+ dt, '
                           'M += J0 d: a constant moment (a ground change) taken over so that '
                           's returns inside the boundary layer (0 = none, seed 001; the '
                           'zones-mode scenarios: 2)')

    def __post_init__(self) -> None:
        validate(self, 'attitude_controller.')
        if 0.0 < self.bandwidth <= self.eps:
            raise InputError(f'attitude_controller.bandwidth = {self.bandwidth:g} rad/s must '
                             f'exceed eps = {self.eps:g} 1/s (or be 0)')


@dataclasses.dataclass(frozen=True)
class AttitudePidParams(AttitudeObserverParams):
    """PD(+I) per plane on the angle error, moment output (N m)."""

    kp: float = param(2e8, 'N m/rad', 0.0, 1e14, 'proportional gain')
    ki: float = param(2e7, 'N m/(rad s)', 0.0, 1e14, 'integral gain')
    kd: float = param(4e8, 'N m s/rad', 0.0, 1e14, 'derivative gain (on the rate error)')
    tau_ref: float = param(0.05, 's', 1e-4, 100.0, 'set point derivative filter')
    bandwidth: float = param(0.0, 'rad/s', 0.0, 1e4,
                             'if > 0: kd = J b, kp = kd b/3, ki = kp b/10 from the nominal '
                             'inertia J (replaces kp, ki, kd; the zones-mode scenarios: 16)')

    def __post_init__(self) -> None:
        validate(self, 'attitude_controller.')


@dataclasses.dataclass(frozen=True)
class PlaneNominal:
    """Nominal rotational model of one plane and the bounds of its variations (SI)."""

    J: float  # kg m^2
    c: float  # N m s/rad
    k: float  # N m/rad
    dc_max: float  # N m s/rad
    dk_max: float  # N m/rad
    w_max: float  # N m
    f0: float = 0.0  # N m, known constant moment (gravity in pitch)


def nominal_planes(plant: Mapping[str, float]) -> tuple[PlaneNominal, PlaneNominal]:
    """(pitch, yaw) nominal models from the attitude plant's parameters (AttitudeParams)."""
    try:
        l2 = plant['length'] ** 2 / 12 + plant['radius'] ** 2 / 4 + plant['pivot'] ** 2
        J = plant['m0'] * l2
        k = plant['k0'] * l2
        c = 2 * plant['zeta0'] * math.sqrt(k * J)
        dc = 2 * plant['dzeta_amp'] * math.sqrt(k * J)
        dk = plant['dk_amp'] * l2
        g = plant['m0'] * 9.80665 * plant['e_g']
        w = plant['w_amp']
    except KeyError as exc:
        raise InputError(f'the attitude controller needs the plant parameter {exc.args[0]!r}'
                         ) from None
    pitch = PlaneNominal(J=J, c=c, k=k, dc_max=dc, dk_max=dk, w_max=w, f0=g)
    return pitch, dataclasses.replace(pitch, f0=0.0)


@dataclasses.dataclass(frozen=True)
class AttitudeStatus:
    """ControllerState of the attitude controller: surfaces (s_pitch, s_yaw) and gains K(t)."""

    sliding_surface: tuple[float, ...]
    estimates: tuple[float, ...]
    saturated: bool = False


class _KernelLaw:
    """The state both laws keep in their kernel's arrays (kernels.attitude_kernel): ``cfg``
    (the parameters, packed at construction) and ``st`` (integrators, set-point filters)."""

    name = ''
    cfg: np.ndarray
    st: np.ndarray

    def _pack(self, law: float, tau: float, dt: float,
              nominal: tuple[PlaneNominal, PlaneNominal]) -> None:
        self.cfg = np.zeros(ak.CFG_N)
        self.st = np.zeros(ak.ST_N)
        self.cfg[ak.CFG_LAW] = law
        self.cfg[ak.CFG_DT] = dt
        self.cfg[ak.CFG_TAU] = tau
        self.cfg[ak.CFG_KF] = 1.0 - math.exp(-dt / tau)  # asmc.DirtyDerivative's k
        for i, n in enumerate(nominal):
            self.cfg[ak.CFG_F0 + i] = n.f0

    @property
    def integral(self) -> np.ndarray:
        """int e per plane (rad s): a view of the state (writable; a hand-over sets it)."""
        return self.st[ak.ST_INTEGRAL:ak.ST_INTEGRAL + 2]

    @integral.setter
    def integral(self, value: Sequence[float]) -> None:
        self.st[ak.ST_INTEGRAL:ak.ST_INTEGRAL + 2] = value


class AttitudeSmc(_KernelLaw):
    """Seed 001's sliding mode rectification controller for pitch and yaw (moments, N m);
    the step is :func:`tbm_thrust_control.kernels.attitude_kernel.smc_step`."""

    name = 'smc'

    def __init__(self, params: AttitudeSmcParams, dt: float,
                 nominal: tuple[PlaneNominal, PlaneNominal]) -> None:
        self.params, self.dt, self.nominal = params, dt, nominal
        self.delta = tuple(self._layer(d, n) for d, n in zip(
            (params.delta_pitch, params.delta_yaw), nominal, strict=True))
        self._pack(ak.LAW_SMC, params.tau_ref, dt, nominal)
        cfg = self.cfg
        cfg[ak.CFG_C], cfg[ak.CFG_EPS], cfg[ak.CFG_ETA] = params.c, params.eps, params.eta
        cfg[ak.CFG_CI] = params.c_i
        cfg[ak.CFG_KLAYER] = params.k_layer
        cfg[ak.CFG_FROM_SP] = 1.0 if params.model_from_setpoint else 0.0
        for i, n in enumerate(nominal):
            cfg[ak.CFG_J + i], cfg[ak.CFG_C0 + i], cfg[ak.CFG_K0 + i] = n.J, n.c, n.k
            cfg[ak.CFG_DC + i], cfg[ak.CFG_DK + i] = n.dc_max, n.dk_max
            cfg[ak.CFG_W + i], cfg[ak.CFG_DELTA + i] = n.w_max, self.delta[i]

    def _layer(self, delta: float, n: PlaneNominal) -> float:
        """The boundary layer: as given, or widened so that the linear gain inside it,
        J eps + (J eta + K)/delta on s, gives the loop ``bandwidth`` (K at w_max)."""
        b = self.params.bandwidth
        if b <= 0.0:
            return delta
        return max(delta, (n.J * self.params.eta + n.w_max) / (n.J * (b - self.params.eps)))

    @property
    def s(self) -> np.ndarray:
        """Sliding surfaces of the last update (rad/s; a view of the state)."""
        return self.st[ak.ST_S:ak.ST_S + 2]

    @property
    def K(self) -> np.ndarray:
        """Time-varying gains K(t) of the last update (N m; a view of the state)."""
        return self.st[ak.ST_K:ak.ST_K + 2]

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float, yaw: float,
               pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
        """Moment demands (M_pitch, M_yaw), N m, for [t, t + dt)."""
        out: tuple[float, float] = ak.smc_step(self.cfg, self.st, pitch_d, yaw_d, pitch, yaw,
                                               pitch_rate, yaw_rate)
        return out

    def status(self) -> AttitudeStatus:
        """Sliding surfaces (rad/s) and the time-varying gains K(t) (N m)."""
        v = self.st.tolist()
        return AttitudeStatus(sliding_surface=(v[ak.ST_S], v[ak.ST_S + 1]),
                              estimates=(v[ak.ST_K], v[ak.ST_K + 1]))


class AttitudePid(_KernelLaw):
    """PID baseline per plane: M = kp e + ki int e + kd e' - f0 (gravity feed-forward); the
    step is :func:`tbm_thrust_control.kernels.attitude_kernel.pid_step`."""

    name = 'pid'

    def __init__(self, params: AttitudePidParams, dt: float,
                 nominal: tuple[PlaneNominal, PlaneNominal]) -> None:
        self.params, self.dt, self.nominal = params, dt, nominal
        b = params.bandwidth
        self.gains = tuple((params.kp, params.ki, params.kd) if b <= 0.0 else
                           (n.J * b * b / 3, n.J * b * b * b / 30, n.J * b) for n in nominal)
        self._pack(ak.LAW_PID, params.tau_ref, dt, nominal)
        for i, (kp, ki, kd) in enumerate(self.gains):
            self.cfg[ak.CFG_KP + i], self.cfg[ak.CFG_KI + i], self.cfg[ak.CFG_KD + i] = kp, ki, kd

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float, yaw: float,
               pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
        """Moment demands (M_pitch, M_yaw), N m."""
        out: tuple[float, float] = ak.pid_step(self.cfg, self.st, pitch_d, yaw_d, pitch, yaw,
                                               pitch_rate, yaw_rate)
        return out

    def status(self) -> AttitudeStatus:
        """No sliding surface; the integrator states (rad s) as estimates."""
        v = self.st.tolist()
        return AttitudeStatus(sliding_surface=(),
                              estimates=(v[ak.ST_INTEGRAL], v[ak.ST_INTEGRAL + 1]))
