"""The designed tunnel axis (DTA) as data: a horizontal alignment and a vertical profile, each a
chain of straight lines, circular arcs and clothoids (the elements of LandXML/IFC alignments),
read from YAML or JSON, validated and evaluated (docs/STEERING.md).

Each plane is a curve in its own plane, parameterised by its arc length l:

    heading    phi(l) = phi0 + k0 l + c l^2 / 2,     c = (k1 - k0) / length   (c = 0: line, arc)
    point      p(l) = p0 + int_0^l exp(i phi(u)) du   (complex: real = first coordinate)

A line has k0 = k1 = 0, an arc k0 = k1 = 1/R, a clothoid curvature linear in l. For c != 0,
completing the square phi = phi0 - k0^2/(2c) + (c/2)(u + k0/c)^2 and substituting
u + k0/c = t sqrt(pi/|c|) gives the Fresnel integrals C, S (scipy.special.fresnel):

    int exp(i phi) du = sqrt(pi/|c|) exp(i (phi0 - k0^2/(2c))) [dC + i sgn(c) dS]

- Horizontal (plan, frame ``tunnel``: x forward at the start, y left): coordinates (x, y), heading
  = bearing counter-clockwise from +x (REP-103 yaw, nose left positive), curvature > 0 curving
  left. The station (chainage) is the plan arc length plus the first element's station.
- Vertical (profile): coordinates (station, elevation z), heading = grade angle gamma (rise
  positive), curvature > 0 concave up (a sag). An element's ``length`` is its arc length in the
  profile plane; its station span follows from the geometry (u' = cos gamma).

The file's coordinates are the ``tunnel`` frame itself (REP-103: x, y left, z up); the shipped
files start at the origin with bearing 0, so the simulated yaw is the bearing.
"""

from __future__ import annotations

import cmath
import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import fresnel

from tbm_thrust_control.spec import InputError

KINDS = ('line', 'arc', 'clothoid')
POS_TOL = 1e-3
"""Position/station tolerance at a joint, m."""
DIR_TOL = 1e-5
"""Direction tolerance at a joint, rad."""
CURV_TOL = 1e-6
"""Curvature tolerance at a clothoid's joints, 1/m."""


def _fresnel(t: float) -> tuple[float, float]:
    s, c = fresnel(t)
    return float(c), float(s)


@dataclasses.dataclass(frozen=True)
class Element:
    """One element of a plane: start (arc length ``l0`` in the chain, point ``p0`` complex,
    heading ``phi0`` rad), ``length`` m, curvature ``k0`` -> ``k1`` 1/m."""

    kind: str
    l0: float
    length: float
    p0: complex
    phi0: float
    k0: float
    k1: float

    @property
    def c(self) -> float:
        """Curvature rate dk/dl, 1/m^2."""
        return (self.k1 - self.k0) / self.length

    def heading(self, arc: float) -> float:
        """phi at arc length l from the element's start, rad."""
        return self.phi0 + self.k0 * arc + 0.5 * self.c * arc * arc

    def curvature(self, arc: float) -> float:
        """k at arc length l from the element's start, 1/m."""
        return self.k0 + self.c * arc

    def point(self, arc: float) -> complex:
        """p at arc length l from the element's start (module docstring)."""
        c, k0 = self.c, self.k0
        if abs(c) * self.length ** 2 < 1e-12:  # line or arc (or a clothoid that is one)
            k = k0 + 0.5 * c * arc
            if abs(k * arc) < 1e-9:
                return self.p0 + arc * cmath.exp(1j * (self.phi0 + 0.5 * k * arc))
            return self.p0 + (cmath.exp(1j * (self.phi0 + k * arc)) - cmath.exp(1j * self.phi0)) \
                / (1j * k)
        scale = math.sqrt(math.pi / abs(c))
        t0 = (k0 / c) / scale
        t1 = (arc + k0 / c) / scale
        c0, s0 = _fresnel(t0)
        c1, s1 = _fresnel(t1)
        sgn = 1.0 if c > 0 else -1.0
        rot = cmath.exp(1j * (self.phi0 - k0 * k0 / (2 * c)))
        return self.p0 + scale * rot * complex(c1 - c0, sgn * (s1 - s0))

    def end(self) -> tuple[complex, float, float]:
        """(point, heading, curvature) at the element's end."""
        return self.point(self.length), self.heading(self.length), self.k1


def _num(raw: Mapping[str, Any], key: str, where: str, default: float | None = None,
         allow_inf: bool = False) -> float:
    if key not in raw:
        if default is None:
            raise InputError(f'{where}: missing field {key!r}')
        return default
    v = raw[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f'{where}.{key} = {v!r} is not a number')
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise InputError(f'{where}.{key} = {v!r}; allowed: a finite number'
                         + (' or .inf' if allow_inf else ''))
    return v


def _curv(radius: float, where: str, key: str) -> float:
    if radius == 0.0:
        raise InputError(f'{where}.{key} = 0; allowed: a nonzero radius (m, signed) or .inf')
    return 0.0 if math.isinf(radius) else 1.0 / radius


class Plane:
    """A validated chain of elements of one plane (module docstring)."""

    def __init__(self, raw: Mapping[str, Any], plane: str, min_radius: float) -> None:
        first = ('x', 'y', 'bearing') if plane == 'horizontal' else ('station', 'elevation',
                                                                       'grade')
        if not isinstance(raw, Mapping):
            raise InputError(f'{plane}: expected a mapping with start and elements')
        start = raw.get('start')
        if not isinstance(start, Mapping):
            raise InputError(f'{plane}.start: missing (fields: station, '
                             + ', '.join(f for f in first if f != 'station') + ')')
        items = raw.get('elements')
        if not isinstance(items, Sequence) or isinstance(items, str) or not items:
            raise InputError(f'{plane}.elements: expected a non-empty list')
        self.plane = plane
        station0 = _num(start, 'station', f'{plane}.start')
        if plane == 'horizontal':
            p = complex(_num(start, 'x', f'{plane}.start'), _num(start, 'y', f'{plane}.start'))
            phi = _num(start, 'bearing', f'{plane}.start')
        else:
            p = complex(station0, _num(start, 'elevation', f'{plane}.start'))
            phi = math.atan(_num(start, 'grade', f'{plane}.start'))
        self.station0 = station0
        k_prev: float | None = None
        kind_prev = ''
        l_chain = 0.0
        elements: list[Element] = []
        for i, e in enumerate(items):
            where = f'{plane}.elements[{i}]'
            if not isinstance(e, Mapping):
                raise InputError(f'{where}: expected a mapping')
            kind = e.get('type')
            if kind not in KINDS:
                raise InputError(f'{where}.type = {kind!r}; allowed: {", ".join(KINDS)}')
            length = _num(e, 'length', where)
            if not length > 0.0:
                raise InputError(f'{where}.length = {length:g} m; allowed: > 0')
            if kind == 'line':
                k0 = k1 = 0.0
            elif kind == 'arc':
                k0 = k1 = _curv(_num(e, 'radius', where, allow_inf=False), where, 'radius')
            else:
                k0 = _curv(_num(e, 'radius_start', where, allow_inf=True), where,
                           'radius_start')
                k1 = _curv(_num(e, 'radius_end', where, allow_inf=True), where, 'radius_end')
            for key, k in (('start', k0), ('end', k1)):
                if abs(k) > 1.0 / min_radius + 1e-12:
                    raise InputError(f'{where}: radius {1 / k:g} m at its {key} is tighter '
                                     f'than min_radius = {min_radius:g} m')
            # the station this element should start at
            station = station0 + l_chain if plane == 'horizontal' else p.real
            given = _num(e, 'station', where, default=station)
            if abs(given - station) > POS_TOL:
                raise InputError(f'{where}.station = {given:g} m; the previous elements end at '
                                 f'{station:.4f} m (tolerance {POS_TOL * 1e3:g} mm)')
            self._check_start(e, where, p, phi)
            if k_prev is not None and 'clothoid' in (kind, kind_prev) \
                    and abs(k0 - k_prev) > CURV_TOL:
                raise InputError(f'{where}: curvature {k0:g} 1/m at its start differs from '
                                 f'{k_prev:g} 1/m at the end of the element before (a clothoid '
                                 'joint must be curvature-continuous)')
            el = Element(kind, l_chain, length, p, phi, k0, k1)
            elements.append(el)
            p, phi, k_prev = el.end()
            kind_prev = kind
            l_chain += length
        self.elements = elements
        self.length = l_chain
        self._l0 = np.array([el.l0 for el in elements])
        if plane == 'vertical':
            for i, el in enumerate(elements):
                for arc in (0.0, el.length):
                    if abs(el.heading(arc)) >= 0.5:
                        raise InputError(f'{plane}.elements[{i}]: grade angle '
                                         f'{el.heading(arc):g} rad; allowed: |angle| < 0.5 rad')
            self._u0 = np.array([el.p0.real for el in elements])
            self.u_end = elements[-1].point(elements[-1].length).real

    def _check_start(self, e: Mapping[str, Any], where: str, p: complex, phi: float) -> None:
        """A given start point/direction must continue the chain (within the tolerances)."""
        keys = ('x', 'y') if self.plane == 'horizontal' else (None, 'elevation')
        for key, value in zip(keys, (p.real, p.imag), strict=True):
            if key is not None and key in e:
                v = _num(e, key, where)
                if abs(v - value) > POS_TOL:
                    raise InputError(f'{where}.{key} = {v:.4f} m; the element before ends at '
                                     f'{value:.4f} m (position not continuous, tolerance '
                                     f'{POS_TOL * 1e3:g} mm)')
        dkey = 'bearing' if self.plane == 'horizontal' else 'grade'
        if dkey in e:
            v = _num(e, dkey, where)
            angle = v if dkey == 'bearing' else math.atan(v)
            if abs(angle - phi) > DIR_TOL:
                ends = phi if dkey == 'bearing' else math.tan(phi)
                raise InputError(f'{where}.{dkey} = {v:.7g}; the element before ends at '
                                 f'{ends:.7g} (tangent not continuous, tolerance '
                                 f'{DIR_TOL:g} rad)')

    def locate(self, arc: float) -> tuple[Element, float]:
        """The element holding chain arc length l (clamped to the chain) and l within it."""
        i = int(np.searchsorted(self._l0, arc, side='right')) - 1
        el = self.elements[min(max(i, 0), len(self.elements) - 1)]
        return el, min(max(arc - el.l0, 0.0), el.length) if i >= 0 else 0.0

    def at(self, arc: float) -> tuple[complex, float, float]:
        """(point, heading, curvature) at chain arc length l (clamped to the chain)."""
        el, u = self.locate(arc)
        return el.point(u), el.heading(u), el.curvature(u)

    def at_station(self, u: float) -> tuple[float, float, float]:
        """Vertical plane: (elevation, grade angle, curvature) at station u (clamped)."""
        i = int(np.searchsorted(self._u0, u, side='right')) - 1
        el = self.elements[min(max(i, 0), len(self.elements) - 1)]
        arc = min(max(u - el.p0.real, 0.0), el.length)
        for _ in range(8):  # Newton on Re p(l) = u, dRe p/dl = cos(phi)
            f = el.point(arc).real - u
            l_new = min(max(arc - f / math.cos(el.heading(arc)), 0.0), el.length)
            if abs(l_new - arc) < 1e-10:
                arc = l_new
                break
            arc = l_new
        return el.point(arc).imag, el.heading(arc), el.curvature(arc)


@dataclasses.dataclass(frozen=True)
class AxisPoint:
    """The DTA at a station: point (x, y, z) m in ``tunnel``, bearing (rad, left positive),
    grade angle (rad, rise positive), plan and profile curvature (1/m)."""

    station: float
    x: float
    y: float
    z: float
    bearing: float
    grade_angle: float
    k_h: float
    k_v: float

    @property
    def xyz(self) -> np.ndarray:
        """The point as an array, m."""
        return np.array([self.x, self.y, self.z])


class Alignment:
    """A designed tunnel axis: horizontal alignment + vertical profile over one station range."""

    def __init__(self, data: Mapping[str, Any], name: str = 'alignment') -> None:
        if not isinstance(data, Mapping):
            raise InputError(f'{name}: expected a mapping with horizontal and vertical')
        self.name = str(data.get('name', name))
        self.description = str(data.get('description', ''))
        self.min_radius = _num(data, 'min_radius', name, default=100.0)
        if not self.min_radius > 0.0:
            raise InputError(f'{name}.min_radius = {self.min_radius:g} m; allowed: > 0')
        for key in ('horizontal', 'vertical'):
            if key not in data:
                raise InputError(f'{name}: missing {key!r}')
        self.h = Plane(data['horizontal'], 'horizontal', self.min_radius)
        self.v = Plane(data['vertical'], 'vertical', self.min_radius)
        self.start = self.h.station0
        self.end = self.h.station0 + self.h.length
        if self.v.station0 > self.start + POS_TOL or self.v.u_end < self.end - POS_TOL:
            raise InputError(f'vertical: covers stations {self.v.station0:g} .. '
                             f'{self.v.u_end:.3f} m; the horizontal alignment needs '
                             f'{self.start:g} .. {self.end:.3f} m')

    def at(self, station: float) -> AxisPoint:
        """The DTA at ``station`` (m; clamped to the alignment)."""
        p, bearing, k_h = self.h.at(station - self.start)
        z, gamma, k_v = self.v.at_station(station)
        return AxisPoint(station, p.real, p.imag, z, bearing, gamma, k_h, k_v)

    def tangent(self, station: float) -> np.ndarray:
        """Unit 3D tangent at ``station``: (cos b cos g, sin b cos g, sin g)."""
        a = self.at(station)
        cg = math.cos(a.grade_angle)
        return np.array([math.cos(a.bearing) * cg, math.sin(a.bearing) * cg,
                         math.sin(a.grade_angle)])

    def project_plan(self, x: float, y: float, guess: float | None = None) -> tuple[float, float]:
        """Closest station of the plan point (x, y) and its signed plan offset, positive to
        the LEFT of the alignment (m). Newton on f(s) = (P - C(s)) . t(s) = 0,
        f'(s) = -1 + k (P - C) . n, from ``guess`` or the nearest of 1 m samples."""
        pt = complex(x, y)
        if guess is None:
            ss = np.linspace(self.start, self.end, max(int(self.end - self.start) + 2, 2))
            d = [abs(pt - self.h.at(s - self.start)[0]) for s in ss]
            guess = float(ss[int(np.argmin(d))])
        s = min(max(guess, self.start), self.end)
        for _ in range(20):
            c, phi, k = self.h.at(s - self.start)
            t = cmath.exp(1j * phi)
            r = pt - c
            f = (r * t.conjugate()).real
            fp = -1.0 + k * (r * (1j * t).conjugate()).real
            s_new = min(max(s - f / fp, self.start), self.end)
            if abs(s_new - s) < 1e-9:
                s = s_new
                break
            s = s_new
        c, phi, _ = self.h.at(s - self.start)
        offset = ((pt - c) * (1j * cmath.exp(1j * phi)).conjugate()).real
        return s, offset

    def samples(self, step: float = 0.5) -> list[AxisPoint]:
        """The DTA every ``step`` m of station, both ends included (for nav_msgs/Path)."""
        n = max(math.ceil((self.end - self.start) / step), 1)
        return [self.at(self.start + (self.end - self.start) * i / n) for i in range(n + 1)]


SHIPPED = ('straight', 's-curve-300', 'sag')


def load(name_or_path: str | Path) -> Alignment:
    """A shipped alignment by name (:data:`SHIPPED`) or a YAML/JSON file, validated; any
    problem is an :class:`InputError` naming the element and field."""
    text: str
    label = str(name_or_path)
    if str(name_or_path) in SHIPPED:
        text = (Path(__file__).parent / 'alignments' / f'{name_or_path}.yaml').read_text(
            encoding='utf-8')
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise InputError(f'alignment {label!r}: neither a shipped one ('
                             + ', '.join(SHIPPED) + ') nor a readable file')
        try:
            text = path.read_text(encoding='utf-8')
        except UnicodeDecodeError as exc:
            raise InputError(f'alignment {label}: not UTF-8 text (byte {exc.start}); expected '
                             'YAML or JSON (docs/STEERING.md)') from None
        except OSError as exc:
            raise InputError(f'alignment {label}: cannot read ({exc.strerror or exc})') from None
    return parse(text, label)


def parse(text: str, label: str = 'alignment') -> Alignment:
    """An alignment from YAML (or JSON, a subset of YAML) text."""
    import yaml
    try:
        data = json.loads(text) if text.lstrip().startswith('{') else yaml.safe_load(text)
    except (ValueError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f'alignment {label}: not valid YAML/JSON ({first})') from None
    return Alignment(data, label)
