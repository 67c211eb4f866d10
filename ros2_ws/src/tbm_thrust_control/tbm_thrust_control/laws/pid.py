"""PID baseline: speed loop on the PFCV, pressure loop on the PPRV (seed 000 §4's comparison).

Each loop is a discrete parallel PID, sampled every dt (s):

    u = kp e + I + D,   I[k+1] = I[k] + dt (ki e + kaw (u_sat - u)),
    D = kd * d/dt(-y) through a first-order filter of time constant tf (derivative on the
    measurement, so set-point steps give no kick),

with back-calculation anti-windup (gain kaw, 1/s) and the output clipped to the valve range
[0, 1]. The speed loop measures v (m/s; the estimator's, from stroke and pressure) and drives
the PFCV; the pressure loop regulates the relief setting P1 (Pa) — no machine measures it:
the estimator's nominal PPRV model driven by the loop's own commands, so this loop is the
nominal model's feed-forward of the setting — and drives the PPRV; or, with
``pressure_feedback = 1``, the chamber pressure P (the paper's pressure sensor): that loop
then winds the relief shut whenever the load pressure sits below the set point, and the
relief acts only when P rises above it. The chamber pressure is
not a free variable at steady state: it follows the load, P = (a v + b)/A (docs/MODEL.md), so the
PPRV acts as the pressure limit of the compound control (seed 000 §2.1).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneEstimate,
    ZoneSetpointData,
)
from tbm_thrust_control.estimators.zone_estimation import EstimatorParams
from tbm_thrust_control.kernels import pid_kernel as pk
from tbm_thrust_control.laws.machine_mode import (
    ChamberPressureLoop,
    FlowFeed,
    MachineModeParams,
    machine_mode_parts,
)
from tbm_thrust_control.spec import param, validate

U_MIN, U_MAX = 0.0, 1.0
LPM = 1e-3 / 60.0


@dataclasses.dataclass(frozen=True)
class PidParams(MachineModeParams, EstimatorParams):
    """Gains of both loops (SI). Defaults: the ITAE tuning of scripts/tune_pid.py
    (docs/tuning/itae.json, docs/CONTROL.md)."""

    speed_kp: float = param(31900.0, '1/(m/s)', 0.0, 1e9, 'speed loop proportional gain')
    speed_ki: float = param(147000.0, '1/m', 0.0, 1e9, 'speed loop integral gain')
    speed_kd: float = param(0.0, 's/(m/s)', 0.0, 1e9, 'speed loop derivative gain')
    speed_tf: float = param(0.01, 's', 1e-5, 10.0, 'speed derivative filter time constant')
    pressure_kp: float = param(5.79e-07, '1/Pa', 0.0, 1.0, 'pressure loop proportional gain')
    pressure_ki: float = param(1.88e-05, '1/(Pa*s)', 0.0, 1.0, 'pressure loop integral gain')
    pressure_kd: float = param(0.0, 's/Pa', 0.0, 1.0, 'pressure loop derivative gain')
    pressure_tf: float = param(0.01, 's', 1e-5, 10.0, 'pressure derivative filter time const.')
    kaw: float = param(10.0, '1/s', 0.0, 1e6, 'back-calculation anti-windup gain')
    pressure_feedback: float = param(0, '1', 0, 1,
                                     '0: relief setting P1 (default), 1: chamber pressure P')

    def __post_init__(self) -> None:
        validate(self, 'controller.')


class PidLoop:
    """One discrete PID loop with derivative filter, anti-windup and output limits
    (kernels.pid_kernel.pid_loop; gains in ``cfg``, state in ``st``).

    r and y may be floats (one run) or numpy arrays (a batch of runs, leading axis): the
    same kernel per member, so a batch member equals the single run with the same inputs.
    """

    def __init__(self, kp: float, ki: float, kd: float, tf: float, kaw: float,
                 dt: float) -> None:
        self.kp, self.ki, self.kd, self.tf, self.kaw, self.dt = kp, ki, kd, tf, kaw, dt
        self.cfg = pk.CFG.pack(kp=kp, ki=ki, kd=kd, tf=tf, kaw=kaw, dt=dt)
        self.st = np.zeros(pk.ST_SIZE)

    def _slot(self, i: int) -> Any:
        return float(self.st[i]) if self.st.ndim == 1 else self.st[:, i].copy()

    integral = property(lambda self: self._slot(pk.INTEGRAL),
                        lambda self, v: self.st.__setitem__((..., pk.INTEGRAL), v))
    derivative = property(lambda self: self._slot(pk.DERIVATIVE),
                          lambda self, v: self.st.__setitem__((..., pk.DERIVATIVE), v))

    @property
    def y_prev(self) -> Any:
        """The previous measurement (None before the first)."""
        return self._slot(pk.Y_PREV) if self.st[..., pk.Y_PREV_SET].all() else None

    @property
    def saturated(self) -> bool:
        """Whether the last output was clipped (any member of a batch)."""
        return bool(self.st[..., pk.SATURATED].any())

    def update(self, r: Any, y: Any) -> Any:
        """Saturated output for reference r and measurement y (same unit)."""
        if not isinstance(y, np.ndarray) and not isinstance(r, np.ndarray):
            return pk.pid_loop(self.cfg, self.st, float(r), float(y))
        y = np.asarray(y, dtype=float)
        n = y.shape[0]
        if self.st.ndim == 1:  # the first batch update: one state per member
            self.st = np.tile(self.st, (n, 1))
        out = np.empty(n)
        pk.pid_loop_batch(self.cfg, self.st, np.broadcast_to(np.asarray(r, dtype=float),
                                                             (n,)), y, out)
        return out

    def initialize(self, r: float, y: float, u: float) -> None:
        """Bumpless hand-over: the state after an update at (r, y) whose output was the
        applied ``u``: the integrator back-computed, I = u - kp e (derivative zero, y the
        previous measurement), then advanced as update() does, I += dt ki e."""
        e = r - y
        st = self.st
        st[..., pk.Y_PREV], st[..., pk.Y_PREV_SET] = y, 1.0
        st[..., pk.DERIVATIVE], st[..., pk.SATURATED] = 0.0, 0.0
        st[..., pk.INTEGRAL] = u - self.kp * e + self.dt * self.ki * e


class PidController:
    """Two independent PID loops: v -> PFCV input, P1 -> PPRV input; or, with
    ``machine_mode``, the zone's part in the machine's cascade (machine_mode.py): PFCV flow
    feed and a PI on the chamber pressure driving the PPRV."""

    def __init__(self, params: PidParams, dt: float, name: str = 'pid',
                 plant: Mapping[str, float] | None = None) -> None:
        self.name = name
        self.params = params
        p = params
        self.speed = PidLoop(p.speed_kp, p.speed_ki, p.speed_kd, p.speed_tf, p.kaw, dt)
        self.pressure = PidLoop(p.pressure_kp, p.pressure_ki, p.pressure_kd, p.pressure_tf,
                                p.kaw, dt)
        # one state and one configuration for both loops (the compiled runner's view):
        # cfg = (speed loop, pressure loop, pressure_feedback), st = (speed, pressure)
        self.cfg = np.concatenate([self.speed.cfg, self.pressure.cfg,
                                   [float(p.pressure_feedback)]])
        self.st = np.zeros(2 * pk.ST_SIZE)
        self.speed.st, self.pressure.st = self.st[:pk.ST_SIZE], self.st[pk.ST_SIZE:]
        n = pk.CFG_SIZE  # the loops' gains are views too: one copy of every number
        self.speed.cfg, self.pressure.cfg = self.cfg[:n], self.cfg[n:2 * n]
        parts = machine_mode_parts(p, plant, dt)
        self.feed: FlowFeed | None = parts[0] if parts else None
        self.chamber: ChamberPressureLoop | None = parts[1] if parts else None

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneEstimate) -> ZoneCommandData:
        """PFCV and PPRV inputs to hold over the next control period."""
        if self.feed is not None and self.chamber is not None:
            u1 = self.feed.command(setpoint.speed, y.pressure)
            target = self.chamber.target(setpoint.pressure, y.pressure, y.stroke)
            self.chamber.commit(setpoint.pressure, y.pressure, target)
            return ZoneCommandData(pfcv_input=u1, pprv_input=min(max(
                target / self.chamber.n.K_sp, U_MIN), U_MAX))
        return ZoneCommandData(pfcv_input=self.speed.update(setpoint.speed, y.speed),
                               pprv_input=self.pressure.update(
                                   setpoint.pressure,
                                   y.pressure if self.params.pressure_feedback else
                                   y.pprv_pressure))

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneEstimate,
                   command: ZoneCommandData) -> None:
        """Bumpless hand-over (base.ZoneController.initialize): both loops' integrators
        back-computed from the applied command at the estimate y; machine mode: the chamber
        loop's integrator and its PPRV model."""
        if self.chamber is not None:
            self.chamber.initialize(setpoint.pressure, y, command.pprv_input)
            return
        self.speed.initialize(setpoint.speed, y.speed, command.pfcv_input)
        self.pressure.initialize(setpoint.pressure, y.pressure if self.params.pressure_feedback
                                 else y.pprv_pressure, command.pprv_input)

    def status(self) -> ControllerStatus:
        """Integrator states (speed, pressure) as estimates; saturated if either loop is.
        Machine mode: (0, the chamber loop's integral in Pa)."""
        if self.chamber is not None:
            return ControllerStatus(estimates=(0.0, self.chamber.integral or 0.0),
                                    saturated=self.chamber.saturated)
        return ControllerStatus(estimates=(self.speed.integral, self.pressure.integral),
                                saturated=self.speed.saturated or self.pressure.saturated)


PAPER_LIKE = PidParams(speed_kp=14.2, speed_ki=114.0, pressure_kp=2.09e-10,
                       pressure_ki=7.23e-8, pressure_feedback=1)
"""Gains that reproduce seed 000's PID behaviour (scripts/tune_pid.py paper-like, result in
docs/tuning/paper-like.json: initial overshoot 0.15 mm/s and 9.3 bar, settling 17.9 s;
speed-step overshoot 0.078 mm/s and 4.5 bar, settling 10.8 s)."""
