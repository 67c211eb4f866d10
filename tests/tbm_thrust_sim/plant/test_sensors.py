"""Sensor models: statistics measured from a bag match their parameters; seeded runs repeat
bit for bit; the controller's commands follow from the sensor messages alone."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tbm_thrust_control import registry
from tbm_thrust_control.base import ZoneSensorsData, ZoneSetpointData
from tbm_thrust_control.params import ZoneParams
from tbm_thrust_control.spec import InputError
from tbm_thrust_sim import api
from tbm_thrust_sim.bags import bag
from tbm_thrust_sim.plant import sensors
from tbm_thrust_sim.plant.sensors import SensorBank, SensorParams

H = 1e-3


def test_ideal_readings_are_the_truth_bit_for_bit() -> None:
    bank = SensorBank(SensorParams(), H, [0, 1], True, seed=3)
    rng = np.random.default_rng(1)
    for n in range(50):
        x = rng.normal(size=6)
        np.testing.assert_array_equal(bank.read(n, x), x)


def test_noise_resolution_delay_and_rate_as_parameterised() -> None:
    """A constant truth: readings are multiples of the resolution with the set sigma; a
    step shows up delay + up to one sample period later."""
    p = SensorParams(pressure_sigma=2e4, pressure_resolution=1e4, pressure_delay=3e-3,
                     pressure_rate=200.0)
    bank = SensorBank(p, H, [0], False, seed=11)
    truth = 50e5
    out = np.array([bank.read(n, (truth, 0.1))[0] for n in range(20_000)])
    assert np.allclose(out / 1e4, np.round(out / 1e4))
    samples = out[::5]  # one new reading per 5 steps (200 Hz)
    assert np.std(samples) == pytest.approx(np.hypot(2e4, 1e4 / np.sqrt(12)), rel=0.05)
    assert np.mean(samples) == pytest.approx(truth, abs=3 * 2e4 / np.sqrt(len(samples)))
    held = out[3:3 + 5 * 3999].reshape(-1, 5)  # a new reading every 5 steps, 3 steps late
    assert np.all(held == held[:, :1])  # held between samples
    step = SensorBank(dataclasses.replace(p, pressure_sigma=0.0), H, [0], False, seed=0)
    seen = [step.read(n, (0.0 if n < 7 else 1e6, 0.0))[0] for n in range(20)]
    first = seen.index(1e6)
    assert first == 10 + 3  # sampled at step 10 (the first 200 Hz tick after 7), 3 ms late


def test_rates_and_delays_must_be_whole_steps() -> None:
    with pytest.raises(InputError, match=r'sensors\.stroke_rate'):
        SensorBank(SensorParams(stroke_rate=300.0), H, [0], False, seed=0)
    with pytest.raises(InputError, match=r'sensors\.attitude_delay'):
        SensorBank(SensorParams(attitude_delay=1.5e-3), H, [0], True, seed=0)
    with pytest.raises(InputError, match='unknown sensor preset'):
        sensors.preset('perfect')


@pytest.fixture(scope='module')
def realistic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('realistic')
    api.run_scenario('speed-regulation', 'asmc', out, progress=False, sensors='realistic',
                     seed=7, sets=['run.duration=20', 'run.publish_rate=1000'])
    return out


def _series(run: Path, topic: str, fields: tuple[str, ...]) -> np.ndarray:
    with bag.BagReader(run) as r:
        return np.array([[getattr(m.msg, f) for f in fields] for m in r.messages([topic])])


def test_bag_noise_statistics_match_the_preset(realistic: Path) -> None:
    """Sensor minus truth in the bag (1 kHz): the preset's sigma, resolution and 1 ms delay."""
    p = sensors.PRESETS['realistic'].sensors
    truth = _series(realistic, '/tbm/zone_0/state', ('pressure', 'stroke'))
    meas = _series(realistic, '/tbm/zone_0/sensors', ('pressure', 'stroke'))
    assert np.allclose(meas[:, 0] / p.pressure_resolution,
                       np.round(meas[:, 0] / p.pressure_resolution))
    assert np.allclose(meas[:, 1] / p.stroke_resolution,
                       np.round(meas[:, 1] / p.stroke_resolution))
    lag = round(p.stroke_delay / H)
    err_p = meas[lag:, 0] - truth[:-lag, 0]
    err_s = meas[lag:, 1] - truth[:-lag, 1]
    assert np.std(err_p) == pytest.approx(
        np.hypot(p.pressure_sigma, p.pressure_resolution / np.sqrt(12)), rel=0.05)
    assert np.std(err_s) == pytest.approx(
        np.hypot(p.stroke_sigma, p.stroke_resolution / np.sqrt(12)), rel=0.05)
    # without the delay the stroke error carries the advance of one step (~0.5 um at 0.5 mm/s)
    undelayed = meas[1:, 1] - truth[1:, 1]
    assert abs(np.mean(undelayed)) > 5 * abs(np.mean(err_s))


def test_seeded_runs_repeat_bit_for_bit(realistic: Path, tmp_path: Path) -> None:
    again = tmp_path / 'again'
    other = tmp_path / 'other'
    for out, seed in ((again, 7), (other, 8)):
        api.run_scenario('speed-regulation', 'asmc', out, progress=False,
                         sensors='realistic', seed=seed,
                         sets=['run.duration=20', 'run.publish_rate=1000'])
    a = _series(realistic, '/tbm/zone_0/command', ('pfcv_input', 'pprv_input'))
    b = _series(again, '/tbm/zone_0/command', ('pfcv_input', 'pprv_input'))
    c = _series(other, '/tbm/zone_0/command', ('pfcv_input', 'pprv_input'))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize('name', ['asmc', 'pid'])
def test_commands_follow_from_the_sensor_messages_alone(name: str, tmp_path: Path) -> None:
    """Replaying only /sensors and /setpoint of a bag into a fresh controller gives the
    recorded commands to the last bit: nothing else of the plant reached the controller."""
    out = tmp_path / name
    api.run_scenario('load-step', name, out, progress=False, sensors='realistic', seed=1,
                     sets=['run.duration=3', 'run.publish_rate=1000'])
    ctrl = registry.make(name, {}, H, dataclasses.asdict(ZoneParams()))
    sens = _series(out, '/tbm/zone_0/sensors', ('pressure', 'stroke'))
    sps = _series(out, '/tbm/zone_0/setpoint', ('speed', 'pressure'))
    cmds = _series(out, '/tbm/zone_0/command', ('pfcv_input', 'pprv_input'))
    for k, ((p, s), (v_sp, p_sp)) in enumerate(zip(sens, sps, strict=True)):
        cmd = ctrl.update(k * H, ZoneSetpointData(speed=v_sp, pressure=p_sp),
                          ZoneSensorsData(pressure=float(p), stroke=float(s)))
        assert (cmd.pfcv_input, cmd.pprv_input) == tuple(cmds[k])


def test_run_json_records_the_sensors_and_the_seed(realistic: Path) -> None:
    import json
    info = json.loads((realistic / 'run.json').read_text())
    assert info['seed'] == 7
    assert info['sensors']['preset'] == 'realistic'
    assert info['sensors']['stroke_sigma'] == sensors.PRESETS['realistic'].sensors.stroke_sigma
    assert info['parameters']['nominal'] == info['parameters']['plant']


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'sensors': 'perfect'}, 'unknown sensor preset'),
    ({'sets': ['sensors.stroke_rate=300']}, r'sensors\.stroke_rate = 300 Hz must divide'),
    ({'sets': ['sensors.pressure_sigma=-1']}, r'sensors\.pressure_sigma = -1 is out of range'),
    ({'sets': ['nominal.E=-1']}, r'nominal\.E = -1 is out of range'),
    ({'seed': -3}, r'--seed -3: allowed'),
])
def test_bad_sensor_and_nominal_input_is_one_error_before_anything_is_written(
        kwargs: dict, match: str, tmp_path: Path) -> None:
    out = tmp_path / 'never'
    with pytest.raises(InputError, match=match):
        api.run_scenario('speed-regulation', 'pid', out, progress=False, **kwargs)
    assert not out.exists()


def test_nominal_model_differs_from_the_plant_only_when_asked(tmp_path: Path) -> None:
    import json
    api.run_scenario('speed-regulation', 'pid', tmp_path / 'r', progress=False,
                     sets=['plant.E=1.36e9', 'nominal.E=1.7e9', 'run.duration=1'])
    info = json.loads((tmp_path / 'r' / 'run.json').read_text())
    assert info['parameters']['plant']['E'] == 1.36e9
    assert info['parameters']['nominal']['E'] == 1.7e9
    assert info['parameters']['nominal']['A'] == info['parameters']['plant']['A']


def test_a_readings_age_and_freshness_follow_its_rate_and_delay() -> None:
    """A 1 Hz fix 1 s late at h = 1 ms: its age is n for n < 1000 (the reading taken at step
    0, the machine measuring before t = 0), then 1000 + (n - 1000) mod 1000; it is new at
    step 0 and at 2000, 3000, ... — not at 1000 (the fix of step 0 again)."""
    from tbm_thrust_sim.plant.sensors import SensorBank, SensorParams
    p = SensorParams(attitude_rate=1.0, attitude_delay=1.0, attitude_sigma=1e-6)
    bank = SensorBank(p, 1e-3, [], True, 3)
    ages, fresh = [], []
    for n in range(3500):
        bank.read(n, [0.01, 0.02])
        ages.append(bank.guidance_age())
        fresh.append(bank.fresh(0))
    assert ages[0] == 0.0
    assert ages[999] == pytest.approx(0.999)
    assert ages[1000] == pytest.approx(1.0)
    assert ages[1999] == pytest.approx(1.999)
    assert ages[2000] == pytest.approx(1.0)
    assert [n for n, f in enumerate(fresh) if f] == [0, 2000, 3000]


def test_the_inclinometer_reads_its_lever_arms_tangential_acceleration() -> None:
    """theta + bias + l theta''/g: 2 m ahead of the pivot, theta'' = 3.2e-3 rad/s^2 (seed
    001's w/J about the tail) tilts it by 0.65 mm/m."""
    from tbm_thrust_sim.plant.sensors import G, SensorParams, inclinometer_truth
    p = SensorParams(inclinometer=1.0, inclinometer_bias=1e-4, inclinometer_lever=2.0)
    assert inclinometer_truth(p, 0.01, 3.2e-3) == pytest.approx(0.01 + 1e-4 + 2.0 * 3.2e-3 / G)
    assert pytest.approx(0.65e-3, rel=0.01) == 2.0 * 3.2e-3 / G


def test_the_inclinometer_is_a_channel_of_its_own_after_the_guidance() -> None:
    """Fitted, it adds one channel with its own noise stream: the guidance's readings stay
    those of the bank without it, bit for bit."""
    from tbm_thrust_sim.plant.sensors import PRESETS, SensorBank
    real = PRESETS['realistic'].sensors
    import dataclasses
    without = dataclasses.replace(real, inclinometer=0.0)
    a = SensorBank(real, 1e-3, range(4), True, 5)
    b = SensorBank(without, 1e-3, range(4), True, 5)
    assert (a.n_ch, b.n_ch) == (11, 10)
    for n in range(300):
        truth = [1e7, 0.1] * 4 + [0.01, 0.02]
        a.read(n, [*truth, 0.0101])
        b.read(n, truth)
        assert a.out[:10].tolist() == b.out.tolist()
    incl, age = a.inclinometer_reading()
    assert age == pytest.approx(0.1 + (299 - 100) % 100 * 1e-3)
    assert abs(incl - 0.0101) < 1e-3
