"""In-memory sink for the runner: keeps one zone's signals as arrays (tuning, sweeps).

Reports and tests compute their metrics from bags (docs/INTERFACE.md); a Trace is for the inner loop
of an optimiser or a sweep, where writing and re-reading a bag per evaluation would dominate.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tbm_thrust_sim.analysis.bag_analysis import ZoneRecord


class Trace:
    """Runner sink collecting zone ``zone_id``'s state and set point per published sample."""

    def __init__(self, zone_id: int = 0) -> None:
        self.zone_id = zone_id
        self._state = f'/zone_{zone_id}/state'
        self._setpoint = f'/zone_{zone_id}/setpoint'
        self.rows: list[tuple[float, float, float, float]] = []
        self.sps: list[tuple[float, float]] = []

    def __call__(self, topic: str, msgtype: str, msg: dict[str, Any], stamp_ns: int) -> None:
        """Sink signature of :func:`tbm_thrust_sim.running.zone_runner.simulate`."""
        if topic.endswith(self._state):
            self.rows.append((stamp_ns * 1e-9, msg['speed'], msg['pressure'],
                              msg['pprv_pressure']))
        elif topic.endswith(self._setpoint):
            self.sps.append((msg['speed'], msg['pressure']))

    def record(self) -> ZoneRecord:
        """The collected samples (set points published with each state sample)."""
        s = np.array(self.rows)
        r = np.array(self.sps)
        return ZoneRecord(zone_id=self.zone_id, t=s[:, 0], speed=s[:, 1], pressure=s[:, 2],
                          pprv_pressure=s[:, 3], speed_sp=r[:, 0], pressure_sp=r[:, 1])
