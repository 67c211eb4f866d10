"""The simulator's rooms and the directions their imports may point (no ROS needed).

A static scan of every import of every module of ``tbm_thrust_sim`` (module level and inside
functions): a module of one room imports only its own room and the rooms listed for it,
``api`` only what is below it, and nothing imports ``api`` or ``cli`` but ``cli`` (and the
console script's ``entry``, which imports ``cli`` once its signal handlers are in). The same
scan finds no import circle among the modules, and keeps the rooms small.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from typing import Any

import pytest

ALLOWED: dict[str, set[str]] = {
    'bags': set(),
    'plant': set(),
    'analysis': {'bags'},
    'scenarios': {'plant'},
    'running': {'plant', 'scenarios', 'bags'},
    'reports': {'running', 'analysis', 'scenarios', 'plant', 'bags'},
    'sweeps': {'running', 'analysis', 'scenarios', 'plant', 'bags'},
    'nodes': {'running', 'scenarios', 'plant', 'bags'},
    'api': {'running', 'analysis', 'bags'},
    'cli': {'api', 'running', 'analysis', 'reports', 'sweeps', 'scenarios', 'plant', 'bags'},
    'entry': {'cli', 'bags'},
}
"""Room -> the other rooms its modules may import (the controller package and third-party
libraries are allowed everywhere: they never import the simulator)."""


@pytest.fixture(scope='module')
def graph(import_graph: Callable[[str], Any]) -> Any:
    return import_graph('tbm_thrust_sim')


def _room(module: str) -> str:
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def test_every_module_lives_in_a_room(graph: Any) -> None:
    assert [m for m in graph.edges if _room(m) not in ALLOWED and m != 'tbm_thrust_sim'] == []


def test_imports_point_down_the_rooms(graph: Any) -> None:
    offenders = [f'{mod} -> {dep}' for mod, deps in graph.edges.items() for dep in deps
                 if _room(dep) not in ('', _room(mod), *ALLOWED.get(_room(mod), ()))]
    assert offenders == []


def test_no_import_circle(graph: Any) -> None:
    assert graph.circles() == []


def test_a_circle_is_found_where_there_is_one(graph: Any) -> None:
    """The search itself: a graph with a -> b -> a has one circle."""
    graph = type(graph).__new__(type(graph))
    graph.edges = {'a': {'b'}, 'b': {'a', 'c'}, 'c': set()}
    assert graph.circles() == [['a', 'b', 'a']]


def test_the_allowed_directions_themselves_have_no_circle() -> None:
    order: list[str] = []
    left = dict(ALLOWED)
    while left:
        ready = [r for r, deps in left.items() if deps <= set(order)]
        assert ready, f'rooms that need each other: {sorted(left)}'
        order += sorted(ready)
        for r in ready:
            del left[r]
    assert order.index('plant') < order.index('running') < order.index('api') < order.index('cli')
    assert order.index('cli') < order.index('entry')


def test_rooms_stay_small(graph: Any) -> None:
    """At most 15 modules a folder and 500 lines a module (the house stays walkable)."""
    largest, long = graph.sizes()
    assert largest <= 15
    assert long == []


def test_each_room_says_what_it_holds_and_may_import(graph: Any) -> None:
    for room in ALLOWED:
        init = graph.root / room / '__init__.py'
        if init.parent.is_dir():
            doc = ast.get_docstring(ast.parse(init.read_text())) or ''
            assert 'Imports' in doc, room
