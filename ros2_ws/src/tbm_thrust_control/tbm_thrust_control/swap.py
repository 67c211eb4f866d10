"""Controller swaps at step boundaries: the schedule ``--swap T=CONTROLLER`` and the zone
controller that hands over along it (the embedded runner; the ROS nodes hand over the same
way when ``controller`` or a gain of the active controller changes).

A swap at T takes effect at the first step n_s with n_s h >= T: the outgoing controller
computed the command of step n_s - 1 (held over [T - h, T)); at step n_s the incoming one is
built and initialised with that step's set point, readings and applied command
(``initialize``, base.ZoneController), then computes step n_s's command. So each command is
one controller's, and the incoming one continues from the applied command (bumpless; the
ASMC fades from it into its own law over 0.5 s, laws.asmc.HANDOVER_TAU).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneController,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_control.spec import InputError

TARGETS = ('zone', 'attitude')


@dataclasses.dataclass(frozen=True)
class Swap:
    """Hand over to ``controller`` at time ``t`` (s); ``target`` 'zone' (every zone
    controller) or 'attitude'."""

    t: float
    controller: str
    target: str = 'zone'

    def step(self, dt: float) -> int:
        """The first step n with n dt >= t."""
        return max(1, math.ceil(self.t / dt - 1e-9))

    def as_dict(self) -> dict[str, Any]:
        """For run.json."""
        return {'t': self.t, 'target': self.target, 'controller': self.controller}


def parse_swap(text: str, zone_names: Sequence[str], attitude_names: Sequence[str] = (),
               shield: bool = False) -> Swap:
    """``T=CONTROLLER`` (zone controller), or in shield scenarios ``T=zone:CONTROLLER`` /
    ``T=attitude:CONTROLLER``; InputError with a one-line reason otherwise."""
    t_text, sep, rest = text.partition('=')
    if not sep or not rest:
        raise InputError(f'--swap {text!r}: expected T=CONTROLLER'
                         + (' or T=zone:CONTROLLER / T=attitude:CONTROLLER' if shield else ''))
    try:
        t = float(t_text)
    except ValueError:
        raise InputError(f'--swap {text!r}: time {t_text!r} is not a number (s)') from None
    if not math.isfinite(t) or t <= 0.0:
        raise InputError(f'--swap {text!r}: time = {t_text}; allowed: finite, > 0 s')
    target, colon, name = rest.partition(':')
    if not colon:
        target, name = 'zone', rest
    if target not in TARGETS or (target == 'attitude' and not shield):
        allowed = 'zone, attitude' if shield else 'zone (attitude: shield scenarios only)'
        raise InputError(f'--swap {text!r}: target {target!r}; allowed: {allowed}')
    names = zone_names if target == 'zone' else attitude_names
    if name not in names:
        raise InputError(f'--swap {text!r}: unknown {target} controller {name!r}; allowed: '
                         + ', '.join(sorted(names)))
    return Swap(t=t, controller=name, target=target)


def check_schedule(swaps: Sequence[Swap], duration: float, dt: float) -> list[Swap]:
    """Sorted by time; InputError for a swap at or after the end of the run, or two swaps of
    one target at the same step."""
    out = sorted(swaps, key=lambda s: s.t)
    seen: set[tuple[str, int]] = set()
    for s in out:
        if s.t >= duration:
            raise InputError(f'--swap {s.t:g}={s.controller}: time {s.t:g} s; allowed: '
                             f'0 < T < the run duration {duration:g} s')
        key = (s.target, s.step(dt))
        if key in seen:
            raise InputError(f'--swap {s.t:g}={s.controller}: a second {s.target} swap at '
                             f'the same step (t = {s.step(dt) * dt:g} s)')
        seen.add(key)
    return out


def handover_report(zone_id: int, name: str, t: float, before: ZoneCommandData,
                    after: ZoneCommandData, natural: tuple[float, float] | None) -> str:
    """The log line of a hand-over (the zone controller node's): the commands' measured
    change at the hand-over step against the outgoing controller's change at the step before
    (``natural``, None: unknown); "no jump" only when neither change exceeds 3x that (or
    1e-3), else "JUMP" — a measurement, not a claim of bumplessness."""
    jump = (abs(after.pfcv_input - before.pfcv_input), abs(after.pprv_input - before.pprv_input))
    text = (f'zone {zone_id}: handed over to {name} at t = {t:g} s: PFCV {before.pfcv_input:.4f}'
            f' -> {after.pfcv_input:.4f}, PPRV {before.pprv_input:.4f} -> {after.pprv_input:.4f}')
    if natural is None:
        return text
    text += (f' (change {jump[0]:.4f} / {jump[1]:.4f}; the step before {natural[0]:.4f} / '
             f'{natural[1]:.4f})')
    bumpless = all(j <= max(3.0 * n, 1e-3) for j, n in zip(jump, natural, strict=True))
    return text + (': no jump at the hand-over step' if bumpless
                   else ': JUMP at the hand-over step')


class SwitchingController:
    """A zone controller that hands over to the next controller of its schedule
    (module docstring); ``name`` and ``status()`` are the active controller's."""

    def __init__(self, first: ZoneController, schedule: Sequence[tuple[int, Callable[[],
                 ZoneController]]], dt: float) -> None:
        self.active = first
        self.name = first.name
        self.dt = dt
        self.pending = sorted(schedule, key=lambda s: s[0])
        self.swaps_done = 0
        self._last: tuple[float, ZoneSetpointData, ZoneSensorsData, ZoneCommandData] | None
        self._last = None

    @property
    def params(self) -> object:
        """The active controller's parameters."""
        return getattr(self.active, 'params', None)

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneSensorsData) -> ZoneCommandData:
        """Hand over if a swap is due at this step, then the active controller's command."""
        if self.pending and self._last is not None and round(t / self.dt) >= self.pending[0][0]:
            _, make = self.pending.pop(0)
            incoming = make()
            incoming.initialize(*self._last, previous=self.active)
            self.active, self.name = incoming, incoming.name
            self.swaps_done += 1
        cmd = self.active.update(t, setpoint, y)
        self._last = (t, setpoint, y, cmd)
        return cmd

    def status(self) -> ControllerStatus:
        """The active controller's status."""
        return self.active.status()

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneSensorsData,
                   command: ZoneCommandData, previous: object | None = None) -> None:
        """Hand-over to the active controller."""
        self.active.initialize(t, setpoint, y, command, previous)


class SwitchingAttitudeController:
    """The attitude controller's counterpart of :class:`SwitchingController`."""

    def __init__(self, first: Any, schedule: Sequence[tuple[int, Callable[[], Any]]],
                 dt: float) -> None:
        self.active = first
        self.name = first.name
        self.dt = dt
        self.pending = sorted(schedule, key=lambda s: s[0])
        self._last: tuple[float, float, float, float, float, tuple[float, float]] | None = None

    @property
    def params(self) -> object:
        """The active controller's parameters."""
        return getattr(self.active, 'params', None)

    def update(self, t: float, pitch_d: float, yaw_d: float, pitch: float,
               yaw: float) -> tuple[float, float]:
        """Hand over if due, then the active controller's moments (N m)."""
        if self.pending and self._last is not None and round(t / self.dt) >= self.pending[0][0]:
            _, make = self.pending.pop(0)
            incoming = make()
            incoming.initialize(*self._last, previous=self.active)
            self.active, self.name = incoming, incoming.name
        moments = self.active.update(t, pitch_d, yaw_d, pitch, yaw)
        self._last = (t, pitch_d, yaw_d, pitch, yaw, (float(moments[0]), float(moments[1])))
        return moments

    def status(self) -> Any:
        """The active controller's status."""
        return self.active.status()
