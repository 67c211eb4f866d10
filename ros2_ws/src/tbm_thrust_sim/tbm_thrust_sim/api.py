"""Reusable functions behind ``tbm-sim`` (the CLI is thin glue over these, as in ros2cli).

``run_scenario`` validates everything before it touches the output directory, refuses to
overwrite an earlier run unless asked (and then removes its bag and run.json), writes
``run.json`` first (status ``running``), keeps it alive with a heartbeat and updates it at the
end (:mod:`tbm_thrust_sim.runinfo` lists the statuses).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import platform
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from tbm_thrust_control import registry
from tbm_thrust_control.spec import InputError, parse_number
from tbm_thrust_control.swap import (
    Swap,
    SwitchingAttitudeController,
    SwitchingController,
    check_schedule,
    parse_swap,
)
from tbm_thrust_sim import analysis, bag, interrupts, runinfo, runsetup, scenarios
from tbm_thrust_sim import sensors as sensor_models
from tbm_thrust_sim.attitude import AttitudeParams
from tbm_thrust_sim.health import HealthMonitor, HealthViolationError
from tbm_thrust_sim.params import ZoneParams
from tbm_thrust_sim.plots import ZoneSeries, plot_zone_response
from tbm_thrust_sim.runner import Progress, RunParams, build_controller, simulate, zone_model
from tbm_thrust_sim.shield_runner import (
    shield_controllers,
    shield_model,
    simulate_shield,
)

GROUPS, SHIELD_ONLY, DRIVE_ONLY = runsetup.GROUPS, runsetup.SHIELD_ONLY, runsetup.DRIVE_ONLY


def parse_sets(items: Sequence[str]) -> dict[str, dict[str, float]]:
    """``['plant.V_dead=0.005', ...]`` -> ``{'plant': {'V_dead': 0.005}, 'controller': {},
    ...}`` (every group of GROUPS present)."""
    groups: dict[str, dict[str, float]] = {g: {} for g in GROUPS}
    for item in items:
        key, sep, value = item.partition('=')
        group, dot, name = key.strip().partition('.')
        if not sep or not dot or not name:
            raise InputError(f'--set {item!r}: expected KEY=VALUE with KEY one of '
                             + ', '.join(f'{g}.<name>' for g in GROUPS))
        if group not in groups:
            raise InputError(f'--set {item!r}: unknown group {group!r}; allowed: '
                             + ', '.join(GROUPS))
        groups[group][name] = parse_number(key.strip(), value.strip())
    return groups


def versions() -> dict[str, str]:
    """Versions of Python and of the packages a result depends on."""
    out = {'python': platform.python_version()}
    for dist in ('tbm_thrust_sim', 'tbm_thrust_control', 'numpy', 'scipy', 'mcap',
                 'mcap-ros2-support'):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = 'not installed'
    with contextlib.suppress(OSError, subprocess.CalledProcessError):
        out['git'] = subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True,
                                    text=True, check=True,
                                    cwd=Path(__file__).parent).stdout.strip()
    return out


@dataclasses.dataclass(frozen=True)
class RunResult:
    """Where a run wrote its bag and run.json, and how it ended."""

    bag: Path
    run_json: Path
    status: str
    violations: list[dict[str, Any]] = dataclasses.field(default_factory=list)


def prepare_out_dir(out: Path, overwrite: bool, marker: str = 'run.json') -> None:
    """Create ``out`` (writable) or raise :class:`InputError`; never clobber a result
    silently: ``out`` holding ``marker`` (or, for a run, a bag) needs ``overwrite``."""
    if out.exists() and not out.is_dir():
        raise InputError(f'--out {out}: exists and is not a directory')
    held = (out / marker).exists() or (marker == 'run.json' and any(out.glob('*.mcap')))
    if out.is_dir() and not overwrite and held:
        what = 'a run' if marker == 'run.json' else f'a result ({marker})'
        raise InputError(f'--out {out}: already holds {what}; choose another directory or '
                         'pass --overwrite')
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / '.write-test'
        probe.write_bytes(b'')
        probe.unlink()
        if overwrite and marker == 'run.json':  # the earlier run goes: bag(s), run.json
            for old in [*out.glob('*.mcap'), out / 'run.json']:
                old.unlink(missing_ok=True)
    except OSError as exc:
        raise InputError(f'--out {out}: not writable ({exc.strerror or exc})') from None


_write_json = runinfo.write_json


def require_complete(result: RunResult) -> None:
    """For a run inside a larger job (a report): an interrupted run interrupts the job
    (KeyboardInterrupt); one that left the model is an :class:`InputError` naming it."""
    if result.status == 'interrupted':
        raise KeyboardInterrupt
    if result.status != 'complete':
        kinds = ', '.join(v['kind'] for v in result.violations)
        raise InputError(f'{result.run_json}: status {result.status} ({kinds}); a report is '
                         'built from runs inside the model only')


def prepare_report_dir(out: Path, overwrite: bool) -> None:
    """Like :func:`prepare_out_dir` for a report: ``report.md`` or ``runs/`` in ``out``
    (an earlier report, finished or not) needs ``overwrite``."""
    if out.is_dir() and not overwrite and ((out / 'report.md').exists()
                                           or (out / 'runs').exists()):
        raise InputError(f'--out {out}: already holds a report (report.md or runs/); choose '
                         'another directory or pass --overwrite')
    prepare_out_dir(out, True, marker='report.md')


def worker_init(parent: int) -> None:
    """Initializer of a report's worker processes: SIGTERM interrupts the run like Ctrl-C
    (the bag closed, run.json ``interrupted``), and a worker whose parent died (SIGKILL)
    interrupts itself and exits instead of simulating on as an orphan."""
    interrupts.install()

    def _watch() -> None:
        time.sleep(1.0)
        while os.getppid() == parent:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30.0)  # time to close the bag; then go whatever happens
        os._exit(1)

    threading.Thread(target=_watch, daemon=True, name='parent-watch').start()


def _params_dict(obj: Any) -> dict[str, Any] | None:
    return (dataclasses.asdict(obj) if dataclasses.is_dataclass(obj)
            and not isinstance(obj, type) else None)


def run_scenario(scenario_name: str, controller_name: str, out: Path, *,
                 attitude_controller: str = 'smc', sets: Sequence[str] = (),
                 overwrite: bool = False, argv: Sequence[str] = (),
                 progress: bool = True, sensors: str = 'ideal',
                 seed: int = 0, strict: bool = False, swaps: Sequence[str] = (),
                 steering: str | None = None) -> RunResult:
    """Validate, run one scenario on the embedded runner and record it to ``out``.

    Zone scenarios run one zone with ``controller_name``; shield scenarios run all four
    zones with it plus ``attitude_controller``. The controllers read the sensors of preset
    ``sensors`` (noise seeded by ``seed``) and model the plant by the ``nominal.*`` values
    (default: the plant's). Everything is validated before ``out`` is touched. The health
    monitor checks every step (:mod:`tbm_thrust_sim.health`); with ``strict`` the first
    violation stops the run (status ``stopped-on-violation``). ``swaps``: ``T=CONTROLLER``
    items (``T=zone:…`` / ``T=attitude:…`` in shield scenarios), bumpless hand-overs at those
    times (tbm_thrust_control.swap), recorded in run.json.
    """
    from tbm_thrust_sim import drive
    if scenario_name in drive.DRIVES:  # a drive along a DTA (tbm_thrust_sim.drive_api)
        if swaps:
            raise InputError('--swap: not for drives (' + ', '.join(drive.DRIVES) + ')')
        from tbm_thrust_sim.drive_api import run_drive
        result: RunResult = run_drive(scenario_name, controller_name, out,
                                      attitude_controller=attitude_controller,
                                      steering=steering, sets=sets, overwrite=overwrite,
                                      argv=argv, progress=progress, sensors=sensors, seed=seed,
                                      strict=strict)
        return result
    if steering is not None:
        raise InputError('--steering: only for drives (' + ', '.join(drive.DRIVES) + ')')
    groups = parse_sets(sets)
    setup = runsetup.prepare(scenario_name, controller_name, groups,
                             attitude_controller=attitude_controller, sensors=sensors, seed=seed)
    scenario, plant, nominal, run = setup.scenario, setup.plant, setup.nominal, setup.run
    sensor_p, health_p, shield = setup.sensors, setup.health, setup.shield
    if setup.shield:
        _, attitude, allocation = setup.shield_parts()
        zone_ctrls, att_ctrl = setup.shield_controllers()
        controller = zone_ctrls[0]
    else:
        controller = setup.zone_controller()
    preset = sensor_models.preset(sensors)
    schedule = check_schedule(
        [parse_swap(text, list(registry.ZONE_CONTROLLERS), list(registry.ATTITUDE_CONTROLLERS),
                    shield) for text in swaps], run.duration or scenario.duration,
        run.control_period)
    if schedule and isinstance(scenario, scenarios.ShieldScenario):
        zone_ctrls, att_ctrl = _shield_swaps(schedule, zone_ctrls, att_ctrl, scenario, nominal,
                                             attitude, run, groups, preset)
        controller = zone_ctrls[0]
    elif schedule:
        controller = SwitchingController(controller, [
            (sw.step(run.control_period), functools.partial(
                build_controller, sw.controller,
                _own({**dict(preset.controller), **groups['controller']}, sw.controller),
                nominal, run)) for sw in schedule], run.control_period)
    prepare_out_dir(out, overwrite)
    bag_path = out / f'{scenario.name}.mcap'
    run_json = out / 'run.json'
    ctrl_params = getattr(controller, 'params', None)
    label = f'{scenario.name}/{controller_name}' + (f'+{attitude_controller}' if shield else '')
    info: dict[str, Any] = {
        'scenario': scenario.name, 'scenario_source': scenario.source,
        'controller': controller_name, 'bag': bag_path.name, 'status': 'running',
        'started': runinfo.now_iso(), 'heartbeat': runinfo.now_iso(), 't_reached': 0.0,
        'writer': runinfo.writer_identity(),
        'command': list(argv), 'seed': seed, 'strict': strict, 'overrides': groups,
        'sensors': sensor_models.describe_sensors(sensors, sensor_p, seed),
        'parameters': {
            'plant': dataclasses.asdict(plant), 'nominal': dataclasses.asdict(nominal),
            'run': dataclasses.asdict(run),
            'health': dataclasses.asdict(health_p),
            'controller': _params_dict(ctrl_params)},
        'versions': versions(),
        'scenario_data': dataclasses.asdict(scenario),
        'swaps': [sw.as_dict() for sw in schedule],
    }
    if shield:
        info['attitude_controller'] = attitude_controller
        info['parameters'].update({
            'attitude': dataclasses.asdict(attitude),
            'attitude_controller': _params_dict(getattr(att_ctrl, 'params', None)),
            'allocation': {**dataclasses.asdict(allocation[0]),
                           **dataclasses.asdict(allocation[1])}})
    _write_json(run_json, info)
    wall0 = time.monotonic()
    prog = Progress(label, run.duration or scenario.duration) if progress else None
    status = 'complete'
    with bag.BagWriter(bag_path) as writer:
        beat = runinfo.Heartbeat(run_json, info, writer.write, blocks=writer.write_blocks)
        try:
            if isinstance(scenario, scenarios.ShieldScenario):
                monitor = HealthMonitor(shield_model(scenario, plant, attitude, run),
                                        list(range(4)), beat.sink, params=health_p,
                                        strict=strict)
                info['final_state'] = simulate_shield(scenario, zone_ctrls, att_ctrl, plant,
                                                      attitude, allocation, run, beat.sink,
                                                      prog, health=monitor, sensors=sensor_p,
                                                      seed=seed, blocks=beat)
            else:
                monitor = HealthMonitor(zone_model(plant, run), [int(run.zone_id)], beat.sink,
                                        params=health_p, strict=strict)
                info['final_state'] = simulate(scenario, controller, plant, run, beat.sink,
                                               prog, health=monitor, sensors=sensor_p,
                                               seed=seed, blocks=beat)
        except KeyboardInterrupt:
            status = 'interrupted'
        except HealthViolationError:
            status = 'stopped-on-violation'
        if prog is not None:
            prog.done()
    summary = monitor.summary()
    if status == 'complete' and summary['violations']:
        status = 'complete-with-violations'
    # interrupted: no further than the bag (a compiled block may have run past its samples)
    t_reached = (min(monitor.t_checked, beat.t_reached)
                 if status == 'interrupted' and beat.t_reached > 0.0 else monitor.t_checked)
    info.update(status=status, t_reached=t_reached, heartbeat=runinfo.now_iso(),
                **summary)
    info['wall_time_s'] = round(time.monotonic() - wall0, 3)
    _write_json(run_json, info)
    return RunResult(bag=bag_path, run_json=run_json, status=status,
                     violations=summary['violations'])


def _own(overrides: Mapping[str, float], name: str) -> dict[str, float]:
    """The overrides that zone controller ``name``'s parameter set has."""
    defaults = registry.get(name).defaults
    return {k: v for k, v in overrides.items() if hasattr(defaults, k)}


def _shield_swaps(schedule: Sequence[Swap], zone_ctrls: list[Any], att_ctrl: Any,
                  scenario: scenarios.ShieldScenario, nominal: ZoneParams,
                  attitude: AttitudeParams, run: RunParams, groups: Mapping[str, Any],
                  preset: Any) -> tuple[list[Any], Any]:
    """Switching wrappers around a shield run's controllers for its swap schedule."""
    h = run.control_period

    def build(zone: str, att: str) -> tuple[list[Any], Any]:
        return shield_controllers(scenario, zone, att, nominal, attitude, run,
                                  _own(groups['controller'], zone),
                                  groups['attitude_controller'], preset.controller,
                                  preset.attitude_controller)

    zone_sw = [sw for sw in schedule if sw.target == 'zone']
    att_sw = [sw for sw in schedule if sw.target == 'attitude']
    zones = [SwitchingController(zc, [(sw.step(h), functools.partial(
        lambda name, i: build(name, 'smc')[0][i], sw.controller, i)) for sw in zone_sw], h)
        if zone_sw else zc for i, zc in enumerate(zone_ctrls)]
    if att_sw:
        att_ctrl = SwitchingAttitudeController(att_ctrl, [(sw.step(h), functools.partial(
            lambda name: build(zone_ctrls[0].name, name)[1], sw.controller))
            for sw in att_sw], h)
    return zones, att_ctrl


def plot_shield_bag(bag_file: Path, folder: Path, *, allow_truncated: bool = False,
                    area: float = ZoneParams.A) -> list[Path]:
    """Seed 001-style figures of a shield bag, one per plane (error envelopes over the run,
    a zoom of its end, the steering zones' thrusts); returns the paths written."""
    from tbm_thrust_sim.plots import AttitudeSeries, plot_attitude
    from tbm_thrust_sim.report_paper001 import PAPER_BAND
    records, _ = analysis.load_attitude_runs(bag_file, allow_truncated=allow_truncated)
    written = []
    for k, rec in enumerate(records):
        run = f'_run{k + 1}' if len(records) > 1 else ''
        for plane, idx, labels in (('pitch', (0, 2), ('top', 'bottom')),
                                   ('yaw', (1, 3), ('right', 'left'))):
            series = [AttitudeSeries(label=bag_file.stem, t=rec.t, angle=getattr(rec, plane),
                                     angle_sp=getattr(rec, f'{plane}_sp'),
                                     rate=getattr(rec, f'{plane}_rate'),
                                     forces=rec.zone_pressure[:, list(idx)] * area)]
            title = f'{bag_file.stem}: {plane}' + (
                f', run {k + 1} of {len(records)}' if run else '')
            written.append(plot_attitude(folder / f'{bag_file.stem}{run}_{plane}.png', plane,
                                         series, labels, title, band=PAPER_BAND[plane]))
    return written


def plot_bag(path: Path, out: Path | None = None, *, allow_truncated: bool = False,
             warn: Callable[[str], None] | None = None) -> list[Path]:
    """One Fig. 5-style PNG per zone in the bag (zone runs), or one per plane (shield
    runs); returns the paths written. A bag holding several runs (a restart) gets one
    figure per zone and run (``_run<k>`` in the name), and ``warn`` is told so."""
    bag_file = bag.bag_file(path)
    if analysis.is_shield_bag(bag_file, allow_truncated=allow_truncated):
        folder = bag_file.parent if out is None else (out.parent if out.suffix == '.png'
                                                      else out)
        folder.mkdir(parents=True, exist_ok=True)
        written = plot_shield_bag(bag_file, folder, allow_truncated=allow_truncated)
        if warn is not None and any('_run' in p.stem for p in written):
            warn(f'{bag_file}: several runs (the stamps go back: a restart); one figure '
                 'per run')
        return written
    zr = analysis.load_zone_runs(path, allow_truncated=allow_truncated)
    if zr.note() and warn is not None:
        warn(f'{bag_file}: {zr.note()}')
    written = []
    several = len(zr.runs) > 1
    for k, zones in enumerate(zr.runs):
        run = f'_run{k + 1}' if several else ''
        for zid, z in zones.items():
            if out is not None and out.suffix == '.png' and len(zones) == 1 and not several:
                target = out
            else:
                folder = bag_file.parent if out is None else (
                    out.parent if out.suffix == '.png' else out)
                target = folder / f'{bag_file.stem}{run}_zone{zid}.png'
            title = (f'{bag_file.stem} — zone {zid}'
                     + (f', run {k + 1} of {len(zr.runs)}' if several else '')
                     + (' (truncated bag)' if zr.truncated else ''))
            series = ZoneSeries(label=f'zone {zid}', t=z.t, speed=z.speed,
                                speed_sp=z.speed_sp, pressure=z.pressure,
                                pressure_sp=z.pressure_sp, pprv_pressure=z.pprv_pressure)
            written.append(plot_zone_response(target, [series], title))
    return written
