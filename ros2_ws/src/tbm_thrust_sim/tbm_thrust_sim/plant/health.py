"""Health monitor of the plant: physical invariants checked after every step.

Per zone, after each step (docs/MODEL.md, "Health monitor"):

- every state finite;
- chamber pressure P >= -(p_atm - p_vapour) (gauge: the absolute pressure at or above the
  oil's vapour pressure; below it the oil cavitates and the linear chamber model, which
  lets P fall without limit, is outside its validity), P <= the relief rating
  K_sp + K_sv/K_r (the pressure at which the relief at its full setting passes the PFCV's
  rated flow) and P <= the cylinder's rating P_rated;
- a jack on the ring pushes: its force A P - F_f >= -A p_tol (the model's F_i = A P - F_f
  goes negative below F_f/A, i.e. at P < 0 with F_f = 0: a jack pulling on the ring, which a
  shoe that only bears on the segment cannot do — ``jack-pulls``);
- stroke within [0, s_max] (a jack on the ring; one at its end stop is an event, not this);
- piston speed within the machine's capacity K_sv/A (the PFCV's rated flow into the piston);
- valve states within their ratings: PFCV flow q1 and PPRV setting P1 within
  [-margin, 1 + margin] times K_sv and K_sp;
- the integrator's error: at every published sample the step is repeated as two half steps
  (step doubling); the difference in chamber pressure and stroke must stay within tolerance.

A violation is an event: a ``diagnostic_msgs/DiagnosticArray`` (level ERROR) on
``/diagnostics`` when a kind of violation starts in a zone (at most once per simulated
second), one warning line per kind, and the first violation of each kind (time, zone, value,
limit) in :meth:`HealthMonitor.summary` for ``run.json``. ``strict``: the first violation
raises :class:`HealthViolationError`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numba import njit

from tbm_thrust_control import messages as m
from tbm_thrust_control.kernels.layout import Slots
from tbm_thrust_control.params import BAR, ZoneParams
from tbm_thrust_control.spec import param, validate
from tbm_thrust_sim.plant.machine import MachineModel, MachineState
from tbm_thrust_sim.plant.shield import ShieldModel, ShieldState, ZoneBank
from tbm_thrust_sim.plant.zone import ZoneModel, ZoneState

Sink = Callable[[str, str, dict, int], None]


@dataclasses.dataclass(frozen=True)
class HealthParams:
    """Tolerances of the health monitor (``--set health.<name>=...``)."""

    p_tol: float = param(0.05 * BAR, 'Pa', 0.0, 1e6,
                         'pressure above a rating tolerated, and below F_f/A (a jack pulling '
                         'on the ring; the shield scenarios start with -0.009 bar while the '
                         'first rotation pulls the jacks)')
    p_atm: float = param(101325.0, 'Pa', 0.5e5, 1.1e5,
                         'atmospheric pressure, the zero of the gauge pressures (101325 Pa at '
                         'sea level)')
    p_vapour: float = param(0.0, 'Pa', 0.0, 0.5e5,
                            'absolute pressure at which the oil cavitates: its vapour pressure, '
                            '~0 for a mineral oil (well below 1 kPa); ~0.3 bar flags gaseous '
                            'cavitation (dissolved air coming out of solution) instead')
    valve_margin: float = param(0.1, '1', 0.0, 10.0,
                                'valve outputs may exceed their rating by this fraction (a '
                                'full step overshoots 4.6 % at the default damping 0.7)')
    speed_margin: float = param(0.5, '1', 0.0, 100.0,
                                'piston speed may exceed K_sv/A by this fraction (oil '
                                'expanding out of the chamber adds to the PFCV flow)')
    err_p: float = param(0.05 * BAR, 'Pa', 1e-3, 1e9,
                         'step-doubling estimate of the pressure error per step, absolute')
    err_rel: float = param(1e-3, '1', 0.0, 1.0,
                           'step-doubling estimate of the pressure error, relative to P')
    err_stroke: float = param(1e-6, 'm', 1e-12, 1.0,
                              'step-doubling estimate of the stroke error per step')

    def __post_init__(self) -> None:
        validate(self, 'health.')


class HealthViolationError(RuntimeError):
    """Raised by a strict monitor at the first violation (the CLI exits with status 3)."""

    def __init__(self, entry: dict[str, Any], text: str) -> None:
        super().__init__(text)
        self.entry = entry


# kinds, in bit order: (name, quantity, unit shown, scale to the unit shown)
KINDS = (('non-finite', 'state', '', 1.0),
         ('cavitation', 'chamber pressure', 'bar', BAR),
         ('relief-rating', 'chamber pressure', 'bar', BAR),
         ('cylinder-rating', 'chamber pressure', 'bar', BAR),
         ('stroke-range', 'stroke', 'm', 1.0),
         ('speed-capacity', 'piston speed', 'mm/s', 1e-3),
         ('pfcv-rating', 'PFCV flow', 'L/min', 1e-3 / 60),
         ('pprv-rating', 'PPRV setting', 'bar', BAR),
         ('jack-pulls', 'jack force', 'kN', 1e3),
         ('integrator-error', 'step-doubling pressure error', 'bar', BAR))
INTEGRATOR = len(KINDS) - 1

# columns of the limits array (N, 14)
LIMITS = Slots('', '''
    q1_lo
    q1_hi
    p1_lo
    p1_hi
    p_lo
    p_relief
    p_rated
    v_lo
    v_hi
    s_lo
    s_hi
    p_pull
    area
    f_f
''')
(Q1_LO, Q1_HI, P1_LO, P1_HI, P_LO, P_RELIEF, P_RATED, V_LO, V_HI, S_LO, S_HI, P_PULL, AREA,
 F_F) = LIMITS


def limits(p: ZoneParams, hp: HealthParams) -> np.ndarray:
    """The limits of one zone (columns Q1_LO ... S_HI, P_PULL; AREA and F_F to report the
    jack's force), SI."""
    mq, mv = hp.valve_margin, hp.speed_margin
    v_cap = p.K_sv / p.A
    return LIMITS.pack(q1_lo=-mq * p.K_sv, q1_hi=(1 + mq) * p.K_sv, p1_lo=-mq * p.K_sp,
                       p1_hi=(1 + mq) * p.K_sp, p_lo=-(hp.p_atm - hp.p_vapour),
                       p_relief=p.K_sp + p.K_sv / p.K_r + hp.p_tol, p_rated=p.P_rated + hp.p_tol,
                       v_lo=-(1 + mv) * v_cap, v_hi=(1 + mv) * v_cap, s_lo=0.0, s_hi=p.s_max,
                       p_pull=p.F_f / p.A - hp.p_tol, area=p.A, f_f=p.F_f)


@njit(cache=True)
def _check(q1: np.ndarray, P1: np.ndarray, P: np.ndarray, v: np.ndarray, s: np.ndarray,
           on_ring: np.ndarray, lim: np.ndarray) -> int:
    """Bits (1 << kind index) of the invariants violated by any zone; NaN fails all."""
    bits = 0
    for i in range(P.shape[0]):
        L = lim[i]
        if not (math.isfinite(q1[i]) and math.isfinite(P1[i]) and math.isfinite(P[i])
                and math.isfinite(v[i]) and math.isfinite(s[i])):
            bits |= 1
            continue
        if P[i] < L[4]:
            bits |= 2
        if P[i] > L[5]:
            bits |= 4
        if P[i] > L[6]:
            bits |= 8
        if on_ring[i] > 0.0 and not (L[9] <= s[i] <= L[10]):
            bits |= 16
        if not (L[7] <= v[i] <= L[8]):
            bits |= 32
        if not (L[0] <= q1[i] <= L[1]):
            bits |= 64
        if not (L[2] <= P1[i] <= L[3]):
            bits |= 128
        if on_ring[i] > 0.0 and P[i] < L[11]:
            bits |= 256
    return bits


Arrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(q1, P1, P, v, stroke, on_ring) per zone."""


@njit(cache=True)
def _check_bench(X: np.ndarray, contact: np.ndarray, lim: np.ndarray) -> int:
    """:func:`_check` on bench states X (n, 7) = (q1, q1', P1, P1', P, v, stroke)."""
    return _check(X[:, 0], X[:, 2], X[:, 4], X[:, 5], X[:, 6], contact, lim)


def _detail(kind: int, i: int, arrays: Arrays, lim: np.ndarray) -> tuple[float, float] | None:
    """(value, limit) of violation ``kind`` in zone i, or None if zone i is fine."""
    q1, P1, P, v, s, _ = arrays
    L = lim[i]
    pairs: dict[int, list[tuple[float, float, float]]] = {
        0: [(x, 0.0, 0.0) for x in (q1[i], P1[i], P[i], v[i], s[i])],
        1: [(P[i], L[P_LO], math.inf)], 2: [(P[i], -math.inf, L[P_RELIEF])],
        3: [(P[i], -math.inf, L[P_RATED])], 4: [(s[i], L[S_LO], L[S_HI])],
        5: [(v[i], L[V_LO], L[V_HI])], 6: [(q1[i], L[Q1_LO], L[Q1_HI])],
        7: [(P1[i], L[P1_LO], L[P1_HI])]}
    if kind == 8:  # the jack's force against -A p_tol, on the ring only
        if not (arrays[5][i] > 0.0 and P[i] < L[P_PULL]):
            return None
        return (float(L[AREA] * P[i] - L[F_F]), float(L[AREA] * L[P_PULL] - L[F_F]))
    for x, lo, hi in pairs[kind]:
        if kind == 0:
            if not math.isfinite(x):
                return float(x), math.nan
        elif x < lo:
            return float(x), float(lo)
        elif x > hi:
            return float(x), float(hi)
    return None


def _half_model(model: Any) -> Any:
    """The same plant at half the control period (for step doubling)."""
    if isinstance(model, ShieldModel):
        model = model.machine
    if isinstance(model, ZoneBank):
        model = model.model
    if isinstance(model, ZoneModel):
        return ZoneModel(model.members, model.h / 2)
    if isinstance(model, MachineModel):
        return MachineModel(model.params, [tuple(r) for r in model.geo[:, :2]],
                            list(model.geo[:, 2]), model.h / 2, model.body, model.mode,
                            bool(model.body_vec[10] > 0.0))
    raise TypeError(f'no health monitor for {type(model).__name__}')


def _warn_stderr(text: str) -> None:
    print(f'tbm-sim: warning: {text}', file=sys.stderr)


class HealthMonitor:
    """Checks a plant (ZoneModel, ZoneBank or ShieldModel) after every step.

    ``zone_ids``: the zone id of each zone of the model (the runner's zone bench is one zone
    with the id of ``run.zone_id``). ``warn``: one line per first violation of a kind
    (default: stderr). ``strict``: raise :class:`HealthViolationError` at the first violation.
    """

    def __init__(self, model: Any, zone_ids: Sequence[int], sink: Sink, *,
                 params: HealthParams | None = None,
                 warn: Callable[[str], None] | None = _warn_stderr,
                 strict: bool = False) -> None:
        self.model = model
        self.hp = params or HealthParams()
        zp = (model.zone_params if isinstance(model, (ShieldModel, ZoneBank))
              else model.members)
        self.lim = np.stack([limits(p, self.hp) for p in zp])
        self.zone_ids = list(zone_ids)
        self.sink, self.warn, self.strict = sink, warn, strict
        self.half = _half_model(model)
        self.h = 2.0 * self.half.h
        self.first: dict[str, dict[str, Any]] = {}
        self.counts: dict[str, int] = {}
        self.kinds_by_zone: dict[int, set[str]] = {}
        """The kinds of violation each zone id had (a Monte Carlo batch: each member's)."""
        self._active: set[tuple[int, int]] = set()
        self._last_diag: dict[tuple[int, int], float] = {}
        self.t_checked = 0.0
        self.max_error = 0.0
        self.last: Any = None
        self._rejected_seen: np.ndarray | None = None
        """The state after the last step checked (where an interrupted run stopped)."""

    # -- the state as per-zone arrays -------------------------------------------------------

    def _arrays(self, x: Any) -> Arrays:
        """(q1, P1, P, v, stroke, on_ring) per zone of state x."""
        if isinstance(x, ShieldState):
            x = x.machine
        if isinstance(x, MachineState):
            mx = self.model.machine if isinstance(self.model, ShieldModel) else self.model
            Z = x.Z
            return (Z[:, 0], Z[:, 2], Z[:, 4], mx.jack_speeds(x), mx.extension(x.S),
                    x.contact)
        X = np.atleast_2d(x.x)
        return (X[:, 0], X[:, 2], X[:, 4], X[:, 5], X[:, 6],
                np.asarray(x.contact, dtype=float).reshape(-1))

    # -- the check --------------------------------------------------------------------------

    def after_step(self, t: float, before: Any, after: Any, u1: Any, u2: Any, grounds: Any,
                   moments: tuple[float, float] | None = None,
                   estimate: bool = False) -> None:
        """Check the state ``after`` the step from t to t + h (s) that started at ``before``
        with commands u1, u2 and ``grounds``; with ``estimate`` also the integrator's error
        (the step repeated as two half steps)."""
        t_end = t + self.h
        self.t_checked = t_end
        self.last = after
        self.note_rejected(t_end, _rejected_of(after))
        if isinstance(after, ZoneState):  # the bench's hot path: one compiled call
            X = after.x
            bits = _check_bench(X if X.ndim == 2 else X.reshape(1, 7),
                                after.contact.reshape(-1), self.lim)
            if not bits and estimate and X.ndim == 1:
                self._estimate_bench(t, before, after, u1, u2, grounds)
                return
            if not (bits or estimate):
                return
        arrays = self._arrays(after)
        if not isinstance(after, ZoneState):
            bits = _check(arrays[0], arrays[1], arrays[2], arrays[3], arrays[4], arrays[5],
                          self.lim)
        if bits:
            self._report(t_end, bits, arrays)
        if estimate:
            self._estimate(t, before, after, u1, u2, grounds, moments, arrays)

    def _estimate_bench(self, t: float, before: ZoneState, after: ZoneState, u1: Any,
                        u2: Any, ground: Any) -> None:
        """:meth:`_estimate` for one bench zone, in floats (the runner's hot path)."""
        hh = self.half.h
        fine = self.half.step(self.half.step(before, u1, u2, ground, t), u1, u2, ground,
                              t + hh).x
        x = after.x
        P = float(x[4])
        err_p = abs(P - float(fine[4]))
        err_s = abs(float(x[6]) - float(fine[6]))
        if err_p == err_p:  # not NaN
            self.max_error = max(self.max_error, err_p)
        tol_p = self.hp.err_p + self.hp.err_rel * abs(P)
        if not (err_p <= tol_p and err_s <= self.hp.err_stroke):
            self._estimate(t, before, after, u1, u2, ground, None, self._arrays(after))

    def _estimate(self, t: float, before: Any, after: Any, u1: Any, u2: Any, grounds: Any,
                  moments: tuple[float, float] | None, arrays: Arrays) -> None:
        hh = self.half.h
        if isinstance(before, ShieldState):  # the bore as the step left it (compiled: same)
            self.half.set_bore(*self.model.machine.bore)
            mid, _ = self.half.step(before.machine, u1, u2, grounds, t, moments)
            fine, _ = self.half.step(mid, u1, u2, grounds, t + hh, moments)
        else:
            mid = self.half.step(before, u1, u2, grounds, t)
            fine = self.half.step(mid, u1, u2, grounds, t + hh)
        fP, fs = self._arrays(fine)[2::2][:2]
        P, s = arrays[2], arrays[4]
        err_p = np.abs(P - fP)
        err_s = np.abs(s - fs)
        tol_p = self.hp.err_p + self.hp.err_rel * np.abs(P)
        bad = ~((err_p <= tol_p) & (err_s <= self.hp.err_stroke))
        finite = np.isfinite(err_p)
        if finite.any():
            self.max_error = max(self.max_error, float(np.max(err_p[finite])))
        for i in np.flatnonzero(bad):  # every zone (every member of a batch) on its own
            if err_p[i] > tol_p[i] or not math.isfinite(float(err_p[i])):
                value, limit = float(err_p[i]), float(tol_p[i])
            else:  # the stroke's estimate, shown in the pressure's unit scale
                value, limit = float(err_s[i]), self.hp.err_stroke
            self._violation(t + self.h, INTEGRATOR, int(i), value, limit,
                            stroke=not err_p[i] > tol_p[i])

    def _report(self, t: float, bits: int, arrays: Arrays) -> None:
        for kind in range(INTEGRATOR):
            if not bits & (1 << kind):
                for i in range(len(self.zone_ids)):
                    self._active.discard((kind, i))
                continue
            for i in range(len(self.zone_ids)):
                d = _detail(kind, i, arrays, self.lim)
                if d is None:
                    self._active.discard((kind, i))
                else:
                    self._violation(t, kind, i, d[0], d[1])

    def note_rejected(self, t: float, totals: np.ndarray) -> None:
        """The plant's counts of rejected (non-finite) valve commands per zone at time t
        (cumulative; a controller that diverged to NaN/inf): each new one is a violation
        ``non-finite-command`` (the plant holds the last valid command, so its state alone
        would not show it)."""
        seen = self._rejected_seen
        if seen is None:  # the common case, every step: none so far (checked cheaply)
            few = totals.tolist() if totals.size <= 8 else None
            if not (totals.any() if few is None else any(few) if isinstance(few, list)
                    else few):
                return
        tot = np.asarray(totals, dtype=float).reshape(-1)
        if seen is None or seen.shape != tot.shape:
            seen = self._rejected_seen = np.zeros_like(tot)
        new = tot - seen
        if not (new > 0.0).any():
            return
        self._rejected_seen = tot.copy()
        for i in np.flatnonzero(new > 0.0):
            self.counts[REJECTED[0]] = self.counts.get(REJECTED[0], 0) + int(new[i]) - 1
            self._violation(t, -1, int(i), float(tot[i]), 0.0, named=REJECTED)

    def _violation(self, t: float, kind: int, i: int, value: float, limit: float,
                   stroke: bool = False,
                   named: tuple[str, str, str, float] | None = None) -> None:
        name, quantity, unit, scale = named or KINDS[kind]
        if stroke:
            quantity, unit, scale = 'step-doubling stroke error', 'm', 1.0
        zid = self.zone_ids[i]
        self.counts[name] = self.counts.get(name, 0) + 1
        self.kinds_by_zone.setdefault(zid, set()).add(name)
        key = (kind, i)
        onset = key not in self._active
        self._active.add(key)
        entry = {'kind': name, 't': t, 'zone': zid, 'value': value, 'limit': limit,
                 'unit': 'm' if stroke or unit == 'm' else _SI[unit]}
        side = 'below' if value < limit else 'above'
        text = (f't = {t:.6g} s, zone {zid}: {quantity} {value / scale:.6g} {unit} '
                + (f'{side} the limit {limit / scale:.6g} {unit} ' if math.isfinite(limit)
                   else '') + f'({name})').replace('  ', ' ')
        if named is REJECTED:
            text = f't = {t:.6g} s, zone {zid}: {quantity} ({name})'
        first = name not in self.first
        if first:
            self.first[name] = entry
            if self.warn is not None:
                self.warn(text + '; the run is outside the model' +
                          ('' if self.strict else ', continuing'))
        if onset and t - self._last_diag.get(key, -math.inf) >= 1.0:
            self._last_diag[key] = t
            stamp = round(t * 1e9)
            values = {'kind': name, 'value': f'{value:.9g}', 'limit': f'{limit:.9g}',
                      'unit': str(entry['unit'])}
            self.sink(m.DIAGNOSTICS, m.DIAGNOSTIC_ARRAY, m.diagnostic_array(
                stamp, [(m.DIAG_ERROR, f'tbm/zone_{zid}/health', text, values)]), stamp)
        if self.strict and first:
            raise HealthViolationError(entry, text)

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the first violation of each kind, how many steps each kind had, the
        largest step-doubling pressure error seen (Pa)."""
        return {'violations': list(self.first.values()), 'violation_steps': dict(self.counts),
                'max_integrator_error_pa': self.max_error}


REJECTED = ('non-finite-command', 'a valve command not finite: the controller diverged (the '
            'plant rejects such a command and holds the last valid one)', '', 1.0)
"""The violation kind of a controller whose commands the plant rejected (not a state bit)."""


def _rejected_of(x: Any) -> Any:
    """The per-zone counts of rejected commands of a ZoneState, MachineState or ShieldState."""
    return x.machine.rejected if isinstance(x, ShieldState) else x.rejected


_SI = {'': '', 'bar': 'Pa', 'm': 'm', 'mm/s': 'm/s', 'L/min': 'm^3/s', 'kN': 'N'}
