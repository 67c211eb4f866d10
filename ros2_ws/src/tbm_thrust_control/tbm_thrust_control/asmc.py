"""Speed-pressure adaptive sliding mode controller (seed 000 §3, eqs. 9-57; docs/CONTROL.md).

What it is on a machine that measures only pressure and stroke: a backstepping sliding-mode
controller on its nominal model with one adaptive estimate that matters, the load d_hat
(integral action on the speed error). The valve states its laws need (q1, q1', P1, P1') come
from its own nominal valve models (tbm_thrust_control.estimation), so the valve-parameter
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
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping

from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneEstimate,
    ZoneSetpointData,
)
from tbm_thrust_control.estimation import EstimatorParams
from tbm_thrust_control.machine_mode import (
    ChamberPressureLoop,
    FlowFeed,
    MachineModeParams,
    machine_mode_parts,
)
from tbm_thrust_control.spec import InputError, param, validate

MM_S = 1e-3  # m/s per mm/s
MPA = 1e6  # Pa per MPa
LPM = 1e-3 / 60.0  # m^3/s per L/min
U_MIN, U_MAX = 0.0, 1.0


@dataclasses.dataclass(frozen=True)
class AsmcParams(MachineModeParams, EstimatorParams):
    """ASMC gains in the scaled coordinates of the module docstring (mm/s, MPa, L/min, s)."""

    h1: float = param(1000.0, '1/s', 1e-6, 1e9, 'speed error gain (eq. 16)')
    lambda_f: float = param(8000.0, 'mm/s^3 per mm/s', 0.0, 1e9,
                            'load estimate adaptation rate (eq. 18)')
    h2: float = param(20.0, '1/s', 1e-6, 1e6, 'pressure error gain (eq. 23)')
    kappa: float = param(0.0, 'MPa/s per mm/s', 0.0, 1e9,
                         'e1 cross-term weight in alpha2 (paper: As)')
    h3: float = param(40.0, '1/s', 0.0, 1e6, 'flow error gain (eq. 30)')
    rho: float = param(0.0, 'L/min/s^2 per MPa', 0.0, 1e9,
                       'e2 cross-term weight in alpha3 (paper: g1)')
    c_s: float = param(40.0, '1/s', 1e-6, 1e6, 'speed sliding surface gain (eq. 34)')
    t1: float = param(5e-3, '1/(L/min/s)', 1e-9, 1.0, 'speed reaching law gain (eq. 35)')
    t2: float = param(0.02, '1', 0.0, 1.0, 'speed switching gain (eq. 35)')
    phi1: float = param(5.0, 'L/min/s', 1e-9, 1e6, 'speed boundary layer')
    lambda_1: float = param(0.0, '', 0.0, 1e3, 'tau_hat_1 adaptation rate (eq. 42)')
    lambda_2: float = param(0.0, '', 0.0, 1e3, 'tau_hat_2 adaptation rate (eq. 42)')
    lambda_3: float = param(0.0, '', 0.0, 1e3, 'tau_hat_3 adaptation rate (eq. 42)')
    lambda_4: float = param(0.0, '', 0.0, 1e3, 'tau_hat_4 adaptation rate (eq. 42)')
    c_s2: float = param(40.0, '1/s', 1e-6, 1e6, 'pressure sliding surface gain (eq. 49)')
    t3: float = param(1e-3, '1/(MPa/s)', 1e-9, 1.0, 'pressure reaching law gain (eq. 50)')
    t4: float = param(0.01, '1', 0.0, 1.0, 'pressure switching gain (eq. 50)')
    phi2: float = param(2.0, 'MPa/s', 1e-9, 1e6, 'pressure boundary layer')
    lambda_5: float = param(0.0, '', 0.0, 1e3, 'tau_hat_5 adaptation rate (eq. 57)')
    lambda_6: float = param(0.0, '', 0.0, 1e3, 'tau_hat_6 adaptation rate (eq. 57)')
    lambda_7: float = param(0.0, '', 0.0, 1e3, 'tau_hat_7 adaptation rate (eq. 57)')
    lambda_8: float = param(0.0, '', 0.0, 1e3, 'tau_hat_8 adaptation rate (eq. 57)')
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
                                 'd_hat projection: pressure target <= P1 - margin')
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


def sat(x: float) -> float:
    """Saturation function replacing sgn: x clipped to [-1, 1]."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


def clip(x: float, lo: float, hi: float) -> float:
    """x clipped to [lo, hi]."""
    return lo if x < lo else (hi if x > hi else x)


def dead_zone(s: float, phi: float) -> float:
    """s - phi sat(s/phi): zero inside the boundary layer."""
    return s - phi * sat(s / phi)


def load_estimate_rate(e1: float, lambda_f: float) -> float:
    """d_hat' = -lambda_f e1 (eq. 18, scaled; the 1/M is folded into lambda_f)."""
    return -lambda_f * e1


def speed_tau_rates(sd: float, e3_dot: float, alpha3_dot: float, x3: float, x4: float,
                    p: AsmcParams) -> tuple[float, float, float, float]:
    """tau_hat_1..4' (eq. 42) with sD = s1 outside the boundary layer."""
    return (p.lambda_1 * sd * (p.c_s * e3_dot - alpha3_dot), p.lambda_2 * sd,
            p.lambda_3 * sd * x3, p.lambda_4 * sd * x4)


def pressure_tau_rates(sd: float, e5_dot: float, x5d_ddot: float, x5: float, x6: float,
                       p: AsmcParams) -> tuple[float, float, float, float]:
    """tau_hat_5..8' (eq. 57) with sD = s2 outside the boundary layer."""
    return (p.lambda_5 * sd * x5, p.lambda_6 * sd * x6, p.lambda_7 * sd,
            p.lambda_8 * sd * (p.c_s2 * e5_dot - x5d_ddot))


class Prefilter:
    """Critically damped 2nd-order set-point filter: r'' = w^2 (r_in - r) - 2 w r'."""

    def __init__(self, omega: float, dt: float) -> None:
        self.omega, self.dt = omega, dt
        self.r: float | None = None
        self.rd = 0.0
        self.rdd = 0.0

    def update(self, r_in: float, start: float) -> tuple[float, float, float]:
        """(r, r', r'') after one period; the first call starts at ``start``."""
        if self.r is None:
            self.r = start
        w, dt = self.omega, self.dt
        n = max(1, math.ceil(dt * w / 0.05))  # keep w*h_sub <= 0.05 (semi-implicit Euler)
        hs = dt / n
        for _ in range(n):
            self.rdd = w * w * (r_in - self.r) - 2.0 * w * self.rd
            self.rd += hs * self.rdd
            self.r += hs * self.rd
        return self.r, self.rd, self.rdd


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


class AsmcController:
    """Speed ASMC on the PFCV and pressure ASMC on the PPRV of one zone."""

    name = 'asmc'

    def __init__(self, params: AsmcParams, dt: float, nominal: Nominal) -> None:
        self.params, self.dt, self.nom = params, dt, nominal
        p, n = params, nominal
        self.ref_v = Prefilter(p.omega_ref, dt)
        self.ref_p = Prefilter(p.omega_ref_p, dt)
        self.d_alpha1 = DirtyDerivative(p.tau_f, dt)
        self.d_alpha2 = DirtyDerivative(p.tau_f, dt)
        self.d_alpha3 = DirtyDerivative(p.tau_f, dt)
        # nominal valve parameters (eqs. 37, 52): tau1 = 1/a1, tau2 = d1/a1, tau3 = b1/a1, ...
        self.tau_nominal = (1 / n.a1, 0.0, n.b1 / n.a1, n.c_v / n.a1,
                            n.b2 / n.a2, n.c_p / n.a2, 0.0, 1 / n.a2)
        self.tau_hat = list(self.tau_nominal)
        self.d_hat: float | None = None
        self.s1 = self.s2 = 0.0
        self.errors = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        """(e1 .. e4, e5, e5') after the last update, scaled units (tests, diagnostics)."""
        self.saturated = False
        parts = machine_mode_parts(p, n.plant, dt)
        self.feed: FlowFeed | None = parts[0] if parts else None
        self.chamber: ChamberPressureLoop | None = parts[1] if parts else None
        if parts:
            self.ref_p = Prefilter(max(p.omega_ref_p, 3.0 * p.pressure_bandwidth), dt)

    def _project(self, i: int, value: float) -> float:
        """Keep tau_hat_i in a box around its nominal (offsets tau2, tau7 within +-0.5)."""
        nom, box = self.tau_nominal[i], self.params.estimate_box
        if nom == 0.0:
            return clip(value, -0.5, 0.5)
        lo, hi = sorted((nom / box, nom * box))
        return clip(value, lo, hi)

    def update(self, t: float, setpoint: ZoneSetpointData,
               y: ZoneEstimate) -> ZoneCommandData:
        """PFCV and PPRV inputs for [t, t + dt)."""
        if self.feed is not None and self.chamber is not None:
            target = self.chamber.target(setpoint.pressure, y.pressure, y.stroke)
            u2, sat2 = self._pressure(target / MPA, y)
            self.chamber.commit(setpoint.pressure, y.pressure, target)
            self.saturated = sat2
            return ZoneCommandData(pfcv_input=self.feed.command(setpoint.speed, y.pressure),
                                   pprv_input=u2)
        u1, sat1 = self._speed(setpoint.speed / MM_S, y)
        u2, sat2 = self._pressure(setpoint.pressure / MPA, y)
        self.saturated = sat1 or sat2
        return ZoneCommandData(pfcv_input=u1, pprv_input=u2)

    def initialize(self, t: float, setpoint: ZoneSetpointData, y: ZoneEstimate,
                   command: ZoneCommandData) -> None:
        """Bumpless hand-over (base.ZoneController.initialize): one update on the estimate y
        seeds the reference filters at the measurement, the DSC filters at their inputs and
        the load estimate from the force balance; the load estimate d_hat is then set so that
        the speed law's output at y is the applied PFCV command (the law is affine in d_hat
        while unsaturated: two probes give the slope), and in machine mode the chamber
        loop's integrator is back-computed."""
        if self.feed is not None and self.chamber is not None:
            self.update(t, setpoint, y)  # seeds the filters
            self.chamber.initialize(setpoint.pressure, y, command.pprv_input)
            return
        fresh = copy.deepcopy(self.__dict__)
        n = self.nom

        def speed_output(d_hat: float) -> float:
            self.__dict__.update(copy.deepcopy(fresh))
            self.d_hat = d_hat
            return self._speed(setpoint.speed / MM_S, y)[0]

        d0 = n.As * y.pressure / MPA  # the force balance, as the first update starts
        u0 = speed_output(d0)
        step = 1e-3 * max(abs(d0), 1.0)
        slope = (speed_output(d0 + step) - u0) / step
        speed_output(d0 if slope == 0.0 else d0 + (command.pfcv_input - u0) / slope)
        self._pressure(setpoint.pressure / MPA, y)

    def _speed(self, v_set: float, y: ZoneEstimate) -> tuple[float, bool]:
        p, n, dt, th = self.params, self.nom, self.dt, self.tau_hat
        x1, x2 = y.speed / MM_S, y.pressure / MPA
        x3, x4 = y.pfcv_flow / LPM, y.pfcv_flow_rate / LPM
        P1 = y.pprv_pressure / MPA
        if self.d_hat is None:  # initialise the load estimate from the force balance
            self.d_hat = n.As * x2
        x1d, x1d_dot, _ = self.ref_v.update(v_set, x1)
        g1 = n.g1(y.stroke)
        e1 = x1 - x1d
        alpha1 = (self.d_hat + x1d_dot - p.h1 * e1) / n.As
        alpha1_dot = self.d_alpha1.update(alpha1)
        e2 = x2 - alpha1
        alpha2 = ((alpha1_dot - p.h2 * e2 - p.kappa * e1) / g1 + n.A_flow * x1 + n.Ctp * x2
                  + (y.pprv_flow / LPM if p.include_q2 else 0.0))
        alpha2_dot = self.d_alpha2.update(alpha2)
        e3 = x3 - alpha2
        e3_dot = x4 - alpha2_dot
        alpha3 = alpha2_dot - p.h3 * e3 - p.rho * e2
        alpha3_dot = self.d_alpha3.update(alpha3)
        e4 = x4 - alpha3
        s1 = p.c_s * e3 + e4
        u = (th[0] * (alpha3_dot - p.c_s * e3_dot) - th[2] * x3 - th[3] * x4 - th[1]
             - p.t1 * s1 - p.t2 * sat(s1 / p.phi1))
        u_sat = clip(u, U_MIN, U_MAX)
        saturated = u_sat != u
        if not saturated:  # adaptation (eqs. 18, 42) only while the valve has authority
            rates = speed_tau_rates(dead_zone(s1, p.phi1), e3_dot, alpha3_dot, x3, x4, p)
            for i, rate in enumerate(rates):
                th[i] = self._project(i, th[i] + dt * rate)
            self.d_hat += dt * load_estimate_rate(e1, p.lambda_f)
        # projection: never ask for a chamber pressure above the relief setting
        self.d_hat = clip(self.d_hat, 0.0, n.As * max(P1 - p.relief_margin, 0.0))
        self.s1 = s1
        self.errors = (e1, e2, e3, e4, *self.errors[4:])
        return u_sat, saturated

    def _pressure(self, p_set: float, y: ZoneEstimate) -> tuple[float, bool]:
        p, dt, th = self.params, self.dt, self.tau_hat
        x5, x6 = y.pprv_pressure / MPA, y.pprv_pressure_rate / MPA
        x5d, x5d_dot, x5d_ddot = self.ref_p.update(p_set, x5)
        e5 = x5 - x5d
        e5_dot = x6 - x5d_dot
        s2 = p.c_s2 * e5 + e5_dot
        u = (th[7] * (x5d_ddot - p.c_s2 * e5_dot) - th[4] * x5 - th[5] * x6 - th[6]
             - p.t3 * s2 - p.t4 * sat(s2 / p.phi2))
        u_sat = clip(u, U_MIN, U_MAX)
        saturated = u_sat != u
        if not saturated:  # adaptation (eq. 57)
            rates = pressure_tau_rates(dead_zone(s2, p.phi2), e5_dot, x5d_ddot, x5, x6, p)
            for i, rate in enumerate(rates, start=4):
                th[i] = self._project(i, th[i] + dt * rate)
        self.s2 = s2
        self.errors = (*self.errors[:4], e5, e5_dot)
        return u_sat, saturated

    def status(self) -> ControllerStatus:
        """sliding_surface = (s1 m^3/s^2, s2 Pa/s); estimates = (d_hat N, tau_hat_1..8 SI).

        SI conversion of the estimates: flow-side taus divide by L/min, pressure-side by MPa
        (tau2, tau7 are dimensionless command offsets); d_hat is M * (mm/s^2) -> N, with the
        mass folded in: reported as d_hat * A/As (the load force the estimate stands for).
        """
        th = self.tau_hat
        d_hat = 0.0 if self.d_hat is None else self.d_hat
        load_n = d_hat / self.nom.As * MPA * self.nom.A
        return ControllerStatus(
            sliding_surface=(self.s1 * LPM, self.s2 * MPA),
            estimates=(load_n, th[0] / LPM, th[1], th[2] / LPM, th[3] / LPM,
                       th[4] / MPA, th[5] / MPA, th[6], th[7] / MPA),
            saturated=self.saturated)
