"""Scenarios and drives: what a run asks of the machine.

The scenario catalogue (:mod:`.catalog`: the papers' set points, loads and ground changes),
designed tunnel axes (:mod:`.alignment`, with the shipped ``alignments/*.yaml``), the guidance
system's view of the shield against the axis (:mod:`.guidance`) and the ring-by-ring drives
along it (:mod:`.drive`).

Imports: :mod:`tbm_thrust_sim.plant` and the controller package; never the runners, bags,
analysis, reports or the API.
"""
