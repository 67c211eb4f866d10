"""What the controller nodes need to know of a shield scenario and of a sensor preset: the
controller-side defaults, by name (``-p scenario:=combined``, ``-p sensors:=realistic``).

The scenarios themselves (grounds, ramps, segments) and the sensor models belong to the
simulator (``tbm_thrust_sim.scenarios.catalog``, ``tbm_thrust_sim.plant.sensors``), which takes
these
defaults from here; a test checks that every shield scenario and sensor preset of the
simulator has its profile here with the same values, so the controller package needs no
simulator to start a node.
"""

from __future__ import annotations

import dataclasses

MM_S = 1e-3
"""One mm/s in m/s."""

MACHINE_ZONE_DEFAULTS: tuple[tuple[str, float], ...] = (('machine_mode', 1.0),
                                                        ('pressure_filter_bandwidth', 0.0))
"""Zone controller parameters the shield scenarios default (``--set controller.*`` wins):
the zones' part in the machine's cascade (docs/CONTROL.md); no pressure low-pass (the
ASMC's is for its speed chain, which the machine mode does not use: it would only lag the
chamber-pressure loop)."""

ZONES_ATTITUDE_DEFAULTS: tuple[tuple[str, float], ...] = (('bandwidth', 16.0), ('c_i', 1.0),
                                                          ('internal_model_gain', 3e8),
                                                          ('k_layer', 10.0))
"""Attitude controller parameters the zones-mode scenarios default: a loop designed for the
zones' lag, with an internal model of seed 001's 10 rad/s moment w(t) (k_r 3e8 N m/(rad s),
phase -107.5 deg: in the linearised loop the sensitivity peak stays at 1.84 over the ring and
|S| at 10 rad/s is 0.024; its poles leave the unit circle at 2.2e9 (smc) / 4.7e9 (pid), the
simulated loops lose stability between 2e9 and 3e9 (smc) and near 5e9 (pid): gain margins ~7
and ~15; docs/CONTROL.md) and the SMC's layer integral (k_layer 10 1/s: a ground change's
constant moment taken over within ~20 s, the error band back to its width before)."""


@dataclasses.dataclass(frozen=True)
class MachineProfile:
    """A shield scenario as the controllers see it: advance speed (m/s), actuator mode
    (``zones`` or ``ideal-moment``) and the controllers' defaults."""

    name: str
    speed: float
    actuators: str = 'zones'
    zone_defaults: tuple[tuple[str, float], ...] = MACHINE_ZONE_DEFAULTS
    attitude_defaults: tuple[tuple[str, float], ...] = ZONES_ATTITUDE_DEFAULTS


MACHINE_PROFILES: dict[str, MachineProfile] = {p.name: p for p in (
    MachineProfile('attitude-rectification', 0.5 * MM_S, 'ideal-moment', attitude_defaults=()),
    MachineProfile('attitude-rectification-zones', 0.5 * MM_S),
    MachineProfile('combined', 0.5 * MM_S),
)}


@dataclasses.dataclass(frozen=True)
class SensorProfile:
    """The estimator settings tuned for a sensor preset (beneath the user's values):
    ``controller`` (zone), ``attitude_controller`` and ``allocation`` defaults by name."""

    controller: tuple[tuple[str, float], ...] = ()
    attitude_controller: tuple[tuple[str, float], ...] = ()
    allocation: tuple[tuple[str, float], ...] = ()
    fusion: tuple[tuple[str, float], ...] = ()


MM_M = 1e-3
"""One mm/m in rad."""

SENSOR_PROFILES: dict[str, SensorProfile] = {
    'ideal': SensorProfile(fusion=(('guidance_sigma', 1e-9), ('fix_period', 1e-3))),
    'realistic': SensorProfile(
        attitude_controller=(('observer_bandwidth', 150.0),),
        allocation=(('advance_observer_bandwidth', 2.0),),
        fusion=(('guidance_sigma', 0.05 * MM_M), ('fix_period', 1.0), ('tau', 300.0),
                ('inclinometer', 0.0))),
}
"""Per sensor preset the defaults of the controllers' estimators. With the fused attitude
(strokes + delayed fixes) the attitude loop keeps the ideal design's bandwidth in every
preset; its rate observer runs at 150 rad/s on the fused estimate. ``ideal``: the guidance is
exact at every step, so the fusion follows it to rounding (sigma 1e-9 rad)."""
