"""Issue 25, second half: the newer features tried as a hostile new user would (one line for
each mistake, naming the item; no traceback; nothing listed that does not work)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.cli import main
from tbm_thrust_sim.running import runsetup
from tbm_thrust_sim.sweeps import montecarlo, montecarlo_shield


def error_line(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith('tbm-sim: error: ')
    assert 'usage:' not in captured.out + captured.err
    return err[0]


# -- 15. argparse's own errors: one line naming the item --------------------------------------

@pytest.mark.parametrize(('argv', 'expected'), [
    (['run', 'load-step', '--swap', '-1=asmc'], "--swap '-1=asmc': time = -1"),
    (['run', 'load-step', '--set', '-1=2'], "--set '-1=2'"),
    (['montecarlo', 'load-step', '--runs', '2.5'], "--runs: '2.5' is not a whole number"),
    (['run', 'load-step', '--seed', '1.5'], "--seed: '1.5' is not a whole number"),
    (['montecarlo', 'load-step', '--seed', 'x'], "--seed: 'x' is not a whole number"),
    (['report', 'paper-000'], 'required: --out'),
    (['run', 'load-step', '--bogus'], 'unknown option or argument: --bogus'),
    (['frobnicate'], "invalid choice: 'frobnicate'"),
    (['report', 'paper-9', '--out', 'x'], "invalid choice: 'paper-9'"),
])
def test_argparse_errors_are_one_line(capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch, argv: list[str],
                                      expected: str) -> None:
    monkeypatch.chdir(tmp_path)
    assert expected in error_line(capsys, argv)
    assert not any(tmp_path.iterdir())


def test_help_still_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['run', '--help']) == 0
    assert '--swap' in capsys.readouterr().out


# -- 13. an unknown attitude controller on zone scenarios -------------------------------------

@pytest.mark.parametrize('command', ['run', 'montecarlo'])
def test_unknown_attitude_controller_on_a_zone_scenario(capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path, command: str) -> None:
    line = error_line(capsys, [command, 'load-step', '--attitude-controller', 'lqr',
                               '--out', str(tmp_path / 'r')])
    assert "unknown attitude controller 'lqr'; allowed: pid, smc" in line
    assert not (tmp_path / 'r').exists()


# -- 16. misleading answers --------------------------------------------------------------------

def test_unknown_scenario_lists_the_drives(capsys: pytest.CaptureFixture[str]) -> None:
    line = error_line(capsys, ['run', 'no-such'])
    for name in ('drive-s-curve', 'drive-sag', 'load-step'):
        assert name in line


def test_montecarlo_of_a_drive_says_so(capsys: pytest.CaptureFixture[str],
                                       tmp_path: Path) -> None:
    line = error_line(capsys, ['montecarlo', 'drive-sag', '--out', str(tmp_path / 'r')])
    assert 'montecarlo drive-sag: a drive' in line


def test_the_same_set_key_twice_is_refused(capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path) -> None:
    line = error_line(capsys, ['run', 'load-step', '--out', str(tmp_path / 'r'),
                               '--set', 'plant.V_dead=0.005', '--set', 'plant.V_dead=0.006'])
    assert '--set plant.V_dead: given twice' in line
    assert not (tmp_path / 'r').exists()


def test_vary_spellings_resume_alike() -> None:
    a = montecarlo_shield._definition('attitude-rectification-zones', 'pid', 'smc', 3,
                                      ['attitude.k0=±30%'], 0, [], 'ideal')
    for spelling in ('attitude.k0=+-30%', 'attitude.k0=+/-30%', 'attitude.k0 = ±30.0%'):
        b = montecarlo_shield._definition('attitude-rectification-zones', 'pid', 'smc', 3,
                                          [spelling], 0, [], 'ideal')
        assert a == b, spelling
    assert montecarlo.parse_vary(['plant.V_dead=+-30%']) == montecarlo.parse_vary(
        ['plant.V_dead=±30%'])


@pytest.mark.parametrize('spread', ['99.5', '99.01', '100'])
def test_a_spread_above_99_percent_is_refused(spread: str) -> None:
    with pytest.raises(InputError, match=r'0 \.\. 99 %'):
        montecarlo.parse_vary([f'plant.V_dead=±{spread}%'])
    assert montecarlo.parse_vary(['plant.V_dead=±99%']) == {('plant', 'V_dead'): 0.99}


@pytest.mark.parametrize('kind', ['file', 'result', 'unfinished'])
def test_a_montecarlo_out_mistake_comes_before_the_members(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch,
                                                           kind: str) -> None:
    out = tmp_path / 'mc'
    if kind == 'file':
        out.write_text('a file')
    else:
        out.mkdir()
        if kind == 'result':
            (out / 'montecarlo.json').write_text('{}')
        else:
            (out / montecarlo_shield.MEMBERS).write_text(json.dumps({'sweep': {'runs': 50}})
                                                          + '\n')
    calls: list[str] = []
    real = runsetup.prepare

    def counting(*args: object, **kw: object) -> runsetup.RunSetup:
        calls.append('prepare')
        return real(*args, **kw)  # type: ignore[arg-type]
    monkeypatch.setattr(montecarlo_shield.runsetup, 'prepare', counting)
    with pytest.raises(InputError, match='--out'):
        montecarlo_shield.run_montecarlo_shield('attitude-rectification-zones', 'pid', 'smc',
                                                50, ['plant.V_dead=±20%'], 0, out,
                                                sets=['run.duration=2'])
    assert len(calls) <= 1  # the base setup only, not the 50 members
