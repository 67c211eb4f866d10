#!/usr/bin/env python3
"""Benchmarks (not tests): real-time factors, per-step costs, memory, whole-process times,
and at the end a table of every goal beside its measured figure, met or not.

    .venv/bin/python scripts/bench.py            # ~5 min on 2 cores
    .venv/bin/python scripts/bench.py --long     # + a full 60-min shield run and both reports

Real-time factor (RTF) = simulated seconds per wall second. Alongside: scipy Radau on the same
zone model (tight tolerances, the reference of the plant tests), so the figures compare as
ratios across machines. Goals: one zone recorded at 100 Hz >= 300x real time (pid and asmc);
the 60-min attitude-rectification-zones run recorded at 20 Hz <= 10 s of wall time (>= 360x),
>= 1000x without recording; a Monte Carlo of 100 such runs >= 5000x in aggregate;
report paper-001 <= 60 s, paper-000 <= 30 s; `tbm-sim analyze` of the hour-long shield bag
<= 3 s (whole process); numba's first-run compile time stated;
columnar recording (BagWriter.write_blocks) <= 1.5x mcap's add_message floor (~3 us/message).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tbm_thrust_control import registry
from tbm_thrust_control.base import ZoneSensorsData, ZoneSetpointData
from tbm_thrust_control.messages import ZONE_STATE, zone_state
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_sim.bags.bag import BagReader, BagWriter
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.reference import simulate_reference
from tbm_thrust_sim.plant.zone import ZoneModel, initial_state
from tbm_thrust_sim.running import zone_runner as runner
from tbm_thrust_sim.running.shield_runner import (
    allocation_params,
    shield_controllers,
    simulate_shield,
)
from tbm_thrust_sim.scenarios import catalog as scenarios
from tbm_thrust_sim.sweeps import montecarlo

SIM_SECONDS = 20.0
SHIELD_SECONDS = 120.0
N_UPDATES = 20_000
GOALS: list[tuple[str, str, str, bool]] = []
"""(what, measured, goal, met) rows of the final table."""


def goal(what: str, measured: str, target: str, met: bool) -> None:
    GOALS.append((what, measured, target, met))


def whole_process(argv: list[str], env: dict[str, str] | None = None) -> float:
    """Wall time of a command as a user runs it (interpreter start-up and imports included)."""
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def timed(fn: Callable[..., object], *args: object) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


class NoRecording:
    """A block writer that drops every block: the compiled loops' "no recording" (their
    samples are still gathered, not encoded). Without it a plain sink gets one message
    dict per topic and sample."""

    def write_blocks(self, *args: object, **kwargs: object) -> None:
        """Drop the block."""


NO_RECORDING = NoRecording()


def ignore(*args: object) -> None:
    """A sink that records nothing."""


def row(name: str, sim_s: float, wall: float, steps: int, goal: str = '') -> None:
    print(f'{name:52} {sim_s / wall:9.1f}x {wall / steps * 1e6:9.1f} us/step  {goal}')


def zone_runs() -> None:
    plant, run = ZoneParams(), runner.RunParams(duration=SIM_SECONDS)
    for scen in scenarios.SCENARIOS.values():
        for ctrl in registry.ZONE_CONTROLLERS:
            c = runner.build_controller(ctrl, {}, plant, run)
            wall = timed(lambda s=scen, c=c: runner.simulate(s, c, plant, run, ignore,
                                                             blocks=NO_RECORDING))
            row(f'zone {scen.name} / {ctrl} (no recording)', SIM_SECONDS, wall,
                round(SIM_SECONDS / run.control_period), 'goal >= 200x')


def zone_recorded() -> None:
    """One zone through the whole of ``tbm-sim run`` (bag at 100 Hz, run.json, health)."""
    from tbm_thrust_sim.api import run_scenario
    for ctrl in ('pid', 'asmc'):
        with tempfile.TemporaryDirectory() as d:
            wall = timed(lambda c=ctrl, d=d: run_scenario(
                'speed-regulation', c, Path(d) / 'r', sets=[f'run.duration={SIM_SECONDS}'],
                progress=False))
        rtf = SIM_SECONDS / wall
        row(f'zone speed-regulation / {ctrl}, tbm-sim run, bag at 100 Hz', SIM_SECONDS, wall,
            round(SIM_SECONDS / 1e-3), 'goal >= 300x')
        goal(f'one zone recorded at 100 Hz, `{ctrl}`', f'{rtf:.0f}x', '>= 300x', rtf >= 300)


def recording() -> None:
    plant, run = ZoneParams(), runner.RunParams(duration=SIM_SECONDS)
    scen = scenarios.get('speed-regulation')
    c = runner.build_controller('pid', {}, plant, run)
    with tempfile.TemporaryDirectory() as d, BagWriter(Path(d) / 'b.mcap') as w:
        wall = timed(lambda: runner.simulate(scen, c, plant, run, w.write, blocks=w))
    row('zone speed-regulation / pid, recording 5 topics at 100 Hz', SIM_SECONDS, wall,
        round(SIM_SECONDS / run.control_period))
    model = ZoneModel(plant, 1e-3)
    y = model.outputs(initial_state(plant), scen.segments[0].ground, 0.0)
    n = 50_000
    with tempfile.TemporaryDirectory() as d, BagWriter(Path(d) / 'b.mcap') as w:
        wall = timed(lambda: [w.write('/tbm/zone_0/state', ZONE_STATE,
                                      zone_state(k * 10_000_000, 0, y), k * 10_000_000)
                              for k in range(n)])
    print(f'{"bag writer, ZoneState (flat CDR encoder)":52} {n / wall:9.0f} messages/s')


def recording_columns() -> None:
    """The five zone topics at 100 Hz (60 s: 6000 samples, 30 000 messages) into a bag:
    write() of the dicts ``publish_zone`` builds per sample, against record_zone_block's
    columns (BagWriter.write_blocks) in blocks of 100 and 1000 samples; the floor is mcap's
    Writer.add_message alone (the bytes ready). Best of 3."""
    from types import SimpleNamespace

    from tbm_thrust_control.base import ControllerStatus, ZoneCommandData
    from tbm_thrust_sim.running.record_blocks import record_zone_block
    n = 6000
    rng = np.random.default_rng(0)
    stamps = np.arange(n, dtype=np.int64) * 10_000_000
    state = {k: rng.normal(size=n) for k in (
        'pressure', 'speed', 'stroke', 'pfcv_flow', 'pprv_flow', 'pprv_pressure', 'load_force',
        'pfcv_flow_rate', 'pprv_pressure_rate')}
    state['rejected_commands'] = np.zeros(n)
    sensors = {'pressure': rng.normal(size=n), 'stroke': rng.normal(size=n)}
    setpoint = {'speed': rng.normal(size=n), 'pressure': rng.normal(size=n)}
    command = {'pfcv_input': rng.random(n), 'pprv_input': rng.random(n)}
    status = {'sliding_surface': rng.normal(size=(n, 1)), 'estimates': rng.normal(size=(n, 3)),
              'saturated': np.zeros(n), 'rejected_inputs': np.zeros(n)}
    ys = [SimpleNamespace(**{k: float(v[i]) for k, v in state.items()}) for i in range(n)]

    def dicts(w: BagWriter) -> None:
        for i in range(n):
            runner.publish_zone(
                w.write, int(stamps[i]), 0, ys[i],
                ZoneSensorsData(sensors['pressure'][i], sensors['stroke'][i]),
                ZoneSetpointData(setpoint['speed'][i], setpoint['pressure'][i]),
                ZoneCommandData(command['pfcv_input'][i], command['pprv_input'][i]), 'asmc',
                ControllerStatus(tuple(status['sliding_surface'][i]),
                                 tuple(status['estimates'][i]), False, 0))

    def blocks(size: int) -> Callable[[BagWriter], None]:
        def write(w: BagWriter) -> None:
            for a in range(0, n, size):
                cut = slice(a, a + size)
                record_zone_block(w, 0, 'asmc', stamps[cut],
                                  *({k: v[cut] for k, v in cols.items()}
                                    for cols in (state, sensors, setpoint, command, status)))
        return write

    def floor(w: BagWriter) -> None:
        """add_message of the very records the columnar path writes, the bytes ready."""
        for args in ready:
            w._writer.add_message(*args)

    with tempfile.TemporaryDirectory() as d, BagWriter(Path(d) / 'b.mcap') as w:
        blocks(1000)(w)  # the records, read back below
        path = w.path
        w.close()
        with BagReader(path) as reader:
            ready = [(r.channel_id, r.log_time, bytes(r.data), r.publish_time, r.sequence)
                     for _, _, r in reader.records()]
        topics = {c.id: (c.topic, s.name if s else '') for c, s in reader.channels().values()}

    cases = [('write() of publish_zone dicts', dicts),
             ('record_zone_block, blocks of 100 samples', blocks(100)),
             ('record_zone_block, blocks of 1000 samples', blocks(1000)),
             ('floor: mcap Writer.add_message alone', floor)]
    walls: dict[str, list[float]] = {label: [] for label, _ in cases}
    for _ in range(5):  # round robin, best of 5: the machine is shared
        for label, fn in cases:
            with tempfile.TemporaryDirectory() as d, BagWriter(Path(d) / 'b.mcap') as w:
                if fn is floor:
                    for cid in sorted(topics):
                        w._type(topics[cid][1])
                        assert w._channel(topics[cid][0], topics[cid][1]) == cid
                walls[label].append(timed(fn, w))
    floor_us = min(walls[cases[-1][0]]) / len(ready) * 1e6
    for label, _ in cases:
        us = min(walls[label]) / len(ready) * 1e6
        print(f'{"5 zone topics at 100 Hz, " + label:62} {1e6 / us:9.0f} messages/s '
              f'{us:6.2f} us/message  ({us / floor_us:.2f}x floor)')
        if label.endswith('1000 samples'):
            goal('columnar recording, 5 zone topics at 100 Hz (blocks of 1000)',
                 f'{us:.2f} us/message = {us / floor_us:.2f}x the add_message floor'
                 f' ({floor_us:.2f} us)', '<= 1.5x floor', us <= 1.5 * floor_us)


def controller_costs() -> None:
    plant = dataclasses.asdict(ZoneParams())
    y = ZoneSensorsData(pressure=63.7e5, stroke=0.1)
    sp = ZoneSetpointData(speed=0.5e-3, pressure=64e5)
    for name in registry.ZONE_CONTROLLERS:
        c = registry.make(name, {}, 1e-3, plant)
        wall = timed(lambda c=c: [c.update(k * 1e-3, sp, y) for k in range(N_UPDATES)])
        print(f'{"controller " + name + ".update()":52} {wall / N_UPDATES * 1e6:9.2f} us/step')


def shield_runs() -> None:
    """The shield without recording over its first SHIELD_SECONDS (the loop's cost per
    step is constant over the hour: the ratio stands for the 60-min run)."""
    plant, att = ZoneParams(), AttitudeParams()
    run = runner.RunParams(duration=SHIELD_SECONDS)
    for name in ('attitude-rectification', 'attitude-rectification-zones'):
        scen = scenarios.SHIELD_SCENARIOS[name]
        for ctrl in ('pid', 'asmc'):
            zcs, ac = shield_controllers(scen, ctrl, 'smc', plant, att, run)
            alloc = allocation_params({}, att, plant)
            wall = timed(lambda s=scen, z=zcs, a=ac, al=alloc: simulate_shield(
                s, z, a, plant, att, al, run, ignore, blocks=NO_RECORDING))
            rtf = SHIELD_SECONDS / wall
            row(f'4 zones + attitude {name} / {ctrl}, no recording', SHIELD_SECONDS, wall,
                round(SHIELD_SECONDS / run.control_period), 'goal >= 1000x')
            if name.endswith('zones'):
                goal(f'zones run without recording, `{ctrl}` zones ({SHIELD_SECONDS:.0f} s)',
                     f'{rtf:.1f}x',
                     '>= 1000x', rtf >= 1000)


def fusion_cost() -> None:
    """The fused attitude estimator's step inside a compiled loop (what the compiled shield
    loop calls every 1 ms step): a shield rotating slowly with the 10 rad/s tone, 1 Hz fixes
    1 s late, over 600 s; per step. The internal model adds a few multiplications to the
    attitude kernel (not separated)."""
    from numba import njit

    from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion, FusionParams
    from tbm_thrust_control.kernels import fusion_kernel as fk

    @njit(cache=False)
    def loop(cfg: np.ndarray, st: np.ndarray, n: int) -> float:
        s = np.empty(4)
        b = np.ones(4)
        acc = 0.0
        for k in range(n):
            th = 1e-3 * np.sin(1e-3 * k * 1e-3) + 3e-5 * np.sin(10.0 * k * 1e-3)
            s[0], s[2] = 0.5 + 2.835 * th, 0.5 - 2.835 * th
            s[1], s[3] = 0.5, 0.5
            fresh = 1.0 if k % 1000 == 0 and k >= 1000 else 0.0
            p, _ = fk.fusion_step(cfg, st, s, b, th, 0.0, 1000.0, fresh, np.nan, 0.0)
            acc += p
        return acc

    f = AttitudeFusion(FusionParams(), 1e-3, 0.9 * 3.15)
    loop(f.cfg, f.st.copy(), 10)  # compile
    n = 600_000
    wall = timed(loop, f.cfg, f.st.copy(), n)
    print(f'{"fused attitude estimator step (compiled loop)":52} {wall / n * 1e9:9.1f} ns/step'
          '  goal <= 500 ns')
    goal('fused attitude estimator, per 1 ms step in a compiled loop',
         f'{wall / n * 1e9:.0f} ns', '<= 500 ns', wall / n <= 0.5e-6)


def shield_recorded(long: bool, keep: Path) -> None:
    """The 60-min attitude-rectification-zones run through ``tbm-sim run`` (bag at 20 Hz):
    its first SHIELD_SECONDS, the hour extrapolated (the loop's cost per step is constant),
    or the whole hour with --long (its run directory left in ``keep``)."""
    from tbm_thrust_sim.api import run_scenario
    seconds = 3600.0 if long else SHIELD_SECONDS
    with tempfile.TemporaryDirectory() as d:
        out = keep if long else Path(d) / 'r'
        wall = timed(lambda: run_scenario('attitude-rectification-zones', 'pid', out,
                                          sets=[f'run.duration={seconds}'], progress=False))
    row(f'zones run, tbm-sim run, bag at 20 Hz, {seconds:.0f} s', seconds, wall,
        round(seconds / 1e-3), 'goal >= 360x')
    hour = wall * 3600.0 / seconds
    how = 'measured' if long else f'from {seconds:.0f} s'
    goal('60-min `attitude-rectification-zones` recorded at 20 Hz, wall time',
         f'{hour:.0f} s ({how})', '<= 10 s', hour <= 10)


def analyze_hour(run: Path) -> None:
    """`tbm-sim analyze --json` of the 60-min attitude-rectification-zones bag (pid + smc,
    1.8 M messages, 75 MB), whole process, three times (the bag in the page cache). The run
    is recorded here unless --long left one."""
    if not run.exists():
        from tbm_thrust_sim.api import run_scenario
        run_scenario('attitude-rectification-zones', 'pid', run, progress=False)
    tbm = str(Path(sys.executable).with_name('tbm-sim'))

    def cpu() -> float:
        use = resource.getrusage(resource.RUSAGE_CHILDREN)
        return use.ru_utime + use.ru_stime
    before = cpu()
    walls = sorted(whole_process([tbm, 'analyze', str(run), '--json']) for _ in range(3))
    used = (cpu() - before) / 3
    print(f'{"tbm-sim analyze, 60-min shield bag (3 times)":52} {walls[1]:9.2f} s median  '
          f'({walls[0]:.2f} .. {walls[2]:.2f} s; CPU {used:.2f} s each)  goal <= 3 s')
    goal('`tbm-sim analyze` of the 60-min shield bag, whole process',
         f'{walls[1]:.2f} s (median of 3, {walls[0]:.2f} .. {walls[2]:.2f}; CPU {used:.2f} s)',
         '<= 3 s', walls[1] <= 3.0)


def shield_montecarlo() -> None:
    """4 members of attitude-rectification-zones, 300 s each, in-process and on a local Dask
    cluster (one worker per core); start-up included."""
    from tbm_thrust_sim.sweeps.montecarlo_shield import run_montecarlo_shield
    n, seconds = 4, 300.0
    for scheduler in (None, 'local'):
        with tempfile.TemporaryDirectory() as d:
            wall = timed(lambda d=d, s=scheduler: run_montecarlo_shield(
                'attitude-rectification-zones', 'pid', 'smc', n, ['plant.V_dead=±20%'], 0,
                Path(d) / 'mc', sets=[f'run.duration={seconds}'], scheduler=s))
        agg = n * seconds / wall
        label = 'in-process' if scheduler is None else 'Dask LocalCluster'
        print(f'{"shield montecarlo, 4 x 300 s, " + label:52} {agg:9.1f}x aggregate '
              '(start-up included)  goal >= 5000x')
        goal(f'shield Monte Carlo, aggregate ({label}, 4 x 300 s)', f'{agg:.1f}x', '>= 5000x',
             agg >= 5000)


def compile_time() -> None:
    """numba's first runs (empty cache: the zone loop, then the shield loop) against cached
    runs of the same short commands."""
    tbm = str(Path(sys.executable).with_name('tbm-sim'))
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as d:
        env = {**os.environ, 'NUMBA_CACHE_DIR': cache}
        walls = []
        for scenario in ('speed-regulation', 'attitude-rectification-zones'):
            argv = [tbm, 'run', scenario, '--set', 'run.duration=0.1', '--overwrite',
                    '--out', f'{d}/r']
            walls.append((scenario, whole_process(argv, env), whole_process(argv, env)))
    for scenario, first, cached in walls:
        print(f'{"tbm-sim run " + scenario + " (0.1 s), first / cached":52} {first:9.1f} s / '
              f'{cached:.1f} s  (compile ~{first - cached:.1f} s)')
    total = sum(first - cached for _, first, cached in walls)
    goal('numba compilation, first runs (cached afterwards)',
         f'{total:.1f} s (zone loop {walls[0][1] - walls[0][2]:.1f} s, then the shield loop '
         f'{walls[1][1] - walls[1][2]:.1f} s; cached runs {walls[0][2]:.1f} / '
         f'{walls[1][2]:.1f} s)', 'stated', True)


def readme_commands(long: bool) -> None:
    """Whole-process wall time of the README's main commands."""
    tbm = str(Path(sys.executable).with_name('tbm-sim'))
    with tempfile.TemporaryDirectory() as d:
        out = f'{d}/speed-regulation-pid'
        for argv in ([tbm, 'run', 'speed-regulation', '--controller', 'pid', '--out', out],
                     [tbm, 'analyze', out], [tbm, 'plot', out]):
            wall = whole_process(argv)
            print(f'{" ".join(["tbm-sim", *argv[1:3]]):52} {wall:9.1f} s whole process')
        if long:
            wall = whole_process([tbm, 'run', 'drive-s-curve', '--out', f'{d}/drive'])
            print(f'{"tbm-sim run drive-s-curve (3 rings)":52} {wall:9.0f} s whole process')
            goal('`tbm-sim run drive-s-curve` (3 rings, 3750 s simulated)', f'{wall:.0f} s',
                 '<= 60 s', wall <= 60.0)
            for paper, target in (('paper-000', 30.0), ('paper-001', 60.0),
                                  ('steering', 180.0)):
                wall = whole_process([tbm, 'report', paper, '--out', f'{d}/{paper}'])
                print(f'{"tbm-sim report " + paper:52} {wall:9.0f} s whole process')
                goal(f'`report {paper}`', f'{wall:.0f} s', f'<= {target:.0f} s',
                     wall <= target)


def batch() -> None:
    scen = scenarios.get('speed-regulation')
    nominal = ZoneParams()
    run = runner.RunParams(duration=SIM_SECONDS)
    plants, factors = montecarlo.members(100, {('plant', 'V_dead'): 0.2}, 0, nominal)
    wall = timed(lambda: montecarlo.simulate_batch(scen, 'pid', {}, plants, factors, run,
                                                   nominal))
    print(f'{"batch of 100 speed-regulation / pid (aggregate)":52} '
          f'{100 * SIM_SECONDS / wall:9.1f}x {wall / (SIM_SECONDS / 1e-3) * 1e6:9.1f} '
          'us/step (all 100)  goal >= 2000x')


def reference() -> None:
    p = ZoneParams()
    g = scenarios.get('speed-regulation').segments[0].ground
    cmds = [(0.3, 0.3)] * 1000  # 1 s
    wall_ref = timed(lambda: simulate_reference(p, initial_state(p), cmds, g, 1e-3))
    model = ZoneModel(p, 1e-3)

    def ours() -> None:
        x = initial_state(p)
        for n, (a, b) in enumerate(cmds):
            x = model.step(x, a, b, g, n * 1e-3)
    wall = timed(ours)
    row('zone plant alone, our integrator', 1.0, wall, 1000)
    row('zone plant alone, scipy Radau rtol 1e-10 (reference)', 1.0, wall_ref, 1000,
        f'ours / Radau = {wall_ref / wall:.0f}x faster')


def memory(long: bool) -> None:
    seconds = [60, 300] + ([3600] if long else [])
    for s in seconds:
        with tempfile.TemporaryDirectory() as d:
            code = ('import resource, sys; from pathlib import Path; '
                    'from tbm_thrust_sim.api import run_scenario; '
                    f"run_scenario('attitude-rectification-zones', 'pid', Path('{d}/r'), "
                    f"sets=['run.duration={s}'], progress=False); "
                    'print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)')
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                                 check=True)
            wall = time.perf_counter() - t0
            size = sum(f.stat().st_size for f in Path(d, 'r').iterdir())
        print(f'{"peak RSS, zones run of " + str(s) + " s recorded at 20 Hz":52} '
              f'{int(out.stdout.split()[-1]) / 1024:9.0f} MiB  (wall {wall:.0f} s, '
              f'bag {size / 2**20:.0f} MiB)')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--long', action='store_true',
                        help='also a full 60-min shield run, its peak memory, and both reports '
                             '(~1 h)')
    args = parser.parse_args()
    import numba
    print(f'machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; '
          f'Python {platform.python_version()}, numpy {np.__version__}, '
          f'numba {numba.__version__}')
    print(f'maxrss so far {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB')
    # warm up (compile, or load from numba's cache) the compiled loops once
    runner.simulate(scenarios.get('speed-regulation'),
                    runner.build_controller('pid', {}, ZoneParams(), runner.RunParams()),
                    ZoneParams(), runner.RunParams(duration=0.01), lambda *a: None)
    warm = scenarios.SHIELD_SCENARIOS['attitude-rectification-zones']
    warm_run = runner.RunParams(duration=0.01)
    zcs, ac = shield_controllers(warm, 'pid', 'smc', ZoneParams(), AttitudeParams(), warm_run)
    simulate_shield(warm, zcs, ac, ZoneParams(), AttitudeParams(),
                    allocation_params({}, AttitudeParams(), ZoneParams()), warm_run, ignore)
    print(f'{"":52} {"RTF":>10} {"cost":>16}')
    reference()
    zone_runs()
    controller_costs()
    recording()
    recording_columns()
    zone_recorded()
    shield_runs()
    fusion_cost()
    with tempfile.TemporaryDirectory() as hour:
        shield_recorded(args.long, Path(hour) / 'r')
        analyze_hour(Path(hour) / 'r')
    batch()
    shield_montecarlo()
    compile_time()
    readme_commands(args.long)
    memory(args.long)
    print('\n| goal | measured | target | |\n|---|---|---|---|')
    for what, measured, target, met in GOALS:
        print(f'| {what} | {measured} | {target} | {"met" if met else "**not met**"} |')
    if not args.long:
        print('| `report paper-000` / `report paper-001` | run with --long | <= 30 s / <= 60 s '
              '| not measured here |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
