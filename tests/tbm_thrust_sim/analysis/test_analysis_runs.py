"""`tbm-sim analyze` / `plot` on a bag holding a restart: a recorder that kept running while
the plant was restarted records the stamps going back to 0 (docs/ROS.md, "Faults and
misuse", case 8). The bag is split into runs, each analysed on its own, and the user is
told; a repeated stamp and a stray old state are dropped."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_control import messages as m
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.analysis import series
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.bags.bag import BagWriter, header
from tbm_thrust_sim.cli import main

TAU = 0.4  # s


def state(ns: int, v: float) -> dict[str, object]:
    return {'header': header(ns), 'zone_id': 0, 'pressure': (2e8 * v + 1e5) / 0.0314,
            'speed': v, 'stroke': 0.0, 'pfcv_flow': 0.0, 'pprv_flow': 0.0,
            'pprv_pressure': 0.0, 'load_force': 0.0, 'pfcv_flow_rate': 0.0,
            'pprv_pressure_rate': 0.0, 'rejected_commands': 0}


def write_restarted(path: Path, ends: tuple[float, ...] = (6.0, 4.0)) -> None:
    """Runs of a 0 -> r first-order step (r = 0.5, then 1.0 mm/s), one after the other in
    receive (log) time, stamps from 0 each; in the second run a stray state of the first
    (stamp 1 s) and a repeated stamp."""
    log = 0
    with BagWriter(path) as w:
        for k, end in enumerate(ends):
            r = 0.5e-3 * (k + 1)
            for n in range(int(end * 100)):
                ns, t = n * 10_000_000, n / 100
                log += 10_000_000
                w.write(m.zone_topic(0, 'state'), m.ZONE_STATE,
                        state(ns, r * (1 - math.exp(-t / TAU))), ns, log_time_ns=log)
                if k == 1 and n == 50:
                    w.write(m.zone_topic(0, 'state'), m.ZONE_STATE, state(ns, 0.0), ns,
                            log_time_ns=log)  # the same stamp again
                    w.write(m.zone_topic(0, 'state'), m.ZONE_STATE,
                            state(1_000_000_000, 0.0), 1_000_000_000,
                            log_time_ns=log)  # a stray old state
                if n % 10 == 0:
                    w.write(m.zone_topic(0, 'setpoint'), m.ZONE_SETPOINT,
                            {'header': header(ns), 'zone_id': 0, 'speed': r,
                             'pressure': (2e8 * r + 1e5) / 0.0314}, ns, log_time_ns=log)


def test_split_runs() -> None:
    rows = [(t,) for t in (0.0, 1.0, 2.0, 2.0, 3.0, 0.5, 4.0, 0.0, 1.0, 2.0)]
    runs, dropped = analysis.split_runs(rows)
    assert runs == [[(0.0,), (1.0,), (2.0,), (3.0,), (4.0,)], [(0.0,), (1.0,), (2.0,)]]
    assert dropped == 2  # the repeated 2.0 and the stray 0.5
    runs, dropped = analysis.split_runs([(t,) for t in (0.0, 1.0, 9.0, 2.0, 3.0)])
    assert runs == [[(0.0,), (1.0,), (2.0,), (3.0,)]]  # 9.0: a stray ahead
    assert dropped == 1
    runs, dropped = analysis.split_runs([(t,) for t in (0.0, 1.0, 2.0, 0.5)])  # at the end
    assert runs == [[(0.0,), (1.0,), (2.0,)]]
    assert dropped == 1


@pytest.mark.parametrize('seed', range(6))
def test_split_of_a_series_is_split_runs(seed: int) -> None:
    """series.split (whole when the stamps only go forward) gives split_runs' runs and count,
    for series in order, with restarts, repeats, a stray, a NaN stamp, one row, none."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.1, 1.0, 40))
    cases = [t, np.concatenate([t, t[:10]]), np.insert(t, 7, t[6]), np.insert(t, 20, 0.5),
             np.where(np.arange(40) == 11, np.nan, t), t[:1], t[:0], t[:2]]
    for stamps in cases:
        a = np.column_stack([stamps, rng.normal(size=(len(stamps), 2))])
        runs, dropped = series.split(a)
        want, n = analysis.split_runs([tuple(r) for r in a.tolist()])
        assert dropped == n
        assert [r.tolist() for r in runs] == [[list(x) for x in r] for r in want]
        assert all(r.dtype == np.float64 and r.shape[1] == 3 for r in runs)


def test_each_run_is_analysed_on_its_own(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / 'restarted.mcap'
    write_restarted(path)
    result = analysis.analyze(path)
    assert len(result['runs']) == 2
    first, second = (run['zones']['0']['speed'] for run in result['runs'])
    assert len(first) == len(second) == 1  # one segment each: the set point never changes
    assert first[0]['setpoint'] == pytest.approx(0.5e-3)
    assert second[0]['setpoint'] == pytest.approx(1.0e-3)
    assert first[0]['t_end'] == pytest.approx(5.99)
    assert second[0]['t_end'] == pytest.approx(3.99)
    settle = TAU * math.log(1 / 0.02)  # |y - r| <= 2 % of r
    for seg in (first[0], second[0]):
        assert seg['settling_time'] == pytest.approx(settle, abs=0.01)
    assert result['zones'] == result['runs'][-1]['zones']
    assert '2 runs' in result['note']
    assert '2 repeated or stray old messages dropped' in result['note']
    with pytest.raises(bag.BagError, match='holds 2 runs'):
        analysis.load_zones(path)

    assert main(['analyze', str(path)]) == 0
    out, err = capsys.readouterr()
    assert 'run 1 of 2, zone 0 speed' in out
    assert 'run 2 of 2, zone 0 speed' in out
    assert 'tbm-sim: warning:' in err
    assert 'the stamps go back: a restart' in err
    assert main(['analyze', str(path), '--json']) == 0
    assert len(json.loads(capsys.readouterr().out)['runs']) == 2


def test_plot_draws_one_figure_per_run(tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / 'restarted.mcap'
    write_restarted(path)
    assert main(['plot', str(path), '--out', str(tmp_path / 'fig')]) == 0
    out, err = capsys.readouterr()
    assert sorted(p.name for p in (tmp_path / 'fig').iterdir()) == [
        'restarted_run1_zone0.png', 'restarted_run2_zone0.png']
    assert 'the stamps go back: a restart' in err
    assert 'restarted_run2_zone0.png' in out


def test_one_run_is_unchanged(tmp_path: Path) -> None:
    path = tmp_path / 'one.mcap'
    write_restarted(path, ends=(6.0,))
    result = analysis.analyze(path)
    assert result['note'] == ''
    assert len(result['runs']) == 1
    zones, truncated = analysis.load_zones(path)
    assert list(zones) == [0]
    assert not truncated
