"""What a controller knows of the plant: its sensors, its own commands and its nominal model.

A real TBM measures per zone the chamber pressure and the cylinder stroke, and for the shield
the guidance system's pitch and yaw (docs/INTERFACE.md, "Truth and measurement"). Everything
else a law needs is estimated here:

- speed (and the attitude rates) by an alpha-beta tracking observer on the measured position:
  predict s- = s_hat + h v_hat, residual r = s - s-, then s_hat = s- + alpha r,
  v_hat = v_hat + (beta / h) r. Its two poles sit together at p = exp(-omega h), which gives
  alpha = 1 - p^2 and beta = (1 - p)^2; omega = 0 means p = 0 (deadbeat: alpha = beta = 1,
  v_hat is the backward difference (s_n - s_{n-1}) / h, exact for noise-free samples);
- the valve states (PFCV flow q1 and its rate, PPRV setting P1 and its rate) by the
  controller's nominal second-order valve models (seed 000 eqs. 1, 7) driven by its own
  commands, and the relief flow by q2 = K_r (P - P1_hat)+.

The nominal model is the controller's own parameter set (``--set nominal.<name>``), which
need not match the plant.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneEstimate,
    ZoneLaw,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_control.machine_mode import ValveModel, ZoneNominal
from tbm_thrust_control.spec import param


@dataclasses.dataclass(frozen=True)
class EstimatorParams:
    """The zone estimator's settings every zone controller carries (``--set controller.…``)."""

    speed_observer_bandwidth: float = param(
        5.0, 'rad/s', 0.0, 1e5,
        'speed observer: bandwidth of its stroke correction (0: deadbeat)')
    speed_observer_load_line: float = param(
        1, '1', 0, 1,
        '1: the speed observer predicts with the load line v = (P A - F_hat)/a and corrects '
        'F_hat from the stroke; 0: kinematic (constant speed)')
    load_a: float = param(2.0e8, 'N/(m/s)', 1e3, 1e12,
                          "the load line's stratigraphic coefficient a (nominal ground)")
    pressure_filter_bandwidth: float = param(
        0.0, 'rad/s', 0.0, 1e5, 'first-order low-pass of the measured pressure (0: none)')


def alpha_beta_gains(omega: float, dt: float) -> tuple[float, float]:
    """(alpha, beta) of an alpha-beta observer with a double pole at exp(-omega dt)."""
    p = 0.0 if omega <= 0.0 else math.exp(-omega * dt)
    return 1.0 - p * p, (1.0 - p) ** 2


class AlphaBetaObserver:
    """Position and rate from sampled positions (module docstring). Works on floats or on
    numpy arrays (a batch, leading axis) alike."""

    def __init__(self, omega: float, dt: float) -> None:
        self.alpha, self.beta = alpha_beta_gains(omega, dt)
        self.dt = dt
        self.x: Any = None
        self.rate: Any = 0.0

    def update(self, x: Any) -> Any:
        """The rate estimate after the sample x (the first sample starts at rest)."""
        if self.x is None:
            self.x = x
            self.rate = 0.0 * x
            return self.rate
        r = x - (self.x + self.dt * self.rate)
        self.x = self.x + self.dt * self.rate + self.alpha * r
        self.rate = self.rate + (self.beta / self.dt) * r
        return self.rate

    def predict(self) -> Any:
        """Advance one period without a sample (a rejected reading)."""
        if self.x is not None:
            self.x = self.x + self.dt * self.rate
        return self.rate


class LoadLineObserver:
    """Speed from the pressure through the load line, corrected by the stroke.

    The zone's force balance (quasi-static, seed 000 eq. 4) ties speed to pressure:
    v = (P A - F)/a with F the load besides a v. The observer predicts the stroke with
    v_m = (P A - F_hat)+/a and corrects (s_hat, F_hat) with the stroke residual r = s - s-:
    s_hat = s- + alpha r, F_hat = F_hat - a (beta/h) r — the alpha-beta observer with F_hat/a
    in the place of the rate, so a load step is learnt at the same double pole exp(-omega h).
    Pressure changes reach the estimate at once (no observer lag); the stroke's noise is
    filtered at omega.
    """

    def __init__(self, omega: float, dt: float, area: float, a: float) -> None:
        self.alpha, self.beta = alpha_beta_gains(omega, dt)
        self.dt, self.area, self.a = dt, area, a
        self.x: Any = None
        self.F_hat: Any = 0.0
        self._p_prev: Any = 0.0

    def _v(self, pressure: Any) -> Any:
        v = (pressure * self.area - self.F_hat) / self.a
        return np.maximum(v, 0.0) if isinstance(v, np.ndarray) else max(v, 0.0)

    def update(self, stroke: Any, pressure: Any) -> Any:
        """The speed estimate after the readings (the first starts on the load line at rest:
        F_hat = P A). While the prediction is clipped at v = 0 (the load above the thrust:
        standing) F_hat may only fall — when the stroke shows motion — so the stroke's noise
        cannot walk it up while the machine stands."""
        if self.x is None:
            self.x = stroke
            self.F_hat = pressure * self.area
            self._p_prev = pressure
            return self._v(pressure)
        standing = (self._p_prev * self.area - self.F_hat) <= 0.0
        r = stroke - (self.x + self.dt * self._v(self._p_prev))
        self.x = stroke - r + self.alpha * r
        dF = -self.a * (self.beta / self.dt) * r
        if isinstance(dF, np.ndarray):
            dF = np.where(standing & (dF > 0.0), 0.0, dF)
        elif standing and dF > 0.0:
            dF = 0.0
        self.F_hat = self.F_hat + dF
        self._p_prev = pressure
        return self._v(pressure)

    def predict(self) -> Any:
        """Advance one period without a reading."""
        if self.x is not None:
            self.x = self.x + self.dt * self._v(self._p_prev)
        return self._v(self._p_prev)


def _finite_or(u: Any, held: Any) -> Any:
    """u where finite, else the held value (floats or arrays)."""
    if isinstance(u, np.ndarray):
        return np.where(np.isfinite(u), u, held)
    return u if math.isfinite(u) else held


class ZoneEstimator:
    """The ZoneEstimate of one zone from its ZoneSensorsData and the controller's commands
    (floats; or arrays of ``batch`` members, Monte Carlo)."""

    def __init__(self, nominal: ZoneNominal, dt: float, speed_bandwidth: float,
                 batch: int | None = None, load_line_a: float | None = None,
                 pressure_bandwidth: float = 0.0) -> None:
        self.n = nominal
        self.k_p = 1.0 if pressure_bandwidth <= 0.0 else 1.0 - math.exp(-pressure_bandwidth * dt)
        self.p_f: Any = None
        self.speed: AlphaBetaObserver | None = None
        self.load_line: LoadLineObserver | None = None
        if load_line_a is None:
            self.speed = AlphaBetaObserver(speed_bandwidth, dt)
        else:
            self.load_line = LoadLineObserver(speed_bandwidth, dt, nominal.A, load_line_a)
        self.pfcv = ValveModel(nominal.K_sv, nominal.omega_n, nominal.zeta_n, dt, batch)
        self.pprv = ValveModel(nominal.K_sp, nominal.omega_m, nominal.zeta_m, dt, batch)
        self._pos: Any = (lambda x: x if x > 0.0 else 0.0) if batch is None else (
            lambda x: np.maximum(x, 0.0))
        self._clip: Any = (lambda u: min(max(u, 0.0), 1.0)) if batch is None else (
            lambda u: np.clip(u, 0.0, 1.0))
        self._last_u: tuple[Any, Any] = (0.0, 0.0)

    def estimate(self, y: ZoneSensorsData) -> ZoneEstimate:
        """The estimate at the time of the readings y (before this period's command)."""
        pos = self._pos
        P1 = pos(self.pprv.value)
        self.p_f = y.pressure if self.p_f is None else self.p_f + self.k_p * (y.pressure
                                                                            - self.p_f)
        P = self.p_f
        if self.load_line is not None:
            v = self.load_line.update(y.stroke, P)
        else:
            assert self.speed is not None  # exactly one of the two observers exists
            v = self.speed.update(y.stroke)
        return ZoneEstimate(pressure=P, speed=v,
                            stroke=y.stroke, pfcv_flow=pos(self.pfcv.value),
                            pprv_flow=self.n.K_r * pos(P - P1),
                            pprv_pressure=P1, pfcv_flow_rate=self.pfcv.rate,
                            pprv_pressure_rate=self.pprv.rate)

    def commit(self, cmd: ZoneCommandData) -> None:
        """Advance the valve models with the command sent for this period (clipped to the
        valve range, as the plant applies it; a non-finite one is held at the last finite
        command, as the plant holds it)."""
        last = self._last_u
        u1 = _finite_or(self._clip(cmd.pfcv_input), last[0])
        u2 = _finite_or(self._clip(cmd.pprv_input), last[1])
        self._last_u = (u1, u2)
        self.pfcv.update(u1)
        self.pprv.update(u2)

    def hold(self, cmd: ZoneCommandData) -> None:
        """A period without a valid reading: predict, and advance the valves with ``cmd``."""
        for observer in (self.speed, self.load_line):
            if observer is not None:
                observer.predict()
        self.commit(cmd)


def zone_estimator(params: EstimatorParams, nominal: ZoneNominal, dt: float,
                   batch: int | None = None) -> ZoneEstimator:
    """The estimator a zone controller with ``params`` uses (floats, or a batch)."""
    return ZoneEstimator(nominal, dt, params.speed_observer_bandwidth, batch,
                         load_line_a=params.load_a if params.speed_observer_load_line else None,
                         pressure_bandwidth=params.pressure_filter_bandwidth)


class EstimatingController:
    """A zone controller as the runner and the nodes see it: sensor readings in, the law's
    command out, with the estimator between (:class:`tbm_thrust_control.base.ZoneController`)."""

    def __init__(self, law: ZoneLaw, estimator: ZoneEstimator) -> None:
        self.law, self.estimator = law, estimator
        self.name = law.name

    @property
    def params(self) -> object:
        """The law's parameters."""
        return getattr(self.law, 'params', None)

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneSensorsData) -> ZoneCommandData:
        """Estimate, then the law's command for [t, t + dt)."""
        est = self.estimator.estimate(y)
        cmd = self.law.update(t, setpoint, est)
        self.estimator.commit(cmd)
        return cmd

    def hold(self, cmd: ZoneCommandData) -> None:
        """The period's readings were rejected and ``cmd`` is held (GuardedController)."""
        self.estimator.hold(cmd)

    def status(self) -> ControllerStatus:
        """The law's status."""
        return self.law.status()


@dataclasses.dataclass(frozen=True)
class AttitudeObserverParams:
    """The attitude controllers' rate estimation (``--set attitude_controller.…``)."""

    observer_bandwidth: float = param(
        0.0, 'rad/s', 0.0, 1e5,
        'observer on the measured pitch/yaw for the rates (0: deadbeat, backward difference)')


class MeasuredAttitudeController:
    """An attitude controller fed the guidance system's pitch and yaw only: the observer
    gives angles and rates to the law (AttitudeSmc, AttitudePid)."""

    def __init__(self, law: Any, bandwidth: float, dt: float) -> None:
        self.law = law
        self.name = law.name
        self.params = law.params
        self.observers = (AlphaBetaObserver(bandwidth, dt), AlphaBetaObserver(bandwidth, dt))

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float,
               yaw: float) -> tuple[float, float]:
        """Moment demands (pitch, yaw; N m) for [t, t + dt) from the measured attitude."""
        rates = [o.update(x) for o, x in zip(self.observers, (pitch, yaw), strict=True)]
        pitch_hat, yaw_hat = (float(o.x) for o in self.observers)
        moments: tuple[float, float] = self.law.update(t, pitch_d, yaw_d, pitch_hat, yaw_hat,
                                                       float(rates[0]), float(rates[1]))
        return moments

    def status(self) -> Any:
        """The law's status."""
        return self.law.status()

