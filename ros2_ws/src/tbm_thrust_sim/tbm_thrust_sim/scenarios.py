"""Scenarios as data: set points and ground per time segment (seed 000 Tables 2-4).

Each scenario is a list of segments; a segment holds from its start until the next one (the
last until the scenario's duration). Values are the tables' own, converted to SI here:
speed mm/s -> m/s, pressure bar -> Pa, load kN -> N.
"""

from __future__ import annotations

import dataclasses

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.zone import Ground

MM_S = 1e-3
BAR = 1e5
KN = 1e3

A_TABLE = 2.0e8
"""Stratigraphic coefficient of Tables 1-4, N/(m/s)."""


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

    def segment_at(self, t: float) -> Segment:
        """The segment in force at time t (s); boundaries belong to the later segment."""
        current = self.segments[0]
        for seg in self.segments[1:]:
            if t >= seg.t_start - 1e-9:
                current = seg
            else:
                break
        return current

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
