"""``tbm-sim controllers --params`` and ``--set`` agree: every listed parameter is accepted at
its listed default by the kind of run it is listed for, and what is not settable is not listed
(issue 25, item 10)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tbm_thrust_control import registry
from tbm_thrust_control.laws import steering
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim import api
from tbm_thrust_sim.bags import runinfo
from tbm_thrust_sim.cli import main
from tbm_thrust_sim.scenarios.drive import DRIVES

ZONE, SHIELD, DRIVE = 'load-step', 'attitude-rectification-zones', 'drive-sag'
SHIELD_GROUPS = ('attitude', 'allocation', 'fusion', 'ground')
DRIVE_GROUPS = ('drive', 'guidance')


class ValidatedError(Exception):
    """Raised where a run would start writing: everything before it was accepted."""


def listed(capsys: pytest.CaptureFixture[str]) -> list[tuple[str, str, dict[str, str]]]:
    """(key, listed default, run arguments) of every parameter the listing shows."""
    assert main(['controllers', '--params']) == 0
    out = capsys.readouterr().out
    rows: list[tuple[str, str, dict[str, str]]] = []
    context: dict[str, str] = {}
    for line in out.splitlines():
        if not line.startswith('    '):
            words = line.split()
            if words[0] in registry.ZONE_CONTROLLERS:
                context = {'scenario': ZONE, 'controller': words[0]}
            elif words[0] == 'attitude' and words[1] in registry.ATTITUDE_CONTROLLERS:
                context = {'scenario': SHIELD, 'attitude_controller': words[1]}
            elif words[0] == 'steering' and words[1] in steering.STEERING:
                context = {'scenario': DRIVE, 'steering': words[1]}
            else:
                context = {}
            continue
        key, default = line.split()[:2]
        group = key.partition('.')[0]
        scenario = (SHIELD if group in SHIELD_GROUPS else DRIVE if group in DRIVE_GROUPS
                    else context.get('scenario', ZONE))
        if group == 'drive':  # a drive's own values (its start station on its alignment)
            default = repr(getattr(DRIVES[DRIVE].params, key.partition('.')[2]))
        rows.append((key, default, {**context, 'scenario': scenario}))
    return rows


def _validate(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, key: str, value: str,
              ctx: dict[str, str]) -> None:
    def stop(*args: object, **kw: object) -> None:
        raise ValidatedError
    monkeypatch.setattr(runinfo, 'write_json', stop)
    kw = {k: v for k, v in ctx.items() if k in ('attitude_controller', 'steering')}
    with pytest.raises(ValidatedError):
        api.run_scenario(ctx['scenario'], ctx.get('controller', 'pid'), tmp_path / 'r',
                         sets=[f'{key}={value}'], progress=False, **kw)


def test_every_listed_parameter_is_accepted(capsys: pytest.CaptureFixture[str],
                                            tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    rows = listed(capsys)
    assert len(rows) > 150
    refused = []
    for key, default, ctx in rows:
        try:
            _validate(tmp_path, monkeypatch, key, default, ctx)
        except InputError as exc:
            refused.append(f'{key}={default} ({ctx["scenario"]}): {exc}')
    assert refused == []


@pytest.mark.parametrize(('key', 'expected'), [
    ('allocation.r_z', 'taken from attitude.r_z'),
    ('allocation.area', 'taken from nominal.A'),
    ('nominal.stroke_init', "not part of the controllers' model"),
    ('nominal.substeps', "not part of the controllers' model"),
    ('nominal.P_init', "not part of the controllers' model"),
])
def test_what_has_no_effect_is_refused_and_unlisted(capsys: pytest.CaptureFixture[str],
                                                    tmp_path: Path, key: str,
                                                    expected: str) -> None:
    assert key not in [k for k, _, _ in listed(capsys)]
    scenario = SHIELD if key.startswith('allocation.') else ZONE
    assert main(['run', scenario, '--out', str(tmp_path / 'r'), '--set', f'{key}=1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert expected in err[0]
    assert key in err[0]
    assert not (tmp_path / 'r').exists()


def test_a_unit_that_is_not_si_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    """SI inside; the ASMC's gains in seed 000's scaled units say "paper units" (issue 25)."""
    assert main(['controllers', '--params']) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith('    ')]
    not_si = ('MPa', 'bar', 'L/min', 'mm', 'min', 'kN', 'deg', "''")
    for line in lines:
        unit = line[4 + 29 + 13:].split('[')[0]
        if any(u in unit for u in not_si) or not unit.strip():
            assert 'paper units' in line, line
