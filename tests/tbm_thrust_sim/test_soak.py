"""Short soak: cycled ground changes, ASMC zones, attitude SMC; no NaN, bounded estimates,
no volume-balance drift. The long run is scripts/soak.py (result in docs/soak/)."""

from __future__ import annotations

from tbm_thrust_sim.soak import run_soak


def test_short_soak() -> None:
    r = run_soak(120.0, 'asmc', period=40.0)  # three ground-change cycles
    assert r['steps'] == 120_000
    assert r['non_finite_steps'] == 0
    assert r['estimates_finite']
    assert max(r['volume_balance_relative_drift']) < 1e-6
    assert min(r['pumped_m3']) > 0
