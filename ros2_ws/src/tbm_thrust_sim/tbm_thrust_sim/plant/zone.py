"""One thrust zone on the test bench of seed 000 (§2.2): PFCV + PPRV + rodless chamber +
cylinder + stratigraphic load. The bench is the machine of :mod:`tbm_thrust_sim.plant.machine` with
one zone on the axis and no rotation, stepped by the same compiled kernel.

Model (SI; docs/MODEL.md):

    PFCV    q1'' = omega_n^2 (K_sv u1 - q1) - 2 zeta_n omega_n q1'          (eq. 1)
    PPRV    P1'' = omega_m^2 (K_sp u2 - P1) - 2 zeta_m omega_m P1'          (eq. 7)
    relief  q2 = K_r max(P - P1, 0)                  (flow only while P > P1)
    chamber (V/E) P' = q1+ - q2 - A v - Ctp P,  V = V_dead + A s           (eqs. 3-4)
    piston  0 = P A - d,  d = F_f + a v + b + dF(t),  v >= 0     (eqs. 5-6, 58; M/a -> 0)
    stroke' = v,  s in [0, s_max]

The piston's force balance is taken in its quasi-static limit: M/a = 0.29 ms is a fraction of
the control period, and integrating that mode is what made the former SDIRK ring
(machine.py). At v = 0 a static reaction holds the piston while P A < d. Every function here
accepts floats or numpy arrays with a leading batch axis.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant import machine_kernel as kernel
from tbm_thrust_sim.plant.machine import body_pack, valve_pack, zone_pack
from tbm_thrust_sim.plant.valves import U_MAX, U_MIN

Array = np.ndarray
Num = float | np.ndarray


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

    @functools.cached_property
    def vector(self) -> Array:
        """(a, b, amplitude, frequency, phase), as the compiled kernel takes it."""
        return np.array([self.a, self.b, self.df_amplitude, self.df_frequency,
                         self.df_phase])

    def delta_f(self, t: ArrayLike) -> Array:
        """External disturbance dF(t), N."""
        return self.df_amplitude * np.sin(2 * np.pi * self.df_frequency * np.asarray(t)
                                          + self.df_phase)


def _ground_vector(ground: Ground | Sequence[Ground]) -> Array:
    if not isinstance(ground, Ground):
        raise TypeError('a single run takes one Ground')
    return ground.vector


@dataclasses.dataclass(frozen=True)
class ZoneState:
    """Integrator state of one zone, or of a batch (leading axis).

    ``x[..., :]`` = (q1, q1', P1, P1', P, v, stroke): PFCV flow (m^3/s) and its rate
    (m^3/s^2), PPRV setting (Pa) and its rate (Pa/s), chamber pressure (Pa), speed (m/s),
    stroke (m). u1, u2: valve commands held since the last valid command (1); rejected: count
    of non-finite commands ignored; contact (.., 1): 1 until the stroke end is reached;
    events: machine_kernel EVENT_* bits raised so far.
    """

    x: Array
    u1: Array
    u2: Array
    rejected: Array
    contact: Array
    events: Array

    q1 = property(lambda self: self.x[..., 0], doc='PFCV flow q1, m^3/s')
    q1d = property(lambda self: self.x[..., 1], doc='dq1/dt, m^3/s^2')
    P1 = property(lambda self: self.x[..., 2], doc='PPRV setting P1, Pa')
    P1d = property(lambda self: self.x[..., 3], doc='dP1/dt, Pa/s')
    P = property(lambda self: self.x[..., 4], doc='chamber pressure P, Pa')
    v = property(lambda self: self.x[..., 5], doc='speed v, m/s')
    stroke = property(lambda self: self.x[..., 6], doc='stroke, m')

    @classmethod
    def of(cls, q1: ArrayLike, q1d: ArrayLike, P1: ArrayLike, P1d: ArrayLike, P: ArrayLike,
           v: ArrayLike, stroke: ArrayLike, u1: ArrayLike = 0.0, u2: ArrayLike = 0.0,
           rejected: ArrayLike = 0) -> ZoneState:
        """A state from named components (broadcast to a common shape)."""
        x = np.stack(np.broadcast_arrays(*(np.asarray(c, dtype=float)
                                           for c in (q1, q1d, P1, P1d, P, v, stroke))), axis=-1)
        shape = x.shape[:-1]
        return cls(x=x, u1=np.broadcast_to(np.asarray(u1, dtype=float), shape).copy(),
                   u2=np.broadcast_to(np.asarray(u2, dtype=float), shape).copy(),
                   rejected=np.broadcast_to(np.asarray(rejected, dtype=np.int64), shape).copy(),
                   contact=np.ones((*shape, 1)), events=np.zeros(shape, dtype=np.int64))


@dataclasses.dataclass(frozen=True)
class ZoneOutputs:
    """What the plant measures and publishes (the fields of tbm_thrust_msgs/ZoneState), SI.

    Floats for one run, arrays for a batch.
    """

    pressure: Num
    speed: Num
    stroke: Num
    pfcv_flow: Num
    pprv_flow: Num
    pprv_pressure: Num
    load_force: Num
    pfcv_flow_rate: Num
    pprv_pressure_rate: Num
    rejected_commands: Num = 0


class BatchGround:
    """Per-member grounds seen as one: a and b as arrays, dF(t) per member (batch outputs)."""

    def __init__(self, grounds: Sequence[Ground]) -> None:
        self.a = np.array([g.a for g in grounds])
        self.b = np.array([g.b for g in grounds])
        self._grounds = grounds

    def delta_f(self, t: float) -> Array:
        """dF_i(t) of each member, N."""
        return np.array([float(g.delta_f(t)) for g in self._grounds])


def member_outputs(y: ZoneOutputs, i: int) -> ZoneOutputs:
    """Batch member i of batch outputs, as floats."""
    values: dict[str, Num] = {name: float(getattr(y, name)[i]) for name in _OUTPUT_FIELDS}
    values['rejected_commands'] = int(np.asarray(y.rejected_commands)[i])
    return ZoneOutputs(**values)


_OUTPUT_FIELDS = tuple(f.name for f in dataclasses.fields(ZoneOutputs))


def initial_state(params: ZoneParams, batch: int | None = None,
                  stroke: float = 1.2) -> ZoneState:
    """Zone at rest: valves closed, P = P_init, v = 0, at ``params.initial_stroke(stroke)``."""
    shape = () if batch is None else (batch,)
    s0 = params.initial_stroke(stroke)
    x = ZoneState.of(*(np.zeros(shape),) * 4, np.full(shape, params.P_init), np.zeros(shape),
                     np.full(shape, s0))
    x.contact[...] = 1.0 if s0 < params.s_max else 0.0
    return x


_GEO = np.zeros((1, 3))
_BODY = body_pack(None, False, 0)
_NO_MOMENT = np.zeros(2)


class ZoneModel:
    """The step function of one zone for a fixed step ``h`` (s), with precomputed valve maps.

    ``params`` may be a sequence (one per batch member, same ``substeps``) for a batch whose
    members differ in their parameters (Monte Carlo).
    """

    def __init__(self, params: ZoneParams | Sequence[ZoneParams], h: float) -> None:
        if not (math.isfinite(h) and 1e-6 <= h <= 1.0):
            raise ValueError(f'control period {h!r} s out of range; allowed: 1e-06 .. 1 s')
        plist = [params] if isinstance(params, ZoneParams) else list(params)
        if len({p.substeps for p in plist}) != 1:
            raise ValueError('all batch members must have the same plant.substeps')
        self.params = plist[0]
        self.members = plist
        self.h = float(h)
        self.substeps = int(self.params.substeps)
        self.hs = self.h / self.substeps
        self._zp = np.stack([zone_pack(p)[None, :] for p in plist])
        self._maps = np.stack([valve_pack(p, self.hs)[None, :] for p in plist])
        self._batch_cache: dict[int, tuple[Array, Array]] = {}
        self._ground_key: tuple[object, Array] | None = None
        self._K_r = self._zp[:, 0, 5] if len(plist) > 1 else self._zp[0, 0, 5]
        self._F_f = self._zp[:, 0, 4] if len(plist) > 1 else self._zp[0, 0, 4]
        self._s_max = self._zp[:, 0, 6] if len(plist) > 1 else self._zp[0, 0, 6]

    def step(self, x: ZoneState, u1: ArrayLike, u2: ArrayLike,
             ground: Ground | Sequence[Ground], t: float) -> ZoneState:
        """Advance from t to t + h with the commands held (non-finite ones rejected)."""
        if x.x.ndim == 1:
            return self._step_single(x, float(u1), float(u2),  # type: ignore[arg-type]
                                     _ground_vector(ground), t)
        n = x.x.shape[0]
        if len(self.members) not in (1, n):
            raise ValueError(f'batch of {n} runs but {len(self.members)} parameter sets')
        u1a = np.broadcast_to(np.asarray(u1, dtype=float), (n,))
        u2a = np.broadcast_to(np.asarray(u2, dtype=float), (n,))
        X, u1h, u2h, rej = x.x.copy(), x.u1.copy(), x.u2.copy(), x.rejected.copy()
        contact, events = x.contact.copy(), x.events.copy()
        kernel.advance_zone_batch(X, contact, u1a, u2a, u1h, u2h, rej, events, t, self.hs,
                                  self.substeps, *self._batch_arrays(n),
                                  self._ground_matrix(ground, n), _GEO, _BODY, _NO_MOMENT)
        return ZoneState(x=X, u1=u1h, u2=u2h, rejected=rej, contact=contact, events=events)

    def _batch_arrays(self, n: int) -> tuple[Array, Array]:
        """(ZP, MAPS) with one row per member (cached per batch size)."""
        cached = self._batch_cache.get(n)
        if cached is None:
            cached = (np.ascontiguousarray(np.broadcast_to(self._zp, (n, 1, 7))),
                      np.ascontiguousarray(np.broadcast_to(self._maps, (n, 1, 24))))
            self._batch_cache[n] = cached
        return cached

    def _ground_matrix(self, ground: Ground | Sequence[Ground], n: int) -> Array:
        """Ground rows (n, 1, 5) for the kernel, cached for the last ground(s) seen."""
        if self._ground_key is not None and self._ground_key[0] is ground:
            return self._ground_key[1]
        gv = (np.broadcast_to(_ground_vector(ground), (n, 5)) if isinstance(ground, Ground)
              else np.stack([_ground_vector(g) for g in ground]))
        gm = np.ascontiguousarray(gv[:, None, :])
        self._ground_key = (ground, gm)
        return gm

    def _step_single(self, x: ZoneState, u1: float, u2: float, gv: Array,
                     t: float) -> ZoneState:
        ok = math.isfinite(u1) and math.isfinite(u2)
        if ok:
            u1 = min(max(u1, U_MIN), U_MAX)
            u2 = min(max(u2, U_MIN), U_MAX)
        else:
            u1, u2 = float(x.u1), float(x.u2)
        X = x.x.copy()
        contact = x.contact.copy()
        ev = kernel.advance_zone(X, contact, u1, u2, t, self.hs, self.substeps, self._zp[0],
                                 self._maps[0], gv[None, :], _GEO, _BODY, _NO_MOMENT)
        return ZoneState(x=X, u1=np.array(u1), u2=np.array(u2),
                         rejected=x.rejected + (0 if ok else 1), contact=contact,
                         events=x.events | ev)

    def outputs(self, x: ZoneState, ground: Ground | BatchGround, t: float,
                member: int = 0) -> ZoneOutputs:
        """The measured signals at time t (ZoneState message fields); ``member``: which
        parameter set a single state belongs to when the model holds several."""
        if x.x.ndim == 1:  # one run: plain floats (the runner's hot path)
            q1, q1d, P1, P1d, P, v, s = (float(c) for c in x.x)
            P1f = max(P1, 0.0)
            zp = self._zp[member, 0]
            return ZoneOutputs(pressure=P, speed=v, stroke=min(max(s, 0.0), float(zp[6])),
                               pfcv_flow=max(q1, 0.0),
                               pprv_flow=float(zp[5]) * max(P - P1f, 0.0),
                               pprv_pressure=P1f,
                               load_force=float(zp[4]) + ground.a * v + ground.b
                               + float(ground.delta_f(t)),
                               pfcv_flow_rate=q1d, pprv_pressure_rate=P1d,
                               rejected_commands=int(x.rejected))
        P1p = np.maximum(x.P1, 0.0)
        return ZoneOutputs(
            pressure=x.P, speed=x.v, stroke=np.clip(x.stroke, 0.0, self._s_max),
            pfcv_flow=np.maximum(x.q1, 0.0),
            pprv_flow=self._K_r * np.maximum(x.P - P1p, 0.0), pprv_pressure=P1p,
            load_force=self._F_f + ground.a * x.v + ground.b + ground.delta_f(t),
            pfcv_flow_rate=x.q1d, pprv_pressure_rate=x.P1d, rejected_commands=x.rejected)
