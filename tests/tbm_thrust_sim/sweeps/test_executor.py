"""Sweeps on Dask: the same members give the same results in-process and on a cluster."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tbm_thrust_control.spec import InputError
from tbm_thrust_sim.sweeps import executor as sweep
from tbm_thrust_sim.sweeps import montecarlo

distributed = pytest.importorskip('dask.distributed')


@pytest.mark.parametrize(('n', 'parts'), [(1, 4), (7, 3), (100, 8), (5, 5)])
def test_chunks_cover_every_member_once_in_order(n: int, parts: int) -> None:
    cut = sweep.chunks(n, parts)
    assert [k for r in cut for k in r] == list(range(n))
    assert len(cut) == min(n, parts)
    assert max(len(r) for r in cut) - min(len(r) for r in cut) <= 1


@pytest.fixture(scope='module')
def cluster() -> object:
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def _mc(out: Path, scheduler: str | None, controller: str) -> dict:
    montecarlo.run_montecarlo('load-step', controller, 5, ['plant.V_dead=±20%', 'ground.b=±5%'],
                              11, out, sets=['run.duration=2', 'run.publish_rate=50'],
                              sensors='realistic', scheduler=scheduler)
    return json.loads((out / 'montecarlo.json').read_text())


@pytest.mark.parametrize('controller', ['pid', 'asmc'])
def test_cluster_gives_the_in_process_result(tmp_path: Path, cluster: object,
                                              controller: str) -> None:
    """Two workers, members cut into chunks: metrics and per-member rows equal bit for bit
    (pid steps the batch as arrays, asmc one instance per member)."""
    here = _mc(tmp_path / 'here', None, controller)
    there = _mc(tmp_path / 'there', cluster.scheduler_address, controller)  # type: ignore[attr-defined]
    assert there['scheduler'] == cluster.scheduler_address  # type: ignore[attr-defined]
    assert here['metrics'] == there['metrics']
    assert here['speed_where_feasible'] == there['speed_where_feasible']
    assert ((tmp_path / 'here' / 'runs.csv').read_text()
            == (tmp_path / 'there' / 'runs.csv').read_text())


def test_unreachable_scheduler_is_an_input_error_and_writes_nothing(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch
                                                                     ) -> None:
    monkeypatch.setattr(sweep, 'CONNECT_TIMEOUT', '1s')
    with pytest.raises(InputError, match='cannot connect'):
        _mc(tmp_path / 'x', 'tcp://127.0.0.1:9', 'pid')
    assert not (tmp_path / 'x').exists()
    with pytest.raises(InputError, match='allowed: local or an address'):
        _mc(tmp_path / 'x', 'somewhere', 'pid')


def test_shield_sweep_on_the_cluster_equals_in_process(tmp_path: Path, cluster: object) -> None:
    from tbm_thrust_sim.sweeps import montecarlo_shield
    args = ('attitude-rectification-zones', 'asmc', 'pid', 3, ['plant.K_sv=±10%'], 3)
    sets = ['run.duration=3']
    montecarlo_shield.run_montecarlo_shield(*args, tmp_path / 'a', sets=sets,  # type: ignore[arg-type]
                                            sensors='realistic')
    montecarlo_shield.run_montecarlo_shield(*args, tmp_path / 'b', sets=sets,  # type: ignore[arg-type]
                                            sensors='realistic',
                                            scheduler=cluster.scheduler_address)  # type: ignore[attr-defined]
    assert (tmp_path / 'a' / 'runs.csv').read_text() == (tmp_path / 'b' / 'runs.csv').read_text()
