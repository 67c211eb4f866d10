"""Zone-response PNG: written, sized as specified, and rejecting bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from tbm_thrust_sim.analysis.plots import ZoneSeries, plot_zone_response


def make_series(label: str, gain: float, n: int = 400, with_pprv: bool = False) -> ZoneSeries:
    t = np.linspace(0.0, 40.0, n)  # s
    speed_sp = np.where(t < 20.0, 1.0e-3, 1.5e-3)  # m/s
    pressure_sp = np.where(t < 20.0, 6.4e6, 7.3e6)  # Pa
    lag = 1 - np.exp(-gain * (t % 20.0))
    return ZoneSeries(
        label=label, t=t, speed=speed_sp * lag, speed_sp=speed_sp,
        pressure=pressure_sp * lag, pressure_sp=pressure_sp,
        pprv_pressure=pressure_sp + 0.5e5 if with_pprv else None,
    )


def test_png_is_written_with_expected_size(tmp_path: Path) -> None:
    series = [make_series('PID', 0.3), make_series('ASMC', 1.5, n=900, with_pprv=True)]
    out = plot_zone_response(tmp_path / 'sub' / 'fig5.png', series, 'Speed regulation')

    assert out == tmp_path / 'sub' / 'fig5.png'
    assert out.stat().st_size > 20_000
    image = imread(out)
    assert image.shape[:2] == (7 * 120, 11 * 120)  # rows, columns at 11x7 in, 120 dpi
    assert image.std() > 0.05  # not a blank canvas


def test_single_series_accepts_str_path(tmp_path: Path) -> None:
    out = plot_zone_response(str(tmp_path / 'one.png'), [make_series('ASMC', 1.0)], 'One')
    assert out.is_file()


def test_empty_series_raises(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match='at least one ZoneSeries'):
        plot_zone_response(tmp_path / 'x.png', [], 'empty')
    assert not (tmp_path / 'x.png').exists()


@pytest.mark.parametrize('field', ['speed', 'speed_sp', 'pressure', 'pressure_sp', 'pprv_pressure'])
def test_mismatched_lengths_raise(tmp_path: Path, field: str) -> None:
    series = make_series('PID', 0.3, with_pprv=True)
    setattr(series, field, np.zeros(10))
    with pytest.raises(ValueError, match=f"'PID': {field} has shape"):
        plot_zone_response(tmp_path / 'x.png', [series], 'bad')


def test_empty_time_raises(tmp_path: Path) -> None:
    empty = ZoneSeries('PID', [], [], [], [], [])
    with pytest.raises(ValueError, match='t must be a non-empty 1-D array'):
        plot_zone_response(tmp_path / 'x.png', [empty], 'bad')
