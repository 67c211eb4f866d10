#!/usr/bin/env python3
"""Benchmarks (not tests): print a table of real-time factors, per-step costs and memory.

    .venv/bin/python scripts/bench.py            # ~2 min on 2 cores
    .venv/bin/python scripts/bench.py --long     # + peak memory of a full 60-min shield run

Real-time factor (RTF) = simulated seconds per wall second. Alongside: scipy Radau on the same
zone model (tight tolerances, the reference of the plant tests), so the figures compare as
ratios across machines. Goals (issue 6): one zone at 1 kHz >= 200x real time, 4 zones +
attitude >= 100x, a batch of 100 speed-regulation runs >= 2000x in aggregate.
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
from tbm_thrust_sim import montecarlo, runner, scenarios
from tbm_thrust_sim.attitude import AttitudeParams
from tbm_thrust_sim.bag import BagWriter
from tbm_thrust_sim.messages import ZONE_STATE, zone_state
from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.reference import simulate_reference
from tbm_thrust_sim.shield_runner import allocation_params, shield_controllers, simulate_shield
from tbm_thrust_sim.zone import ZoneModel, initial_state

SIM_SECONDS = 20.0
N_UPDATES = 20_000


def timed(fn: Callable[..., object], *args: object) -> float:
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


def ignore(*args: object) -> None:
    """A sink that records nothing."""


def row(name: str, sim_s: float, wall: float, steps: int, goal: str = '') -> None:
    print(f'{name:52} {sim_s / wall:9.1f}x {wall / steps * 1e6:9.1f} us/step  {goal}')


def zone_runs() -> None:
    plant, run = ZoneParams(), runner.RunParams(duration=SIM_SECONDS)
    for scen in scenarios.SCENARIOS.values():
        for ctrl in registry.ZONE_CONTROLLERS:
            c = runner.build_controller(ctrl, {}, plant, run)
            wall = timed(runner.simulate, scen, c, plant, run, ignore)
            row(f'zone {scen.name} / {ctrl} (no recording)', SIM_SECONDS, wall,
                round(SIM_SECONDS / run.control_period), 'goal >= 200x')


def recording() -> None:
    plant, run = ZoneParams(), runner.RunParams(duration=SIM_SECONDS)
    scen = scenarios.get('speed-regulation')
    c = runner.build_controller('pid', {}, plant, run)
    with tempfile.TemporaryDirectory() as d, BagWriter(Path(d) / 'b.mcap') as w:
        wall = timed(runner.simulate, scen, c, plant, run, w.write)
    row('zone speed-regulation / pid, recording 4 topics at 100 Hz', SIM_SECONDS, wall,
        round(SIM_SECONDS / run.control_period))
    model = ZoneModel(plant, 1e-3)
    y = model.outputs(initial_state(plant), scen.segments[0].ground, 0.0)
    n = 50_000
    with tempfile.TemporaryDirectory() as d, BagWriter(Path(d) / 'b.mcap') as w:
        wall = timed(lambda: [w.write('/tbm/zone_0/state', ZONE_STATE,
                                      zone_state(k * 10_000_000, 0, y), k * 10_000_000)
                              for k in range(n)])
    print(f'{"bag writer, ZoneState (flat CDR encoder)":52} {n / wall:9.0f} messages/s')


def controller_costs() -> None:
    plant = dataclasses.asdict(ZoneParams())
    y = ZoneSensorsData(pressure=63.7e5, stroke=0.1)
    sp = ZoneSetpointData(speed=0.5e-3, pressure=64e5)
    for name in registry.ZONE_CONTROLLERS:
        c = registry.make(name, {}, 1e-3, plant)
        wall = timed(lambda c=c: [c.update(k * 1e-3, sp, y) for k in range(N_UPDATES)])
        print(f'{"controller " + name + ".update()":52} {wall / N_UPDATES * 1e6:9.2f} us/step')


def shield_runs() -> None:
    plant, att = ZoneParams(), AttitudeParams()
    run = runner.RunParams(duration=SIM_SECONDS)
    for name in ('attitude-rectification', 'attitude-rectification-zones'):
        scen = scenarios.SHIELD_SCENARIOS[name]
        for ctrl in ('pid', 'asmc'):
            zcs, ac = shield_controllers(scen, ctrl, 'smc', plant, att, run)
            alloc = allocation_params({}, att, plant)
            wall = timed(simulate_shield, scen, zcs, ac, plant, att, alloc, run, ignore)
            row(f'4 zones + attitude {name} / {ctrl}', SIM_SECONDS, wall,
                round(SIM_SECONDS / run.control_period), 'goal >= 100x')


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
                        help='also the peak memory of a full 60-min shield run (~10 min)')
    args = parser.parse_args()
    import numba
    print(f'machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; '
          f'Python {platform.python_version()}, numpy {np.__version__}, '
          f'numba {numba.__version__}')
    print(f'maxrss so far {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB')
    # warm up the compiled kernels once
    runner.simulate(scenarios.get('speed-regulation'),
                    runner.build_controller('pid', {}, ZoneParams(), runner.RunParams()),
                    ZoneParams(), runner.RunParams(duration=0.01), lambda *a: None)
    print(f'{"":52} {"RTF":>10} {"cost":>16}')
    reference()
    zone_runs()
    controller_costs()
    recording()
    shield_runs()
    batch()
    memory(args.long)
    return 0


if __name__ == '__main__':
    sys.exit(main())
