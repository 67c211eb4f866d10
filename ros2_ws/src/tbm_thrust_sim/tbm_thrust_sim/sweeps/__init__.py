"""Sweeps: many runs of one scenario.

Monte Carlo over a zone (:mod:`.montecarlo`, one vectorised batch) and over whole machines
(:mod:`.montecarlo_shield`), the executor that runs members in this process, a process pool or
on Dask (:mod:`.executor`), and the long health soak (:mod:`.soak`).

Imports: running, analysis, scenarios, plant and bags; never the API or the CLI.
"""
