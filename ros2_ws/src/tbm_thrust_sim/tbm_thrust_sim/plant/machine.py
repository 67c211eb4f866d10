"""The whole machine: N thrust zones pushing one rigid shield against the lining
(docs/MODEL.md, "The machine").

Frame REP-103 (x forward, y left, z up), small angles; pitch theta positive nose down (about
+y), yaw psi positive nose left (about +z). Generalised coordinates (x, theta, psi) about the
pivot O (docs/MODEL.md, "The machine": the shield tail by default, seed 001's origin).

    jack kinematics   e_i = s0_i + x + z_i theta - y_i psi,  v_i = x' + z_i theta' - y_i psi'
    zone hydraulics   (V_i/E) P_i' = q1_i+ - q2_i - A_i v_i - Ctp P_i,  V_i = V_dead + A_i s_i
    valves            PFCV q1 and PPRV setting P1: second order, exact ZOH maps (valves.py)
    jack force        F_i = contact_i (A_i P_i - F_f,i)  (contact: the shoe bears on the ring)
    sector ground     F_g,i = a_i x' + b_i + dF_i(t)  (seed 000 eq. 58 per sector)
    axial balance     0 = sum F_i - sum F_g,i  with  x' >= 0      (quasi-static, see below)
    pitch             J theta'' = sum z_i (F_i - F_g,i) - C(t) theta' - K(t) (theta - theta_b)
                                  + M_g + w(t)
    yaw               J psi''   = -sum y_i (F_i - F_g,i) - C(t) psi' - K(t) (psi - psi_b) + w(t)
    bore direction    d theta_b / dx = (theta - theta_b) / L_b   (the same for psi_b)

The soil's rotational reaction acts on the shield's rotation relative to its bore (theta_b,
psi_b). With ``attitude.bore_memory`` L_b = 0 (seed 001's setting, the attitude scenarios) it
acts about the fixed axis theta = psi = 0 (theta_b = psi_b = 0 in effect); with L_b > 0 (the
drives: the shield lies in the bore its cutterhead cut over the last shield length, whose
mean lag is ~L/2) the bore follows the shield's attitude over L_b of advance — the soil
resists turning the shield, not being turned, so a drive round a curve is not pulled back
towards the bearing of its start. The bore moves ~1e-7 of its lag per control step; it is
updated once per step after
the implicit stages (machine_kernel.bore_follow), not inside them.

Stroke s_i = e_i within [0, s_max]. At e_i >= s_max the piston sits on its end stop: the shoe
lifts off the ring, the jack pushes nothing (contact_i = 0) and its piston stands still
(v_i = 0 in the chamber balance); this is an *event* the runner reports (stroke end), and so is
e_i < 0 (fully retracted, outside the model's validity).

Axial mode: M / sum a_i is 0.29 ms for the 235 t shield (a fraction of the control period),
so the axial balance is taken in its quasi-static limit (an index-1 DAE): the advance speed is
x' = max(0, (sum F_i - sum (b_i + dF_i)) / sum a_i). This removes the mode that made the
former SDIRK ring (R(h lambda) = -0.10 at h lambda = -3.4) and is within O(M / sum a) of the
full model (measured against scipy Radau with the mass: tests/tbm_thrust_sim/plant/test_machine.py,
docs/MODEL.md). The remaining states (valves exact; P_i, x, theta, theta', psi, psi') are
integrated with Alexander's L-stable, stiffly accurate SDIRK2, each stage solved exactly for
its active set (machine_kernel.stage). The single-zone bench of seed 000 is the case N = 1 at
the axis with the rotation locked.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant import machine_kernel as kernel
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.valves import ValveMap

Array = np.ndarray

RING = ((0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0))
"""(y, z) / r_z of the jack resultants of zones 0 top, 1 right, 2 bottom, 3 left."""

ROTATION_LOCKED, ROTATION_ZONES, ROTATION_IDEAL = 0, 1, 2
"""Rotation modes: no rotation (single-zone bench); moments of the zones and the ground;
seed 001's ideal actuators (the attitude controller's moments act directly)."""

GRAVITY = 9.80665

EVENT_NAMES = {kernel.EVENT_STROKE_END: 'stroke-end', kernel.EVENT_STROKE_START: 'stroke-start',
               kernel.EVENT_NEWTON: 'stage-not-converged', kernel.EVENT_CONTACT: 'contact'}


def event_names(bits: int) -> list[str]:
    """Names of the events in a bit set returned by a step."""
    return [name for bit, name in EVENT_NAMES.items() if bits & bit]


def zone_pack(p: ZoneParams) -> Array:
    """(A, Ctp, E, V_dead, F_f, K_r, s_max) of one zone, as the kernel takes it."""
    return np.array([p.A, p.Ctp, p.E, p.V_dead, p.F_f, p.K_r, p.s_max])


def valve_pack(p: ZoneParams, hs: float) -> Array:
    """The 24 floats of the exact valve maps (PFCV over gamma hs and hs, PPRV likewise)."""
    maps: list[float] = []
    for K, omega, zeta in ((p.K_sv, p.omega_n, p.zeta_n), (p.K_sp, p.omega_m, p.zeta_m)):
        for tau in (kernel.GAMMA * hs, hs):
            vm = ValveMap.build(K, omega, zeta, tau)
            maps.extend([*vm.phi[0], *vm.phi[1], *vm.gamma])
    return np.array(maps)


def body_pack(b: AttitudeParams | None, uncertain: bool, mode: int) -> Array:
    """The kernel's 15 body floats (machine_kernel docstring); None: a locked dummy. The
    bore's direction (entries 12, 13) starts at 0; :meth:`MachineModel.set_bore` sets it."""
    if b is None or mode == ROTATION_LOCKED:
        return np.array([1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, ROTATION_LOCKED, 0, 0, 0],
                        dtype=float)
    return np.array([b.J, b.k_theta, math.sqrt(b.k_theta * b.J), b.zeta0, b.dzeta_amp,
                     b.dk_theta, b.uncertainty_omega, b.w_amp, b.w_omega,
                     b.m0 * GRAVITY * b.e_g, 1.0 if uncertain else 0.0, float(mode),
                     0.0, 0.0, 1.0 / b.bore_memory if b.bore_memory > 0.0 else 0.0])


@dataclasses.dataclass(frozen=True)
class MachineState:
    """State of the machine (or of a batch, leading axis b).

    Z (.., N, 5): per zone (q1, q1', P1, P1', P); S (.., 6): (x, x', theta, theta', psi,
    psi'); contact (.., N): 1 while the jack's shoe bears on the ring; u1, u2 (.., N): valve
    commands held since the last valid one; rejected (.., N): non-finite commands ignored;
    events (..): EVENT_* bits raised since the start (machine_kernel).
    """

    Z: Array
    S: Array
    contact: Array
    u1: Array
    u2: Array
    rejected: Array
    events: Array

    def copy(self) -> MachineState:
        """A deep copy (the kernel works in place)."""
        return MachineState(self.Z.copy(), self.S.copy(), self.contact.copy(), self.u1.copy(),
                            self.u2.copy(), self.rejected.copy(), self.events.copy())


class MachineModel:
    """Step function of N zones on one shield at control period ``h`` (s).

    ``positions``: (y_i, z_i) of each jack resultant, m; ``s0``: the strokes at x = theta =
    psi = 0; ``body``: the shield body and its soil reaction (None with the rotation locked).
    """

    def __init__(self, zone_params: Sequence[ZoneParams], positions: Sequence[tuple[float,
                                                                                   float]],
                 s0: Sequence[float], h: float, body: AttitudeParams | None = None,
                 mode: int = ROTATION_LOCKED, uncertain: bool = False) -> None:
        if not (math.isfinite(h) and 1e-6 <= h <= 1.0):
            raise ValueError(f'control period {h!r} s out of range; allowed: 1e-06 .. 1 s')
        self.params = list(zone_params)
        n = len(self.params)
        if not (len(positions) == n == len(s0)):
            raise ValueError('one position and one initial stroke per zone')
        if len({p.substeps for p in self.params}) != 1:
            raise ValueError('all zones must have the same plant.substeps')
        if mode != ROTATION_LOCKED and body is None:
            raise ValueError('a rotating shield needs its body parameters')
        self.n = n
        self.h = float(h)
        self.substeps = int(self.params[0].substeps)
        self.hs = self.h / self.substeps
        self.mode = mode
        self.body = body
        self.zp = np.stack([zone_pack(p) for p in self.params])
        self.maps = np.stack([valve_pack(p, self.hs) for p in self.params])
        self.geo = np.array([[y, z, s] for (y, z), s in zip(positions, s0, strict=True)])
        self.body_vec = body_pack(body, uncertain, mode)
        self.area = self.zp[:, 0].copy()
        self._m_ideal = np.zeros(2)
        self._gr_key: tuple[object, Array] | None = None

    def initial_state(self, pitch: float = 0.0, yaw: float = 0.0) -> MachineState:
        """At rest: valves closed, P_i = P_init, x = 0, the given attitude, no rates."""
        n = self.n
        Z = np.zeros((n, 5))
        Z[:, 4] = [p.P_init for p in self.params]
        S = np.array([0.0, 0.0, pitch, 0.0, yaw, 0.0])
        e = self.extension(S)
        contact = (e < self.zp[:, 6]).astype(float)
        return MachineState(Z=Z, S=S, contact=contact, u1=np.zeros(n), u2=np.zeros(n),
                            rejected=np.zeros(n, dtype=np.int64), events=np.array(0))

    def set_bore(self, pitch: float, yaw: float) -> None:
        """The bore's direction (rad) the soil's rotational reaction acts against (with
        ``attitude.bore_memory`` > 0; machine_kernel.bore_follow moves it after each step)."""
        self.body_vec[kernel.B_BORE_PITCH] = pitch
        self.body_vec[kernel.B_BORE_YAW] = yaw

    @property
    def bore(self) -> tuple[float, float]:
        """The bore's direction now (pitch, yaw), rad."""
        return (float(self.body_vec[kernel.B_BORE_PITCH]),
                float(self.body_vec[kernel.B_BORE_YAW]))

    def extension(self, S: Array) -> Array:
        """Kinematic extension e_i = s0_i + x + z_i theta - y_i psi of each jack, m."""
        return self.geo[:, 2] + S[..., 0:1] + self.geo[:, 1] * S[..., 2:3] \
            - self.geo[:, 0] * S[..., 4:5]

    def strokes(self, x: MachineState) -> Array:
        """Strokes s_i = e_i within [0, s_max], m."""
        return np.clip(self.extension(x.S), 0.0, self.zp[:, 6])

    def jack_speeds(self, x: MachineState) -> Array:
        """Piston speeds v_i = contact_i (x' + z_i theta' - y_i psi'), m/s."""
        S = x.S
        return x.contact * (S[..., 1:2] + self.geo[:, 1] * S[..., 3:4]
                            - self.geo[:, 0] * S[..., 5:6])

    def ground_matrix(self, grounds: Sequence[object]) -> Array:
        """(N, 5) sector ground rows (cached for the last grounds seen)."""
        if self._gr_key is not None and self._gr_key[0] is grounds:
            return self._gr_key[1]
        gm = np.ascontiguousarray(np.stack([g.vector for g in grounds]))  # type: ignore[attr-defined]
        self._gr_key = (grounds, gm)
        return gm

    def step(self, x: MachineState, u1: Sequence[float] | Array, u2: Sequence[float] | Array,
             grounds: Sequence[object], t: float,
             moments: tuple[float, float] | None = None) -> tuple[MachineState, int]:
        """Advance from t to t + h with the commands held; returns (new state, events).

        Non-finite commands are rejected (the held ones used) and counted per zone; finite
        ones are clipped to [0, 1]. ``moments``: the ideal actuators' (pitch, yaw) moments,
        N m (rotation mode ROTATION_IDEAL only).
        """
        new = x.copy()
        a1 = np.asarray(u1, dtype=float)
        a2 = np.asarray(u2, dtype=float)
        for i in range(self.n):
            if math.isfinite(a1[i]) and math.isfinite(a2[i]):
                new.u1[i] = min(max(a1[i], 0.0), 1.0)
                new.u2[i] = min(max(a2[i], 0.0), 1.0)
            else:
                new.rejected[i] += 1
        if moments is not None:
            self._m_ideal[0], self._m_ideal[1] = moments
        ev = kernel.advance(new.Z, new.S, new.contact, new.u1, new.u2, t, self.hs,
                            self.substeps, self.zp, self.maps, self.ground_matrix(grounds),
                            self.geo, self.body_vec, self._m_ideal)
        if ev:
            new = dataclasses.replace(new, events=np.array(int(new.events) | ev))
        return new, ev

    def relief_flows(self, x: MachineState) -> Array:
        """q2_i = K_r (P_i - P1_i+)+, m^3/s."""
        return self.zp[:, 5] * np.maximum(x.Z[..., 4] - np.maximum(x.Z[..., 2], 0.0), 0.0)

    def forces(self, x: MachineState) -> Array:
        """Jack forces on the shield F_i = contact_i (A_i P_i - F_f,i), N."""
        return x.contact * (self.area * x.Z[..., 4] - self.zp[:, 4])

    def moments(self, x: MachineState) -> tuple[float, float]:
        """(pitch, yaw) moments of the jack forces about the pivot, N m."""
        f = self.forces(x)
        return float(np.sum(self.geo[:, 1] * f)), float(-np.sum(self.geo[:, 0] * f))
