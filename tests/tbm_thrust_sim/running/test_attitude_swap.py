"""Bumpless attitude-controller swaps in the embedded runner (``--swap T=attitude:CTRL``):
smc <-> pid at an instant of attitude-rectification-zones. Over the window after the swap the
swapped run leaves the band between the two controllers' unswapped runs by less than
sensor-noise level — the shield attitude (pitch, yaw) and the four zones' chamber pressures;
a swap without the hand-over (a fresh controller) does not. (docs/ROS.md has the table at
three instants.)"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import pytest

from tbm_thrust_control.swap import SwitchingAttitudeController
from tbm_thrust_sim import api
from tbm_thrust_sim.running import runsetup
from tbm_thrust_sim.running.shield_runner import shield_controllers, simulate_shield

H = 1e-3
WINDOW = 3.0
ANGLE_BOUND = 5e-5
"""rad (0.05 mm/m): bound of a swap's attitude bump, the guidance system's noise sigma
(docs/MODEL.md, "Sensors": sigma 0.05 mm/m, resolution 0.01 mm/m)."""
PRESSURE_BOUND = 0.1e5
"""Pa (0.1 bar): bound of a swap's zone-pressure bump, the pressure transducer's sigma."""
_base: dict[str, tuple[np.ndarray, np.ndarray]] = {}


class _Fresh:
    """A swap without hand-over: the incoming controller starts from its initial state."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = inner.name

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def initialize(self, *args: object, **kwargs: object) -> None:
        pass


def run(first: str, swap: tuple[float, str] | None, duration: float,
        handover: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(attitude [n, 2] rad, zone pressures [n, 4] Pa) of attitude-rectification-zones with
    attitude controller ``first``, swapped at ``swap`` = (t, name); every step."""
    groups = api.parse_sets([f'run.duration={duration}', 'run.publish_rate=1000'])
    setup = runsetup.prepare('attitude-rectification-zones', 'pid', groups,
                             attitude_controller=first)
    scenario, plant, nominal, rp = setup.scenario, setup.plant, setup.nominal, setup.run
    _, attitude, allocation = setup.shield_parts()
    zones, att = setup.shield_controllers()
    if swap is not None:
        def make(name: str) -> Any:
            new = shield_controllers(scenario, 'pid', name, nominal, attitude, rp)[1]
            return new if handover else _Fresh(new)
        att = SwitchingAttitudeController(att, [(math.ceil(swap[0] / H - 1e-9),
                                                 functools.partial(make, swap[1]))], H)
    angles: list[tuple[float, float]] = []
    pressures: dict[int, list[float]] = {i: [] for i in range(4)}

    def sink(topic: str, _type: str, msg: dict, _stamp: int) -> None:
        if topic == '/tbm/attitude':
            angles.append((msg['pitch'], msg['yaw']))
        elif topic.endswith('/state'):
            pressures[msg['zone_id']].append(msg['pressure'])

    simulate_shield(scenario, zones, att, plant, attitude, allocation, rp, sink,
                    sensors=setup.sensors)
    return np.array(angles), np.array([pressures[i] for i in range(4)]).T


def _excess(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance of ``x`` outside the band between ``a`` and ``b`` (per sample and
    channel)."""
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return float(np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0)))


def _base_run(name: str, t: float) -> tuple[np.ndarray, np.ndarray]:
    key = f'{name}@{t}'
    if key not in _base:
        _base[key] = run(name, None, t + WINDOW)
    return _base[key]


def deviation(first: str, second: str, t: float, handover: bool = True
              ) -> dict[str, float]:
    """Over ``WINDOW`` s after a swap at ``t``: the largest attitude (rad) and zone pressure
    (Pa) deviation of the swapped run from the unswapped run of ``first`` (``angle``,
    ``pressure``), the same between the two unswapped runs (``angle_runs``,
    ``pressure_runs``: how differently the controllers steer), and how far the swapped run
    leaves the band between the two unswapped runs (``angle_excess``, ``pressure_excess``:
    the bump of the swap itself)."""
    a0, p0 = _base_run(first, t)
    a1, p1 = _base_run(second, t)
    a, p = run(first, (t, second), t + WINDOW, handover)
    w = slice(round(t / H), round((t + WINDOW) / H))
    return {'angle': float(np.max(np.abs(a[w] - a0[w]))),
            'pressure': float(np.max(np.abs(p[w] - p0[w]))),
            'angle_runs': float(np.max(np.abs(a1[w] - a0[w]))),
            'pressure_runs': float(np.max(np.abs(p1[w] - p0[w]))),
            'angle_excess': _excess(a[w], a0[w], a1[w]),
            'pressure_excess': _excess(p[w], p0[w], p1[w])}


@pytest.mark.parametrize(('first', 'second'), [('smc', 'pid'), ('pid', 'smc')])
def test_attitude_swap_is_bumpless(first: str, second: str) -> None:
    d = deviation(first, second, 4.0)
    assert d['angle_excess'] < ANGLE_BOUND
    assert d['pressure_excess'] < PRESSURE_BOUND
    # and no more than the two controllers differ anyway
    assert d['angle'] <= 1.01 * d['angle_runs'] + ANGLE_BOUND
    assert d['pressure'] <= 1.01 * d['pressure_runs'] + PRESSURE_BOUND


def test_attitude_swap_without_handover_bumps() -> None:
    d = deviation('smc', 'pid', 4.0, handover=False)
    assert d['angle_excess'] > ANGLE_BOUND
    assert d['pressure_excess'] > PRESSURE_BOUND
