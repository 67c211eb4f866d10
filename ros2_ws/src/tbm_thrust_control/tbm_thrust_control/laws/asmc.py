"""Speed-pressure adaptive sliding mode controller (seed 000 §3, eqs. 9-57; docs/CONTROL.md).

What it is on a machine that measures only pressure and stroke: a backstepping sliding-mode
controller on its nominal model with one adaptive estimate that matters, the load d_hat
(integral action on the speed error). The valve states its laws need (q1, q1', P1, P1') come
from its own nominal valve models (tbm_thrust_control.estimators.zone_estimation), so the
valve-parameter
adaptation tau_hat_1..8 has nothing of the real valves to learn: measured under a 20 %
mismatch of K_sv, omega_n and E, turning it on changes no settling time by more than
0.01 s (docs/CONTROL.md). The rates lambda_1..8 are therefore 0 by default; the laws stay.

Speed (PFCV): backstepping on x = (v, P, q1, q1') with an adaptive load estimate d_hat,
a sliding surface on the flow errors and adaptive valve parameters tau_hat_1..4.
Pressure (PPRV): sliding mode on x5 = P1 with adaptive tau_hat_5..8.

Coordinates (the laws are wildly out of scale in SI, docs/CONTROL.md): speed in mm/s, pressure in
MPa, flow in L/min, time in s. With these, the laws read (e = error, z' = filtered derivative)

    e1 = x1 - x1d;  alpha1 = (d_hat + x1d' - h1 e1) / As                 (eq. 16, As = A/M)
    d_hat' = -lambda_f e1                                                 (eq. 18, 1/M absorbed)
    e2 = x2 - alpha1;  alpha2 = (alpha1' - h2 e2 - kappa e1)/g1 + A x1 + Ctp x2   (eq. 23)
    e3 = x3 - alpha2;  alpha3 = alpha2' - h3 e3 - rho e2                  (eq. 30)
    e4 = x4 - alpha3;  s1 = c_s e3 + e4                                   (eq. 34)
    u1 = tau1 (alpha3' - c_s e3') - tau3 x3 - tau4 x4 - tau2 - t1 s1 - t2 sat(s1/phi1)  (eq. 38)
    tau1' = l1 sD (c_s e3' - alpha3'), tau2' = l2 sD, tau3' = l3 sD x3, tau4' = l4 sD x4  (eq. 42)
    e5 = x5 - x5d;  s2 = c_s2 e5 + e5'                                    (eq. 49)
    u2 = tau8 (x5d'' - c_s2 e5') - tau5 x5 - tau6 x6 - tau7 - t3 s2 - t4 sat(s2/phi2)  (eq. 54)
    tau5' = l5 sD x5, tau6' = l6 sD x6, tau7' = l7 sD, tau8' = l8 sD (c_s2 e5' - x5d'')  (eq. 57)

kappa and rho are the cross-term weights of the weighted Lyapunov functions
V2 = V11 + e2^2/(2 k2), V3 = V2 + e3^2/(2 k3) (docs/CONTROL.md); kappa = As, rho = g1 are the
paper's unweighted values. Deviations from the paper (docs/CONTROL.md explains each):
- set points pass a critically damped 2nd-order prefilter (x1d, x1d', x5d', x5d'');
- alpha1', alpha2', alpha3' are first-order filtered ("dirty") derivatives of the virtual
  controls with time constant tau_f, as in dynamic surface control, not analytic ones;
- sgn is replaced by sat(s/phi); adaptation uses sD = s - phi sat(s/phi) (no adaptation
  inside the boundary layer) and stops while the valve saturates;
- every estimate is projected onto a box around its nominal value (tau_hat_1, tau_hat_8 > 0);
  d_hat onto [0, As (P1 - margin)]: the speed loop never asks for a chamber pressure above
  the relief setting, so d_hat cannot wind up while the relief is open;
- the +q2 term of alpha2 is dropped by default (it makes the PFCV pour oil into the open
  relief; the term it cancels is dissipative when e2 > 0).

Implementation: the laws' arithmetic is the compiled kernel kernels/asmc_kernel.py (numba);
AsmcController packs its parameters and state into the kernel's float64 arrays and converts
units at the edges, so a compiled loop calling the kernel gives the class's bits.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneEstimate,
    ZoneSetpointData,
)
from tbm_thrust_control.estimators.zone_estimation import EstimatorParams
from tbm_thrust_control.kernels import asmc_kernel as ak
from tbm_thrust_control.laws.machine_mode import (
    ChamberPressureLoop,
    FlowFeed,
    MachineModeParams,
    machine_mode_parts,
)
from tbm_thrust_control.spec import InputError, param, validate

U_MIN, U_MAX = ak.U_MIN, ak.U_MAX
MM_S, MPA, LPM = ak.MM_S, ak.MPA, ak.LPM  # m/s per mm/s, Pa per MPa, m^3/s per L/min


@dataclasses.dataclass(frozen=True)
class AsmcParams(MachineModeParams, EstimatorParams):
    """ASMC gains in the scaled coordinates of the module docstring (mm/s, MPa, L/min, s):
    the gains whose unit says so are in seed 000's paper units, not SI (their doc ends
    "paper units"; converting them would change the ASMC's arithmetic)."""

    h1: float = param(1000.0, '1/s', 1e-6, 1e9, 'speed error gain (eq. 16)')
    lambda_f: float = param(8000.0, 'mm/s^3 per mm/s', 0.0, 1e9,
                            'load estimate adaptation rate (eq. 18); paper units')
    h2: float = param(20.0, '1/s', 1e-6, 1e6, 'pressure error gain (eq. 23)')
    kappa: float = param(0.0, 'MPa/s per mm/s', 0.0, 1e9,
                         'e1 cross-term weight in alpha2 (paper: As); paper units')
    h3: float = param(40.0, '1/s', 0.0, 1e6, 'flow error gain (eq. 30)')
    rho: float = param(0.0, 'L/min/s^2 per MPa', 0.0, 1e9,
                       'e2 cross-term weight in alpha3 (paper: g1); paper units')
    c_s: float = param(40.0, '1/s', 1e-6, 1e6, 'speed sliding surface gain (eq. 34)')
    t1: float = param(5e-3, '1/(L/min/s)', 1e-9, 1.0,
                      'speed reaching law gain (eq. 35); paper units')
    t2: float = param(0.02, '1', 0.0, 1.0, 'speed switching gain (eq. 35)')
    phi1: float = param(5.0, 'L/min/s', 1e-9, 1e6, 'speed boundary layer; paper units')
    lambda_1: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_1 adaptation rate (eq. 42)')
    lambda_2: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_2 adaptation rate (eq. 42)')
    lambda_3: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_3 adaptation rate (eq. 42)')
    lambda_4: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_4 adaptation rate (eq. 42)')
    c_s2: float = param(40.0, '1/s', 1e-6, 1e6, 'pressure sliding surface gain (eq. 49)')
    t3: float = param(1e-3, '1/(MPa/s)', 1e-9, 1.0,
                      'pressure reaching law gain (eq. 50); paper units')
    t4: float = param(0.01, '1', 0.0, 1.0, 'pressure switching gain (eq. 50)')
    phi2: float = param(2.0, 'MPa/s', 1e-9, 1e6, 'pressure boundary layer; paper units')
    lambda_5: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_5 adaptation rate (eq. 57)')
    lambda_6: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_6 adaptation rate (eq. 57)')
    lambda_7: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_7 adaptation rate (eq. 57)')
    lambda_8: float = param(0.0, '(paper units)', 0.0, 1e3, 'tau_hat_8 adaptation rate (eq. 57)')
    tau_f: float = param(0.05, 's', 1e-4, 1.0, 'virtual-control derivative filter (DSC)')
    speed_observer_bandwidth: float = param(
        20.0, 'rad/s', 0.0, 1e5,
        'speed observer: bandwidth of its stroke correction (0: deadbeat)')
    pressure_filter_bandwidth: float = param(
        30.0, 'rad/s', 0.0, 1e5,
        'first-order low-pass of the measured pressure (0: none; the chain differentiates it)')
    omega_ref: float = param(4.0, 'rad/s', 0.01, 1e4, 'speed set point prefilter')
    omega_ref_p: float = param(12.0, 'rad/s', 0.01, 1e4, 'pressure set point prefilter')
    relief_margin: float = param(0.02, 'MPa', 0.0, 10.0,
                                 'd_hat projection: pressure target <= P1 - margin; paper units')
    estimate_box: float = param(4.0, '1', 1.0, 1e3,
                                'tau_hat projection box: nominal/box .. nominal*box')
    include_q2: float = param(0, '1', 0, 1, '1 = keep the +q2 term of alpha2 (eq. 23)')

    def __post_init__(self) -> None:
        validate(self, 'controller.')
        check_q1(self)


def check_q1(p: AsmcParams) -> None:
    """Q1 > 0 (eq. 43, docs/CONTROL.md): h1, h2, t1 > 0 and t1 (h3 + c_s) > 1/4, else InputError."""
    if not (p.h1 > 0 and p.h2 > 0 and p.t1 > 0):
        raise InputError('controller.h1, h2 and t1 must be > 0 for Q1 > 0 (seed 000 eq. 43)')
    if p.t1 * (p.h3 + p.c_s) <= 0.25:
        raise InputError(f'Q1 is not positive definite: controller.t1 * (h3 + c_s) = '
                         f'{p.t1 * (p.h3 + p.c_s):.4g} must be > 0.25 (seed 000 eq. 43); '
                         'raise t1, h3 or c_s')


load_estimate_rate = ak.load_estimate_rate
"""d_hat' = -lambda_f e1 (eq. 18, scaled; the 1/M is folded into lambda_f): the kernel's."""


def speed_tau_rates(sd: float, e3_dot: float, alpha3_dot: float, x3: float, x4: float,
                    p: AsmcParams) -> tuple[float, float, float, float]:
    """tau_hat_1..4' (eq. 42) with sD = s1 outside the boundary layer (the kernel's)."""
    return ak.speed_tau_rates(sd, e3_dot, alpha3_dot, x3, x4, p.c_s, p.lambda_1, p.lambda_2,
                             p.lambda_3, p.lambda_4)


def pressure_tau_rates(sd: float, e5_dot: float, x5d_ddot: float, x5: float, x6: float,
                       p: AsmcParams) -> tuple[float, float, float, float]:
    """tau_hat_5..8' (eq. 57) with sD = s2 outside the boundary layer (the kernel's)."""
    return ak.pressure_tau_rates(sd, e5_dot, x5d_ddot, x5, x6, p.c_s2, p.lambda_5, p.lambda_6,
                                p.lambda_7, p.lambda_8)


class PrefilterState:
    """A view of one set-point prefilter's state in the controller's ``st`` array
    (critically damped r'' = w^2 (r_in - r) - 2 w r', stepped by the kernel): r is None
    until the first update (or until set), r' and r'' in the scaled units of its signal."""

    def __init__(self, st: np.ndarray, offset: int, omega: float, dt: float) -> None:
        self.st, self.offset, self.omega, self.dt = st, offset, omega, dt

    @property
    def r(self) -> float | None:
        """Filtered set point; None before the filter started."""
        o = self.offset
        return float(self.st[o + ak.PF_R]) if self.st[o + ak.PF_STARTED] else None

    @r.setter
    def r(self, value: float | None) -> None:
        o = self.offset
        self.st[o + ak.PF_R] = 0.0 if value is None else value
        self.st[o + ak.PF_STARTED] = 0.0 if value is None else 1.0

    @property
    def rd(self) -> float:
        """r' (per s)."""
        return float(self.st[self.offset + ak.PF_RD])

    @rd.setter
    def rd(self, value: float) -> None:
        self.st[self.offset + ak.PF_RD] = value

    @property
    def rdd(self) -> float:
        """r'' (per s^2)."""
        return float(self.st[self.offset + ak.PF_RDD])

    @rdd.setter
    def rdd(self, value: float) -> None:
        self.st[self.offset + ak.PF_RDD] = value


class DirtyDerivative:
    """First-order filtered derivative z' of a signal x: z' = (x - z)/tau (DSC filter)."""

    def __init__(self, tau: float, dt: float) -> None:
        self.k = 1.0 - math.exp(-dt / tau)
        self.tau = tau
        self.z: float | None = None

    def update(self, x: float) -> float:
        """Filtered derivative after one period; the first call initialises z = x."""
        if self.z is None:
            self.z = x
        d = (x - self.z) / self.tau
        self.z += self.k * (x - self.z)
        return d


@dataclasses.dataclass(frozen=True)
class Nominal:
    """Plant values the ASMC uses, in its scaled coordinates (from ZoneParams, SI)."""

    As: float  # A/M, (mm/s^2) per MPa
    A_flow: float  # A, L/min per mm/s
    Ctp: float  # L/min per MPa
    E: float  # Pa
    A: float  # m^2
    V_dead: float  # m^3, V = V_dead + A s
    a1: float  # PFCV K_sv omega_n^2, (L/min/s^2) per unit command
    b1: float  # -omega_n^2, 1/s^2
    c_v: float  # -2 zeta_n omega_n, 1/s
    a2: float  # PPRV K_sp omega_m^2, (MPa/s^2) per unit command
    b2: float  # -omega_m^2
    c_p: float  # -2 zeta_m omega_m
    plant: Mapping[str, float] = dataclasses.field(default_factory=dict, repr=False)
    """The plant values by name it was made from (SI), for the machine mode."""

    @classmethod
    def from_plant(cls, p: Mapping[str, float]) -> Nominal:
        """From ZoneParams fields (SI) as a mapping."""
        try:
            return cls(As=p['A'] / p['M'] * MPA / MM_S, A_flow=p['A'] * MM_S / LPM,
                       Ctp=p['Ctp'] * MPA / LPM, E=p['E'], A=p['A'], V_dead=p['V_dead'],
                       a1=p['K_sv'] / LPM * p['omega_n'] ** 2, b1=-p['omega_n'] ** 2,
                       c_v=-2 * p['zeta_n'] * p['omega_n'],
                       a2=p['K_sp'] / MPA * p['omega_m'] ** 2, b2=-p['omega_m'] ** 2,
                       c_p=-2 * p['zeta_m'] * p['omega_m'], plant=dict(p))
        except KeyError as exc:
            raise InputError(f'the ASMC needs the plant parameter {exc.args[0]!r}') from None

    def g1(self, stroke: float) -> float:
        """E/V in MPa/s per L/min, V = V_dead + A stroke (eq. 9)."""
        return self.E / (self.V_dead + self.A * stroke) * LPM / MPA


def pack_config(p: AsmcParams, dt: float, n: Nominal, omega_p: float) -> np.ndarray:
    """The kernel's ``cfg`` (kernels.asmc_kernel, C_* slots): dt, the gains, the prefilter
    bandwidths (omega_p: the pressure prefilter's, rad/s), the DSC gain 1 - exp(-dt/tau_f),
    the nominal plant values and the nominal valve parameters (eqs. 37, 52): tau1 = 1/a1,
    tau2 = d1/a1 = 0, tau3 = b1/a1, tau4 = c_v/a1, tau5 = b2/a2, tau6 = c_p/a2, tau7 = 0,
    tau8 = 1/a2."""
    return ak.CFG.pack(
        {'as': n.As, 'lambda': [p.lambda_1, p.lambda_2, p.lambda_3, p.lambda_4, p.lambda_5,
                                p.lambda_6, p.lambda_7, p.lambda_8]},  # Python keywords
        dt=dt, h1=p.h1, lambda_f=p.lambda_f, h2=p.h2, kappa=p.kappa, h3=p.h3, rho=p.rho,
        c_s=p.c_s, t1=p.t1, t2=p.t2, phi1=p.phi1, c_s2=p.c_s2, t3=p.t3, t4=p.t4, phi2=p.phi2,
        tau_f=p.tau_f, relief_margin=p.relief_margin, estimate_box=p.estimate_box,
        include_q2=p.include_q2, omega_v=p.omega_ref, omega_p=omega_p,
        dsc_k=1.0 - math.exp(-dt / p.tau_f), a_flow=n.A_flow, ctp=n.Ctp, e=n.E, a=n.A,
        v_dead=n.V_dead, tau_nom=(1 / n.a1, 0.0, n.b1 / n.a1, n.c_v / n.a1, n.b2 / n.a2,
                                  n.c_p / n.a2, 0.0, 1 / n.a2))


def initial_state(cfg: np.ndarray) -> np.ndarray:
    """The kernel's ``st`` before the first update: filters not started, d_hat not set,
    tau_hat at the nominal values, everything else 0."""
    st = np.zeros(ak.ST_SIZE)
    st[ak.S_TAU_HAT:ak.S_TAU_HAT + 8] = cfg[ak.C_TAU_NOM:ak.C_TAU_NOM + 8]
    return st


HANDOVER_TAU = 0.5
"""Time constant (s) of a hand-over's fade: the command is w u_applied + (1 - w) u_law, the
weight w of the command applied at the hand-over decaying from 1 as exp(-t/HANDOVER_TAU)
(the classic fader bumpless transfer; the attitude controllers keep a decaying output bias,
estimators.attitude_observer.HANDOVER_TAU). During a transient no state of the law absorbs
what separates its own answer from the outgoing controller's: after a down-step the chamber
is above the relief setting, the load estimate is projected below it and the ASMC closes the
PFCV where a PID keeps feeding the relief; and its flow chain (e3, e4), started from
readings it did not shape, swings while its output is only partly applied. 0.5 s (measured
against 0.1 and 0.2 s: the smallest per-step changes over the 300 steps after the hand-over)
is slow against the 1 ms step and the ASMC's own swings, and a few times its settling
(docs/CONTROL.md)."""

_WARM = False
"""The kernel's entry points were compiled or loaded in this process."""


class AsmcController:
    """Speed ASMC on the PFCV and pressure ASMC on the PPRV of one zone.

    A thin wrapper over the compiled kernel (kernels.asmc_kernel): ``cfg`` and ``st`` are
    its arrays, the attributes below are views of ``st``. The arrays stay the same objects
    for the controller's life (a compiled loop may hold them)."""

    name = 'asmc'

    def __init__(self, params: AsmcParams, dt: float, nominal: Nominal) -> None:
        self.params, self.dt, self.nom = params, dt, nominal
        p = params
        parts = machine_mode_parts(p, nominal.plant, dt)
        self.feed: FlowFeed | None = parts[0] if parts else None
        self.chamber: ChamberPressureLoop | None = parts[1] if parts else None
        omega_p = max(p.omega_ref_p, 3.0 * p.pressure_bandwidth) if parts else p.omega_ref_p
        self.cfg = pack_config(p, dt, nominal, omega_p)
        self.st = initial_state(self.cfg)
        self.ref_v = PrefilterState(self.st, ak.S_REF_V, p.omega_ref, dt)
        self.ref_p = PrefilterState(self.st, ak.S_REF_P, omega_p, dt)
        self.tau_nominal = tuple(float(x) for x in self.cfg[ak.C_TAU_NOM:ak.C_TAU_NOM + 8])
        self.fade = (0.0, 0.0, 0.0)
        """(weight w, PFCV, PPRV command applied at the hand-over): w decays over
        HANDOVER_TAU (0: no hand-over fading)."""
        self._decay = math.exp(-dt / HANDOVER_TAU)
        global _WARM
        if not _WARM:  # compile / load the kernel now, not in the first period
            ak.warm_up()
            _WARM = True

    @property
    def tau_hat(self) -> list[float]:
        """tau_hat_1..8 (scaled units), a copy."""
        return self.st[ak.S_TAU_HAT:ak.S_TAU_HAT + 8].tolist()

    @tau_hat.setter
    def tau_hat(self, values: list[float]) -> None:
        self.st[ak.S_TAU_HAT:ak.S_TAU_HAT + 8] = values

    @property
    def d_hat(self) -> float | None:
        """The load estimate (mm/s^2, the load over M); None before the first update."""
        return float(self.st[ak.S_D_HAT]) if self.st[ak.S_D_HAT_SET] else None

    @d_hat.setter
    def d_hat(self, value: float | None) -> None:
        self.st[ak.S_D_HAT] = 0.0 if value is None else value
        self.st[ak.S_D_HAT_SET] = 0.0 if value is None else 1.0

    @property
    def s1(self) -> float:
        """Speed sliding variable after the last update (L/min/s, eq. 34)."""
        return float(self.st[ak.S_S1])

    @property
    def s2(self) -> float:
        """Pressure sliding variable after the last update (MPa/s, eq. 49)."""
        return float(self.st[ak.S_S2])

    @property
    def errors(self) -> tuple[float, ...]:
        """(e1 .. e4, e5, e5') after the last update, scaled units (tests, diagnostics)."""
        return tuple(self.st[ak.S_ERRORS:ak.S_ERRORS + 6].tolist())

    @property
    def saturated(self) -> bool:
        """A valve command was clipped to [0, 1] at the last update."""
        return bool(self.st[ak.S_SATURATED])

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneEstimate) -> ZoneCommandData:
        """PFCV and PPRV inputs for [t, t + dt)."""
        if self.feed is not None and self.chamber is not None:
            target = self.chamber.target(setpoint.pressure, y.pressure, y.stroke)
            u2, sat2 = self._pressure(target / MPA, y)
            self.chamber.commit(setpoint.pressure, y.pressure, target)
            self.st[ak.S_SATURATED] = 1.0 if sat2 else 0.0
            u1 = self.feed.command(setpoint.speed, y.pressure)
            if self.fade[0] != 0.0:
                return self._faded(u1, u2)
            return ZoneCommandData(pfcv_input=u1, pprv_input=u2)
        u1, u2 = ak.asmc_step(self.cfg, self.st, setpoint.speed, setpoint.pressure,
                             y.pressure, y.speed, y.stroke, y.pfcv_flow, y.pprv_flow,
                             y.pprv_pressure, y.pfcv_flow_rate, y.pprv_pressure_rate)
        if self.fade[0] != 0.0:  # a hand-over fading out
            return self._faded(u1, u2)
        return ZoneCommandData(pfcv_input=u1, pprv_input=u2)

    def _faded(self, u1: float, u2: float) -> ZoneCommandData:
        """w u_applied + (1 - w) u_law for each valve (HANDOVER_TAU); w decays, ending below
        1e-9."""
        w, a1, a2 = self.fade
        out = ZoneCommandData(pfcv_input=w * a1 + (1.0 - w) * u1,
                              pprv_input=w * a2 + (1.0 - w) * u2)
        w *= self._decay
        self.fade = (w if w > 1e-9 else 0.0, a1, a2)
        return out

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneEstimate,
                   command: ZoneCommandData) -> None:
        """Bumpless hand-over (base.ZoneController.initialize): one update on the estimate y
        seeds the reference filters at the measurement, the DSC filters at their inputs and
        the load estimate from the force balance; the load estimate d_hat is then set so that
        the speed law's output at y is the applied PFCV command (the law is affine in d_hat
        while unsaturated: two probes 1e-7 apart give the slope), kept inside the projection
        the update applies (d_hat <= As (P1 - margin)); in machine mode the chamber loop's
        integrator is back-computed. The probes restore ``st`` in place. Then the commands
        fade from the applied ones into the law's over HANDOVER_TAU (``fade``): during a
        transient the law's own answer can be far from the applied command and nothing
        else in it can absorb the difference (docs/CONTROL.md, "The hand-over into asmc")."""
        if self.feed is not None and self.chamber is not None:
            self.update(t, setpoint, y)  # seeds the filters
            self.chamber.initialize(setpoint.pressure, y, command.pprv_input)
            self.fade = (1.0, command.pfcv_input, command.pprv_input)
            return
        fresh = self.st.copy()
        n = self.nom

        def speed_output(d_hat: float) -> float:
            self.st[:] = fresh
            self.d_hat = d_hat
            return self._speed(setpoint.speed / MM_S, y)[0]

        d0 = n.As * y.pressure / MPA  # the force balance, as the first update starts
        u0 = speed_output(d0)
        step = 1e-7 * max(abs(d0), 1.0)  # the law is steep in d_hat: probe inside [0, 1]
        slope = (speed_output(d0 + step) - u0) / step
        d = d0 if slope == 0.0 else d0 + (command.pfcv_input - u0) / slope
        # the projection the update applies (d_hat <= As (P1 - margin)): seeded outside it,
        # d_hat would be clipped at the first update, and alpha1 and its DSC filter kick
        d = min(max(d, 0.0), n.As * max(y.pprv_pressure / MPA - self.params.relief_margin, 0.0))
        speed_output(d)
        self._pressure(setpoint.pressure / MPA, y)
        self.fade = (1.0, command.pfcv_input, command.pprv_input)

    def _speed(self, v_set: float, y: ZoneEstimate) -> tuple[float, bool]:
        """The speed law (kernel asmc_speed) at the set point v_set (mm/s)."""
        return ak.asmc_speed(self.cfg, self.st, v_set, y.speed / MM_S, y.pressure / MPA,
                            y.pfcv_flow / LPM, y.pfcv_flow_rate / LPM, y.pprv_pressure / MPA,
                            y.stroke, y.pprv_flow / LPM)

    def _pressure(self, p_set: float, y: ZoneEstimate) -> tuple[float, bool]:
        """The pressure law (kernel asmc_pressure) at the set point p_set (MPa)."""
        return ak.asmc_pressure(self.cfg, self.st, p_set, y.pprv_pressure / MPA,
                               y.pprv_pressure_rate / MPA)

    def status(self) -> ControllerStatus:
        """sliding_surface = (s1 m^3/s^2, s2 Pa/s); estimates = (d_hat N, tau_hat_1..8 SI).

        SI conversion of the estimates: flow-side taus divide by L/min, pressure-side by MPa
        (tau2, tau7 are dimensionless command offsets); d_hat is M * (mm/s^2) -> N, with the
        mass folded in: reported as d_hat * A/As (the load force the estimate stands for).
        """
        out = np.empty(ak.STATUS_SURFACES + ak.STATUS_ESTIMATES)
        ak.asmc_status(self.cfg, self.st, out)
        values = out.tolist()
        return ControllerStatus(sliding_surface=tuple(values[:ak.STATUS_SURFACES]),
                                estimates=tuple(values[ak.STATUS_SURFACES:]),
                                saturated=self.saturated)
