"""Shared fixtures: one recorded run per scenario, made once per test session.

The end-to-end tests analyse bags written by the real CLI path (``api.run_scenario``), so the
bag format, the runner and the metrics are checked together, as a user would use them.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tbm_thrust_sim import api


@pytest.fixture(scope='session')
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, str], Path]:
    """``recorded_run(scenario, controller)`` -> run directory, simulated once per session."""
    cache: dict[tuple[str, str], Path] = {}

    def get(scenario: str, controller: str = 'pid') -> Path:
        key = (scenario, controller)
        if key not in cache:
            out = tmp_path_factory.mktemp(f'{scenario}-{controller}')
            api.run_scenario(scenario, controller, out, progress=False)
            cache[key] = out
        return cache[key]

    return get


def _ieee_bits(x: Any) -> Any:
    """x with every float as its IEEE bits (so -0.0 != 0.0 and NaN == NaN), recursively."""
    if isinstance(x, float):
        return ('f', np.float64(x).view(np.int64).item())
    if isinstance(x, dict):
        return {k: _ieee_bits(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_ieee_bits(v) for v in x]
    return x


@pytest.fixture
def as_bits() -> Callable[[Any], Any]:
    """A function giving a message dict / result with every float as its IEEE bits: compare
    two runs bit for bit with ``==``."""
    return _ieee_bits
