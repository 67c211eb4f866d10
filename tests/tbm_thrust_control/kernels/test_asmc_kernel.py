"""The ASMC kernel (kernels/asmc_kernel.py) is the whole law: driven from a compiled loop on the
inputs an AsmcController saw in a closed loop, it gives the class's commands and state bit for
bit (the wrapper does no arithmetic of its own), and it compiles in nopython mode and is cached.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from tbm_thrust_control.base import ZoneCommandData, ZoneEstimate, ZoneSetpointData
from tbm_thrust_control.kernels import asmc_kernel as ak
from tbm_thrust_control.laws.asmc import (
    LPM,
    AsmcController,
    AsmcParams,
    Nominal,
    initial_state,
    pack_config,
)

DT = 1e-3
PLANT = {'A': math.pi / 4 * 0.2**2, 'M': 58_750.0, 'E': 1.7e9, 'V_dead': 0.04,
         'Ctp': 0.4 * LPM / 1e6, 'K_sv': 20 * LPM, 'omega_n': 2 * math.pi * 10,
         'zeta_n': 0.7, 'K_sp': 315e5, 'omega_m': 2 * math.pi * 15, 'zeta_m': 0.7}
FIELDS = [f.name for f in dataclasses.fields(ZoneEstimate)]


@njit(cache=True)
def kernel_loop(cfg: np.ndarray, st: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """asmc_step over rows (v_set, p_set, the 8 ZoneEstimate fields): (u1, u2, saturated)."""
    out = np.empty((inputs.shape[0], 3))
    for k in range(inputs.shape[0]):
        x = inputs[k]
        u1, u2 = ak.asmc_step(cfg, st, x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8],
                              x[9])
        out[k, 0], out[k, 1], out[k, 2] = u1, u2, st[ak.S_SATURATED]
    return out


@njit(cache=True)
def scaled_laws(cfg: np.ndarray, st: np.ndarray, v_set: float, x1: float, x2: float,
                x3: float, x4: float, P1: float, stroke: float, q2: float, p_set: float,
                x5: float, x6: float) -> tuple[float, float, bool]:
    """Both laws through their scaled entry points, as a compiled caller would run them."""
    u1, sat1 = ak.asmc_speed(cfg, st, v_set, x1, x2, x3, x4, P1, stroke, q2)
    u2, sat2 = ak.asmc_pressure(cfg, st, p_set, x5, x6)
    return u1, u2, sat1 or sat2


def closed_loop(ctrl: AsmcController, steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The class on a crude nominal zone (Euler, noisy estimate, set-point steps): the rows of
    inputs it was given and its (u1, u2, saturated) outputs."""
    rng = np.random.default_rng(seed)
    p = PLANT
    d = p['A'] * 63.66e5
    v, P, q1d, P1, P1d, s = 0.45e-3, 63.66e5, 0.0, 64e5, 0.0, 0.1
    q1 = p['A'] * v + p['Ctp'] * P
    rows, outs = [], []
    for k in range(steps):
        sp = ZoneSetpointData(speed=(0.5e-3 if k < steps // 2 else 3e-3),
                              pressure=(64e5 if k < steps // 3 else 150e5))
        noise = rng.normal(0.0, 1.0, 4)
        y = ZoneEstimate(pressure=P + 2e3 * noise[0], speed=v + 1e-6 * noise[1], stroke=s,
                         pfcv_flow=q1 + 1e-6 * noise[2], pprv_flow=max(0.0, 1e-6 * noise[3]),
                         pprv_pressure=P1, pfcv_flow_rate=q1d, pprv_pressure_rate=P1d)
        cmd = ctrl.update(k * DT, sp, y)
        rows.append([sp.speed, sp.pressure, *(getattr(y, f) for f in FIELDS)])
        outs.append([cmd.pfcv_input, cmd.pprv_input, float(ctrl.saturated)])
        h = DT / 10
        for _ in range(10):
            g1 = p['E'] / (p['V_dead'] + p['A'] * s)
            wn, wm = p['omega_n'], p['omega_m']
            dv = (p['A'] * P - d) / p['M']
            dP = g1 * (q1 - p['A'] * v - p['Ctp'] * P)
            dq1d = wn**2 * (p['K_sv'] * cmd.pfcv_input - q1) - 2 * p['zeta_n'] * wn * q1d
            dP1d = wm**2 * (p['K_sp'] * cmd.pprv_input - P1) - 2 * p['zeta_m'] * wm * P1d
            v, P, q1, q1d = v + h * dv, P + h * dP, q1 + h * q1d, q1d + h * dq1d
            P1, P1d, s = P1 + h * P1d, P1d + h * dP1d, s + h * v
            P = min(P, P1)  # the relief caps the chamber pressure
    return np.array(rows), np.array(outs)


NOMINAL_GAINS = {'kappa': 0.2, 'h1': 2.0, 'lambda_f': 200.0, 'h2': 10.0}
ADAPTIVE = {**{f'lambda_{i}': 0.5 for i in range(1, 5)},
            **{f'lambda_{i}': 50.0 for i in range(5, 9)}}


@pytest.mark.parametrize('overrides', [
    {},
    {**NOMINAL_GAINS, **ADAPTIVE, 'include_q2': 1.0},
    {**NOMINAL_GAINS, **ADAPTIVE, 'tau_f': 0.01, 'estimate_box': 1.05, 'omega_ref': 40.0,
     'omega_ref_p': 100.0},
], ids=['default', 'adaptive-q2', 'adaptive-projected'])
def test_compiled_loop_gives_the_class_bits(overrides: dict[str, float]) -> None:
    params = dataclasses.replace(AsmcParams(), **overrides)
    nominal = Nominal.from_plant(PLANT)
    ctrl = AsmcController(params, DT, nominal)
    rows, outs = closed_loop(ctrl, 1500, seed=7)
    assert 0.0 < outs[:, 2].mean() < 1.0  # saturated and unsaturated steps both visited
    cfg = pack_config(params, DT, nominal, params.omega_ref_p)
    st = initial_state(cfg)
    got = kernel_loop(cfg, st, rows)
    np.testing.assert_array_equal(got.view(np.int64), outs.view(np.int64))
    np.testing.assert_array_equal(st.view(np.int64), ctrl.st.view(np.int64))
    assert ctrl.d_hat == st[ak.S_D_HAT]
    assert ctrl.errors == tuple(st[ak.S_ERRORS:ak.S_ERRORS + 6])
    if overrides.get('lambda_1'):  # the adaptation laws moved the estimates
        assert ctrl.tau_hat[:4] != list(ctrl.tau_nominal[:4])
    if 'estimate_box' in overrides:  # ... and the projection held one at its bound
        assert ctrl.tau_hat[4:] != list(ctrl.tau_nominal[4:])
        assert 0.5 in np.abs(ctrl.tau_hat)


def test_scaled_entry_points_are_the_step() -> None:
    """asmc_speed + asmc_pressure from a compiled caller on scaled values = the class's
    update (its SI edge: /1e-3, /1e6, /(1e-3/60))."""
    params = dataclasses.replace(AsmcParams(), **ADAPTIVE)
    nominal = Nominal.from_plant(PLANT)
    ctrl = AsmcController(params, DT, nominal)
    rows, outs = closed_loop(ctrl, 400, seed=3)
    st = initial_state(ctrl.cfg)
    for row, out in zip(rows, outs, strict=True):
        v_set, p_set, P, v, s, q1, q2, P1, q1d, P1d = row
        u1, u2, sat = scaled_laws(ctrl.cfg, st, v_set / 1e-3, v / 1e-3, P / 1e6, q1 / LPM,
                                  q1d / LPM, P1 / 1e6, s, q2 / LPM, p_set / 1e6, P1 / 1e6,
                                  P1d / 1e6)
        assert (u1, u2, float(sat)) == tuple(out)


def test_initialize_keeps_the_arrays() -> None:
    """The hand-over's probes restore st in place: a compiled loop holding the arrays stays
    on the controller's state."""
    ctrl = AsmcController(AsmcParams(), DT, Nominal.from_plant(PLANT))
    st = ctrl.st
    y = ZoneEstimate(pressure=63.7e5, speed=0.5e-3, stroke=0.2, pfcv_flow=3.5 * LPM,
                     pprv_flow=0.0, pprv_pressure=64e5)
    sp = ZoneSetpointData(speed=0.5e-3, pressure=64e5)
    ctrl.initialize(0.0, sp, y, ZoneCommandData(pfcv_input=0.3, pprv_input=0.4))
    assert ctrl.st is st
    assert ctrl.ref_v.st is st
    assert ctrl.d_hat is not None
    assert ctrl.ref_v.r is not None
    # the law at the hand-over estimate continues from the applied PFCV command
    assert ctrl.update(DT, sp, y).pfcv_input == pytest.approx(0.3, abs=0.05)


CACHE_PROBE = textwrap.dedent('''
    import numpy as np
    from numba import njit
    from tbm_thrust_control.kernels import asmc_kernel as ak

    @njit
    def caller(cfg, st):
        return ak.asmc_step(cfg, st, 5e-4, 6.4e6, 6.3e6, 5e-4, 0.1, 6e-5, 0.0, 6.4e6, 0.0, 0.0)

    cfg = np.ones(ak.CFG_SIZE)
    print(caller(cfg, np.zeros(ak.ST_SIZE)))
    print(sum(ak.asmc_step.stats.cache_hits.values()),
          sum(ak.asmc_step.stats.cache_misses.values()), len(ak.asmc_step.nopython_signatures))
''')


def test_kernel_compiles_in_nopython_mode_and_is_cached(tmp_path: Path) -> None:
    """From njit code, with a fresh cache: compiled (a miss) and written; a second process
    loads it from the cache (a hit, nothing compiled)."""
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)}
    runs = [subprocess.run([sys.executable, '-c', CACHE_PROBE], env=env, check=True,
                           capture_output=True, text=True).stdout.split('\n')
            for _ in range(2)]
    first, second = ([int(x) for x in r[1].split()] for r in runs)
    assert first == [0, first[1], 1]  # no hit, compiled once (first[1] misses) ...
    assert first[1] >= 1
    assert second == [second[0], 0, 1]  # ... then loaded: hits, no miss
    assert second[0] >= 1
    assert runs[0][0] == runs[1][0]
    assert any(p.name.startswith('asmc_kernel.asmc_step') for p in tmp_path.rglob('*.nbi'))
