"""A zone's part in the cascade of the whole machine (docs/CONTROL.md, "The cascade").

On the machine the four zones push one rigid shield: their strokes share one advance, so four
speed loops (seed 000's compound control, one per zone) would fight over one variable. In the
machine mode a zone controller therefore

- feeds its PFCV the flow its jack needs at the set speed plus a margin,
  q1 = A v_sp + Ctp P + q_m (open loop, no speed integrator to wind up), so its relief stays
  open and the zone is in pressure control;
- regulates its chamber pressure to the set point with the PPRV: the relief setting target
  P1* = P_sp - q_m/K_r + kp e + ki int e, e = P_sp - P, with the gains scheduled on the
  measured stroke so the loop keeps its bandwidth over the ring. With the relief open the
  chamber answers a setting change through the pole p_c = K_r E / V(s) (V = V_dead + A s:
  ~100 1/s at the start of a ring, ~9 1/s at its end); kp = w_c / p_c, ki = w_c cancel it,
  leaving the loop w_c / s times the PPRV's second-order lag. The integral stops while the
  PPRV command saturates (conditional integration: no wind-up).

The advance speed and the attitude are then set by the pressures, by the allocation
(tbm_thrust_control.allocation) one level up.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from tbm_thrust_control.spec import InputError

LPM = 1e-3 / 60.0


@dataclasses.dataclass(frozen=True)
class ZoneNominal:
    """The plant values the machine mode uses (SI), from the plant's ZoneParams by name."""

    A: float
    Ctp: float
    K_sv: float
    K_sp: float
    K_r: float
    E: float
    V_dead: float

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


class ChamberPressureLoop:
    """PI on the chamber pressure whose output is the PPRV setting target P1* (Pa)."""

    def __init__(self, nominal: ZoneNominal, margin: float, bandwidth: float,
                 dt: float) -> None:
        self.n, self.margin, self.w_c, self.dt = nominal, margin, bandwidth, dt
        self.integral = 0.0
        self.saturated = False

    def target(self, pressure_sp: float, pressure: float, stroke: float) -> float:
        """P1* for [t, t + dt): feed-forward P_sp - q_m/K_r plus the scheduled PI."""
        e = pressure_sp - pressure
        kp = self.w_c / self.n.relief_pole(stroke)
        return pressure_sp - self.margin / self.n.K_r + kp * e + self.integral

    def commit(self, pressure_sp: float, pressure: float, u: float) -> None:
        """Integrate the error unless the PPRV command ``u`` (unclipped, fraction of the
        rated setting) is beyond a limit in the error's direction."""
        e = pressure_sp - pressure
        self.saturated = u > 1.0 or u < 0.0
        if not ((u > 1.0 and e > 0.0) or (u < 0.0 and e < 0.0)):
            self.integral += self.dt * self.w_c * e
