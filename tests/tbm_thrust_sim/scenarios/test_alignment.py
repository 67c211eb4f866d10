"""The DTA: elements against closed forms (circle, clothoid's Fresnel integrals, numerical
quadrature), validation messages, projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.scenarios import alignment
from tbm_thrust_sim.scenarios.alignment import Element


def _quad_point(el: Element, arc: float) -> complex:
    re = quad(lambda u: math.cos(el.heading(u)), 0.0, arc, epsabs=1e-13, epsrel=1e-13)[0]
    im = quad(lambda u: math.sin(el.heading(u)), 0.0, arc, epsabs=1e-13, epsrel=1e-13)[0]
    return el.p0 + complex(re, im)


def test_arc_is_a_circle() -> None:
    r = 300.0
    el = Element('arc', 0.0, 50.0, complex(1.0, 2.0), 0.3, 1 / r, 1 / r)
    centre = complex(1.0, 2.0) + r * 1j * complex(math.cos(0.3), math.sin(0.3))
    for arc in (0.0, 7.0, 25.0, 50.0):
        p = el.point(arc)
        assert abs(abs(p - centre) - r) < 1e-9
        # the angle swept about the centre is arc / r (counter-clockwise: curving left)
        assert math.isclose(float(np.angle((p - centre) / (complex(1.0, 2.0) - centre))),
                            arc / r, abs_tol=1e-12)


def test_clothoid_from_straight_is_the_textbook_fresnel_form() -> None:
    # k from 0 to 1/R over L: A^2 = R L, x = A sqrt(pi) C(l / (A sqrt(pi))), y = ... S(...)
    r, length = 300.0, 60.0
    el = Element('clothoid', 0.0, length, 0j, 0.0, 0.0, 1 / r)
    a = math.sqrt(r * length)
    from scipy.special import fresnel
    for arc in (1.0, 30.0, 60.0):
        s, c = fresnel(arc / (a * math.sqrt(math.pi)))
        expected = a * math.sqrt(math.pi) * complex(c, s)
        assert abs(el.point(arc) - expected) < 1e-9
    assert math.isclose(el.heading(length), length / (2 * r))


@pytest.mark.parametrize(('k0', 'k1', 'phi0'), [(1 / 300, -1 / 300, 0.1), (-1 / 250, 0.0, -0.2),
                                                (0.0, 1 / 400, 1.0), (1 / 300, 1 / 301, 0.0)])
def test_general_clothoid_against_quadrature(k0: float, k1: float, phi0: float) -> None:
    el = Element('clothoid', 0.0, 20.0, complex(3.0, -1.0), phi0, k0, k1)
    for arc in (0.5, 10.0, 20.0):
        assert abs(el.point(arc) - _quad_point(el, arc)) < 1e-7


def test_shipped_alignments_load_and_are_continuous() -> None:
    for name in alignment.SHIPPED:
        dta = alignment.load(name)
        for el, nxt in zip(dta.h.elements, dta.h.elements[1:], strict=False):
            p, phi, _ = el.end()
            assert abs(p - nxt.p0) < 1e-9
            assert abs(phi - nxt.phi0) < 1e-12


def test_s_curve_geometry() -> None:
    dta = alignment.load('s-curve-300')
    # bearing after the entry clothoid (10 m) and the arc (20 m): 10/600 + 20/300
    assert math.isclose(dta.at(50.0).bearing, 10 / 600 + 20 / 300, rel_tol=1e-12)
    assert math.isclose(dta.at(40.0).k_h, 1 / 300)
    assert abs(dta.at(60.0).k_h) < 1e-15  # the reverse clothoid's inflection
    # symmetric S: the exit bearing is 0 again
    assert abs(dta.at(120.0).bearing) < 1e-12


def test_sag_profile() -> None:
    dta = alignment.load('sag')
    assert math.isclose(dta.at(10.0).z, -0.2, rel_tol=1e-3)
    assert dta.at(50.0).k_v == pytest.approx(1e-3)
    assert math.tan(dta.at(90.0).grade_angle) == pytest.approx(0.02, rel=1e-3)
    # the lowest point of the sag where the grade is 0
    lows = [(dta.at(s).z, s) for s in np.linspace(30, 70, 401)]
    assert min(lows)[1] == pytest.approx(50.0, abs=0.2)


def test_projection_on_circle() -> None:
    dta = alignment.load('s-curve-300')
    a = dta.at(40.0)
    left = np.array([-math.sin(a.bearing), math.cos(a.bearing)])
    for off in (-0.05, 0.0, 0.12):
        p = np.array([a.x, a.y]) + off * left
        s, o = dta.project_plan(float(p[0]), float(p[1]))
        assert s == pytest.approx(40.0, abs=1e-7)
        assert o == pytest.approx(off, abs=1e-9)


_BASE = """
name: t
min_radius: 250
horizontal:
  start: {station: 0, x: 0, y: 0, bearing: 0}
  elements:
    - {type: line, length: 10}
    - {type: clothoid, length: 10, radius_start: .inf, radius_end: 300}
    - {type: arc, length: 10, radius: 300}
vertical:
  start: {station: 0, elevation: 0, grade: 0}
  elements:
    - {type: line, length: 30}
"""


@pytest.mark.parametrize(('old', 'new', 'message'), [
    ('{type: arc, length: 10, radius: 300}', '{type: arc, length: 10, radius: 200}',
     'horizontal.elements[2]: radius 200 m at its start is tighter than min_radius'),
    ('{type: arc, length: 10, radius: 300}', '{type: arc, length: 10, radius: 280}',
     'horizontal.elements[2]: curvature'),
    ('{type: arc, length: 10, radius: 300}', '{type: arc, length: 10, radius: 300, x: 20.5}',
     'horizontal.elements[2].x = 20.5000 m; the element before ends at'),
    ('{type: arc, length: 10, radius: 300}', '{type: arc, length: 10, radius: 300, '
     'bearing: 0.02}', 'horizontal.elements[2].bearing = 0.02; the element before ends at'),
    ('{type: line, length: 10}', '{type: line, length: 10, station: 1}',
     'horizontal.elements[0].station = 1 m; the previous elements end at 0.0000 m'),
    ('{type: line, length: 10}', '{type: spline, length: 10}',
     "horizontal.elements[0].type = 'spline'; allowed: line, arc, clothoid"),
    ('{type: line, length: 10}', '{type: line, length: -1}',
     'horizontal.elements[0].length = -1 m; allowed: > 0'),
    ('    - {type: line, length: 30}', '    - {type: line, length: 20}',
     'vertical: covers stations 0 .. 20.000 m'),
])
def test_validation_messages(old: str, new: str, message: str) -> None:
    assert old in _BASE
    with pytest.raises(InputError) as exc:
        alignment.parse(_BASE.replace(old, new))
    assert message in str(exc.value)
    assert '\n' not in str(exc.value)


def test_given_joint_within_tolerance_is_accepted() -> None:
    dta = alignment.parse(_BASE)
    p, phi, _ = dta.h.elements[1].end()
    text = _BASE.replace('{type: arc, length: 10, radius: 300}',
                         f'{{type: arc, length: 10, radius: 300, x: {p.real + 5e-4}, '
                         f'y: {p.imag}, bearing: {phi}, station: 20.0}}')
    assert alignment.parse(text).end == pytest.approx(30.0)


def test_unknown_file_and_bad_yaml() -> None:
    with pytest.raises(InputError, match='neither a shipped one'):
        alignment.load('/nonexistent/dta.yaml')
    with pytest.raises(InputError, match='not valid YAML/JSON'):
        alignment.parse('horizontal: [unclosed')
