"""The attitude controller's side of one step of the machine's loop, shared by the embedded
runner (``tbm_thrust_sim.shield_runner.simulate_shield``) and the ROS attitude controller node:
the moments from the controller, the allocation's view of the zones (advance observer and
per-zone load estimates from the zones' sensors) and the allocation to zone set points
(docs/CONTROL.md, "The machine's cascade").

Here, in the controller package, so that the nodes need neither the simulator nor its runner.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from tbm_thrust_control.allocation import AllocationParams, ZoneLoad, allocate
from tbm_thrust_control.attitude_params import AttitudeParams
from tbm_thrust_control.base import ControllerStatus, ZoneSensorsData, ZoneSetpointData
from tbm_thrust_control.estimation import AlphaBetaObserver
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError, param, validate, with_overrides

N_ZONES = 4
"""Thrust zones of the machine: 0 top, 1 right, 2 bottom, 3 left (tbm_thrust_sim.shield)."""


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


class LoadEstimator:
    """b_hat' = (P A - a v - b_hat)/tau while the machine advances (v > 0; the zone's relief
    may be open: on the machine the zones run in pressure control)."""

    def __init__(self, p: LoadEstimateParams, area: float, dt: float) -> None:
        self.p, self.area, self.k = p, area, dt / (p.tau + dt)
        self.b_hat = p.b_initial

    def update(self, pressure: float, speed: float) -> ZoneLoad:
        """The load model after this sample (a nominal, b estimated)."""
        if speed > 0.0:
            b_obs = pressure * self.area - self.p.a_nominal * speed
            self.b_hat += self.k * (b_obs - self.b_hat)
        return ZoneLoad(a=self.p.a_nominal, b=self.b_hat)


class AllocationEstimator:
    """The allocation's view of the four zones from their sensors: the advance from the mean
    measured stroke (the rotation's shares cancel for a symmetric ring) through an
    alpha-beta observer, and each zone's load estimate."""

    def __init__(self, p: LoadEstimateParams, area: float, dt: float, n_zones: int) -> None:
        self.loads = [LoadEstimator(p, area, dt) for _ in range(n_zones)]
        self.advance = AlphaBetaObserver(p.advance_observer_bandwidth, dt)
        self.speed = 0.0

    def update(self, zones: Sequence[ZoneSensorsData]) -> list[ZoneLoad]:
        """Load models of the zones after this sample."""
        self.speed = float(self.advance.update(sum(z.stroke for z in zones) / len(zones)))
        return [e.update(z.pressure, self.speed)
                for e, z in zip(self.loads, zones, strict=True)]


@dataclasses.dataclass(frozen=True)
class AttitudeStepResult:
    """One step of the attitude controller: moment demands (N m), the four zones' set
    points (None in the ideal-moment mode) and the ControllerState content."""

    moments: tuple[float, float]
    setpoints: list[ZoneSetpointData] | None
    status: ControllerStatus


def attitude_step(att_ctrl: Any, estimator: AllocationEstimator | None,
                  alloc_p: AllocationParams, speed: float, t: float, pitch_d: float,
                  yaw_d: float, pitch: float, yaw: float,
                  zones: Sequence[ZoneSensorsData] | None) -> AttitudeStepResult:
    """The attitude-controller part of one step of
    :func:`tbm_thrust_sim.shield_runner.simulate_shield`, in its order: moments from the
    controller given the guidance system's pitch and yaw (rad); in the zones mode
    (``estimator`` given) the load estimates from the four zones' sensor readings and the
    allocation to zone set points. The ControllerState estimates are the controller's
    followed by the two moments, as the embedded runner writes them.

    The embedded loop and the ROS attitude controller node both call this, so the two paths
    share it by construction.
    """
    moments = att_ctrl.update(t, pitch_d, yaw_d, pitch, yaw)
    saturated = False
    setpoints = None
    if estimator is not None:
        if zones is None:
            raise ValueError('the zones mode needs the four zones\' sensor readings')
        loads = estimator.update(zones)
        alloc = allocate(moments[0], moments[1], speed, loads, alloc_p)
        setpoints = [ZoneSetpointData(speed=v, pressure=p)
                     for v, p in zip(alloc.speeds, alloc.pressures, strict=True)]
        saturated = any(alloc.saturated)
    st = att_ctrl.status()
    status = ControllerStatus(sliding_surface=st.sliding_surface,
                              estimates=(*st.estimates, *moments), saturated=saturated)
    return AttitudeStepResult(moments=(float(moments[0]), float(moments[1])),
                              setpoints=setpoints, status=status)


def allocation_params(overrides: Mapping[str, float], attitude: AttitudeParams,
                      plant: ZoneParams) -> tuple[AllocationParams, LoadEstimateParams]:
    """Validated allocation settings (``--set allocation.<name>``); geometry from the plant."""
    est_names = {f.name for f in dataclasses.fields(LoadEstimateParams)}
    alloc_names = {f.name for f in dataclasses.fields(AllocationParams)} - {'r_z', 'area'}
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
