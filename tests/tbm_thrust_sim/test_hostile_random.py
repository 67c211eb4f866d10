"""Issue 25's randomized goal: seeded hostile ``tbm-sim`` invocations, as a user would type them.

* Parameters: cases drawn (numpy Generator, fixed seed) over the parameters
  ``tbm-sim controllers --params`` lists, each at a bound, just or far outside one, NaN, ±inf,
  overflowing (``1e309``), non-numeric or (whole-number parameters) fractional, one or two per
  run, on the kind of run the parameter is listed for (short runs: ``run.duration`` 0.05 s on
  zone scenarios, 0.5 s on shield ones, a drive of one 0.1 m ring).
* Pairs of commands into one ``--out``: a run, a Monte Carlo and a report, one after the
  other or started together, with and without ``--overwrite``.

Each ``tbm-sim`` is a real process (the venv's console script). Whatever happens: no
traceback; the exit status is a documented one (README: 0 complete, 2 bad input, 3 a
violation under ``--strict``); a refusal is one line ``tbm-sim: error: ...`` (naming the
parameter, when one was out of range) and leaves no result behind; a run.json is valid JSON
and never ``running`` once its process has exited; a directory never holds two results, nor
a lock of a writer that has ended.

``TBM_HOSTILE_SEED`` / ``TBM_HOSTILE_CASES`` draw other cases (exploration; CI uses the
defaults). On failure the message lists each case's command line and what was wrong.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tbm_thrust_control import registry
from tbm_thrust_control.allocation import AllocationParams
from tbm_thrust_control.attitude_loop import DERIVED
from tbm_thrust_control.estimators.attitude_fusion import FusionParams
from tbm_thrust_control.laws import steering
from tbm_thrust_control.params import NOT_NOMINAL, ZoneParams
from tbm_thrust_control.spec import ParamInfo, describe
from tbm_thrust_sim.cli import main
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.health import HealthParams
from tbm_thrust_sim.plant.sensors import SensorParams
from tbm_thrust_sim.running import outdir
from tbm_thrust_sim.running.shield_runner import LoadEstimateParams
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios.catalog import GroundParams
from tbm_thrust_sim.scenarios.drive import DriveParams
from tbm_thrust_sim.scenarios.guidance import GuidanceParams

SEED = int(os.environ.get('TBM_HOSTILE_SEED', '25'))
CASES = int(os.environ.get('TBM_HOSTILE_CASES', '40'))
PAIRS = int(os.environ.get('TBM_HOSTILE_PAIRS', '4'))  # drawn pairs, besides the named ones
TIMEOUT = 240.0  # s per process: a hang is a failure too

_VENV_TBM_SIM = Path(sys.executable).with_name('tbm-sim')
TBM_SIM = str(_VENV_TBM_SIM) if _VENV_TBM_SIM.exists() else (shutil.which('tbm-sim') or 'tbm-sim')

ZONE_SCENARIOS = ('load-step', 'speed-regulation', 'load-disturbance')
SHIELD_SCENARIOS = ('attitude-rectification-zones', 'combined')
DRIVE_SCENARIOS = ('drive-sag', 'drive-s-curve')
SHORT = {'zone': {'run.duration': '0.05'}, 'shield': {'run.duration': '0.5'},
         'drive': {'drive.rings': '1', 'drive.ring_length': '0.1', 'drive.speed': '0.002'}}
"""The sets that keep each kind of run short (a drawn key replaces its own)."""

LONG_AT_BOUND = {('run.duration', 'lo'), ('run.duration', 'hi'), ('drive.rings', 'hi'),
                 ('drive.ring_length', 'hi'), ('drive.speed', 'lo')}
"""In-range values that only make a run long (0 = the whole scenario, 1e7 s, 1000 rings ...):
drawn again."""

EXIT_CODES = {0, 2, 3}
"""README, "Exit status": 0 complete (also with violations), 2 bad input, 3 a violation under
--strict (130, interrupted, is for signals: none is sent here)."""


@dataclasses.dataclass(frozen=True)
class Listed:
    """One row of ``tbm-sim controllers --params``: the key, its range, where it applies."""

    key: str
    info: ParamInfo
    kinds: tuple[str, ...]  # the kinds of run it is listed for: zone, shield, drive
    needs: tuple[tuple[str, str], ...] = ()  # run options it belongs to (--controller pid)

    @property
    def whole(self) -> bool:
        """A whole-number parameter (a count, a flag, an index)."""
        doc = self.info.doc.lower()
        lo, hi = float(self.info.lo), float(self.info.hi)
        return self.info.unit == '1' and lo.is_integer() and hi.is_integer() and (
            'integer' in doc or 'whole number' in doc or self.key == 'run.zone_id'
            or doc.startswith(('1:', '1 =')) or '(1;' in doc)  # a flag


def _ranged(obj: Any, prefix: str, kinds: tuple[str, ...],
            needs: tuple[tuple[str, str], ...] = (), hidden: frozenset[str] = frozenset()
            ) -> list[Listed]:
    """The rows ``describe`` gives the listing (the same API), with their exact ranges."""
    infos = {prefix + f.name: f.metadata['info'] for f in dataclasses.fields(obj)
             if 'info' in f.metadata}
    return [Listed(key, infos[key], kinds, needs)
            for key, *_ in describe(obj, prefix) if key not in hidden]


def listed_parameters() -> list[Listed]:
    """Every listed parameter, in the listing's order (cli._cmd_controllers' groups)."""
    rows: list[Listed] = []
    for name in sorted(registry.ZONE_CONTROLLERS):
        rows += _ranged(registry.get(name).defaults, 'controller.', ('zone', 'shield'),
                        (('--controller', name),))
    hidden = frozenset({*(f'allocation.{n}' for n in DERIVED),
                        *(f'nominal.{n}' for n in NOT_NOMINAL)})
    machine = ('zone', 'shield')
    shield = ('shield',)
    for cls, prefix, kinds in ((ZoneParams, 'plant.', machine), (RunParams, 'run.', machine),
                               (AttitudeParams, 'attitude.', shield),
                               (AllocationParams, 'allocation.', shield),
                               (LoadEstimateParams, 'allocation.', shield),
                               (FusionParams, 'fusion.', shield),
                               (GroundParams, 'ground.', shield),
                               (HealthParams, 'health.', machine),
                               (SensorParams, 'sensors.', machine),
                               (ZoneParams, 'nominal.', machine)):
        rows += _ranged(cls, prefix, kinds, hidden=hidden)
    for name in sorted(registry.ATTITUDE_CONTROLLERS):
        rows += _ranged(registry.ATTITUDE_CONTROLLERS[name].defaults, 'attitude_controller.',
                        shield, (('--attitude-controller', name),))
    for name in sorted(steering.STEERING):
        rows += _ranged(steering.STEERING[name].defaults, 'steering.', ('drive',),
                        (('--steering', name),))
    rows += _ranged(DriveParams, 'drive.', ('drive',))
    rows += _ranged(GuidanceParams, 'guidance.', ('drive',))
    return rows


def test_the_table_is_the_listing(capsys: pytest.CaptureFixture[str]) -> None:
    """The cases are drawn from exactly what ``controllers --params`` prints, ranges too."""
    assert main(['controllers', '--params']) == 0
    printed = [line.split()[0] for line in capsys.readouterr().out.splitlines()
               if line.startswith('    ')]
    rows = listed_parameters()
    assert [r.key for r in rows] == printed
    assert len(rows) > 150
    for r in rows:
        assert math.isfinite(r.info.lo)
        assert math.isfinite(r.info.hi)
        assert r.info.lo <= r.info.hi


# -- drawing the cases ------------------------------------------------------------------------

VALUE_KINDS = ('lo', 'hi', 'below', 'above', 'far-below', 'far-above', 'nan', 'inf', '-inf',
               'overflow', 'text', 'fraction')
WEIGHTS = np.array([14, 14, 12, 12, 5, 5, 6, 5, 4, 3, 8, 4], dtype=float)
IN_RANGE = ('lo', 'hi', 'fraction')  # 'fraction' is in range but not whole: may be refused
TEXTS = ('abc', '', '1,5', '0x10', '1e', '--', 'None', '½', '1 2', "'1'")


def _number(x: float, rng: np.random.Generator) -> str:
    """A spelling of ``x`` a user might type (exact: it parses back to ``x``)."""
    if float(x).is_integer() and abs(x) < 1e15 and rng.random() < 0.5:
        return str(int(x))
    return repr(float(x))


def draw_value(row: Listed, kind: str, rng: np.random.Generator) -> str:
    lo, hi = float(row.info.lo), float(row.info.hi)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)

    def just_outside(bound: float, side: float) -> float:
        if rng.random() < 0.4:
            return float(np.nextafter(bound, side * math.inf))
        step = 1.0 if row.whole else (abs(bound) if bound else span) * 1e-6
        return bound + side * step

    if kind == 'lo':
        return _number(lo, rng)
    if kind == 'hi':
        return _number(hi, rng)
    if kind == 'below':
        return _number(just_outside(lo, -1.0), rng)
    if kind == 'above':
        return _number(just_outside(hi, 1.0), rng)
    if kind == 'far-below':
        return _number(lo - span if rng.random() < 0.7 else -1e300, rng)
    if kind == 'far-above':
        return _number(hi + span if rng.random() < 0.7 else 1e300, rng)
    if kind == 'nan':
        return str(rng.choice(['nan', 'NaN', '-nan', 'NAN']))
    if kind == 'inf':
        return str(rng.choice(['inf', 'Infinity', '+inf', 'INF']))
    if kind == '-inf':
        return str(rng.choice(['-inf', '-Infinity']))
    if kind == 'overflow':
        return str(rng.choice(['1e309', '-1e309']))
    if kind == 'text':
        return str(rng.choice(TEXTS))
    assert kind == 'fraction'
    return repr(lo + 0.5)


def refused(row: Listed, kind: str) -> bool:
    """Whether the value of ``kind`` must be refused (outside the range, or not a number)."""
    return kind not in IN_RANGE


@dataclasses.dataclass
class Case:
    """One drawn ``tbm-sim run``: its arguments and which keys must be refused."""

    argv: list[str]
    bad_keys: list[str]  # keys given a value that must be refused
    drawn: list[str]  # key=value (kind) of each drawn parameter, for the failure message
    keys: list[str]  # the drawn keys


def _compatible(a: Listed, b: Listed) -> bool:
    needs_a, needs_b = dict(a.needs), dict(b.needs)
    return a.key != b.key and bool(set(a.kinds) & set(b.kinds)) and all(
        needs_b.get(k, v) == v for k, v in needs_a.items())


def draw_cases(rows: Sequence[Listed], n: int, seed: int) -> list[Case]:
    rng = np.random.default_rng(seed)
    p = WEIGHTS / WEIGHTS.sum()
    cases: list[Case] = []
    while len(cases) < n:
        first = rows[int(rng.integers(len(rows)))]
        chosen = [first]
        if rng.random() < 0.3:  # two parameters at once: one may hide the other's check
            others = [r for r in rows if _compatible(first, r)]
            if others:
                chosen.append(others[int(rng.integers(len(others)))])
        kinds = sorted(set.intersection(*(set(r.kinds) for r in chosen)))
        run_kind = kinds[int(rng.integers(len(kinds)))]
        sets: dict[str, str] = dict(SHORT[run_kind])
        bad: list[str] = []
        drawn: list[str] = []
        redraw = False
        for row in chosen:
            vkind = str(rng.choice(VALUE_KINDS, p=p))
            if vkind == 'fraction' and not (row.whole and row.info.lo + 0.5 <= row.info.hi):
                vkind = 'lo'
            if (row.key, vkind) in LONG_AT_BOUND:
                redraw = True
            value = draw_value(row, vkind, rng)
            sets[row.key] = value
            drawn.append(f'{row.key}={value!r} ({vkind})')
            if refused(row, vkind):
                bad.append(row.key)
        if redraw:
            continue
        scenarios = {'zone': ZONE_SCENARIOS, 'shield': SHIELD_SCENARIOS,
                     'drive': DRIVE_SCENARIOS}[run_kind]
        argv = ['run', str(rng.choice(scenarios)), '--quiet']
        for row in chosen:
            for opt, value in row.needs:
                if opt not in argv:
                    argv += [opt, value]
        if run_kind != 'drive' and rng.random() < 0.35:
            argv += ['--sensors', 'realistic']
        if rng.random() < 0.3:
            argv.append('--strict')
        for key, value in sets.items():
            argv += ['--set', f'{key}={value}']
        cases.append(Case(argv, bad, drawn, [r.key for r in chosen]))
    return cases


# -- running one tbm-sim and judging what it left ---------------------------------------------

def tbm_sim(argv: Sequence[str]) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run([TBM_SIM, *argv], capture_output=True, text=True,
                              timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        return subprocess.CompletedProcess(exc.cmd, -999, _text(exc.stdout), _text(exc.stderr))


def _text(data: bytes | str | None) -> str:
    return data.decode(errors='replace') if isinstance(data, bytes) else (data or '')


def output_problems(proc: subprocess.CompletedProcess[str]) -> list[str]:
    """What is wrong with a finished process's exit status and stderr."""
    problems = []
    err = proc.stderr
    if proc.returncode == -999:
        problems.append(f'no exit after {TIMEOUT:g} s')
    elif proc.returncode not in EXIT_CODES:
        problems.append(f'exit {proc.returncode}, not one of {sorted(EXIT_CODES)}')
    if 'Traceback' in err:
        problems.append('a traceback')
    lines = [line for line in err.splitlines() if line.strip()]
    if proc.returncode == 2:
        if len(lines) != 1 or not lines[0].startswith('tbm-sim: error: '):
            problems.append(f'a refusal of {len(lines)} lines, not one "tbm-sim: error: ..."')
    else:  # an exception's or numpy's message leaking out (progress lines and warnings are ok)
        strays = [line for line in lines if not line.startswith('tbm-sim: ')
                  and any(w in line for w in ('Error', 'Exception', 'RuntimeWarning'))]
        if strays:
            problems.append(f'stderr lines that are not tbm-sim\'s: {strays[:3]}')
    return problems


def directory_problems(out: Path) -> list[str]:
    """What is wrong with an output directory once every process writing it has exited."""
    problems = []
    held = outdir.held_kinds(out)
    if len(held) > 1:
        problems.append(f'{out.name} holds two results: {held}')
    bags = sorted(p.name for p in out.glob('*.mcap')) if out.is_dir() else []
    if len(bags) > 1:
        problems.append(f'{out.name} holds two bags: {bags}')
    if (out / outdir.LOCK).exists():
        problems.append(f'{out.name} keeps the lock of a writer that has ended')
    for path in sorted(out.rglob('run.json')) if out.is_dir() else []:
        try:
            status = json.loads(path.read_text()).get('status')
        except ValueError as exc:
            problems.append(f'{path.relative_to(out.parent)} is not valid JSON ({exc})')
            continue
        if status == 'running':
            problems.append(f'{path.relative_to(out.parent)} left "running" by an ended process')
    return problems


def _status(out: Path) -> str | None:
    try:
        return str(json.loads((out / 'run.json').read_text()).get('status'))
    except (OSError, ValueError):
        return None


def judge_case(case: Case, out: Path) -> list[str]:
    proc = tbm_sim([*case.argv, '--out', str(out)])
    problems = output_problems(proc) + directory_problems(out)
    code = proc.returncode
    err = proc.stderr.strip()
    if case.bad_keys:
        if code != 2:
            problems.append(f'exit {code}: a value outside the range was not refused')
        elif not any(key in err for key in case.keys):  # the other one may be refused first
            problems.append(f'the refusal names none of {case.keys}')
    if code == 2 and outdir.held_kinds(out):
        problems.append(f'refused, yet left a result: {outdir.held_kinds(out)}')
    if code == 0 and _status(out) not in ('complete', 'complete-with-violations'):
        problems.append(f'exit 0 with run.json status {_status(out)}')
    if code == 3 and _status(out) != 'stopped-on-violation':
        problems.append(f'exit 3 with run.json status {_status(out)}')
    if problems:
        problems.append(f'stderr: {err[-600:]!r}')
    return problems


def _report(failures: list[tuple[str, list[str]]]) -> str:
    return '\n\n'.join(f'{what}\n  ' + '\n  '.join(problems) for what, problems in failures)


def test_listed_parameters_at_and_beyond_their_bounds(tmp_path: Path) -> None:
    cases = draw_cases(listed_parameters(), CASES, SEED)

    def one(i_case: tuple[int, Case]) -> tuple[str, list[str]]:
        i, case = i_case
        what = (f'case {i} (seed {SEED}): ' + '; '.join(case.drawn) + '\n  tbm-sim '
                + shlex.join(case.argv))
        return what, judge_case(case, tmp_path / f'case-{i:03d}')

    with ThreadPoolExecutor(max_workers=2) as pool:  # two cores
        results = list(pool.map(one, enumerate(cases)))
    failures = [(what, problems) for what, problems in results if problems]
    assert not failures, f'{len(failures)} of {len(cases)} cases:\n\n' + _report(failures)
    assert sum(bool(c.bad_keys) for c in cases) > len(cases) // 3  # both sides drawn
    assert sum(not c.bad_keys for c in cases) > len(cases) // 10


# -- pairs of commands into one --out ---------------------------------------------------------

COMMANDS: dict[str, tuple[str, list[str]]] = {
    # name: (the kind of result it makes, its arguments)
    'run-zone': ('run', ['run', 'load-step', '--quiet', '--set', 'run.duration=0.05']),
    'run-zone-2': ('run', ['run', 'speed-regulation', '--quiet', '--set', 'run.duration=0.05']),
    'run-shield': ('run', ['run', 'attitude-rectification-zones', '--quiet', '--set',
                           'run.duration=0.5']),
    'mc-zone': ('montecarlo', ['montecarlo', 'load-step', '--runs', '2', '--vary',
                               'plant.V_dead=±10%', '--set', 'run.duration=0.05']),
    'mc-shield': ('montecarlo', ['montecarlo', 'attitude-rectification-zones', '--runs', '2',
                                 '--set', 'run.duration=0.5']),
    'report': ('report', ['report', 'paper-000']),  # minutes: only where it must be refused
}
FIRST = ('run-zone', 'run-shield', 'mc-zone', 'mc-shield')

NAMED_PAIRS = [  # (first, second, --overwrite on the second, started together)
    ('run-zone', 'mc-zone', False, False),
    ('run-zone', 'mc-zone', True, False),
    ('run-zone', 'report', False, False),
    ('run-zone', 'report', True, False),
    ('run-zone', 'run-zone-2', False, True),
    ('run-zone', 'run-zone-2', True, True),
    ('mc-shield', 'run-shield', True, False),
    ('run-shield', 'run-zone-2', True, False),
]


def draw_pairs(n: int, seed: int) -> list[tuple[str, str, bool, bool]]:
    rng = np.random.default_rng([seed, 2])
    seconds = [c for c in COMMANDS if c != 'run-zone']
    return [(str(rng.choice(FIRST)), str(rng.choice(seconds)), bool(rng.random() < 0.5),
             bool(rng.random() < 0.5)) for _ in range(n)]


def _argv(name: str, out: Path, overwrite: bool) -> list[str]:
    return [*COMMANDS[name][1], '--out', str(out)] + (['--overwrite'] if overwrite else [])


def _started(out: Path, proc: subprocess.Popen[str]) -> None:
    """Wait until ``proc`` holds ``out`` (its lock or a result is there) or has ended."""
    deadline = time.monotonic() + TIMEOUT
    while proc.poll() is None and time.monotonic() < deadline:
        if (out / outdir.LOCK).exists() or outdir.held_kinds(out):
            return
        time.sleep(0.02)


def judge_pair(first: str, second: str, overwrite: bool, together: bool,
               out: Path) -> list[str]:
    kind_a, kind_b = COMMANDS[first][0], COMMANDS[second][0]
    problems: list[str] = []
    if together:
        pop_a = subprocess.Popen([TBM_SIM, *_argv(first, out, False)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 stdin=subprocess.DEVNULL)
        if second == 'report':  # it must be refused; not run for minutes should it win
            _started(out, pop_a)
        pop_b = subprocess.Popen([TBM_SIM, *_argv(second, out, overwrite)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 stdin=subprocess.DEVNULL)
        procs = []
        for pop in (pop_a, pop_b):
            try:
                o, e = pop.communicate(timeout=TIMEOUT)
            except subprocess.TimeoutExpired:
                pop.kill()
                o, e = pop.communicate()
                pop.returncode = -999
            procs.append(subprocess.CompletedProcess(pop.args, pop.returncode, o, e))
        pa, pb = procs
        for p in procs:
            problems += output_problems(p)
        codes = sorted((pa.returncode, pb.returncode))
        allowed = [[0, 2]] + ([[0, 0]] if kind_a == kind_b and overwrite else [])
        if codes not in allowed:  # one result: the other refused, or (--overwrite) replaced
            problems.append(f'exits {codes}, not one of {allowed}')
    else:
        pa = tbm_sim(_argv(first, out, False))
        problems += output_problems(pa)
        if pa.returncode != 0:
            problems.append(f'the first command, into an empty directory, exited '
                            f'{pa.returncode}')
        before = _digest(out)
        pb = tbm_sim(_argv(second, out, overwrite))
        problems += output_problems(pb)
        replaces = kind_a == kind_b and overwrite
        if pb.returncode != (0 if replaces else 2):
            problems.append(f'the second command exited {pb.returncode}, not '
                            f'{0 if replaces else 2}')
        if not replaces and _digest(out) != before:
            problems.append('a refused command changed the earlier result')
    problems += directory_problems(out)
    held = outdir.held_kinds(out)
    if not held:
        problems.append('no result left at all')
    if held.get('run') and _status(out) not in ('complete', 'complete-with-violations'):
        problems.append(f'run.json status {_status(out)}')
    if problems:
        problems.append(f'stderr: {pa.stderr.strip()[-300:]!r} / {pb.stderr.strip()[-300:]!r}')
    return problems


def _digest(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob('*')) if p.is_file() and p.name != outdir.LOCK}


def test_pairs_of_commands_into_one_out(tmp_path: Path) -> None:
    pairs = NAMED_PAIRS + draw_pairs(PAIRS, SEED)
    failures = []
    for i, (first, second, overwrite, together) in enumerate(pairs):
        problems = judge_pair(first, second, overwrite, together, tmp_path / f'pair-{i:02d}')
        if problems:
            how = 'together' if together else 'one after the other'
            failures.append((f'pair {i} (seed {SEED}): {first} then {second}'
                             f'{" --overwrite" if overwrite else ""}, {how}', problems))
    assert not failures, f'{len(failures)} of {len(pairs)} pairs:\n\n' + _report(failures)
