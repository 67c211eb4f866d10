"""``tbm-sim report paper-001``: seed 001's rectification on the coupled machine, from bags.

Runs ``attitude-rectification`` (ideal-moment actuators: the paper's setting) with the ``smc``
attitude controller, and ``attitude-rectification-zones`` (moments from the four hydraulic
zones) for every (zone controller x attitude controller) pair, 60 min each, two at a time,
and sets the tracking-error bands beside the paper's (pitch -0.03...+0.02 mm/m, yaw
-0.013...+0.012 mm/m) and beside the disturbance's response with no attitude feedback,
w/(J omega^2): a reference the loop divides by |S(10 rad/s)|, not a bound.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.analysis.attitude_metrics import PAPER_BAND, forcing_of
from tbm_thrust_sim.analysis.plots import AttitudeSeries, plot_attitude
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.running import run_record, session
from tbm_thrust_sim.scenarios import catalog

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
    """The ideal-moment run, the four zones-mode pairs with the papers' ideal sensors, and
    the same four pairs with the realistic sensors (a 1 Hz guidance fix, 1 s late, fused with
    the jacks' strokes; docs/MODEL.md, docs/CONTROL.md)."""
    out = [Run('ideal-moment smc', 'attitude-rectification', *IDEAL)]
    out += [Run(f'zones {z}+{a}', 'attitude-rectification-zones', z, a) for z, a in PAIRS]
    out += [Run(f'realistic zones {z}+{a}', 'attitude-rectification-zones', z, a, 'realistic')
            for z, a in PAIRS]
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


def open_loop_response(p: AttitudeParams) -> float:
    """Amplitude (mm/m) of the disturbance's response with no attitude feedback:
    w / (J omega^2) (a reference, not a bound)."""
    return p.w_amp / (p.J * p.w_omega**2) / MM_PER_M


def variation_response(p: AttitudeParams, theta: float) -> float:
    """Amplitude (mm/m) of the bare shield's forced response to seed 001's stiffness
    variation acting on the absolute attitude theta (rad): the moment dk_theta theta
    sin(Omega t) through 1 / |K0 - J Omega^2 + j Omega C0|."""
    w = p.uncertainty_omega
    return p.dk_theta * abs(theta) / abs(complex(p.k_theta - p.J * w**2, w * p.c_theta)) \
        / MM_PER_M


ZONES_AT_VARIATION = 0.79
"""The shield's response at 0.3 Hz with the zones in pressure control and no attitude feedback,
as a fraction of the bare shield's: the relief conductance behind the 30 rad/s pressure loops
damps the rotation (the linear pitch plane of docs/CONTROL.md, 0.79-0.80 over the ring;
docs/MODEL.md)."""


def _mean_attitude(scenario: str = 'attitude-rectification-zones') -> dict[str, float]:
    """The mean |set point| (rad) of each plane over the scenario's ramps."""
    sc = catalog.SHIELD_SCENARIOS[scenario]
    return {'pitch': abs(sum(sc.pitch)) / 2, 'yaw': abs(sum(sc.yaw)) / 2}


def _forcing(m: dict[str, Any]) -> str:
    """The forcing of a plane's line: recorded by the analysis, or (results written before
    it recorded one) matched by frequency against seed 001's."""
    if 'forcing' in m:
        return str(m['forcing'])
    p = AttitudeParams()
    return forcing_of(m['frequency'], (p.w_omega / (2 * math.pi),),
                      (p.uncertainty_omega / (2 * math.pi),))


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
    report.write_text(render(results, open_loop_response(AttitudeParams())))
    return report


_FORCING_WORDS = {'disturbance': 'the disturbance w',
                  'parameter variation': 'the stiffness variation Δk(t)',
                  '': 'no forcing: the loop\'s own'}


def _realistic_lines(results: dict[str, Any]) -> list[str]:
    """What the realistic-sensor runs' spectra show, in words, with the forced response
    to seed 001's stiffness variation beside a line at its frequency."""
    p = AttitudeParams()
    theta = _mean_attitude()
    out = []
    for label, r in results.items():
        if r.get('sensors', 'ideal') == 'ideal':
            continue
        planes = r['attitude']
        lines = ', '.join(f'{plane} {m["frequency"]:.2f} Hz ({m["amplitude"] / MM_PER_M:.3f} '
                          f'mm/m, {_FORCING_WORDS[_forcing(m)]})'
                          for plane, m in planes.items())
        text = f'- {label}: strongest spectral lines {lines}.'
        forced = [plane for plane, m in planes.items() if _forcing(m) == 'parameter variation']
        if forced:
            bare = {plane: variation_response(p, theta[plane]) for plane in forced}
            text += (
                ' A line at 0.30 Hz is the forced response to seed 001\'s soil stiffness '
                f'variation Δk = {p.dk_amp / 1e3:g} sin(0.6πt) kN/m acting on the absolute '
                'attitude, not the loop\'s own dynamics: K(t)θ holds the moment '
                'Δk_θ θ sin(0.6πt), Δk_θ = Δk l² = '
                f'{p.dk_theta / 1e3:.1f} kN·m/rad, '
                + ', '.join(f'{p.dk_theta * theta[pl] / 1e3:.2f} kN·m in {pl} (mean θ '
                            f'{theta[pl] / MM_PER_M:.2f} mm/m)' for pl in forced)
                + '. Through the bare shield, 1/|K0 − J Ω² + jΩ C0| at Ω = 0.6π rad/s, that is '
                + ', '.join(f'{bare[pl]:.4f} mm/m ({pl})' for pl in forced)
                + f'; with the zones in pressure control ×{ZONES_AT_VARIATION:.2f} '
                '(docs/MODEL.md) it is '
                + ', '.join(f'{ZONES_AT_VARIATION * bare[pl]:.4f}' for pl in forced)
                + ' mm/m, measured '
                + ', '.join(f'{planes[pl]["amplitude"] / MM_PER_M:.4f}' for pl in forced)
                + ': the 16 rad/s loop on the fused attitude leaves a fraction of it (its '
                '|S| at 0.3 Hz); with the variation off (`--set attitude.dk_amp=0`) the line '
                'is gone. On a real machine its frequency is not known: it is not modelled.')
        if any(_forcing(m) == '' for m in planes.values()):
            text += ' A line no forcing explains is the loop\'s own (not investigated).'
        out.append(text)
    return out


def _tag(m: dict[str, Any]) -> str:
    """The table's mark of a line: none for the disturbance, else what forces it."""
    return {'disturbance': '', 'parameter variation': ' (Δk, not w)'}.get(
        _forcing(m), ' (not w)')


def render(results: dict[str, Any], bound: float) -> str:
    """The Markdown report (bands in mm/m); ``bound``: the amplitude w/(J w^2) of the
    disturbance's response with no attitude feedback (the reference of "÷ open loop")."""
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
    worst_real: dict[str, float] = {}
    inside: dict[str, bool] = {}
    explained = True
    for label, r in results.items():
        for plane, m in r['attitude'].items():
            lo, hi = PAPER_BAND[plane]
            ratio = m['peak_to_peak'] / MM_PER_M / (hi - lo)
            if label.startswith('realistic zones'):
                worst_real[plane] = max(worst_real.get(plane, 0.0), ratio)
            if label.startswith('zones'):
                worst[plane] = max(worst.get(plane, 0.0), ratio)
                inside[plane] = inside.get(plane, True) and (
                    lo <= m['low'] / MM_PER_M and m['high'] / MM_PER_M <= hi)
                explained = explained and _forcing(m) == 'disturbance'
            lines.append(
                f'| {label} | {plane} | {m["low"] / MM_PER_M:+.4f} … {m["high"] / MM_PER_M:+.4f}'
                f' | {m["peak_to_peak"] / MM_PER_M:.4f} | {ratio:.2f}× | '
                f'{m["peak_to_peak"] / MM_PER_M / (2 * bound):.2f} | {m["rms"] / MM_PER_M:.4f}'
                f' | {m["transient"]:.1f} | {m["peak_initial"] / MM_PER_M:.3f} | '
                f'{m["frequency"]:.2f}{_tag(m)} | '
                f'{len(r["events"])} |')
    short = duration < FULL_DURATION - 1.0  # the last sample is one publish period early
    lines += ['', f'Paper bands: pitch {PAPER_BAND["pitch"][0]:+.3f} … '
              f'{PAPER_BAND["pitch"][1]:+.3f} (width 0.050), yaw {PAPER_BAND["yaw"][0]:+.3f}'
              f' … {PAPER_BAND["yaw"][1]:+.3f} (width 0.025) mm/m. "÷ open loop": the '
              'peak to peak against the shield\'s response to w with no attitude feedback, '
              f'about the tail pivot, w/(J ω²) = {bound:.4f} mm/m amplitude ({2 * bound:.4f} '
              'mm/m peak to peak; the zones\' pressure loops alone, with their reliefs open, '
              'leave 0.80–0.90× of it): a reference, not a bound.', '', '## Reading', '']
    if short:
        lines.append(f'- **No verdict**: these runs last {duration:g} s, shorter than seed '
                     f"001's {FULL_DURATION / 60:g} min; the bands above are not comparable "
                     "with the paper's.")
    for plane in ('pitch', 'yaw'):
        if plane in worst and not short:
            lines.append(
                f'- zones, ideal sensors, {plane}: worst pair {worst[plane]:.2f}× the paper\'s '
                'band width — goal ≤ 1×: ' + ('**met**' if worst[plane] <= 1.0 else
                                               '**not met**')
                + '; inside the paper\'s band itself: '
                + ('yes.' if inside[plane] else '**no**.'))
        if plane in worst_real and not short:
            lines.append(
                f'- zones, realistic sensors, {plane}: worst pair {worst_real[plane]:.2f}× the '
                'paper\'s band width — goal ≤ 1×: '
                + ('**met**.' if worst_real[plane] <= 1.0 else '**not met**.'))
    lines += [
        '- No limit cycle. The disturbance\'s 10 rad/s (1.59 Hz) moment is rejected by the '
        'attitude controller\'s internal model (a resonant term at 10 rad/s, k_r 3e8 N·m/'
        '(rad·s), phase −107.5°; docs/CONTROL.md): in the linearised loop |S(10 rad/s)| '
        'falls from 0.57–0.85 to 0.024 with the sensitivity peak kept at 1.84 over the ring. '
        'The strongest line left is the 0.30 Hz forced response to seed 001\'s stiffness '
        'variation (below)' + ('' if explained else ' — lines marked otherwise are named in '
                                'the table') + '. w/(J ω²), 0.064 mm/m peak to peak, is the '
        'response of the shield with no attitude feedback: a reference, not a bound.',
        '- Zone controllers `pid` and `asmc` give the same bands: in the machine mode both '
        'feed the PFCV and close the same chamber-pressure loop; they differ only in how the '
        'PPRV is driven to its setting.',
        *_realistic_lines(results),
        '- With the realistic sensors (the guidance system\'s pitch and yaw once a second, '
        'a second late, σ 0.05 mm/m; strokes σ 1 µm; docs/MODEL.md) the attitude controller '
        'reads the fused attitude (the four strokes every step, the fixes delay-compensated '
        'into a Kalman filter on the slow offset, τ = 300 s; docs/CONTROL.md) and keeps the '
        'ideal design\'s 16 rad/s loop; its bands differ from the ideal sensors\' by the '
        'estimate\'s error (RMS a few µrad) and the first minutes\' convergence.',
        '- ideal-moment uses seed 001\'s own gains (δ = 0.02 / 0.01 mm/m/s): the moments act '
        'at once, so the paper\'s ~260 rad/s loop is possible there.', '',
        '![pitch](pitch.png)', '', '![yaw](yaw.png)', '']
    return '\n'.join(lines)
