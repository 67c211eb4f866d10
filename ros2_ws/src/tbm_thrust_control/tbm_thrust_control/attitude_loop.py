"""The attitude controller's side of one step of the machine's loop, shared by the embedded
runner (``tbm_thrust_sim.running.shield_runner.simulate_shield``) and the ROS attitude controller
node:
the moments from the controller, the allocation's view of the zones (advance observer and
per-zone load estimates from the zones' sensors) and the allocation to zone set points
(docs/CONTROL.md, "The machine's cascade").

Here, in the controller package, so that the nodes need neither the simulator nor its runner.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numba import types as nb_types

from tbm_thrust_control.allocation import Allocation, AllocationParams, ZoneLoad, allocation_of
from tbm_thrust_control.attitude_params import AttitudeParams
from tbm_thrust_control.base import ControllerStatus, ZoneSensorsData, ZoneSetpointData
from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion, FusionParams
from tbm_thrust_control.estimators.zone_estimation import alpha_beta_gains
from tbm_thrust_control.kernels import allocation_kernel as alk
from tbm_thrust_control.kernels import attitude_kernel as ak
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError, param, validate, with_overrides

N_ZONES = 4
"""Thrust zones of the machine: 0 top, 1 right, 2 bottom, 3 left (tbm_thrust_sim.plant.shield)."""


@dataclasses.dataclass(frozen=True)
class LoadEstimateParams:
    """The allocation's load model per zone: a known, b estimated from the zone's force."""

    a_nominal: float = param(2.0e8, 'N/(m/s)', 1e3, 1e12,
                             'stratigraphic coefficient the allocation assumes')
    b_initial: float = param(100e3, 'N', 0.0, 1e9, 'initial estimate of the constant load b')
    tau: float = param(5.0, 's', 1e-3, 1e5, 'low-pass time constant of the b estimate')
    advance_observer_bandwidth: float = param(
        0.0, 'rad/s', 0.0, 1e5,
        'observer on the mean measured stroke for the advance (0: deadbeat, backward '
        'difference)')

    def __post_init__(self) -> None:
        validate(self, 'allocation.')


def _estimator_cfg(p: LoadEstimateParams, area: float, dt: float) -> np.ndarray:
    """The estimator kernels' parameters (kernels.allocation_kernel EST_*)."""
    alpha, beta = alpha_beta_gains(p.advance_observer_bandwidth, dt)
    return alk.EST.pack(dt=dt, k=dt / (p.tau + dt), a=p.a_nominal, area=area, alpha=alpha,
                        beta=beta)


class LoadEstimator:
    """b_hat' = (P A - a v - b_hat)/tau while the machine advances (v > 0; the zone's relief
    may be open: on the machine the zones run in pressure control). The step is
    :func:`tbm_thrust_control.kernels.allocation_kernel.load_update` on ``st[slot]``
    (``st``: the estimator state of an AllocationEstimator, or its own)."""

    def __init__(self, p: LoadEstimateParams, area: float, dt: float,
                 st: np.ndarray | None = None, slot: int = 0) -> None:
        self.p, self.area, self.k = p, area, dt / (p.tau + dt)
        self.cfg = _estimator_cfg(p, area, dt)
        self.st = np.zeros(1) if st is None else st
        self.slot = slot
        self.b_hat = p.b_initial

    @property
    def b_hat(self) -> float:
        """The load estimate b (N)."""
        return float(self.st[self.slot])

    @b_hat.setter
    def b_hat(self, value: float) -> None:
        self.st[self.slot] = value

    def update(self, pressure: float, speed: float) -> ZoneLoad:
        """The load model after this sample (a nominal, b estimated)."""
        alk.load_update(self.cfg, self.st, self.slot, pressure, speed)
        return ZoneLoad(a=self.p.a_nominal, b=self.b_hat)


class AllocationEstimator:
    """The allocation's view of the four zones from their sensors: the advance from the mean
    measured stroke (the rotation's shares cancel for a symmetric ring) through an
    alpha-beta observer, and each zone's load estimate. State and parameters in the
    kernels' arrays ``st`` and ``cfg`` (:func:`tbm_thrust_control.kernels.allocation_kernel.
    estimate`); ``loads`` are views of the same state."""

    def __init__(self, p: LoadEstimateParams, area: float, dt: float, n_zones: int) -> None:
        self.p = p
        self.cfg = _estimator_cfg(p, area, dt)
        self.st = np.zeros(alk.ES_B + n_zones)
        self.loads = [LoadEstimator(p, area, dt, self.st, alk.ES_B + i) for i in range(n_zones)]
        self._out = np.empty(alk.OUT_N)
        self._pressures, self._strokes = np.empty(n_zones), np.empty(n_zones)

    def _readings(self, zones: Sequence[ZoneSensorsData]) -> tuple[np.ndarray, np.ndarray]:
        """The zones' (pressures, strokes) in the estimator's input arrays."""
        pressures, strokes = self._pressures, self._strokes
        if len(zones) != pressures.size:
            raise ValueError(f'{pressures.size} zones\' readings needed, got {len(zones)}')
        for i, z in enumerate(zones):
            pressures[i], strokes[i] = z.pressure, z.stroke
        return pressures, strokes

    @property
    def speed(self) -> float:
        """The advance estimate of the last update (m/s)."""
        return float(self.st[alk.ES_RATE])

    def update(self, zones: Sequence[ZoneSensorsData]) -> list[ZoneLoad]:
        """Load models of the zones after this sample."""
        alk.estimate(self.cfg, self.st, *self._readings(zones))
        a = self.p.a_nominal
        return [ZoneLoad(a=a, b=b) for b in self.st[alk.ES_B:].tolist()]

    def allocate(self, m_pitch: float, m_yaw: float, speed: float,
                 zones: Sequence[ZoneSensorsData], alloc_p: AllocationParams) -> Allocation:
        """:meth:`update`, then :func:`allocate` of the moments (N m) at the advance speed
        set point ``speed`` (m/s), in one kernel call (four zones)."""
        out = self._out
        alk.estimate_allocate(self.cfg, self.st, alloc_p.cfg, *self._readings(zones),
                              m_pitch, m_yaw, speed, out)
        return allocation_of(out, speed)


@dataclasses.dataclass(frozen=True)
class AttitudeStepResult:
    """One step of the attitude controller: moment demands (N m), the four zones' set
    points (None in the ideal-moment mode), the ControllerState content and the attitude the
    law was given (rad: the fused estimate, or the guidance reading without one)."""

    moments: tuple[float, float]
    setpoints: list[ZoneSetpointData] | None
    status: ControllerStatus
    attitude: tuple[float, float] = (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class AttitudeReadings:
    """What the attitude side reads besides the zones' sensors: the guidance system's fix
    (pitch, yaw, rad; its age, s; whether it is new this step) and the inclinometer's pitch
    (rad; whether it is new this step; NaN where none is fitted)."""

    pitch: float
    yaw: float
    age: float = 0.0
    fresh: bool = True
    inclinometer: float = math.nan
    inclinometer_fresh: bool = False


def bearing_flags(zones: Sequence[ZoneSensorsData], p: FusionParams) -> np.ndarray:
    """1.0 where a zone's jack is taken as bearing on the ring, from its readings: pressurised
    (above ``fusion.bearing_pressure``) and short of its end stop (``fusion.stroke_max``
    less ``fusion.stroke_margin``, where the shoe lifts off)."""
    limit = p.stroke_max - p.stroke_margin
    return np.array([1.0 if (z.pressure > p.bearing_pressure and z.stroke < limit) else 0.0
                     for z in zones])


def attitude_step(att_ctrl: Any, estimator: AllocationEstimator | None,
                  alloc_p: AllocationParams, speed: float, t: float, pitch_d: float,
                  yaw_d: float, pitch: float, yaw: float,
                  zones: Sequence[ZoneSensorsData] | None,
                  fusion: AttitudeFusion | None = None,
                  readings: AttitudeReadings | None = None) -> AttitudeStepResult:
    """The attitude-controller part of one step of
    :func:`tbm_thrust_sim.running.shield_runner.simulate_shield`, in its order: with a
    ``fusion`` estimator the attitude from the zones' strokes and the guidance fix
    (``readings``: its age and freshness, the inclinometer), else the guidance system's
    pitch and yaw (rad) as they are; moments from the controller given that attitude; in
    the zones mode (``estimator`` given) the load estimates from the four zones' sensor
    readings and the allocation to zone set points. The ControllerState estimates are the
    controller's followed by the two moments, as the embedded runner writes them.

    The embedded loop and the ROS attitude controller node both call this, so the two paths
    share it by construction.
    """
    if fusion is not None:
        if zones is None or readings is None:
            raise ValueError('the fused attitude needs the four zones\' sensor readings and '
                             'the guidance reading with its age and freshness')
        r = readings
        pitch, yaw = fusion.step(
            [z.stroke for z in zones], bearing_flags(zones, fusion.params), r.pitch, r.yaw,
            r.age, r.fresh, r.inclinometer, r.inclinometer_fresh)
        hold = getattr(getattr(att_ctrl, 'active', att_ctrl), 'hold_internal_model', None)
        if hold is not None:  # the internal model waits for every jack on the ring
            hold(not fusion.all_jacks())
        if not fusion.has_fix():  # no fix yet: b unknown, the law sees no error
            pitch, yaw = pitch_d, yaw_d
    moments = att_ctrl.update(t, pitch_d, yaw_d, pitch, yaw)
    saturated = False
    setpoints = None
    if estimator is not None:
        if zones is None:
            raise ValueError('the zones mode needs the four zones\' sensor readings')
        alloc = estimator.allocate(moments[0], moments[1], speed, zones, alloc_p)
        setpoints = [ZoneSetpointData(speed=v, pressure=p)
                     for v, p in zip(alloc.speeds, alloc.pressures, strict=True)]
        saturated = any(alloc.saturated)
    st = att_ctrl.status()
    status = ControllerStatus(sliding_surface=st.sliding_surface,
                              estimates=(*st.estimates, *moments), saturated=saturated)
    return AttitudeStepResult(moments=(float(moments[0]), float(moments[1])),
                              setpoints=setpoints, status=status,
                              attitude=(float(pitch), float(yaw)))


def observer_rates(att_ctrl: Any) -> tuple[float, float]:
    """The attitude controller's rate estimates (pitch, yaw; rad/s) of its last step: those
    of its observers (MeasuredAttitudeController; a switching wrapper's active one)."""
    ctrl = getattr(att_ctrl, 'active', att_ctrl)
    observers = getattr(ctrl, 'observers', None)
    if observers is None:
        return math.nan, math.nan
    return float(observers[0].rate), float(observers[1].rate)


def load_kernels() -> None:
    """Compile, or load from numba's cache, the kernels the attitude side's classes call,
    for the argument types they pass (C-contiguous float64 arrays, floats, int slots), so
    that neither the first step nor a hand-over waits for it (a node at its start: ~4 s
    with an empty cache, ~0.2 s from the cache)."""
    arr, f, i = nb_types.float64[::1], nb_types.float64, nb_types.int64
    ak.measured_step.compile((arr, arr, arr, arr, f, f, f, f))
    for law in (ak.smc_step, ak.pid_step):  # a hand-over's probes call the law directly
        law.compile((arr, arr, f, f, f, f, f, f))
    ak.observe.compile((arr, arr, i, f))
    ak.internal_model.compile((arr, arr, i, f))
    alk.estimate_allocate.compile((arr, arr, arr, arr, arr, f, f, f, arr))
    alk.estimate.compile((arr, arr, arr, arr))
    alk.allocate.compile((arr, arr, arr, f, f, f, arr))
    alk.load_update.compile((arr, arr, i, f, f))


DERIVED = {'r_z': 'attitude.r_z', 'area': 'nominal.A'}
"""AllocationParams fields taken from the machine (``--set`` the source named instead): not
``allocation.*`` parameters (refused, and not listed)."""


def allocation_params(overrides: Mapping[str, float], attitude: AttitudeParams,
                      plant: ZoneParams) -> tuple[AllocationParams, LoadEstimateParams]:
    """Validated allocation settings (``--set allocation.<name>``); geometry from the plant."""
    est_names = {f.name for f in dataclasses.fields(LoadEstimateParams)}
    alloc_names = {f.name for f in dataclasses.fields(AllocationParams)} - set(DERIVED)
    for name in overrides:
        if name in DERIVED:
            raise InputError(f'allocation.{name}: taken from {DERIVED[name]} (set that)')
    unknown = set(overrides) - est_names - alloc_names
    if unknown:
        raise InputError(f'unknown parameter allocation.{sorted(unknown)[0]}; allowed: '
                         + ', '.join(f'allocation.{n}' for n in sorted(est_names | alloc_names)))
    est = with_overrides(LoadEstimateParams(),
                         {k: v for k, v in overrides.items() if k in est_names}, 'allocation.')
    alloc = with_overrides(AllocationParams(r_z=attitude.r_z, area=plant.A),
                           {k: v for k, v in overrides.items() if k in alloc_names},
                           'allocation.')
    return alloc, est


def scenario_defaults(defaults: Sequence[tuple[str, float]], params: Any) -> dict[str, float]:
    """The scenario defaults a controller's parameter set has (the others are not its)."""
    return {k: v for k, v in defaults if hasattr(params, k)}
