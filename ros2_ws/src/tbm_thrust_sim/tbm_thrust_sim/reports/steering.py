"""``tbm-sim report steering``: drives along the shipped DTAs on the coupled plant, judged like
a guidance display (docs/STEERING.md).

Runs ``drive-s-curve`` and ``drive-sag`` with the ``lookahead`` steering on the four zones
(pid zone controllers, smc attitude controller, ideal sensors), ``drive-s-curve`` again with
the realistic sensors (guidance 1 Hz, 1 s late, 2 mm noise) and, as the baseline, half a
ring of ``drive-s-curve`` without steering (``none``); two at a time. Writes ``steering.png`` (the
deviations of head and tail against the tolerance bands over the station, and the attitude
against the design attitude), ``results.json`` and ``report.md`` with the goals: inside the
alarm band (+-50 mm) at head and tail at every reading, attitude change per segment <= 2 mm/m,
mean |deviation| < 20 mm.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tbm_thrust_sim.analysis import steering_metrics
from tbm_thrust_sim.analysis.steering_metrics import START
from tbm_thrust_sim.running import run_record, session

GOAL_MEAN = 0.020
GOAL_SEGMENT = 2e-3


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the report."""

    label: str
    drive: str
    steering: str
    sets: tuple[str, ...] = ()
    sensors: str = 'ideal'


SENSOR_SEED = 7
"""Noise seed of the realistic-sensor run."""

RUNS = (Run('drive-s-curve', 'drive-s-curve', 'lookahead'),
        Run('drive-sag', 'drive-sag', 'lookahead'),
        Run('drive-s-curve-realistic', 'drive-s-curve', 'lookahead', sensors='realistic'),
        Run('drive-s-curve-none', 'drive-s-curve', 'none', ('drive.rings=1',
                                                             'drive.ring_length=0.75')))


def _run(args: tuple[Run, str]) -> str:
    run, out = args
    result = session.run_scenario(run.drive, 'pid', Path(out), attitude_controller='smc',
                              steering=run.steering, sets=list(run.sets), overwrite=True,
                              progress=False, sensors=run.sensors, seed=SENSOR_SEED)
    run_record.require_complete(result)
    return str(result.bag)


def build(out: Path, log: Callable[[str], None] = print, workers: int = 2) -> Path:
    """Run the drives, then :func:`finish`."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(r, str(out / 'runs' / r.label)) for r in RUNS]
    for r in RUNS:
        log(f'run {r.drive}: steering {r.steering} {" ".join(r.sets)}')
    with ProcessPoolExecutor(max_workers=workers, initializer=run_record.worker_init,
                             initargs=(os.getpid(),)) as pool:
        list(pool.map(_run, jobs))
    return finish(out)


def finish(out: Path) -> Path:
    """Analyse the runs under ``out/runs``, write the figure, results.json and report.md."""
    results: dict[str, Any] = {}
    for r in RUNS:
        folder = out / 'runs' / r.label
        bag_file = folder / f'{r.drive}.mcap'
        info = json.loads((folder / 'run.json').read_text())
        warn, alarm, segment = steering_metrics.bands_of(folder)
        results[r.label] = {'drive': r.drive, 'steering': r.steering, 'sets': list(r.sets),
                            'sensors': r.sensors,
                            'status': info['status'], 'wall_time_s': info.get('wall_time_s'),
                            't_end': info['final_state']['t_end'],
                            'rings': len(info['final_state']['rings']),
                            'allocation_saturated_steps': sum(
                                g['allocation_saturated_steps']
                                for g in info['final_state']['rings']),
                            **steering_metrics.summarize(bag_file, warn, alarm, segment)}
    plot(out / 'steering.png', out)
    (out / 'results.json').write_text(json.dumps(results, indent=2) + '\n')
    report = out / 'report.md'
    report.write_text(render(results))
    return report


def plot(path: Path, out: Path) -> Path:
    """Guidance-display-like figure: per drive, deviations (mm) of head and tail against the
    bands over the station, and the attitude against the design attitude (mm/m)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    drives = [r for r in RUNS if r.steering != 'none']
    fig, axes = plt.subplots(3, len(drives), figsize=(5.5 * len(drives), 9), squeeze=False,
                             sharex='col')
    for col, r in enumerate(drives):
        g = steering_metrics.load_guidance(out / 'runs' / r.label / f'{r.drive}.mcap')
        base = [b for b in RUNS if b.drive == r.drive and b.steering == 'none']
        gb = (steering_metrics.load_guidance(out / 'runs' / base[0].label
                                             / f'{base[0].drive}.mcap') if base else None)
        warn, alarm, _ = steering_metrics.bands_of(out / 'runs' / r.label)
        for row, plane, name in ((0, 'h', 'horizontal (right +)'),
                                 (1, 'v', 'vertical (up +)')):
            ax = axes[row][col]
            for band, style in ((warn, '--'), (alarm, '-')):
                for sign in (1, -1):
                    ax.axhline(sign * band * 1e3, color='tab:orange' if band == warn
                               else 'tab:red', ls=style, lw=1)
            ax.axhline(0.0, color='k', lw=0.5)
            s = g['station']
            ax.plot(s, 1e3 * g[f'dev_{plane}_head'], label='head (cutterhead)')
            ax.plot(s, 1e3 * g[f'dev_{plane}_tail'], label='tail')
            if gb is not None:
                ax.plot(gb['station'], 1e3 * gb[f'dev_{plane}_head'], color='0.6', lw=1,
                        label='head, no steering')
            ax.set_ylabel(f'{name} deviation, mm')
            ax.set_title(f'{r.label}: {name}' if row == 0 else name)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc='best')
        ax = axes[2][col]
        s = g['station']
        if 'pitch' in g:
            ax.plot(s, 1e3 * (g['pitch'] - g['design_pitch']), label='pitch - design')
            ax.plot(s, 1e3 * (g['yaw'] - g['design_yaw']), label='yaw - design')
        ax.set_ylabel('attitude - design, mm/m')
        ax.set_xlabel('station (of the cutterhead), m')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _mm(x: float) -> str:
    return f'{1e3 * x:.1f}'


def render(results: dict[str, Any]) -> str:
    """The Markdown report."""
    lines = ['# Steering along the designed tunnel axis', '',
             'Drives on the coupled plant through the four hydraulic zones (pid zone '
             'controllers in the machine mode, smc attitude controller, allocation; ideal '
             'sensors, the guidance system read at 1 Hz; `-realistic`: the realistic preset, '
             'guidance 1 s late with 2 mm noise per deviation, the attitude fused from the '
             'jacks\' strokes and the fixes), steered by `lookahead` (docs/STEERING.md), the '
             'soil resisting the shield\'s rotation relative to its bore (docs/MODEL.md). '
             'Figures from the bags under `runs/` (`tbm-sim report steering --out DIR` makes '
             'them again, on the compiled loop; the runs\' wall times are in the table; '
             '`results.json` holds every number). Deviations are the guidance readings '
             '(/tbm/guidance).', '',
             '| run | steering | rings | stations (m) | mean \\|dev\\| (mm) | worst (mm) | at '
             'station | time ≥ warn (s) | time ≥ alarm (s) | Δattitude/segment h, v (mm/m) | '
             'Δset point/segment h, v (mm/m) | wall (s) |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|']
    for label, r in results.items():
        worst_key = max(r['deviations'], key=lambda k: abs(r['deviations'][k]['worst']))
        w = r['deviations'][worst_key]
        t_warn = max(d['time_warn'] for d in r['deviations'].values())
        t_alarm = max(d['time_alarm'] for d in r['deviations'].values())
        lines.append(
            f'| {label} | {r["steering"]} | {r["rings"]} | {r["station_start"]:.2f} → '
            f'{r["station_end"]:.2f} | {_mm(r["mean_abs_all"])} | {1e3 * w["worst"]:+.1f} '
            f'({worst_key}) | {w["worst_station"]:.2f} | {t_warn:.0f} | {t_alarm:.0f} | '
            f'{1e3 * r.get("attitude_change_per_segment_h", float("nan")):.2f}, '
            f'{1e3 * r.get("attitude_change_per_segment_v", float("nan")):.2f} | '
            f'{1e3 * r.get("setpoint_change_per_segment_h", float("nan")):.2f}, '
            f'{1e3 * r.get("setpoint_change_per_segment_v", float("nan")):.2f} | '
            f'{r["wall_time_s"]:.0f} |')
    lines += ['', '## Goals (issue 14)', '']
    for label, r in results.items():
        if r['steering'] == 'none':
            continue
        seg = max(r.get('attitude_change_per_segment_h', 0.0),
                  r.get('attitude_change_per_segment_v', 0.0))
        seg_sp = max(r.get('setpoint_change_per_segment_h', 0.0),
                     r.get('setpoint_change_per_segment_v', 0.0))
        seg_abs = max(r.get('attitude_absolute_change_per_segment_h', 0.0),
                      r.get('attitude_absolute_change_per_segment_v', 0.0))
        seg_late = max(r.get('attitude_after_start_change_per_segment_h', 0.0),
                       r.get('attitude_after_start_change_per_segment_v', 0.0))

        def verdict(ok: bool) -> str:
            return '**met**' if ok else '**not met**'
        lines += [f'- {label}: inside ±{_mm(r["alarm"])} mm at head and tail at every reading: '
                  + verdict(r['inside_alarm_every_sample'])
                  + f' (worst {_mm(r["worst_abs_all"])} mm); attitude change per '
                  f'{r["segment"]:g} m segment ≤ 2 mm/m: {verdict(seg <= GOAL_SEGMENT)} '
                  f'({1e3 * seg:.2f} mm/m; after the first {START:g} s: {1e3 * seg_late:.2f} '
                  f'mm/m; the set point: {1e3 * seg_sp:.2f} mm/m; absolute, the design\'s own '
                  f'turn included: {1e3 * seg_abs:.2f} mm/m); mean |deviation| < 20 mm in each '
                  'plane: ' + verdict(max(r['mean_abs_h'], r['mean_abs_v']) < GOAL_MEAN)
                  + f' (horizontal {_mm(r["mean_abs_h"])}, vertical {_mm(r["mean_abs_v"])} mm; '
                  f'all four together {_mm(r["mean_abs_all"])} mm).']
    lines += [
        '', 'The mean |deviation| is per plane over head and tail and every reading (the '
        'field figure the issue quotes is a horizontal one); the goal holds when both planes '
        'are below it. The attitude change per segment is the largest change '
        'of (attitude − design attitude) within one ring length of advance — seed 001\'s '
        'limit read as the correction on top of the design, which itself turns by L/R per '
        'segment (5 mm/m per 1.5 m in a 300 m arc: the limit cannot bound it; the absolute '
        'figure is given beside) — from the true '
        'attitude (/tbm/attitude) at the readings; it includes the inner loop\'s transients '
        'at the start of each ring. "Δset point" is the same for the attitude set point the '
        'steering commanded (/tbm/attitude/setpoint). "After the first '
        f'{START:g} s" leaves out the drive\'s start-up: the zones start at rest from their '
        'initial pressure, the load estimates from their initial value and the attitude '
        'controller with an empty integral in a stratified face, which pitches the shield by '
        '~1 mm/m for ~10 s. Later rings start without it (the attitude controller keeps its '
        'state over the ring build).',
        '', 'What a drive this short can show: 2–3 rings (3–4.5 m) of a 300 m-radius curve '
        'or a 1000 m sag bend the axis by only a few mm/m, so the runs test the correction '
        'of the initial offset and the feed-forward of the design attitude through the '
        'curvature change, not a whole curve. The baseline without steering (`none`: the '
        'initial set point held) leaves the axis on the curve; the runs with steering '
        'return to it.']
    real = [r for r in results.values() if r.get('sensors') == 'realistic']
    ideal = [r for r in results.values()
             if r.get('sensors') != 'realistic' and r.get('steering') == 'lookahead']
    if real:
        r = real[0]
        worst = r['worst_abs_all']
        inside = 'inside' if r['inside_alarm_every_sample'] else 'not inside'
        twin = [q for q in ideal if q.get('drive') == r.get('drive')]
        versus = (f' (ideal sensors: {_mm(twin[0]["worst_abs_all"])} mm)' if twin else '')
        lines += [
            '', '## The realistic sensors', '',
            'The attitude controller reads the fused attitude (the four strokes every step, '
            'the delayed, noisy fixes delay-compensated into a Kalman filter on the slow '
            'offset; docs/CONTROL.md) and keeps the ideal design\'s 16 rad/s loop; the '
            'steering predicts the deviation between readings from that estimate. The head '
            f'and tail stay {inside} the alarm band at every reading: worst {_mm(worst)} '
            f'mm{versus}; the set point changes by at most '
            f'{1e3 * max(r.get("setpoint_change_per_segment_h", 0.0), r.get("setpoint_change_per_segment_v", 0.0)):.2f} '  # noqa: E501
            'mm/m per segment. The worst reading is in the drive\'s first metre, while the '
            'initial offset is corrected.']
    lines += ['', '![steering](steering.png)', '']
    return '\n'.join(lines)
