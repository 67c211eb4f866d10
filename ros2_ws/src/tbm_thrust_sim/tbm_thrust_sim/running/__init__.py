"""Running: one run's validated setup, the loops that step it, and its recording.

Each machine has its loops side by side: one zone (:mod:`.zone_runner`, the Python loop and
reference; :mod:`.zone_kernel`, the same steps compiled; :mod:`.zone_compiled`, which drives
that kernel block by block) and the shield (:mod:`.shield_runner`, :mod:`.shield_kernel`,
:mod:`.shield_compiled`). :mod:`.runsetup` validates a run's parameters before anything is
written; :mod:`.session` runs and records a scenario (bag + run.json), :mod:`.drive_runner` a
drive; :mod:`.record_blocks` turns the compiled loops' columns into bag records;
:mod:`.effort` meters the valves' effort; :mod:`.outdir` guards an ``--out`` directory (one
result of one kind, one writer at a time) and :mod:`.run_record` holds what every recorded
run shares.

Imports: :mod:`tbm_thrust_sim.plant`, :mod:`tbm_thrust_sim.scenarios`,
:mod:`tbm_thrust_sim.bags` and the controller package; never analysis, reports, sweeps or the
API.
"""
