"""Parameters of one thrust zone (seed 000 Table 1 plus the values the paper leaves open).

All values SI. Every default that Table 1 does not give is chosen and justified in
``docs/MODEL.md`` (one line each, with a reference); the effective piston area follows
docs/MODEL.md: the set points of Tables 2-4 are consistent with A = pi/4 (0.200 m)^2, not the
220 mm bore.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from tbm_thrust_control.spec import InputError, param, validate, with_overrides

LPM = 1e-3 / 60.0
"""One litre per minute in m^3/s."""
BAR = 1e5
"""One bar in Pa."""


@dataclasses.dataclass(frozen=True)
class ZoneParams:
    """One thrust zone: PFCV, PPRV, rodless chamber, cylinder and moving mass.

    Symbols follow seed 000 §2.2: A, Ctp, E (E_K), V = V_dead + A s, M, F_f; PFCV K_sv,
    omega_n, zeta_n (eq. 1); PPRV K_sp, omega_m, zeta_m (eq. 7); relief flow gain K_r
    (q2 = K_r (P - P1)+).
    """

    A: float = param(math.pi / 4 * 0.200**2, 'm^2', 1e-4, 1.0,
                     'effective piston area (docs/MODEL.md: 200 mm equivalent bore)')
    Ctp: float = param(0.4 * LPM / 1e6, 'm^3/(s*Pa)', 0.0, 1e-9,
                       'cylinder leakage coefficient (Table 1: 0.4 L/min/MPa)')
    E: float = param(1700e6, 'Pa', 1e7, 1e10, 'effective bulk modulus (Table 1: 1700 MPa)')
    V_dead: float = param(2.5e-3, 'm^3', 1e-5, 1.0,
                          'oil volume at stroke 0: hoses, valve block, cylinder dead space')
    s_max: float = param(2.0, 'm', 0.1, 10.0,
                         'thrust cylinder stroke (one 1.5-1.8 m ring of advance fits)')
    M: float = param(58_750.0, 'kg', 1.0, 1e7,
                     'moving mass per zone (a quarter of the 235 t shield, seed 001): only '
                     'for the reference model and model-based controllers; the plant uses '
                     'its quasi-static limit')
    F_f: float = param(0.0, 'N', 0.0, 1e7,
                       'cylinder friction (constant while advancing; lumped into b by default)')
    K_sv: float = param(20.0 * LPM, 'm^3/s', 1e-6, 1.0,
                        'PFCV flow at full command (rated flow 20 L/min)')
    omega_n: float = param(2 * math.pi * 10.0, 'rad/s', 1.0, 1e4,
                           'PFCV natural frequency (10 Hz)')
    zeta_n: float = param(0.7, '1', 0.05, 5.0, 'PFCV damping ratio')
    K_sp: float = param(315 * BAR, 'Pa', 1e5, 1e9,
                        'PPRV setting at full command (rated 315 bar)')
    omega_m: float = param(2 * math.pi * 15.0, 'rad/s', 1.0, 1e4,
                           'PPRV natural frequency (15 Hz)')
    zeta_m: float = param(0.7, '1', 0.05, 5.0, 'PPRV damping ratio')
    K_r: float = param(20.0 * LPM / (10 * BAR), 'm^3/(s*Pa)', 1e-14, 1e-6,
                       'PPRV relief flow gain (rated flow at 10 bar override)')
    P_rated: float = param(350 * BAR, 'Pa', 1e5, 1e9,
                           'thrust cylinder rated pressure (350 bar, above the PPRV rating)')
    P_init: float = param(0.0, 'Pa', 0.0, 1e9, 'initial chamber pressure (gauge)')
    stroke_init: float = param(-1.0, 'm', -1.0, 10.0,
                               "initial stroke; -1 = the scenario's (single zone 1.2 m, "
                               'mid-stroke; shield 0.1 m, start of a ring)')
    substeps: float = param(1, '1', 1, 1000,
                            'integrator substeps per control period (integer)')

    def __post_init__(self) -> None:
        validate(self, 'plant.')
        if self.stroke_init > self.s_max:
            raise InputError(f'plant.stroke_init = {self.stroke_init:g} m is beyond the stroke '
                             f'plant.s_max = {self.s_max:g} m; allowed: -1 (the scenario\'s) '
                             f'or 0 .. {self.s_max:g}')
        if -1.0 < self.stroke_init < 0.0:
            raise InputError(f'plant.stroke_init = {self.stroke_init:g} m; allowed: -1 (the '
                             f"scenario's) or 0 .. {self.s_max:g}")
        if self.substeps != int(self.substeps):
            raise InputError(f'plant.substeps = {self.substeps:g} must be a whole number; '
                             'allowed: 1 .. 1000')
        check_ratings(self)

    def nominal(self, overrides: Mapping[str, float]) -> ZoneParams:
        """The controllers' model of this plant: these values with ``--set nominal.<name>``
        overrides; errors name ``nominal.<name>``."""
        for name in overrides:
            if name in NOT_NOMINAL:
                raise InputError(f'nominal.{name}: the plant\'s initial state or integrator, '
                                 f'not part of the controllers\' model (set plant.{name})')
        try:
            return with_overrides(self, overrides, 'nominal.')
        except InputError as exc:  # the dataclass's own checks say plant.<name>
            raise InputError(str(exc).replace('plant.', 'nominal.')) from None

    def initial_stroke(self, scenario_default: float) -> float:
        """The initial stroke, m: ``stroke_init``, or the scenario's when it is -1."""
        return scenario_default if self.stroke_init < 0.0 else self.stroke_init

    def volume(self, stroke: float) -> float:
        """Chamber volume V = V_dead + A s, m^3 (seed 000 eq. 3)."""
        return self.V_dead + self.A * stroke

    def load_pressure(self, v: float, a: float, b: float, delta_f: float = 0.0) -> float:
        """Steady-state chamber pressure (Pa) at speed v: P = (F_f + a v + b + dF) / A."""
        return (self.F_f + a * v + b + delta_f) / self.A

    def steady_flow(self, v: float, a: float, b: float) -> float:
        """Steady PFCV flow (m^3/s) at speed v, relief closed: q1 = A v + Ctp P (eq. 3)."""
        return self.A * v + self.Ctp * self.load_pressure(v, a, b)


NOT_NOMINAL = ('P_init', 'stroke_init', 'substeps')
"""ZoneParams fields no controller models (the plant's initial state, its integrator): not
``nominal.*`` parameters (refused, and not listed)."""


def overshoot(zeta: float) -> float:
    """Peak overshoot of a second-order step response, fraction of the step (0 if zeta >= 1)."""
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2)) if zeta < 1.0 else 0.0


def _zeta_for(os_max: float) -> float:
    """The smallest damping ratio whose step overshoot is at most ``os_max`` (> 0)."""
    if os_max <= 0.0:
        return 1.0
    ln = math.log(os_max)
    return -ln / math.sqrt(math.pi**2 + ln**2)


def check_ratings(p: ZoneParams) -> None:
    """Cross-parameter ratings (docs/MODEL.md, "Ratings"), each an :class:`InputError`.

    The relief must hold the chamber below the cylinder's rating P_rated even at its peak: a
    full PPRV step overshoots K_sp by overshoot(zeta_m), and the relief passes the PFCV's
    peak flow K_sv (1 + overshoot(zeta_n)) only at K_sv (1 + overshoot(zeta_n)) / K_r above
    its setting. The initial pressure must be within that rating too.
    """
    os_m, os_n = overshoot(p.zeta_m), overshoot(p.zeta_n)
    setting = p.K_sp * (1.0 + os_m)
    override = p.K_sv * (1.0 + os_n) / p.K_r
    rated = p.P_rated
    if p.K_sp > rated:
        raise InputError(f'plant.K_sp = {p.K_sp / BAR:g} bar is above the cylinder rating '
                         f'plant.P_rated = {rated / BAR:g} bar; allowed: K_sp <= P_rated')
    if setting + override > rated:
        where = (f'the PPRV setting {p.K_sp / BAR:g} bar overshoots {100 * os_m:.0f} % at '
                 f'zeta_m = {p.zeta_m:g} and the relief passes the PFCV\'s peak flow '
                 f'{override / BAR:.4g} bar above it: {(setting + override) / BAR:.5g} bar, '
                 f'above the cylinder rating plant.P_rated = {rated / BAR:g} bar')
        if override >= rated - p.K_sp:
            k_sv = (rated - setting) * p.K_r / (1.0 + os_n)
            allowed = (f'plant.K_sv <= {k_sv:.3g} m^3/s with plant.K_r = {p.K_r:g} m^3/(s*Pa)'
                       if k_sv > 0 else 'a higher plant.P_rated or plant.zeta_m')
            raise InputError(f'plant.K_sv = {p.K_sv:g} m^3/s: {where}; allowed: {allowed}')
        zeta = _zeta_for((rated - override) / p.K_sp - 1.0)
        raise InputError(f'plant.zeta_m = {p.zeta_m:g}: {where}; allowed: zeta_m >= '
                         f'{math.ceil(zeta * 1000) / 1000:g} (or a higher plant.P_rated)')
    if p.P_init > min(rated, p.K_sp + p.K_sv / p.K_r):
        limit = min(rated, p.K_sp + p.K_sv / p.K_r)
        raise InputError(f'plant.P_init = {p.P_init / BAR:g} bar is above the relief and '
                         f'cylinder ratings; allowed: 0 .. {limit / BAR:.5g} bar '
                         '(plant.P_rated, plant.K_sp + plant.K_sv/plant.K_r)')


def check_period(p: ZoneParams, h: float, stroke: float) -> None:
    """The control period h (s) against the plant's time constants at the initial stroke
    (m), an :class:`InputError` naming the slowest-enough one otherwise.

    A discrete controller holds its command for h: a mode whose time constant is shorter
    than h completes its response between two samples, so the controller can neither see nor
    damp it and a continuous-time design (every controller here) no longer describes the
    loop. The modes the zone loops act through: the PFCV (1/omega_n), the PPRV (1/omega_m)
    and the chamber with the relief open, V/(E K_r) with V = V_dead + A s.
    """
    volume = p.volume(p.initial_stroke(stroke))
    modes = ((1.0 / p.omega_n, 'the PFCV time constant 1/plant.omega_n'),
             (1.0 / p.omega_m, 'the PPRV time constant 1/plant.omega_m'),
             (volume / (p.E * p.K_r), 'the chamber time constant with the relief open, '
              '(plant.V_dead + plant.A s)/(plant.E plant.K_r)'))
    tau, what = min(modes)
    if h > tau:
        raise InputError(f'run.control_period = {h:g} s is longer than {what} = {tau:.3g} s: '
                         'the controller could neither see nor damp that mode between two '
                         f'samples; allowed: run.control_period <= {tau:.3g} s')
