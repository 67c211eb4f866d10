"""numba's cache and kernels in other files: a cached function that calls another file's
kernel is rebuilt when that file changes (kernels.refresh_cache), not run with the old
arithmetic (numba keys its cache on the function's own file only)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

DEP = '''
from numba import njit


@njit(cache=True)
def f(x):
    return {k} * x
'''

USER = '''
from numba import njit

import dep
from tbm_thrust_control.kernels import refresh_cache


@njit(cache=True)
def g(x):
    return dep.f(x) + 1.0


{refresh}
print(g(1.0))
'''


def _run(tmp: Path, k: float, refresh: bool) -> float:
    (tmp / 'dep.py').write_text(textwrap.dedent(DEP.format(k=k)))
    (tmp / 'user.py').write_text(textwrap.dedent(USER.format(
        refresh='refresh_cache(globals(), [dep])' if refresh else '')))
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp / 'cache'),
           'PYTHONPATH': os.pathsep.join([str(tmp), *sys.path])}
    out = subprocess.run([sys.executable, str(tmp / 'user.py')], capture_output=True,
                         text=True, env=env, timeout=300, check=True)
    return float(out.stdout.split()[-1])


def test_an_edit_of_a_called_kernel_rebuilds_the_callers_cache(tmp_path: Path) -> None:
    assert _run(tmp_path, 2.0, refresh=True) == 3.0
    assert _run(tmp_path, 5.0, refresh=True) == 6.0  # dep.py edited: g rebuilt


def test_without_it_numba_runs_the_old_kernel(tmp_path: Path) -> None:
    """What refresh_cache is for: numba alone keeps the cached caller with the old callee."""
    assert _run(tmp_path, 2.0, refresh=False) == 3.0
    assert _run(tmp_path, 5.0, refresh=False) == 3.0
