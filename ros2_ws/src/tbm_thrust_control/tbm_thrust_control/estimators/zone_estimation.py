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
from tbm_thrust_control.estimators.nominal import ValveModel, ZoneNominal
from tbm_thrust_control.kernels import estimator_kernel as ek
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


def _cfg(dt: float, alpha: float = 0.0, beta: float = 0.0) -> np.ndarray:
    """An estimator configuration (kernels.estimator_kernel layout) with dt, alpha, beta."""
    return ek.CFG.pack(dt=dt, alpha=alpha, beta=beta)


class _Slots:
    """Named slots of a state array (one member: floats; a batch: arrays, copied out)."""

    def __init__(self, st: np.ndarray | None) -> None:
        self._st = st

    def _get(self, slot: int, flag: int | None = None) -> Any:
        st = self._st
        if st is None or (flag is not None and not st[..., flag].all()):
            return None
        return float(st[slot]) if st.ndim == 1 else st[:, slot].copy()

    def _set(self, slot: int, value: Any, flag: int | None = None) -> None:
        if flag is not None and value is None:
            if self._st is not None:
                self._st[..., flag] = 0.0
            return
        self._allocate(value)
        assert self._st is not None
        self._st[..., slot] = value
        if flag is not None:
            self._st[..., flag] = 1.0

    def _allocate(self, like: Any) -> None:
        """A state of its own, shaped by the first value it sees (float or batch array)."""
        if self._st is None:
            n = np.shape(like)
            self._st = np.zeros(ek.ST_SIZE) if n == () else np.zeros((n[0], ek.ST_SIZE))


class AlphaBetaObserver(_Slots):
    """Position and rate from sampled positions (module docstring;
    kernels.estimator_kernel.ab_update). Works on floats or on numpy arrays (a batch, leading
    axis) alike; ``state``: the slots of an estimator's state array it reads and writes."""

    def __init__(self, omega: float, dt: float, state: np.ndarray | None = None) -> None:
        super().__init__(state)
        self.alpha, self.beta = alpha_beta_gains(omega, dt)
        self.dt = dt
        self.cfg = _cfg(dt, self.alpha, self.beta)

    x = property(lambda self: self._get(ek.X, ek.X_SET),
                 lambda self, v: self._set(ek.X, v, ek.X_SET), doc='position estimate')
    rate = property(lambda self: 0.0 if self._st is None else self._get(ek.RATE),
                    lambda self, v: self._set(ek.RATE, v), doc='rate estimate')

    def update(self, x: Any) -> Any:
        """The rate estimate after the sample x (the first sample starts at rest)."""
        self._allocate(x)
        assert self._st is not None
        if self._st.ndim == 1:
            return ek.ab_update(self.cfg, self._st, float(x))
        ek.ab_update_batch(self.cfg, self._st, np.asarray(x, dtype=float))
        return self.rate

    def predict(self) -> Any:
        """Advance one period without a sample (a rejected reading)."""
        if self._st is None:
            return 0.0
        if self._st.ndim == 1:
            return ek.ab_predict(self.cfg, self._st)
        for row in self._st:
            ek.ab_predict(self.cfg, row)
        return self.rate


class LoadLineObserver(_Slots):
    """Speed from the pressure through the load line, corrected by the stroke.

    The zone's force balance (quasi-static, seed 000 eq. 4) ties speed to pressure:
    v = (P A - F)/a with F the load besides a v. The observer predicts the stroke with
    v_m = (P A - F_hat)+/a and corrects (s_hat, F_hat) with the stroke residual r = s - s-:
    s_hat = s- + alpha r, F_hat = F_hat - a (beta/h) r — the alpha-beta observer with F_hat/a
    in the place of the rate, so a load step is learnt at the same double pole exp(-omega h).
    Pressure changes reach the estimate at once (no observer lag); the stroke's noise is
    filtered at omega (kernels.estimator_kernel.ll_update). The first readings start on the
    load line at rest (F_hat = P A); while the prediction is clipped at v = 0 (standing)
    F_hat may only fall, so the stroke's noise cannot walk it up while the machine stands.
    """

    def __init__(self, omega: float, dt: float, area: float, a: float,
                 state: np.ndarray | None = None) -> None:
        super().__init__(state)
        self.alpha, self.beta = alpha_beta_gains(omega, dt)
        self.dt, self.area, self.a = dt, area, a
        self.cfg = _cfg(dt, self.alpha, self.beta)
        self.cfg[ek.AREA], self.cfg[ek.LOAD_A], self.cfg[ek.LOAD_LINE] = area, a, 1.0

    x = property(lambda self: self._get(ek.X, ek.X_SET),
                 lambda self, v: self._set(ek.X, v, ek.X_SET), doc='stroke estimate')
    F_hat = property(lambda self: 0.0 if self._st is None else self._get(ek.F_HAT),
                     lambda self, v: self._set(ek.F_HAT, v), doc='load estimate, N')
    _p_prev = property(lambda self: 0.0 if self._st is None else self._get(ek.P_PREV),
                       lambda self, v: self._set(ek.P_PREV, v), doc='last pressure, Pa')

    def _v(self, pressure: float) -> float:
        """The load line's speed at ``pressure`` (kernels.estimator_kernel.ll_speed), one
        member (a hand-over)."""
        self._allocate(pressure)
        assert self._st is not None
        assert self._st.ndim == 1
        return ek.ll_speed(self.cfg, self._st, float(pressure))

    def update(self, stroke: Any, pressure: Any) -> Any:
        """The speed estimate after the readings."""
        self._allocate(stroke)
        assert self._st is not None
        if self._st.ndim == 1:
            return ek.ll_update(self.cfg, self._st, float(stroke), float(pressure))
        s, p = np.asarray(stroke, dtype=float), np.asarray(pressure, dtype=float)
        return np.array([ek.ll_update(self.cfg, row, s[i], p[i])
                         for i, row in enumerate(self._st)])

    def predict(self) -> Any:
        """Advance one period without a reading."""
        if self._st is None:
            return 0.0
        if self._st.ndim == 1:
            return ek.ll_predict(self.cfg, self._st)
        return np.array([ek.ll_predict(self.cfg, row) for row in self._st])


class ZoneEstimator:
    """The ZoneEstimate of one zone from its ZoneSensorsData and the controller's commands
    (floats; or arrays of ``batch`` members, Monte Carlo). The state is one array
    ``st`` (kernels.estimator_kernel layout; (batch, ST_SIZE) for a batch) stepped by the
    kernels; ``speed``/``load_line``/``pfcv``/``pprv`` are views onto its slots."""

    def __init__(self, nominal: ZoneNominal, dt: float, speed_bandwidth: float,
                 batch: int | None = None, load_line_a: float | None = None,
                 pressure_bandwidth: float = 0.0) -> None:
        self.n = nominal
        self.k_p = 1.0 if pressure_bandwidth <= 0.0 else 1.0 - math.exp(-pressure_bandwidth * dt)
        self.batch = batch
        self.st = np.zeros(ek.ST_SIZE) if batch is None else np.zeros((batch, ek.ST_SIZE))
        self.speed: AlphaBetaObserver | None = None
        self.load_line: LoadLineObserver | None = None
        if load_line_a is None:
            self.speed = AlphaBetaObserver(speed_bandwidth, dt, self.st)
            cfg = self.speed.cfg
        else:
            self.load_line = LoadLineObserver(speed_bandwidth, dt, nominal.A, load_line_a,
                                              self.st)
            cfg = self.load_line.cfg
        self.pfcv = ValveModel(nominal.K_sv, nominal.omega_n, nominal.zeta_n, dt, batch,
                               state=self.st, slot=ek.Q1)
        self.pprv = ValveModel(nominal.K_sp, nominal.omega_m, nominal.zeta_m, dt, batch,
                               state=self.st, slot=ek.P1)
        self.cfg = cfg.copy()
        self.cfg[ek.K_P], self.cfg[ek.K_R] = self.k_p, nominal.K_r
        self.cfg[ek.K_SV], self.cfg[ek.K_SP] = nominal.K_sv, nominal.K_sp
        self.cfg[ek.PFCV_MAP:ek.PFCV_MAP + 6] = self.pfcv.m
        self.cfg[ek.PPRV_MAP:ek.PPRV_MAP + 6] = self.pprv.m
        self._out = np.zeros(ek.EST_SIZE) if batch is None else np.zeros((batch, ek.EST_SIZE))

    @property
    def p_f(self) -> Any:
        """The (filtered) pressure, Pa; None before the first reading."""
        if not self.st[..., ek.PF_SET].all():
            return None
        return float(self.st[ek.PF]) if self.batch is None else self.st[:, ek.PF].copy()

    @p_f.setter
    def p_f(self, value: Any) -> None:
        self.st[..., ek.PF_SET] = 0.0 if value is None else 1.0
        if value is not None:
            self.st[..., ek.PF] = value

    @property
    def _last_u(self) -> tuple[Any, Any]:
        st = self.st
        if self.batch is None:
            return float(st[ek.LAST_U1]), float(st[ek.LAST_U2])
        return st[:, ek.LAST_U1].copy(), st[:, ek.LAST_U2].copy()

    @_last_u.setter
    def _last_u(self, value: tuple[Any, Any]) -> None:
        self.st[..., ek.LAST_U1], self.st[..., ek.LAST_U2] = value

    def _pos(self, x: Any) -> Any:
        return np.where(x > 0.0, x, 0.0) if isinstance(x, np.ndarray) else (
            x if x > 0.0 else 0.0)

    def _clip(self, u: Any) -> Any:
        return np.clip(u, 0.0, 1.0) if isinstance(u, np.ndarray) else min(max(u, 0.0), 1.0)

    def estimate(self, y: ZoneSensorsData) -> ZoneEstimate:
        """The estimate at the time of the readings y (before this period's command)."""
        out = self._out
        if self.batch is None:
            ek.estimate(self.cfg, self.st, float(y.pressure), float(y.stroke), out)
            return ZoneEstimate(*out.tolist())
        ek.estimate_batch(self.cfg, self.st, np.asarray(y.pressure, dtype=float),
                         np.asarray(y.stroke, dtype=float), out)
        cols = out.T.copy()
        return ZoneEstimate(*cols)

    def commit(self, cmd: ZoneCommandData) -> None:
        """Advance the valve models with the command sent for this period (clipped to the
        valve range, as the plant applies it; a non-finite one is held at the last finite
        command, as the plant holds it)."""
        if self.batch is None:
            ek.commit(self.cfg, self.st, float(cmd.pfcv_input), float(cmd.pprv_input))
            return
        n = self.batch
        ek.commit_batch(self.cfg, self.st,
                       np.broadcast_to(np.asarray(cmd.pfcv_input, dtype=float), (n,)),
                       np.broadcast_to(np.asarray(cmd.pprv_input, dtype=float), (n,)))

    def hold(self, cmd: ZoneCommandData) -> None:
        """A period without a valid reading: predict, and advance the valves with ``cmd``."""
        if self.batch is None:
            ek.hold(self.cfg, self.st, float(cmd.pfcv_input), float(cmd.pprv_input))
            return
        n = self.batch
        ek.hold_batch(self.cfg, self.st,
                     np.broadcast_to(np.asarray(cmd.pfcv_input, dtype=float), (n,)),
                     np.broadcast_to(np.asarray(cmd.pprv_input, dtype=float), (n,)))

    def adopt(self, other: ZoneEstimator, last: ZoneEstimate,
              y: ZoneSensorsData) -> ZoneEstimate:
        """Take over ``other``'s estimates (a controller hand-over) and return the estimate
        at the readings ``y`` of ``other``'s last update (``last``) as this estimator sees
        it: the position and speed of its observer (converted where the observers differ:
        F_hat = P A - a v), the valve models' states and the last command; the pressure is
        this estimator's own view of y — unfiltered if it does not filter (``other`` may
        have: its lagging pressure would jump to the reading at the next step and, through
        the load line, kick the speed estimate), with F_hat re-anchored so that the speed
        estimate carries over. The gains stay this estimator's own."""
        self.p_f, self._last_u = other.p_f, other._last_u
        if self.k_p == 1.0 and other.k_p != 1.0:
            self.p_f = y.pressure
        for mine, theirs in ((self.pfcv, other.pfcv), (self.pprv, other.pprv)):
            mine.y, mine.yd = theirs.y, theirs.yd
        if other.load_line is not None:
            x, p_prev = other.load_line.x, other.load_line._p_prev
            v = other.load_line._v(p_prev) if x is not None else 0.0
        else:
            assert other.speed is not None
            x, v, p_prev = other.speed.x, other.speed.rate, other.p_f
        if self.load_line is not None:
            ll = self.load_line
            ll.x, ll._p_prev = x, p_prev
            ll.F_hat = (ll.F_hat if x is None else
                        (other.load_line.F_hat if other.load_line is not None
                         and other.load_line.a == ll.a else p_prev * ll.area - ll.a * v))
        else:
            assert self.speed is not None
            self.speed.x, self.speed.rate = x, v
        if self.p_f == last.pressure:
            return last
        if self.load_line is not None and self.load_line.x is not None:
            ll = self.load_line
            ll.F_hat = self.p_f * ll.area - ll.a * last.speed
            ll._p_prev = self.p_f
        return dataclasses.replace(last, pressure=self.p_f,
                                   pprv_flow=self.n.K_r * self._pos(self.p_f - last.pprv_pressure))

    def seed(self, y: ZoneSensorsData, cmd: ZoneCommandData) -> ZoneEstimate:
        """Start from the readings ``y`` with the valve models at the steady state of
        ``cmd`` (a hand-over without the outgoing estimator): the estimate at y, ``cmd``
        committed."""
        for model, u, gain in ((self.pfcv, cmd.pfcv_input, self.n.K_sv),
                               (self.pprv, cmd.pprv_input, self.n.K_sp)):
            model.y, model.yd = gain * self._clip(u), 0.0
        est = self.estimate(y)
        self.commit(cmd)
        return est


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
        self.last_estimate: ZoneEstimate | None = None
        """The estimate of the last update (what a hand-over gives the incoming law)."""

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
        self.last_estimate = est
        return cmd

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneSensorsData,
                   command: ZoneCommandData, previous: object | None = None) -> None:
        """Hand-over (base.ZoneController.initialize): the estimator takes over the outgoing
        controller's estimates (an EstimatingController that has run), else seeds itself
        from ``y`` and ``command``; the law is initialised on that estimate at t."""
        if isinstance(previous, EstimatingController) and previous.last_estimate is not None:
            est = self.estimator.adopt(previous.estimator, previous.last_estimate, y)
        else:
            est = self.estimator.seed(y, command)
        self.last_estimate = est
        init = getattr(self.law, 'initialize', None)
        if init is not None:
            init(t, setpoint, est, command)

    def hold(self, cmd: ZoneCommandData) -> None:
        """The period's readings were rejected and ``cmd`` is held (GuardedController)."""
        self.estimator.hold(cmd)

    def status(self) -> ControllerStatus:
        """The law's status."""
        return self.law.status()
