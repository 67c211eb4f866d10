"""Drives: several rings along a designed tunnel axis on the coupled plant, steered by an outer
loop (docs/STEERING.md).

A drive is a sequence of rings. Each ring is one run of
:func:`tbm_thrust_sim.running.shield_runner.simulate_shield` (the four zones on one shield) from the
jacks' initial stroke until ``ring_length`` of advance at ``speed``; between rings the
machine stops and the next ring is built (a discrete event): the jacks are retracted onto a new
ring built square to the shield at its current attitude, so every stroke starts again at the
initial stroke while the shield keeps its position and attitude (the plant model is rebuilt
with that attitude; the zone controllers restart, their stroke-based estimates being new; the
attitude controller and the steering keep their state). Nothing moves during the build, so it
takes no simulated time here (on a machine 20-40 min).

The outer loop (:class:`DriveLoop`) runs inside each step of the ring: the shield's pose is
integrated from the plant's advance and attitude (truth, :class:`guidance.ShieldPose`); the
guidance system samples it (:class:`guidance.GuidanceSensor`); the tolerance monitor grades
each reading; the steering controller (tbm_thrust_control.laws.steering) turns the readings into
the attitude set points. Published: /tbm/guidance (each reading), /tbm/shield/pose (every
publish tick), /tbm/dta (once, transient-local), /diagnostics at tolerance transitions and
ring builds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control import messages as m
from tbm_thrust_control.laws import steering as steering_mod
from tbm_thrust_control.spec import InputError, param, validate
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.shield import ShieldState
from tbm_thrust_sim.plant.zone import Ground
from tbm_thrust_sim.scenarios import guidance as gd
from tbm_thrust_sim.scenarios.alignment import Alignment, load
from tbm_thrust_sim.scenarios.catalog import BAR, KN, MM_S, ShieldScenario, ShieldSegment

Sink = Callable[[str, str, dict, int], None]


@dataclasses.dataclass(frozen=True)
class DriveParams:
    """A drive's geometry and schedule (``--set drive.<name>``)."""

    start_station: float = param(0.0, 'm', -1e6, 1e6, "station of the shield's centre at the start")
    rings: float = param(3.0, '1', 1.0, 1000.0, 'rings to drive (whole number)')
    ring_length: float = param(1.5, 'm', 0.1, 1.9, 'advance per ring (inside the 2 m stroke)')
    speed: float = param(1.2 * MM_S, 'm/s', 1e-5, 2e-3,
                         'advance speed (1.2 mm/s = 72 mm/min, a typical EPB)')
    offset_h: float = param(0.0, 'm', -0.5, 0.5,
                            'initial horizontal deviation, mean of head and tail (right +)')
    offset_v: float = param(0.0, 'm', -0.5, 0.5,
                            'initial vertical deviation, mean of head and tail (up +)')
    attitude_h: float = param(0.0, 'rad', -0.02, 0.02,
                              'initial yaw against the design attitude (left +)')
    attitude_v: float = param(0.0, 'rad', -0.02, 0.02,
                              'initial pitch against the design attitude (nose down +)')

    def __post_init__(self) -> None:
        validate(self, 'drive.')
        if self.rings != round(self.rings):
            raise InputError(f'drive.rings = {self.rings:g}; allowed: a whole number')


@dataclasses.dataclass(frozen=True)
class DriveScenario:
    """A named drive: the alignment, the drive's defaults, the sectors' ground (0 top, 1
    right, 2 bottom, 3 left; stratified) and the zones' pressure in the ideal-moment mode."""

    name: str
    source: str
    description: str
    alignment: str
    params: DriveParams
    grounds: tuple[Ground, Ground, Ground, Ground]
    pressure: float = 64 * BAR
    publish_rate: float = 10.0

    @property
    def duration(self) -> float:
        """Simulated time of the whole drive, s."""
        return self.params.rings * self.params.ring_length / self.params.speed


def _stratified(top: float, right: float, bottom: float,
                left: float) -> tuple[Ground, Ground, Ground, Ground]:
    a = 2.0e8
    return (Ground(a=a, b=top * KN), Ground(a=a, b=right * KN), Ground(a=a, b=bottom * KN),
            Ground(a=a, b=left * KN))


DRIVES: dict[str, DriveScenario] = {d.name: d for d in (
    DriveScenario('drive-s-curve', 'ours (issue 14)',
                  "3 rings of 1.5 m at 1.2 mm/s through the S-curve's reverse clothoid (R +300 "
                  '-> -300 m), stratified face, starting 15 mm right and 10 mm low',
                  's-curve-300', DriveParams(start_station=57.0, offset_h=0.015,
                                             offset_v=-0.010),
                  _stratified(100, 100, 130, 110)),
    DriveScenario('drive-sag', 'ours (issue 14)',
                  '2 rings of 1.5 m at 1.2 mm/s into the vertical sag curve (R 1000 m, -2 % -> '
                  '+2 %), stratified face, starting 10 mm high',
                  'sag', DriveParams(start_station=29.0, rings=2.0, offset_v=0.010),
                  _stratified(100, 100, 130, 100)),
)}


def get(name: str) -> DriveScenario:
    """A drive by name, or :class:`InputError`."""
    try:
        return DRIVES[name]
    except KeyError:
        raise InputError(f'unknown drive {name!r}; allowed: {", ".join(sorted(DRIVES))}') \
            from None


def check_range(dta: Alignment, p: DriveParams, length: float) -> None:
    """The drive must stay on the alignment (InputError naming drive.start_station)."""
    lo = p.start_station - length / 2
    hi = p.start_station + length / 2 + 1.2 * p.rings * p.ring_length
    if lo < dta.start or hi > dta.end:
        raise InputError(f'drive.start_station = {p.start_station:g} m: the drive covers '
                         f'{lo:.2f} .. {hi:.2f} m; alignment {dta.name} spans {dta.start:g} .. '
                         f'{dta.end:g} m')


def drive_attitude(overrides: Mapping[str, float]) -> AttitudeParams:
    """The shield of a drive (``--set attitude.*``): unless ``attitude.bore_memory`` is set,
    the bore follows the shield over half its length (the mean lag of the bore its
    cutterhead cut over the last shield length; docs/MODEL.md)."""
    from tbm_thrust_control.spec import with_overrides
    att = with_overrides(AttitudeParams(), overrides, 'attitude.')
    if 'bore_memory' not in overrides:
        att = dataclasses.replace(att, bore_memory=0.5 * att.length)
    return att


def design_attitude(dta: Alignment, station: float, length: float,
                    yaw_ref: float) -> tuple[float, float]:
    """The design attitude (pitch, yaw) (rad; :mod:`tbm_thrust_sim.scenarios.guidance`) of a shield
    of
    ``length`` centred on the DTA at ``station``."""
    a, b = dta.at(station - length / 2), dta.at(station + length / 2)
    return -0.5 * (a.grade_angle + b.grade_angle), 0.5 * (a.bearing + b.bearing) - yaw_ref


class DriveLoop:
    """The reference hook of simulate_shield for a drive (module docstring)."""

    def __init__(self, dta: Alignment, pose: gd.ShieldPose, sensor: gd.GuidanceSensor,
                 monitor: gd.ToleranceMonitor, steer: Any, sink: Sink) -> None:
        self.dta, self.pose, self.sensor, self.monitor = dta, pose, sensor, monitor
        self.steer, self.sink = steer, sink
        self.saturated = False
        self.estimate: tuple[float, float] | None = None
        self.prev: tuple[float, float, float] | None = None
        self.station: float | None = None
        self.last: steering_mod.GuidanceData | None = None
        self.readings = 0

    def start_ring(self) -> None:
        """A new ring: the plant's advance coordinate starts again at 0."""
        self.prev = None

    def truth(self, pitch: float, yaw: float) -> steering_mod.GuidanceData:
        """The true guidance quantities now."""
        head, tail = self.pose.ends(pitch, yaw)
        return gd.guidance_of(self.dta, head, tail, self.pose.yaw_ref, self.station)

    def setpoint(self, n: int, t: float, x: ShieldState, publish: bool) -> tuple[float, float]:
        """Integrate the pose to t, read the guidance, steer (simulate_shield's hook)."""
        return self.setpoint_of(n, t, x.machine.S, publish)

    def next_event(self, n: int, t0: float, h: float, dec: int) -> int:
        """The first step m >= n (at t = t0 + m h) where :meth:`setpoint` does more than
        integrate the pose and hold the set point: a publish tick (m % dec == 0), a guidance
        fix due, or one becoming available (the compiled loop runs the steps between)."""
        m = -(-n // dec) * dec
        m = self._first(n, m, t0, h, lambda t: t >= self.sensor.next_t - 1e-9,
                        self.sensor.next_t)
        if self.sensor.queue:
            q = self.sensor.queue[0][0]
            m = self._first(n, m, t0, h, lambda t: q <= t + 1e-9, q)
        return m

    @staticmethod
    def _first(n: int, m: int, t0: float, h: float, due: Callable[[float], bool],
               t_due: float) -> int:
        """min(m, the first step k >= n with due(t0 + k h)); ``due`` grows true from
        about ``t_due`` on (the predicate itself decides, as the Python loop's does)."""
        k = max(n, int((t_due - t0) / h) - 2)
        if k >= m:
            return m
        while k > n and due(t0 + (k - 1) * h):
            k -= 1
        while k < m and not due(t0 + k * h):
            k += 1
        return k

    def setpoint_of(self, n: int, t: float, S: np.ndarray,
                    publish: bool) -> tuple[float, float]:
        """:meth:`setpoint` on the shield's coordinates S (x, x', pitch, pitch', yaw,
        yaw')."""
        adv, pitch, yaw = float(S[0]), float(S[2]), float(S[4])
        if self.prev is not None:
            self.pose.advance(adv - self.prev[0], 0.5 * (pitch + self.prev[1]),
                              0.5 * (yaw + self.prev[2]))
        self.prev = (adv, pitch, yaw)
        stamp = round(t * 1e9)
        if self.sensor.due(t):
            truth = self.truth(pitch, yaw)
            self.station = truth.station
            self.sensor.measure(t, truth, self.pose.length)
        got = self.sensor.available(t)
        g = None
        if got is not None:
            t_meas, raw = got
            g, changed = self.monitor.update(t, raw)
            meas_ns = round(t_meas * 1e9)
            self.sink(gd.GUIDANCE_TOPIC, gd.SHIELD_GUIDANCE, gd.guidance_msg(meas_ns, g), meas_ns)
            self.readings += 1
            if changed is not None:
                self.sink(m.DIAGNOSTICS, m.DIAGNOSTIC_ARRAY, tolerance_diagnostic(stamp, g),
                          stamp)
            self.last = g
        sp: tuple[float, float] = self.steer.update(g, self.saturated, self.estimate)
        if publish:
            centre = self.pose.centre
            self.sink(gd.POSE_TOPIC, gd.POSE_STAMPED,
                      gd.pose(stamp, centre, pitch, self.pose.yaw_ref + yaw), stamp)
        return sp

    def feedback(self, saturated: bool, estimate: tuple[float, float] | None = None) -> None:
        """The allocation's saturation in the step just computed and the attitude the
        controller read in it (the fused estimate; rad)."""
        self.saturated = saturated
        if estimate is not None:
            self.estimate = estimate


def tolerance_diagnostic(stamp_ns: int, g: steering_mod.GuidanceData) -> dict[str, Any]:
    """DiagnosticArray of a tolerance transition (level OK / WARN / ERROR)."""
    text = {0: 'inside the tolerance', 1: 'deviation in the warning band',
            2: 'deviation in the alarm band'}[g.level]
    values = {'level': gd.LEVELS[g.level], 'station_m': f'{g.station:.3f}',
              **{f'{k}_mm': f'{1e3 * getattr(g, k):+.1f}'
                 for k in ('dev_h_head', 'dev_v_head', 'dev_h_tail', 'dev_v_tail')}}
    return m.diagnostic_array(stamp_ns, [(g.level, 'tbm/guidance/tolerance', text, values)])


def ring_scenario(drive: DriveScenario, k: int, pitch: float, yaw: float,
                  bore: tuple[float, float] | None = None) -> ShieldScenario:
    """Ring k (0-based) as a shield scenario starting at attitude (pitch, yaw), the bore
    pointing at ``bore`` (None: along the shield)."""
    p = drive.params
    return ShieldScenario(
        f'{drive.name}/ring-{k + 1}', drive.source, drive.description,
        p.ring_length / p.speed, (pitch, pitch), (yaw, yaw), 1.0, p.speed, drive.pressure,
        (ShieldSegment(0.0, drive.grounds),), actuators='zones', publish_rate=drive.publish_rate,
        bore=bore)


def simulate_drive(drive: DriveScenario, dta: Alignment, length: float, steer: Any,
                   guidance_p: gd.GuidanceParams, build_ring: Callable[[ShieldScenario], Any],
                   run_ring: Callable[..., dict[str, Any]], sink: Sink, seed: int | None,
                   log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every ring of ``drive``; ``build_ring(scenario)`` -> the ring's zone controllers,
    ``run_ring(scenario, zone_controllers, t0, reference)`` -> simulate_shield's result.
    Returns the end-of-drive figures (JSON-ready)."""
    p = drive.params
    pose = gd.ShieldPose.on_axis(dta, p.start_station, length)
    d_pitch, d_yaw = design_attitude(dta, p.start_station, length, pose.yaw_ref)
    pitch, yaw = d_pitch + p.attitude_v, d_yaw + p.attitude_h
    # place the shield so that the mean of its head and tail deviations is the offset asked
    g0 = gd.guidance_of(dta, *pose.ends(pitch, yaw), pose.yaw_ref)
    a0 = dta.at(p.start_station)
    left = np.array([-math.sin(a0.bearing), math.cos(a0.bearing), 0.0])
    pose.centre += (-(p.offset_h - 0.5 * (g0.dev_h_head + g0.dev_h_tail)) * left
                    + np.array([0.0, 0.0, p.offset_v - 0.5 * (g0.dev_v_head + g0.dev_v_tail)]))
    steer.reset(pitch, yaw)
    monitor = gd.ToleranceMonitor(guidance_p)
    loop = DriveLoop(dta, pose, gd.GuidanceSensor(guidance_p, seed), monitor, steer, sink)
    sink(gd.DTA_TOPIC, gd.PATH, gd.dta_path(0, dta), 0)
    t0 = 0.0
    rings: list[dict[str, Any]] = []
    bore: tuple[float, float] | None = None  # the first ring: the shield lies in its bore
    for k in range(int(p.rings)):
        scn = ring_scenario(drive, k, pitch, yaw, bore)
        zcs = build_ring(scn)
        loop.start_ring()
        res = run_ring(scn, zcs, t0, loop)
        t0 += scn.duration
        pitch, yaw = float(res['pitch']), float(res['yaw'])
        bore = res['bore']
        g = loop.truth(pitch, yaw)
        rings.append({'ring': k + 1, 't_end': t0, 'station': g.station,
                      'strokes': res['strokes'],
                      'allocation_saturated_steps': res['allocation_saturated_steps'],
                      'violations': res.get('violations', []), 'events': res['events']})
        stamp = round(t0 * 1e9)
        sink(m.DIAGNOSTICS, m.DIAGNOSTIC_ARRAY, m.diagnostic_array(stamp, [(
            m.DIAG_OK, 'tbm/drive/ring', f'ring {k + 1} built: jacks retracted, strokes reset',
            {'ring': str(k + 1), 'station_m': f'{g.station:.3f}'})]), stamp)
        if log is not None:
            log(f'{drive.name}: ring {k + 1}/{int(p.rings)} done at station {g.station:.3f} m, '
                f'dev head h/v {1e3 * g.dev_h_head:+.1f}/{1e3 * g.dev_v_head:+.1f} mm')
    end = loop.truth(pitch, yaw)
    return {'t_end': t0, 'rings': rings, 'pitch': pitch, 'yaw': yaw,
            'guidance_readings': loop.readings, 'tolerance_transitions': monitor.transitions,
            'end_guidance': dataclasses.asdict(end), 'yaw_ref': pose.yaw_ref,
            'bore': list(bore) if bore is not None else [pitch, yaw]}


def drive_overrides(groups: Mapping[str, Mapping[str, float]], drive: DriveScenario,
                    sensors: str) -> tuple[DriveScenario, gd.GuidanceParams]:
    """The drive with ``--set drive.*`` and the guidance with the preset's and ``--set
    guidance.*`` values, validated."""
    from tbm_thrust_control.spec import with_overrides
    params = with_overrides(drive.params, groups.get('drive', {}), 'drive.')
    base = gd.GuidanceParams(**(gd.REALISTIC if sensors == 'realistic' else {}))
    gp = with_overrides(base, groups.get('guidance', {}), 'guidance.')
    return dataclasses.replace(drive, params=params), gp


def alignment_of(drive: DriveScenario, path: str | None = None) -> Alignment:
    """The drive's alignment (shipped), or the user's file ``path`` (``--alignment``)."""
    return load(drive.alignment if path is None else Path(path))
