"""Short soak: cycled ground changes, ASMC zones, attitude SMC; no NaN, bounded estimates,
no volume-balance drift. The long run is scripts/soak.py (result in docs/soak/).

The balance is checked from the per-step outputs with the trapezoid rule, while the plant
integrates the flows at its SDIRK stages: on the machine the relief flows follow the 10 rad/s
disturbance, and the two quadratures differ by O((h w)^2) — measured 1.28e-5 of the pumped
volume at h = 1 ms and 2.6e-6 at 0.5 ms (h^2: a quadrature difference, not a leak; the plant's
own per-step balance holds to rounding, tests/tbm_thrust_sim/plant/test_zone.py)."""

from __future__ import annotations

from tbm_thrust_sim.sweeps.soak import run_soak


def test_short_soak() -> None:
    r = run_soak(120.0, 'asmc', period=40.0)  # three ground-change cycles
    assert r['steps'] == 120_000
    assert r['non_finite_steps'] == 0
    assert r['estimates_finite']
    assert max(r['volume_balance_relative_drift']) < 3e-5
    assert min(r['pumped_m3']) > 0
