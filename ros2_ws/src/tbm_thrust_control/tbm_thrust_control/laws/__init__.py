"""Control laws: what a controller computes from its estimates.

Zone laws: seed 000's ASMC (:mod:`.asmc`), the PID baseline (:mod:`.pid`), the machine mode's
cascade part (:mod:`.machine_mode`); attitude laws: seed 001's SMC and a PID
(:mod:`.attitude_smc`); the steering outer loop along the tunnel axis (:mod:`.steering`).
Their arithmetic lives in the compiled step kernels (:mod:`tbm_thrust_control.kernels`).

Imports: the package's core modules (base, spec, params, messages), its estimators and
kernels; never the nodes, never ``tbm_thrust_sim``.
"""
