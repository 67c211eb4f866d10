"""The controllers' estimators of what is not measured: quantities a law needs that no sensor
of the machine reads directly, built from the sensors that exist (the jacks' strokes and
pressures, the guidance system's delayed fixes, an inclinometer) and from the controllers' own
commands. Each estimator is a thin class over a compiled step kernel
(:mod:`tbm_thrust_control.kernels`), so the ROS nodes, the tests and the embedded runners'
compiled loops step the same arithmetic and get the same bits.
"""
