"""The shield body and its rotational soil reaction (seed 001), as the coupled machine uses them.

Seed 001 (Yue et al. 2011) §2-4; its equations (1)-(10) are missing from our copy, so this is
a reconstruction consistent with its stated parameters (docs/MODEL.md, "The machine"). Per
plane, about the pivot O (a distance ``pivot`` behind the centre of gravity on the axis; by
default the shield tail, seed 001's origin):

    J theta'' + C(t) theta' + K(t) theta = M_pitch + M_g + w(t)        (pitch)
    J psi''   + C(t) psi'   + K(t) psi   = M_yaw + v(t)                (yaw)

J = m0 l^2 with l^2 = l0^2 + pivot^2 (l0: radius of gyration about the centre,
sqrt(L^2/12 + R^2/4)); K(t) = (kv0 + dkv(t)) l^2 and C(t) = 2 (zeta0 + dzeta(t)) sqrt(K0 J):
the paper's m0, zeta_v0, kv0 read as a mass-damper-spring at the radius of gyration about the
pivot, so that omega_n = sqrt(kv0/m0) and zeta are kept whatever the pivot. Time-varying parts
(seed 001 §4): dzeta = 0.15 cos(0.6 pi t), dkv = 3 sin(0.6 pi t) kN/m, w = 20 sin(10 t) kN m;
the same for yaw. M_g = m0 g e_g cos(theta): the unbalanced part of the weight (centre of
gravity e_g ahead of the soil's support), pitch only.

M_pitch and M_yaw are the moments of the jack forces and of the sector grounds
(tbm_thrust_sim.plant.machine); REP-103 angles: positive pitch nose down, positive yaw nose left.
"""

from __future__ import annotations

import dataclasses

from tbm_thrust_control.attitude_params import AttitudeParams as AttitudeParams  # re-export

G = 9.80665


@dataclasses.dataclass(frozen=True)
class AttitudeState:
    """Pitch, yaw (rad, REP-103) and their rates (rad/s)."""

    pitch: float
    yaw: float
    pitch_rate: float = 0.0
    yaw_rate: float = 0.0


def zone_moments(forces: tuple[float, float, float, float], r_z: float) -> tuple[float, float]:
    """(M_pitch, M_yaw) in N m from zone forces (0 top, 1 right, 2 bottom, 3 left), N."""
    return (forces[0] - forces[2]) * r_z, (forces[1] - forces[3]) * r_z
