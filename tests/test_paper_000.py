"""Seed 000 reproduction targets (issue 3), measured on bags written by the embedded runner.

Cross-package: the ASMC (tbm_thrust_control) on the plant (tbm_thrust_sim), metrics by
`tbm-sim analyze`'s code path. Limits are the issue's, not fitted to our numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from tbm_thrust_control import registry
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.api import run_scenario
from tbm_thrust_sim.reports import paper000 as report_paper000

MM_S, BAR = 1e-3, 1e5


def metrics(run_dir: Path) -> dict[str, Any]:
    return analysis.analyze(run_dir)['zones']['0']


def test_speed_regulation(recorded_run: Callable[[str, str], Path]) -> None:
    m = metrics(recorded_run('speed-regulation', 'asmc'))
    first, up, down = m['speed']
    assert first['overshoot_pct'] <= 2.0
    assert first['settling_time'] <= 5.0
    assert up['settling_time'] <= 3.0
    assert down['settling_time'] <= 3.0
    for seg in m['pressure']:
        assert seg['overshoot'] <= 1.0 * BAR


def test_load_step(recorded_run: Callable[[str, str], Path]) -> None:
    m = metrics(recorded_run('load-step', 'asmc'))
    for seg in m['speed'][1:]:
        assert seg['settling_time'] <= 2.0
        # the immediate dip is physics, not control: db/a = 30 kN / 2e8 N/(m/s)
        assert seg['overshoot'] == pytest.approx(30e3 / 2e8, rel=0.02)
    for seg in m['pressure'][1:]:
        assert seg['overshoot'] <= 1.0 * BAR


def test_asmc_default_not_dominated_on_disturbed_load(tmp_path: Path) -> None:
    """No PID tuning has both smaller speed and smaller pressure ripple (Table 4 load)."""
    def ripple(controller: str, sets: list[str]) -> tuple[float, float]:
        out = tmp_path / f'{controller}-{len(sets)}-{abs(hash(tuple(sets)))}'
        bag = run_scenario('load-disturbance', controller, out, progress=False,
                           sets=[*sets, 'run.duration=40']).bag
        return report_paper000.ripple(bag, window=15.0)

    asmc_v, asmc_p = ripple('asmc', [])
    assert asmc_v > 0
    assert asmc_p > 0
    for factor in (0.3, 1.0, 3.0):
        for ctrl in ('pid', 'pid-paper'):
            d = registry.get(ctrl).defaults
            v, p = ripple(ctrl, [f'controller.speed_kp={d.speed_kp * factor}',
                                 f'controller.speed_ki={d.speed_ki * factor}'])
            assert not (v < asmc_v and p < asmc_p), (ctrl, factor, v, p, asmc_v, asmc_p)


def test_report_and_analyze_give_one_pressure_overshoot(
        recorded_run: Callable[[str, str], Path]) -> None:
    """`tbm-sim analyze` and `tbm-sim report paper-000` read the same overshoot off the same
    run (the review found 0.34 vs 0.00 bar for load-step's down-step). The down-step's chamber
    falls onto the load line 0.34 bar below its set point: an offset, not an overshoot."""
    metrics_by = {(scen, 'asmc'): metrics(recorded_run(scen, 'asmc'))
                  for scen in ('speed-regulation', 'load-step')}
    targets = {t.text.split(' (')[0]: t for t in report_paper000.targets(metrics_by, None)}
    down = metrics_by['load-step', 'asmc']['pressure'][2]
    assert targets['load-step: pressure overshoot after load change 2'].measured == (
        down['overshoot'] * 1e-5)
    for scen, label, segs in (('speed-regulation', 'pressure overshoot, segment {}', (0, 1, 2)),
                              ('load-step', 'pressure overshoot after load change {}', (1, 2))):
        for i in segs:
            seg = metrics_by[scen, 'asmc']['pressure'][i]
            t = targets[f'{scen}: {label.format(i)}']
            assert t.measured == seg['overshoot'] * 1e-5
            assert f'offset {seg["settled_offset"] * 1e-5:+.2f} bar' in t.text
    assert down['step'] < 0.0
    assert down['settled_offset'] < -0.3 * BAR  # settles on the load line below the set point
    assert down['overshoot'] < 0.01 * BAR  # and never passes that settled value
