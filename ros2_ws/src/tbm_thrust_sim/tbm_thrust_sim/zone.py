"""One thrust zone: PFCV + PPRV + rodless chamber + cylinder + stratigraphic load (seed 000 §2.2).

Model (SI; DESIGN §5):

    PFCV    q1'' = omega_n^2 (K_sv u1 - q1) - 2 zeta_n omega_n q1'          (eq. 1)
    PPRV    P1'' = omega_m^2 (K_sp u2 - P1) - 2 zeta_m omega_m P1'          (eq. 7)
    relief  q2 = K_r max(P - P1, 0)                  (flow only while P > P1)
    chamber (V/E) P' = q1 - q2 - A v - Ctp P,  V = V0 + A stroke          (eqs. 3-4)
    piston  M v' = P A - d,  d = F_f + a v + b + dF(t),  v >= 0           (eqs. 5-6, 58)
    stroke' = v

The piston does not run backwards: at v = 0 a static reaction holds it while P A < d (v >= 0
is a complementarity condition, solved exactly in each implicit stage).

Integration (see docs/MODEL.md): the valves use their exact zero-order-hold map; (P, v) use
Alexander's two-stage L-stable SDIRK of order 2 (gamma = 1 - 1/sqrt(2)). Each stage reduces
to one scalar equation in P that is increasing, convex and piecewise linear (kinks at relief
opening and at break-away), which Newton's method solves exactly in a few iterations. The
load pole a/M (10^3..10^5 1/s) is stiff against a 1 ms step; L-stability damps it and the
slow chamber pole (~0.5 1/s) is integrated to second order. The discrete volume balance
(V/E)(P_{n+1}-P_n) = h sum b_i (q1 - q2 - Ctp P)_i - A (stroke_{n+1}-stroke_n) holds exactly
per step (same weights b = (1-gamma, gamma) for P and stroke).

Every function here accepts floats or numpy arrays with a leading batch axis.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.valves import ValveMap, saturate

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
"""Alexander's SDIRK2 diagonal coefficient (L-stable, stiffly accurate)."""

Array = np.ndarray


@dataclasses.dataclass(frozen=True)
class Ground:
    """Stratigraphic load F = a v + b (seed 000 eq. 58) plus dF(t) = amp sin(2 pi f t + phase).

    a: stratigraphic coefficient, N/(m/s); b: speed-independent load, N;
    df_amplitude: N; df_frequency: Hz; df_phase: rad.
    """

    a: float = 2.0e8
    b: float = 100e3
    df_amplitude: float = 0.0
    df_frequency: float = 0.0
    df_phase: float = 0.0

    def delta_f(self, t: ArrayLike) -> Array:
        """External disturbance dF(t), N."""
        return self.df_amplitude * np.sin(2 * np.pi * self.df_frequency * np.asarray(t)
                                          + self.df_phase)


@dataclasses.dataclass(frozen=True)
class ZoneState:
    """Integrator state of one zone (or a batch, leading axis).

    q1, q1d: PFCV flow (m^3/s) and its rate (m^3/s^2); P1, P1d: PPRV setting (Pa), rate (Pa/s);
    P: chamber pressure (Pa); v: speed (m/s); stroke (m); u1, u2: valve commands held since the
    last valid command (1); rejected: count of non-finite commands ignored.
    """

    q1: Array
    q1d: Array
    P1: Array
    P1d: Array
    P: Array
    v: Array
    stroke: Array
    u1: Array
    u2: Array
    rejected: Array


@dataclasses.dataclass(frozen=True)
class ZoneOutputs:
    """What the plant measures and publishes (the fields of tbm_thrust_msgs/ZoneState), SI."""

    pressure: Array
    speed: Array
    stroke: Array
    pfcv_flow: Array
    pprv_flow: Array
    pprv_pressure: Array
    load_force: Array
    pfcv_flow_rate: Array
    pprv_pressure_rate: Array


def initial_state(params: ZoneParams, batch: int | None = None) -> ZoneState:
    """Zone at rest: valves closed, P = P_init, v = 0, stroke = stroke_init."""
    shape = () if batch is None else (batch,)

    def full(x: float) -> Array:
        return np.full(shape, x, dtype=float)

    return ZoneState(q1=full(0.0), q1d=full(0.0), P1=full(0.0), P1d=full(0.0),
                     P=full(params.P_init), v=full(0.0), stroke=full(params.stroke_init),
                     u1=full(0.0), u2=full(0.0), rejected=np.zeros(shape, dtype=np.int64))


class ZoneModel:
    """The step function of one zone for a fixed step ``h`` (s), with precomputed valve maps."""

    def __init__(self, params: ZoneParams, h: float) -> None:
        if not (math.isfinite(h) and 1e-6 <= h <= 1.0):
            raise ValueError(f'control period {h!r} s out of range; allowed: 1e-06 .. 1 s')
        self.params = params
        self.h = float(h)
        self.substeps = int(params.substeps)
        hs = self.h / self.substeps
        self.hs = hs
        p = params
        self._pfcv = (ValveMap.build(p.K_sv, p.omega_n, p.zeta_n, GAMMA * hs),
                      ValveMap.build(p.K_sv, p.omega_n, p.zeta_n, hs))
        self._pprv = (ValveMap.build(p.K_sp, p.omega_m, p.zeta_m, GAMMA * hs),
                      ValveMap.build(p.K_sp, p.omega_m, p.zeta_m, hs))

    def step(self, x: ZoneState, u1: ArrayLike, u2: ArrayLike, ground: Ground,
             t: float) -> ZoneState:
        """Advance from t to t + h with the commands held (non-finite ones rejected)."""
        u1 = np.asarray(u1, dtype=float)
        u2 = np.asarray(u2, dtype=float)
        ok = np.isfinite(u1) & np.isfinite(u2)
        u1h = np.where(ok, saturate(np.where(ok, u1, 0.0)), x.u1)
        u2h = np.where(ok, saturate(np.where(ok, u2, 0.0)), x.u2)
        q1, q1d, P1, P1d, P, v, s = x.q1, x.q1d, x.P1, x.P1d, x.P, x.v, x.stroke
        for k in range(self.substeps):
            tk = t + k * self.hs
            q1, q1d, P1, P1d, P, v, s = self._substep(q1, q1d, P1, P1d, P, v, s,
                                                      u1h, u2h, ground, tk)
        return ZoneState(q1=q1, q1d=q1d, P1=P1, P1d=P1d, P=P, v=v, stroke=s, u1=u1h, u2=u2h,
                         rejected=x.rejected + (~ok).astype(np.int64))

    def _substep(self, q1: Array, q1d: Array, P1: Array, P1d: Array, P: Array, v: Array,
                 s: Array, u1: Array, u2: Array, ground: Ground,
                 t: float) -> tuple[Array, ...]:
        p, h = self.params, self.hs
        c = GAMMA * h
        g1 = p.E / (p.V0 + p.A * s)  # frozen over the step (dV/V per step ~ 1e-8)
        # stage 1 at t + gamma h, stage 2 at t + h; valves exact at both instants
        q1_a, _ = self._pfcv[0].apply(q1, q1d, u1)
        P1_a, _ = self._pprv[0].apply(P1, P1d, u2)
        q1_b, q1d_b = self._pfcv[1].apply(q1, q1d, u1)
        P1_b, P1d_b = self._pprv[1].apply(P1, P1d, u2)
        d0_a = p.F_f + ground.b + ground.delta_f(t + c)
        d0_b = p.F_f + ground.b + ground.delta_f(t + h)
        Pa, va = self._stage(P, v, c, g1, q1_a, P1_a, d0_a, ground.a)
        kP = (Pa - P) / c
        kv = (va - v) / c
        Pb, vb = self._stage(P + (1 - GAMMA) * h * kP, v + (1 - GAMMA) * h * kv, c, g1,
                             q1_b, P1_b, d0_b, ground.a)
        s_new = s + h * ((1 - GAMMA) * va + GAMMA * vb)
        return q1_b, q1d_b, P1_b, P1d_b, Pb, vb, s_new

    def _stage(self, P_r: Array, v_r: Array, c: float, g1: Array, q1: Array, P1: Array,
               d0: Array, a: float) -> tuple[Array, Array]:
        """Solve P = P_r + c g1 (q1+ - q2(P) - A v(P) - Ctp P), v(P) = max(0, ...) exactly.

        v(P) = max(0, (M v_r + c (A P - d0)) / (M + c a)) is implicit Euler of the piston with
        the v >= 0 reaction; F(P) = P - P_r - c g1 (...) is increasing, convex and piecewise
        linear, so Newton from P_r ends on the root after at most a few iterations.
        """
        p = self.params
        q1p = np.maximum(q1, 0.0)  # check valve: the PFCV cannot draw oil from the cylinder
        P1p = np.maximum(P1, 0.0)
        den = p.M + c * a
        alpha = c * p.A / den  # dv/dP while moving
        beta = (p.M * v_r - c * d0) / den
        cg = c * g1
        Pk = np.asarray(P_r, dtype=float)
        for _ in range(8):
            open_ = Pk > P1p
            v_unc = alpha * Pk + beta
            moving = v_unc > 0.0
            q2 = np.where(open_, p.K_r * (Pk - P1p), 0.0)
            vk = np.where(moving, v_unc, 0.0)
            F = Pk - P_r - cg * (q1p - q2 - p.A * vk - p.Ctp * Pk)
            dF = 1.0 + cg * (np.where(open_, p.K_r, 0.0) + np.where(moving, p.A * alpha, 0.0)
                             + p.Ctp)
            step = F / dF
            Pk = Pk - step
            if np.all(np.abs(step) <= 1e-12 * (1.0 + np.abs(Pk))):
                break
        v_new = np.maximum(alpha * Pk + beta, 0.0)
        return Pk, v_new

    def outputs(self, x: ZoneState, ground: Ground, t: float) -> ZoneOutputs:
        """The measured signals at time t (ZoneState message fields)."""
        p = self.params
        P1p = np.maximum(x.P1, 0.0)
        return ZoneOutputs(
            pressure=x.P, speed=x.v, stroke=x.stroke, pfcv_flow=np.maximum(x.q1, 0.0),
            pprv_flow=p.K_r * np.maximum(x.P - P1p, 0.0), pprv_pressure=P1p,
            load_force=p.F_f + ground.a * x.v + ground.b + ground.delta_f(t),
            pfcv_flow_rate=x.q1d, pprv_pressure_rate=x.P1d)
