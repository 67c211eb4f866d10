"""``tbm-sim report paper-000``: seed 000's three conditions x {asmc, pid, pid-paper}, from bags.

Every number in the report is computed from a bag this module records (docs/INTERFACE.md),
set beside the paper's §4.1-4.3 text, with the physical bounds the paper's numbers run against:
a load step dips the speed by db/a at once (M/a ~ 0.3 ms), and under the sinusoidal load
A dP - a dv = dF, so pressure ripple trades against speed ripple (gain sweep, trade-off plot).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control import registry
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.analysis.plots import (
    TradeoffPoint,
    ZoneSeries,
    plot_tradeoff,
    plot_zone_response,
)
from tbm_thrust_sim.reports.sensors import sensor_section
from tbm_thrust_sim.running import run_record, session
from tbm_thrust_sim.scenarios import catalog as scenarios

CONTROLLERS = ('asmc', 'pid', 'pid-paper')
SCENARIOS = ('speed-regulation', 'load-step', 'load-disturbance')
FIGURE = {'speed-regulation': 'Fig. 5', 'load-step': 'Fig. 6', 'load-disturbance': 'Fig. 7'}
SWEEP_FACTORS = (0.1, 0.3, 1.0, 3.0, 10.0)
SWEEP_GAINS = {'asmc': ('lambda_f', 'h1'), 'pid': ('speed_kp', 'speed_ki'),
               'pid-paper': ('speed_kp', 'speed_ki')}
"""The main speed-loop gains scaled together in the trade-off sweep."""
SWEEP_SECONDS = 60.0
RIPPLE_WINDOW = 20.0  # s at the end of a sweep run

# seed 000 §4.1-4.2 text: (scenario, segment, signal, metric) -> (asmc, pid); SI units
PAPER: dict[tuple[str, int, str, str], tuple[float | None, float | None]] = {
    ('speed-regulation', 0, 'speed', 'overshoot'): (0.0, 0.13e-3),
    ('speed-regulation', 0, 'pressure', 'overshoot'): (0.0, 10e5),
    ('speed-regulation', 0, 'speed', 'settling_time'): (5.0, 15.0),
    ('speed-regulation', 1, 'speed', 'overshoot'): (None, 0.08e-3),
    ('speed-regulation', 1, 'pressure', 'overshoot'): (None, 5e5),
    ('speed-regulation', 1, 'speed', 'settling_time'): (3.0, 15.0),
    ('speed-regulation', 2, 'speed', 'overshoot'): (0.0, 0.08e-3),
    ('speed-regulation', 2, 'speed', 'settling_time'): (3.0, 15.0),
    ('load-step', 1, 'speed', 'overshoot'): (0.01e-3, 0.04e-3),
    ('load-step', 1, 'pressure', 'overshoot'): (1e5, 2.5e5),
    ('load-step', 1, 'speed', 'settling_time'): (1.5, 12.0),
    ('load-step', 2, 'speed', 'overshoot'): (None, 0.03e-3),
    ('load-step', 2, 'pressure', 'overshoot'): (None, 2.5e5),
    ('load-step', 2, 'speed', 'settling_time'): (2.0, 10.0),
}
UNITS = {'overshoot': {'speed': (1e3, 'mm/s'), 'pressure': (1e-5, 'bar')},
         'recovery_overshoot': {'speed': (1e3, 'mm/s'), 'pressure': (1e-5, 'bar')},
         'settling_time': {'speed': (1.0, 's'), 'pressure': (1.0, 's')},
         'iae': {'speed': (1e3, 'mm'), 'pressure': (1e-5, 'bar s')}}
DIGITS = {'mm/s': 4, 'bar': 2, 's': 2, 'mm': 3, 'bar s': 1, '%': 2, 'points': 0}


@dataclasses.dataclass(frozen=True)
class Target:
    """An acceptance target of issue 3 checked on the bags."""

    text: str
    measured: float | None
    limit: float
    unit: str

    @property
    def met(self) -> bool:
        """Measured and within the limit."""
        return self.measured is not None and self.measured <= self.limit


def ripple(path: Path, window: float = RIPPLE_WINDOW) -> tuple[float, float]:
    """(speed p-p m/s, chamber pressure p-p Pa) over the last ``window`` s of a bag."""
    zones, _ = analysis.load_zones(path)
    z = zones[0]
    last = z.t >= z.t[-1] - window
    return float(np.ptp(z.speed[last])), float(np.ptp(z.pressure[last]))


SENSOR_SEED = 7
"""Noise seed of the report's runs with the realistic sensors."""


Job = tuple[Path, str, str, tuple[str, ...], str]
"""(run directory, scenario, controller, --set items, sensor preset) of one report run."""

_DONE: dict[Path, Path | str] = {}
"""The runs made ahead by :func:`_prerun`: run directory -> bag, or the InputError's text."""


def _simulate(job: Job) -> Path | str:
    out, scenario, controller, sets, sensors = job
    try:
        result = session.run_scenario(scenario, controller, out, sets=sets, overwrite=True,
                                  progress=False, sensors=sensors, seed=SENSOR_SEED)
    except InputError as exc:  # e.g. the ASMC's Q1 check refuses a sweep's gains
        return str(exc)
    run_record.require_complete(result)
    return result.bag


def _prerun(jobs: Sequence[Job], workers: int) -> None:
    """Make every run of the report ahead, ``workers`` at a time (processes; the runs are
    independent and seeded, so their bags are those of one at a time)."""
    with ProcessPoolExecutor(max_workers=workers, initializer=run_record.worker_init,
                             initargs=(os.getpid(),)) as pool:
        for job, done in zip(jobs, pool.map(_simulate, jobs), strict=True):
            _DONE[job[0]] = done


def _run(out: Path, scenario: str, controller: str, sets: Sequence[str] = (),
         sensors: str = 'ideal') -> Path:
    done = _DONE.pop(out, None)
    if done is None:
        done = _simulate((out, scenario, controller, tuple(sets), sensors))
    if isinstance(done, str):
        raise InputError(done)
    return done


def _sweep_sets(ctrl: str, f: float) -> list[str]:
    defaults = registry.get(ctrl).defaults
    return [f'controller.{g}={getattr(defaults, g) * f}'
            for g in SWEEP_GAINS[ctrl]] + [f'run.duration={SWEEP_SECONDS}']


def _jobs(out: Path) -> list[Job]:
    """Every run of :func:`build`, in its order."""
    jobs: list[Job] = [(out / 'runs' / f'{scen}-{ctrl}', scen, ctrl, (), 'ideal')
                       for scen in SCENARIOS for ctrl in CONTROLLERS]
    jobs += [(out / 'sweep' / f'{ctrl}-x{f:g}', 'load-disturbance', ctrl,
              tuple(_sweep_sets(ctrl, f)), 'ideal')
             for ctrl in CONTROLLERS for f in SWEEP_FACTORS]
    jobs += [(out / 'runs-realistic' / f'{scen}-{ctrl}', scen, ctrl, (), 'realistic')
             for scen in SCENARIOS for ctrl in CONTROLLERS]
    return jobs


def _series(bag: Path, label: str) -> ZoneSeries:
    z = analysis.load_zones(bag)[0][0]
    return ZoneSeries(label=label, t=z.t, speed=z.speed, speed_sp=z.speed_sp,
                      pressure=z.pressure, pressure_sp=z.pressure_sp)


def sweep(out: Path, log: Callable[[str], None]) -> list[TradeoffPoint]:
    """Main speed-loop gain of each controller x SWEEP_FACTORS on load-disturbance."""
    points = []
    for ctrl in CONTROLLERS:
        for f in SWEEP_FACTORS:
            sets = _sweep_sets(ctrl, f)
            try:
                bag = _run(out / 'sweep' / f'{ctrl}-x{f:g}', 'load-disturbance', ctrl, sets)
            except InputError as exc:  # e.g. the ASMC's Q1 check refuses the gains
                log(f'  sweep {ctrl} x{f:g}: not run ({exc})')
                continue
            v_pp, p_pp = ripple(bag)
            points.append(TradeoffPoint(ctrl, f, v_pp, p_pp))
            log(f'  sweep {ctrl} x{f:g}: speed {v_pp * 1e3:.4f} mm/s p-p, '
                f'pressure {p_pp * 1e-5:.3f} bar p-p')
    return points


def dominated(points: Sequence[TradeoffPoint], label: str) -> list[TradeoffPoint]:
    """PID points (any other label) with both ripples smaller than ``label``'s default."""
    ref = next(p for p in points if p.label == label and p.gain_factor == 1.0)
    return [p for p in points if p.label != label and p.speed_pp < ref.speed_pp
            and p.pressure_pp < ref.pressure_pp]


def _fmt(value: float | None, scale: float, unit: str) -> str:
    return '–' if value is None else f'{value * scale:.{DIGITS[unit]}f}'


def build(out: Path, log: Callable[[str], None] = print, workers: int = 2) -> Path:
    """Run everything (``workers`` runs at a time), write ``out/report.md`` and the figures;
    return the report path."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = _jobs(out)
    log(f'{len(jobs)} runs, {workers} at a time')
    _prerun(jobs, workers)
    bags: dict[tuple[str, str], Path] = {}
    metrics: dict[tuple[str, str], dict[str, Any]] = {}
    for scen in SCENARIOS:
        for ctrl in CONTROLLERS:
            log(f'run {scen} / {ctrl}')
            bags[scen, ctrl] = _run(out / 'runs' / f'{scen}-{ctrl}', scen, ctrl)
            metrics[scen, ctrl] = analysis.analyze(bags[scen, ctrl])['zones']['0']
        plot_zone_response(out / f'{scen}.png', [_series(bags[scen, c], c) for c in CONTROLLERS],
                           f'{scen} ({FIGURE[scen]} layout, seed 000)',
                           error_limits=(0.2, 12.0))
    log('gain sweep on load-disturbance')
    points = sweep(out, log)
    plot_tradeoff(out / 'tradeoff.png', points,
                  f'load-disturbance: speed vs pressure ripple (last {RIPPLE_WINDOW:g} s), '
                  'gain sweep',
                  note="paper's claim: ASMC speed error similar to PID, pressure 'almost "
                       "stable'\n(near the y-axis at the PID's speed ripple)")
    real: dict[tuple[str, str], dict[str, Any]] = {}
    effort: dict[tuple[str, str, str], dict[str, Any]] = {}
    for scen in SCENARIOS:
        effort.update({('ideal', scen, c): _effort(bags[scen, c]) for c in CONTROLLERS})
        for ctrl in CONTROLLERS:
            log(f'run {scen} / {ctrl} with the realistic sensors')
            b = _run(out / 'runs-realistic' / f'{scen}-{ctrl}', scen, ctrl, sensors='realistic')
            real[scen, ctrl] = analysis.analyze(b)['zones']['0']
            effort['realistic', scen, ctrl] = _effort(b)
    text = render(metrics, bags, points) + sensor_section(metrics, real, effort,
                                                            targets=targets, seed=SENSOR_SEED)
    report = out / 'report.md'
    report.write_text(text)
    return report


def _effort(bag_path: Path) -> dict[str, Any]:
    """The run's valve effort (run.json beside the bag)."""
    import json
    info = json.loads((bag_path.parent / 'run.json').read_text())
    effort: dict[str, Any] = info['final_state']['valve_effort']
    return effort


def _pressure_target(seg: dict[str, Any], text: str) -> Target:
    """Pressure overshoot of a step: the metrics' one definition (beyond the settled value,
    tbm_thrust_control.metrics, as `tbm-sim analyze` prints it); the chamber settles on the
    load line off its set point, and that offset is shown beside it, not counted in it."""
    return Target(f'{text} (offset {seg["settled_offset"] * 1e-5:+.2f} bar on the load line)',
                  seg['overshoot'] * 1e-5, 1.0, 'bar')


def targets(metrics: dict[tuple[str, str], dict[str, Any]],
            points: Sequence[TradeoffPoint] | None, ctrl: str = 'asmc') -> list[Target]:
    """Issue 3's acceptance targets for ``ctrl``, measured (the sweep target needs
    ``points``)."""
    sr, ls = metrics['speed-regulation', ctrl], metrics['load-step', ctrl]
    out = [Target('speed-regulation: initial speed overshoot (% of step)',
                  sr['speed'][0]['overshoot_pct'], 2.0, '%'),
           Target('speed-regulation: initial speed settling', sr['speed'][0]['settling_time'],
                  5.0, 's')]
    for i in (1, 2):
        out.append(Target(f'speed-regulation: speed step {i} settling',
                          sr['speed'][i]['settling_time'], 3.0, 's'))
    for i in (0, 1, 2):
        out.append(_pressure_target(sr['pressure'][i],
                                    f'speed-regulation: pressure overshoot, segment {i}'))
    for i in (1, 2):
        out.append(Target(f'load-step: speed settling after load change {i}',
                          ls['speed'][i]['settling_time'], 2.0, 's'))
        out.append(_pressure_target(ls['pressure'][i],
                                    f'load-step: pressure overshoot after load change {i}'))
    if points is not None:
        out.append(Target(f'load-disturbance: other sweep points dominating the {ctrl} '
                          'default', float(len(dominated(points, ctrl))), 0.0, 'points'))
    return out


def comparison(metrics: dict[tuple[str, str], dict[str, Any]]) -> list[str]:
    """How asmc compares with the ITAE-tuned pid, metric by metric (Markdown lines)."""
    rows = ['| condition | segment | signal | metric | asmc | pid | better |',
            '|---|---|---|---|---|---|---|']
    better = worse = 0
    for scen in ('speed-regulation', 'load-step'):
        for signal in ('speed', 'pressure'):
            for seg, (a, b) in enumerate(zip(metrics[scen, 'asmc'][signal],
                                             metrics[scen, 'pid'][signal], strict=True)):
                # load-step's first segment is speed-regulation's (same set point and
                # ground): shown, counted once; the pressure rows follow the speed through
                # P = (a v + b)/A: shown, not counted as independent wins
                counted = signal == 'speed' and not (scen == 'load-step' and seg == 0)
                for metric in ('settling_time', 'overshoot', 'iae'):
                    if metric == 'overshoot' and a['overshoot_pct'] is None:
                        metric = 'recovery_overshoot'  # a disturbance: the dip is physics
                    va, vb = a[metric], b[metric]
                    # differences below the resolution of the metric are no win: 5 %, and
                    # 1 % of the set point (overshoot) or 50 ms (settling)
                    floor = {'settling_time': 0.05, 'iae': 0.0}.get(
                        metric, 0.01 * abs(a['setpoint']))
                    if va is None or vb is None:
                        verdict = '–'
                    elif (abs(va - vb) <= max(0.05 * max(abs(va), abs(vb)), floor)
                          or max(va, vb) == 0):
                        verdict = 'same'
                    elif va < vb:
                        verdict = 'asmc'
                        better += counted
                    else:
                        verdict = 'pid'
                        worse += counted
                    if not counted and verdict in ('asmc', 'pid'):
                        verdict += ' (not counted)'

                    scale, unit = UNITS[metric][signal]
                    rows.append(f'| {scen} | {seg} | {signal} | {metric.replace("_", " ")} '
                                f'({unit}) | {_fmt(va, scale, unit)} | {_fmt(vb, scale, unit)}'
                                f' | {verdict} |')
    summary = (f'`asmc` is better than the ITAE-tuned `pid` in {better} and worse in {worse} '
               'of the independent comparisons (speed, each segment once; differences within '
               '5 %, 1 % of the set point or 50 ms count as the same; for a load change the '
               'overshoot on the way back, not the dip; the pressure rows are tied to the speed '
               'by the load line and load-step\'s first segment repeats speed-regulation\'s). '
               'The paper '
               'compares against a slow PID, which `pid-paper` reproduces; its "70-80 % '
               'faster" holds against that one, not against a tuned PI.')
    return [summary, '', *rows]


def render(metrics: dict[tuple[str, str], dict[str, Any]], bags: dict[tuple[str, str], Path],
           points: Sequence[TradeoffPoint]) -> str:
    """The Markdown report."""
    p = ZoneParams()
    g = scenarios.get('load-step').segments
    dip_bound = (g[1].ground.b - g[0].ground.b) / g[0].ground.a
    lines = ['# Seed 000 reproduction: ASMC vs PID (Xing et al. 2025, Machines 13:213)', '',
             'All numbers are computed from the bags under `runs/` (`tbm-sim analyze` gives the '
             'same). Overshoot: peak of the transient beyond the settled value, in the step\'s '
             'direction (a signal settling off its set point, as the chamber pressure does on '
             'the load line, has an offset, shown with the targets, not an overshoot; for a '
             'load change with constant set point: the immediate dip, the peak deviation; the '
             'overshoot on the way back is given beside it under "Physics"; docs/INTERFACE.md, '
             '"Metrics"); settling: until the signal stays within '
             '±2 % of the set point; pressure is the chamber pressure against the pressure set '
             'point. The controllers read the ideal sensors here (exact pressure and stroke '
             'every step); the realistic sensors follow at the end.', '',
             '## Our numbers beside the paper', '',
             '| condition | segment | metric | asmc | pid | pid-paper | paper ASMC | paper PID |',
             '|---|---|---|---|---|---|---|---|']
    for (scen, seg, signal, metric), (paper_asmc, paper_pid) in PAPER.items():
        scale, unit = UNITS[metric][signal]
        ours = [metrics[scen, c][signal][seg][metric] for c in CONTROLLERS]
        lines.append(f'| {scen} | {seg} ({metrics[scen, "asmc"][signal][seg]["t_start"]:.0f} s)'
                     f' | {signal} {metric.replace("_", " ")} ({unit}) | '
                     + ' | '.join(_fmt(v, scale, unit) for v in ours)
                     + f' | {_fmt(paper_asmc, scale, unit)} | {_fmt(paper_pid, scale, unit)} |')
    lines += ['', '## `asmc` against the tuned `pid`', '', *comparison(metrics), '',
              '## Targets for `asmc` (issue 3)', '', '| target | measured | limit | met |',
              '|---|---|---|---|']
    for t in targets(metrics, points):
        lines.append(f'| {t.text} | {_fmt(t.measured, 1.0, t.unit)} {t.unit} | ≤ {t.limit:g} '
                     f'{t.unit} | {"yes" if t.met else "**no**"} |')
    ls = {c: metrics['load-step', c]['speed'] for c in CONTROLLERS}
    lines += ['', '## Physics the numbers face', '',
              f'- **Load step, immediate speed dip.** The piston pole a/M = '
              f'{g[0].ground.a / p.M:.0f} 1/s (M/a = {p.M / g[0].ground.a * 1e3:.2f} ms): the '
              f'speed drops by Δb/a = {dip_bound * 1e3:.3f} mm/s at once when b rises by 30 kN, '
              'whatever the controller. Measured peak speed deviation after the load steps '
              '(mm/s): ' + ', '.join(
                  f'{c} {ls[c][1]["overshoot"] * 1e3:.3f} / {ls[c][2]["overshoot"] * 1e3:.3f}'
                  for c in CONTROLLERS)
              + '. The overshoot during the recovery (beyond the set point on the way back, '
                'the paper\'s likely meaning) (mm/s): ' + ', '.join(
                  f'{c} {ls[c][1]["recovery_overshoot"] * 1e3:.4f} / '
                  f'{ls[c][2]["recovery_overshoot"] * 1e3:.4f}' for c in CONTROLLERS)
              + '. The paper\'s ≈0.01 mm/s (ASMC) and ≈0.04 mm/s (PID) cannot be the dip, '
                'which no controller acting through the oil column can avoid with a = 2e8 '
                'N/(m/s).',
              f'- **Steady state ties speed to pressure**: P = (a v + b)/A, '
              f'1 bar ↔ {p.A / 2e8 * 1e5 * 1e3:.4f} mm/s. The chamber pressure settles on '
              'the load line, 0.3–0.8 bar below the tables\' pressure set points; the '
              'pressure loops regulate the relief setting P1, which caps the chamber pressure.',
              '- **Sinusoidal load**: A ΔP − a Δv ≈ ΔF. Holding speed forces ±ΔF/A = ±3.2 bar '
              'into the pressure (and the relief at 64 bar clips the peaks); holding pressure '
              'forces ±ΔF/a = ±0.05 mm/s into the speed. The sweep below shows each '
              'controller\'s trade-off.', '',
              '## Load-disturbance trade-off', '', '![trade-off](tradeoff.png)', '',
              '| controller | gain factor | speed ripple (mm/s p-p) | pressure ripple (bar p-p) |',
              '|---|---|---|---|']
    for pt in points:
        lines.append(f'| {pt.label} | {pt.gain_factor:g} | {pt.speed_pp * 1e3:.4f} | '
                     f'{pt.pressure_pp * 1e-5:.3f} |')
    dom = dominated(points, 'asmc')
    lines += ['', ('No PID tuning of the sweep has both smaller speed ripple and smaller '
                   'pressure ripple than the `asmc` default.') if not dom else
              ('**The `asmc` default is dominated** by: ' + ', '.join(
                  f'{d.label} x{d.gain_factor:g}' for d in dom) + '.'), '',
              '## Figures', '']
    for scen in SCENARIOS:
        lines.append(f'![{scen}]({scen}.png)')
    lines.append('')
    return '\n'.join(lines)
