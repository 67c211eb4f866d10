"""The machine's sensors, part of the plant: what the controllers get instead of the truth.

Per zone a chamber pressure transducer and a stroke transducer; for the shield the guidance
system's pitch and yaw and, where fitted, a dual-axis inclinometer's pitch (docs/INTERFACE.md,
"Truth and measurement"; presets and their sources in docs/MODEL.md, "Sensors"). Each channel
is

    reading_k = q(x(t_k) + sigma n_k),   q(x) = resolution * round(x / resolution),

sampled every 1/rate s (rate 0: every control step), n_k standard normal from a seeded
generator, and available ``delay`` s after it was taken; between readings the last one is
held. With sigma = resolution = delay = 0 and rate 0 (the ``ideal`` preset, the papers'
setting) a reading is the true value, bit for bit. Each reading carries its age (s since it
was taken: ``delay`` for a fresh one, growing while it is held), so a consumer tells a new fix
from a held one (the age drops) and knows when it was taken (now - age).

The inclinometer is mounted ``inclinometer_lever`` ahead of the pivot: besides the tilt it
feels the tangential acceleration of its own point, l theta'', so it reads
theta + bias + (l / g) theta'' (:func:`inclinometer_truth`), then noise, resolution, rate and
delay as every channel.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tbm_thrust_control.base import ZoneSensorsData
from tbm_thrust_control.profiles import SENSOR_PROFILES
from tbm_thrust_control.spec import InputError, param, validate, with_overrides

BAR = 1e5
MM_M = 1e-3  # rad per mm/m (small angles)
CHANNELS = ('pressure', 'stroke', 'attitude', 'inclinometer')
G = 9.80665


@dataclasses.dataclass(frozen=True)
class SensorParams:
    """Noise sigma, resolution, delay and sample rate of each sensor (``--set sensors.…``)."""

    pressure_sigma: float = param(0.0, 'Pa', 0.0, 1e7, 'chamber pressure noise (1 sigma)')
    pressure_resolution: float = param(0.0, 'Pa', 0.0, 1e7,
                                       'chamber pressure resolution (0: continuous)')
    pressure_delay: float = param(0.0, 's', 0.0, 10.0, 'chamber pressure reading delay')
    pressure_rate: float = param(0.0, 'Hz', 0.0, 1e6,
                                 'chamber pressure sample rate (0: every control step)')
    stroke_sigma: float = param(0.0, 'm', 0.0, 0.1, 'stroke noise (1 sigma)')
    stroke_resolution: float = param(0.0, 'm', 0.0, 0.1, 'stroke resolution (0: continuous)')
    stroke_delay: float = param(0.0, 's', 0.0, 10.0, 'stroke reading delay')
    stroke_rate: float = param(0.0, 'Hz', 0.0, 1e6,
                               'stroke sample rate (0: every control step)')
    attitude_sigma: float = param(0.0, 'rad', 0.0, 0.1, 'guidance pitch/yaw noise (1 sigma)')
    attitude_resolution: float = param(0.0, 'rad', 0.0, 0.1,
                                       'guidance pitch/yaw resolution (0: continuous)')
    attitude_delay: float = param(0.0, 's', 0.0, 100.0, 'guidance reading delay')
    attitude_rate: float = param(0.0, 'Hz', 0.0, 1e6,
                                 'guidance update rate (0: every control step)')
    inclinometer: float = param(0.0, '1', 0.0, 1.0,
                                'dual-axis inclinometer fitted (1; its pitch is read) or not (0)')
    inclinometer_sigma: float = param(0.0, 'rad', 0.0, 0.1, 'inclinometer noise (1 sigma)')
    inclinometer_resolution: float = param(0.0, 'rad', 0.0, 0.1,
                                           'inclinometer resolution (0: continuous)')
    inclinometer_delay: float = param(0.0, 's', 0.0, 10.0, 'inclinometer reading delay')
    inclinometer_rate: float = param(0.0, 'Hz', 0.0, 1e6,
                                     'inclinometer output rate (0: every control step)')
    inclinometer_bias: float = param(0.0, 'rad', -0.1, 0.1,
                                     'inclinometer zero offset as mounted (unknown to the '
                                     'controllers)')
    inclinometer_lever: float = param(0.0, 'm', -20.0, 20.0,
                                      'inclinometer position ahead of the pivot: the '
                                      "tangential acceleration l theta'' tilts it by "
                                      "l theta''/g")

    def __post_init__(self) -> None:
        validate(self, 'sensors.')

    @property
    def ideal(self) -> bool:
        """True when every reading is the true value at its step."""
        return not any(dataclasses.astuple(self))

    def steps(self, channel: str, h: float) -> tuple[int, int]:
        """(sample period, delay) of ``channel`` in control steps of h seconds, or InputError
        when either is not a whole number of steps."""
        rate = getattr(self, f'{channel}_rate')
        delay = getattr(self, f'{channel}_delay')
        period = 1 if rate == 0.0 else 1.0 / (rate * h)
        if rate and (abs(period - round(period)) > 1e-6 or round(period) < 1):
            raise InputError(f'sensors.{channel}_rate = {rate:g} Hz must divide the control '
                             f'rate {1 / h:g} Hz into whole steps')
        lag = delay / h
        if abs(lag - round(lag)) > 1e-6:
            raise InputError(f'sensors.{channel}_delay = {delay:g} s must be a whole number '
                             f'of control periods ({h:g} s)')
        if round(period) + round(lag) > MAX_HISTORY_STEPS:  # the bank keeps that many steps
            span = MAX_HISTORY_STEPS * h
            if round(lag) < MAX_HISTORY_STEPS:
                least = 1.0 / ((MAX_HISTORY_STEPS - round(lag)) * h)
                raise InputError(
                    f'sensors.{channel}_rate = {rate:g} Hz with sensors.{channel}_delay = '
                    f'{delay:g} s spans {round(period) + round(lag):d} control steps, more '
                    f'than the {MAX_HISTORY_STEPS} ({span:g} s) a sensor may hold; allowed: 0 '
                    f'(every step) or at least {least:.3g} Hz')
            raise InputError(f'sensors.{channel}_delay = {delay:g} s is more than the '
                             f'{MAX_HISTORY_STEPS} control steps ({span:g} s) a sensor may '
                             'hold; allowed: less')
        return round(period), round(lag)


MAX_HISTORY_STEPS = 2**20
"""A sensor's sample period plus its delay, in control steps, at most (its history: 1048576
steps, ~17 min at 1 ms; with all 11 channels of a shield ~92 MB)."""


@dataclasses.dataclass(frozen=True)
class SensorPreset:
    """A sensor set and the estimator settings tuned for it (applied beneath the user's
    ``--set``, like a scenario's defaults): ``controller``, ``attitude_controller`` and
    ``allocation`` parameter defaults by name."""

    sensors: SensorParams
    description: str
    controller: tuple[tuple[str, float], ...] = ()
    attitude_controller: tuple[tuple[str, float], ...] = ()
    allocation: tuple[tuple[str, float], ...] = ()
    fusion: tuple[tuple[str, float], ...] = ()


DEG = math.pi / 180.0
INCL_RESOLUTION = 0.0025 * DEG
"""Murata SCA121T (dual-axis MEMS inclinometer): 0.0025 deg resolution (43.6 urad)."""
INCL_SIGMA = 0.0025 * DEG
"""Its output noise at the 8-10 Hz output bandwidth, taken as one resolution step (1 sigma)."""

PRESETS: dict[str, SensorPreset] = {
    'ideal': SensorPreset(SensorParams(), "exact readings every step (the papers' setting)",
                          fusion=SENSOR_PROFILES['ideal'].fusion),
    'realistic': SensorPreset(
        SensorParams(pressure_sigma=0.1 * BAR, pressure_resolution=400 * BAR / (0.8 * 4096),
                     pressure_delay=1e-3, pressure_rate=1000.0,
                     stroke_sigma=1e-6, stroke_resolution=2e-6, stroke_delay=1e-3,
                     stroke_rate=1000.0,
                     attitude_sigma=0.05 * MM_M, attitude_resolution=0.01 * MM_M,
                     attitude_delay=1.0, attitude_rate=1.0,
                     inclinometer=1.0, inclinometer_sigma=INCL_SIGMA,
                     inclinometer_resolution=INCL_RESOLUTION, inclinometer_delay=0.1,
                     inclinometer_rate=10.0, inclinometer_bias=0.05 * DEG,
                     inclinometer_lever=2.0),
        '0-400 bar transducer (4-20 mA, 12-bit input); magnetostrictive stroke sensor '
        '(SSI, 2 um); '
        'laser guidance at 1 Hz, 1 s late; MEMS inclinometer at 10 Hz, 2 m ahead of the '
        'pivot (docs/MODEL.md)',
        attitude_controller=SENSOR_PROFILES['realistic'].attitude_controller,
        allocation=SENSOR_PROFILES['realistic'].allocation,
        fusion=SENSOR_PROFILES['realistic'].fusion),
}


def preset(name: str) -> SensorPreset:
    """The preset ``name``, or InputError listing the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise InputError(f'unknown sensor preset {name!r}; allowed: '
                         + ', '.join(sorted(PRESETS))) from None


def sensor_params(name: str, overrides: Mapping[str, float]) -> SensorParams:
    """The preset's sensors with ``--set sensors.<name>`` overrides, validated."""
    return with_overrides(preset(name).sensors, overrides, 'sensors.')


ATTITUDE_KEY = 1000
"""Noise stream key of the guidance's pitch (yaw: + 1, the inclinometer: + 2); zone i's
pressure and stroke use 2 i and 2 i + 1."""


def inclinometer_truth(p: SensorParams, pitch: float, pitch_acc: float) -> float:
    """What the inclinometer feels (rad): the pitch, its zero offset and the tilt of the
    tangential acceleration at its lever arm, theta + bias + l theta''/g."""
    return pitch + p.inclinometer_bias + p.inclinometer_lever * pitch_acc / G


class SensorBank:
    """All sensors of a run: the pressure and stroke channels of the zones ``zone_ids``,
    optionally the guidance system's pitch and yaw (``attitude``) and then, where fitted, the
    inclinometer's pitch, stepped once per control step (module docstring). Every channel
    draws from its own stream (``SeedSequence(seed, spawn_key=(key,))``), so a zone's
    readings do not depend on which other zones are simulated: the one-zone runner and the
    four-zone plant node read alike."""

    BLOCK = 4096

    def __init__(self, params: SensorParams, h: float, zone_ids: Sequence[int],
                 attitude: bool, seed: int | None) -> None:
        self.params, self.h, self.n_zones = params, h, len(zone_ids)
        self.inclinometer = attitude and params.inclinometer != 0.0
        kinds = (['pressure', 'stroke'] * self.n_zones + (['attitude'] * 2 if attitude else [])
                 + (['inclinometer'] if self.inclinometer else []))
        keys = [2 * z + j for z in zone_ids for j in (0, 1)] + (
            [ATTITUDE_KEY, ATTITUDE_KEY + 1] if attitude else []) + (
            [ATTITUDE_KEY + 2] if self.inclinometer else [])
        self.n_ch = len(kinds)
        self.ideal = params.ideal
        steps = [params.steps(k, h) for k in kinds]
        self.period = np.array([s[0] for s in steps])
        self.delay = np.array([s[1] for s in steps])
        self.sigma = np.array([getattr(params, f'{k}_sigma') for k in kinds])
        self.res = np.array([getattr(params, f'{k}_resolution') for k in kinds])
        self.depth = int((self.delay + self.period).max()) + 1 if self.n_ch else 1
        self.history = np.zeros((self.depth, self.n_ch))
        self.held = np.zeros(self.n_ch)
        self.rngs = [np.random.Generator(np.random.PCG64(
            np.random.SeedSequence(seed, spawn_key=(k,)))) for k in keys]
        self.noise = np.zeros((0, self.n_ch))
        self.out = np.zeros(self.n_ch)
        self.out_rate = np.zeros(self.n_ch)
        self.age = np.zeros(self.n_ch, dtype=np.int64)
        """Per channel: control steps since the reading given at the last step was taken."""
        self._n = -1

    def _noise(self, n: int) -> np.ndarray:
        k = n % self.BLOCK
        if k == 0 or len(self.noise) == 0:
            self.noise = np.stack([r.standard_normal(self.BLOCK) for r in self.rngs], axis=1)
        return self.noise[k]

    def read(self, n: int, truth: Sequence[float] | np.ndarray) -> np.ndarray:
        """The readings at step n (n = 0, 1, 2, ... in order) of the true values ``truth``
        (zone 0 pressure, zone 0 stroke, zone 1 pressure, ..., then pitch, yaw)."""
        if n == self._n:  # the same step again (a re-sent step): the same readings
            return self.out
        x = np.asarray(truth, dtype=float)
        if self.ideal:
            prev = self.out if self._n >= 0 else x
            self.out_rate = (x - prev) / self.h
            self.out = x
            self._n = n
            return x
        self.age = reading_age(n, self.period, self.delay)
        noise = self._noise(n)
        due = n % self.period == 0
        sample = x + self.sigma * noise
        quant = self.res > 0.0
        sample[quant] = self.res[quant] * np.round(sample[quant] / self.res[quant])
        if n == 0:  # the machine was measuring before t = 0: every delay line starts full
            self.history[:] = sample
            self.held = sample.copy()
        self.held = np.where(due, sample, self.held)
        self.history[n % self.depth] = self.held
        cols = np.arange(self.n_ch)
        out = self.history[(n - np.minimum(self.delay, n)) % self.depth, cols]
        # the trend (ShieldAttitude rates): change over the sensor's own update interval
        lagged = self.history[(n - np.minimum(self.delay + self.period, n)) % self.depth, cols]
        self.out_rate = (out - lagged) / (self.period * self.h)
        self.out = out
        self._n = n
        return out

    def fresh(self, channel: int) -> bool:
        """Whether the reading of ``channel`` at the last step is new: taken after the one
        of the step before (the first one is; the reading taken at step 0 that arrives
        ``delay`` later is the one given since step 0, not a new one)."""
        n = self._n
        return (n == 0 or self.ideal
                or bool(n > self.delay[channel] and self.age[channel] == self.delay[channel]))

    def zones(self) -> list[ZoneSensorsData]:
        """The zones' readings of the last step."""
        o = self.out
        return [ZoneSensorsData(pressure=float(o[2 * i]), stroke=float(o[2 * i + 1]))
                for i in range(self.n_zones)]

    def attitude(self) -> tuple[float, float, float, float]:
        """(pitch, yaw, pitch trend, yaw trend) of the guidance system at the last step."""
        k = 2 * self.n_zones
        o, r = self.out, self.out_rate
        return float(o[k]), float(o[k + 1]), float(r[k]), float(r[k + 1])

    def guidance_age(self) -> float:
        """Age (s) of the guidance reading of the last step."""
        return float(self.age[2 * self.n_zones]) * self.h

    def inclinometer_reading(self) -> tuple[float, float]:
        """(pitch, age s) of the inclinometer at the last step (NaN, 0 where none)."""
        if not self.inclinometer:
            return math.nan, 0.0
        k = 2 * self.n_zones + 2
        return float(self.out[k]), float(self.age[k]) * self.h


def reading_age(n: int, period: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """Control steps since the reading each channel gives at step n was taken: a reading is
    taken every ``period`` steps and given ``delay`` steps later; before the first one
    arrives the channel gives the reading taken at step 0 (it was measuring before t = 0)."""
    return np.where(n < delay, n, delay + (n - delay) % period)


def describe_sensors(name: str, params: SensorParams, seed: int | None) -> dict[str, Any]:
    """What run.json records of the sensors."""
    return {'preset': name, 'seed': seed, **dataclasses.asdict(params)}
