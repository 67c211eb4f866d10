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
from scipy.linalg import expm

from tbm_thrust_control.kernels import estimator_kernel as ek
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


@dataclasses.dataclass(frozen=True)
class ZoneNominal:
    """The plant values the machine mode uses (SI), from the plant's ZoneParams by name."""

    A: float
    Ctp: float
    K_sv: float
    omega_n: float
    zeta_n: float
    K_sp: float
    K_r: float
    E: float
    V_dead: float
    omega_m: float
    zeta_m: float

    @classmethod
    def from_plant(cls, p: Mapping[str, float]) -> ZoneNominal:
        """From ZoneParams fields (SI) as a mapping."""
        try:
            return cls(**{f.name: float(p[f.name]) for f in dataclasses.fields(cls)})
        except KeyError as exc:
            raise InputError('the machine mode needs the plant parameter '
                             f'{exc.args[0]!r}') from None

    def relief_pole(self, stroke: float) -> float:
        """p_c = K_r E / (V_dead + A s), 1/s."""
        return self.K_r * self.E / (self.V_dead + self.A * max(stroke, 0.0))


class FlowFeed:
    """PFCV command q1 = A v_sp + Ctp P + q_m, as a fraction of the rated flow."""

    def __init__(self, nominal: ZoneNominal, margin: float) -> None:
        self.n, self.margin = nominal, margin

    def command(self, speed_sp: float, pressure: float) -> float:
        """PFCV input in [0, 1] for the set speed (m/s) at the measured pressure (Pa)."""
        n = self.n
        q = n.A * max(speed_sp, 0.0) + n.Ctp * max(pressure, 0.0) + self.margin
        return min(max(q / n.K_sv, 0.0), 1.0)


def valve_zoh(K: float, omega: float, zeta: float, tau: float) -> np.ndarray:
    """Exact zero-order-hold map of y'' = w^2 (K u - y) - 2 zeta w y' over tau (seed 000
    eqs. 1, 7): the 3x3 expm of the augmented system, (y, y', u) -> (y, y', u) after tau."""
    aug = np.zeros((3, 3))
    aug[0, 1] = 1.0
    aug[1, 0] = -omega**2
    aug[1, 1] = -2.0 * zeta * omega
    aug[1, 2] = omega**2 * K
    return np.asarray(expm(aug * tau))


class ValveModel:
    """The controller's nominal model of a second-order valve (seed 000 eq. 7), driven by its
    own commands: y'' = w^2 (K u - y) - 2 zeta w y', exact for a held command
    (kernels.estimator_kernel.valve_step). ``batch`` members step side by side (arrays of
    that length in and out) through the same kernel, so a member equals the single model to
    the last bit. ``state``/``slot``: the (y, y') live at state[..., slot], state[..., slot + 1]
    of an estimator's state array (a view), else in an array of its own."""

    def __init__(self, K: float, omega: float, zeta: float, dt: float,
                 batch: int | None = None, *, state: np.ndarray | None = None,
                 slot: int = 0) -> None:
        self.m = np.ascontiguousarray(valve_zoh(K, omega, zeta, dt)[:2].ravel())
        """(m0 .. m5): the first two rows of the exact map, as the kernel takes them."""
        if state is None:
            state = np.zeros(2) if batch is None else np.zeros((batch, 2))
            slot = 0
        self._st, self._slot = state, slot
        self._batch = state.ndim == 2

    @property
    def y(self) -> Any:
        """The modelled output y (a float, or an array for a batch)."""
        if self._batch:
            return self._st[:, self._slot].copy()
        return float(self._st[self._slot])

    @y.setter
    def y(self, value: Any) -> None:
        self._st[..., self._slot] = value

    @property
    def yd(self) -> Any:
        """The modelled rate y'."""
        if self._batch:
            return self._st[:, self._slot + 1].copy()
        return float(self._st[self._slot + 1])

    @yd.setter
    def yd(self, value: Any) -> None:
        self._st[..., self._slot + 1] = value

    value = property(lambda self: self.y, doc='The modelled output y.')
    rate = property(lambda self: self.yd, doc="The modelled rate y'.")

    def update(self, u: Any) -> None:
        """Advance one period with the (clipped) command u held."""
        if self._batch:
            ek.valve_step_batch(self.m, self._st, self._slot,
                               np.broadcast_to(np.asarray(u, dtype=float), self._st.shape[:1]))
        else:
            ek.valve_step(self.m, self._st, self._slot, float(u))


class ChamberPressureLoop:
    """PI on the chamber pressure whose output is the PPRV setting target P1* (Pa)."""

    def __init__(self, nominal: ZoneNominal, margin: float, bandwidth: float, dt: float,
                 feedforward: float = 0.5) -> None:
        self.n, self.margin, self.w_c, self.dt = nominal, margin, bandwidth, dt
        self.k_ff = feedforward
        self.integral: float | None = None
        self.saturated = False
        self.relief_open = False
        self.pprv = ValveModel(nominal.K_sp, nominal.omega_m, nominal.zeta_m, dt)

    def target(self, pressure_sp: float, pressure: float, stroke: float) -> float:
        """P1* for [t, t + dt): k_ff P_sp - q_m/K_r plus the scheduled PI while the relief is
        open (modelled), else the set point's own setting P_sp - q_m/K_r."""
        if self.integral is None:  # start as if at steady state: P1* = P_sp - q_m/K_r
            self.integral = (1.0 - self.k_ff) * pressure_sp
        # open: the margin flow passes the relief, P - P1 ~ q_m/K_r; a quarter of it decides
        self.relief_open = pressure - self.pprv.value > 0.25 * self.margin / self.n.K_r
        if not self.relief_open:
            return pressure_sp - self.margin / self.n.K_r
        e = pressure_sp - pressure
        kp = self.w_c / self.n.relief_pole(stroke)
        return self.k_ff * pressure_sp - self.margin / self.n.K_r + kp * e + self.integral

    def commit(self, pressure_sp: float, pressure: float, target: float) -> None:
        """Integrate the error unless the loop lacks authority (relief closed, or the target
        beyond the PPRV's range [0, K_sp] in the error's direction); advance the PPRV model
        with the command actually sent."""
        e = pressure_sp - pressure
        u = target / self.n.K_sp
        self.saturated = u > 1.0 or u < 0.0
        blocked = (u > 1.0 and e > 0.0) or (u < 0.0 and e < 0.0) or not self.relief_open
        if not blocked and self.integral is not None:
            self.integral += self.dt * self.w_c * e
        self.pprv.update(min(max(u, 0.0), 1.0))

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
