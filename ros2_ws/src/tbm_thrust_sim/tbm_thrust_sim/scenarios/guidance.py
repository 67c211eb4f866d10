"""The shield against the designed tunnel axis: its pose in the ``tunnel`` frame, the guidance
quantities a guidance system shows, the guidance system as a sensor, the tolerance bands
(docs/STEERING.md).

Pose (frame ``tunnel``, REP-103: x, y left, z up). The shield axis in ``tunnel`` is

    d = (cos th cos h, cos th sin h, -sin th),   h = psi_ref + psi

(R = Rz(h) Ry(th) applied to +x: pitch th positive nose down, yaw positive nose left), with
th, psi the plant's pitch and yaw and psi_ref the DTA's bearing at the drive's start station
(the plant's small-angle soil spring acts about it, as seed 001's acts about its own zero).
The shield's centre C (mid-length on the axis) moves along the axis at the advance speed,
C' = x' d: the steady motion of a rigid shield sliding along a circular bore (a rotation about
the curve's centre moves the chord's midpoint parallel to the chord); head (cutterhead centre)
H = C + (L/2) d and tail T = C - (L/2) d, L the shield length.

Guidance quantities (the display of VMT SLS-T and similar systems, as they are commonly
described; docs/STEERING.md says what was and was not verified):

- station: chainage of the head's projection on the horizontal alignment (closest point in plan);
- dev_h of a point: its plan offset from the alignment at its own station, positive RIGHT
  looking in the drive direction; dev_v: its elevation minus the profile's at that station,
  positive UP;
- trend = (dev_head - dev_tail) / L per plane (rad = m/m): how the deviation grows per m of
  advance if the attitude is held; 0 for a shield lying on a chord of an arc;
- design attitude: the mean of the DTA's directions at the tail's and the head's stations,
  pitch = -(gamma_t + gamma_h)/2, yaw = (b_t + b_h)/2 - psi_ref: the direction in which a
  shield lying across the DTA (mean of its end deviations 0) moves to stay so. On lines and
  arcs it is the chord's direction (a shield lying on the DTA); in a clothoid it exceeds it by
  kappa' L^2/12 and the ends deviate by -+ kappa' L^3/24 (docs/STEERING.md).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Any

import numpy as np

from tbm_thrust_control.laws.steering import GuidanceData
from tbm_thrust_control.messages import header
from tbm_thrust_control.spec import InputError, param, validate
from tbm_thrust_sim.scenarios.alignment import Alignment

SHIELD_GUIDANCE = 'tbm_thrust_msgs/msg/ShieldGuidance'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
PATH = 'nav_msgs/msg/Path'
GUIDANCE_TOPIC = '/tbm/guidance'
POSE_TOPIC = '/tbm/shield/pose'
DTA_TOPIC = '/tbm/dta'
FRAME = 'tunnel'
LEVELS = ('ok', 'warning', 'alarm')


def axis(pitch: float, heading: float) -> np.ndarray:
    """Unit shield axis d in ``tunnel`` for pitch (rad, nose down +) and heading (rad, left +)."""
    ct = math.cos(pitch)
    return np.array([ct * math.cos(heading), ct * math.sin(heading), -math.sin(pitch)])


def quaternion(pitch: float, heading: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of Rz(heading) Ry(pitch) (REP-103 yaw-pitch, no roll)."""
    cy, sy = math.cos(heading / 2), math.sin(heading / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return (-sy * sp, cy * sp, sy * cp, cy * cp)


def guidance_of(dta: Alignment, head: np.ndarray, tail: np.ndarray, yaw_ref: float = 0.0,
                guess: float | None = None, level: int = 0) -> GuidanceData:
    """Guidance quantities of a shield with head and tail centres ``head``, ``tail`` (m, in
    ``tunnel``; module docstring); ``guess``: a station near the head's (faster projection)."""
    length = float(np.linalg.norm(head - tail))
    s_h, left_h = dta.project_plan(float(head[0]), float(head[1]), guess)
    s_t, left_t = dta.project_plan(float(tail[0]), float(tail[1]),
                                   None if guess is None else s_h - length)
    a_h, a_t = dta.at(s_h), dta.at(s_t)
    dv_h, dv_t = float(head[2]) - a_h.z, float(tail[2]) - a_t.z
    d_yaw = 0.5 * (a_h.bearing + a_t.bearing)
    d_pitch = -0.5 * (a_h.grade_angle + a_t.grade_angle)
    return GuidanceData(station=s_h, dev_h_head=-left_h, dev_v_head=dv_h, dev_h_tail=-left_t,
                        dev_v_tail=dv_t, trend_h=(left_t - left_h) / length,
                        trend_v=(dv_h - dv_t) / length, design_pitch=d_pitch,
                        design_yaw=d_yaw - yaw_ref, level=level)


class ShieldPose:
    """The shield's centre in ``tunnel`` integrated from the advance and the attitude."""

    def __init__(self, centre: np.ndarray, length: float, yaw_ref: float) -> None:
        self.centre = np.array(centre, dtype=float)
        self.length = length
        self.yaw_ref = yaw_ref

    @classmethod
    def on_axis(cls, dta: Alignment, station: float, length: float, dev_h: float = 0.0,
                dev_v: float = 0.0) -> ShieldPose:
        """Centre at ``station`` offset by dev_h (right +) in plan and dev_v (up +); the
        heading reference psi_ref is the DTA's bearing there."""
        a = dta.at(station)
        left = np.array([-math.sin(a.bearing), math.cos(a.bearing), 0.0])
        return cls(a.xyz - dev_h * left + np.array([0.0, 0.0, dev_v]), length, a.bearing)

    def advance(self, dx: float, pitch: float, yaw: float) -> None:
        """Move the centre by ``dx`` (m of advance) along the axis at (pitch, yaw) (rad)."""
        self.centre += dx * axis(pitch, self.yaw_ref + yaw)

    def ends(self, pitch: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """(head, tail) centres, m."""
        half = 0.5 * self.length * axis(pitch, self.yaw_ref + yaw)
        return self.centre + half, self.centre - half


@dataclasses.dataclass(frozen=True)
class GuidanceParams:
    """The guidance system as a sensor and its tolerance bands (``--set guidance.<name>``)."""

    warn: float = param(0.025, 'm', 0.0, 10.0, 'warning band: |deviation| >= warn')
    alarm: float = param(0.050, 'm', 0.0, 10.0, 'alarm band: |deviation| >= alarm')
    rate: float = param(1.0, 'Hz', 0.01, 1000.0, 'position update rate (total station)')
    delay: float = param(0.0, 's', 0.0, 100.0, 'reading delay')
    sigma: float = param(0.0, 'm', 0.0, 0.1, 'noise of each deviation reading (1 sigma)')
    hysteresis: float = param(0.002, 'm', 0.0, 1.0,
                              'a band is left only below it by this much (no flapping of '
                              'the level on readings around a band edge)')

    def __post_init__(self) -> None:
        validate(self, 'guidance.')
        if self.warn > self.alarm:
            raise InputError(f'guidance.warn = {self.warn:g} m must not exceed guidance.alarm '
                             f'= {self.alarm:g} m')


    def steps(self, h: float) -> tuple[int, int]:
        """(reading period, delay) in control steps of h s, or InputError naming
        ``guidance.rate`` / ``guidance.delay`` when either is not a whole number of steps
        (as ``sensors.*_rate``: a reading is taken at a control step)."""
        period = 1.0 / (self.rate * h)
        if abs(period - round(period)) > 1e-6 or round(period) < 1:
            raise InputError(f'guidance.rate = {self.rate:g} Hz must divide the control rate '
                             f'{1 / h:g} Hz into whole steps')
        lag = self.delay / h
        if abs(lag - round(lag)) > 1e-6:
            raise InputError(f'guidance.delay = {self.delay:g} s must be a whole number of '
                             f'control periods ({h:g} s)')
        return round(period), round(lag)


REALISTIC = {'delay': 1.0, 'sigma': 0.002}
"""Guidance overrides of the realistic sensor preset (docs/STEERING.md)."""


def level_of(g: GuidanceData, p: GuidanceParams) -> int:
    """0 ok, 1 warning, 2 alarm: the band of the worst of the four deviations."""
    worst = max(abs(g.dev_h_head), abs(g.dev_v_head), abs(g.dev_h_tail), abs(g.dev_v_tail))
    return 2 if worst >= p.alarm else 1 if worst >= p.warn else 0


def _grow(x: float, h: float) -> float:
    return x + h if x >= 0.0 else x - h


class ToleranceMonitor:
    """Tracks the level of successive readings; returns a transition once per change."""

    def __init__(self, p: GuidanceParams) -> None:
        self.p = p
        self.level = 0
        self.transitions: list[dict[str, Any]] = []

    def update(self, t: float, g: GuidanceData) -> tuple[GuidanceData, int | None]:
        """The reading with its level, and the new level if it changed (else None). A
        level rises as soon as a deviation reaches its band and falls only once every
        deviation is ``hysteresis`` inside the lower band's edge."""
        level = level_of(g, self.p)
        if level < self.level:
            h = self.p.hysteresis
            shifted = dataclasses.replace(
                g, dev_h_head=_grow(g.dev_h_head, h), dev_v_head=_grow(g.dev_v_head, h),
                dev_h_tail=_grow(g.dev_h_tail, h), dev_v_tail=_grow(g.dev_v_tail, h))
            level = min(self.level, level_of(shifted, self.p))
        g = dataclasses.replace(g, level=level)
        if level == self.level:
            return g, None
        self.level = level
        self.transitions.append({'t': t, 'station': g.station, 'level': LEVELS[level]})
        return g, level


class GuidanceSensor:
    """The guidance system: the true quantities sampled every 1/rate s, noise on each
    deviation (trends recomputed from the noisy ones), available ``delay`` s later."""

    def __init__(self, p: GuidanceParams, seed: int | None) -> None:
        self.p = p
        self.period = 1.0 / p.rate
        self.next_t = 0.0
        self.queue: collections.deque[tuple[float, float, GuidanceData]] = collections.deque()
        self.rng = np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(seed, spawn_key=(2000,))))

    def due(self, t: float) -> bool:
        """True when a measurement is taken at t (s)."""
        return t >= self.next_t - 1e-9

    def measure(self, t: float, truth: GuidanceData, length: float) -> None:
        """Take the reading at t of the true quantities (call when :meth:`due`)."""
        self.next_t = t + self.period
        g = truth
        if self.p.sigma > 0.0:
            n = self.p.sigma * self.rng.standard_normal(4)
            g = dataclasses.replace(truth, dev_h_head=truth.dev_h_head + n[0],
                                    dev_v_head=truth.dev_v_head + n[1],
                                    dev_h_tail=truth.dev_h_tail + n[2],
                                    dev_v_tail=truth.dev_v_tail + n[3])
            g = dataclasses.replace(g, trend_h=(g.dev_h_head - g.dev_h_tail) / length,
                                    trend_v=(g.dev_v_head - g.dev_v_tail) / length)
        self.queue.append((t + self.p.delay, t, g))

    def available(self, t: float) -> tuple[float, GuidanceData] | None:
        """(time taken, reading) of the newest reading that became available by t (s),
        once; None if none."""
        out = None
        while self.queue and self.queue[0][0] <= t + 1e-9:
            _, t_meas, g = self.queue.popleft()
            out = (t_meas, g)
        return out


def guidance_msg(stamp_ns: int, g: GuidanceData) -> dict[str, Any]:
    """ShieldGuidance from a reading."""
    return {'header': header(stamp_ns, FRAME), 'station': g.station,
            'dev_h_head': g.dev_h_head, 'dev_v_head': g.dev_v_head,
            'dev_h_tail': g.dev_h_tail, 'dev_v_tail': g.dev_v_tail,
            'trend_h': g.trend_h, 'trend_v': g.trend_v, 'design_pitch': g.design_pitch,
            'design_yaw': g.design_yaw, 'level': int(g.level)}


def pose(stamp_ns: int, point: np.ndarray, pitch: float, heading: float) -> dict[str, Any]:
    """geometry_msgs/PoseStamped in ``tunnel``."""
    qx, qy, qz, qw = quaternion(pitch, heading)
    return {'header': header(stamp_ns, FRAME), 'pose': {
        'position': {'x': float(point[0]), 'y': float(point[1]), 'z': float(point[2])},
        'orientation': {'x': qx, 'y': qy, 'z': qz, 'w': qw}}}


def dta_path(stamp_ns: int, dta: Alignment, step: float = 0.5) -> dict[str, Any]:
    """nav_msgs/Path of the DTA every ``step`` m, oriented along it."""
    return {'header': header(stamp_ns, FRAME), 'poses': [
        pose(stamp_ns, a.xyz, -a.grade_angle, a.bearing) for a in dta.samples(step)]}
