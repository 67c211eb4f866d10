"""A zone's part in the cascade of the whole machine (docs/CONTROL.md, "The cascade").

On the machine the four zones push one rigid shield: their strokes share one advance, so four
speed loops (seed 000's compound control, one per zone) would fight over one variable. In the
machine mode a zone controller therefore

- feeds its PFCV the flow its jack needs at the set speed plus a margin,
  q1 = A v_sp + Ctp P + q_m (open loop, no speed integrator to wind up), so its relief stays
  open and the zone is in pressure control;
- regulates its chamber pressure to the set point with the PPRV: the relief setting target
  P1* = k_ff P_sp - q_m/K_r + kp e + ki int e, e = P_sp - P, with the gains scheduled on the
  measured stroke so the loop keeps its bandwidth over the ring. With the relief open the
  chamber answers a setting change through the pole p_c = K_r E / V(s) (V = V_dead + A s:
  ~100 1/s at the start of a ring, ~9 1/s at its end); kp = w_c / p_c, ki = w_c cancel it,
  leaving the loop w_c / s times the PPRV's second-order lag. The set point is fed forward
  with the weight k_ff = 0.5: a full feed-forward (k_ff = 1) adds a direct path that peaks the
  pressure response by 1.2-1.75 along the ring and pushes the attitude loop's sensitivity
  peak above 2 (docs/CONTROL.md); none at all costs disturbance rejection at 10 rad/s.
- integrates only while the loop has authority: while the PPRV command is beyond a limit in
  the error's direction, and while the relief is closed — judged from the controller's own
  nominal PPRV model driven by its own commands (P less than a quarter of the margin's
  override q_m/K_r above the modelled setting P1_hat: the chamber fills through the margin
  flow, at most (E/V) q_m, and the PPRV has no say). Meanwhile the target is
  the set point's (P_sp - q_m/K_r), so the relief opens where the loop can take over: no
  wind-up at start-up or on a flow shortfall.

The advance speed and the attitude are then set by the pressures, by the allocation
(tbm_thrust_control.allocation) one level up.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from tbm_thrust_control.estimators.nominal import ValveModel, ZoneNominal, cascade_cfg
from tbm_thrust_control.kernels import cascade_kernel as ck
from tbm_thrust_control.spec import InputError, param

LPM = 1e-3 / 60.0


@dataclasses.dataclass(frozen=True)
class MachineModeParams:
    """The machine-mode settings every zone controller carries (``--set controller.<name>``)."""

    machine_mode: float = param(0, '1', 0, 1,
                                "1: the zone's part in the machine's cascade (PFCV flow feed, "
                                'PPRV on chamber pressure; shield scenarios), 0: seed 000')
    flow_margin: float = param(3.0 * LPM, 'm^3/s', 0.0, 1.0,
                               "machine mode: PFCV flow above the jack's need (3 L/min)")
    pressure_bandwidth: float = param(30.0, 'rad/s', 0.1, 1e4,
                                      'machine mode: chamber pressure loop crossover')
    pressure_feedforward: float = param(0.5, '1', 0.0, 1.0,
                                        'machine mode: weight of the set point fed forward '
                                        'to the PPRV')


class FlowFeed:
    """PFCV command q1 = A v_sp + Ctp P + q_m, as a fraction of the rated flow
    (kernels.cascade_kernel.flow_feed)."""

    def __init__(self, nominal: ZoneNominal, margin: float) -> None:
        self.n, self.margin = nominal, margin
        self.cfg = cascade_cfg(nominal, margin)

    def command(self, speed_sp: float, pressure: float) -> float:
        """PFCV input in [0, 1] for the set speed (m/s) at the measured pressure (Pa)."""
        return ck.flow_feed(self.cfg, float(speed_sp), float(pressure))


class ChamberPressureLoop:
    """PI on the chamber pressure whose output is the PPRV setting target P1* (Pa)
    (kernels.cascade_kernel: chamber_target, chamber_commit; state in ``st``, the PPRV model
    a view onto it)."""

    def __init__(self, nominal: ZoneNominal, margin: float, bandwidth: float, dt: float,
                 feedforward: float = 0.5) -> None:
        self.n, self.margin, self.w_c, self.dt = nominal, margin, bandwidth, dt
        self.k_ff = feedforward
        self.st = np.zeros(ck.ST_SIZE)
        self.pprv = ValveModel(nominal.K_sp, nominal.omega_m, nominal.zeta_m, dt,
                               state=self.st, slot=ck.PPRV_Y)
        self.cfg = cascade_cfg(nominal, margin, bandwidth, dt, feedforward)
        self.cfg[ck.PPRV_MAP:ck.PPRV_MAP + 6] = self.pprv.m

    @property
    def integral(self) -> float | None:
        """The integrator (Pa); None before the first target()."""
        return float(self.st[ck.INTEGRAL]) if self.st[ck.INTEGRAL_SET] else None

    @integral.setter
    def integral(self, value: float | None) -> None:
        self.st[ck.INTEGRAL_SET] = 0.0 if value is None else 1.0
        if value is not None:
            self.st[ck.INTEGRAL] = value

    saturated = property(lambda self: bool(self.st[ck.SATURATED]),
                         doc='whether the last target was beyond the PPRV range')
    relief_open = property(lambda self: bool(self.st[ck.RELIEF_OPEN]),
                           doc='whether the relief was open (modelled) at the last target')

    def target(self, pressure_sp: float, pressure: float, stroke: float) -> float:
        """P1* for [t, t + dt): k_ff P_sp - q_m/K_r plus the scheduled PI while the relief is
        open (modelled), else the set point's own setting P_sp - q_m/K_r."""
        return ck.chamber_target(self.cfg, self.st, float(pressure_sp), float(pressure),
                                 float(stroke))

    def commit(self, pressure_sp: float, pressure: float, target: float) -> None:
        """Integrate the error unless the loop lacks authority (relief closed, or the target
        beyond the PPRV's range [0, K_sp] in the error's direction); advance the PPRV model
        with the command actually sent."""
        ck.chamber_commit(self.cfg, self.st, float(pressure_sp), float(pressure),
                          float(target))

    def initialize(self, pressure_sp: float, y: Any, pprv_input: float) -> None:
        """Bumpless hand-over: the PPRV model at the estimate ``y`` (a ZoneEstimate: P, P1,
        P1'), the integrator back-computed so that target() at y gives the applied setting
        ``pprv_input`` K_sp (while the relief is open), then committed as after an update."""
        self.pprv.y, self.pprv.yd = y.pprv_pressure, y.pprv_pressure_rate
        applied = pprv_input * self.n.K_sp
        self.integral = (1.0 - self.k_ff) * pressure_sp
        base = self.target(pressure_sp, y.pressure, y.stroke)
        if self.relief_open:
            self.integral += applied - base
        self.commit(pressure_sp, y.pressure, applied)


def machine_mode_parts(p: MachineModeParams, plant: Mapping[str, float] | None,
                       dt: float) -> tuple[FlowFeed, ChamberPressureLoop] | None:
    """The flow feed and the chamber-pressure loop of a controller with ``p.machine_mode``
    set (None otherwise), from the nominal plant."""
    if not p.machine_mode:
        return None
    if plant is None:
        raise InputError('controller.machine_mode = 1 needs the nominal plant')
    nominal = ZoneNominal.from_plant(plant)
    return (FlowFeed(nominal, p.flow_margin),
            ChamberPressureLoop(nominal, p.flow_margin, p.pressure_bandwidth, dt,
                                p.pressure_feedforward))
