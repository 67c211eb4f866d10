"""``tbm-sim report paper-001``: seed 001's rectification on the coupled machine, from bags.

Runs ``attitude-rectification`` (ideal-moment actuators: the paper's setting) with the ``smc``
attitude controller, and ``attitude-rectification-zones`` (moments from the four hydraulic
zones) for every (zone controller x attitude controller) pair, 60 min each, two at a time,
and sets the tracking-error bands beside the paper's (pitch -0.03...+0.02 mm/m, yaw
-0.013...+0.012 mm/m) and beside the open-loop bound of the disturbance w/(J omega^2).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.analysis.attitude_metrics import PAPER_BAND
from tbm_thrust_sim.analysis.plots import AttitudeSeries, plot_attitude
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.running import run_record, session

MM_PER_M = 1e-3  # rad
PAIRS = (('pid', 'smc'), ('pid', 'pid'), ('asmc', 'smc'), ('asmc', 'pid'))
IDEAL = ('pid', 'smc')


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the report: label, scenario, zone and attitude controller."""

    label: str
    scenario: str
    zone: str
    attitude: str
    sensors: str = 'ideal'


SENSOR_SEED = 7
"""Noise seed of the realistic-sensor run."""


def runs() -> list[Run]:
    """The ideal-moment run, the four zones-mode pairs, and pid+smc with the realistic
    sensors (a 1 Hz guidance fix, 1 s late: its own slow attitude loop, docs/MODEL.md)."""
    out = [Run('ideal-moment smc', 'attitude-rectification', *IDEAL)]
    out += [Run(f'zones {z}+{a}', 'attitude-rectification-zones', z, a) for z, a in PAIRS]
    out.append(Run('realistic sensors, zones pid+smc', 'attitude-rectification-zones',
                   'pid', 'smc', 'realistic'))
    return out


FULL_DURATION = 3600.0
"""Seed 001's runs last 60 min: verdicts on the bands only for runs that long."""


def _run(args: tuple[Run, str, float | None]) -> str:
    run, out, duration = args
    sets = [] if duration is None else [f'run.duration={duration}']
    result = session.run_scenario(run.scenario, run.zone, Path(out),
                              attitude_controller=run.attitude, overwrite=True, sets=sets,
                              progress=False, sensors=run.sensors, seed=SENSOR_SEED)
    run_record.require_complete(result)
    return str(result.bag)


def open_loop_bound(p: AttitudeParams) -> float:
    """Amplitude (mm/m) of the disturbance's response with no control: w / (J omega^2)."""
    return p.w_amp / (p.J * p.w_omega**2) / MM_PER_M


def build(out: Path, duration: float | None = None, log: Callable[[str], None] = print,
          workers: int = 2) -> Path:
    """Run every pair, write report.md, results.json and the two figures."""
    out.mkdir(parents=True, exist_ok=True)
    plan = runs()
    jobs = [(r, str(out / 'runs' / r.label.replace(', ', '-').replace(' ', '-')
                     .replace('+', '_')), duration) for r in plan]
    for r in plan:
        log(f'run {r.scenario}: zones {r.zone}, attitude {r.attitude}')
    with ProcessPoolExecutor(max_workers=workers, initializer=run_record.worker_init,
                             initargs=(os.getpid(),)) as pool:
        bags = list(pool.map(_run, jobs))
    results: dict[str, Any] = {}
    records = {}
    for r, b in zip(plan, bags, strict=True):
        res = analysis.analyze_shield(Path(b))
        info = json.loads((Path(b).parent / 'run.json').read_text())
        results[r.label] = {'scenario': r.scenario, 'zone_controller': r.zone,
                            'attitude_controller': r.attitude, 'sensors': r.sensors,
                            'wall_time_s':
                            info.get('wall_time_s'), 'events': info['final_state'].get(
                                'events', []), **res}
        records[r.label] = analysis.load_attitude(Path(b))
    area = json.loads((Path(bags[0]).parent / 'run.json').read_text())['parameters'][
        'plant']['A']
    for plane, idx, labels in (('pitch', (0, 2), ('top', 'bottom')),
                               ('yaw', (1, 3), ('right', 'left'))):
        series = [AttitudeSeries(label=label, t=rec.t, angle=getattr(rec, plane),
                                 angle_sp=getattr(rec, f'{plane}_sp'),
                                 rate=getattr(rec, f'{plane}_rate'),
                                 forces=rec.zone_pressure[:, list(idx)] * area)
                  for label, rec in records.items()]
        plot_attitude(out / f'{plane}.png', plane, series, labels,
                      f'{plane}: seed 001 Figs. {"4-6" if plane == "pitch" else "7-9"} layout',
                      band=PAPER_BAND[plane])
    (out / 'results.json').write_text(json.dumps(results, indent=2) + '\n')
    report = out / 'report.md'
    report.write_text(render(results, open_loop_bound(AttitudeParams())))
    return report


def _realistic_lines(results: dict[str, Any]) -> list[str]:
    """What the realistic-sensor runs' spectra show, in words."""
    out = []
    for label, r in results.items():
        if r.get('sensors', 'ideal') == 'ideal':
            continue
        lines = ', '.join(f'{plane} {m["frequency"]:.2f} Hz ({m["amplitude"] / MM_PER_M:.3f} '
                          f'mm/m{"" if m["explained"] else ", not the disturbance"})'
                          for plane, m in r['attitude'].items())
        out.append(f'- {label}: strongest spectral lines {lines}. A line that is not the '
                   'disturbance is the loop\'s own, from the 1 Hz, 1 s late fixes (not '
                   'investigated further); the band is mostly the guidance noise and that line.')
    return out


def render(results: dict[str, Any], bound: float) -> str:
    """The Markdown report (bands in mm/m); ``bound``: the open-loop amplitude w/(J w^2)."""
    duration = max(r['duration'] for r in results.values())
    lines = ['# Seed 001 reproduction on the coupled machine (Yue et al. 2011)', '',
             f"Pitch 35′ → 30′ and yaw 48′ → 43′ over {duration / 60:.1f} min, parameter "
             'variations and disturbance w = 20 sin(10 t) kN·m of seed 001 §4 on; the shield '
             'and its four zones as one rigid machine (docs/MODEL.md), the cascade of '
             'docs/CONTROL.md. Error = desired − actual, after the transient, from the bags '
             'under `runs/` (`tbm-sim report paper-001 --out DIR` makes them again, ~35 min on '
             '2 cores; `results.json` holds every metric).', '',
             '| run | plane | band (mm/m) | p-p (mm/m) | × paper width | ÷ open loop | '
             'RMS (mm/m) | transient (s) | peak in transient | line (Hz) | events |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    worst: dict[str, float] = {}
    inside: dict[str, bool] = {}
    explained = True
    for label, r in results.items():
        for plane, m in r['attitude'].items():
            lo, hi = PAPER_BAND[plane]
            ratio = m['peak_to_peak'] / MM_PER_M / (hi - lo)
            if label.startswith('zones'):
                worst[plane] = max(worst.get(plane, 0.0), ratio)
                inside[plane] = inside.get(plane, True) and (
                    lo <= m['low'] / MM_PER_M and m['high'] / MM_PER_M <= hi)
                explained = explained and bool(m['explained'])
            lines.append(
                f'| {label} | {plane} | {m["low"] / MM_PER_M:+.4f} … {m["high"] / MM_PER_M:+.4f}'
                f' | {m["peak_to_peak"] / MM_PER_M:.4f} | {ratio:.2f}× | '
                f'{m["peak_to_peak"] / MM_PER_M / (2 * bound):.2f} | {m["rms"] / MM_PER_M:.4f}'
                f' | {m["transient"]:.1f} | {m["peak_initial"] / MM_PER_M:.3f} | '
                f'{m["frequency"]:.2f}{"" if m["explained"] else " (not w)"} | '
                f'{len(r["events"])} |')
    short = duration < FULL_DURATION - 1.0  # the last sample is one publish period early
    lines += ['', f'Paper bands: pitch {PAPER_BAND["pitch"][0]:+.3f} … '
              f'{PAPER_BAND["pitch"][1]:+.3f} (width 0.050), yaw {PAPER_BAND["yaw"][0]:+.3f}'
              f' … {PAPER_BAND["yaw"][1]:+.3f} (width 0.025) mm/m. "÷ open loop": the '
              'peak to peak against the disturbance\'s response with no control about the tail '
              f'pivot, w/(J ω²) = {bound:.4f} mm/m amplitude ({2 * bound:.4f} mm/m peak to '
              'peak).', '', '## Reading', '']
    if short:
        lines.append(f'- **No verdict**: these runs last {duration:g} s, shorter than seed '
                     f"001's {FULL_DURATION / 60:g} min; the bands above are not comparable "
                     "with the paper's.")
    for plane in ('pitch', 'yaw'):
        if plane in worst and not short:
            lines.append(
                f'- zones, {plane}: worst pair {worst[plane]:.2f}× the paper\'s band width — '
                'goal ≤ 2×: ' + ('**met**' if worst[plane] <= 2.0 else '**not met**')
                + '; inside the paper\'s band itself: '
                + ('yes.' if inside[plane] else '**no**.'))
    lines += [
        '- With the ideal sensors no limit cycle: after the transient the one spectral line '
        'of every error is the '
        'disturbance\'s 10 rad/s (1.59 Hz)' + ('' if explained else ' — **except where marked '
                                                 '"not w"**') + '. Its peak to peak is above '
        'the paper\'s yaw band width: that is the physics bound, not a cycle. The shield '
        'answers w(t) with 0.064 mm/m peak to peak with no control; the attitude loop through '
        'the zones can only be as fast as the modulus-margin limit allows (16 rad/s, max|S| ≤ '
        '1.84 over the ring behind the 30 rad/s pressure loops), where |S(10 rad/s)| is '
        '0.57–0.65 (smc) and 0.73–0.85 (pid) on the linear design (docs/CONTROL.md) — the '
        'measured ratios above. Going lower needs a faster pressure loop (faster PPRVs) or an '
        'internal model of the 10 rad/s tone (not built).',
        '- Zone controllers `pid` and `asmc` give the same bands: in the machine mode both '
        'feed the PFCV and close the same chamber-pressure loop; they differ only in how the '
        'PPRV is driven to its setting.',
        *_realistic_lines(results),
        '- With the realistic sensors (the guidance system\'s pitch and yaw once a second, '
        'a second late, σ 0.05 mm/m; docs/MODEL.md) no attitude loop can run at 16 rad/s: '
        'the preset\'s loop runs at 0.2 rad/s (c = 0.05, ε = 0.1 1/s, rate observer '
        '0.5 rad/s) and leaves the disturbance to the shield\'s open-loop response; its '
        'bands are those of a real machine\'s sensing, not comparable with the paper\'s.',
        '- ideal-moment uses seed 001\'s own gains (δ = 0.02 / 0.01 mm/m/s): the moments act '
        'at once, so the paper\'s ~260 rad/s loop is possible there.', '',
        '![pitch](pitch.png)', '', '![yaw](yaw.png)', '']
    return '\n'.join(lines)
