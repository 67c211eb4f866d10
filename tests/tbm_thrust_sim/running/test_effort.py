"""Valve effort: limit fraction after the settle time and total variation per second,
against numpy over the same commands."""

from __future__ import annotations

import numpy as np
import pytest

from tbm_thrust_control.base import ZoneCommandData
from tbm_thrust_sim.running.effort import EffortMeter


def test_effort_matches_its_definition() -> None:
    h = 1e-3
    rng = np.random.default_rng(0)
    U = rng.uniform(-0.2, 1.2, size=(500, 4)).clip(0.0, 1.0)
    meter = EffortMeter(2, h, settle=0.01)
    for u in U:
        meter.add([ZoneCommandData(u[0], u[1]), ZoneCommandData(u[2], u[3])])
    got = meter.summary()
    tv = np.abs(np.diff(U, axis=0)).sum(axis=0) / (499 * h)
    hits = ((U[10:] <= 1e-9) | (U[10:] >= 1.0 - 1e-9)).mean(axis=0)
    for i in range(2):
        for j, valve in enumerate(('pfcv', 'pprv')):
            assert got[i][valve]['total_variation_per_s'] == pytest.approx(tv[2 * i + j])
            assert got[i][valve]['at_limit_fraction'] == pytest.approx(hits[2 * i + j])
    assert 0.05 < hits.min() < 0.5  # the draw does hit the limits: the check is not vacuous
