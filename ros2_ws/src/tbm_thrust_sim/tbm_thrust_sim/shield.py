"""The integrated plant: four thrust zones and the shield attitude in one step function.

Zones 0 top, 1 right, 2 bottom, 3 left (DESIGN §2) are one batch of :class:`ZoneModel`
(their own parameters and ground each). Their forces F_i = P_i A_i, held over a step, give
the moments about the shield (:func:`tbm_thrust_sim.attitude.zone_moments`), or — in the
``ideal-moment`` actuator mode of seed 001 — the attitude controller's moments are applied
directly. Coupling is one-way (seed 001 §2: rotation enters the zones only as a disturbance):
a ring's steering changes the zones' strokes by ~r_z dtheta ~ 4 mm, neglected.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from tbm_thrust_sim.attitude import AttitudeModel, AttitudeParams, AttitudeState, zone_moments
from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.zone import (
    BatchGround,
    Ground,
    ZoneModel,
    ZoneOutputs,
    ZoneState,
    initial_state,
    member_outputs,
)

N_ZONES = 4


@dataclasses.dataclass(frozen=True)
class ShieldState:
    """Four zones (a batch of 4) and the attitude."""

    zones: ZoneState
    attitude: AttitudeState


class ShieldModel:
    """Step function of the whole thrust system at control period ``h`` (s)."""

    def __init__(self, zone_params: ZoneParams | Sequence[ZoneParams],
                 attitude: AttitudeParams, h: float, uncertain: bool = True) -> None:
        plist = ([zone_params] * N_ZONES if isinstance(zone_params, ZoneParams)
                 else list(zone_params))
        if len(plist) != N_ZONES:
            raise ValueError(f'the shield has {N_ZONES} zones, got {len(plist)} parameter sets')
        self.zone_params = plist
        self.zones = ZoneModel(plist, h)
        self.attitude = AttitudeModel(attitude, uncertain)
        self.area = np.array([p.A for p in plist])
        self.h = h

    def initial_state(self, pitch: float, yaw: float) -> ShieldState:
        """Zones at rest (each zone's P_init, stroke_init), shield at (pitch, yaw), no rates."""
        z = initial_state(self.zone_params[0], batch=N_ZONES)
        x = z.x.copy()
        x[:, 4] = [p.P_init for p in self.zone_params]
        x[:, 6] = [p.stroke_init for p in self.zone_params]
        return ShieldState(zones=dataclasses.replace(z, x=x),
                           attitude=AttitudeState(pitch=pitch, yaw=yaw))

    def forces(self, x: ShieldState) -> tuple[float, float, float, float]:
        """Zone forces P_i A_i on the shield, N."""
        f = x.zones.P * self.area
        return float(f[0]), float(f[1]), float(f[2]), float(f[3])

    def outputs(self, x: ShieldState, grounds: Sequence[Ground],
                t: float) -> list[ZoneOutputs]:
        """Each zone's measured signals (floats)."""
        batch = self.zones.outputs(x.zones, BatchGround(grounds), t)
        return [member_outputs(batch, i) for i in range(N_ZONES)]

    def step(self, x: ShieldState, u1: Sequence[float], u2: Sequence[float],
             grounds: Sequence[Ground], t: float,
             moments: tuple[float, float] | None = None) -> ShieldState:
        """Advance zones and attitude by h. ``moments`` given: ideal-moment actuators;
        None: the moments of the zone forces at t (held over the step)."""
        if moments is None:
            moments = zone_moments(self.forces(x), self.attitude.p.r_z)
        zones = self.zones.step(x.zones, np.asarray(u1, dtype=float),
                                np.asarray(u2, dtype=float), grounds, t)
        att = self.attitude.step(x.attitude, moments[0], moments[1], t, self.h)
        return ShieldState(zones=zones, attitude=att)
