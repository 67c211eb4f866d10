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
- kernels that other kernels call are ``inline='always'``: a call numba does not inline
  costs the reference counts of its array arguments (atomic), several times a small
  kernel's arithmetic (the attitude SMC step in a compiled loop: 185 ns called, 35 ns
  inlined).
"""
