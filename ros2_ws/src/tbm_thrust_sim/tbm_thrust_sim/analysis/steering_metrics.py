"""What ``tbm-sim analyze`` reports of a drive: the guidance readings against the tolerance
bands (docs/STEERING.md, "Goals").

From /tbm/guidance (the guidance system's readings, what the crew sees) per deviation
(dev_h_head, dev_v_head, dev_h_tail, dev_v_tail): time with |dev| >= warn and >= alarm (each
reading holds until the next), the worst |dev| with its station and time, mean |dev|. From
/tbm/attitude (truth) at the readings' stamps minus the readings' design attitude: the relative
attitude r(s) per plane and its largest change over one segment of advance,
max |r(s2) - r(s1)| over s2 - s1 <= segment (seed 001's limit: 2 mm/m per segment); the same
for the set point (/tbm/attitude/setpoint): what the steering commanded.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_sim.bags import bag

DEVIATIONS = ('dev_h_head', 'dev_v_head', 'dev_h_tail', 'dev_v_tail')


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


_FIELDS = ('station', *DEVIATIONS, 'trend_h', 'trend_v', 'design_pitch', 'design_yaw', 'level')
_TOPICS = {'/tbm/guidance': _FIELDS, '/tbm/attitude': ('pitch', 'yaw'),
           '/tbm/attitude/setpoint': ('pitch', 'yaw')}


def _series(reader: bag.BagReader) -> dict[str, np.ndarray] | None:
    """The three topics as series (stamp, *fields) in bulk (BagReader.columns), or None
    where one present is not flat (then decoded message by message: the same numbers)."""
    present = [t for t in _TOPICS if t in reader.topics()]
    cols = reader.columns(present)
    out: dict[str, np.ndarray] = {}
    for topic in present:
        c = cols[topic]
        if c is None or not all(k in c for k in _TOPICS[topic]):
            return None
        out[topic] = np.column_stack([c['stamp'], *(c[k] for k in _TOPICS[topic])]).astype(
            np.float64)
    return out


def load_guidance(path: Path, *, allow_truncated: bool = False) -> dict[str, np.ndarray]:
    """Arrays of the /tbm/guidance fields (t first) and the truth's pitch and yaw at them."""
    rows: list[tuple[float, ...]] = []
    att: list[tuple[float, float, float]] = []
    sp: list[tuple[float, float, float]] = []
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        fast = _series(reader)
        if fast is not None:
            return _interpolated(path, fast.get('/tbm/guidance', np.zeros((0, 11))),
                                 fast.get('/tbm/attitude', np.zeros((0, 3))),
                                 fast.get('/tbm/attitude/setpoint', np.zeros((0, 3))))
        for rec in reader.messages(['/tbm/guidance', '/tbm/attitude', '/tbm/attitude/setpoint']):
            g = rec.msg
            if rec.topic == '/tbm/attitude':
                att.append((_stamp(g), g.pitch, g.yaw))
                continue
            if rec.topic == '/tbm/attitude/setpoint':
                sp.append((_stamp(g), g.pitch, g.yaw))
                continue
            rows.append((_stamp(g), g.station, *(getattr(g, k) for k in DEVIATIONS),
                         g.trend_h, g.trend_v, g.design_pitch, g.design_yaw, float(g.level)))
    return _interpolated(path, np.array(rows).reshape(len(rows), 11),
                         np.array(att).reshape(len(att), 3), np.array(sp).reshape(len(sp), 3))


def _interpolated(path: Path, a: np.ndarray, b: np.ndarray, c: np.ndarray
                  ) -> dict[str, np.ndarray]:
    """The guidance series ``a`` by field, with the attitude ``b`` and set point ``c``
    (stamp, pitch, yaw) interpolated at its stamps."""
    if not len(a):
        raise bag.BagError(f'{path}: no /tbm/guidance messages (not a drive)')
    a = a[np.argsort(a[:, 0], kind='stable')]
    keys = ('t', *_FIELDS)
    out = {k: a[:, i] for i, k in enumerate(keys)}
    if len(b):
        b = b[np.argsort(b[:, 0], kind='stable')]
        out['pitch'] = np.interp(out['t'], b[:, 0], b[:, 1])
        out['yaw'] = np.interp(out['t'], b[:, 0], b[:, 2])
    if len(c):
        c = c[np.argsort(c[:, 0], kind='stable')]
        out['pitch_sp'] = np.interp(out['t'], c[:, 0], c[:, 1])
        out['yaw_sp'] = np.interp(out['t'], c[:, 0], c[:, 2])
    return out


def max_change_per_segment(station: np.ndarray, r: np.ndarray, segment: float) -> float:
    """max |r_j - r_i| over pairs with 0 <= station_j - station_i <= segment (station sorted
    non-decreasing)."""
    worst = 0.0
    j0 = 0
    for j in range(len(r)):
        while station[j] - station[j0] > segment + 1e-12:
            j0 += 1
        window = r[j0:j + 1]
        worst = max(worst, float(window.max() - window.min()))
    return worst


START = 30.0
"""s: the drive's start-up (the controllers starting from rest), left out of the
``*_after_start`` figure."""


def summarize(path: Path, warn: float = 0.025, alarm: float = 0.050, segment: float = 1.5,
              *, allow_truncated: bool = False) -> dict[str, Any]:
    """The module docstring's figures (SI: m, s, rad); ``attitude_after_start_*`` leaves
    out the first :data:`START` s."""
    g = load_guidance(path, allow_truncated=allow_truncated)
    t = g['t']
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    out: dict[str, Any] = {'readings': len(t), 'station_start': float(g['station'][0]),
                           'station_end': float(g['station'][-1]), 'warn': warn,
                           'alarm': alarm, 'segment': segment, 'deviations': {}}
    all_abs = []
    for k in DEVIATIONS:
        a = np.abs(g[k])
        i = int(np.argmax(a))
        all_abs.append(a)
        out['deviations'][k] = {
            'mean_abs': float(a.mean()), 'worst': float(g[k][i]),
            'worst_station': float(g['station'][i]), 'worst_t': float(t[i]),
            'time_warn': float(dt[a >= warn].sum()), 'time_alarm': float(dt[a >= alarm].sum()),
            'inside_alarm_every_sample': bool((a < alarm).all())}
    out['mean_abs_all'] = float(np.mean(np.concatenate(all_abs)))
    for plane in ('h', 'v'):  # per plane, head and tail: the figure field results quote
        out[f'mean_abs_{plane}'] = float(np.mean(np.concatenate(
            [np.abs(g[k]) for k in DEVIATIONS if k.startswith(f'dev_{plane}_')])))
    out['worst_abs_all'] = max(abs(d['worst']) for d in out['deviations'].values())
    out['inside_alarm_every_sample'] = all(d['inside_alarm_every_sample']
                                           for d in out['deviations'].values())
    order = np.argsort(g['station'], kind='stable')
    s = g['station'][order]
    late = (g['t'] >= t[0] + START)[order]
    for suffix, kind in (('', 'attitude'), ('_sp', 'setpoint')):
        if f'pitch{suffix}' not in g:
            continue
        for plane, att, design in (('v', 'pitch', 'design_pitch'), ('h', 'yaw', 'design_yaw')):
            r = (g[att + suffix] - g[design])[order]
            out[f'{kind}_change_per_segment_{plane}'] = max_change_per_segment(s, r, segment)
            out[f'{kind}_absolute_change_per_segment_{plane}'] = max_change_per_segment(
                s, g[att + suffix][order], segment)  # the design's own turn included
            if kind == 'attitude' and late.any():
                out[f'attitude_after_start_change_per_segment_{plane}'] = \
                    max_change_per_segment(s[late], r[late], segment)
    out['level_time'] = {name: float(dt[g['level'] == lv].sum())
                         for lv, name in enumerate(('ok', 'warning', 'alarm'))}
    return out


def bands_of(run_dir: Path) -> tuple[float, float, float]:
    """(warn, alarm, segment) from a drive's run.json, or the defaults."""
    try:
        info = json.loads((run_dir / 'run.json').read_text())
        p = info['parameters']
        return (float(p['guidance']['warn']), float(p['guidance']['alarm']),
                float(p['drive']['ring_length']))
    except (OSError, KeyError, ValueError, TypeError):
        return 0.025, 0.050, 1.5


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable lines (mm, mm/m)."""
    lines = [f'guidance: {s["readings"]} readings, station {s["station_start"]:.3f} -> '
             f'{s["station_end"]:.3f} m; bands warn {1e3 * s["warn"]:g} mm, alarm '
             f'{1e3 * s["alarm"]:g} mm',
             f'  {"deviation":11} {"mean|d|":>8} {"worst":>8} {"at station":>11} '
             f'{"t warn s":>9} {"t alarm s":>9}']
    for k, d in s['deviations'].items():
        lines.append(f'  {k:11} {1e3 * d["mean_abs"]:8.2f} {1e3 * d["worst"]:+8.2f} '
                     f'{d["worst_station"]:11.3f} {d["time_warn"]:9.1f} {d["time_alarm"]:9.1f}')
    lines.append(f'  mean |deviation| {1e3 * s["mean_abs_all"]:.2f} mm; inside the alarm band at '
                 f'every reading: {"yes" if s["inside_alarm_every_sample"] else "NO"}')
    for kind in ('attitude', 'attitude_after_start', 'setpoint'):
        for plane in ('h', 'v'):
            key = f'{kind}_change_per_segment_{plane}'
            if key in s:
                lines.append(f'  largest {kind} change against the design per {s["segment"]:g}'
                             f' m segment ({plane}): {1e3 * s[key]:.3f} mm/m')
    return '\n'.join(lines)
