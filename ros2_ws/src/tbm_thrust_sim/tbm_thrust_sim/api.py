"""Reusable functions behind ``tbm-sim`` (the CLI is thin glue over these, as in ros2cli).

The functions live in the rooms of their concern and are gathered here, the one import a
user's script needs: running a scenario and recording it (:mod:`.running.session`,
:mod:`.running.run_record`), figures of a bag (:mod:`.analysis.figures`). Nothing below this
module imports it.
"""

from __future__ import annotations

from tbm_thrust_sim.analysis.figures import plot_bag, plot_shield_bag
from tbm_thrust_sim.running.run_record import (
    DRIVE_ONLY,
    GROUPS,
    SHIELD_ONLY,
    RunResult,
    params_dict,
    parse_sets,
    prepare_out_dir,
    prepare_report_dir,
    require_complete,
    versions,
    worker_init,
)
from tbm_thrust_sim.running.session import run_scenario

__all__ = ['DRIVE_ONLY', 'GROUPS', 'SHIELD_ONLY', 'RunResult', 'params_dict', 'parse_sets',
           'plot_bag', 'plot_shield_bag', 'prepare_out_dir', 'prepare_report_dir',
           'require_complete', 'run_scenario', 'versions', 'worker_init']
