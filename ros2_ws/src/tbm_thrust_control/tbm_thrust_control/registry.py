"""Controller registry: name -> factory, so the runner and the nodes never name a class.

An entry holds the controller's default parameters (a validated dataclass instance) and a
factory (params, dt, plant) -> :class:`tbm_thrust_control.base.ZoneController`, where dt is
the control period (s) and plant the plant's nominal parameters by name (ZoneParams as a
dict, for model-based controllers). :func:`make` applies and validates user overrides.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tbm_thrust_control.base import GuardedController, ZoneController
from tbm_thrust_control.estimators.attitude_observer import MeasuredAttitudeController
from tbm_thrust_control.estimators.nominal import ZoneNominal
from tbm_thrust_control.estimators.zone_estimation import EstimatingController, zone_estimator
from tbm_thrust_control.laws.asmc import AsmcController, AsmcParams, Nominal
from tbm_thrust_control.laws.attitude_smc import (
    AttitudePid,
    AttitudePidParams,
    AttitudeSmc,
    AttitudeSmcParams,
    nominal_planes,
)
from tbm_thrust_control.laws.pid import PAPER_LIKE, PidController, PidParams
from tbm_thrust_control.spec import InputError, describe, with_overrides

Factory = Callable[[Any, float, Mapping[str, float]], Any]
"""(params, dt, plant) -> a zone controller (ZoneController) or an attitude controller."""


@dataclass(frozen=True)
class ControllerEntry:
    """A registered zone controller: factory, default parameters and a one-line summary."""

    factory: Factory
    defaults: Any
    summary: str


ZONE_CONTROLLERS: dict[str, ControllerEntry] = {
    'pid': ControllerEntry(lambda p, dt, plant: PidController(p, dt, 'pid', plant), PidParams(),
                           'PID baseline tuned by ITAE (scripts/tune_pid.py): speed PI on '
                           'the PFCV, relief-setting PI on the PPRV, anti-windup'),
    'pid-paper': ControllerEntry(lambda p, dt, plant: PidController(p, dt, 'pid-paper', plant),
                                 PAPER_LIKE,
                                 "PID tuned to behave like seed 000's PID (~15 s settling, "
                                 '~0.13 mm/s and ~10 bar initial overshoot)'),
    'asmc': ControllerEntry(lambda p, dt, plant: AsmcController(p, dt,
                                                                Nominal.from_plant(plant)),
                            AsmcParams(),
                            "seed 000's speed-pressure ASMC laws: backstepping sliding mode on "
                            'the nominal model with an adaptive load estimate (integral '
                            'action); valve-parameter adaptation off by default'),
}


def register(name: str, entry: ControllerEntry) -> None:
    """Add a zone controller under ``name`` (later controllers plug in here)."""
    if name in ZONE_CONTROLLERS:
        raise ValueError(f'controller {name!r} is already registered')
    ZONE_CONTROLLERS[name] = entry


def get(name: str) -> ControllerEntry:
    """The entry registered as ``name``, or :class:`InputError` listing the known names."""
    try:
        return ZONE_CONTROLLERS[name]
    except KeyError:
        raise InputError(f'unknown controller {name!r}; allowed: '
                         + ', '.join(sorted(ZONE_CONTROLLERS))) from None


def make(name: str, overrides: Mapping[str, float], dt: float,
         plant: Mapping[str, float]) -> ZoneController:
    """Build controller ``name`` with validated parameter overrides: its law on the estimate
    of its zone, from the sensor readings and the nominal model ``plant``
    (tbm_thrust_control.estimators.zone_estimation), behind the input guard."""
    entry = get(name)
    params = with_overrides(entry.defaults, overrides, 'controller.')
    law = entry.factory(params, dt, plant)
    estimator = zone_estimator(params, ZoneNominal.from_plant(plant), dt)
    return GuardedController(EstimatingController(law, estimator))


def parameters(name: str) -> list[tuple[str, Any, str, str]]:
    """(name, default, unit [range], doc) of controller ``name``'s parameters."""
    return describe(get(name).defaults, 'controller.')


ATTITUDE_CONTROLLERS: dict[str, ControllerEntry] = {
    'smc': ControllerEntry(lambda p, dt, plant: AttitudeSmc(p, dt, nominal_planes(plant)),
                           AttitudeSmcParams(),
                           'sliding mode rectification, seed 001 eqs. 7 and 10'),
    'pid': ControllerEntry(lambda p, dt, plant: AttitudePid(p, dt, nominal_planes(plant)),
                           AttitudePidParams(), 'PID per plane with gravity feed-forward'),
}


def attitude_entry(name: str) -> ControllerEntry:
    """The attitude controller registered as ``name``, or :class:`InputError`."""
    try:
        return ATTITUDE_CONTROLLERS[name]
    except KeyError:
        raise InputError(f'unknown attitude controller {name!r}; allowed: '
                         + ', '.join(sorted(ATTITUDE_CONTROLLERS))) from None


def make_attitude(name: str, overrides: Mapping[str, float], dt: float,
                  plant: Mapping[str, float]) -> Any:
    """Attitude controller ``name`` (AttitudeSmc or AttitudePid) with validated overrides,
    fed the measured pitch and yaw through its rate observer."""
    entry = attitude_entry(name)
    params = with_overrides(entry.defaults, overrides, 'attitude_controller.')
    return MeasuredAttitudeController(entry.factory(params, dt, plant),
                                      params.observer_bandwidth, dt)
