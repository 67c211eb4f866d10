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
  slots (numba folds them), unpacked from one :class:`.layout.Slots` declaration per array
  (a field a line; packing and unpacking by name come from it too), so the Python wrapper
  and the kernel read the same layout;
- a state that "is not set yet" (None in the former Python) is a flag slot (0.0 / 1.0);
- the arithmetic is written term by term as the equations in the docstrings, with no
  fastmath, so a kernel called from Python and from a compiled loop give the same bits;
- the attitude side's kernels that other kernels call are ``inline='always'``: a call
  numba does not inline costs the reference counts of its array arguments (atomic), several
  times a small kernel's arithmetic (the attitude SMC step in a compiled loop: 185 ns
  called, 35 ns inlined). The zone kernels are not: inlining them all into the runners'
  loops bought 4-10 % of the shield loop and doubled numba's first compilation (41 s vs
  22 s, measured), so they stay separate calls;
- numba's cache keys a compiled function on the contents of its own source file only: a
  cached function calling a kernel of another file would not notice an edit of that file
  and run the old arithmetic (reproduced: a cached runner loop kept the old PID law).
  Every module whose kernels call another file's calls :func:`refresh_cache` at its end
  with those files: when their contents changed since its cache was written, the module's
  cache is flushed and numba recompiles it once.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, MutableMapping
from pathlib import Path
from types import ModuleType
from typing import Any


def refresh_cache(namespace: MutableMapping[str, Any],
                  dependencies: Iterable[ModuleType]) -> None:
    """Flush numba's cache of the module ``namespace`` (its ``globals()``, called at the end
    of the module) when the sources of ``dependencies`` (every module whose kernels its
    cached functions call, directly or not) differ from those its cache was built with: a
    digest of them is kept beside the cache (``<module>.deps``). Nothing happens where the
    cache cannot be read or written."""
    name = str(namespace.get('__name__'))
    own = [v for v in list(namespace.values()) if getattr(v, '__module__', None) == name
           and hasattr(getattr(v, '_cache', None), '_cache_path')]
    if not own:
        return
    digest = hashlib.sha256()
    for module in sorted(dependencies, key=lambda m: m.__name__):
        digest.update(module.__name__.encode())
        digest.update(Path(str(module.__file__)).read_bytes())
    try:
        mark = Path(own[0]._cache._cache_path) / f'{name}.deps'
        if mark.is_file() and mark.read_text() == digest.hexdigest():
            return
        for dispatcher in own:
            dispatcher._cache.flush()
        mark.parent.mkdir(parents=True, exist_ok=True)
        mark.write_text(digest.hexdigest())
    except (OSError, AttributeError):
        pass
