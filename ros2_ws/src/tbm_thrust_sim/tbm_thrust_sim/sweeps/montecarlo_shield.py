"""Monte Carlo of a shield scenario: N whole machines (four zones, their controllers, the
attitude controller, the allocation) with drawn plant, shield and ground parameters.

A member is exactly the run ``tbm-sim run SCENARIO --set …`` makes with the member's drawn
values added to the sweep's ``--set`` items and its own ``--seed`` (:mod:`runsetup`): the
``command`` column of ``runs.csv`` re-runs it alone, and its bag analyses to the row's metrics
(test). Members run one after the other in this process, or in chunks on a Dask cluster
(``--scheduler``, :mod:`tbm_thrust_sim.sweeps.executor`); every registered zone and attitude
controller
can be swept. Not vectorised over members: each member is one embedded run (its cost is the
embedded runner's; ``scripts/bench.py`` measures it).

Variations ``--vary G.NAME=±P%``, uniform in [1 - P, 1 + P] times the configured value:
``plant.<name>`` (every zone's plant), ``attitude.<name>`` (shield body and ground reaction),
``ground.a_scale``, and ``ground.b_<top|right|bottom|left>`` (that sector's constant load b
of the first ground segment times the factor, applied as the offset ``ground.b_<sector>``:
a stratified face). Metrics per member: seed 001's tracking metrics per plane
(:mod:`tbm_thrust_sim.analysis.attitude_metrics`, rad), health violations, allocation saturation,
strokes at the end.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control import messages
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.analysis.attitude_metrics import plane_metrics
from tbm_thrust_sim.bags import columns
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.running import outdir, run_record, runsetup
from tbm_thrust_sim.running.shield_runner import simulate_shield
from tbm_thrust_sim.scenarios import catalog as scenarios
from tbm_thrust_sim.sweeps import executor as sweep
from tbm_thrust_sim.sweeps import montecarlo

GROUND_VARY = ('a_scale', *(f'b_{s}' for s in scenarios.SECTORS))
TRACE_RATE = 1.0
"""Rate (Hz) of the error traces kept per member for the envelope plot."""
PLANES = ('pitch', 'yaw')
METRICS = ('rms', 'peak_to_peak', 'transient', 'peak_initial')


def parse_vary(items: Sequence[str]) -> dict[tuple[str, str], float]:
    """``['plant.V_dead=±20%', 'attitude.k0=±30%', 'ground.b_bottom=±20%']`` ->
    {(group, name): spread} (:func:`montecarlo.parse_vary` with the shield's groups)."""
    return montecarlo.parse_vary(items, {
        'plant': [f.name for f in dataclasses.fields(ZoneParams)],
        'attitude': [f.name for f in dataclasses.fields(AttitudeParams)],
        'ground': GROUND_VARY})


def member_seed(seed: int, k: int) -> int:
    """Member k's sensor-noise seed (``--seed`` of its re-run), 0 .. 2^63 - 1."""
    return int(np.random.SeedSequence([seed, k]).generate_state(1, np.uint64)[0] >> 1)


def draw(n: int, vary: Mapping[tuple[str, str], float], seed: int,
         setup: runsetup.RunSetup) -> list[dict[str, float]]:
    """Per member the drawn ``--set`` values {'plant.V_dead': 0.0042, ...}, from ``seed``."""
    scenario, attitude, _ = setup.shield_parts()
    base_scenario = scenarios.SHIELD_SCENARIOS[scenario.name]
    rng = np.random.default_rng(seed)
    draws = {key: rng.uniform(1 - f, 1 + f, size=n) for key, f in sorted(vary.items())}
    ground = setup.groups['ground']
    out: list[dict[str, float]] = [{} for _ in range(n)]
    for (group, name), d in draws.items():
        for k in range(n):
            if group == 'plant':
                value = getattr(setup.plant, name) * d[k]
            elif group == 'attitude':
                value = getattr(attitude, name) * d[k]
            elif name == 'a_scale':
                value = ground.get('a_scale', 1.0) * d[k]
            else:
                b0 = base_scenario.segments[0].grounds[scenarios.SECTORS.index(name[2:])].b
                value = ground.get(name, 0.0) + b0 * (d[k] - 1.0)
            out[k][f'{group}.{name}'] = float(value)
    return out


@dataclasses.dataclass(frozen=True)
class ShieldSweep:
    """The members of a shield sweep (sent to the workers): each member's ``--set`` items
    and seed."""

    scenario: str
    controller: str
    attitude_controller: str
    sensors: str
    sets: tuple[str, ...]
    drawn: tuple[Mapping[str, float], ...]
    seeds: tuple[int, ...]

    def member_sets(self, k: int) -> list[str]:
        """The ``--set`` items of member k: the sweep's, then its drawn values."""
        return [*self.sets, *(f'{key}={value!r}' for key, value in self.drawn[k].items())]

    def command(self, k: int) -> str:
        """The ``tbm-sim run`` command that re-runs member k alone."""
        sets = ' '.join(f'--set {s}' for s in self.member_sets(k))
        return (f'tbm-sim run {self.scenario} --controller {self.controller} '
                f'--attitude-controller {self.attitude_controller} --sensors {self.sensors} '
                f'--seed {self.seeds[k]} {sets} --out runs/member-{k}')

    def __call__(self, members: range) -> list[dict[str, Any]]:
        return [run_member(self, k) for k in members]


class _Samples:
    """A sink keeping the attitude and its set point (the truth, as analyze reads a bag)."""

    def __init__(self) -> None:
        self.att: list[tuple[int, float, float]] = []
        self.sp: list[tuple[int, float, float]] = []

    def __call__(self, topic: str, schema: str, msg: dict, stamp: int) -> None:
        if topic == messages.ATTITUDE:
            self.att.append((stamp, msg['pitch'], msg['yaw']))
        elif topic == messages.ATTITUDE_SETPOINT_TOPIC:
            self.sp.append((stamp, msg['pitch'], msg['yaw']))

    def write_blocks(self, stamps_ns: Any, blocks: Sequence[columns.Block], *,
                     log_times_ns: Any = None) -> None:
        """The same from a block of samples (the compiled loop's columns), no dicts."""
        stamps = np.asarray(stamps_ns).tolist()
        for b in blocks:
            keep = (self.att if b.topic == messages.ATTITUDE else
                    self.sp if b.topic == messages.ATTITUDE_SETPOINT_TOPIC else None)
            if keep is not None:
                keep.extend(zip(stamps, np.asarray(b.fields['pitch']).tolist(),
                                np.asarray(b.fields['yaw']).tolist(), strict=True))


def run_member(sw: ShieldSweep, k: int) -> dict[str, Any]:
    """Member k: its metrics (SI) and its error traces at :data:`TRACE_RATE`."""
    setup = runsetup.prepare(sw.scenario, sw.controller, run_record.parse_sets(sw.member_sets(k)),
                             attitude_controller=sw.attitude_controller, sensors=sw.sensors,
                             seed=sw.seeds[k])
    scenario, attitude, allocation = setup.shield_parts()
    zcs, att = setup.shield_controllers()
    samples = _Samples()
    final = simulate_shield(scenario, zcs, att, setup.plant, attitude, allocation, setup.run,
                            samples, health=setup.health, sensors=setup.sensors,
                            seed=setup.seed, blocks=samples, fusion=setup.fusion())
    a, s = np.array(samples.att, dtype=float), np.array(samples.sp, dtype=float)
    t = a[:, 0] * 1e-9
    err = {plane: s[:, i + 1] - a[:, i + 1] for i, plane in enumerate(PLANES)}
    w_hz = (attitude.w_omega / (2 * math.pi),)
    var_hz = (attitude.uncertainty_omega / (2 * math.pi),)
    every = max(1, round(setup.run.publish_rate / TRACE_RATE))
    return {'member': k, 'seed': sw.seeds[k],
            **{plane: plane_metrics(t, err[plane], w_hz, var_hz).to_dict() for plane in PLANES},
            'violations': len(final['violations']),
            'allocation_saturated_steps': final['allocation_saturated_steps'],
            'strokes_end': final['strokes'],
            'trace_t': t[::every].tolist(),
            'trace': {plane: err[plane][::every].tolist() for plane in PLANES}}


def _stats(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {'mean': float(v.mean()), 'std': float(v.std()), 'p5': float(np.percentile(v, 5)),
            'p50': float(np.percentile(v, 50)), 'p95': float(np.percentile(v, 95)),
            'min': float(v.min()), 'max': float(v.max())}


def summary(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Distribution of each plane's metrics over the members (rad, s), and counts."""
    return {**{plane: {m: _stats([r[plane][m] for r in results]) for m in METRICS}
               for plane in PLANES},
            'members_with_violations': sum(1 for r in results if r['violations']),
            'allocation_saturated_steps': _stats([r['allocation_saturated_steps']
                                                  for r in results])}


def write_runs_csv(path: Path, sw: ShieldSweep, results: Sequence[Mapping[str, Any]]) -> None:
    """One row per member: its seed, drawn values (SI), metrics and re-run command."""
    keys = sorted(sw.drawn[0]) if sw.drawn else []
    with path.open('w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['member', 'seed', *keys,
                    *[f'{p}_{m}_rad' if m != 'transient' else f'{p}_{m}_s'
                      for p in PLANES for m in METRICS],
                    'violations', 'allocation_saturated_steps', 'command'])
        for r in results:
            k = r['member']
            w.writerow([k, r['seed'], *[repr(sw.drawn[k][key]) for key in keys],
                        *[repr(r[p][m]) for p in PLANES for m in METRICS],
                        r['violations'], r['allocation_saturated_steps'], sw.command(k)])


MEMBERS = 'members.jsonl'
"""Each finished member's result, one JSON line each after a header line with the sweep's
definition: an interrupted sweep loses nothing and ``--resume`` continues it."""


def _definition(scenario: str, controller: str, attitude_controller: str, runs: int,
                vary: Sequence[str], seed: int, sets: Sequence[str], sensors: str
                ) -> dict[str, Any]:
    v = run_record.versions()
    return {'scenario': scenario, 'controller': controller,
            'attitude_controller': attitude_controller, 'runs': runs,
            'vary': montecarlo.canonical_vary(vary),
            'seed': seed, 'sets': list(sets), 'sensors': sensors,
            'code': {k: v.get(k, '') for k in ('tbm_thrust_sim', 'tbm_thrust_control', 'git')}}


def _done_members(out: Path, definition: dict[str, Any], resume: bool, overwrite: bool
                  ) -> dict[int, dict[str, Any]]:
    """The members an earlier, unfinished sweep of the same definition left in ``out``
    (with ``resume``); InputError where continuing or starting over needs to be asked."""
    path = out / MEMBERS
    if overwrite or (not resume and (out / 'montecarlo.json').exists()):
        return {}  # starting over, or a finished result prepare_out_dir guards
    if not path.exists():
        if resume:
            raise InputError(f'--resume: {out} holds no unfinished Monte Carlo ({MEMBERS})')
        return {}
    lines = path.read_text().splitlines()
    try:
        header = json.loads(lines[0])['sweep'] if lines else None
        done = {}
        for line in lines[1:]:
            try:
                r = json.loads(line)
            except json.JSONDecodeError:  # a line cut short by a kill: that member reruns
                continue
            done[int(r['member'])] = r
    except (json.JSONDecodeError, KeyError, TypeError):
        raise InputError(f'--out {out}: {MEMBERS} is not a Monte Carlo record; choose another '
                         'directory or pass --overwrite') from None
    if not resume:
        raise InputError(f'--out {out}: holds an unfinished Monte Carlo ({len(done)} of '
                         f'{header["runs"] if header else "?"} members); --resume continues '
                         'it, --overwrite starts over')
    if header != definition:
        diff = sorted(k for k in definition if not header or header.get(k) != definition[k])
        raise InputError(f'--resume: the sweep in {out} differs in {", ".join(diff)}; give the '
                         'same arguments (and code) or start over with --overwrite')
    return done


def _cut_partial_line(path: Path) -> None:
    """Truncate ``path`` after its last newline (a last line without one was cut short)."""
    with path.open('r+b') as f:
        data = f.read()
        if data and not data.endswith(b'\n'):
            f.truncate(data.rfind(b'\n') + 1)


def _check_out(out: Path, overwrite: bool) -> None:
    """The refusals of ``outdir.prepare`` that need nothing created: ``out`` a file, a
    result of another kind, a finished one without ``overwrite``, no writable directory to
    make it in."""
    if out.exists() and not out.is_dir():
        raise InputError(f'--out {out}: exists and is not a directory')
    for kind, mark in outdir.held_kinds(out).items():
        if kind != 'montecarlo':
            raise InputError(f'--out {out}: already holds another kind of result ({mark}); a '
                             'directory holds one result: choose another directory')
        if not overwrite and mark != MEMBERS:  # unfinished: _done_members says so, and how
            raise InputError(f'--out {out}: already holds a result ({mark}); choose '
                             'another directory or pass --overwrite')
    parent = out
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f'--out {out}: not writable ({parent} is not a writable directory)')


@outdir.releasing
def run_montecarlo_shield(scenario_name: str, controller: str, attitude_controller: str,
                          runs: int, vary_items: Sequence[str], seed: int, out: Path,
                          sets: Sequence[str] = (), overwrite: bool = False,
                          sensors: str = 'ideal', scheduler: str | None = None,
                          resume: bool = False,
                          log: Callable[[str], None] | None = None) -> Path:
    """Validate, run the members (each finished one appended to ``out/members.jsonl``;
    ``resume``: only those an interrupted sweep of the same definition did not finish),
    write ``out/montecarlo.json``, ``runs.csv`` and ``montecarlo.png``. ``log``: a
    progress line per finished member."""
    from tbm_thrust_sim.analysis.plots import plot_attitude_envelope
    if not 1 <= runs <= 100_000:
        raise InputError(f'--runs {runs}: allowed 1 .. 100000')
    if not 0 <= seed <= runsetup.SEED_MAX:
        raise InputError(f'--seed {seed}: allowed 0 .. {runsetup.SEED_MAX}')
    if resume and overwrite:
        raise InputError('--resume and --overwrite exclude each other')
    setup = runsetup.prepare(scenario_name, controller, run_record.parse_sets(sets),
                             attitude_controller=attitude_controller, sensors=sensors)
    vary = parse_vary(vary_items)
    drawn = draw(runs, vary, seed, setup)
    sw = ShieldSweep(scenario_name, controller, attitude_controller, sensors, tuple(sets),
                     tuple(drawn), tuple(member_seed(seed, k) for k in range(runs)))
    definition = _definition(scenario_name, controller, attitude_controller, runs, vary_items,
                             seed, sets, sensors)
    _check_out(out, overwrite or resume)  # an --out mistake before the members' checks
    done = _done_members(out, definition, resume, overwrite)
    for k in range(runs):  # every member valid before anything runs
        try:
            runsetup.prepare(scenario_name, controller, run_record.parse_sets(sw.member_sets(k)),
                             attitude_controller=attitude_controller, sensors=sensors)
        except InputError as exc:
            raise InputError(f'--vary: run {k} draws {exc}; narrow the spread') from None
    todo = [k for k in range(runs) if k not in done]
    with sweep.executor(scheduler) as run_members:
        run_record.prepare_out_dir(out, overwrite, 'montecarlo', keep=resume)
        if not resume:
            (out / MEMBERS).write_text(json.dumps({'sweep': definition}) + '\n')
        else:  # a line cut short by a kill: gone (that member runs again), not appended to
            _cut_partial_line(out / MEMBERS)
        t0 = time.monotonic()
        with (out / MEMBERS).open('a') as record:
            def finished(part: range, results: list[dict[str, Any]]) -> None:
                for r in results:
                    record.write(json.dumps(r) + '\n')
                    done[r['member']] = r
                record.flush()
                if log is not None:
                    n_new = len(done) - (runs - len(todo))
                    el = time.monotonic() - t0
                    eta = el / n_new * (runs - len(done)) if n_new else math.nan
                    log(f'montecarlo: member {part.start} done ({len(done)}/{runs}, '
                        f'{el / 60:.1f} min, ~{eta / 60:.1f} min to go)')
            run_members(sw, lambda threads: [range(k, k + 1) for k in todo], finished)
    results = [done[k] for k in range(runs)]
    result = {'scenario': scenario_name, 'controller': controller,
              'attitude_controller': attitude_controller, 'runs': runs, 'seed': seed,
              'vary': list(vary_items), 'sets': list(sets), 'scheduler': scheduler,
              'sensors': sensors, 'metrics': summary(results), 'versions': run_record.versions(),
              'note': 'metrics from in-memory samples at the publish rate (rad, s); runs.csv '
                      'has one row per member with the command that re-runs it'}
    target = out / 'montecarlo.json'
    write_runs_csv(out / 'runs.csv', sw, results)
    plot_attitude_envelope(out / 'montecarlo.png', results,
                           f'{scenario_name} / {controller}+{attitude_controller}: {runs} runs, '
                           + ', '.join(vary_items))
    target.write_text(json.dumps(result, indent=2) + '\n')
    return target
