"""Non-finite set points and sensor readings never reach a controller; they are counted.
A controller reads the sensor readings only."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tbm_thrust_control import registry
from tbm_thrust_control.base import ZoneEstimate, ZoneSensorsData, ZoneSetpointData

PLANT = {'A': math.pi / 4 * 0.2**2, 'M': 58_750.0, 'E': 1.7e9, 'V_dead': 0.04,
         'Ctp': 6.667e-12, 'K_sv': 3.333e-4, 'omega_n': 62.8, 'zeta_n': 0.7, 'K_sp': 315e5,
         'omega_m': 94.2, 'zeta_m': 0.7, 'K_r': 3.333e-10}
Y = ZoneSensorsData(pressure=63.7e5, stroke=0.1)
SP = ZoneSetpointData(speed=0.5e-3, pressure=64e5)


@pytest.mark.parametrize('name', sorted(registry.ZONE_CONTROLLERS))
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_bad_setpoint_holds_the_last_valid_one(name: str, bad: float) -> None:
    ctrl = registry.make(name, {}, 1e-3, PLANT)
    ctrl.update(0.0, SP, Y)
    cmd = ctrl.update(1e-3, dataclasses.replace(SP, speed=bad), Y)
    assert math.isfinite(cmd.pfcv_input)
    assert math.isfinite(cmd.pprv_input)
    assert ctrl.status().rejected == 1
    est = ctrl.status().estimates
    assert all(math.isfinite(e) for e in est)


@pytest.mark.parametrize('name', sorted(registry.ZONE_CONTROLLERS))
def test_bad_measurement_holds_the_last_command(name: str) -> None:
    ctrl = registry.make(name, {}, 1e-3, PLANT)
    first = ctrl.update(0.0, SP, Y)
    held = ctrl.update(1e-3, SP, dataclasses.replace(Y, pressure=math.nan))
    assert held == first
    assert ctrl.status().rejected == 1
    after = ctrl.update(2e-3, SP, Y)  # recovers with the next valid sample
    assert math.isfinite(after.pfcv_input)


@pytest.mark.parametrize('name', sorted(registry.ZONE_CONTROLLERS))
def test_a_controller_handed_the_truth_refuses_it(name: str) -> None:
    """The plant's state (speed, valve flows and settings) is not what a machine measures:
    a zone controller given it raises instead of using it."""
    ctrl = registry.make(name, {}, 1e-3, PLANT)
    truth = ZoneEstimate(pressure=63.7e5, speed=0.5e-3, stroke=0.1, pfcv_flow=5.8e-5,
                         pprv_flow=0.0, pprv_pressure=64e5)
    with pytest.raises(TypeError, match='ZoneSensorsData only'):
        ctrl.update(0.0, SP, truth)  # type: ignore[arg-type]


def test_sensor_readings_have_the_zone_sensors_message_fields_only() -> None:
    """ZoneSensorsData is the ZoneSensors message (pressure, stroke) and holds nothing else."""
    assert [f.name for f in dataclasses.fields(ZoneSensorsData)] == ['pressure', 'stroke']
    y = ZoneSensorsData(pressure=1.0, stroke=2.0)
    with pytest.raises((AttributeError, TypeError)):
        y.speed = 1.0  # type: ignore[attr-defined]
