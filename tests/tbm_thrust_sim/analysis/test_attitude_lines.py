"""What a shield error's strongest spectral line is attributed to: seed 001 forces the shield
at two frequencies, the disturbance w (10 rad/s, 1.59 Hz) and the soil's parameter variations
(0.6 pi rad/s, 0.30 Hz: Delta k(t) acting on the absolute attitude, K(t) theta); a line at
either is that forcing's response, not the loop's own dynamics (docs/MODEL.md)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_sim import api
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.analysis.attitude_metrics import plane_metrics
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.reports import paper001

W_HZ = 10.0 / (2 * math.pi)
VAR_HZ = 0.3


@pytest.mark.parametrize(('f', 'forcing'), [(W_HZ, 'disturbance'),
                                            (VAR_HZ, 'parameter variation'), (0.53, '')])
def test_a_line_is_named_after_the_forcing_at_its_frequency(f: float, forcing: str) -> None:
    t = np.arange(0.0, 200.0, 0.05)
    e = 1e-5 * np.sin(2 * math.pi * f * t) + 1e-7 * np.sin(2 * math.pi * 0.9 * t)
    m = plane_metrics(t, e, (W_HZ,), (VAR_HZ,))
    assert m.frequency == pytest.approx(f, rel=0.01)
    assert m.forcing == forcing
    assert m.explained == bool(forcing)
    assert m.to_dict()['forcing'] == forcing


def test_forcing_frequencies_follow_the_run(tmp_path: Path) -> None:
    """From run.json's attitude parameters; none of a forcing with zero amplitude or of a
    scenario without the uncertainty; seed 001's when there is no run.json."""
    (tmp_path / 'x.mcap').write_bytes(b'')
    (w,), (var,) = analysis.forcing_frequencies(tmp_path)
    assert (w, var) == pytest.approx((W_HZ, VAR_HZ), rel=1e-12)
    p = {'parameters': {'attitude': {'w_omega': 5.0, 'dk_amp': 0.0, 'dzeta_amp': 0.0}},
         'scenario_data': {'uncertain': True}}
    (tmp_path / 'run.json').write_text(json.dumps(p))
    assert analysis.forcing_frequencies(tmp_path) == ((5.0 / (2 * math.pi),), ())
    p['scenario_data']['uncertain'] = False
    (tmp_path / 'run.json').write_text(json.dumps(p))
    assert analysis.forcing_frequencies(tmp_path) == ((), ())


def _line_at(t: np.ndarray, e: np.ndarray, omega: float) -> float:
    """Least-squares amplitude of e at omega (rad/s), with an offset and a drift."""
    X = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), t - t.mean()])
    c, *_ = np.linalg.lstsq(X, e, rcond=None)
    return math.hypot(c[0], c[1])


def test_the_realistic_loops_0_3_hz_line_is_the_stiffness_variations_forced_response(
        tmp_path: Path) -> None:
    """The review's finding, measured: with the realistic sensors (the fused attitude and the
    internal model of the 10 rad/s moment) the strongest line of the error is at 0.30 Hz, and
    it is a forced response of seed 001's stiffness variation Delta k_theta theta
    sin(0.6 pi t): twice the variation gives twice the line (a linear response to a known
    forcing), none gives none (the guidance noise is left)."""
    p = AttitudeParams()
    out = {}
    for name, extra in (('on', []), ('double', [f'attitude.dk_amp={2 * p.dk_amp}']),
                        ('off', ['attitude.dk_amp=0'])):
        api.run_scenario('attitude-rectification-zones', 'pid', tmp_path / name,
                         attitude_controller='smc', sensors='realistic', seed=7,
                         sets=['run.duration=60', *extra], progress=False)
        out[name] = analysis.analyze_shield(tmp_path / name)
        rec = analysis.load_attitude(tmp_path / name)
        keep = rec.t >= 10.0  # after the transient
        out[name]['fit'] = {plane: _line_at(rec.t[keep], (getattr(rec, f'{plane}_sp')
                                                          - getattr(rec, plane))[keep],
                                            p.uncertainty_omega)
                            for plane in ('pitch', 'yaw')}
    for plane in ('pitch', 'yaw'):
        m = out['on']['attitude'][plane]
        assert m['forcing'] == 'parameter variation'
        assert m['frequency'] == pytest.approx(VAR_HZ, rel=0.05)
        on = out['on']['fit'][plane]
        assert out['double']['fit'][plane] == pytest.approx(2.0 * on, rel=0.15)
        assert out['off']['fit'][plane] < 0.2 * on
        assert out['off']['attitude'][plane]['forcing'] != 'parameter variation'


@pytest.mark.parametrize('recorded', [True, False], ids=['forcing-recorded', 'older-results'])
def test_the_report_calls_the_0_3_hz_line_a_forced_response(recorded: bool) -> None:
    """report paper-001 on a realistic-sensor run whose strongest line is at 0.30 Hz (results
    written with or without the analysis's ``forcing``): the stiffness variation's forced
    response with its predicted amplitude, not the loop's own."""
    plane = {'low': -1e-4, 'high': 1e-4, 'peak_to_peak': 2e-4, 'rms': 3e-5, 'transient': 3.0,
             'peak_initial': 2e-4, 'frequency': 0.3, 'amplitude': 2.8e-5, 'explained': recorded}
    if recorded:
        plane['forcing'] = 'parameter variation'
    results = {'realistic sensors, zones pid+smc': {
        'duration': 3600.0, 'events': [], 'sensors': 'realistic',
        'attitude': {'pitch': dict(plane), 'yaw': dict(plane)}}}
    text = paper001.render(results, paper001.open_loop_response(AttitudeParams()))
    assert 'forced response to seed 001\'s soil stiffness variation' in text
    assert "is the loop's own" not in text
    assert '0.30 (Δk, not w)' in text
    bare = paper001.variation_response(AttitudeParams(), 0.5 * (0.010181 + 0.008727))
    assert f'{bare:.4f} mm/m (pitch)' in text
