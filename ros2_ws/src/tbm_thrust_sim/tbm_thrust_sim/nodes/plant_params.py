"""The plant node's parameters: declared with their descriptors, checked, and gathered in one
:class:`PlantConfig` (rclpy is only needed for the node that declares them)."""

from __future__ import annotations

import dataclasses
from typing import Any

from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError, info, with_overrides
from tbm_thrust_sim.nodes import common as c
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.sensors import PRESETS, SensorParams
from tbm_thrust_sim.plant.sensors import preset as sensor_preset
from tbm_thrust_sim.plant.shield import N_ZONES
from tbm_thrust_sim.running.zone_runner import RunParams
from tbm_thrust_sim.scenarios import catalog as scenarios


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """What the plant node was started with (read-only parameters, checked)."""

    scenario: Any
    mode: str
    run: RunParams
    rate: float
    exit_when_done: bool
    global_clock: bool
    zones: list[int]
    timeout: float
    startup_delay: float
    plant: ZoneParams
    attitude_params: AttitudeParams
    sensor_params: SensorParams
    seed: int


def declare(node: Any) -> PlantConfig:
    """Declare every parameter of the plant ``node`` (scenario, mode, control period, rates,
    zones, timeouts, ``plant.*``, ``attitude.*``, ``sensors`` and ``sensors.*``, ``seed``) and
    return their checked values; a bad value raises :class:`InputError` naming it."""
    names = ', '.join(sorted([*scenarios.SCENARIOS, *scenarios.SHIELD_SCENARIOS]))
    scenario = scenarios.get_any(node.declare_parameter(
        'scenario', 'speed-regulation',
        c.descriptor(doc='scenario whose ground (and initial attitude) the plant uses',
                     read_only=True, additional_constraints=f'one of: {names}')).value)
    mode = c.check_mode(node.declare_parameter(
        'mode', 'lockstep', c.descriptor(doc='lockstep | realtime', read_only=True,
                                         additional_constraints='lockstep or realtime')
    ).value)
    h = c.declare_control_period(node, 'plant and controller step h')
    rate_info = dataclasses.replace(
        info(RunParams, 'publish_rate'),
        doc='/clock rate in realtime mode (lockstep: every control period)')
    rate = node.declare_parameter('publish_rate', RunParams.publish_rate,
                                  c.descriptor(rate_info)).value
    dur_info = dataclasses.replace(info(RunParams, 'duration'),
                                   doc='simulated time; 0 = the scenario duration')
    duration = node.declare_parameter('duration', 0.0,
                                      c.descriptor(dur_info, read_only=True)).value
    c.check_divides(h, rate, 'publish_rate')
    exit_when_done = bool(node.declare_parameter(
        'exit_when_done', False, c.descriptor(
            doc='end the node once the scenario is done (launch files: the launch then '
                'shuts down and the recorder closes its bag)', read_only=True)).value)
    global_clock = bool(node.declare_parameter(
        'global_clock', False, c.descriptor(
            doc="also publish /clock (for nodes with use_sim_time); the lockstep's clock "
                "is the namespace's own 'clock' topic", read_only=True)).value)
    run = RunParams(control_period=h, publish_rate=rate, duration=duration)
    zones = c.zone_list(node.declare_parameter(
        'zones', list(range(N_ZONES)),
        c.descriptor(doc='zones whose controllers the lockstep waits for', read_only=True,
                     additional_constraints='non-empty subset of 0, 1, 2, 3')).value)
    timeout = node.declare_parameter(
        'timeout', 1.0, c.descriptor(c.ParamInfo(
            's', 1e-3, 3600.0, 'lockstep: wall time to wait for the controllers before '
            'holding the last command'))).value
    startup_delay = node.declare_parameter(
        'startup_delay', 1.0, c.descriptor(c.ParamInfo(
            's', 0.0, 3600.0, 'wall time between the controllers being matched and '
            'step 0 (lets discovery settle in every direction)'), read_only=True)).value
    plant_spec = c.spec_params(ZoneParams(), 'plant')
    att_spec = c.spec_params(AttitudeParams(), 'attitude')
    plant = with_overrides(ZoneParams(), c.overrides_of(
        plant_spec, c.declare_spec(node, plant_spec, read_only=True)), 'plant.')
    attitude_params = with_overrides(AttitudeParams(), c.overrides_of(
        att_spec, c.declare_spec(node, att_spec, read_only=True)), 'attitude.')
    preset_name = node.declare_parameter(
        'sensors', 'ideal', c.descriptor(
            doc='sensor preset the sensors.* parameters start from', read_only=True,
            additional_constraints='one of: ' + ', '.join(sorted(PRESETS)))).value
    sensors0 = sensor_preset(preset_name).sensors
    sensor_spec = c.spec_params(sensors0, 'sensors')
    sensor_params = with_overrides(sensors0, c.overrides_of(
        sensor_spec, c.declare_spec(node, sensor_spec, read_only=True)), 'sensors.')
    seed = node.declare_parameter('seed', 0, c.descriptor(
        doc='seed of the sensor noise', read_only=True,
        additional_constraints='0 .. 2^63 - 1')).value
    if not 0 <= seed < 2**63:
        raise InputError(f'seed = {seed}; allowed: 0 .. 2^63 - 1')
    return PlantConfig(scenario, mode, run, rate, exit_when_done, global_clock,
                       zones, timeout, startup_delay, plant, attitude_params,
                       sensor_params, seed)
