"""``tbm-sim report paper-001``: seed 001's rectification in both actuator modes, from bags.

Runs ``attitude-rectification`` (ideal-moment: the paper's setting) and
``attitude-rectification-zones`` (moments from the four hydraulic zones) for the full
60 min, in parallel processes, and sets the tracking-error bands beside the paper's
(pitch -0.03...+0.02 mm/m, yaw -0.013...+0.012 mm/m).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from tbm_thrust_sim import analysis, api
from tbm_thrust_sim.plots import AttitudeSeries, plot_attitude

RUNS = {'ideal-moment': 'attitude-rectification', 'zones': 'attitude-rectification-zones'}
PAPER_BAND = {'pitch': (-0.03, 0.02), 'yaw': (-0.013, 0.012)}  # mm/m, seed 001 §4
MM_PER_M = 1e-3  # rad


@dataclasses.dataclass(frozen=True)
class Band:
    """Tracking error band (mm/m) after the initial transient (s)."""

    low: float
    high: float
    transient: float

    @property
    def width(self) -> float:
        """high - low, mm/m."""
        return self.high - self.low


def error_band(t: np.ndarray, error_mm_m: np.ndarray, settle_fraction: float = 0.5) -> Band:
    """Band of the error after the initial transient. The transient ends when |e| first
    stays within 1.2x the largest |e| of the run's second half (its steady band)."""
    steady = np.max(np.abs(error_mm_m[t >= settle_fraction * t[-1]]))
    outside = np.flatnonzero(np.abs(error_mm_m) > 1.2 * steady)
    start = 0 if outside.size == 0 else min(outside[-1] + 1, len(t) - 1)
    after = error_mm_m[start:]
    return Band(low=float(after.min()), high=float(after.max()), transient=float(t[start]))


def build(out: Path, controller: str = 'pid', duration: float | None = None,
          log: Callable[[str], None] = print) -> Path:
    """Run both modes (zone controller ``controller``), write report.md and figures."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for mode, scen in RUNS.items():
        jobs.append((scen, controller, str(out / 'runs' / mode), duration))
        log(f'run {scen} ({mode}) with zone controller {controller}')
    with ProcessPoolExecutor(max_workers=2) as pool:
        bags = dict(zip(RUNS, pool.map(_run_with_duration, jobs), strict=True))
    records = {mode: analysis.load_attitude(Path(b)) for mode, b in bags.items()}
    area = json.loads((Path(bags['zones']).parent / 'run.json').read_text())[
        'parameters']['plant']['A']
    bands: dict[tuple[str, str], Band] = {}
    for plane, idx, labels in (('pitch', (0, 2), ('top', 'bottom')),
                               ('yaw', (1, 3), ('right', 'left'))):
        series = []
        for mode, r in records.items():
            angle, sp = getattr(r, plane), getattr(r, f'{plane}_sp')
            bands[mode, plane] = error_band(r.t, (sp - angle) / MM_PER_M)
            series.append(AttitudeSeries(label=mode, t=r.t, angle=angle, angle_sp=sp,
                                         rate=getattr(r, f'{plane}_rate'),
                                         forces=r.zone_pressure[:, list(idx)] * area))
        plot_attitude(out / f'{plane}.png', plane, series, labels,
                      f'{plane}: seed 001 Figs. {"4-6" if plane == "pitch" else "7-9"} layout')
    report = out / 'report.md'
    report.write_text(render(bands, controller))
    return report


def _run_with_duration(args: tuple[str, str, str, float | None]) -> str:
    scenario, controller, out, duration = args
    sets = [] if duration is None else [f'run.duration={duration}']
    return str(api.run_scenario(scenario, controller, Path(out), overwrite=True, sets=sets,
                                progress=False).bag)


def render(bands: dict[tuple[str, str], Band], controller: str) -> str:
    """The Markdown report."""
    lines = ['# Seed 001 reproduction: sliding mode attitude rectification (Yue et al. 2011)',
             '', 'Pitch 35′ → 30′ and yaw 48′ → 43′ over 60 min, parameter variations and '
             'disturbance of seed 001 §4 on, `smc` attitude controller (c = ε = η = 2, '
             f'δ = 0.02 / 0.01 mm/m/s), zone controller `{controller}` in the zones mode. '
             'Error = desired − actual, from the bags under `runs/`.', '',
             '| mode | plane | error band (mm/m) | transient (s) | paper band (mm/m) | '
             'width vs paper |', '|---|---|---|---|---|---|']
    for (mode, plane), b in bands.items():
        lo, hi = PAPER_BAND[plane]
        lines.append(f'| {mode} | {plane} | {b.low:+.4f} … {b.high:+.4f} | '
                     f'{b.transient:.1f} | {lo:+.3f} … {hi:+.3f} | '
                     f'{b.width / (hi - lo):.2f}× |')
    z = [bands['zones', p].width / (PAPER_BAND[p][1] - PAPER_BAND[p][0])
         for p in ('pitch', 'yaw')]
    ideal_ok = all(PAPER_BAND[p][0] <= bands['ideal-moment', p].low
                   and bands['ideal-moment', p].high <= PAPER_BAND[p][1] for p in PAPER_BAND)
    lines += ['', '## Reading', '',
              f'- ideal-moment: {"inside" if ideal_ok else "**outside**"} the paper\'s bands. '
              'Our model (docs/MODEL.md, "Attitude") is a reconstruction — the paper\'s '
              'equations are missing — so the width of the band is ours, not a replication '
              'of theirs.',
              f'- zones: band width {z[0]:.2f}× (pitch) and {z[1]:.2f}× (yaw) the paper\'s; '
              'goal ≤ 2×. ' + ('Met.' if max(z) <= 2 else
                               '**Not met**: the moment now has to pass through the hydraulic '
                               'lag of the zones — the speed loop of each zone (bandwidth of '
                               'a few rad/s) and the chamber pole — while the disturbance '
                               'w(t) = 20 sin(10 t) kN·m acts at 10 rad/s, above what the '
                               'zones can follow; the shield integrates it almost open loop '
                               '(w/(J ω²) ≈ 0.1 mm/m).'),
              '', '![pitch](pitch.png)', '', '![yaw](yaw.png)', '']
    return '\n'.join(lines)
