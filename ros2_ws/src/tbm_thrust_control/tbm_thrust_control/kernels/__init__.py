"""Compiled step kernels of the controllers (numba), shared by every way they run.

The controller classes of :mod:`tbm_thrust_control` (the zone estimator, PID, ASMC, the
attitude laws, the allocation) keep their state in float64 arrays and call these kernels for
every step: there is one implementation of each law. The embedded runner's compiled loop
(tbm_thrust_sim) calls the same kernels on the same arrays between two published samples, so
a controller's Python object is up to date after every compiled block (status, hand-over,
parameter changes), and the ROS nodes run them through the same classes.

Conventions:

- ``@njit(cache=True)``; arguments are float64 arrays and floats, no Python objects;
- ``cfg`` (float64[:]): the constant parameters, packed once when the controller is built;
  ``st`` (float64[:]): the state, changed in place; module-level ``int`` constants name the
  slots (numba folds them), so the Python wrapper and the kernel read the same layout;
- a state that "is not set yet" (None in the former Python) is a flag slot (0.0 / 1.0);
- the arithmetic is written term by term as the equations in the docstrings, with no
  fastmath, so a kernel called from Python and from a compiled loop give the same bits;
- the attitude side's kernels that other kernels call are ``inline='always'``: a call
  numba does not inline costs the reference counts of its array arguments (atomic), several
  times a small kernel's arithmetic (the attitude SMC step in a compiled loop: 185 ns
  called, 35 ns inlined). The zone kernels are not: inlining them all into the runners'
  loops bought 4-10 % of the shield loop and doubled numba's first compilation (41 s vs
  22 s, measured), so they stay separate calls;
- numba's cache knows only the source file of the function it compiled (its mtime and
  size): a cached function calling a kernel of another file would not notice an edit of
  that file and run the old arithmetic. Every module whose kernels call another file's
  calls :func:`refresh_cache` with those files at import: when one of them is newer than
  the module, the module's file is touched, so numba recompiles it once.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from types import ModuleType


def refresh_cache(module_file: str, dependencies: Iterable[ModuleType | str]) -> None:
    """Touch ``module_file`` if a dependency's source (a module or a path) is newer: numba's
    cache of the module's functions then goes stale on its own stamp and is rebuilt, instead
    of inlining the dependency's old code. A read-only install is left alone (its files
    change together)."""
    try:
        own = os.stat(module_file).st_mtime_ns
        newest = max(os.stat(d if isinstance(d, str) else str(d.__file__)).st_mtime_ns
                     for d in dependencies)
        if newest > own:
            os.utime(module_file, ns=(newest, newest))
    except (OSError, ValueError, TypeError):
        pass
