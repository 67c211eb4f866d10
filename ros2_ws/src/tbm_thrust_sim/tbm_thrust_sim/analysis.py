"""Metrics from a bag (docs/INTERFACE.md, "Metrics"): any bag with the zone topics of
docs/INTERFACE.md can be analysed.

Signals are taken from ``/tbm/zone_<i>/state`` and ``/tbm/zone_<i>/setpoint`` by their header
stamps (simulation time). Set points are held (zero-order) onto the state samples, so a bag
recorded by ``ros2 bag record`` with set points at another rate is analysed the same way.
Segments are split at every change of either set point of the zone.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control.metrics import segment_metrics
from tbm_thrust_sim import bag
from tbm_thrust_sim.attitude_metrics import plane_metrics

_ZONE_TOPIC = re.compile(r'/zone_(\d+)/(state|setpoint)$')


@dataclasses.dataclass
class ZoneRecord:
    """Time series of one zone from a bag, SI; set points held onto the state times."""

    zone_id: int
    t: np.ndarray
    speed: np.ndarray
    pressure: np.ndarray
    pprv_pressure: np.ndarray
    speed_sp: np.ndarray
    pressure_sp: np.ndarray


def _stamp(msg: Any) -> float:
    return float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)


def _require_finite(path: Path, topic: str, names: Sequence[str], rows: np.ndarray) -> None:
    """BagError naming the first non-finite field of ``rows`` (column 0: time, s)."""
    bad = ~np.isfinite(rows)
    if bad.any():
        k, col = np.argwhere(bad)[0]
        raise bag.BagError(f'{path}: {topic} {names[col]} is {rows[k, col]} at t = '
                           f'{rows[k, 0]:g} s ({int(bad[:, col].sum())} such samples); '
                           'metrics need finite signals (the plant\'s run.json status tells '
                           'whether the run left the model)')


def load_zones(path: Path, *, allow_truncated: bool = False) -> tuple[dict[int, ZoneRecord],
                                                                         bool]:
    """Zone records in the bag at ``path`` and whether the bag was truncated."""
    states: dict[int, list[tuple[float, float, float, float]]] = {}
    sps: dict[int, list[tuple[float, float, float]]] = {}
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        truncated = reader.truncated
        wanted = [t for t in reader.topics() if _ZONE_TOPIC.search(t)]
        for rec in reader.messages(wanted):
            match = _ZONE_TOPIC.search(rec.topic)
            assert match is not None
            zid = int(match.group(1))
            msg = rec.msg
            if match.group(2) == 'state':
                states.setdefault(zid, []).append((_stamp(msg), msg.speed, msg.pressure,
                                                   msg.pprv_pressure))
            else:
                sps.setdefault(zid, []).append((_stamp(msg), msg.speed, msg.pressure))
    zones = {}
    for zid, rows in sorted(states.items()):
        if zid not in sps:
            raise bag.BagError(f'{path}: zone {zid} has state messages but no set points')
        s = np.array(sorted(rows))
        r = np.array(sorted(sps[zid]))
        _require_finite(path, f'/tbm/zone_{zid}/state', ('stamp', 'speed', 'pressure',
                                                         'pprv_pressure'), s)
        _require_finite(path, f'/tbm/zone_{zid}/setpoint', ('stamp', 'speed', 'pressure'), r)
        idx = np.searchsorted(r[:, 0], s[:, 0], side='right') - 1
        keep = idx >= 0  # state samples before the first set point cannot be scored
        idx = idx[keep]
        s = s[keep]
        if len(s) < 2:
            raise bag.BagError(f'{path}: zone {zid} has fewer than 2 scorable samples')
        zones[zid] = ZoneRecord(zone_id=zid, t=s[:, 0], speed=s[:, 1], pressure=s[:, 2],
                                pprv_pressure=s[:, 3], speed_sp=r[idx, 1],
                                pressure_sp=r[idx, 2])
    if not zones:
        raise bag.BagError(f'{path}: no /tbm/zone_<i>/state messages in the bag')
    return zones, truncated


def _changes(t: np.ndarray, r: np.ndarray) -> list[float]:
    return [float(x) for x in t[1:][np.diff(r) != 0]]


def analyze_zone(z: ZoneRecord) -> dict[str, list[dict[str, Any]]]:
    """Per-segment metrics of speed (vs speed set point) and chamber pressure (vs pressure)."""
    speed_changes = _changes(z.t, z.speed_sp)
    pressure_changes = _changes(z.t, z.pressure_sp)
    speed = segment_metrics(z.t, z.speed, z.speed_sp, extra_boundaries=pressure_changes)
    pressure = segment_metrics(z.t, z.pressure, z.pressure_sp,
                               extra_boundaries=speed_changes)
    return {'speed': [s.to_dict() for s in speed], 'pressure': [s.to_dict() for s in pressure]}


def analyze(path: Path, *, allow_truncated: bool = False) -> dict[str, Any]:
    """Metrics of every zone in the bag, JSON-ready (SI units)."""
    zones, truncated = load_zones(path, allow_truncated=allow_truncated)
    return {'bag': str(bag.bag_file(path)), 'truncated': truncated,
            'zones': {str(zid): analyze_zone(z) for zid, z in zones.items()}}


def _fmt(x: float | None, scale: float, spec: str) -> str:
    return '-' if x is None else format(x * scale, spec)


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table: speed in mm/s, pressure in bar, time in s."""
    lines = [f'bag: {result["bag"]}' + ('  (TRUNCATED: metrics of the readable part)'
                                         if result['truncated'] else '')]
    if result.get('run'):
        lines.append(f'run: {result["run"]["status"]}')
    lines.append('settle: time to stay within ±2 % of the set point for the last 20 % of the '
                 'segment; IAE: integral of |error| (unit·s); RMS ss: RMS error over the last '
                 '20 % (unit)')
    units = {'speed': (1e3, 'mm/s'), 'pressure': (1e-5, 'bar')}
    for zid, zone in result['zones'].items():
        for signal, rows in zone.items():
            scale, unit = units[signal]
            lines.append(f'zone {zid} {signal} ({unit})')
            lines.append(f'  {"segment s":>13} {"set":>8} {"step":>8} {"overshoot":>9} '
                         f'{"os %":>6} {"settle s":>8} {unit + "·s IAE":>12} '
                         f'{"RMS ss":>9}')
            for r in rows:
                lines.append(
                    f'  {r["t_start"]:6.1f}-{r["t_end"]:<6.1f}'
                    f' {_fmt(r["setpoint"], scale, ".3f"):>8}'
                    f' {_fmt(r["step"], scale, ".3f"):>8} {_fmt(r["overshoot"], scale, ".4f"):>9}'
                    f' {_fmt(r["overshoot_pct"], 1.0, ".1f"):>6}'
                    f' {_fmt(r["settling_time"], 1.0, ".2f"):>8}'
                    f' {_fmt(r["iae"], scale, ".4g"):>12} {_fmt(r["rms_ss"], scale, ".2e"):>9}')
    return '\n'.join(lines)


@dataclasses.dataclass
class AttitudeRecord:
    """Shield attitude and its set point from a bag (rad, rad/s), set point held onto the
    attitude samples; zone pressures (Pa) at the same times, columns zone 0..3."""

    t: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    pitch_rate: np.ndarray
    yaw_rate: np.ndarray
    pitch_sp: np.ndarray
    yaw_sp: np.ndarray
    zone_pressure: np.ndarray


def load_attitude(path: Path, *, allow_truncated: bool = False) -> AttitudeRecord:
    """The /tbm/attitude, /tbm/attitude/setpoint and zone pressures of a shield bag."""
    att, sp = [], []
    zp: dict[int, list[tuple[float, float]]] = {}
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        topics = reader.topics()
        if '/tbm/attitude' not in topics:
            raise bag.BagError(f'{path}: no /tbm/attitude messages (not a shield run)')
        wanted = ['/tbm/attitude', '/tbm/attitude/setpoint',
                  *[t for t in topics if _ZONE_TOPIC.search(t) and t.endswith('/state')]]
        for rec in reader.messages(wanted):
            msg = rec.msg
            if rec.topic == '/tbm/attitude':
                att.append((_stamp(msg), msg.pitch, msg.yaw, msg.pitch_rate, msg.yaw_rate))
            elif rec.topic == '/tbm/attitude/setpoint':
                sp.append((_stamp(msg), msg.pitch, msg.yaw))
            else:
                zp.setdefault(int(msg.zone_id), []).append((_stamp(msg), msg.pressure))
    if not att or not sp:
        raise bag.BagError(f'{path}: needs /tbm/attitude and /tbm/attitude/setpoint messages')
    a, s = np.array(sorted(att)), np.array(sorted(sp))
    _require_finite(path, '/tbm/attitude', ('stamp', 'pitch', 'yaw', 'pitch_rate',
                                            'yaw_rate'), a)
    _require_finite(path, '/tbm/attitude/setpoint', ('stamp', 'pitch', 'yaw'), s)
    idx = np.searchsorted(s[:, 0], a[:, 0], side='right') - 1
    keep = idx >= 0
    a, idx = a[keep], idx[keep]
    pressures = np.full((len(a), 4), np.nan)
    for zid, rows in zp.items():
        z = np.array(sorted(rows))
        j = np.clip(np.searchsorted(z[:, 0], a[:, 0], side='right') - 1, 0, len(z) - 1)
        if 0 <= zid < 4:
            pressures[:, zid] = z[j, 1]
    return AttitudeRecord(t=a[:, 0], pitch=a[:, 1], yaw=a[:, 2], pitch_rate=a[:, 3],
                          yaw_rate=a[:, 4], pitch_sp=s[idx, 1], yaw_sp=s[idx, 2],
                          zone_pressure=pressures)


def analyze_shield(path: Path, *, allow_truncated: bool = False,
                   disturbance_hz: Sequence[float] = (10.0 / (2 * np.pi),)) -> dict[str, Any]:
    """Attitude tracking per plane (:mod:`tbm_thrust_sim.attitude_metrics`, rad) and a
    summary per zone (pressure and stroke, SI) of a shield bag."""
    a = load_attitude(path, allow_truncated=allow_truncated)
    planes = {plane: plane_metrics(a.t, getattr(a, f'{plane}_sp') - getattr(a, plane),
                                   disturbance_hz).to_dict() for plane in ('pitch', 'yaw')}
    zones: dict[str, dict[str, float]] = {}
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        truncated = reader.truncated
        wanted = [t for t in reader.topics() if _ZONE_TOPIC.search(t) and t.endswith('/state')]
        rows: dict[int, list[tuple[float, float, float]]] = {}
        for rec in reader.messages(wanted):
            rows.setdefault(int(rec.msg.zone_id), []).append(
                (rec.msg.pressure, rec.msg.stroke, rec.msg.pprv_flow))
        events = [rec.msg for rec in reader.messages(['/diagnostics'])] \
            if '/diagnostics' in reader.topics() else []
    for zid, r in sorted(rows.items()):
        z = np.array(r)
        zones[str(zid)] = {'pressure_mean': float(z[:, 0].mean()),
                           'pressure_min': float(z[:, 0].min()),
                           'pressure_max': float(z[:, 0].max()),
                           'stroke_start': float(z[0, 1]), 'stroke_end': float(z[-1, 1]),
                           'relief_open_fraction': float(np.mean(z[:, 2] > 0.0))}
    return {'bag': str(bag.bag_file(path)), 'truncated': truncated, 'duration': float(a.t[-1]),
            'attitude': planes, 'zones': zones,
            'events': [{'t': _stamp(e), 'name': s.name, 'message': s.message}
                       for e in events for s in e.status]}


def format_shield(result: dict[str, Any]) -> str:
    """Human-readable shield summary: attitude in mm/m (1 mm/m = 1e-3 rad), pressures in bar,
    strokes in m."""
    mm = 1e3
    lines = [f'bag: {result["bag"]} ({result["duration"]:.1f} s)'
             + ('  (TRUNCATED: metrics of the readable part)' if result['truncated'] else ''),
             'attitude error = set point - actual (mm/m), after the transient:',
             f'  {"plane":6} {"transient s":>11} {"low":>8} {"high":>8} {"p-p":>8} '
             f'{"RMS":>8} {"peak init":>9} {"line Hz":>8} {"line amp":>8}']
    for plane, m in result['attitude'].items():
        lines.append(f'  {plane:6} {m["transient"]:11.1f} {m["low"] * mm:+8.4f} '
                     f'{m["high"] * mm:+8.4f} {m["peak_to_peak"] * mm:8.4f} {m["rms"] * mm:8.4f} '
                     f'{m["peak_initial"] * mm:9.4f} {m["frequency"]:8.3f} '
                     f'{m["amplitude"] * mm:8.4f}'
                     + ('  (the disturbance)' if m['explained'] else '  (NOT the disturbance)'))
    lines.append('zones: pressure (bar) mean / min / max, stroke (m) start -> end, relief open')
    for zid, z in result['zones'].items():
        lines.append(f'  zone {zid}: {z["pressure_mean"] / 1e5:7.2f} / '
                     f'{z["pressure_min"] / 1e5:7.2f} / {z["pressure_max"] / 1e5:7.2f}   '
                     f'{z["stroke_start"]:.4f} -> '
                     f'{z["stroke_end"]:.4f}   {100 * z["relief_open_fraction"]:.0f} %')
    for ev in result['events']:
        lines.append(f'  event t = {ev["t"]:.3f} s: {ev["name"]}: {ev["message"]}')
    return '\n'.join(lines)


def is_shield_bag(path: Path, *, allow_truncated: bool = False) -> bool:
    """True when the bag holds /tbm/attitude (a shield run)."""
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        return '/tbm/attitude' in reader.topics()
