"""Shield attitude: pitch and yaw as two decoupled rotational mass-damper-spring systems.

Seed 001 (Yue et al. 2011) §2-4; its equations (1)-(10) are missing from our copy, so this is
a reconstruction consistent with its stated parameters (docs/MODEL.md, "Attitude"):

    J theta'' + c_v(t) theta' + k_v(t) theta = M_pitch + M_g + w(t)        (pitch)
    J psi''   + c_h(t) psi'   + k_h(t) psi   = M_yaw + v(t)                (yaw)

with J = m0 l0^2 (l0 = radius of gyration of the shield, sqrt(L^2/12 + R^2/4)),
k(t) = (kv0 + dkv(t)) l0^2, c(t) = 2 (zeta0 + dzeta(t)) sqrt(k0 J): the paper's m0, zeta_v0,
kv0 read as a mass-damper-spring at the radius of gyration. Time-varying parts (seed 001 §4):
dzeta = 0.15 cos(0.6 pi t), dkv = 3 sin(0.6 pi t) kN/m, w = 20 sin(10 t) kN m; the same for yaw.
M_g = m0 g e_g cos(theta): the weight acting at the eccentricity e_g of the centre of gravity
ahead of the ground support (pitch only — why the paper's yaw errors are smaller).

Angles follow REP-103 (body x forward, y left, z up): positive pitch is nose down, positive
yaw is nose left. Zone forces F_i (0 top, 1 right, 2 bottom, 3 left) act at radius r_z:
M_pitch = (F_top - F_bottom) r_z, M_yaw = (F_right - F_left) r_z.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from tbm_thrust_control.spec import param, validate

G = 9.80665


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

    def __post_init__(self) -> None:
        validate(self, 'attitude.')

    @property
    def l0(self) -> float:
        """Radius of gyration about a transverse axis through the centre, m."""
        return math.sqrt(self.length**2 / 12 + self.radius**2 / 4)

    @property
    def J(self) -> float:
        """Moment of inertia m0 l0^2, kg m^2."""
        return self.m0 * self.l0**2

    @property
    def k_theta(self) -> float:
        """Nominal rotational stiffness k0 l0^2, N m/rad."""
        return self.k0 * self.l0**2

    @property
    def c_theta(self) -> float:
        """Nominal rotational damping 2 zeta0 sqrt(k_theta J), N m s/rad."""
        return 2 * self.zeta0 * math.sqrt(self.k_theta * self.J)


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


class AttitudeModel:
    """Both planes; ``uncertain`` switches the time-varying parameters and disturbances."""

    def __init__(self, params: AttitudeParams, uncertain: bool = True) -> None:
        self.p = params
        self.uncertain = uncertain
        p = params
        self._packed = np.array([p.J, p.l0**2, p.k0, p.zeta0, math.sqrt(p.k_theta * p.J),
                                 p.dzeta_amp, p.dk_amp, p.uncertainty_omega, p.w_amp,
                                 p.w_omega, p.m0 * G * p.e_g, 1.0 if uncertain else 0.0])

    def coefficients(self, t: float) -> tuple[float, float, float]:
        """(c(t), k(t), w(t)): damping N m s/rad, stiffness N m/rad, disturbance N m."""
        p = self.p
        if not self.uncertain:
            return p.c_theta, p.k_theta, 0.0
        dzeta = p.dzeta_amp * math.cos(p.uncertainty_omega * t)
        dk = p.dk_amp * math.sin(p.uncertainty_omega * t)
        c = 2 * (p.zeta0 + dzeta) * math.sqrt(p.k_theta * p.J)
        return c, (p.k0 + dk) * p.l0**2, p.w_amp * math.sin(p.w_omega * t)

    def gravity(self, pitch: float) -> float:
        """Nose-down weight moment m0 g e_g cos(pitch), N m (positive pitch is nose down)."""
        return self.p.m0 * G * self.p.e_g * math.cos(pitch)

    def step(self, x: AttitudeState, m_pitch: float, m_yaw: float, t: float,
             h: float) -> AttitudeState:
        """Classical RK4 over [t, t + h] with the moments held (compiled: ``_rk4``). Poles
        ~0.7 1/s and w at 10 rad/s give h w <= 0.01 at 1 ms: local error ~1e-12 relative."""
        y = np.array([x.pitch, x.pitch_rate, x.yaw, x.yaw_rate])
        _rk4(y, m_pitch, m_yaw, t, h, self._packed)
        return AttitudeState(pitch=float(y[0]), pitch_rate=float(y[1]), yaw=float(y[2]),
                             yaw_rate=float(y[3]))


@njit(cache=True)
def _rhs(t: float, y: np.ndarray, m_pitch: float, m_yaw: float, q: np.ndarray) -> np.ndarray:
    """(pitch', pitch'', yaw', yaw''); q = (J, l0^2, k0, zeta0, sqrt(k_theta J), dzeta,
    dk, omega_u, w_amp, w_omega, m0 g e_g, uncertain)."""
    J, l02, k0, zeta0, root, dzeta, dk, om, w_amp, w_om, grav, unc = (
        q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], q[9], q[10], q[11])
    if unc > 0.0:
        c = 2.0 * (zeta0 + dzeta * math.cos(om * t)) * root
        k = (k0 + dk * math.sin(om * t)) * l02
        w = w_amp * math.sin(w_om * t)
    else:
        c, k, w = 2.0 * zeta0 * root, k0 * l02, 0.0
    out = np.empty(4)
    out[0] = y[1]
    out[1] = (m_pitch + grav * math.cos(y[0]) + w - c * y[1] - k * y[0]) / J
    out[2] = y[3]
    out[3] = (m_yaw + w - c * y[3] - k * y[2]) / J
    return out


@njit(cache=True)
def _rk4(y: np.ndarray, m_pitch: float, m_yaw: float, t: float, h: float,
         q: np.ndarray) -> None:
    k1 = _rhs(t, y, m_pitch, m_yaw, q)
    k2 = _rhs(t + h / 2, y + h / 2 * k1, m_pitch, m_yaw, q)
    k3 = _rhs(t + h / 2, y + h / 2 * k2, m_pitch, m_yaw, q)
    k4 = _rhs(t + h, y + h * k3, m_pitch, m_yaw, q)
    y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
