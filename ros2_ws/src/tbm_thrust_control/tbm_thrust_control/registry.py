"""Controller registry: name -> factory, so the runner and the nodes never name a class.

A factory takes (overrides, dt, plant) — parameter overrides by field name, the control
period (s) and the plant's nominal parameters by name (e.g. ZoneParams as a dict, for
model-based controllers) — and returns a :class:`tbm_thrust_control.base.ZoneController`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tbm_thrust_control.base import ZoneController
from tbm_thrust_control.pid import PidParams, make_pid
from tbm_thrust_control.spec import InputError, describe

Factory = Callable[[Mapping[str, float], float, Mapping[str, float]], ZoneController]


@dataclass(frozen=True)
class ControllerEntry:
    """A registered zone controller: factory, its parameter class and a one-line summary."""

    factory: Factory
    params: type
    summary: str


ZONE_CONTROLLERS: dict[str, ControllerEntry] = {
    'pid': ControllerEntry(make_pid, PidParams,
                           'PID baseline: speed PI(D) on the PFCV, relief-setting PI(D) on the '
                           'PPRV, back-calculation anti-windup'),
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
    """Build controller ``name`` with validated parameter overrides."""
    return get(name).factory(overrides, dt, plant)


def parameters(name: str) -> list[tuple[str, Any, str, str]]:
    """(name, default, unit [range], doc) of controller ``name``'s parameters."""
    return describe(get(name).params, 'controller.')
