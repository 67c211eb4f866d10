"""`tbm-sim analyze` on a synthetic bag against analytic first-order step metrics.

The bag is written like a foreign recording would be: set points at 10 Hz, states at 100 Hz,
so the zero-order alignment by header stamps is exercised too.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tbm_thrust_control import messages as m
from tbm_thrust_sim.bags.bag import BagWriter, header
from tbm_thrust_sim.cli import main

TAU = 0.4  # s
T_STEP = 5.0  # s
END = 10.0  # s


def speed(t: float) -> float:
    """0 -> 0.5 mm/s at t = 0, 0.5 -> 1.0 mm/s at T_STEP, first order with TAU."""
    if t < T_STEP:
        return 0.5e-3 * (1 - math.exp(-t / TAU))
    return 1.0e-3 - 0.5e-3 * math.exp(-(t - T_STEP) / TAU)


def write_synthetic(path: Path) -> None:
    with BagWriter(path) as w:
        for n in range(int(END * 100)):
            t = n / 100
            ns = n * 10_000_000
            v = speed(t)
            w.write(m.zone_topic(0, 'state'), m.ZONE_STATE, {
                'header': header(ns), 'zone_id': 0, 'pressure': (2e8 * v + 1e5) / 0.0314,
                'speed': v, 'stroke': 0.0, 'pfcv_flow': 0.0, 'pprv_flow': 0.0,
                'pprv_pressure': 0.0, 'load_force': 0.0, 'pfcv_flow_rate': 0.0,
                'pprv_pressure_rate': 0.0, 'rejected_commands': 0}, ns)
            if n % 10 == 0:
                r = 0.5e-3 if t < T_STEP else 1.0e-3
                w.write(m.zone_topic(0, 'setpoint'), m.ZONE_SETPOINT, {
                    'header': header(ns), 'zone_id': 0, 'speed': r,
                    'pressure': (2e8 * r + 1e5) / 0.0314}, ns)


def test_metrics_match_first_order_analytics(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'synthetic.mcap'
    write_synthetic(bag)
    assert main(['analyze', str(bag), '--json']) == 0
    seg0, seg1 = json.loads(capsys.readouterr().out)['zones']['0']['speed']
    dt = 0.01
    assert seg0['t_start'] == 0.0
    assert seg1['t_start'] == pytest.approx(T_STEP)
    # |y - r| = |step| exp(-t/tau) <= 0.02 |r|  ->  t = tau ln(|step| / (0.02 |r|))
    assert seg0['settling_time'] == pytest.approx(TAU * math.log(0.5 / (0.02 * 0.5)), abs=dt)
    assert seg1['settling_time'] == pytest.approx(TAU * math.log(0.5 / (0.02 * 1.0)), abs=dt)
    for seg in (seg0, seg1):
        assert seg['overshoot'] == pytest.approx(0.0, abs=1e-12)
        duration = seg['t_end'] - seg['t_start']
        iae = 0.5e-3 * TAU * (1 - math.exp(-duration / TAU))
        assert seg['iae'] == pytest.approx(iae, rel=1e-3)
    assert seg1['step'] == pytest.approx(0.5e-3)
