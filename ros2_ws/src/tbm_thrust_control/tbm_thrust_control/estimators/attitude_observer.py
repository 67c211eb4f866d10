"""The attitude controllers' view of the shield: the measured pitch and yaw through an
alpha-beta observer each (the rates), and the hand-over offset of a bumpless switch.

The observer is the zone estimator's (:func:`.zone_estimation.alpha_beta_gains`); its state and
the hand-over offset live in the arrays of
:func:`tbm_thrust_control.kernels.attitude_kernel.measured_step`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np

from tbm_thrust_control.estimators.zone_estimation import alpha_beta_gains
from tbm_thrust_control.kernels import attitude_kernel as ak
from tbm_thrust_control.spec import param


@dataclasses.dataclass(frozen=True)
class AttitudeObserverParams:
    """The attitude controllers' rate estimation (``--set attitude_controller.…``)."""

    observer_bandwidth: float = param(
        0.0, 'rad/s', 0.0, 1e5,
        'observer on the measured pitch/yaw for the rates (0: deadbeat, backward difference)')
    internal_model_gain: float = param(
        0.0, 'N m/(rad s)', 0.0, 1e12,
        'gain k_r of the internal model of a periodic moment (resonant term; 0: none)')
    internal_model_omega: float = param(
        10.0, 'rad/s', 0.01, 1e3,
        "the periodic moment's angular frequency (on a machine: from the cutterhead's speed; "
        "seed 001's w(t): 10 rad/s)")
    internal_model_ramp: float = param(
        10.0, 's', 0.0, 1e4,
        'once every jack bears on the ring, the internal model takes the error in over this '
        'time (0: at once): it does not wind up on the start-up transient')
    internal_model_washout: float = param(
        3.0, 'rad/s', 0.0, 1e3,
        "the internal model's input washout s/(s + w_w): no stiffness at DC, which "
        'destabilised a slow mode after a ground change (0: none)')
    internal_model_phase: float = param(
        -1.876, 'rad', -math.pi, math.pi,
        "phase phi of the resonant term: the sensitivity-weighted plant's at that frequency "
        '(-107.5 deg for the zones-mode loops, docs/CONTROL.md)')


def internal_model_arrays(p: AttitudeObserverParams, dt: float) -> dict[str, Any]:
    """The internal model's slots of the measured attitude's ``cfg``
    (kernels.attitude_kernel MC_IM_*): the exact zero-order-hold discretisation over dt of
    z1' = z2, z2' = -w0^2 z1 + e, output w0 sin(phi) z1 + cos(phi) z2."""
    w0, phi = p.internal_model_omega, p.internal_model_phase
    c, s = math.cos(w0 * dt), math.sin(w0 * dt)
    return {'im_k': p.internal_model_gain, 'im_a': (c, s / w0, -w0 * s, c),
            'im_b': ((1.0 - c) / w0**2, s / w0),
            'im_c': (w0 * math.sin(phi), math.cos(phi)),
            'im_up': 1.0 if p.internal_model_ramp == 0.0 else dt / p.internal_model_ramp,
            'im_hp': (math.exp(-p.internal_model_washout * dt)
                      if p.internal_model_washout > 0.0 else 0.0)}


HANDOVER_TAU = 1.0
"""Time constant (s) over which an attitude hand-over's remaining output offset decays: the
classic bias-decay bumpless transfer for a law without integral action; 1 s is slow against
the attitude loops' 0.2-16 rad/s and fast against the set points' hour-long ramps."""


class MeasuredAttitudeController:
    """An attitude controller fed the guidance system's pitch and yaw only: the observer
    gives angles and rates to the law (AttitudeSmc, AttitudePid).

    The observers' state and the hand-over offset live in the arrays ``cfg`` and ``st`` of
    :func:`tbm_thrust_control.kernels.attitude_kernel.measured_step` (MC_*, MS_*), which runs
    a whole step with the law's kernel (a law with ``cfg`` and ``st``: AttitudeSmc,
    AttitudePid); ``observers`` are views of that state."""

    class _Observer:
        """One plane's observer (x: None before its first sample, rate) in the state."""

        def __init__(self, owner: MeasuredAttitudeController, i: int) -> None:
            self.owner, self.i = owner, i

        @property
        def x(self) -> Any:
            """Angle estimate (rad; None before the first sample)."""
            st = self.owner.st
            return float(st[ak.MS_X + self.i]) if st[ak.MS_X_SET + self.i] != 0.0 else None

        @x.setter
        def x(self, value: float | None) -> None:
            st = self.owner.st
            st[ak.MS_X_SET + self.i] = 0.0 if value is None else 1.0
            st[ak.MS_X + self.i] = 0.0 if value is None else value

        @property
        def rate(self) -> float:
            """Rate estimate (rad/s)."""
            return float(self.owner.st[ak.MS_RATE + self.i])

        @rate.setter
        def rate(self, value: float) -> None:
            self.owner.st[ak.MS_RATE + self.i] = value

        def update(self, x: float) -> float:
            """The rate estimate after the sample x (AlphaBetaObserver.update)."""
            rate: float = ak.observe(self.owner.cfg, self.owner.st, self.i, x)
            return rate

    def __init__(self, law: Any, bandwidth: float, dt: float) -> None:
        self.law = law
        self.name = law.name
        self.params = law.params
        alpha, beta = alpha_beta_gains(bandwidth, dt)
        im = (internal_model_arrays(law.params, dt)
              if isinstance(getattr(law, 'params', None), AttitudeObserverParams) else {})
        self.cfg = ak.MC.pack(im, dt=dt, alpha=alpha, beta=beta,
                              decay=math.exp(-dt / HANDOVER_TAU))
        self.st = np.zeros(ak.MS_N)
        self.observers = (self._Observer(self, 0), self._Observer(self, 1))
        self.bias = (0.0, 0.0)

    @property
    def bias(self) -> tuple[float, float]:
        """Output offset a hand-over left (N m), decaying over HANDOVER_TAU."""
        b0, b1 = self.st[ak.MS_BIAS:ak.MS_BIAS + 2].tolist()
        return b0, b1

    @bias.setter
    def bias(self, value: tuple[float, float]) -> None:
        self.st[ak.MS_BIAS:ak.MS_BIAS + 2] = value

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float,
               yaw: float) -> tuple[float, float]:
        """Moment demands (pitch, yaw; N m) for [t, t + dt) from the measured attitude."""
        law = self.law
        if getattr(law, 'cfg', None) is not None:  # a kernel law: the step in one call
            out: tuple[float, float] = ak.measured_step(
                self.cfg, self.st, law.cfg, law.st, pitch_d, yaw_d, pitch, yaw)
            return out
        rates = [o.update(x) for o, x in zip(self.observers, (pitch, yaw), strict=True)]
        pitch_hat, yaw_hat = (float(o.x) for o in self.observers)
        moments: tuple[float, float] = self.law.update(t, pitch_d, yaw_d, pitch_hat, yaw_hat,
                                                       float(rates[0]), float(rates[1]))
        if self.cfg[ak.MC_IM_K] != 0.0:  # the internal model (kernels: measured_step)
            moments = (moments[0] + ak.internal_model(self.cfg, self.st, 0, pitch_d - pitch_hat),
                       moments[1] + ak.internal_model(self.cfg, self.st, 1, yaw_d - yaw_hat))
        if self.bias != (0.0, 0.0):  # what a hand-over left, decaying
            decay = self.cfg[ak.MC_DECAY]
            moments = (moments[0] + self.bias[0], moments[1] + self.bias[1])
            self.bias = (self.bias[0] * decay, self.bias[1] * decay)
        return moments

    def status(self) -> Any:
        """The law's status."""
        return self.law.status()

    def internal_model_output(self, i: int) -> float:
        """Plane i's internal-model moment (N m) of its current state, without stepping it."""
        c, st = self.cfg, self.st
        if c[ak.MC_IM_K] == 0.0 or st[ak.MS_IM_HOLD] != 0.0:
            return 0.0
        j = ak.MS_IM + 2 * i
        return float(c[ak.MC_IM_K] * (c[ak.MC_IM_C] * st[j] + c[ak.MC_IM_C + 1] * st[j + 1]))

    def hold_internal_model(self, hold: bool) -> None:
        """Hold the internal model at zero for the next step (module kernel's MS_IM_HOLD)."""
        self.st[ak.MS_IM_HOLD] = 1.0 if hold else 0.0

    def initialize(self, t: float, pitch_d: float, yaw_d: float, pitch: float, yaw: float,
                   moments: tuple[float, float], previous: object | None = None) -> None:
        """Bumpless hand-over at a step boundary: ``moments`` were applied over [t, t + dt)
        (the outgoing controller's, from the set point and the readings at t). The observers
        take over ``previous``'s (or start at the readings); one update on a copy seeds the
        law's set-point filters; then each plane's integrator (``integral``, which both laws
        have) is solved for so that the law's output at t is the applied moment (the
        output is affine in it, piecewise for the SMC's boundary layer: a secant step and
        one refinement), leaving the law in the state after that update."""
        if isinstance(previous, MeasuredAttitudeController):
            for mine, theirs in zip(self.observers, previous.observers, strict=True):
                mine.x, mine.rate = theirs.x, theirs.rate
            x_hat = [float(o.x if o.x is not None else x)
                     for o, x in zip(self.observers, (pitch, yaw), strict=True)]
            rates = [float(o.rate) for o in self.observers]
            self.st[ak.MS_IM:ak.MS_IM_E + 2] = previous.st[ak.MS_IM:ak.MS_IM_E + 2]
        else:
            rates = [float(o.update(x)) for o, x in zip(self.observers, (pitch, yaw),
                                                         strict=True)]
            x_hat = [float(o.x) for o in self.observers]
        # the internal model carries on (its state taken over, its output of this step as
        # the outgoing one's: not stepped again here): the law makes the rest
        moments = (moments[0] - self.internal_model_output(0),
                   moments[1] - self.internal_model_output(1))
        law = self.law
        if not hasattr(law, 'integral'):
            out = law.update(t, pitch_d, yaw_d, x_hat[0], x_hat[1], rates[0], rates[1])
            self.bias = (moments[0] - out[0], moments[1] - out[1])
            return
        fresh = copy.deepcopy(law.__dict__)

        def output(integral: list[float]) -> tuple[float, float]:
            law.__dict__.update(copy.deepcopy(fresh))
            law.integral = list(integral)
            out: tuple[float, float] = law.update(t, pitch_d, yaw_d, x_hat[0], x_hat[1],
                                                  rates[0], rates[1])
            return out

        guess = [0.0, 0.0]
        for _ in range(2):
            m0 = output(guess)
            probe = [g + 1e-6 * max(abs(g), 1e-3) for g in guess]
            m1 = output(probe)
            guess = [g if p == g or a == b else g + (target - a) * (p - g) / (b - a)
                     for g, p, a, b, target in zip(guess, probe, m0, m1, moments, strict=True)]
        out = output(guess)
        # a plane whose output the integral cannot move (no integral action, c_i = 0) or
        # could not match keeps the difference as a bias decaying over HANDOVER_TAU
        self.bias = tuple(0.0 if abs(m - o) <= 1e-9 * max(abs(m), 1.0) else m - o
                          for m, o in zip(moments, out, strict=True))  # type: ignore[assignment]
