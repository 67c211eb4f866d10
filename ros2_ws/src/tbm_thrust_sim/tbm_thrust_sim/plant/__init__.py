"""The plant: the physics of the thrust system and what its sensors read.

Valves (PFCV, PPRV), zone hydraulics (chamber and cylinder, :mod:`.zone`), the shield body and
its soil reaction (:mod:`.attitude`), the coupled machine (:mod:`.machine`) and its compiled
step kernel (:mod:`.machine_kernel`), the four-zone shield (:mod:`.shield`), the sensors
(:mod:`.sensors`), the health monitor (:mod:`.health`) and the plant's events (:mod:`.events`),
and the independent Radau reference (:mod:`.reference`).

Imports: numpy/scipy/numba and the controller package's shared data (``tbm_thrust_control``:
parameters, message builders, specs) only; nothing else of ``tbm_thrust_sim``.
"""
