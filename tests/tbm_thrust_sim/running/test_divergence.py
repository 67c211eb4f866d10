"""Issue 25, defect 3: in-range parameters that make a loop diverge end as a reported
violation, with run.json whole and valid JSON and the exit status the README documents."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tbm_thrust_sim.bags import runinfo
from tbm_thrust_sim.cli import main


def _strict_json(path: Path) -> dict:
    def refuse(name: str) -> None:
        raise AssertionError(f'{path} holds {name}: not JSON')
    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.mark.parametrize(('extra', 'code', 'status'), [
    ([], 0, 'complete-with-violations'),  # the compiled loop
    (['--strict'], 3, 'stopped-on-violation'),
    (['--swap', '1=asmc'], 0, 'complete-with-violations'),  # the Python loop
])
def test_a_diverging_controller_is_a_reported_violation(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, extra: list[str], code: int,
        status: str) -> None:
    out = tmp_path / 'kaw'
    # in range (controller.kaw: 0 .. 1e9), but the anti-windup loop goes to NaN in ~0.1 s
    argv = ['run', 'load-step', '--controller', 'pid', '--set', 'controller.kaw=1e6',
            '--set', 'run.duration=5', '--quiet', '--out', str(out), *extra]
    assert main(argv) == code
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    assert '(non-finite-command)' in err
    info = _strict_json(out / 'run.json')
    assert info['status'] == status
    first = info['violations'][0]
    assert first['kind'] == 'non-finite-command'
    assert 0.0 < first['t'] < 1.0
    assert info['final_state']['rejected_commands'] > 0
    assert main(['analyze', str(out)]) == 0  # the bag is whole


def test_run_json_holds_no_nan() -> None:
    data = {'a': float('nan'), 'b': [1.0, float('inf')], 'c': {'d': -float('inf')}, 'e': 'x'}
    assert runinfo.finite(data) == {'a': None, 'b': [1.0, None], 'c': {'d': None}, 'e': 'x'}
