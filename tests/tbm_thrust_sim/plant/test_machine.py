"""The coupled machine (four zones, one rigid shield) against the full model in Radau, its
invariants and its special cases.

Stated bounds (h = 1 ms, docs/MODEL.md "The machine"; measured values in brackets). The plant
omits the axial inertia (quasi-static, M/sum a = 0.29 ms), the reference keeps it:
- start from rest, a 30 kN load step on the bottom sector, reliefs opening: |dP| < 0.03 bar
  (1.1e-2), |dx'| < 3e-3 mm/s (1.2e-3), |d theta|, |d psi| < 2e-4 mm/m (5.4e-5), |dx| < 1e-6 m
  (1.4e-7); from 0.2 s after the step: |dP| < 5e-3 bar (1.4e-3), |dx'| < 3e-4 mm/s (8.5e-5);
- across a stroke end (the top jack leaves the ring, then bears on it and leaves again as the
  shield pitches: contact is decided per step, the reference finds each instant): |dx| < 3e-5 m
  (7e-6), |d theta| < 0.1 mm/m (0.027), |dP| < 2 bar (0.6) at the samples next to a contact
  change, and the pressures agree within 0.5 bar at the end.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tbm_thrust_control.metrics import trapezoid
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.api import run_scenario
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.machine import MachineModel, event_names
from tbm_thrust_sim.plant.reference import machine_vector, simulate_machine_reference
from tbm_thrust_sim.plant.shield import ShieldModel
from tbm_thrust_sim.plant.zone import Ground, ZoneModel, initial_state

H = 1e-3
BAR = 1e5
MM = 1e-3
P_IDX = [4, 9, 14, 19]
X, XD, TH, OM, PS, OMP = range(20, 26)
G0 = (Ground(),) * 4
G_STEP = (Ground(), Ground(), Ground(b=130e3), Ground())


def run_open_loop(sm: ShieldModel, x: object, n: int, grounds: object, u1: list[float],
                  u2: list[float], t0: float = 0.0) -> tuple[object, np.ndarray]:
    rows = []
    for k in range(n):
        gr = grounds(t0 + k * H) if callable(grounds) else grounds
        x = sm.step(x, u1, u2, gr, t0 + k * H)  # type: ignore[arg-type]
        rows.append(machine_vector(x.machine))  # type: ignore[attr-defined]
    return x, np.array(rows)


@pytest.fixture(scope='module')
def load_step_case() -> tuple[np.ndarray, np.ndarray]:
    """0.8 s from rest (reliefs opening), then 0.7 s after a 30 kN step on the bottom."""
    att = AttitudeParams()
    sm = ShieldModel(ZoneParams(), att, H, uncertain=True, stroke_init=0.1,
                     initial_attitude=(0.01, 0.012))
    x0 = sm.initial_state()
    u1, u2 = [0.32] * 4, [0.21] * 4
    start = x0.machine.copy()
    x, ours_a = run_open_loop(sm, x0, 800, G0, u1, u2)
    _, ours_b = run_open_loop(sm, x, 700, G_STEP, u1, u2, t0=0.8)
    ref_a = simulate_machine_reference(sm.machine, start, [(u1, u2)] * 800, G0, att.m0)
    mid = dataclasses.replace(start, Z=ref_a[-1, :20].reshape(4, 5).copy(),
                              S=ref_a[-1, 20:].copy())
    ref_b = simulate_machine_reference(sm.machine, mid, [(u1, u2)] * 700, G_STEP, att.m0,
                                       t_start=0.8)
    return np.vstack([ours_a, ours_b]), np.vstack([ref_a, ref_b])


def test_load_step_and_reliefs_match_the_full_model(
        load_step_case: tuple[np.ndarray, np.ndarray]) -> None:
    ours, ref = load_step_case
    opened = ref[:, P_IDX] > ref[:, [2, 7, 12, 17]]
    assert np.all(opened.any(axis=0))  # every relief opened during the run
    assert not np.all(opened[-1])  # and one closed again as the shield pitched
    assert ref[-1, XD] > 0.0
    assert np.max(np.abs(ours[:, P_IDX] - ref[:, P_IDX])) < 0.03 * BAR
    assert np.max(np.abs(ours[:, XD] - ref[:, XD])) < 3e-3 * MM
    assert np.max(np.abs(ours[:, [TH, PS]] - ref[:, [TH, PS]])) < 2e-4 * 1e-3  # 2e-4 mm/m
    assert np.max(np.abs(ours[:, X] - ref[:, X])) < 1e-6
    late = np.arange(len(ours)) >= 1000
    assert np.max(np.abs(ours[late][:, P_IDX] - ref[late][:, P_IDX])) < 5e-3 * BAR
    assert np.max(np.abs(ours[late, XD] - ref[late, XD])) < 3e-4 * MM


def test_load_step_sampled_every_period_within_two_percent() -> None:
    """All four sectors +30 kN at once, commands held: x' dips by 4 db / sum a and
    recovers; every sample within 2 % of the full model, monotone (no zig-zag)."""
    att = AttitudeParams(e_g=0.0)
    p = ZoneParams()
    sm = ShieldModel(p, att, H, uncertain=False, stroke_init=1.0)
    x = sm.initial_state(0.0, 0.0)
    v = 0.5 * MM
    q1 = p.steady_flow(v, 2e8, 100e3)
    x.machine.Z[:, :] = [q1, 0.0, 70 * BAR, 0.0, p.load_pressure(v, 2e8, 100e3)]
    x.machine.S[1] = v
    u1, u2 = [q1 / p.K_sv] * 4, [70 * BAR / p.K_sp] * 4
    g1 = (Ground(b=130e3),) * 4
    ref = simulate_machine_reference(sm.machine, x.machine.copy(), [(u1, u2)] * 300, g1,
                                     att.m0)
    _, ours = run_open_loop(sm, x, 300, g1, u1, u2)
    rel = np.abs(ours[:, XD] - ref[:, XD]) / ref[:, XD]
    assert np.max(rel) < 0.02
    assert ours[0, XD] == pytest.approx(v - 30e3 / 2e8, rel=1e-3)
    assert np.all(np.diff(ours[:, XD]) > 0.0)


def test_stroke_end_is_an_event_and_matches_the_full_model() -> None:
    att = AttitudeParams()
    sm = ShieldModel(ZoneParams(), att, H, uncertain=True, stroke_init=1.9995,
                     initial_attitude=(0.01, 0.012))
    x0 = sm.initial_state()
    u1, u2 = [0.8] * 4, [0.25] * 4
    ref = simulate_machine_reference(sm.machine, x0.machine.copy(), [(u1, u2)] * 1500, G0,
                                     att.m0)
    x, ours = run_open_loop(sm, x0, 1500, G0, u1, u2)
    assert 'stroke-end' in event_names(int(x.machine.events))
    assert x.machine.contact[0] == 0.0  # the top jack (pitched nose down: longest) is off
    assert np.max(np.abs(ours[:, X] - ref[:, X])) < 3e-5
    assert np.max(np.abs(ours[:, TH] - ref[:, TH])) < 0.1 * 1e-3  # 0.1 mm/m
    assert np.max(np.abs(ours[:, P_IDX] - ref[:, P_IDX])) < 2 * BAR
    assert np.max(np.abs(ours[-1, P_IDX] - ref[-1, P_IDX])) < 0.5 * BAR
    strokes = sm.machine.strokes(x.machine)
    assert np.all(strokes <= 2.0)
    assert strokes[0] == 2.0


def test_kinematic_invariant_at_every_step() -> None:
    """s_top - s_bottom = 2 r (theta - theta0), s_left - s_right = -2 r (psi - psi0)."""
    att = AttitudeParams()
    sm = ShieldModel(ZoneParams(), att, H, uncertain=True, stroke_init=0.1,
                     initial_attitude=(0.01, 0.012))
    th0, ps0 = 0.01, 0.012
    x = sm.initial_state()
    r = att.r_z
    worst = 0.0
    g = (Ground(), Ground(), Ground(b=130e3), Ground(b=80e3))
    for k in range(3000):
        x = sm.step(x, [0.32, 0.3, 0.34, 0.31], [0.21, 0.2, 0.22, 0.2], g, k * H)
        s = sm.machine.strokes(x.machine)
        a = x.attitude
        worst = max(worst, abs(s[0] - s[2] - 2 * r * (a.pitch - th0)),
                    abs(s[3] - s[1] + 2 * r * (a.yaw - ps0)))
    assert abs(x.attitude.pitch - th0) > 1e-6  # the shield did rotate
    assert worst < 1e-14


def test_power_balance_over_a_run() -> None:
    """int sum F_i v_i = int sum F_g,i v_pt,i + d(1/2 J w^2) + int soil and external power
    (the virtual work of the jack kinematics), to 1e-3 of the rotational work."""
    att = AttitudeParams()
    sm = ShieldModel(ZoneParams(), att, H, uncertain=True, stroke_init=0.1,
                     initial_attitude=(0.01, 0.012))
    mx = sm.machine
    x = sm.initial_state()
    g = (Ground(), Ground(), Ground(b=130e3), Ground(b=80e3))
    J = att.J
    rows = []
    for k in range(4000):
        x = sm.step(x, [0.32, 0.3, 0.34, 0.31], [0.21, 0.2, 0.22, 0.2], g, k * H)
        t = (k + 1) * H
        S = x.machine.S
        f = mx.forces(x.machine)
        v_pt = S[1] + mx.geo[:, 1] * S[3] - mx.geo[:, 0] * S[5]
        fg = np.array([gi.a * S[1] + gi.b for gi in g])
        zeta = att.zeta0 + att.dzeta_amp * np.cos(att.uncertainty_omega * t)
        C = 2 * zeta * np.sqrt(att.k_theta * J)
        K = att.k_theta + att.dk_theta * np.sin(att.uncertainty_omega * t)
        w = att.w_amp * np.sin(att.w_omega * t)
        m_g = att.m0 * 9.80665 * att.e_g * np.cos(S[2])
        soil = C * (S[3]**2 + S[5]**2) + K * (S[2] * S[3] + S[4] * S[5]) \
            - (m_g + w) * S[3] - w * S[5]
        rows.append((t, float(np.sum(f * v_pt)), float(np.sum(fg * v_pt)), soil,
                     0.5 * J * (S[3]**2 + S[5]**2), float(S[1])))
    a = np.array(rows)[500:]  # from 0.5 s: the shield advances (x' > 0 throughout)
    assert np.all(a[:, 5] > 0.0)
    t = a[:, 0]
    jack, ground, soil = (trapezoid(a[:, k], t) for k in (1, 2, 3))
    kinetic = a[-1, 4] - a[0, 4]
    rotational = trapezoid(np.abs(a[:, 3]), t)
    assert rotational > 0.0
    assert abs(jack - ground - kinetic - soil) < 1e-3 * rotational


def test_four_identical_zones_equal_the_single_zone_bench() -> None:
    """Symmetric machine (no weight moment, no disturbance, level): no rotation, and each
    zone is the bench with the same parameters: x' = (4 A P - 4 b) / (4 a)."""
    p = ZoneParams()
    sm = ShieldModel(p, AttitudeParams(e_g=0.0), H, uncertain=False, stroke_init=1.2)
    x = sm.initial_state(0.0, 0.0)
    bench = ZoneModel(p, H)
    xb = initial_state(p, stroke=1.2)
    g = Ground(df_amplitude=10e3, df_frequency=1.0)
    for k in range(3000):
        u1, u2 = (0.3 if k < 1500 else 0.2), (0.5 if k < 800 else 0.19)
        x = sm.step(x, [u1] * 4, [u2] * 4, (g,) * 4, k * H)
        xb = bench.step(xb, u1, u2, g, k * H)
    assert float(xb.v) > 0.0
    for i in range(4):
        assert x.machine.Z[i, 4] == pytest.approx(float(xb.P), rel=1e-12)
    assert x.machine.S[1] == pytest.approx(float(xb.v), rel=1e-12)
    assert x.machine.S[0] + 1.2 == pytest.approx(float(xb.stroke), rel=1e-12)
    assert abs(x.attitude.pitch) < 1e-15  # rounding of the stage solves
    assert abs(x.attitude.yaw) < 1e-15


def test_bench_is_the_one_zone_machine() -> None:
    """The bench's kernel path equals a MachineModel of one zone on the axis, bit for bit."""
    p = ZoneParams()
    m = MachineModel([p], [(0.0, 0.0)], [1.2], H)
    xm = m.initial_state()
    bench = ZoneModel(p, H)
    xb = initial_state(p, stroke=1.2)
    g = Ground(b=120e3)
    for k in range(500):
        xm, _ = m.step(xm, [0.31], [0.2], (g,), k * H)
        xb = bench.step(xb, 0.31, 0.2, g, k * H)
    assert xm.Z[0, 4] == float(xb.P)
    assert xm.S[1] == float(xb.v)


def test_stroke_end_reported_in_run_json_and_bag(tmp_path: object) -> None:
    import json
    from pathlib import Path
    out = Path(str(tmp_path)) / 'end'
    run_scenario('attitude-rectification-zones', 'pid', out, progress=False,
                 sets=['run.duration=3', 'plant.stroke_init=1.9995'])
    info = json.loads((out / 'run.json').read_text())
    kinds = {e['event'] for e in info['final_state']['events']}
    assert 'stroke-end' in kinds
    with bag.BagReader(out / 'attitude-rectification-zones.mcap') as r:
        diags = [m.msg for m in r.messages(['/diagnostics'])]
    assert any('end of stroke' in s.message for d in diags for s in d.status)
