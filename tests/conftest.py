"""Shared fixtures: one recorded run per scenario, made once per test session.

The end-to-end tests analyse bags written by the real CLI path (``api.run_scenario``), so the
bag format, the runner and the metrics are checked together, as a user would use them.
"""

from __future__ import annotations

import ast
import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tbm_thrust_sim import api


@pytest.fixture(scope='session')
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str, str], Path]:
    """``recorded_run(scenario, controller)`` -> run directory, simulated once per session."""
    cache: dict[tuple[str, str], Path] = {}

    def get(scenario: str, controller: str = 'pid') -> Path:
        key = (scenario, controller)
        if key not in cache:
            out = tmp_path_factory.mktemp(f'{scenario}-{controller}')
            api.run_scenario(scenario, controller, out, progress=False)
            cache[key] = out
        return cache[key]

    return get


def _ieee_bits(x: Any) -> Any:
    """x with every float as its IEEE bits (so -0.0 != 0.0 and NaN == NaN), recursively."""
    if isinstance(x, float):
        return ('f', np.float64(x).view(np.int64).item())
    if isinstance(x, dict):
        return {k: _ieee_bits(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_ieee_bits(v) for v in x]
    return x


@pytest.fixture
def as_bits() -> Callable[[Any], Any]:
    """A function giving a message dict / result with every float as its IEEE bits: compare
    two runs bit for bit with ``==``."""
    return _ieee_bits


class ImportGraph:
    """The imports among the modules of one package, from a static scan of every import
    (module level and inside functions); ``from pkg import mod`` counts as importing ``mod``
    where it is a module."""

    def __init__(self, package: str) -> None:
        self.root = Path(importlib.import_module(package).__file__ or '').parent
        self.package = package
        self.edges = {self._name(p): self._imports(p) for p in sorted(self.root.rglob('*.py'))}

    def _name(self, path: Path) -> str:
        rel = path.relative_to(self.root.parent).with_suffix('')
        return '.'.join(rel.parts).removesuffix('.__init__')

    def _is_module(self, dotted: str) -> bool:
        base = self.root.parent / Path(*dotted.split('.'))
        return base.with_suffix('.py').is_file() or (base / '__init__.py').is_file()

    def _imports(self, path: Path) -> set[str]:
        out: set[str] = set()
        own = (self.package, self.package + '.')
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out |= {a.name for a in node.names if a.name.startswith(own)}
            elif (isinstance(node, ast.ImportFrom) and node.module
                  and (node.module == own[0] or node.module.startswith(own[1]))):
                for a in node.names:
                    sub = f'{node.module}.{a.name}'
                    out.add(sub if self._is_module(sub) else node.module)
        return out

    def circles(self) -> list[list[str]]:
        """Every import circle found by a depth-first search (empty: none)."""
        state: dict[str, int] = {}
        found: list[list[str]] = []

        def visit(mod: str, trail: list[str]) -> None:
            state[mod] = 1
            for dep in sorted(self.edges.get(mod, ())):
                if dep not in self.edges or dep == mod:
                    continue
                if state.get(dep) == 1:
                    found.append([*trail[trail.index(dep):], dep])
                elif dep not in state:
                    visit(dep, [*trail, dep])
            state[mod] = 2

        for mod in self.edges:
            if mod not in state:
                visit(mod, [mod])
        return found

    def sizes(self) -> tuple[int, list[str]]:
        """(modules in the largest folder, the modules over 500 lines)."""
        folders: dict[Path, int] = {}
        long = []
        for path in self.root.rglob('*.py'):
            if path.name != '__init__.py':
                folders[path.parent] = folders.get(path.parent, 0) + 1
            n = len(path.read_text().splitlines())
            if n > 500:
                long.append(f'{path.relative_to(self.root)}: {n} lines')
        return max(folders.values()), long


@pytest.fixture(scope='session')
def import_graph() -> Callable[[str], ImportGraph]:
    """``import_graph('tbm_thrust_sim')`` -> the package's :class:`ImportGraph`."""
    return ImportGraph
