"""Valve effort of a run, counted every control step (a wear and chattering proxy).

Per zone and valve: the fraction of steps after ``settle`` (1 s) whose command sits at a
limit of [0, 1] (within 1e-9), and the command's total variation per second,
TV = sum |u_k - u_(k-1)| / T. The runner counts them at the control rate, so they do not
depend on the publish rate; they end up in run.json (``final_state.valve_effort``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tbm_thrust_control.base import ZoneCommandData

EDGE = 1e-9


class EffortMeter:
    """Counts limit hits and total variation of the (PFCV, PPRV) commands of ``n`` zones."""

    def __init__(self, n: int, h: float, settle: float = 1.0) -> None:
        self.h, self.settle_steps = h, round(settle / h)
        self.prev = np.zeros((n, 2))
        self.tv = np.zeros((n, 2))
        self.at_limit = np.zeros((n, 2))
        self.steps = 0
        self.counted = 0

    def add(self, cmds: Sequence[ZoneCommandData]) -> None:
        """One control step's commands."""
        u = np.array([(c.pfcv_input, c.pprv_input) for c in cmds], dtype=float)
        if self.steps:
            self.tv += np.abs(u - self.prev)
        if self.steps >= self.settle_steps:
            self.at_limit += (u <= EDGE) | (u >= 1.0 - EDGE)
            self.counted += 1
        self.prev = u
        self.steps += 1

    def summary(self) -> list[dict[str, Any]]:
        """Per zone: {'pfcv': {...}, 'pprv': {...}} with ``at_limit_fraction`` (after the
        settle time) and ``total_variation_per_s`` (1/s)."""
        T = max(self.steps - 1, 1) * self.h
        out = []
        for i in range(len(self.prev)):
            out.append({valve: {
                'at_limit_fraction': float(self.at_limit[i, j] / max(self.counted, 1)),
                'total_variation_per_s': float(self.tv[i, j] / T)}
                for j, valve in enumerate(('pfcv', 'pprv'))})
        return out
