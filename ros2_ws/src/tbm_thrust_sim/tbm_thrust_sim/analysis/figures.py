"""Figures of a bag: seed 000's layout per zone (zone runs), seed 001's per plane (shield
runs); what ``tbm-sim plot`` draws."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.analysis.attitude_metrics import PAPER_BAND
from tbm_thrust_sim.analysis.plots import (
    AttitudeSeries,
    ZoneSeries,
    plot_attitude,
    plot_zone_response,
)
from tbm_thrust_sim.bags import bag


def plot_shield_bag(bag_file: Path, folder: Path, *, allow_truncated: bool = False,
                    area: float = ZoneParams.A) -> list[Path]:
    """Seed 001-style figures of a shield bag, one per plane (error envelopes over the run,
    a zoom of its end, the steering zones' thrusts); returns the paths written."""
    records, _ = analysis.load_attitude_runs(bag_file, allow_truncated=allow_truncated)
    written = []
    for k, rec in enumerate(records):
        run = f'_run{k + 1}' if len(records) > 1 else ''
        for plane, idx, labels in (('pitch', (0, 2), ('top', 'bottom')),
                                   ('yaw', (1, 3), ('right', 'left'))):
            series = [AttitudeSeries(label=bag_file.stem, t=rec.t, angle=getattr(rec, plane),
                                     angle_sp=getattr(rec, f'{plane}_sp'),
                                     rate=getattr(rec, f'{plane}_rate'),
                                     forces=rec.zone_pressure[:, list(idx)] * area)]
            title = f'{bag_file.stem}: {plane}' + (
                f', run {k + 1} of {len(records)}' if run else '')
            written.append(plot_attitude(folder / f'{bag_file.stem}{run}_{plane}.png', plane,
                                         series, labels, title, band=PAPER_BAND[plane]))
    return written


def plot_bag(path: Path, out: Path | None = None, *, allow_truncated: bool = False,
             warn: Callable[[str], None] | None = None) -> list[Path]:
    """One Fig. 5-style PNG per zone in the bag (zone runs), or one per plane (shield
    runs); returns the paths written. A bag holding several runs (a restart) gets one
    figure per zone and run (``_run<k>`` in the name), and ``warn`` is told so."""
    bag_file = bag.bag_file(path)
    if analysis.is_shield_bag(bag_file, allow_truncated=allow_truncated):
        folder = bag_file.parent if out is None else (out.parent if out.suffix == '.png'
                                                      else out)
        folder.mkdir(parents=True, exist_ok=True)
        written = plot_shield_bag(bag_file, folder, allow_truncated=allow_truncated)
        if warn is not None and any('_run' in p.stem for p in written):
            warn(f'{bag_file}: several runs (the stamps go back: a restart); one figure '
                 'per run')
        return written
    zr = analysis.load_zone_runs(path, allow_truncated=allow_truncated)
    if zr.note() and warn is not None:
        warn(f'{bag_file}: {zr.note()}')
    written = []
    several = len(zr.runs) > 1
    for k, zones in enumerate(zr.runs):
        run = f'_run{k + 1}' if several else ''
        for zid, z in zones.items():
            if out is not None and out.suffix == '.png' and len(zones) == 1 and not several:
                target = out
            else:
                folder = bag_file.parent if out is None else (
                    out.parent if out.suffix == '.png' else out)
                target = folder / f'{bag_file.stem}{run}_zone{zid}.png'
            title = (f'{bag_file.stem} — zone {zid}'
                     + (f', run {k + 1} of {len(zr.runs)}' if several else '')
                     + (' (truncated bag)' if zr.truncated else ''))
            series = ZoneSeries(label=f'zone {zid}', t=z.t, speed=z.speed,
                                speed_sp=z.speed_sp, pressure=z.pressure,
                                pressure_sp=z.pressure_sp, pprv_pressure=z.pprv_pressure)
            written.append(plot_zone_response(target, [series], title))
    return written
