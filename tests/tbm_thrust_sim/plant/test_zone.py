"""The single-zone bench against the full model (piston mass M) integrated by Radau, analytic
steady states, the volume balance and the sampled load step.

The plant takes the piston's force balance in its quasi-static limit (M/a = 0.29 ms), so it
differs from the full model by O(M/a |dP/dt|) besides its integration error. Stated bounds
(h = 1 ms, stroke 1.2 m, docs/MODEL.md):
- moving, relief closed, flow steps +-50 % (smooth): |dP| < 5e-4 bar, |dv| < 2e-4 mm/s
  (measured 2.0e-4 bar, 5.5e-5 mm/s; with M/100 they drop to 6e-6 bar, 6e-7 mm/s: the
  difference is the omitted inertia, not the integrator);
- across break-away, relief opening and a 1 Hz load disturbance: |dP| < 3e-3 bar, |dv| <
  1e-3 mm/s (measured 1.2e-3 bar, 4.0e-4 mm/s), 1e-4 bar at the end.
- a 30 kN load step sampled every control period: within 2 % of the full model at every
  sample (measured 1.4 % at the first sample: the full model has done 1 - exp(-h a/M) =
  97 % of the dip) and monotone afterwards (no zig-zag).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tbm_thrust_control.metrics import trapezoid
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.plant.reference import simulate_reference, state_vector
from tbm_thrust_sim.plant.zone import Ground, ZoneModel, ZoneState, initial_state

H = 1e-3
BAR = 1e5
MM_S = 1e-3


def moving_state(p: ZoneParams, g: Ground, v: float, P1: float) -> tuple[ZoneState, float]:
    """Steady state at speed v with the relief set to P1 (closed), and its PFCV command."""
    P = p.load_pressure(v, g.a, g.b)
    q1 = p.steady_flow(v, g.a, g.b)
    u1 = q1 / p.K_sv
    x = ZoneState.of(q1=q1, q1d=0.0, P1=P1, P1d=0.0, P=P, v=v, stroke=1.2, u1=u1,
                     u2=P1 / p.K_sp)
    return x, u1


def run(model: ZoneModel, x: ZoneState, commands: list[tuple[float, float]],
        g: Ground) -> np.ndarray:
    out = []
    for n, (u1, u2) in enumerate(commands):
        x = model.step(x, u1, u2, g, n * H)
        out.append(state_vector(x))
    return np.array(out)


def test_smooth_regime_matches_radau() -> None:
    p, g = ZoneParams(), Ground()
    x, u1 = moving_state(p, g, 0.5 * MM_S, 64 * BAR)
    cmds = [(u1 * (1.5 if n < 1000 else 0.8), 64 * BAR / p.K_sp) for n in range(2000)]
    ref = simulate_reference(p, x, cmds, g, H)
    ours = run(ZoneModel(p, H), x, cmds, g)
    assert np.max(np.abs(ours[:, 4] - ref[:, 4])) < 5e-4 * BAR
    assert np.max(np.abs(ours[:, 5] - ref[:, 5])) < 2e-4 * MM_S
    assert np.max(np.abs(ours[:, 6] - ref[:, 6])) < 1e-7


def test_startup_relief_and_disturbance_match_radau() -> None:
    p = ZoneParams()
    g = Ground(df_amplitude=10e3, df_frequency=1.0)
    cmds = [(0.3 if n < 1500 else 0.2, 0.5 if n < 800 else 60 * BAR / p.K_sp)
            for n in range(3000)]
    x0 = initial_state(p)
    ref = simulate_reference(p, x0, cmds, g, H)
    ours = run(ZoneModel(p, H), x0, cmds, g)
    assert ref[-1, 4] > ref[-1, 2]  # the relief is open at the end: both regimes are covered
    assert ref[0, 5] == 0.0
    assert ref[-1, 5] > 0.0
    assert np.max(np.abs(ours[:, 4] - ref[:, 4])) < 3e-3 * BAR
    assert np.max(np.abs(ours[:, 5] - ref[:, 5])) < 1e-3 * MM_S
    assert np.abs(ours[-1] - ref[-1])[4] < 1e-4 * BAR


def test_load_step_sampled_every_period_tracks_radau_without_zigzag() -> None:
    """100 -> 130 kN at 0.5 mm/s with the commands held: the dip of db/a = 0.15 mm/s."""
    p, g0 = ZoneParams(), Ground()
    g1 = Ground(b=130e3)
    x, u1 = moving_state(p, g0, 0.5 * MM_S, 70 * BAR)
    cmds = [(u1, 70 * BAR / p.K_sp)] * 300
    ref = simulate_reference(p, x, cmds, g1, H)
    ours = run(ZoneModel(p, H), x, cmds, g1)
    rel = np.abs(ours[:, 5] - ref[:, 5]) / np.abs(ref[:, 5])
    assert np.max(rel) < 0.02
    assert ours[0, 5] == pytest.approx(0.5 * MM_S - 30e3 / g1.a, rel=1e-3)  # the dip db/a
    assert np.all(np.diff(ours[:, 5]) > 0.0)  # recovers monotonically: no zig-zag


def test_analytic_steady_state() -> None:
    """Constant command: P = (a v + b)/A and q1 = A v + Ctp P (relief closed, eq. 3)."""
    p, g = ZoneParams(), Ground(a=2e8, b=130e3)
    u1 = 0.25
    q1 = u1 * p.K_sv
    # q1 = A v + Ctp (a v + b)/A  ->  v = (q1 - Ctp b/A) / (A + Ctp a/A)
    v_expected = (q1 - p.Ctp * g.b / p.A) / (p.A + p.Ctp * g.a / p.A)
    model = ZoneModel(p, 5e-3)
    x = initial_state(p)
    for n in range(int(60 / 5e-3)):  # 60 s: ~30 time constants of the chamber pole
        x = model.step(x, u1, 1.0, g, n * 5e-3)
    assert float(x.v) == pytest.approx(v_expected, rel=1e-9)
    assert float(x.P) == pytest.approx((g.a * v_expected + g.b) / p.A, rel=1e-9)
    y = model.outputs(x, g, 60.0)
    assert float(y.pfcv_flow) == pytest.approx(p.A * float(x.v) + p.Ctp * float(x.P), rel=1e-9)
    assert float(y.pprv_flow) == 0.0


def test_volume_balance() -> None:
    """int (q1 - q2 - Ctp P) dt = A dstroke + int (V/E) dP, relief opening included."""
    p = ZoneParams()
    g = Ground(df_amplitude=10e3, df_frequency=1.0)
    model = ZoneModel(p, H)
    x = initial_state(p)
    t, q_net, P, s = [], [], [], []
    for n in range(4000):
        y = model.outputs(x, g, n * H)
        t.append(n * H)
        q_net.append(float(y.pfcv_flow - y.pprv_flow - p.Ctp * y.pressure))
        P.append(float(x.P))
        s.append(float(x.stroke))
        x = model.step(x, 0.4, 0.25 if n < 2000 else 0.15, g, n * H)
    t_a, q_a, P_a, s_a = map(np.array, (t, q_net, P, s))
    lhs = trapezoid(q_a, t_a)
    V = p.V_dead + p.A * s_a
    rhs = p.A * (s_a[-1] - s_a[0]) + trapezoid(V / p.E, P_a)
    assert np.max(q_a) > 0
    assert lhs > 0
    assert abs(lhs - rhs) < 1e-4 * trapezoid(np.abs(q_a), t_a)


def test_batch_equals_single_runs() -> None:
    p, g = ZoneParams(), Ground()
    model = ZoneModel(p, H)
    u1 = np.array([0.1, 0.3, 0.6])
    xb = initial_state(p, batch=3)
    singles = [initial_state(p) for _ in range(3)]
    for n in range(1500):
        xb = model.step(xb, u1, 0.3, g, n * H)
        singles = [model.step(xs, float(u), 0.3, g, n * H)
                   for xs, u in zip(singles, u1, strict=True)]
    for i, xs in enumerate(singles):
        assert float(xb.P[i]) == pytest.approx(float(xs.P), rel=1e-12)
        assert float(xb.v[i]) == pytest.approx(float(xs.v), rel=1e-12, abs=1e-18)


def test_non_finite_command_is_held_and_counted() -> None:
    p, g = ZoneParams(), Ground()
    model = ZoneModel(p, H)
    x = model.step(initial_state(p), 0.3, 0.3, g, 0.0)
    x2 = model.step(x, float('nan'), 0.5, g, H)
    assert int(x2.rejected) == 1
    assert float(x2.u1) == 0.3
    assert float(x2.u2) == 0.3
    assert np.all(np.isfinite(state_vector(x2)))


def test_substeps_converge_to_the_quasi_static_limit() -> None:
    """Against the full model with a 1000x lighter piston (its quasi-static limit), more
    substeps give a smaller error: the integrator converges to the model it integrates."""
    p, g = ZoneParams(), Ground(df_amplitude=10e3, df_frequency=1.0)
    x, u1 = moving_state(p, g, 0.5 * MM_S, 70 * BAR)
    cmds = [(u1 * 1.4, 70 * BAR / p.K_sp)] * 500
    ref = simulate_reference(dataclasses.replace(p, M=p.M / 1000), x, cmds, g, H)
    errs = [np.max(np.abs(run(ZoneModel(dataclasses.replace(p, substeps=k), H), x, cmds, g)[
        :, 4] - ref[:, 4])) for k in (1, 4)]
    assert errs[1] < 0.5 * errs[0]


@pytest.mark.parametrize(('field', 'value'), [("V_dead", -1.0), ('E', float('nan')),
                                              ('zeta_n', 0.0), ('substeps', 2.5)])
def test_bad_parameters_name_the_field(field: str, value: float) -> None:
    with pytest.raises(InputError, match=f'plant.{field}'):
        dataclasses.replace(ZoneParams(), **{field: value})


def test_bad_control_period() -> None:
    with pytest.raises(ValueError, match='control period'):
        ZoneModel(ZoneParams(), 0.0)
