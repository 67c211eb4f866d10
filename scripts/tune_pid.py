#!/usr/bin/env python3
"""Tune the PID baselines of seed 000's comparison and record the result.

    .venv/bin/python scripts/tune_pid.py itae        # `pid`: ITAE minimised (Nelder-Mead)
    .venv/bin/python scripts/tune_pid.py paper-like  # `pid-paper`: match the paper's PID

Both search log10 of (speed_kp, speed_ki, pressure_kp, pressure_ki) with scipy's Nelder-Mead,
under the same valve limits ([0, 1] commands) and the default plant, at the 1 ms control
period. ITAE: sum over the three scenarios (segments compressed to 20 s) of
int (t - t_seg) (|v - v_set| / v_set + |P1 - P_set| / P_set) dt, the worse of the nominal
plant and a perturbed one (valves 30 % slower, 50 % more oil volume), so that the optimum
stays stable when the plant is off its nominal values (a nominal-only search ran into
unstable gain sets next to its path). Paper-like: `pid-paper` measures the chamber pressure
(pressure_feedback = 1), like the paper's pressure sensor; squared relative misfit to
seed 000 §4.1's PID description (initial overshoot 0.13 mm/s and 10 bar, settling ~15 s;
speed-step overshoot 0.08 mm/s and 5 bar, settling ~15 s).
The result goes to docs/tuning/<mode>.json; copy the gains into tbm_thrust_control/laws/pid.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from tbm_thrust_control.laws.pid import PAPER_LIKE, PidParams
from tbm_thrust_control.metrics import trapezoid
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.analysis.bag_analysis import analyze_zone
from tbm_thrust_sim.analysis.trace import Trace
from tbm_thrust_sim.running import zone_runner as runner
from tbm_thrust_sim.scenarios import catalog as scenarios

NAMES = ('speed_kp', 'speed_ki', 'pressure_kp', 'pressure_ki')
ROOT = Path(__file__).resolve().parent.parent


PERTURBED = {'omega_n': 0.7, 'omega_m': 0.7}
"""Robustness case of the ITAE tuning: valves 30 % slower and 50 % more oil volume at the
bench's mid-stroke (V_dead raised so that V_dead + A 1.2 m grows by half)."""
MORE_OIL = 1.5


def simulate(name: str, gains: dict[str, float], scenario: scenarios.Scenario,
             plant: ZoneParams | None = None) -> Trace:
    plant = plant or ZoneParams()
    run = runner.RunParams()
    ctrl = runner.build_controller(name, gains, plant, run)
    trace = Trace()
    runner.simulate(scenario, ctrl, plant, run, trace)
    return trace


def itae(gains: dict[str, float]) -> float:
    """Worst of the nominal and the perturbed plant (no tuning on the edge of instability)."""
    nominal = ZoneParams()
    v_mid = nominal.volume(1.2)
    perturbed = dataclasses.replace(nominal, V_dead=MORE_OIL * v_mid - nominal.A * 1.2,
                                    **{k: getattr(nominal, k) * f
                                       for k, f in PERTURBED.items()})
    return max(itae_on(gains, nominal), itae_on(gains, perturbed))


def itae_on(gains: dict[str, float], plant: ZoneParams) -> float:
    total = 0.0
    for key in ('speed-regulation', 'load-step', 'load-disturbance'):
        scen = scenarios.compressed(scenarios.get(key), 20.0)
        z = simulate('pid', gains, scen, plant).record()
        starts = np.array([s.t_start for s in scen.segments])
        t_rel = z.t - starts[np.searchsorted(starts, z.t + 1e-9, side='right') - 1]
        err = (np.abs(z.speed - z.speed_sp) / z.speed_sp
               + np.abs(z.pprv_pressure - z.pressure_sp) / z.pressure_sp)
        total += float(trapezoid(t_rel * err, z.t))
    return total


PAPER = {'os_v0': 0.13e-3, 'os_p0': 10e5, 'ts0': 15.0, 'os_v1': 0.08e-3, 'os_p1': 5e5,
         'ts1': 15.0}


def paper_metrics(gains: dict[str, float]) -> dict[str, float]:
    z = simulate('pid-paper', gains, scenarios.get('speed-regulation')).record()
    m = analyze_zone(z)
    v, p = m['speed'], m['pressure']
    return {'os_v0': v[0]['overshoot'], 'os_p0': p[0]['overshoot'],
            'ts0': v[0]['settling_time'] or 50.0, 'os_v1': v[1]['overshoot'],
            'os_p1': p[1]['overshoot'], 'ts1': v[1]['settling_time'] or 50.0}


def paper_misfit(gains: dict[str, float]) -> float:
    m = paper_metrics(gains)
    return sum(((m[k] - PAPER[k]) / PAPER[k]) ** 2 for k in PAPER)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('mode', choices=['itae', 'paper-like'])
    parser.add_argument('--maxfev', type=int, default=120)
    parser.add_argument('--start', type=float, nargs=4, metavar=NAMES,
                        help='initial gains (default: the current defaults)')
    args = parser.parse_args()
    start = PidParams() if args.mode == 'itae' else PAPER_LIKE
    if args.start:
        start = dataclasses.replace(start, **dict(zip(NAMES, args.start, strict=True)))
    cost = itae if args.mode == 'itae' else paper_misfit
    fixed = {} if args.mode == 'itae' else {'pressure_feedback': 1.0}
    x0 = np.log10([getattr(start, n) for n in NAMES])
    evals: list[tuple[float, list[float]]] = []
    t0 = time.monotonic()

    def objective(x: np.ndarray) -> float:
        gains = dict(zip(NAMES, (float(g) for g in 10.0 ** x), strict=True))
        gains.update(fixed)
        try:
            j = cost(gains)
        except Exception as exc:  # an invalid gain set (out of range): penalise, go on
            print(f'  rejected {gains}: {exc}', file=sys.stderr)
            return 1e9
        evals.append((j, list(gains.values())))
        print(f'  eval {len(evals):3d}  J = {j:.5g}  ' + '  '.join(
            f'{n}={g:.4g}' for n, g in gains.items()), file=sys.stderr)
        return j

    res = minimize(objective, x0, method='Nelder-Mead',
                   options={'maxfev': args.maxfev, 'xatol': 0.01, 'fatol': 1e-4})
    best = dict(zip(NAMES, (float(g) for g in 10.0 ** res.x), strict=True))
    best.update(fixed)
    out = {'mode': args.mode, 'objective': cost.__name__, 'start': dict(zip(
        NAMES, (float(g) for g in 10.0 ** x0), strict=True)), 'best': best,
        'cost': float(res.fun), 'evaluations': len(evals),
        'wall_time_s': round(time.monotonic() - t0, 1), 'message': str(res.message),
        'settings': {'method': 'Nelder-Mead in log10(gain)', 'control_period_s': 1e-3,
                     'valve_limits': [0.0, 1.0], 'plant': 'ZoneParams() defaults',
                     'robustness_case': PERTURBED if args.mode == 'itae' else None}}
    if args.mode == 'paper-like':
        out['metrics'] = paper_metrics(best)
        out['paper'] = PAPER
    target = ROOT / 'docs' / 'tuning' / f'{args.mode}.json'
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(out, indent=2) + '\n')
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
