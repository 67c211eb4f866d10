"""Scenarios as data: set points and ground per time segment.

Zone scenarios (seed 000 Tables 2-4): a list of segments; a segment holds from its start
until the next one (the last until the scenario's duration). Values are the tables' own,
converted to SI here: speed mm/s -> m/s, pressure bar -> Pa, load kN -> N.

Shield scenarios (seed 001 §4 and our combined case): attitude ramps, an advance speed, the
four zones' ground per segment and the actuator mode (``ideal-moment``: the attitude
controller's moments act directly, as in seed 001; ``zones``: they are produced by the four
hydraulic zones under their zone controllers).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TypeVar

from tbm_thrust_control.profiles import MACHINE_ZONE_DEFAULTS, ZONES_ATTITUDE_DEFAULTS
from tbm_thrust_control.spec import InputError, param, validate
from tbm_thrust_sim.plant.zone import Ground

MM_S = 1e-3
BAR = 1e5
KN = 1e3

A_TABLE = 2.0e8
"""Stratigraphic coefficient of Tables 1-4, N/(m/s)."""


S = TypeVar('S', 'Segment', 'ShieldSegment')


def _in_force(segments: Sequence[S], t: float) -> S:
    """The last segment whose start is <= t (1 ns tolerance: boundaries belong to the later)."""
    current = segments[0]
    for seg in segments[1:]:
        if t >= seg.t_start - 1e-9:
            current = seg
        else:
            break
    return current


@dataclasses.dataclass(frozen=True)
class Segment:
    """From ``t_start`` (s): desired speed (m/s), desired pressure (Pa) and the ground."""

    t_start: float
    speed: float
    pressure: float
    ground: Ground


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A named, sourced sequence of segments lasting ``duration`` seconds."""

    name: str
    source: str
    description: str
    duration: float
    segments: tuple[Segment, ...]
    stroke_init: float = 1.2
    """Initial stroke (m) unless ``plant.stroke_init`` is set: mid-stroke, where the chamber
    holds ~40 L, the volume behind seed 000's chamber pole (docs/MODEL.md)."""

    def segment_at(self, t: float) -> Segment:
        """The segment in force at time t (s); boundaries belong to the later segment."""
        return _in_force(self.segments, t)

    def boundaries(self) -> list[float]:
        """Segment start times after t = 0 (s)."""
        return [s.t_start for s in self.segments[1:]]


def _seg(t: float, v_mm_s: float, p_bar: float, b_kn: float, df_kn: float = 0.0,
         df_hz: float = 0.0) -> Segment:
    return Segment(t_start=t, speed=v_mm_s * MM_S, pressure=p_bar * BAR,
                   ground=Ground(a=A_TABLE, b=b_kn * KN, df_amplitude=df_kn * KN,
                                 df_frequency=df_hz))


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario('speed-regulation', 'seed 000 Table 2, Fig. 5',
             'speed 0.5 -> 1 -> 0.5 mm/s with pressure 64 -> 96 -> 64 bar, load 100 kN',
             150.0, (_seg(0, 0.5, 64, 100), _seg(50, 1.0, 96, 100), _seg(100, 0.5, 64, 100))),
    Scenario('load-step', 'seed 000 Table 3, Fig. 6',
             'load 100 -> 130 -> 100 kN at 0.5 mm/s, pressure 64 -> 74 -> 64 bar',
             150.0, (_seg(0, 0.5, 64, 100), _seg(50, 0.5, 74, 130), _seg(100, 0.5, 64, 100))),
    Scenario('load-disturbance', 'seed 000 Table 4, Fig. 7',
             '0.5 mm/s, 64 bar, load 100 kN + 10 sin(2 pi t) kN',
             100.0, (_seg(0, 0.5, 64, 100, df_kn=10.0, df_hz=1.0),)),
)}


ARCMIN = math.pi / (180 * 60)
"""One arc minute in rad."""


@dataclasses.dataclass(frozen=True)
class ShieldSegment:
    """From ``t_start`` (s): the ground of zones 0 top, 1 right, 2 bottom, 3 left."""

    t_start: float
    grounds: tuple[Ground, Ground, Ground, Ground]


@dataclasses.dataclass(frozen=True)
class ShieldScenario:
    """Attitude rectification: ramps from the initial to the final pitch and yaw (rad) over
    ``ramp_time`` (s), advance ``speed`` (m/s) and ``pressure`` (Pa) for the zones in the
    ideal-moment mode, ground segments, actuator mode, parameter variations on or off."""

    name: str
    source: str
    description: str
    duration: float
    pitch: tuple[float, float]
    yaw: tuple[float, float]
    ramp_time: float
    speed: float
    pressure: float
    segments: tuple[ShieldSegment, ...]
    actuators: str = 'zones'
    uncertain: bool = True
    publish_rate: float = 20.0
    """Default recording rate (Hz) of these hour-long runs; ``--set run.publish_rate``."""
    zone_defaults: tuple[tuple[str, float], ...] = MACHINE_ZONE_DEFAULTS
    """Zone controller parameters these scenarios default (``--set controller.*`` wins): the
    zones' part in the machine's cascade (docs/CONTROL.md; the controller nodes read them from
    :mod:`tbm_thrust_control.profiles`)."""
    attitude_defaults: tuple[tuple[str, float], ...] = ZONES_ATTITUDE_DEFAULTS
    """Attitude controller parameters they default: a loop designed for the zones' lag."""
    stroke_init: float = 0.1
    """Initial stroke (m) of every jack unless ``plant.stroke_init`` is set: the start of a
    ring (0.5 mm/s for 60 min advances 1.8 m, inside the 2 m stroke)."""

    def attitude_setpoint(self, t: float) -> tuple[float, float]:
        """(pitch, yaw) set point at t: linear ramps, then held (rad)."""
        f = min(max(t / self.ramp_time, 0.0), 1.0)
        return (self.pitch[0] + f * (self.pitch[1] - self.pitch[0]),
                self.yaw[0] + f * (self.yaw[1] - self.yaw[0]))

    def segment_at(self, t: float) -> ShieldSegment:
        """The ground segment in force at t."""
        return _in_force(self.segments, t)


def _table_ground(b_kn: float = 100.0, a: float = A_TABLE) -> Ground:
    return Ground(a=a, b=b_kn * KN)


_RECTIFY = {'source': 'seed 001 §4, Figs. 4-9', 'duration': 3600.0,
            'pitch': (35 * ARCMIN, 30 * ARCMIN), 'yaw': (48 * ARCMIN, 43 * ARCMIN),
            'ramp_time': 3600.0, 'speed': 0.5 * MM_S, 'pressure': 64 * BAR,
            'segments': (ShieldSegment(0.0, (_table_ground(),) * 4),)}

SHIELD_SCENARIOS: dict[str, ShieldScenario] = {s.name: s for s in (
    ShieldScenario('attitude-rectification', description=(
        "pitch 35' -> 30', yaw 48' -> 43' in 60 min, moments applied directly "
        '(ideal-moment), uncertainty and disturbance on'), actuators='ideal-moment',
        attitude_defaults=(),
        **_RECTIFY),  # type: ignore[arg-type]
    ShieldScenario('attitude-rectification-zones', description=(
        "pitch 35' -> 30', yaw 48' -> 43' in 60 min, moments from the four hydraulic zones"),
        actuators='zones', **_RECTIFY),  # type: ignore[arg-type]
    ShieldScenario(
        'combined', 'ours: seed 001 steering on seed 000 zones with ground changes',
        "the zones' rectification while the ground changes: bottom +30 kN at 10 min, top "
        'a x1.5 at 25 min, left -20 kN at 40 min', 3600.0, (35 * ARCMIN, 30 * ARCMIN),
        (48 * ARCMIN, 43 * ARCMIN), 3600.0, 0.5 * MM_S, 64 * BAR,
        (ShieldSegment(0.0, (_table_ground(),) * 4),
         ShieldSegment(600.0, (_table_ground(), _table_ground(), _table_ground(130),
                               _table_ground())),
         ShieldSegment(1500.0, (_table_ground(a=1.5 * A_TABLE), _table_ground(),
                                _table_ground(130), _table_ground())),
         ShieldSegment(2400.0, (_table_ground(a=1.5 * A_TABLE), _table_ground(),
                                _table_ground(130), _table_ground(80)))),
        actuators='zones'),
)}


SECTORS = ('top', 'right', 'bottom', 'left')


@dataclasses.dataclass(frozen=True)
class GroundParams:
    """Stratified ground on a shield scenario (``--set ground.<name>``): per-sector offsets of
    the constant load b and a factor on every sector's stratigraphic coefficient a."""

    b_top: float = param(0.0, 'N', -1e7, 1e7, 'added to the top sector\'s b (e.g. a stiffer '
                         'layer in the crown)')
    b_right: float = param(0.0, 'N', -1e7, 1e7, 'added to the right sector\'s b')
    b_bottom: float = param(0.0, 'N', -1e7, 1e7, 'added to the bottom sector\'s b')
    b_left: float = param(0.0, 'N', -1e7, 1e7, 'added to the left sector\'s b')
    a_scale: float = param(1.0, '1', 0.01, 100.0, 'factor on every sector\'s a')

    def __post_init__(self) -> None:
        validate(self, 'ground.')

    def apply(self, scenario: ShieldScenario) -> ShieldScenario:
        """The scenario with this ground; a sector's b below 0 is an InputError."""
        if self == GroundParams():
            return scenario
        offsets = [getattr(self, f'b_{s}') for s in SECTORS]
        segs = []
        for seg in scenario.segments:
            grounds = []
            for sector, g, db in zip(SECTORS, seg.grounds, offsets, strict=True):
                if g.b + db < 0.0:
                    raise InputError(f'ground.b_{sector} = {db:g} N makes the {sector} '
                                     f'sector\'s load {g.b + db:g} N from t = {seg.t_start:g} '
                                     f's; allowed: >= {-g.b:g} N')
                grounds.append(dataclasses.replace(g, a=g.a * self.a_scale, b=g.b + db))
            segs.append(ShieldSegment(seg.t_start, (grounds[0], grounds[1], grounds[2],
                                                    grounds[3])))
        return dataclasses.replace(scenario, segments=tuple(segs))


def get_any(name: str) -> Scenario | ShieldScenario:
    """A zone or shield scenario by name, or :class:`InputError` listing all names."""
    if name in SHIELD_SCENARIOS:
        return SHIELD_SCENARIOS[name]
    if name in SCENARIOS:
        return SCENARIOS[name]
    raise InputError(f'unknown scenario {name!r}; allowed: '
                     + ', '.join(sorted([*SCENARIOS, *SHIELD_SCENARIOS])))


def compressed(scenario: Scenario, segment_length: float) -> Scenario:
    """The same segments, each ``segment_length`` seconds long (for tuning and sweeps)."""
    segs = tuple(dataclasses.replace(seg, t_start=i * segment_length)
                 for i, seg in enumerate(scenario.segments))
    return dataclasses.replace(scenario, name=f'{scenario.name}@{segment_length:g}s',
                               duration=segment_length * len(segs), segments=segs)


def get(name: str) -> Scenario:
    """Scenario ``name``, or :class:`InputError` listing the known names."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f'unknown scenario {name!r}; allowed: '
                         + ', '.join(sorted(SCENARIOS))) from None
