"""The shield's rigid-body and ground parameters (seed 001 §4): the plant's
(tbm_thrust_sim.plant.attitude integrates them) and the attitude controllers' nominal model.

Lives in the controller package so that the controllers and their nodes depend on it
without depending on the simulator; the equations are in tbm_thrust_sim.plant.attitude
(docs/MODEL.md, "The machine").
"""

from __future__ import annotations

import dataclasses
import math

from tbm_thrust_control.spec import param, validate


@dataclasses.dataclass(frozen=True)
class AttitudeParams:
    """Shield rigid body and ground model (seed 001 §4 values where it gives them)."""

    m0: float = param(235e3, 'kg', 1e3, 1e7, 'shield mass (seed 001: 235 t)')
    length: float = param(8.5, 'm', 1.0, 30.0, 'shield length L')
    radius: float = param(3.15, 'm', 0.5, 10.0, 'shield radius R (6.3 m EPB)')
    zeta0: float = param(0.5, '1', 0.0, 10.0, 'nominal damping ratio (seed 001: 0.5)')
    k0: float = param(120e3, 'N/m', 1.0, 1e9, 'nominal ground stiffness (seed 001: 120 kN/m)')
    dzeta_amp: float = param(0.15, '1', 0.0, 5.0, 'damping ratio variation amplitude')
    dk_amp: float = param(3e3, 'N/m', 0.0, 1e9, 'stiffness variation amplitude (3 kN/m)')
    uncertainty_omega: float = param(0.6 * math.pi, 'rad/s', 0.0, 1e3,
                                     'angular frequency of the parameter variations')
    w_amp: float = param(20e3, 'N m', 0.0, 1e9, 'disturbance moment amplitude (20 kN m)')
    w_omega: float = param(10.0, 'rad/s', 0.0, 1e4, 'disturbance angular frequency')
    e_g: float = param(0.02, 'm', -1.0, 1.0,
                       'centre of gravity ahead of the ground support (nose-down weight)')
    r_z: float = param(0.9 * 3.15, 'm', 0.1, 10.0, 'radius of the zone force resultants')
    pivot: float = param(4.25, 'm', 0.0, 15.0,
                         'pivot behind the centre of gravity (4.25 m = L/2: the shield tail, '
                         "held by the lining's last ring; seed 001's origin; 0 = centre)")
    bore_memory: float = param(0.0, 'm', 0.0, 1000.0,
                               "advance over which the bore's direction follows the shield's "
                               "(the soil's rotational reaction acts on the rotation relative "
                               "to the bore); 0: about the fixed axis theta = psi = 0 (seed "
                               "001's setting)")

    def __post_init__(self) -> None:
        validate(self, 'attitude.')

    @property
    def l0(self) -> float:
        """Radius of gyration about a transverse axis through the centre, m."""
        return math.sqrt(self.length**2 / 12 + self.radius**2 / 4)

    @property
    def l2(self) -> float:
        """Squared radius of gyration about the pivot, l0^2 + pivot^2, m^2."""
        return self.l0**2 + self.pivot**2

    @property
    def J(self) -> float:
        """Moment of inertia about the pivot m0 (l0^2 + pivot^2), kg m^2."""
        return self.m0 * self.l2

    @property
    def k_theta(self) -> float:
        """Nominal rotational stiffness k0 l^2, N m/rad."""
        return self.k0 * self.l2

    @property
    def dk_theta(self) -> float:
        """Amplitude of the stiffness variation dk l^2, N m/rad."""
        return self.dk_amp * self.l2

    @property
    def c_theta(self) -> float:
        """Nominal rotational damping 2 zeta0 sqrt(k_theta J), N m s/rad."""
        return 2 * self.zeta0 * math.sqrt(self.k_theta * self.J)
