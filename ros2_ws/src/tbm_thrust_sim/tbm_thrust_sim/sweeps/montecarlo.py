"""Monte Carlo: N runs of a zone scenario at once, plant parameters and ground varied.

The plant steps all N runs as one batch (leading axis, per-member parameters and ground;
:class:`tbm_thrust_sim.plant.zone.ZoneModel`). Only the plant is varied: the controllers keep their
nominal model (the configured plant, or ``--set nominal.<name>``) — the spread is model
uncertainty to them. Sensors: ``--sensors`` (each member its own noise stream). ``pid``
steps the batch as arrays (one vectorised controller and estimator); other controllers step
one instance per member. With ideal sensors member k is the single run with member k's
parameters: ``tests/tbm_thrust_sim/sweeps/test_montecarlo.py`` checks it sample by sample.

Variations: ``--vary plant.<p>=±20%`` or ``ground.a``/``ground.b``/``ground.df_amplitude``
``=±20%`` — uniform in [1 - f, 1 + f] times the nominal, seeded. Metrics (docs/INTERFACE.md)
come from the in-memory samples at the publish rate (writing N bags would dominate); ``summary``
gives their distribution.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control import registry
from tbm_thrust_control.base import ZoneSensorsData, ZoneSetpointData
from tbm_thrust_control.estimators.nominal import ZoneNominal
from tbm_thrust_control.estimators.zone_estimation import zone_estimator
from tbm_thrust_control.laws.pid import PidController
from tbm_thrust_control.params import ZoneParams, check_period
from tbm_thrust_control.spec import InputError, with_overrides
from tbm_thrust_sim.analysis.bag_analysis import ZoneRecord, analyze_zone
from tbm_thrust_sim.plant.health import HealthMonitor, HealthParams
from tbm_thrust_sim.plant.sensors import SensorBank, SensorParams, describe_sensors, sensor_params
from tbm_thrust_sim.plant.zone import BatchGround, Ground, ZoneModel, initial_state
from tbm_thrust_sim.running import outdir
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios.catalog import Scenario

GROUND_FIELDS = ('a', 'b', 'df_amplitude')
SEED_MAX = 2**63 - 1


def parse_vary(items: Sequence[str], fields: Mapping[str, Sequence[str]] | None = None
               ) -> dict[tuple[str, str], float]:
    """``['plant.V_dead=±20%', 'ground.b=+-10%']`` -> {('plant', 'V_dead'): 0.2,
    ('ground', 'b'): 0.1}. The ± (or +-) is required: the spread is symmetric; a parameter
    may be varied once. ``fields``: the names each group allows (default: a zone sweep's,
    every plant parameter and ground.<a|b|df_amplitude>)."""
    if fields is None:
        fields = {'plant': [f.name for f in dataclasses.fields(ZoneParams)],
                  'ground': GROUND_FIELDS}
    pattern = re.compile(rf'^({"|".join(fields)})\.(\w+)=(?:±|\+-|\+/-)(\d+(?:\.\d+)?)%$')
    expected = ' or '.join(f'{g}.<{"|".join(n) if len(n) <= 5 else "name"}>=±P%'
                           for g, n in fields.items())
    out: dict[tuple[str, str], float] = {}
    for item in items:
        m = pattern.match(item.replace(' ', ''))
        if not m:
            raise InputError(f'--vary {item!r}: expected {expected} with P in 0 .. 99')
        group, name, pct = m.group(1), m.group(2), float(m.group(3)) / 100
        if name not in fields[group]:
            raise InputError(f'--vary {group}.{name}: unknown; allowed: '
                             + ', '.join(f'{group}.{n}' for n in sorted(fields[group])))
        if (group, name) in out:
            raise InputError(f'--vary {item!r}: {group}.{name} is varied twice; give it once')
        if not 0.0 <= pct <= 0.99:
            raise InputError(f'--vary {item!r}: the spread must be in 0 .. 99 %')
        out[group, name] = pct
    return out


def canonical_vary(items: Sequence[str]) -> list[str]:
    """The ``--vary`` items as one spelling (``plant.V_dead=±20%``: ``+-``, ``+/-``, spaces
    and ``20.0`` vs ``20`` alike), for comparing two sweeps' definitions."""
    out = []
    for item in items:
        key, _, spread = item.replace(' ', '').partition('=')
        for sign in ('+/-', '+-'):
            spread = spread.replace(sign, '±', 1) if spread.startswith(sign) else spread
        number = spread.removeprefix('±').removesuffix('%')
        with contextlib.suppress(ValueError):
            spread = f'±{float(number):g}%'
        out.append(f'{key}={spread}')
    return out


def members(n: int, vary: Mapping[tuple[str, str], float], seed: int,
            plant: ZoneParams) -> tuple[list[ZoneParams], np.ndarray]:
    """N plant parameter sets and an (N, 3) array of ground factors (a, b, dF amplitude)."""
    if not 0 <= seed <= SEED_MAX:
        raise InputError(f'--seed {seed}: allowed 0 .. {SEED_MAX}')
    rng = np.random.default_rng(seed)
    plants = []
    factors = np.ones((n, len(GROUND_FIELDS)))
    draws = {key: rng.uniform(1 - f, 1 + f, size=n) for key, f in sorted(vary.items())}
    for k in range(n):
        over = {name: getattr(plant, name) * d[k] for (g, name), d in draws.items()
                if g == 'plant'}
        try:
            plants.append(with_overrides(plant, over, 'plant.') if over else plant)
        except InputError as exc:
            raise InputError(f'--vary: run {k} draws {exc}; narrow the spread') from None
    for (g, name), d in draws.items():
        if g == 'ground':
            factors[:, GROUND_FIELDS.index(name)] = d
    return plants, factors


def _grounds(base: Ground, factors: np.ndarray) -> tuple[Ground, ...]:
    return tuple(dataclasses.replace(base, a=base.a * f[0], b=base.b * f[1],
                                     df_amplitude=base.df_amplitude * f[2]) for f in factors)


@dataclasses.dataclass
class MemberRecord(ZoneRecord):
    """A member's :class:`ZoneRecord` and the kinds of health violation it had."""

    violations: tuple[str, ...] = ()


def _ignore(*args: object) -> None:
    """A sink for the batch's health monitor (violations are kept per member instead)."""


def simulate_batch(scenario: Scenario, controller: str, overrides: Mapping[str, float],
                   plants: Sequence[ZoneParams], ground_factors: np.ndarray,
                   run: RunParams, nominal: ZoneParams, sensors: SensorParams | None = None,
                   seed: int = 0, first: int = 0,
                   health: HealthParams | None = None) -> list[MemberRecord]:
    """Run every member; one :class:`MemberRecord` per member (publish-rate samples). Each
    member reads its own sensors (``sensors``, ideal when None; noise from ``seed``, one
    stream per member keyed by its index, the first being ``first``: a chunk of a sweep
    reads what the whole batch would). The plant's health monitor (``health``, default
    tolerances when None) checks every member after every step, the integrator's error at
    every published sample, as in a single run."""
    n = len(plants)
    h = run.control_period
    model = ZoneModel(list(plants), h)
    monitor = HealthMonitor(model, list(range(first, first + n)), _ignore, params=health,
                            warn=None)
    x = initial_state(plants[0], batch=n)
    x = dataclasses.replace(x, x=x.x.copy())
    x.x[:, 4] = [p.P_init for p in plants]
    x.x[:, 6] = [p.initial_stroke(scenario.stroke_init) for p in plants]
    plant_dict = dataclasses.asdict(nominal)
    entry = registry.get(controller)
    vectorised = isinstance(entry.factory(entry.defaults, h, plant_dict), PidController)
    if vectorised:  # one controller and one estimator on arrays
        params = with_overrides(entry.defaults, overrides, 'controller.')
        ctrls: list[Any] = [entry.factory(params, h, plant_dict)]
        estimator = zone_estimator(params, ZoneNominal.from_plant(plant_dict), h, batch=n)
    else:
        ctrls = [registry.make(controller, overrides, h, plant_dict) for _ in range(n)]
    seg_grounds = {id(s): _grounds(s.ground, ground_factors) for s in scenario.segments}
    duration = run.duration or scenario.duration
    n_steps, dec = round(duration / h), run.decimation
    rows = []
    bank = SensorBank(sensors or SensorParams(), h, range(first, first + n), False, seed)
    truth = np.empty(2 * n)
    for step in range(n_steps):
        t = step * h
        seg = scenario.segment_at(t)
        grounds = seg_grounds[id(seg)]
        y = model.outputs(x, BatchGround(grounds), t)
        truth[0::2], truth[1::2] = y.pressure, y.stroke
        read = bank.read(step, truth)
        sp = ZoneSetpointData(speed=seg.speed, pressure=seg.pressure)
        if vectorised:
            pressures: Any = read[0::2].copy()  # arrays: the batch estimator's input
            strokes: Any = read[1::2].copy()
            batch_readings = ZoneSensorsData(pressure=pressures, stroke=strokes)
            est = estimator.estimate(batch_readings)
            cmd = ctrls[0].update(t, sp, est)
            estimator.commit(cmd)
            u1, u2 = cmd.pfcv_input, cmd.pprv_input
        else:
            cmds = [c.update(t, sp, z) for c, z in zip(ctrls, bank.zones(), strict=True)]
            u1 = np.array([c.pfcv_input for c in cmds])
            u2 = np.array([c.pprv_input for c in cmds])
        if step % dec == 0:
            rows.append((t, np.array(y.speed, dtype=float), np.array(y.pressure, dtype=float),
                         np.array(y.pprv_pressure, dtype=float), seg.speed, seg.pressure))
        x_next = model.step(x, u1, u2, grounds, t)
        monitor.after_step(t, x, x_next, u1, u2, grounds, estimate=step % dec == 0)
        x = x_next
    t_a = np.array([r[0] for r in rows])
    v, p, p1 = (np.stack([r[i] for r in rows], axis=1) for i in (1, 2, 3))
    vs = np.array([r[4] for r in rows])
    ps = np.array([r[5] for r in rows])
    return [MemberRecord(zone_id=0, t=t_a, speed=v[k], pressure=p[k], pprv_pressure=p1[k],
                         speed_sp=vs, pressure_sp=ps,
                         violations=tuple(sorted(monitor.kinds_by_zone.get(first + k, ()))))
            for k in range(n)]


@dataclasses.dataclass(frozen=True)
class ZoneBatch:
    """Everything a chunk of a zone sweep needs (sent to the workers)."""

    scenario: Scenario
    controller: str
    overrides: Mapping[str, float]
    plants: Sequence[ZoneParams]
    ground_factors: np.ndarray
    run: RunParams
    nominal: ZoneParams
    sensors: SensorParams
    seed: int
    health: HealthParams

    def __call__(self, members: range) -> list[MemberRecord]:
        """The records of ``members`` (a contiguous range of member indices)."""
        sl = slice(members.start, members.stop)
        return simulate_batch(self.scenario, self.controller, self.overrides,
                              self.plants[sl], self.ground_factors[sl], self.run,
                              self.nominal, self.sensors, self.seed, first=members.start,
                              health=self.health)


def pressure_margins(scenario: Scenario, plants: Sequence[ZoneParams],
                     ground_factors: np.ndarray) -> np.ndarray:
    """(members, segments) array of P_sp - P_req, Pa: how far each member's load line at the
    set speed, P_req = (F_f + a v_sp + b)/A, lies below the segment's pressure set point (the
    relief setting of seed 000's compound control). Negative: the relief caps the thrust below
    what the set speed needs — the speed is the relief's, no controller's."""
    out = np.empty((len(plants), len(scenario.segments)))
    for j, seg in enumerate(scenario.segments):
        g = seg.ground
        for k, (p, f) in enumerate(zip(plants, ground_factors, strict=True)):
            out[k, j] = seg.pressure - p.load_pressure(seg.speed, g.a * f[0], g.b * f[1])
    return out


def _stats(vals: Sequence[float | None]) -> dict[str, Any]:
    finite = np.array([v for v in vals if v is not None], dtype=float)
    return ({'n': int(finite.size), 'not_settled': int(len(vals) - finite.size)}
            | ({} if finite.size == 0 else {
                'mean': float(finite.mean()), 'std': float(finite.std()),
                'p5': float(np.percentile(finite, 5)), 'p50': float(np.percentile(finite, 50)),
                'p95': float(np.percentile(finite, 95)), 'min': float(finite.min()),
                'max': float(finite.max())}))


def feasible_summary(scenario: Scenario, records: Sequence[ZoneRecord],
                     margins: np.ndarray) -> list[dict[str, Any]]:
    """Speed metrics per segment over the members whose load line stays below the pressure
    set point there (margin >= 0), with how many members were excluded."""
    per = [analyze_zone(r)['speed'] for r in records]
    out = []
    for i, seg0 in enumerate(per[0]):
        j = scenario.segments.index(scenario.segment_at(seg0['t_start']))
        ok = [k for k in range(len(per)) if margins[k, j] >= 0.0]
        out.append({'t_start': seg0['t_start'], 'members': len(ok),
                     'pressure_limited': len(per) - len(ok),
                     **{m: _stats([per[k][i][m] for k in ok])
                        for m in ('settling_time', 'rms_ss', 'overshoot')}})
    return out


def write_runs_csv(path: Path, scenario: Scenario, records: Sequence[MemberRecord],
                   plants: Sequence[ZoneParams], ground_factors: np.ndarray,
                   vary: Mapping[tuple[str, str], float], margins: np.ndarray) -> None:
    """One row per member: the drawn parameters (SI), and per segment its pressure margin
    and speed settling time / RMS, and the kinds of health violation it had — a bad member
    can be traced and re-run alone."""
    import csv
    plant_names = sorted(n for g, n in vary if g == 'plant')
    ground_names = [n for n in GROUND_FIELDS if ('ground', n) in vary]
    per = [analyze_zone(r)['speed'] for r in records]
    head = (['member', *[f'plant.{n}' for n in plant_names],
             *[f'ground.{n}_factor' for n in ground_names]]
            + [f'{c}_{i}' for i in range(len(per[0]))
               for c in ('pressure_margin_Pa', 'speed_settling_s', 'speed_rms_ss_m_s')]
            + ['health_violations'])
    with path.open('w', newline='') as f:
        w = csv.writer(f)
        w.writerow(head)
        for k, (p, fac) in enumerate(zip(plants, ground_factors, strict=True)):
            row: list[Any] = [k, *[getattr(p, n) for n in plant_names],
                              *[fac[GROUND_FIELDS.index(n)] for n in ground_names]]
            for seg in per[k]:
                j = scenario.segments.index(scenario.segment_at(seg['t_start']))
                row += [margins[k, j], '' if seg['settling_time'] is None
                        else seg['settling_time'], seg['rms_ss']]
            w.writerow([*row, ';'.join(records[k].violations)])


def summary(records: Sequence[ZoneRecord]) -> dict[str, Any]:
    """Distribution (mean, std, p5, p50, p95, min, max) of every metric per segment."""
    per = [analyze_zone(r) for r in records]
    out: dict[str, Any] = {}
    for signal in ('speed', 'pressure'):
        segs = []
        for i, seg0 in enumerate(per[0][signal]):
            stats: dict[str, Any] = {'t_start': seg0['t_start'], 'setpoint': seg0['setpoint']}
            for metric in ('overshoot', 'settling_time', 'iae', 'rms_ss', 'peak_error'):
                vals = np.array([m[signal][i][metric] for m in per], dtype=object)
                finite = np.array([v for v in vals if v is not None], dtype=float)
                stats[metric] = ({'n': int(finite.size), 'not_settled': int(len(vals)
                                                                             - finite.size)}
                                 | ({} if finite.size == 0 else {
                                     'mean': float(finite.mean()), 'std': float(finite.std()),
                                     'p5': float(np.percentile(finite, 5)),
                                     'p50': float(np.percentile(finite, 50)),
                                     'p95': float(np.percentile(finite, 95)),
                                     'min': float(finite.min()), 'max': float(finite.max())}))
            segs.append(stats)
        out[signal] = segs
    return out


@outdir.releasing
def run_montecarlo(scenario_name: str, controller: str, runs: int, vary_items: Sequence[str],
                   seed: int, out: Path, sets: Sequence[str] = (),
                   overwrite: bool = False, sensors: str = 'ideal',
                   scheduler: str | None = None) -> Path:
    """Validate, run the batch (in this process, or in chunks on the Dask cluster at
    ``scheduler``: :mod:`tbm_thrust_sim.sweeps.executor`), write ``out/montecarlo.json``,
    ``runs.csv``
    and ``montecarlo.png`` (an earlier result in ``out`` only with ``overwrite``)."""
    from tbm_thrust_sim.analysis.plots import plot_envelope
    from tbm_thrust_sim.running import run_record
    from tbm_thrust_sim.scenarios import catalog as scenarios
    from tbm_thrust_sim.sweeps import executor as sweep
    if not 1 <= runs <= 100_000:
        raise InputError(f'--runs {runs}: allowed 1 .. 100000')
    scenario = scenarios.get(scenario_name)
    groups = run_record.parse_sets(sets)
    configured = with_overrides(ZoneParams(), groups['plant'], 'plant.')
    nominal = configured.nominal(groups['nominal'])
    sensor_p = sensor_params(sensors, groups['sensors'])
    run = with_overrides(RunParams(), groups['run'], 'run.')
    for g in run_record.SHIELD_ONLY:
        if groups[g]:
            raise InputError(f'--set {g}.*: only for shield scenarios ('
                             + ', '.join(scenarios.SHIELD_SCENARIOS) + ')')
    health = with_overrides(HealthParams(), groups['health'], 'health.')
    registry.make(controller, groups['controller'], run.control_period,
                  dataclasses.asdict(nominal))  # validates name and overrides
    vary = parse_vary(vary_items)
    plants, factors = members(runs, vary, seed, configured)
    SensorBank(sensor_p, run.control_period, [0], False, seed)  # validates the sample steps
    for p in plants:
        check_period(p, run.control_period, scenario.stroke_init)
    batch = ZoneBatch(scenario, controller, groups['controller'], plants, factors, run,
                      nominal, sensor_p, seed, health)
    with sweep.executor(scheduler) as run_members:
        run_record.prepare_out_dir(out, overwrite, 'montecarlo')
        records = run_members(batch, lambda threads: [range(runs)] if threads == 1
                              else sweep.chunks(runs, 4 * threads))
    margins = pressure_margins(scenario, plants, factors)
    result = {'scenario': scenario.name, 'controller': controller, 'runs': runs,
              'seed': seed, 'vary': vary_items, 'scheduler': scheduler, 'overrides': groups,
              'sensors': describe_sensors(sensors, sensor_p, seed),
              'metrics': summary(records),
              'members_with_violations': sum(1 for r in records if r.violations),
              'speed_where_feasible': feasible_summary(scenario, records, margins),
              'versions': run_record.versions(),
              'note': 'metrics from in-memory samples at the publish rate'}
    target = out / 'montecarlo.json'
    target.write_text(json.dumps(result, indent=2) + '\n')
    write_runs_csv(out / 'runs.csv', scenario, records, plants, factors, vary, margins)
    plot_envelope(out / 'montecarlo.png', records,
                  f'{scenario.name} / {controller}: {runs} runs, ' + ', '.join(vary_items))
    return target
