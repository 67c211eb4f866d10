"""The interface every zone controller implements, and the plain data it exchanges.

The data classes mirror the messages of DESIGN §2 (tbm_thrust_msgs ZoneSetpoint, ZoneState,
ZoneCommand, ControllerState) without depending on ROS: nodes and the embedded runner convert.
All values SI; valve commands are dimensionless in [0, 1].
"""

from __future__ import annotations

import dataclasses
from typing import Protocol


@dataclasses.dataclass(frozen=True)
class ZoneSetpointData:
    """Desired speed (m/s) and pressure (Pa) of one zone."""

    speed: float
    pressure: float


@dataclasses.dataclass(frozen=True)
class ZoneMeasurement:
    """What the plant publishes for one zone (ZoneState fields), SI."""

    pressure: float
    speed: float
    stroke: float
    pfcv_flow: float
    pprv_flow: float
    pprv_pressure: float
    load_force: float
    pfcv_flow_rate: float = 0.0
    pprv_pressure_rate: float = 0.0


@dataclasses.dataclass(frozen=True)
class ZoneCommandData:
    """Valve commands: PFCV and PPRV input, each a fraction of rated flow/pressure in [0, 1]."""

    pfcv_input: float
    pprv_input: float


@dataclasses.dataclass(frozen=True)
class ControllerStatus:
    """ControllerState fields: sliding surfaces, adaptive estimates / integrator states."""

    sliding_surface: tuple[float, ...] = ()
    estimates: tuple[float, ...] = ()
    saturated: bool = False


class ZoneController(Protocol):
    """A speed-pressure controller of one thrust zone, stepped once per control period."""

    name: str

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneMeasurement) -> ZoneCommandData:
        """Command to hold over [t, t + dt) given the set point and the measurement at t."""
        ...

    def status(self) -> ControllerStatus:
        """Internal state after the last update, for ControllerState."""
        ...
