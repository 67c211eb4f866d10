"""The interface every zone controller implements, and the plain data it exchanges.

The data classes mirror the messages of docs/INTERFACE.md (tbm_thrust_msgs ZoneSetpoint, ZoneState,
ZoneCommand, ControllerState) without depending on ROS: nodes and the embedded runner convert.
All values SI; valve commands are dimensionless in [0, 1].
"""

from __future__ import annotations

import dataclasses
import math
import operator
from typing import Protocol


@dataclasses.dataclass(frozen=True)
class ZoneSetpointData:
    """Desired speed (m/s) and pressure (Pa) of one zone."""

    speed: float
    pressure: float


@dataclasses.dataclass(frozen=True, slots=True)
class ZoneSensorsData:
    """What a real machine measures of one zone (the ZoneSensors message), SI: the chamber
    pressure transducer (Pa) and the cylinder's stroke transducer (m). A zone controller
    gets nothing else of the plant."""

    pressure: float
    stroke: float


@dataclasses.dataclass(frozen=True)
class ZoneEstimate:
    """A zone controller's picture of its zone (SI), built by its estimator
    (tbm_thrust_control.estimators.zone_estimation) from the sensors and its own commands: the
    measured
    pressure and stroke, the speed estimated from the stroke, the valve states (PFCV flow q1
    and its rate, PPRV setting P1 and its rate, relief flow q2) from its nominal valve
    models. With the plant's truth in these fields (tests) the laws are seed 000's."""

    pressure: float
    speed: float
    stroke: float
    pfcv_flow: float
    pprv_flow: float
    pprv_pressure: float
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
    rejected: int = 0


class ZoneLaw(Protocol):
    """A control law of one zone on its estimate of the zone (pid.py, asmc.py)."""

    name: str

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneEstimate) -> ZoneCommandData:
        """Command to hold over [t, t + dt) given the set point and the estimate at t."""
        ...

    def status(self) -> ControllerStatus:
        """Internal state after the last update, for ControllerState."""
        ...

    # Optional: ``initialize(t, setpoint, y: ZoneEstimate, command)`` — the bumpless
    # hand-over (see ZoneController.initialize); a law without it starts from its own
    # initial state.


class ZoneController(Protocol):
    """A speed-pressure controller of one thrust zone as the runner and the nodes see it:
    stepped once per control period with the zone's sensor readings only."""

    name: str

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneSensorsData) -> ZoneCommandData:
        """Command to hold over [t, t + dt) given the set point and the readings at t."""
        ...

    def status(self) -> ControllerStatus:
        """Internal state after the last update, for ControllerState."""
        ...

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneSensorsData,
                   command: ZoneCommandData, previous: object | None = None) -> None:
        """Bumpless hand-over at a step boundary: ``command`` was applied over [t, t + dt)
        (computed by ``previous``, the outgoing controller, from ``setpoint`` and the
        readings ``y`` at t). Afterwards this controller is in the state it would be in had
        it computed that command itself — its estimator takes over the outgoing one's
        estimates (or, without ``previous``, starts from ``y`` with its valve models at the
        command's steady state), its law back-computes its integrators / seeds its filters and
        load estimate — so its first update, at t + dt, continues from ``command``."""
        ...


_MEASURED = operator.attrgetter(*(f.name for f in dataclasses.fields(ZoneSensorsData)))


class GuardedController:
    """Wraps a zone controller: a non-finite set point or sensor reading never reaches it.

    The last finite set point is held; a non-finite measurement holds the last command
    (a zero command before the first valid one). Each rejection is counted and reported in
    ``status().rejected`` (ControllerState.rejected_inputs).
    """

    def __init__(self, inner: ZoneController) -> None:
        self.inner = inner
        self.name = inner.name
        self.rejected = 0
        self._setpoint: ZoneSetpointData | None = None
        self._command = ZoneCommandData(pfcv_input=0.0, pprv_input=0.0)

    @property
    def params(self) -> object:
        """The wrapped controller's parameters."""
        return getattr(self.inner, 'params', None)

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneSensorsData) -> ZoneCommandData:
        """The inner controller's command, or the held one when the inputs are bad.

        Only :class:`ZoneSensorsData` is accepted: a controller handed anything else (the
        plant's state, say) raises TypeError rather than read what no machine measures."""
        if type(y) is not ZoneSensorsData:
            raise TypeError(f'a zone controller reads ZoneSensorsData only, not '
                            f'{type(y).__name__}')
        if math.isfinite(setpoint.speed) and math.isfinite(setpoint.pressure):
            self._setpoint = setpoint
        else:
            self.rejected += 1
        if self._setpoint is None or not all(map(math.isfinite, _MEASURED(y))):
            if self._setpoint is not None:
                self.rejected += 1
            hold = getattr(self.inner, 'hold', None)
            if hold is not None:  # the held command still drives the estimator's models
                hold(self._command)
            return self._command
        self._command = self.inner.update(t, self._setpoint, y)
        return self._command

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneSensorsData,
                   command: ZoneCommandData, previous: object | None = None) -> None:
        """Hand-over (:meth:`ZoneController.initialize`): the held set point and command are
        the applied ones; the outgoing guard's rejection count carries on."""
        prev = previous.inner if isinstance(previous, GuardedController) else previous
        if isinstance(previous, GuardedController):
            self.rejected = previous.rejected
        self._setpoint, self._command = setpoint, command
        init = getattr(self.inner, 'initialize', None)
        if init is not None:
            init(t, setpoint, y, command, prev)

    def status(self) -> ControllerStatus:
        """The inner status with the rejection count."""
        return dataclasses.replace(self.inner.status(), rejected=self.rejected)
