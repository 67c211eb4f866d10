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
        self.prev = [0.0] * (2 * n)  # plain floats: a few zones, every step
        self.tv = [0.0] * (2 * n)
        self.at_limit = [0] * (2 * n)
        self.steps = 0
        self.counted = 0

    def add(self, cmds: Sequence[ZoneCommandData]) -> None:
        """One control step's commands."""
        first, counting = self.steps == 0, self.steps >= self.settle_steps
        prev, tv, hits = self.prev, self.tv, self.at_limit
        for i, c in enumerate(cmds):
            for j, u in ((2 * i, c.pfcv_input), (2 * i + 1, c.pprv_input)):
                if not first:
                    tv[j] += abs(u - prev[j])
                if counting and (u <= EDGE or u >= 1.0 - EDGE):
                    hits[j] += 1
                prev[j] = u
        self.counted += counting
        self.steps += 1

    def state_array(self) -> np.ndarray:
        """The meter as one array (the compiled loops' layout, zone_kernel.effort_add): prev,
        TV, hits per channel, then steps, counted, settle steps."""
        return np.array([*self.prev, *self.tv, *self.at_limit, self.steps, self.counted,
                         self.settle_steps], dtype=float)

    def load_array(self, a: np.ndarray) -> None:
        """Take the state of :meth:`state_array`'s layout back."""
        c = len(self.prev)
        self.prev = a[:c].tolist()
        self.tv = a[c:2 * c].tolist()
        self.at_limit = [int(v) for v in a[2 * c:3 * c]]
        self.steps, self.counted = int(a[3 * c]), int(a[3 * c + 1])

    def summary(self) -> list[dict[str, Any]]:
        """Per zone: {'pfcv': {...}, 'pprv': {...}} with ``at_limit_fraction`` (after the
        settle time) and ``total_variation_per_s`` (1/s)."""
        T = max(self.steps - 1, 1) * self.h
        out = []
        for i in range(len(self.prev) // 2):
            out.append({valve: {
                'at_limit_fraction': float(self.at_limit[2 * i + j] / max(self.counted, 1)),
                'total_variation_per_s': float(self.tv[2 * i + j] / T)}
                for j, valve in enumerate(('pfcv', 'pprv'))})
        return out
