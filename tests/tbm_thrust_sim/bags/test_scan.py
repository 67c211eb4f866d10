"""Bulk reading through the summary's indexes (tbm_thrust_sim.bags.scan, BagReader.columns):
the same columns, in the same order, as reading every record through mcap's reader; a
corrupt chunk or index is an error; a bag the indexes cannot serve is read the slow way."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import IndexType
from mcap.writer import Writer as McapWriter

from tbm_thrust_control import messages as m
from tbm_thrust_sim.bags import columns, msgdefs, scan
from tbm_thrust_sim.bags.bag import BagError, BagReader, BagWriter

TOPICS = {'/a': m.SHIELD_ATTITUDE, '/s': m.ATTITUDE_SETPOINT, '/z': m.ZONE_STATE}


def attitude(stamp: int, x: float, frame: str = '') -> dict[str, Any]:
    return {'header': m.header(stamp, frame), 'pitch': x, 'yaw': -x, 'pitch_rate': 2 * x,
            'yaw_rate': 0.5, 'age': 0.0}


def setpoint(stamp: int, x: float) -> dict[str, Any]:
    return {'header': m.header(stamp), 'pitch': x, 'yaw': x / 3}


def write_restarted(path: Path, compression: str, chunk_size: int, seed: int) -> None:
    """Three topics written per sample and in blocks, two runs (the stamps go back), a
    repeated stamp, log times out of order across topics, small chunks."""
    rng = np.random.default_rng(seed)
    with BagWriter(path, compression=compression, chunk_size=chunk_size) as w:
        for run in range(2):
            n = int(rng.integers(50, 400))
            stamps = np.sort(rng.integers(0, 10**11, n)).astype(np.int64)
            stamps[n // 2] = stamps[n // 2 - 1]  # a re-sent step
            state = {k: rng.normal(size=n) for k in columns.field_names(m.ZONE_STATE)}
            state['zone_id'] = 2
            state['rejected_commands'] = rng.integers(0, 9, n)
            w.write_blocks(stamps, [columns.Block('/z', m.ZONE_STATE, state)])
            for k in range(n):
                stamp = int(stamps[k])
                late = stamp + int(rng.integers(-10**9, 10**9)) if run else stamp
                w.write('/a', m.SHIELD_ATTITUDE, attitude(stamp, float(rng.normal())), stamp,
                        log_time_ns=max(late, 0))
                if k % 3 == 0:
                    w.write('/s', m.ATTITUDE_SETPOINT, setpoint(stamp, float(k)), stamp)


def slow_columns(path: Path, topics: list[str], monkeypatch: pytest.MonkeyPatch
                 ) -> dict[str, Any]:
    """BagReader.columns with the summary's indexes refused: record by record via mcap."""
    with monkeypatch.context() as patch:
        patch.setattr(scan, 'fixed_size_messages', lambda *a, **k: None)
        with BagReader(path) as reader:
            return reader.columns(topics)


def assert_same(got: dict[str, Any], want: dict[str, Any]) -> None:
    assert got.keys() == want.keys()
    for topic, cols in want.items():
        if cols is None:
            assert got[topic] is None, topic
            continue
        assert got[topic] is not None, topic
        assert got[topic].keys() == cols.keys()
        for name, v in cols.items():
            assert got[topic][name].dtype == v.dtype
            assert np.array_equal(got[topic][name], v, equal_nan=True), (topic, name)


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
@pytest.mark.parametrize('seed', [0, 1])
def test_bulk_columns_equal_record_by_record(tmp_path: Path, compression: str, seed: int,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / 'b.mcap'
    write_restarted(path, compression, 1500 + 700 * seed, seed)
    topics = [*TOPICS, '/nope']
    with BagReader(path) as reader:
        got = reader.columns(topics)
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
            assert summary is not None
            assert len(summary.chunk_indexes) > 5
            assert scan.fixed_size_messages(f, summary, list(summary.channels)) is not None
        log_order = [msg.log_time_ns for msg in reader.messages(['/a'])]
    assert log_order == sorted(log_order)
    assert got['/a'] is not None
    assert len(got['/a']['stamp']) > 100
    assert not np.all(np.diff(got['/a']['stamp']) > 0)  # the restart: stamps go back
    assert_same(got, slow_columns(path, topics, monkeypatch))


def test_messages_of_two_sizes_are_not_columns(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / 'f.mcap'
    with BagWriter(path, chunk_size=600) as w:
        for k in range(40):
            w.write('/a', m.SHIELD_ATTITUDE, attitude(k, 1.0, 'x' * (9 * (k // 20))), k)
            w.write('/s', m.ATTITUDE_SETPOINT, setpoint(k, 1.0), k)
    with BagReader(path) as reader:
        got = reader.columns(['/a', '/s'])
    assert got['/a'] is None
    assert got['/s'] is not None
    assert_same(got, slow_columns(path, ['/a', '/s'], monkeypatch))


def test_only_the_chunks_holding_a_topic_are_read(tmp_path: Path) -> None:
    """A topic recorded only at the start: the chunks after it are not opened (zeroed
    here, they would fail their CRC)."""
    path = tmp_path / 'o.mcap'
    with BagWriter(path, chunk_size=1000) as w:
        for k in range(200):
            if k < 20:
                w.write('/s', m.ATTITUDE_SETPOINT, setpoint(k, float(k)), k)
            w.write('/a', m.SHIELD_ATTITUDE, attitude(k, 1.0), k)
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    sid = next(c.id for c in summary.channels.values() if c.topic == '/s')
    later = [c for c in summary.chunk_indexes if sid not in c.message_index_offsets]
    assert len(later) > 3
    data = bytearray(path.read_bytes())
    for c in later:
        middle = c.chunk_start_offset + c.chunk_length // 2
        data[middle:middle + 8] = bytes(8)
    path.write_bytes(bytes(data))
    with BagReader(path) as reader:
        got = reader.columns(['/s'])['/s']
        assert got is not None
        assert got['pitch'].tolist() == [float(k) for k in range(20)]
        with pytest.raises(BagError, match='corrupt'):
            reader.columns(['/a'])


def test_corrupt_message_index_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / 'c.mcap'
    write_restarted(path, 'zstd', 2000, 3)
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    cid = next(c.id for c in summary.channels.values() if c.topic == '/a')
    chunk = [c for c in summary.chunk_indexes if cid in c.message_index_offsets][1]
    at = chunk.message_index_offsets[cid]
    data = bytearray(path.read_bytes())
    struct.pack_into('<Q', data, at + 15 + 8, 7)  # the first entry's offset: inside a record
    path.write_bytes(bytes(data))
    with BagReader(path) as reader, pytest.raises(BagError, match='corrupt MCAP data'):
        reader.columns(['/a'])


def test_a_bag_without_message_indexes_is_read_record_by_record(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / 'n.mcap'
    with open(path, 'wb') as f:
        w = McapWriter(f, chunk_size=800, index_types=IndexType.CHUNK)
        w.start(profile='ros2', library='test')
        sid = w.register_schema(m.ATTITUDE_SETPOINT, 'ros2msg',
                                msgdefs.schema_text(m.ATTITUDE_SETPOINT).encode())
        cid = w.register_channel('/s', 'cdr', sid)
        with BagWriter(tmp_path / 'ref.mcap') as ref:
            for k in range(100):
                ref.write('/s', m.ATTITUDE_SETPOINT, setpoint(k, float(k)), k)
        with BagReader(tmp_path / 'ref.mcap') as reader:
            for _, _, msg in reader.records():
                w.add_message(cid, msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        assert summary.chunk_indexes
        assert scan.fixed_size_messages(f, summary, [cid]) is None
    with BagReader(path) as reader:
        got = reader.columns(['/s'])['/s']
    assert got is not None
    assert got['pitch'].tolist() == [float(k) for k in range(100)]
