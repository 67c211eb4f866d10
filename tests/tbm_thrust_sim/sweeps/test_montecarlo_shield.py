"""Shield Monte Carlo: a member is the run its command makes; the sweep's rows are traceable."""

from __future__ import annotations

import csv
import json
import shlex
from pathlib import Path

import pytest

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim import api
from tbm_thrust_sim.analysis import bag_analysis as analysis
from tbm_thrust_sim.sweeps import montecarlo_shield

SETS = ['run.duration=6', 'run.publish_rate=20']
VARY = ['plant.V_dead=±20%', 'attitude.k0=±30%', 'ground.b_bottom=±20%']


@pytest.fixture(scope='module')
def sweep_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('mc') / 'mc'
    montecarlo_shield.run_montecarlo_shield('attitude-rectification-zones', 'pid', 'smc', 3,
                                            VARY, 5, out, sets=SETS, sensors='realistic')
    return out


def _rows(out: Path) -> list[dict[str, str]]:
    with (out / 'runs.csv').open() as f:
        return list(csv.DictReader(f))


def test_members_differ_and_carry_their_draws(sweep_dir: Path) -> None:
    rows = _rows(sweep_dir)
    assert [r['member'] for r in rows] == ['0', '1', '2']
    for key in ('plant.V_dead', 'attitude.k0', 'ground.b_bottom'):
        assert len({r[key] for r in rows}) == 3
    v_dead = ZoneParams().V_dead
    assert all(0.8 * v_dead <= float(r['plant.V_dead']) <= 1.2 * v_dead for r in rows)
    assert max(abs(float(r['ground.b_bottom'])) for r in rows) <= 0.2 * 100e3
    assert len({r['seed'] for r in rows}) == 3
    result = json.loads((sweep_dir / 'montecarlo.json').read_text())
    assert result['runs'] == 3
    assert result['metrics']['pitch']['rms']['min'] <= result['metrics']['pitch']['rms']['max']
    assert (sweep_dir / 'montecarlo.png').stat().st_size > 10_000


def test_a_member_rerun_alone_gives_its_row(sweep_dir: Path, tmp_path: Path) -> None:
    """runs.csv's command, run through the CLI's function, records a bag whose analysis
    equals the member's metrics to the last bit."""
    row = _rows(sweep_dir)[1]
    argv = shlex.split(row['command'])
    assert argv[:3] == ['tbm-sim', 'run', 'attitude-rectification-zones']
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == '--set']
    seed = int(argv[argv.index('--seed') + 1])
    api.run_scenario('attitude-rectification-zones', 'pid', tmp_path / 'm1',
                     attitude_controller='smc', sets=sets, sensors='realistic', seed=seed,
                     progress=False)
    planes = analysis.analyze_shield(tmp_path / 'm1')['attitude']
    for plane in montecarlo_shield.PLANES:
        for m in montecarlo_shield.METRICS:
            unit = 's' if m == 'transient' else 'rad'
            assert repr(planes[plane][m]) == row[f'{plane}_{m}_{unit}'], (plane, m)


@pytest.mark.parametrize(('item', 'match'), [
    ('attitude.nope=±10%', 'unknown; allowed: attitude.'),
    ('ground.b=±10%', 'ground.b: unknown'),
    ('plant.V_dead=10%', 'expected plant'),
    ('plant.V_dead=±120%', 'spread must be in 0 .. 99'),
])
def test_bad_vary_is_one_line(item: str, match: str, tmp_path: Path) -> None:
    with pytest.raises(InputError, match=match):
        montecarlo_shield.run_montecarlo_shield('attitude-rectification-zones', 'pid', 'smc',
                                                2, [item], 0, tmp_path / 'x', sets=SETS)
    assert not (tmp_path / 'x').exists()


def test_a_draw_outside_a_range_names_the_member(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r'--vary: run \d+ draws'):
        montecarlo_shield.run_montecarlo_shield('attitude-rectification-zones', 'pid', 'smc',
                                                20, ['attitude.e_g=±90%'], 0, tmp_path / 'x',
                                                sets=[*SETS, 'attitude.e_g=0.99'])


def _sweep(out: Path, **kw: object) -> Path:
    return montecarlo_shield.run_montecarlo_shield(
        'attitude-rectification-zones', 'pid', 'smc', 3, ['plant.V_dead=±20%'], 2, out,
        sets=['run.duration=2'], **kw)  # type: ignore[arg-type]


def test_an_interrupted_sweep_keeps_its_members_and_resumes(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    """Ctrl-C after the second member: members.jsonl keeps two; --resume runs only the
    third, and the result equals an uninterrupted sweep's."""
    whole = tmp_path / 'whole'
    _sweep(whole)
    out = tmp_path / 'cut'
    real = montecarlo_shield.run_member
    calls: list[int] = []

    def interrupt_third(sw: montecarlo_shield.ShieldSweep, k: int) -> dict:
        calls.append(k)
        if k == 2:
            raise KeyboardInterrupt
        return real(sw, k)
    monkeypatch.setattr(montecarlo_shield, 'run_member', interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        _sweep(out)
    lines = (out / montecarlo_shield.MEMBERS).read_text().splitlines()
    assert len(lines) == 3
    assert not (out / 'montecarlo.json').exists()
    with pytest.raises(InputError, match=r'unfinished Monte Carlo \(2 of 3 members\)'):
        _sweep(out)
    with pytest.raises(InputError, match='differs in seed'):
        montecarlo_shield.run_montecarlo_shield(
            'attitude-rectification-zones', 'pid', 'smc', 3, ['plant.V_dead=±20%'], 9, out,
            sets=['run.duration=2'], resume=True)
    monkeypatch.setattr(montecarlo_shield, 'run_member', real)
    calls.clear()
    log: list[str] = []
    monkeypatch.setattr(montecarlo_shield, 'run_member',
                        lambda sw, k: (calls.append(k), real(sw, k))[1])
    _sweep(out, resume=True, log=log.append)
    assert calls == [2]
    assert log
    assert '(3/3' in log[-1]
    assert (out / 'runs.csv').read_text() == (whole / 'runs.csv').read_text()
    with pytest.raises(InputError, match='already holds a result'):
        _sweep(out)
    with pytest.raises(InputError, match='holds no unfinished'):
        _sweep(tmp_path / 'none', resume=True)


def test_resume_after_a_kill_mid_write_does_not_append_to_the_cut_line(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 25, defect 8: a kill mid-write leaves members.jsonl ending in half a line;
    --resume drops it (that member runs again) and every line stays whole."""
    whole = tmp_path / 'whole'
    _sweep(whole)
    out = tmp_path / 'cut'
    real = montecarlo_shield.run_member

    def interrupt_third(sw: montecarlo_shield.ShieldSweep, k: int) -> dict:
        if k == 2:
            raise KeyboardInterrupt
        return real(sw, k)
    monkeypatch.setattr(montecarlo_shield, 'run_member', interrupt_third)
    with pytest.raises(KeyboardInterrupt):
        _sweep(out)
    path = out / montecarlo_shield.MEMBERS
    text = path.read_text()
    last = text.rstrip('\n').rfind('\n') + 1
    path.write_text(text[:last + (len(text) - last) // 2])  # member 1's line cut in half
    monkeypatch.setattr(montecarlo_shield, 'run_member', real)
    _sweep(out, resume=True)
    lines = path.read_text().splitlines()
    assert len(lines) == 4
    assert [json.loads(line).get('member') for line in lines[1:]] == [0, 1, 2]
    assert (out / 'runs.csv').read_text() == (whole / 'runs.csv').read_text()
