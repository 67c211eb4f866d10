"""One run's configuration from ``tbm-sim run``'s arguments, validated before anything runs.

:func:`prepare` is what ``tbm-sim run`` does before it touches its output directory; a
Monte Carlo member of a shield scenario is prepared the same way from the same ``--set``
items (plus its drawn ones), so ``runs.csv``'s command re-runs a member alone exactly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

from tbm_thrust_control import registry
from tbm_thrust_control.allocation import AllocationParams
from tbm_thrust_control.base import ZoneController
from tbm_thrust_control.estimators.attitude_fusion import AttitudeFusion, FusionParams
from tbm_thrust_control.params import ZoneParams, check_period
from tbm_thrust_control.spec import InputError, with_overrides
from tbm_thrust_sim.plant import sensors as sensor_models
from tbm_thrust_sim.plant.attitude import AttitudeParams
from tbm_thrust_sim.plant.health import HealthParams
from tbm_thrust_sim.running.shield_runner import (
    LoadEstimateParams,
    allocation_params,
    shield_controllers,
)
from tbm_thrust_sim.running.zone_runner import RunParams, build_controller
from tbm_thrust_sim.scenarios import catalog as scenarios

GROUPS = ('plant', 'controller', 'run', 'health', 'attitude', 'attitude_controller',
          'allocation', 'fusion', 'ground', 'sensors', 'nominal', 'drive', 'guidance',
          'steering')
SHIELD_ONLY = ('attitude', 'attitude_controller', 'allocation', 'fusion', 'ground')
DRIVE_ONLY = ('drive', 'guidance', 'steering')
SEED_MAX = 2**63 - 1


@dataclasses.dataclass(frozen=True)
class RunSetup:
    """A validated run: the scenario (a shield scenario with its ground applied), the plant,
    the controllers' nominal model, sensors, health tolerances, run settings and, for shield
    scenarios, the attitude, allocation and the controllers' overrides. Controllers are built
    fresh by :meth:`zone_controller` / :meth:`shield_controllers` (they hold state)."""

    scenario: scenarios.Scenario | scenarios.ShieldScenario
    controller: str
    attitude_controller: str
    groups: Mapping[str, Mapping[str, float]]
    plant: ZoneParams
    nominal: ZoneParams
    sensors_name: str
    sensors: sensor_models.SensorParams
    health: HealthParams
    run: RunParams
    seed: int
    attitude: AttitudeParams | None = None
    allocation: tuple[AllocationParams, LoadEstimateParams] | None = None
    fusion_params: FusionParams | None = None
    swapped_in: tuple[tuple[str, str], ...] = ()
    """(target, controller) of the ``--swap`` items: their parameters are set too."""

    @property
    def shield(self) -> bool:
        """A shield scenario (four zones and the attitude)?"""
        return isinstance(self.scenario, scenarios.ShieldScenario)

    def shield_parts(self) -> tuple[scenarios.ShieldScenario, AttitudeParams,
                                    tuple[AllocationParams, LoadEstimateParams]]:
        """The shield scenario, its attitude and allocation parameters (TypeError on a zone
        scenario)."""
        if (not isinstance(self.scenario, scenarios.ShieldScenario) or self.attitude is None
                or self.allocation is None):
            raise TypeError(f'{self.scenario.name} is not a shield scenario')
        return self.scenario, self.attitude, self.allocation

    def zone_controller(self) -> ZoneController:
        """The controller of a zone scenario, with the sensor preset's defaults."""
        preset = sensor_models.preset(self.sensors_name)
        defaults = registry.get(self.controller).defaults
        over = {**{k: v for k, v in preset.controller if hasattr(defaults, k)},
                **own(self.groups['controller'], defaults)}
        return build_controller(self.controller, over, self.nominal, self.run)

    def fusion(self) -> AttitudeFusion | None:
        """A fresh fused attitude estimator of a zones-mode shield scenario (it holds state),
        on the nominal jack-circle radius; None in the ideal-moment mode (the moments are
        applied without the jacks: the attitude controller reads the guidance as it is)."""
        scenario, attitude, _ = self.shield_parts()
        assert self.fusion_params is not None
        if scenario.actuators != 'zones':
            return None
        return AttitudeFusion(self.fusion_params, self.run.control_period, attitude.r_z)

    def shield_controllers(self) -> tuple[list[ZoneController], Any]:
        """The four zone controllers and the attitude controller of a shield scenario."""
        scenario, attitude, _ = self.shield_parts()
        preset = sensor_models.preset(self.sensors_name)
        return shield_controllers(
            scenario, self.controller, self.attitude_controller, self.nominal, attitude,
            self.run, own(self.groups['controller'], registry.get(self.controller).defaults),
            own(self.groups['attitude_controller'],
                registry.attitude_entry(self.attitude_controller).defaults),
            preset.controller, preset.attitude_controller)


def own(overrides: Mapping[str, float], defaults: Any) -> dict[str, float]:
    """The overrides that the parameter set ``defaults`` has (a run's ``controller.*`` are
    shared by its controllers: the first and those swapped in)."""
    return {k: v for k, v in overrides.items() if hasattr(defaults, k)}


def check_controller_keys(groups: Mapping[str, Mapping[str, float]], zone: Sequence[str],
                          attitude: Sequence[str]) -> None:
    """Every ``controller.*`` / ``attitude_controller.*`` key belongs to at least one of the
    run's zone / attitude controllers (the first and those swapped in), or InputError."""
    for group, names, entry in (('controller', zone, registry.get),
                                ('attitude_controller', attitude, registry.attitude_entry)):
        allowed = sorted({f.name for n in names for f in dataclasses.fields(entry(n).defaults)})
        for key in groups[group]:
            if key not in allowed:
                raise InputError(f'unknown parameter {group}.{key} (controllers of this run: '
                                 + ', '.join(dict.fromkeys(names)) + '); allowed: '
                                 + ', '.join(f'{group}.{k}' for k in allowed))


def plant_parts(groups: Mapping[str, Mapping[str, float]], sensors: str,
                run_defaults: RunParams) -> tuple[ZoneParams, ZoneParams,
                                                  sensor_models.SensorPreset,
                                                  sensor_models.SensorParams, HealthParams,
                                                  RunParams]:
    """The plant, the controllers' nominal model, the sensor preset and its (overridden)
    sensors, the health tolerances and the run settings from ``--set`` groups, validated
    (every sensor's rate and delay a whole number of control steps) — what every run needs."""
    plant = with_overrides(ZoneParams(), groups['plant'], 'plant.')
    nominal = plant.nominal(groups['nominal'])
    preset = sensor_models.preset(sensors)
    sensor_p = sensor_models.sensor_params(sensors, groups['sensors'])
    health_p = with_overrides(HealthParams(), groups['health'], 'health.')
    run = with_overrides(run_defaults, groups['run'], 'run.')
    for channel in sensor_models.CHANNELS:
        sensor_p.steps(channel, run.control_period)
    return plant, nominal, preset, sensor_p, health_p, run


def fusion_params(overrides: Mapping[str, float], nominal: ZoneParams) -> FusionParams:
    """The fused attitude estimator's settings (``--set fusion.<name>`` over the sensor
    preset's defaults); the cylinders' stroke from the controllers' nominal model."""
    return with_overrides(FusionParams(stroke_max=nominal.s_max), overrides, 'fusion.')


def prepare(scenario_name: str, controller: str, groups: Mapping[str, Mapping[str, float]],
            *, attitude_controller: str = 'smc', sensors: str = 'ideal',
            seed: int = 0, swapped_in: Sequence[tuple[str, str]] = ()) -> RunSetup:
    """Validate every argument of a run (``groups``: ``--set`` items by group, as
    ``api.parse_sets`` gives them) and build its :class:`RunSetup`, or raise
    :class:`InputError` naming the item and what is allowed."""
    from tbm_thrust_sim.scenarios.drive import DRIVES
    if scenario_name in DRIVES:
        raise InputError(f'{scenario_name!r} is a drive: only tbm-sim run runs it')
    if scenario_name not in {**scenarios.SCENARIOS, **scenarios.SHIELD_SCENARIOS}:
        raise InputError(f'unknown scenario {scenario_name!r}; allowed: ' + ', '.join(
            sorted([*scenarios.SCENARIOS, *scenarios.SHIELD_SCENARIOS, *DRIVES])))
    scenario = scenarios.get_any(scenario_name)
    for g in DRIVE_ONLY:
        if groups[g]:
            from tbm_thrust_sim.scenarios.drive import DRIVES
            raise InputError(f'--set {g}.*: only for drives (' + ', '.join(DRIVES) + ')')
    if not 0 <= seed <= SEED_MAX:
        raise InputError(f'--seed {seed}: allowed 0 .. 2^63 - 1')
    run_defaults = RunParams()
    if isinstance(scenario, scenarios.ShieldScenario):
        run_defaults = dataclasses.replace(run_defaults, publish_rate=scenario.publish_rate)
    plant, nominal, preset, sensor_p, health_p, run = plant_parts(groups, sensors, run_defaults)
    check_period(plant, run.control_period, scenario.stroke_init)
    attitude: AttitudeParams | None = None
    allocation: tuple[AllocationParams, LoadEstimateParams] | None = None
    fusion_p: FusionParams | None = None
    if isinstance(scenario, scenarios.ShieldScenario):
        scenario = with_overrides(scenarios.GroundParams(), groups['ground'],
                                  'ground.').apply(scenario)
        attitude = with_overrides(AttitudeParams(), groups['attitude'], 'attitude.')
        allocation = allocation_params({**dict(preset.allocation), **groups['allocation']},
                                       attitude, nominal)
        fusion_p = fusion_params({**dict(preset.fusion), **groups['fusion']}, nominal)
    else:
        registry.attitude_entry(attitude_controller)  # unused here, but never a typo
        for g in SHIELD_ONLY:
            if groups[g]:
                raise InputError(f'--set {g}.*: only for shield scenarios ('
                                 + ', '.join(scenarios.SHIELD_SCENARIOS) + ')')
    check_controller_keys(
        groups, [controller, *(n for t, n in swapped_in if t == 'zone')],
        [attitude_controller, *(n for t, n in swapped_in if t == 'attitude')]
        if isinstance(scenario, scenarios.ShieldScenario) else [attitude_controller])
    setup = RunSetup(scenario=scenario, controller=controller,
                     attitude_controller=attitude_controller, groups=groups, plant=plant,
                     nominal=nominal, sensors_name=sensors, sensors=sensor_p, health=health_p,
                     run=run, seed=seed, attitude=attitude, allocation=allocation,
                     fusion_params=fusion_p, swapped_in=tuple(swapped_in))
    if setup.shield:  # validates the controllers' names and overrides
        setup.shield_controllers()
    else:
        setup.zone_controller()
    return setup
