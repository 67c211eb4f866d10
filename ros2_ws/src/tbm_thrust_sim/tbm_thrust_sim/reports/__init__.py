"""Reports: the papers' reproductions and the steering report.

Seed 000 (:mod:`.paper000`, with its sensor section :mod:`.sensors`), seed 001
(:mod:`.paper001`) and the steering report (:mod:`.steering`): each runs its scenarios through
:mod:`tbm_thrust_sim.running`, analyses the bags and writes ``report.md`` and figures.

Imports: running, analysis, scenarios, plant and bags; never the API or the CLI.
"""
