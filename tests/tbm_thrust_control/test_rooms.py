"""The controller package's rooms: kernels, estimators, laws and nodes, and the directions
their imports may point (no ROS needed; the package never imports the simulator:
test_package_graph.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

PKG = 'tbm_thrust_control'


@pytest.fixture(scope='module')
def graph(import_graph: Callable[[str], Any]) -> Any:
    return import_graph(PKG)


def _in(module: str, room: str) -> bool:
    return module.startswith(f'{PKG}.{room}.') or module == f'{PKG}.{room}'


def test_kernels_import_only_kernels(graph: Any) -> None:
    """The compiled step kernels are the bottom: numba, numpy and each other."""
    offenders = [f'{mod} -> {dep}' for mod, deps in graph.edges.items() if _in(mod, 'kernels')
                 for dep in deps if not _in(dep, 'kernels')]
    assert offenders == []


def test_estimators_never_import_the_laws_or_nodes(graph: Any) -> None:
    offenders = [f'{mod} -> {dep}' for mod, deps in graph.edges.items()
                 if _in(mod, 'estimators') for dep in deps
                 if _in(dep, 'laws') or _in(dep, 'nodes')]
    assert offenders == []


def test_only_nodes_import_nodes(graph: Any) -> None:
    offenders = [f'{mod} -> {dep}' for mod, deps in graph.edges.items()
                 if not _in(mod, 'nodes') for dep in deps if _in(dep, 'nodes')]
    assert offenders == []


def test_no_import_circle(graph: Any) -> None:
    assert graph.circles() == []


def test_rooms_stay_small(graph: Any) -> None:
    largest, long = graph.sizes()
    assert largest <= 15
    assert long == []


@pytest.mark.parametrize('package', [PKG, 'tbm_thrust_sim'])
def test_every_name_a_node_takes_from_common_is_there(package: str) -> None:
    """The node modules (rclpy, not importable here) use the ROS-free glue as ``c.<name>``:
    each such name exists in the ``common`` module they import (a name moved to another
    module and not re-exported would fail only on a ROS machine)."""
    import importlib
    import re
    from pathlib import Path

    common = importlib.import_module(f'{package}.nodes.common')
    folder = Path(str(importlib.import_module(f'{package}.nodes').__file__)).parent
    missing = []
    for path in sorted(folder.glob('*.py')):
        text = path.read_text()
        if re.search(r'nodes import common as c\b', text):
            missing += [f'{path.name}: c.{n}' for n in sorted(set(re.findall(
                r'\bc\.([A-Za-z_]\w*)', text))) if not hasattr(common, n)]
    assert missing == []
