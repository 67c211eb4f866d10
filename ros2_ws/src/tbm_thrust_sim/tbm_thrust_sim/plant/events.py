"""Plant events (a jack at the end of its stroke, fully retracted, back on the ring; a stage
solve that did not settle), reported in ``run.json`` and as ``/diagnostics`` in the bag.

Nothing in the plant is clamped silently: when the kernel raises an event bit the runner hands
the new state here, which names the zone(s) and writes one ``diagnostic_msgs/DiagnosticArray``
(level WARN) at the event's simulation time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from tbm_thrust_control import messages as m
from tbm_thrust_sim.plant import machine_kernel as kernel
from tbm_thrust_sim.plant.machine import MachineModel, MachineState

Sink = Callable[[str, str, dict, int], None]


class EventLog:
    """Collects events as JSON-ready dicts (``log``) and writes them to ``sink``."""

    def __init__(self, sink: Sink, zone_ids: list[int]) -> None:
        self.sink = sink
        self.zone_ids = zone_ids
        self.log: list[dict[str, Any]] = []
        self._newton = 0
        self._retracted = [False] * len(zone_ids)

    def record(self, t: float, bits: int, contact: np.ndarray, strokes: np.ndarray,
               extension: np.ndarray) -> None:
        """Events of the step that ended at t (s): ``bits`` from the kernel, the jacks'
        contact flags, strokes and kinematic extensions after the step."""
        found: list[tuple[str, int, float]] = []
        for k, zid in enumerate(self.zone_ids):
            if bits & kernel.EVENT_STROKE_END and contact[k] == 0.0:
                found.append(('stroke-end', zid, float(strokes[k])))
            if bits & kernel.EVENT_CONTACT and contact[k] > 0.0:
                found.append(('contact', zid, float(strokes[k])))
            retracted = extension[k] < 0.0
            if bits & kernel.EVENT_STROKE_START and retracted and not self._retracted[k]:
                found.append(('stroke-start', zid, float(extension[k])))
            self._retracted[k] = retracted
        if bits & kernel.EVENT_NEWTON:
            self._newton += 1
            if self._newton == 1:
                found.append(('stage-not-converged', -1, 0.0))
        stamp = round(t * 1e9)
        statuses = []
        for kind, zid, value in found:
            entry: dict[str, Any] = {'t': t, 'event': kind}
            if zid >= 0:
                entry.update({'zone': zid, 'stroke': value})
                name = f'tbm/zone_{zid}/cylinder'
                text = {'stroke-end': 'end of stroke: the jack left the ring',
                        'contact': 'the jack is back on the ring',
                        'stroke-start': 'fully retracted (outside the model)'}[kind]
                values = {'stroke_m': f'{value:.6f}', 'event': kind}
            else:
                name, text, values = 'tbm/plant/integrator', kind, {'event': kind}
            self.log.append(entry)
            statuses.append((m.DIAG_WARN, name, text, values))
        if statuses:
            self.sink(m.DIAGNOSTICS, m.DIAGNOSTIC_ARRAY, m.diagnostic_array(stamp, statuses),
                      stamp)

    def record_step(self, t: float, bits: int, model: MachineModel,
                    state: MachineState) -> None:
        """:meth:`record` for the machine state after a step that raised ``bits``."""
        self.record(t, bits, state.contact, model.strokes(state), model.extension(state.S))

    def summary(self) -> dict[str, Any]:
        """JSON-ready: the events and how many steps had an unsettled stage solve."""
        return {'events': self.log, 'unsettled_steps': self._newton}
