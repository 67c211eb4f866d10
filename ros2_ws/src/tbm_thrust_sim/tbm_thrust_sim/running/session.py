"""One scenario run on the embedded runner and recorded: bag + run.json.

:func:`run_scenario` validates everything before it touches the output directory, refuses to
overwrite an earlier run unless asked (and then removes its bag and run.json), writes
``run.json`` first (status ``running``), keeps it alive with a heartbeat and updates it at the
end (:mod:`tbm_thrust_sim.bags.runinfo` lists the statuses). Drives along a tunnel axis go to
:mod:`tbm_thrust_sim.running.drive_runner`.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tbm_thrust_control import registry
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_control.swap import (
    Swap,
    SwitchingAttitudeController,
    SwitchingController,
    check_schedule,
    parse_swap,
)
from tbm_thrust_sim.bags import bag, interrupts, runinfo
from tbm_thrust_sim.plant import sensors as sensor_models
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.health import HealthMonitor, HealthViolationError
from tbm_thrust_sim.running import outdir, runsetup
from tbm_thrust_sim.running.drive_runner import run_drive
from tbm_thrust_sim.running.run_record import (
    RunResult,
    params_dict,
    parse_sets,
    prepare_out_dir,
    versions,
)
from tbm_thrust_sim.running.shield_runner import shield_controllers, shield_model, simulate_shield
from tbm_thrust_sim.running.zone_runner import (
    Progress,
    RunParams,
    build_controller,
    simulate,
    zone_model,
)
from tbm_thrust_sim.scenarios import catalog as scenarios
from tbm_thrust_sim.scenarios import drive


@outdir.releasing
def run_scenario(scenario_name: str, controller_name: str, out: Path, *,
                 attitude_controller: str = 'smc', sets: Sequence[str] = (),
                 overwrite: bool = False, argv: Sequence[str] = (),
                 progress: bool = True, sensors: str = 'ideal',
                 seed: int = 0, strict: bool = False, swaps: Sequence[str] = (),
                 steering: str | None = None, alignment: str | None = None) -> RunResult:
    """Validate, run one scenario on the embedded runner and record it to ``out``.

    Zone scenarios run one zone with ``controller_name``; shield scenarios run all four
    zones with it plus ``attitude_controller``. The controllers read the sensors of preset
    ``sensors`` (noise seeded by ``seed``) and model the plant by the ``nominal.*`` values
    (default: the plant's). Everything is validated before ``out`` is touched. The health
    monitor checks every step (:mod:`tbm_thrust_sim.plant.health`); with ``strict`` the first
    violation stops the run (status ``stopped-on-violation``). ``swaps``: ``T=CONTROLLER``
    items (``T=zone:…`` / ``T=attitude:…`` in shield scenarios), bumpless hand-overs at those
    times (tbm_thrust_control.swap), recorded in run.json.
    """
    if scenario_name in drive.DRIVES:  # a drive along a DTA (tbm_thrust_sim.running.drive_runner)
        if swaps:
            raise InputError('--swap: not for drives (' + ', '.join(drive.DRIVES) + ')')
        result: RunResult = run_drive(scenario_name, controller_name, out,
                                      attitude_controller=attitude_controller,
                                      steering=steering, sets=sets, overwrite=overwrite,
                                      argv=argv, progress=progress, sensors=sensors, seed=seed,
                                      strict=strict, alignment=alignment)
        return result
    if alignment is not None:
        raise InputError('--alignment: only for drives (' + ', '.join(drive.DRIVES) + ')')
    if steering is not None:
        raise InputError('--steering: only for drives (' + ', '.join(drive.DRIVES) + ')')
    groups = parse_sets(sets)
    parsed = [parse_swap(text, list(registry.ZONE_CONTROLLERS),
                         list(registry.ATTITUDE_CONTROLLERS),
                         scenario_name in scenarios.SHIELD_SCENARIOS) for text in swaps]
    setup = runsetup.prepare(scenario_name, controller_name, groups,
                             attitude_controller=attitude_controller, sensors=sensors, seed=seed,
                             swapped_in=[(sw.target, sw.controller) for sw in parsed])
    scenario, plant, nominal, run = setup.scenario, setup.plant, setup.nominal, setup.run
    sensor_p, health_p, shield = setup.sensors, setup.health, setup.shield
    if setup.shield:
        _, attitude, allocation = setup.shield_parts()
        zone_ctrls, att_ctrl = setup.shield_controllers()
        controller = zone_ctrls[0]
    else:
        controller = setup.zone_controller()
    preset = sensor_models.preset(sensors)
    schedule = check_schedule(parsed, run.duration or scenario.duration, run.control_period)
    swapped_params: list[dict[str, Any] | None] = []
    if schedule and isinstance(scenario, scenarios.ShieldScenario):
        zone_ctrls, att_ctrl, swapped_params = _shield_swaps(
            schedule, zone_ctrls, att_ctrl, scenario, nominal, attitude, run, groups, preset)
        controller = zone_ctrls[0]
    elif schedule:
        builders = [functools.partial(
            build_controller, sw.controller,
            _own({**dict(preset.controller), **groups['controller']}, sw.controller),
            nominal, run) for sw in schedule]
        swapped_params = [params_dict(getattr(b(), 'params', None)) for b in builders]
        controller = SwitchingController(controller, [
            (sw.step(run.control_period), b) for sw, b in zip(schedule, builders, strict=True)],
            run.control_period)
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
            'controller': params_dict(ctrl_params)},
        'versions': versions(),
        'scenario_data': dataclasses.asdict(scenario),
        'swaps': [{**sw.as_dict(), 'parameters': p}
                  for sw, p in zip(schedule, swapped_params, strict=True)],
    }
    if shield:
        info['attitude_controller'] = attitude_controller
        info['parameters'].update({
            'attitude': dataclasses.asdict(attitude),
            'attitude_controller': params_dict(getattr(att_ctrl, 'params', None)),
            'allocation': {**dataclasses.asdict(allocation[0]),
                           **dataclasses.asdict(allocation[1])},
            'fusion': params_dict(setup.fusion_params)})
    interrupts.enter()  # a signal from here until the run's try is raised inside it
    try:
        runinfo.write_json(run_json, info)
        wall0 = time.monotonic()
        prog = Progress(label, run.duration or scenario.duration) if progress else None
        opened = bag.BagWriter(bag_path)
    except BaseException:
        interrupts.discard()
        raise
    status = 'complete'
    monitor: HealthMonitor | None = None
    with opened as writer:
        beat = runinfo.Heartbeat(run_json, info, writer.write, blocks=writer.write_blocks)
        try:
            interrupts.leave()
            if isinstance(scenario, scenarios.ShieldScenario):
                monitor = HealthMonitor(shield_model(scenario, plant, attitude, run),
                                        list(range(4)), beat.sink, params=health_p,
                                        strict=strict)
                info['final_state'] = simulate_shield(scenario, zone_ctrls, att_ctrl, plant,
                                                      attitude, allocation, run, beat.sink,
                                                      prog, health=monitor, sensors=sensor_p,
                                                      seed=seed, blocks=beat,
                                                      fusion=setup.fusion())
            else:
                monitor = HealthMonitor(zone_model(plant, run), [int(run.zone_id)], beat.sink,
                                        params=health_p, strict=strict)
                info['final_state'] = simulate(scenario, controller, plant, run, beat.sink,
                                               prog, health=monitor, sensors=sensor_p,
                                               seed=seed, blocks=beat)
        except KeyboardInterrupt as exc:
            status = 'interrupted'
            info['final_state'] = getattr(exc, 'final_state', None)
        except HealthViolationError as exc:
            status = 'stopped-on-violation'
            info['final_state'] = getattr(exc, 'final_state', None)
        if prog is not None:
            prog.done()
        interrupts.enter()  # the record is finished whole; a late signal changes nothing
    summary = monitor.summary() if monitor is not None else runinfo.NO_VIOLATIONS
    if status == 'complete' and summary['violations']:
        status = 'complete-with-violations'
    t_checked = monitor.t_checked if monitor is not None else 0.0
    # interrupted: no further than the bag (a compiled block may have run past its samples)
    t_reached = min(t_checked, beat.t_reached) if status == 'interrupted' else t_checked
    info.update(status=status, t_reached=t_reached, heartbeat=runinfo.now_iso(),
                **summary)
    info['wall_time_s'] = round(time.monotonic() - wall0, 3)
    runinfo.write_json(run_json, info)
    interrupts.discard()
    return RunResult(bag=bag_path, run_json=run_json, status=status,
                     violations=summary['violations'])


def _own(overrides: Mapping[str, float], name: str) -> dict[str, float]:
    """The overrides that zone controller ``name``'s parameter set has."""
    defaults = registry.get(name).defaults
    return {k: v for k, v in overrides.items() if hasattr(defaults, k)}


def _shield_swaps(schedule: Sequence[Swap], zone_ctrls: list[Any], att_ctrl: Any,
                  scenario: scenarios.ShieldScenario, nominal: ZoneParams,
                  attitude: AttitudeParams, run: RunParams, groups: Mapping[str, Any],
                  preset: Any) -> tuple[list[Any], Any, list[dict[str, Any] | None]]:
    """Switching wrappers around a shield run's controllers for its swap schedule, and the
    parameters of each controller swapped in (built once here: checked before the run)."""
    h = run.control_period

    def build(zone: str, att: str) -> tuple[list[Any], Any]:
        return shield_controllers(scenario, zone, att, nominal, attitude, run,
                                  _own(groups['controller'], zone),
                                  runsetup.own(groups['attitude_controller'],
                                               registry.attitude_entry(att).defaults),
                                  preset.controller, preset.attitude_controller)

    params = [params_dict(getattr(
        build(sw.controller, 'smc')[0][0] if sw.target == 'zone'
        else build(zone_ctrls[0].name, sw.controller)[1], 'params', None)) for sw in schedule]
    zone_sw = [sw for sw in schedule if sw.target == 'zone']
    att_sw = [sw for sw in schedule if sw.target == 'attitude']
    zones = [SwitchingController(zc, [(sw.step(h), functools.partial(
        lambda name, i: build(name, 'smc')[0][i], sw.controller, i)) for sw in zone_sw], h)
        if zone_sw else zc for i, zc in enumerate(zone_ctrls)]
    if att_sw:
        att_ctrl = SwitchingAttitudeController(att_ctrl, [(sw.step(h), functools.partial(
            lambda name: build(zone_ctrls[0].name, name)[1], sw.controller))
            for sw in att_sw], h)
    return zones, att_ctrl, params
