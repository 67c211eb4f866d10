"""Attitude-rectification controllers: seed 001's sliding mode controller and a PID baseline.

Seed 001 (Yue et al. 2011) eqs. 7 and 10, reconstructed (its equations are missing from our
copy; docs/CONTROL.md "Attitude"). Per plane, nominal model J0 x'' + c0 x' + k0 x = M + f0 + w:

    e = x_d - x,  s = e' + c e (+ c_i int e)
    K(t) = dc_max |x'| + dk_max |x| + w_max                 (time-varying gain, upper bounds)
    M = J0 (x_d'' + c e' + c_i e + eps s) + c0 x' + k0 x - f0 + (J0 eta + K(t)) sat(s / delta)

so that s s' <= -eps s^2 - eta |s| outside the boundary layer. Seed 001: c = eps = eta = 2
and delta = 0.02 (pitch), 0.01 (yaw), in its units of mm/m (1 mm/m = 1e-3 rad): here
eta = 2e-3 rad/s^2 and delta = 2e-5 / 1e-5 rad/s. x_d' and x_d'' are estimated
of the set point by filtered derivatives (time constant tau_ref; a ramp's slope is exact
after a few tau).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from tbm_thrust_control.asmc import DirtyDerivative
from tbm_thrust_control.estimation import AttitudeObserverParams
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


class _SetpointDerivatives:
    """x_d' and x_d'' of a sampled set point by two filtered derivatives (time constant tau)."""

    def __init__(self, tau: float, dt: float) -> None:
        self.first = DirtyDerivative(tau, dt)
        self.second = DirtyDerivative(tau, dt)

    def update(self, x: float) -> tuple[float, float]:
        rate = self.first.update(x)
        return rate, self.second.update(rate)


@dataclasses.dataclass(frozen=True)
class AttitudeStatus:
    """ControllerState of the attitude controller: surfaces (s_pitch, s_yaw) and gains K(t)."""

    sliding_surface: tuple[float, ...]
    estimates: tuple[float, ...]
    saturated: bool = False


class AttitudeSmc:
    """Seed 001's sliding mode rectification controller for pitch and yaw (moments, N m)."""

    name = 'smc'

    def __init__(self, params: AttitudeSmcParams, dt: float,
                 nominal: tuple[PlaneNominal, PlaneNominal]) -> None:
        self.params, self.dt, self.nominal = params, dt, nominal
        self.d = tuple(_SetpointDerivatives(params.tau_ref, dt) for _ in range(2))
        self.s = [0.0, 0.0]
        self.K = [0.0, 0.0]
        self.integral = [0.0, 0.0]
        self.delta = tuple(self._layer(d, n) for d, n in zip(
            (params.delta_pitch, params.delta_yaw), nominal, strict=True))

    def _layer(self, delta: float, n: PlaneNominal) -> float:
        """The boundary layer: as given, or widened so that the linear gain inside it,
        J eps + (J eta + K)/delta on s, gives the loop ``bandwidth`` (K at w_max)."""
        b = self.params.bandwidth
        if b <= 0.0:
            return delta
        return max(delta, (n.J * self.params.eta + n.w_max) / (n.J * (b - self.params.eps)))

    def _plane(self, i: int, x_d: float, x: float, x_rate: float, delta: float) -> float:
        p, n = self.params, self.nominal[i]
        xd_rate, xd_acc = self.d[i].update(x_d)
        e = x_d - x
        e_rate = xd_rate - x_rate
        self.integral[i] += self.dt * e
        s = e_rate + p.c * e + p.c_i * self.integral[i]
        K = n.dc_max * abs(x_rate) + n.dk_max * abs(x) + n.w_max
        sat = max(-1.0, min(1.0, s / delta))
        self.s[i], self.K[i] = s, K
        # the soil's damping and stiffness, cancelled at the measured state (seed 001) or
        # fed forward from the set point: with a fix 1 s late and held 1 s, cancelling at the
        # estimate leaves the loop's own stiffness J (b c + c_i) ~ 40x softer than k0
        x_m, v_m = (x_d, xd_rate) if p.model_from_setpoint else (x, x_rate)
        return (n.J * (xd_acc + p.c * e_rate + p.c_i * e + p.eps * s) + n.c * v_m + n.k * x_m
                - n.f0 + (n.J * p.eta + K) * sat)

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float, yaw: float,
               pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
        """Moment demands (M_pitch, M_yaw), N m, for [t, t + dt)."""
        return (self._plane(0, pitch_d, pitch, pitch_rate, self.delta[0]),
                self._plane(1, yaw_d, yaw, yaw_rate, self.delta[1]))

    def status(self) -> AttitudeStatus:
        """Sliding surfaces (rad/s) and the time-varying gains K(t) (N m)."""
        return AttitudeStatus(sliding_surface=tuple(self.s), estimates=tuple(self.K))


class AttitudePid:
    """PID baseline per plane: M = kp e + ki int e + kd e' - f0 (gravity feed-forward)."""

    name = 'pid'

    def __init__(self, params: AttitudePidParams, dt: float,
                 nominal: tuple[PlaneNominal, PlaneNominal]) -> None:
        self.params, self.dt, self.nominal = params, dt, nominal
        self.d = tuple(_SetpointDerivatives(params.tau_ref, dt) for _ in range(2))
        self.integral = [0.0, 0.0]
        b = params.bandwidth
        self.gains = tuple((params.kp, params.ki, params.kd) if b <= 0.0 else
                           (n.J * b * b / 3, n.J * b * b * b / 30, n.J * b) for n in nominal)

    def _plane(self, i: int, x_d: float, x: float, x_rate: float) -> float:
        kp, ki, kd = self.gains[i]
        xd_rate, _ = self.d[i].update(x_d)
        e = x_d - x
        self.integral[i] += self.dt * e
        return kp * e + ki * self.integral[i] + kd * (xd_rate - x_rate) - self.nominal[i].f0

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float, yaw: float,
               pitch_rate: float, yaw_rate: float) -> tuple[float, float]:
        """Moment demands (M_pitch, M_yaw), N m."""
        return (self._plane(0, pitch_d, pitch, pitch_rate),
                self._plane(1, yaw_d, yaw, yaw_rate))

    def status(self) -> AttitudeStatus:
        """No sliding surface; the integrator states (rad s) as estimates."""
        return AttitudeStatus(sliding_surface=(), estimates=tuple(self.integral))
