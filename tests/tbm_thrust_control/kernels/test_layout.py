"""Packed-array layouts declared once (tbm_thrust_control.kernels.layout.Slots): offsets by
declaration, packing and unpacking by name, and every layout of the kernels and the compiled
loops agreeing with the module constants the kernels read."""

from __future__ import annotations

import importlib
import itertools

import numpy as np
import pytest

from tbm_thrust_control.kernels.layout import Slots

MODULES = [
    'tbm_thrust_control.kernels.pid_kernel', 'tbm_thrust_control.kernels.cascade_kernel',
    'tbm_thrust_control.kernels.estimator_kernel', 'tbm_thrust_control.kernels.asmc_kernel',
    'tbm_thrust_control.kernels.attitude_kernel', 'tbm_thrust_control.kernels.allocation_kernel',
    'tbm_thrust_control.kernels.fusion_kernel',
    'tbm_thrust_sim.running.zone_kernel', 'tbm_thrust_sim.running.shield_kernel',
    'tbm_thrust_sim.plant.health',
]


def test_offsets_follow_the_declarations() -> None:
    s = Slots('X_', """
        a      first, m
        b:3    three of them
               (a continued doc, more indented)
        c
    """, 10)
    assert tuple(s) == (10, 11, 14)
    assert s.size == s.stop == 15
    assert s.docs == {'a': 'first, m', 'b': 'three of them (a continued doc, more indented)',
                      'c': ''}


def test_pack_and_unpack_by_name() -> None:
    s = Slots('X_', 'a\nb:2\nc')
    arr = s.pack({'c': 4.0}, a=1.0, b=(2.0, 3.0))
    assert arr.tolist() == [1.0, 2.0, 3.0, 4.0]
    got = s.unpack(arr)
    assert (got['a'], got['c'], got['b'].tolist()) == (1.0, 4.0, [2.0, 3.0])
    rows = np.stack([arr, 2 * arr])
    assert s.unpack(rows)['b'].tolist() == [[2.0, 3.0], [4.0, 6.0]]


def test_a_field_declared_twice_or_unknown_is_refused() -> None:
    with pytest.raises(ValueError, match='X_A: declared twice'):
        Slots('X_', 'a\na')
    with pytest.raises(ValueError, match='X_A: width -1 < 0'):
        Slots('X_', 'a:-1')
    s = Slots('X_', 'a')
    with pytest.raises(KeyError, match="no field 'z'"):
        s.pack(z=1.0)


def test_mismatches_names_a_constant_that_disagrees() -> None:
    s = Slots('X_', 'a\nb')
    assert s.mismatches({'X_A': 0, 'X_B': 1}) == []
    assert s.mismatches({'X_A': 0, 'X_B': 2}) == ['X_B = 2, declared 1']


@pytest.mark.parametrize('name', MODULES)
def test_every_layout_agrees_with_its_module_constants(name: str) -> None:
    module = importlib.import_module(name)
    layouts = [v for v in vars(module).values() if isinstance(v, Slots)]
    assert layouts, name
    for layout in layouts:
        assert layout.mismatches(vars(module)) == []
        spans = sorted(layout.fields.values())
        assert all(a + w <= b for (a, w), (b, _) in itertools.pairwise(spans))
