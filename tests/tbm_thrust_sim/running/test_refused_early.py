"""Issue 25, defect 4: what cannot run is refused before anything is written."""

from __future__ import annotations

from pathlib import Path

import pytest

from tbm_thrust_sim.cli import main
from tbm_thrust_sim.plant.sensors import MAX_HISTORY_STEPS, SensorBank, SensorParams


@pytest.mark.parametrize(('scenario', 'item'), [
    ('attitude-rectification', 'sensors.attitude_rate=1e-6'),  # was: MemoryError, 82 GiB
    ('attitude-rectification', 'sensors.inclinometer_rate=1e-6'),
    ('load-step', 'sensors.pressure_rate=1e-6'),
    ('load-step', 'sensors.stroke_rate=0.0005'),
])
def test_a_sensor_history_too_long_to_hold_is_refused_up_front(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, scenario: str,
        item: str) -> None:
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'run.json').write_text('{"status": "complete"}')
    (out / f'{scenario}.mcap').write_bytes(b'earlier')
    argv = ['run', scenario, '--sensors', 'realistic', '--set', item, '--overwrite',
            '--quiet', '--out', str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    name = item.partition('=')[0]
    assert err[0].startswith(f'tbm-sim: error: {name} = ')
    assert 'allowed: 0 (every step) or at least' in err[0]
    # the earlier run is still there, whole: the check came before --overwrite removed it
    assert (out / 'run.json').read_text() == '{"status": "complete"}'
    assert (out / f'{scenario}.mcap').read_bytes() == b'earlier'
    assert sorted(p.name for p in out.iterdir()) == [f'{scenario}.mcap', 'run.json']


def test_the_longest_history_allowed_is_held() -> None:
    h = 1e-3
    rate = 1.0 / ((MAX_HISTORY_STEPS - 1000) * h)  # with the realistic 1 s delay: the limit
    period = round(1.0 / (rate * h))
    rate = 1.0 / (period * h)
    bank = SensorBank(SensorParams(pressure_rate=rate, pressure_delay=1.0), h, [0], False, 0)
    assert bank.depth <= MAX_HISTORY_STEPS + 1
