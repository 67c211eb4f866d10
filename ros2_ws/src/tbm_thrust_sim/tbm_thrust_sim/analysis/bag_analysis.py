"""Metrics from a bag (docs/INTERFACE.md, "Metrics"): any bag with the zone topics of
docs/INTERFACE.md can be analysed.

Signals are taken from ``/tbm/zone_<i>/state`` and ``/tbm/zone_<i>/setpoint`` by their header
stamps (simulation time). Set points are held (zero-order) onto the state samples, so a bag
recorded by ``ros2 bag record`` with set points at another rate is analysed the same way.
Segments are split at every change of either set point of the zone.

A bag can hold more than one run: a recorder that kept going while the plant was restarted
records the stamps going back to 0. :func:`split_runs` cuts each topic (in recording order) where
its stamp goes back and drops repeated stamps and stray old messages; every run is analysed on
its own (``runs`` in the result) and the result says so.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control import messages as m
from tbm_thrust_control.attitude_params import AttitudeParams
from tbm_thrust_control.metrics import segment_metrics
from tbm_thrust_sim.analysis import series
from tbm_thrust_sim.analysis.attitude_metrics import forcing_hz, plane_metrics
from tbm_thrust_sim.analysis.shield_text import format_shield as format_shield
from tbm_thrust_sim.bags import bag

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


def _shield_columns(reader: bag.BagReader) -> dict[str, dict[str, np.ndarray] | None]:
    """The attitude, its set point and the zone states of a shield bag as columns."""
    return series.bag_columns(reader, [
        t for t in reader.topics() if t in ('/tbm/attitude', '/tbm/attitude/setpoint')
        or (_ZONE_TOPIC.search(t) and t.endswith('/state'))])


def _require_types(path: Path, topics: dict[str, str], wanted: Sequence[str]) -> None:
    """A foreign bag's topic of another type: one line naming it and the type expected."""
    kinds = {'state': m.ZONE_STATE, 'setpoint': m.ZONE_SETPOINT}
    expected = {t: kinds[match.group(2)] for t in wanted if (match := _ZONE_TOPIC.search(t))}
    expected.update({t: w for t, w in (('/tbm/attitude', m.SHIELD_ATTITUDE),
                                       ('/tbm/attitude/setpoint', m.ATTITUDE_SETPOINT))
                     if t in wanted})
    bag.require_types(path, topics, expected)


def _require_finite(path: Path, topic: str, names: Sequence[str], rows: np.ndarray) -> None:
    """BagError naming the first non-finite field of ``rows`` (column 0: time, s)."""
    bad = ~np.isfinite(rows)
    if bad.any():
        k, col = np.argwhere(bad)[0]
        raise bag.BagError(f'{path}: {topic} {names[col]} is {rows[k, col]} at t = '
                           f'{rows[k, 0]:g} s ({int(bad[:, col].sum())} such samples); '
                           'metrics need finite signals (the plant\'s run.json status tells '
                           'whether the run left the model)')


Row = series.Row
split_runs = series.split_runs


@dataclasses.dataclass
class ZoneRuns:
    """The zone records of each run in a bag (recording order), and what was dropped."""

    runs: list[dict[int, ZoneRecord]]
    truncated: bool
    dropped: int

    def note(self) -> str:
        """'' for one clean run; else what the split did, in words."""
        parts = []
        if len(self.runs) > 1:
            starts = ', '.join(f'{min(z.t[0] for z in r.values()):g} s' for r in self.runs)
            parts.append(f'{len(self.runs)} runs (the stamps go back: a restart; each '
                         f'analysed on its own; starting at {starts})')
        if self.dropped:
            parts.append(f'{self.dropped} repeated or stray old messages dropped')
        return '; '.join(parts)


def load_zone_runs(path: Path, *, allow_truncated: bool = False) -> ZoneRuns:
    """Zone records of every run in the bag at ``path`` (see :func:`split_runs`)."""
    states: dict[int, list[np.ndarray]] = {}
    sps: dict[int, list[np.ndarray]] = {}
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        truncated = reader.truncated
        wanted = [t for t in reader.topics() if _ZONE_TOPIC.search(t)]
        _require_types(path, reader.topics(), wanted)
        cols = series.bag_columns(reader, wanted)
        fast = {t: series.series(cols, t, ('speed', 'pressure', 'pprv_pressure') if t.endswith(
            '/state') else ('speed', 'pressure')) for t in wanted}
        if all(r is not None for r in fast.values()):  # columns, decoded a topic at a time
            for t, got in fast.items():
                match = _ZONE_TOPIC.search(t)
                assert match is not None
                assert got is not None
                into = states if match.group(2) == 'state' else sps
                into.setdefault(int(match.group(1)), []).append(got[1])
        else:
            state_rows: dict[int, list[Row]] = {}
            sp_rows: dict[int, list[Row]] = {}
            for rec in reader.messages(wanted):
                match = _ZONE_TOPIC.search(rec.topic)
                assert match is not None
                zid = int(match.group(1))
                msg = rec.msg
                if match.group(2) == 'state':
                    state_rows.setdefault(zid, []).append((_stamp(msg), msg.speed,
                                                           msg.pressure, msg.pprv_pressure))
                else:
                    sp_rows.setdefault(zid, []).append((_stamp(msg), msg.speed, msg.pressure))
            states = {z: [series.from_rows(r, 4)] for z, r in state_rows.items()}
            sps = {z: [series.from_rows(r, 3)] for z, r in sp_rows.items()}
    runs: list[dict[int, ZoneRecord]] = []
    dropped = 0
    for zid, rows in sorted(states.items()):
        if zid not in sps:
            raise bag.BagError(f'{path}: zone {zid} has state messages but no set points')
        state_runs, n_s = series.split(series.joined(rows, 4))
        sp_runs, n_r = series.split(series.joined(sps[zid], 3))
        dropped += n_s + n_r
        if len(state_runs) != len(sp_runs):
            raise bag.BagError(f'{path}: zone {zid} has {len(state_runs)} runs of states but '
                               f'{len(sp_runs)} of set points (stamps going back); cannot '
                               'pair them')
        for k, (s, r) in enumerate(zip(state_runs, sp_runs, strict=True)):
            _require_finite(path, f'/tbm/zone_{zid}/state', ('stamp', 'speed', 'pressure',
                                                             'pprv_pressure'), s)
            _require_finite(path, f'/tbm/zone_{zid}/setpoint', ('stamp', 'speed',
                                                                'pressure'), r)
            idx = np.searchsorted(r[:, 0], s[:, 0], side='right') - 1
            keep = idx >= 0  # state samples before the first set point cannot be scored
            idx = idx[keep]
            s = s[keep]
            if len(s) < 2:
                raise bag.BagError(f'{path}: zone {zid} has fewer than 2 scorable samples'
                                   + (f' in run {k + 1}' if len(state_runs) > 1 else ''))
            while len(runs) <= k:
                runs.append({})
            runs[k][zid] = ZoneRecord(zone_id=zid, t=s[:, 0], speed=s[:, 1],
                                      pressure=s[:, 2], pprv_pressure=s[:, 3],
                                      speed_sp=r[idx, 1], pressure_sp=r[idx, 2])
    if not runs:
        raise bag.BagError(f'{path}: ' + ('too short to analyse (fewer than 2 zone samples)'
                                          if states else 'no /tbm/zone_<i>/state messages'))
    return ZoneRuns(runs, truncated, dropped)


def load_zones(path: Path, *, allow_truncated: bool = False) -> tuple[dict[int, ZoneRecord],
                                                                         bool]:
    """Zone records of a bag holding one run, and whether the bag was truncated (a bag
    with several runs: :class:`bag.BagError`; use :func:`load_zone_runs`)."""
    zr = load_zone_runs(path, allow_truncated=allow_truncated)
    if len(zr.runs) > 1:
        raise bag.BagError(f'{path}: holds {zr.note()}')
    return zr.runs[0], zr.truncated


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
    """Metrics of every zone in the bag, JSON-ready (SI units): ``zones`` of the last run,
    ``runs`` (each run's ``zones``, in recording order) and ``note`` (what the split did,
    '' for one clean run)."""
    zr = load_zone_runs(path, allow_truncated=allow_truncated)
    runs = [{'zones': {str(zid): analyze_zone(z) for zid, z in zones.items()}}
            for zones in zr.runs]
    return {'bag': str(bag.bag_file(path)), 'truncated': zr.truncated, 'note': zr.note(),
            'zones': runs[-1]['zones'], 'runs': runs}


def _fmt(x: float | None, scale: float, spec: str) -> str:
    return '-' if x is None else format(x * scale, spec)


def format_table(result: dict[str, Any]) -> str:
    """Human-readable table: speed in mm/s, pressure in bar, time in s."""
    lines = [f'bag: {result["bag"]}' + ('  (TRUNCATED: metrics of the readable part)'
                                         if result['truncated'] else '')]
    if result.get('note'):
        lines.append(f'note: {result["note"]}')
    if result.get('run'):
        lines.append(f'run: {result["run"]["status"]}')
    lines.append('overshoot: peak of the transient beyond the settled value (set point + '
                 'offset) in the step\'s direction, the peak deviation for a constant set point; '
                 'offset: mean error over the last 20 % of the segment; settle: time to stay '
                 'within ±2 % of the set point for the last 20 % of the segment; IAE: integral '
                 'of |error| (unit·s); RMS ss: RMS error over the last 20 % (unit)')
    units = {'speed': (1e3, 'mm/s'), 'pressure': (1e-5, 'bar')}
    runs = result.get('runs') or [{'zones': result['zones']}]
    for k, run in enumerate(runs):
        _zone_tables(lines, run['zones'], units,
                     f'run {k + 1} of {len(runs)}, ' if len(runs) > 1 else '')
    return '\n'.join(lines)


def _zone_tables(lines: list[str], zones: dict[str, Any],
                 units: dict[str, tuple[float, str]], prefix: str) -> None:
    for zid, zone in zones.items():
        for signal, rows in zone.items():
            scale, unit = units[signal]
            lines.append(f'{prefix}zone {zid} {signal} ({unit})')
            lines.append(f'  {"segment s":>13} {"set":>8} {"step":>8} {"overshoot":>9} '
                         f'{"os %":>6} {"offset":>8} {"settle s":>8} {unit + "·s IAE":>12} '
                         f'{"RMS ss":>9}')
            for r in rows:
                lines.append(
                    f'  {r["t_start"]:6.1f}-{r["t_end"]:<6.1f}'
                    f' {_fmt(r["setpoint"], scale, ".3f"):>8}'
                    f' {_fmt(r["step"], scale, ".3f"):>8} {_fmt(r["overshoot"], scale, ".4f"):>9}'
                    f' {_fmt(r["overshoot_pct"], 1.0, ".1f"):>6}'
                    f' {_fmt(r.get("settled_offset"), scale, "+.4f"):>8}'
                    f' {_fmt(r["settling_time"], 1.0, ".2f"):>8}'
                    f' {_fmt(r["iae"], scale, ".4g"):>12} {_fmt(r["rms_ss"], scale, ".2e"):>9}')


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
    """The /tbm/attitude, /tbm/attitude/setpoint and zone pressures of a shield bag holding
    one run (several: :class:`bag.BagError` naming them)."""
    runs, _ = load_attitude_runs(path, allow_truncated=allow_truncated)
    if len(runs) > 1:
        starts = ', '.join(f'{r.t[0]:g} s' for r in runs)
        raise bag.BagError(f'{path}: holds {len(runs)} runs (the stamps go back: a '
                           f'restart; starting at {starts})')
    return runs[0]


def load_attitude_runs(path: Path, *, allow_truncated: bool = False
                       ) -> tuple[list[AttitudeRecord], int]:
    """:func:`load_attitude` for every run of the bag (:func:`split_runs`), and the number
    of repeated or stray messages dropped."""
    att: list[Row] = []
    sp: list[Row] = []
    zp: dict[int, list[Row]] = {}
    parts: dict[int, list[np.ndarray]] = {}
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        topics = reader.topics()
        if '/tbm/attitude' not in topics:
            raise bag.BagError(f'{path}: no /tbm/attitude messages (not a shield run)')
        states = [t for t in topics if _ZONE_TOPIC.search(t) and t.endswith('/state')]
        _require_types(path, topics, ['/tbm/attitude', '/tbm/attitude/setpoint', *states])
        cols = _shield_columns(reader)
        fast = [series.series(cols, '/tbm/attitude', ('pitch', 'yaw', 'pitch_rate',
                                                       'yaw_rate')),
                series.series(cols, '/tbm/attitude/setpoint', ('pitch', 'yaw')),
                *[series.series(cols, t, ('pressure',), by_zone=True) for t in states]]
        if all(r is not None for r in fast):  # columns, decoded a topic at a time
            a_all, s_all = fast[0][1], fast[1][1]  # type: ignore[index]
            for zid_rows in fast[2:]:
                zid, rows = zid_rows  # type: ignore[misc]
                parts.setdefault(zid, []).append(rows)
        else:
            for rec in reader.messages(['/tbm/attitude', '/tbm/attitude/setpoint', *states]):
                msg = rec.msg
                if rec.topic == '/tbm/attitude':
                    att.append((_stamp(msg), msg.pitch, msg.yaw, msg.pitch_rate,
                                msg.yaw_rate))
                elif rec.topic == '/tbm/attitude/setpoint':
                    sp.append((_stamp(msg), msg.pitch, msg.yaw))
                else:
                    zp.setdefault(int(msg.zone_id), []).append((_stamp(msg), msg.pressure))
            a_all, s_all = series.from_rows(att, 5), series.from_rows(sp, 3)
            parts = {zid: [series.from_rows(rows, 2)] for zid, rows in zp.items()}
    if not len(a_all) or not len(s_all):
        raise bag.BagError(f'{path}: needs /tbm/attitude and /tbm/attitude/setpoint messages')
    att_runs, dropped = series.split(a_all)
    if not att_runs:
        raise bag.BagError(f'{path}: {len(a_all)} /tbm/attitude sample(s): too short to '
                           'analyse (a run needs 2 published samples or more)')
    sp_runs, n = series.split(s_all)
    dropped += n
    zp_runs = {}
    for zid, zparts in parts.items():
        zp_runs[zid], n = series.split(series.joined(zparts, 2))
        dropped += n
    if any(len(r) != len(att_runs) for r in [sp_runs, *zp_runs.values()]):
        raise bag.BagError(f'{path}: the attitude, its set point and the zone states go back '
                           'in time a different number of times; cannot pair their runs')
    records = []
    for k, (a, s) in enumerate(zip(att_runs, sp_runs, strict=True)):
        _require_finite(path, '/tbm/attitude', ('stamp', 'pitch', 'yaw', 'pitch_rate',
                                                'yaw_rate'), a)
        _require_finite(path, '/tbm/attitude/setpoint', ('stamp', 'pitch', 'yaw'), s)
        idx = np.searchsorted(s[:, 0], a[:, 0], side='right') - 1
        keep = idx >= 0
        a, idx = a[keep], idx[keep]
        pressures = np.full((len(a), 4), np.nan)
        for zid, runs in zp_runs.items():
            z = runs[k]
            j = np.clip(np.searchsorted(z[:, 0], a[:, 0], side='right') - 1, 0, len(z) - 1)
            if 0 <= zid < 4:
                pressures[:, zid] = z[j, 1]
        records.append(AttitudeRecord(t=a[:, 0], pitch=a[:, 1], yaw=a[:, 2],
                                      pitch_rate=a[:, 3], yaw_rate=a[:, 4],
                                      pitch_sp=s[idx, 1], yaw_sp=s[idx, 2],
                                      zone_pressure=pressures))
    return records, dropped


def forcing_frequencies(path: Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(disturbance, parameter variation) frequencies (Hz) at which the run forces the
    shield (:func:`forcing_hz`): from the attitude parameters in the run.json beside the bag,
    else seed 001's defaults."""
    p, uncertain = dataclasses.asdict(AttitudeParams()), True
    try:
        info = json.loads((bag.bag_file(path).parent / 'run.json').read_text())
        p.update(info['parameters']['attitude'])
        uncertain = bool(info.get('scenario_data', {}).get('uncertain', True))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, bag.BagError):
        pass  # a bag recorded elsewhere: seed 001's values
    return forcing_hz(p, uncertain)


def analyze_shield(path: Path, *, allow_truncated: bool = False,
                   disturbance_hz: Sequence[float] | None = None,
                   variation_hz: Sequence[float] | None = None) -> dict[str, Any]:
    """Attitude tracking per plane (:mod:`tbm_thrust_sim.analysis.attitude_metrics`, rad) and a
    summary per zone (pressure and stroke, SI; over the whole bag) of a shield bag. A bag
    with several runs: ``attitude`` and ``duration`` of the last, ``runs`` of each, and
    ``note`` says so. The forcing frequencies (Hz) a spectral line is matched against:
    given, or :func:`forcing_frequencies` of the bag."""
    records, dropped = load_attitude_runs(path, allow_truncated=allow_truncated)
    known_w, known_var = forcing_frequencies(path)
    w_hz = known_w if disturbance_hz is None else tuple(disturbance_hz)
    var_hz = known_var if variation_hz is None else tuple(variation_hz)

    def planes_of(a: AttitudeRecord) -> dict[str, Any]:
        return {plane: plane_metrics(a.t, getattr(a, f'{plane}_sp') - getattr(a, plane),
                                     w_hz, var_hz).to_dict() for plane in ('pitch', 'yaw')}
    runs = [{'duration': float(a.t[-1]), 'attitude': planes_of(a)} for a in records]
    a = records[-1]
    planes = runs[-1]['attitude']
    notes = []
    if len(runs) > 1:
        notes.append(f'{len(runs)} runs (the stamps go back: a restart; each analysed on its '
                     'own; zone summaries over the whole bag)')
    if dropped:
        notes.append(f'{dropped} repeated or stray old messages dropped')
    zones: dict[str, dict[str, float]] = {}
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        truncated = reader.truncated
        wanted = [t for t in reader.topics() if _ZONE_TOPIC.search(t) and t.endswith('/state')]
        rows: dict[int, list[np.ndarray]] = {}
        cols = _shield_columns(reader)
        fast = [series.series(cols, t, ('pressure', 'stroke', 'pprv_flow'), by_zone=True)
                for t in wanted]
        if all(r is not None for r in fast):
            for zid, zrows in fast:  # type: ignore[misc]
                rows.setdefault(zid, []).append(zrows[:, 1:])
        else:
            decoded: dict[int, list[Row]] = {}
            for rec in reader.messages(wanted):
                decoded.setdefault(int(rec.msg.zone_id), []).append(
                    (rec.msg.pressure, rec.msg.stroke, rec.msg.pprv_flow))
            rows = {zid: [series.from_rows(r, 3)] for zid, r in decoded.items()}
        events = [rec.msg for rec in reader.messages(['/diagnostics'])] \
            if '/diagnostics' in reader.topics() else []
    for zid, r in sorted(rows.items()):
        z = series.joined(r, 3)
        zones[str(zid)] = {'pressure_mean': float(z[:, 0].mean()),
                           'pressure_min': float(z[:, 0].min()),
                           'pressure_max': float(z[:, 0].max()),
                           'stroke_start': float(z[0, 1]), 'stroke_end': float(z[-1, 1]),
                           'relief_open_fraction': float(np.mean(z[:, 2] > 0.0))}
    return {'bag': str(bag.bag_file(path)), 'truncated': truncated, 'duration': float(a.t[-1]),
            'attitude': planes, 'zones': zones, 'runs': runs, 'note': '; '.join(notes),
            'events': [{'t': _stamp(e), 'name': s.name, 'message': s.message}
                       for e in events for s in e.status]}


def is_shield_bag(path: Path, *, allow_truncated: bool = False) -> bool:
    """True when the bag holds /tbm/attitude (a shield run)."""
    with bag.BagReader(path, allow_truncated=allow_truncated) as reader:
        return '/tbm/attitude' in reader.topics()
