"""Zone-response figures in the layout of seed 000, Figs. 5-7.

Four panels: (a) actual speed with the desired speed, (b) speed tracking error, (c) actual
pressure with the desired pressure (and the PPRV relief setting P1, dashed, when given),
(d) pressure tracking error. Tracking error is actual minus desired (seed 000: e1 = x1 - x1d).

Inputs are SI (s, m/s, Pa); units are converted only here, for display: speed in mm/s,
pressure in bar, time in s. Rendering uses ``matplotlib.figure.Figure`` with the Agg canvas
directly, so pyplot's global state and the process-wide backend are left untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ['AttitudeSeries', 'TradeoffPoint', 'ZoneSeries', 'plot_attitude', 'plot_tradeoff',
           'plot_zone_response']

MM_PER_M = 1e3  # display speed in mm/s
BAR_PER_PA = 1e-5  # display pressure in bar
FIGSIZE_IN = (11.0, 7.0)
DPI = 120
DESIRED_STYLE = {'color': 'black', 'linestyle': '--', 'linewidth': 1.2, 'zorder': 3}


@dataclass
class ZoneSeries:
    """One zone's run, SI units, all arrays the length of ``t``.

    label: legend label (e.g. the controller's name); t: time (s); speed, speed_sp: actual and
    desired thrust speed (m/s); pressure, pressure_sp: actual and desired chamber pressure (Pa);
    pprv_pressure: optional PPRV relief setting P1 (Pa), drawn dashed in panel (c).
    """

    label: str
    t: npt.ArrayLike
    speed: npt.ArrayLike
    speed_sp: npt.ArrayLike
    pressure: npt.ArrayLike
    pressure_sp: npt.ArrayLike
    pprv_pressure: npt.ArrayLike | None = None


def _checked_arrays(series: ZoneSeries) -> dict[str, np.ndarray]:
    """The series' arrays as 1-D floats; ValueError if empty or not all the length of ``t``."""
    names = ['t', 'speed', 'speed_sp', 'pressure', 'pressure_sp']
    if series.pprv_pressure is not None:
        names.append('pprv_pressure')
    arrays = {name: np.asarray(getattr(series, name), dtype=float) for name in names}
    n = arrays['t'].size
    if arrays['t'].ndim != 1 or n == 0:
        raise ValueError(f'series {series.label!r}: t must be a non-empty 1-D array')
    for name, array in arrays.items():
        if array.shape != (n,):
            raise ValueError(f'series {series.label!r}: {name} has shape {array.shape}, '
                             f'expected ({n},) like t')
    return arrays


def _save(fig: Figure, path: str | Path) -> Path:
    """Lay out and write ``fig`` as PNG at ``path`` (parent directories created)."""
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format='png', dpi=DPI)
    return out


def _style(ax: Axes, title: str, ylabel: str) -> None:
    ax.set_title(title, fontsize=10)
    ax.set_xlabel('time (s)')
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8, loc='best')


def plot_zone_response(path: str | Path, series: Sequence[ZoneSeries], title: str, *,
                       error_limits: tuple[float, float] | None = None) -> Path:
    """Write a 2x2 PNG (about 11x7 in at 120 dpi) of one or more overlaid runs; return the path.

    ``error_limits`` = (speed mm/s, pressure bar) sets symmetric y-limits of the error panels
    (the start-up error would otherwise hide everything else). Each label gets one colour in
    all panels. The desired speed and pressure are taken from
    the first series and drawn once, black dashed (the runs overlaid are meant to share set
    points, as the PID and ASMC runs of Figs. 5-7 do). Parent directories are created.

    Raises:
        ValueError: if ``series`` is empty, or any series has an empty ``t`` or an array whose
            length differs from its ``t``.
    """
    if len(series) == 0:
        raise ValueError('series must contain at least one ZoneSeries')
    checked = [_checked_arrays(s) for s in series]
    colours: dict[str, str] = {}
    for s in series:
        colours.setdefault(s.label, f'C{len(colours) % 10}')

    fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    (ax_v, ax_ev), (ax_p, ax_ep) = fig.subplots(2, 2)
    ref = checked[0]
    ax_v.plot(ref['t'], ref['speed_sp'] * MM_PER_M, label='desired', **DESIRED_STYLE)
    ax_p.plot(ref['t'], ref['pressure_sp'] * BAR_PER_PA, label='desired', **DESIRED_STYLE)
    for s, a in zip(series, checked, strict=False):
        colour = colours[s.label]
        ax_v.plot(a['t'], a['speed'] * MM_PER_M, color=colour, label=s.label)
        ax_ev.plot(a['t'], (a['speed'] - a['speed_sp']) * MM_PER_M, color=colour, label=s.label)
        ax_p.plot(a['t'], a['pressure'] * BAR_PER_PA, color=colour, label=s.label)
        ax_ep.plot(a['t'], (a['pressure'] - a['pressure_sp']) * BAR_PER_PA, color=colour,
                   label=s.label)
        if 'pprv_pressure' in a:
            ax_p.plot(a['t'], a['pprv_pressure'] * BAR_PER_PA, color=colour, linestyle='--',
                      linewidth=1.0, label=f'{s.label} P1 (PPRV)')
    for ax in (ax_ev, ax_ep):
        ax.axhline(0.0, color='0.5', linewidth=0.8)
    if error_limits is not None:
        ax_ev.set_ylim(-error_limits[0], error_limits[0])
        ax_ep.set_ylim(-error_limits[1], error_limits[1])

    _style(ax_v, '(a) actual speed', 'speed (mm/s)')
    _style(ax_ev, '(b) speed tracking error', 'speed error (mm/s)')
    _style(ax_p, '(c) actual pressure', 'pressure (bar)')
    _style(ax_ep, '(d) pressure tracking error', 'pressure error (bar)')
    fig.suptitle(title)
    return _save(fig, path)


@dataclass(frozen=True)
class TradeoffPoint:
    """One run of a gain sweep: peak-to-peak speed (m/s) and pressure (Pa) ripple."""

    label: str
    gain_factor: float
    speed_pp: float
    pressure_pp: float


def plot_tradeoff(path: str | Path, points: Sequence[TradeoffPoint], title: str,
                  note: str = '') -> Path:
    """Speed ripple (mm/s p-p) against pressure ripple (bar p-p), one line per label; the
    point with gain_factor 1 (the default) is ringed. ``note`` is written in the corner."""
    if not points:
        raise ValueError('points must not be empty')
    fig = Figure(figsize=(7.5, 5.5), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    labels = list(dict.fromkeys(p.label for p in points))
    for i, label in enumerate(labels):
        pts = sorted((p for p in points if p.label == label), key=lambda p: p.gain_factor)
        x = [p.pressure_pp * BAR_PER_PA for p in pts]
        y = [p.speed_pp * MM_PER_M for p in pts]
        ax.plot(x, y, marker='o', color=f'C{i}', label=f'{label} (gain x{pts[0].gain_factor:g}'
                f' .. x{pts[-1].gain_factor:g})')
        for p in pts:
            if p.gain_factor == 1.0:
                ax.plot(p.pressure_pp * BAR_PER_PA, p.speed_pp * MM_PER_M, marker='o',
                        markersize=14, markerfacecolor='none', color=f'C{i}')
                ax.annotate(f'{label} default', (p.pressure_pp * BAR_PER_PA,
                                                 p.speed_pp * MM_PER_M),
                            textcoords='offset points', xytext=(8, 6), fontsize=8)
    ax.set_xlabel('pressure ripple (bar, peak to peak)')
    ax.set_ylabel('speed ripple (mm/s, peak to peak)')
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8, loc='upper right')
    if note:
        ax.text(0.02, 0.02, note, transform=ax.transAxes, fontsize=8, va='bottom')
    ax.set_title(title, fontsize=10)
    return _save(fig, path)


@dataclass
class AttitudeSeries:
    """One shield run for the seed 001 figures (SI: s, rad, rad/s, N)."""

    label: str
    t: npt.ArrayLike
    angle: npt.ArrayLike
    angle_sp: npt.ArrayLike
    rate: npt.ArrayLike
    forces: npt.ArrayLike  # (n, 2): the two zones that steer this plane


MM_PER_M_PER_RAD = 1e3  # display angles in mm/m (1 mm/m = 1e-3 rad), as seed 001 does


def _envelope(t: np.ndarray, y: np.ndarray, bins: int = 600) -> tuple[np.ndarray, np.ndarray,
                                                                       np.ndarray]:
    """(bin centre time, min, max) of y over ``bins`` equal windows (readable over hours)."""
    n = max(1, len(y) // bins)
    m = len(y) // n * n
    tb = t[:m].reshape(-1, n).mean(axis=1)
    yb = y[:m].reshape(-1, n)
    return tb, yb.min(axis=1), yb.max(axis=1)


def plot_attitude(path: str | Path, plane: str, series: Sequence[AttitudeSeries],
                  force_labels: tuple[str, str], title: str,
                  band: tuple[float, float] | None = None, zoom: float = 10.0) -> Path:
    """Seed 001 Figs. 4-6 (pitch) or 7-9 (yaw) in one PNG, readable over 60 min: (a) tracking
    path, (b) the tracking error's envelope (min/max per window) with the paper's band,
    (c) the error over the last ``zoom`` seconds, (d) the two steering zones' thrusts
    (envelopes). Angles in mm/m."""
    if not series:
        raise ValueError('series must not be empty')
    fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
    FigureCanvasAgg(fig)
    (ax_a, ax_e), (ax_r, ax_f) = fig.subplots(2, 2)
    first = series[0]
    t0 = np.asarray(first.t, dtype=float) / 60.0
    ax_a.plot(t0, np.asarray(first.angle_sp) * MM_PER_M_PER_RAD, label='desired',
              **DESIRED_STYLE)
    for i, s in enumerate(series):
        t = np.asarray(s.t, dtype=float)
        colour = f'C{i}'
        ax_a.plot(t / 60.0, np.asarray(s.angle) * MM_PER_M_PER_RAD, color=colour,
                  label=s.label)
        err = (np.asarray(s.angle_sp) - np.asarray(s.angle)) * MM_PER_M_PER_RAD
        tb, lo, hi = _envelope(t, err)
        ax_e.fill_between(tb / 60.0, lo, hi, color=colour, alpha=0.35, label=s.label,
                          linewidth=0)
        late = t >= t[-1] - zoom
        ax_r.plot(t[late], err[late], color=colour, label=s.label, linewidth=0.8)
        f = np.asarray(s.forces, dtype=float) * 1e-3
        for k, style in ((0, '-'), (1, '--')):
            tb, lo, hi = _envelope(t, f[:, k])
            ax_f.plot(tb / 60.0, 0.5 * (lo + hi), color=colour, linestyle=style,
                      label=f'{s.label}: {force_labels[k]}', linewidth=0.8)
    if band is not None:
        for ax in (ax_e, ax_r):
            for b in band:
                ax.axhline(b, color='k', linestyle=':', linewidth=0.8)
    for ax, ttl, xl, yl in (
            (ax_a, f'(a) {plane} tracking path', 'time (min)', f'{plane} (mm/m)'),
            (ax_e, '(b) error envelope (desired - actual); dotted: paper band', 'time (min)',
             'error (mm/m)'),
            (ax_r, f'(c) error, last {zoom:g} s', 'time (s)', 'error (mm/m)'),
            (ax_f, '(d) zone thrusts (window means)', 'time (min)', 'thrust (kN)')):
        ax.set_title(ttl, fontsize=10)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.4)
        ax.legend(fontsize=6, loc='best')
    fig.suptitle(title)
    return _save(fig, path)


def plot_envelope(path: str | Path, records: Sequence[Any], title: str) -> Path:
    """Monte Carlo envelope: speed and pressure, median and 5-95 % / min-max bands."""
    fig = Figure(figsize=(11.0, 4.5), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    t = np.asarray(records[0].t)
    for ax, name, sp, scale, unit in ((axes[0], 'speed', 'speed_sp', MM_PER_M, 'mm/s'),
                                      (axes[1], 'pressure', 'pressure_sp', BAR_PER_PA, 'bar')):
        y = np.stack([np.asarray(getattr(r, name)) for r in records]) * scale
        ax.fill_between(t, y.min(axis=0), y.max(axis=0), color='C0', alpha=0.15,
                        label='min-max')
        ax.fill_between(t, np.percentile(y, 5, axis=0), np.percentile(y, 95, axis=0),
                        color='C0', alpha=0.35, label='5-95 %')
        ax.plot(t, np.median(y, axis=0), color='C0', label='median')
        ax.plot(t, np.asarray(getattr(records[0], sp)) * scale, label='desired',
                **DESIRED_STYLE)
        _style(ax, name, f'{name} ({unit})')
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def plot_attitude_envelope(path: str | Path, results: Sequence[Any], title: str) -> Path:
    """Shield Monte Carlo envelope: pitch and yaw tracking error (mm/m) over time, median
    and 5-95 % / min-max bands over the members (``results``: montecarlo_shield's)."""
    fig = Figure(figsize=(11.0, 4.5), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    n = min(len(r['trace_t']) for r in results)
    t = np.asarray(results[0]['trace_t'][:n]) / 60.0
    for ax, plane in zip(axes, ('pitch', 'yaw'), strict=True):
        y = np.stack([np.asarray(r['trace'][plane][:n]) for r in results]) * 1e3
        ax.fill_between(t, y.min(axis=0), y.max(axis=0), color='C0', alpha=0.15,
                        label='min-max')
        ax.fill_between(t, np.percentile(y, 5, axis=0), np.percentile(y, 95, axis=0),
                        color='C0', alpha=0.35, label='5-95 %')
        ax.plot(t, np.median(y, axis=0), color='C0', label='median')
        _style(ax, f'{plane} error (set point - actual)', f'{plane} error (mm/m)')
        ax.set_xlabel('time (min)')
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)
