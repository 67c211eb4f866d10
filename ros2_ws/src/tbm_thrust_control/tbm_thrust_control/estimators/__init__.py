"""Estimators: what a controller infers of what is not measured.

The controller's nominal model of a zone and its valve models (:mod:`.nominal`), the zone
estimator (:mod:`.zone_estimation`: pressure filter, speed from the stroke, load-line
observer, the valves' modelled states), the fused attitude estimator (:mod:`.attitude_fusion`:
strokes, delayed guidance fixes and an inclinometer) and the attitude observer in front of
the attitude laws (:mod:`.attitude_observer`).

Imports: the package's core modules (base, spec, params) and its kernels; never the laws, the
nodes or ``tbm_thrust_sim``.
"""
