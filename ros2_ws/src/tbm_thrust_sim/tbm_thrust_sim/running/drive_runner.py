"""``tbm-sim run DRIVE``: validate a drive, run it ring by ring on the embedded runner, record
one bag and run.json (the same contract as :func:`tbm_thrust_sim.running.session.run_scenario`)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion
from tbm_thrust_control.laws import steering as steering_mod
from tbm_thrust_control.params import check_period
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.bags import bag, interrupts, runinfo
from tbm_thrust_sim.plant import sensors as sensor_models
from tbm_thrust_sim.plant.health import HealthMonitor, HealthViolationError
from tbm_thrust_sim.running import outdir, run_record, runsetup
from tbm_thrust_sim.running.shield_runner import (
    allocation_params,
    shield_controllers,
    shield_model,
    simulate_shield,
)
from tbm_thrust_sim.running.zone_runner import Progress, RunParams
from tbm_thrust_sim.scenarios import drive
from tbm_thrust_sim.scenarios import guidance as gd

DTA_QOS = bag.QosProfile(depth=1, durability='transient_local')
"""/tbm/dta is latched: one message at t = 0 for late subscribers (Foxglove, RViz)."""


def ring_seed(seed: int, ring: int) -> int:
    """The sensors' noise seed of ring ``ring`` (0: ``seed`` itself): each ring its own
    noise, not the first ring's again."""
    if ring == 0:
        return seed
    return int(np.random.SeedSequence([seed, ring]).generate_state(1, np.uint64)[0] >> 1)


@outdir.releasing
def run_drive(name: str, controller_name: str, out: Path, *, attitude_controller: str = 'smc',
              steering: str | None = None, sets: Sequence[str] = (), overwrite: bool = False,
              argv: Sequence[str] = (), progress: bool = True, sensors: str = 'ideal',
              seed: int = 0, strict: bool = False, log: Any = None,
              alignment: str | None = None) -> Any:
    """Run drive ``name`` (:data:`tbm_thrust_sim.scenarios.drive.DRIVES`) with steering ``steering``
    (default ``lookahead``) along its alignment or the file ``alignment`` (YAML/JSON,
    docs/STEERING.md) and record it to ``out``; returns a :class:`run_record.RunResult`."""
    scenario = drive.get(name)
    groups = run_record.parse_sets(sets)
    if not 0 <= seed < 2**63:
        raise InputError(f'--seed {seed}: allowed 0 .. 2^63 - 1')
    steering_name = steering or 'lookahead'
    steer = steering_mod.make(steering_name, groups['steering'])
    scenario, guidance_p = drive.drive_overrides(groups, scenario, sensors)
    dta = drive.alignment_of(scenario, alignment)  # --alignment FILE: the user's DTA
    plant, nominal, preset, sensor_p, health_p, run = runsetup.plant_parts(
        groups, sensors, RunParams(publish_rate=scenario.publish_rate))
    guidance_p.steps(run.control_period)  # a reading at a control step, as the sensors'
    if groups['run'].get('duration'):
        raise InputError('--set run.duration: not for drives (set drive.rings)')
    attitude = drive.drive_attitude(groups['attitude'])
    drive.check_range(dta, scenario.params, attitude.length)
    if groups['ground']:
        raise InputError('--set ground.*: not for drives (their ground is part of the drive)')
    allocation = allocation_params({**dict(preset.allocation), **groups['allocation']},
                                   attitude, nominal)
    fusion_p = runsetup.fusion_params({**dict(preset.fusion), **groups['fusion']}, nominal)
    first = drive.ring_scenario(scenario, 0, 0.0, 0.0)
    check_period(plant, run.control_period, first.stroke_init)
    _, att_ctrl = shield_controllers(first, controller_name, attitude_controller, nominal,
                                     attitude, run, groups['controller'],
                                     groups['attitude_controller'], preset.controller,
                                     preset.attitude_controller)
    run_record.prepare_out_dir(out, overwrite)
    bag_path = out / f'{scenario.name}.mcap'
    run_json = out / 'run.json'
    info: dict[str, Any] = {
        'scenario': scenario.name, 'scenario_source': scenario.source,
        'controller': controller_name, 'attitude_controller': attitude_controller,
        'steering': steering_name, 'alignment': dta.name,
        'alignment_file': None if alignment is None else str(Path(alignment).resolve()),
        'bag': bag_path.name,
        'status': 'running', 'started': runinfo.now_iso(), 'heartbeat': runinfo.now_iso(),
        't_reached': 0.0, 'writer': runinfo.writer_identity(), 'command': list(argv),
        'seed': seed, 'strict': strict, 'overrides': groups,
        'sensors': sensor_models.describe_sensors(sensors, sensor_p, seed),
        'parameters': {
            'plant': dataclasses.asdict(plant), 'nominal': dataclasses.asdict(nominal),
            'run': dataclasses.asdict(run), 'health': dataclasses.asdict(health_p),
            'attitude': dataclasses.asdict(attitude),
            'attitude_controller': run_record.params_dict(getattr(att_ctrl, 'params', None)),
            'allocation': {**dataclasses.asdict(allocation[0]),
                           **dataclasses.asdict(allocation[1])},
            'fusion': dataclasses.asdict(fusion_p),
            'drive': dataclasses.asdict(scenario.params),
            'guidance': dataclasses.asdict(guidance_p),
            'steering': run_record.params_dict(getattr(steer, 'params', None))},
        'versions': run_record.versions(),
    }
    interrupts.enter()  # a signal from here until the run's try is raised inside it
    try:
        runinfo.write_json(run_json, info)
        wall0 = time.monotonic()
        prog = (Progress(f'{scenario.name}/{steering_name}', scenario.duration) if progress
                else None)
        opened = bag.BagWriter(bag_path, qos={gd.DTA_TOPIC: DTA_QOS})
    except BaseException:
        interrupts.discard()
        raise
    status = 'complete'
    violations: list[dict[str, Any]] = []
    with opened as writer:
        beat = runinfo.Heartbeat(run_json, info, writer.write, blocks=writer.write_blocks)

        def build_ring(scn: Any) -> Any:
            zcs, _ = shield_controllers(scn, controller_name, attitude_controller, nominal,
                                        attitude, run, groups['controller'],
                                        groups['attitude_controller'], preset.controller,
                                        preset.attitude_controller)
            return zcs

        ring_no = [0]
        fusion = AttitudeFusion(fusion_p, run.control_period, attitude.r_z)  # over the rings

        def run_ring(scn: Any, zcs: Any, t0: float, loop: Any) -> dict[str, Any]:
            monitor = HealthMonitor(shield_model(scn, plant, attitude, run), list(range(4)),
                                    beat.sink, params=health_p, strict=strict)
            res = simulate_shield(scn, zcs, att_ctrl, plant, attitude, allocation, run,
                                  beat.sink, prog, health=monitor, sensors=sensor_p,
                                  seed=ring_seed(seed, ring_no[0]), t0=t0, reference=loop,
                                  fusion=fusion, blocks=beat)
            ring_no[0] += 1
            violations.extend(res.get('violations', []))
            return res

        try:
            interrupts.leave()
            info['final_state'] = drive.simulate_drive(
                scenario, dta, attitude.length, steer, guidance_p, build_ring, run_ring,
                beat.sink, seed, log=log)
        except KeyboardInterrupt as exc:  # the ring's state where it stopped
            status = 'interrupted'
            info['final_state'] = getattr(exc, 'final_state', None)
        except HealthViolationError as exc:
            status = 'stopped-on-violation'
            info['final_state'] = getattr(exc, 'final_state', None)
        if prog is not None:
            prog.done()
        interrupts.enter()  # the record is finished whole; a late signal changes nothing
    if status == 'complete' and violations:
        status = 'complete-with-violations'
    warnings = drive_warnings(info.get('final_state'), beat.t_reached, run.control_period)
    info.update(status=status, t_reached=beat.t_reached, heartbeat=runinfo.now_iso(),
                violations=violations, warnings=warnings)
    info['wall_time_s'] = round(time.monotonic() - wall0, 3)
    runinfo.write_json(run_json, info)
    interrupts.discard()
    return run_record.RunResult(bag=bag_path, run_json=run_json, status=status,
                                violations=violations, warnings=warnings)


SATURATED_WARN = 0.2
"""A drive whose allocation saturated in more than this fraction of its steps is warned of."""


def drive_warnings(final: dict[str, Any] | None, t_reached: float, h: float) -> list[str]:
    """What a drive that ran to its end must still say: the guidance never delivered a
    reading (steering blind), or the allocation saturated in over :data:`SATURATED_WARN` of
    the steps (the moments asked could not be applied)."""
    if not final or t_reached <= 0.0:
        return []
    out = []
    if final.get('guidance_readings', 0) == 0:
        out.append('the guidance delivered no reading (guidance.delay or 1/guidance.rate '
                   'longer than the drive): the steering never saw a deviation')
    steps = sum(r['allocation_saturated_steps'] for r in final.get('rings', []))
    share = steps / max(1.0, t_reached / h)
    if share > SATURATED_WARN:
        out.append(f'the allocation saturated in {100 * share:.0f} % of the steps (over '
                   f'{100 * SATURATED_WARN:.0f} %): the moments asked were not applied; see '
                   'allocation.p_min, p_max, dp_max')
    return out
