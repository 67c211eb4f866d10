"""The shield with its four thrust zones: the coupled machine of :mod:`tbm_thrust_sim.plant.machine`
with the jacks of zones 0 top, 1 right, 2 bottom, 3 left on the thrust ring at radius r_z.

Actuator modes (seed 001 and ours): ``zones`` — the rotation is driven by the jack forces and
the sector grounds; ``ideal-moment`` — seed 001's setting: the attitude controller's moments
act on the shield directly, in place of the zones' and grounds' moments, while the zones still
push the advance. :class:`ZoneBank` is four independent single-zone benches behind the same
interface, for the plant node running a zone scenario.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.plant import machine_kernel as mk
from tbm_thrust_sim.plant.attitude import AttitudeParams, AttitudeState
from tbm_thrust_sim.plant.machine import (
    RING,
    ROTATION_IDEAL,
    ROTATION_ZONES,
    MachineModel,
    MachineState,
)
from tbm_thrust_sim.plant.zone import (
    BatchGround,
    Ground,
    ZoneModel,
    ZoneOutputs,
    ZoneState,
    initial_state,
    member_outputs,
)

N_ZONES = 4
ACTUATORS = ('zones', 'ideal-moment')


@dataclasses.dataclass(frozen=True)
class ShieldState:
    """The machine's state and the events of the last step (machine_kernel EVENT_* bits)."""

    machine: MachineState
    last_events: int = 0

    @property
    def attitude(self) -> AttitudeState:
        """Pitch, yaw and their rates."""
        S = self.machine.S
        return AttitudeState(pitch=float(S[2]), yaw=float(S[4]), pitch_rate=float(S[3]),
                             yaw_rate=float(S[5]))

    @property
    def rejected(self) -> np.ndarray:
        """Non-finite commands rejected per zone."""
        return self.machine.rejected


def _zone_list(zone_params: ZoneParams | Sequence[ZoneParams]) -> list[ZoneParams]:
    plist = ([zone_params] * N_ZONES if isinstance(zone_params, ZoneParams)
             else list(zone_params))
    if len(plist) != N_ZONES:
        raise ValueError(f'the shield has {N_ZONES} zones, got {len(plist)} parameter sets')
    return plist


class ShieldModel:
    """Step function of the shield and its four zones at control period ``h`` (s)."""

    def __init__(self, zone_params: ZoneParams | Sequence[ZoneParams],
                 attitude: AttitudeParams, h: float, uncertain: bool = True,
                 actuators: str = 'zones', stroke_init: float = 0.1,
                 initial_attitude: tuple[float, float] = (0.0, 0.0),
                 bore: tuple[float, float] | None = None) -> None:
        if actuators not in ACTUATORS:
            raise ValueError(f'actuators {actuators!r}; allowed: {", ".join(ACTUATORS)}')
        plist = _zone_list(zone_params)
        self.zone_params = plist
        self.attitude_params = attitude
        r = attitude.r_z
        mode = ROTATION_ZONES if actuators == 'zones' else ROTATION_IDEAL
        # the last ring was built square to the shield at its initial attitude: every jack
        # starts at its initial stroke, s0_i = s_init - z_i theta0 + y_i psi0
        th0, ps0 = initial_attitude
        self.initial_attitude = (float(th0), float(ps0))
        positions = [(y * r, z * r) for y, z in RING]
        s0 = [p.initial_stroke(stroke_init) - z * th0 + y * ps0
              for p, (y, z) in zip(plist, positions, strict=True)]
        self.machine = MachineModel(plist, positions, s0, h, attitude, mode, uncertain)
        # the bore's direction (used with attitude.bore_memory > 0): the shield starts in its
        # bore unless ``bore`` says where the bore points (a drive's next ring)
        self.machine.set_bore(*(bore if bore is not None else (th0, ps0)))
        self.area = self.machine.area
        self.h = h
        self.stroke_init = stroke_init

    def initial_state(self, pitch: float | None = None,
                      yaw: float | None = None) -> ShieldState:
        """Zones at rest (each zone's P_init), shield at the model's initial attitude, no
        rates: s_top - s_bottom = 2 r_z (theta - theta0), s_left - s_right = -2 r_z
        (psi - psi0). ``pitch``, ``yaw``, if given, must be that attitude."""
        th0, ps0 = self.initial_attitude
        if (pitch is not None and pitch != th0) or (yaw is not None and yaw != ps0):
            raise ValueError(f'the model was built for the initial attitude ({th0}, {ps0}), '
                             f'not ({pitch}, {yaw})')
        return ShieldState(machine=self.machine.initial_state(th0, ps0))

    def forces(self, x: ShieldState) -> tuple[float, float, float, float]:
        """Jack forces on the shield, N."""
        f = self.machine.forces(x.machine)
        return float(f[0]), float(f[1]), float(f[2]), float(f[3])

    def outputs(self, x: ShieldState, grounds: Sequence[Ground],
                t: float) -> list[ZoneOutputs]:
        """Each zone's signals (ZoneState fields, floats): its chamber, its jack's speed and
        stroke, and its sector's ground force at the advance speed."""
        mx = self.machine
        st = x.machine
        s = mx.strokes(st)
        v = mx.jack_speeds(st)
        q2 = mx.relief_flows(st)
        xd = float(st.S[1])
        out = []
        for i, g in enumerate(grounds):
            Z = st.Z[i]
            out.append(ZoneOutputs(
                pressure=float(Z[4]), speed=float(v[i]), stroke=float(s[i]),
                pfcv_flow=max(float(Z[0]), 0.0), pprv_flow=float(q2[i]),
                pprv_pressure=max(float(Z[2]), 0.0),
                load_force=float(g.a * xd + g.b + g.delta_f(t)),
                pfcv_flow_rate=float(Z[1]), pprv_pressure_rate=float(Z[3]),
                rejected_commands=int(st.rejected[i])))
        return out

    def step(self, x: ShieldState, u1: Sequence[float], u2: Sequence[float],
             grounds: Sequence[Ground], t: float,
             moments: tuple[float, float] | None = None) -> ShieldState:
        """Advance by h with the valve commands held; ``moments`` (N m): the ideal actuators'
        demand, used in the ideal-moment mode only."""
        new, ev = self.machine.step(x.machine, u1, u2, grounds, t, moments)
        mk.bore_follow(self.machine.body_vec, float(new.S[0] - x.machine.S[0]),
                       float(new.S[2]), float(new.S[4]))
        return ShieldState(machine=new, last_events=ev)


class ZoneBank:
    """Four independent single-zone benches (a zone scenario on the plant node)."""

    def __init__(self, zone_params: ZoneParams | Sequence[ZoneParams], h: float,
                 stroke_init: float = 1.2) -> None:
        self.zone_params = _zone_list(zone_params)
        self.model = ZoneModel(self.zone_params, h)
        self.stroke_init = stroke_init

    def initial_state(self, pitch: float = 0.0, yaw: float = 0.0) -> ZoneState:
        """Every bench at rest at its initial stroke."""
        x = initial_state(self.zone_params[0], batch=N_ZONES, stroke=self.stroke_init)
        X = x.x.copy()
        X[:, 4] = [p.P_init for p in self.zone_params]
        X[:, 6] = [p.initial_stroke(self.stroke_init) for p in self.zone_params]
        return dataclasses.replace(x, x=X)

    def outputs(self, x: ZoneState, grounds: Sequence[Ground],
                t: float) -> list[ZoneOutputs]:
        """Each bench's signals (floats)."""
        batch = self.model.outputs(x, BatchGround(grounds), t)
        return [member_outputs(batch, i) for i in range(N_ZONES)]

    def step(self, x: ZoneState, u1: Sequence[float], u2: Sequence[float],
             grounds: Sequence[Ground], t: float,
             moments: tuple[float, float] | None = None) -> ZoneState:
        """Advance every bench by h (``moments`` is ignored: there is no shield)."""
        return self.model.step(x, np.asarray(u1, dtype=float), np.asarray(u2, dtype=float),
                               grounds, t)
