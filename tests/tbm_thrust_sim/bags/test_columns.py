"""Columnar CDR blocks (tbm_thrust_sim.bags.columns, BagWriter.write_columns / write_blocks,
tbm_thrust_sim.running.record_blocks): the bag written from numpy columns is, record for record and
byte for byte, the bag write() writes from the same messages as dicts."""

from __future__ import annotations

import math
import os
import signal
import struct
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from tbm_thrust_control import messages as m
from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneSensorsData,
    ZoneSetpointData,
)
from tbm_thrust_sim.bags import bag, columns, interrupts, msgdefs, writer
from tbm_thrust_sim.bags.bag import BagReader, BagWriter
from tbm_thrust_sim.running import record_blocks
from tbm_thrust_sim.running.zone_runner import publish_zone
from tbm_thrust_sim.scenarios.guidance import POSE_STAMPED, SHIELD_GUIDANCE

SPECIAL = [0.0, -0.0, 5e-324, -2.5e-310, 2.2250738585072014e-308, 1.7976931348623157e308,
           -1e300, 1e-300, math.inf, -math.inf, math.nan, 1 / 3, -123456.789]
INT_MAX = {'uint8': 255, 'uint32': 2**32 - 1}

TYPES = [m.ZONE_STATE, m.ZONE_SENSORS, m.ZONE_SETPOINT, m.ZONE_COMMAND, m.CONTROLLER_STATE,
         m.SHIELD_ATTITUDE, m.ATTITUDE_SETPOINT, SHIELD_GUIDANCE, POSE_STAMPED]


def bag_in(tmp_path: Path, name: str) -> Path:
    """``tmp_path/name/run.mcap``: bags compared byte for byte share the file name, which the
    rosbag2 metadata record holds."""
    (tmp_path / name).mkdir(exist_ok=True)
    return tmp_path / name / 'run.mcap'


def leaves(msgtype: str, prefix: str = '') -> list[tuple[str, str]]:
    """(dotted name, type) of every field after the header, nested messages expanded (an
    independent walk of the .msg definitions)."""
    out = []
    fields = msgdefs.fields(msgtype)
    for ftype, name in (fields[1:] if not prefix else fields):
        base = ftype[:-2] if ftype.endswith('[]') else ftype
        if base in msgdefs.PRIMITIVES:
            out.append((prefix + name, ftype))
        else:
            nested = base if '/' in base else msgtype.split('/')[0] + '/' + base
            out += leaves(nested, prefix + name + '.')
    return out


def random_columns(msgtype: str, n: int, rng: np.random.Generator,
                   k: dict[str, int] | None = None) -> dict[str, Any]:
    """Columns of every field: floats mixed with -0.0, subnormals, huge values, inf, NaN;
    integers up to their maximum; sequences (n, k); strings and zone_id constant."""
    cols: dict[str, Any] = {}
    for name, ftype in leaves(msgtype):
        if ftype == 'float64':
            col = rng.normal(0, 1e6, n)
            pick = rng.random(n) < 0.5
            col[pick] = rng.choice(SPECIAL, int(pick.sum()))
            cols[name] = col
        elif ftype == 'float64[]':
            cols[name] = rng.choice(SPECIAL, (n, (k or {}).get(name, 2)))
        elif ftype == 'bool':
            cols[name] = rng.random(n) < 0.5
        elif ftype == 'string':
            cols[name] = 'asmc-ü'
        elif name == 'zone_id':
            cols[name] = int(rng.integers(0, 4))
        else:
            cols[name] = rng.integers(0, INT_MAX[ftype], n, endpoint=True)
            cols[name][0] = INT_MAX[ftype]
    return cols


def as_dicts(msgtype: str, stamps: np.ndarray, cols: dict[str, Any],
             frame_id: str) -> list[dict[str, Any]]:
    """The block as write()'s message dicts, built one message at a time in Python."""
    types = dict(leaves(msgtype))
    out = []
    for i, stamp in enumerate(stamps):
        sec, nanosec = divmod(int(stamp), 1_000_000_000)
        msg: dict[str, Any] = {'header': {'stamp': {'sec': sec, 'nanosec': nanosec},
                                          'frame_id': frame_id}}
        for name, col in cols.items():
            t = types[name]
            value: Any = col if np.ndim(col) == 0 else col[i]
            if t == 'float64':
                value = float(value)
            elif t == 'float64[]':
                value = [float(v) for v in value]
            elif t == 'bool':
                value = bool(value)
            elif t != 'string':
                value = int(value)
            node = msg
            *parents, leaf = name.split('.')
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = value
        out.append(msg)
    return out


def stamps_of(n: int, rng: np.random.Generator) -> np.ndarray:
    return (np.sort(rng.integers(0, 3_000_000_000_000, n)) + np.arange(n)).astype(np.int64)


def records(path: Path) -> list[tuple[str, bytes, int, int, int]]:
    with BagReader(path) as reader:
        return [(c.topic, bytes(r.data), r.log_time, r.publish_time, r.sequence)
                for _, c, r in reader.records()]


def frame_of(msgtype: str) -> str:
    return 'tunnel' if msgtype in (SHIELD_GUIDANCE, POSE_STAMPED) else ''


@pytest.mark.parametrize('msgtype', TYPES)
def test_block_equals_the_dicts_byte_for_byte(msgtype: str, tmp_path: Path) -> None:
    rng = np.random.default_rng(abs(hash(msgtype)) % 2**32)
    frame = frame_of(msgtype)
    blocks = []
    for n, k in ((7, 0), (1, 3), (40, 1)):  # several blocks, the sequences' lengths change
        stamps = stamps_of(n, rng) + 4_000_000_000_000 * len(blocks)
        k_of = {name: k + j for j, (name, t) in enumerate(leaves(msgtype)) if t.endswith('[]')}
        blocks.append((stamps, random_columns(msgtype, n, rng, k_of)))
    with BagWriter(bag_in(tmp_path, 'dicts')) as w:
        for stamps, cols in blocks:
            for msg, stamp in zip(as_dicts(msgtype, stamps, cols, frame), stamps, strict=True):
                w.write('/topic', msgtype, msg, int(stamp))
    with BagWriter(bag_in(tmp_path, 'columns')) as w:
        for stamps, cols in blocks:
            w.write_columns('/topic', msgtype, stamps, cols, frame_id=frame)
    ours, theirs = records(bag_in(tmp_path, 'columns')), records(bag_in(tmp_path, 'dicts'))
    assert len(ours) == 48
    assert [r[4] for r in ours] == list(range(1, 49))  # sequence continues across blocks
    assert ours == theirs
    assert (bag_in(tmp_path, 'columns')).read_bytes() == (bag_in(tmp_path, 'dicts')).read_bytes()
    # decoded with mcap_ros2 (the reader's decoder): the fields, bit for bit
    decoded = [bag.to_dict(r.msg) for r in bag.read_messages(bag_in(tmp_path, 'columns'))]
    expected = [d for stamps, cols in blocks for d in as_dicts(msgtype, stamps, cols, frame)]
    assert len(decoded) == len(expected)

    def bits(x: Any) -> Any:
        if isinstance(x, dict):
            return {key: bits(v) for key, v in x.items()}
        if isinstance(x, list):
            return [bits(v) for v in x]
        return struct.pack('<d', x) if isinstance(x, float) else x
    for got, want in zip(decoded, expected, strict=True):
        assert bits(got) == bits(want)


def test_the_layout_follows_the_cdr_alignment() -> None:
    """ControllerState, frame 'ab', controller 'pid', k = 1 and 0: offsets by hand."""
    lay = columns.layout(m.CONTROLLER_STATE, 'ab', (('controller', 'pid'),),
                         (('sliding_surface', 1), ('estimates', 0)))
    fields = lay.dtype.fields
    assert fields is not None
    # 4 encapsulation | sec 4..8 | nanosec 8..12 | len 12..16 'ab\0' 16..19 | zone_id 19 |
    # len 20..24 'pid\0' 24..28 | count 28..32 | pad to 8 (from byte 4): 36 | s 36..44 |
    # count 44..48 | saturated 48 | pad | rejected 52..56
    assert {name: fields[name][1] for name in lay.dtype.names or ()} == {
        '_sec': 4, '_nanosec': 8, 'zone_id': 19, 'sliding_surface': 36, 'saturated': 48,
        'rejected_inputs': 52}
    assert lay.size == 56
    assert lay.template[:4] == b'\x00\x01\x00\x00'
    assert lay.template[12:19] == b'\x03\x00\x00\x00ab\x00'
    assert lay.template[20:28] == b'\x04\x00\x00\x00pid\x00'
    assert lay.template[28:32] == b'\x01\x00\x00\x00'
    assert lay.template[44:48] == bytes(4)


def zone_samples(n: int, rng: np.random.Generator) -> dict[str, dict[str, Any]]:
    return {t: {name: col for name, col in random_columns(t, n, rng, {
        'sliding_surface': 1, 'estimates': 3}).items() if name not in ('zone_id', 'controller')}
        for t in (m.ZONE_STATE, m.ZONE_SENSORS, m.ZONE_SETPOINT, m.ZONE_COMMAND,
                  m.CONTROLLER_STATE)}


def test_record_zone_block_is_publish_zone(tmp_path: Path) -> None:
    """Two zones, two blocks each: the bag equals the one publish_zone writes per sample
    through BagWriter.write, byte for byte (same topics, types, stamps, order)."""
    rng = np.random.default_rng(11)
    n = 25
    stamps = np.arange(n, dtype=np.int64) * 10_000_000
    plan = [(zid, b, zone_samples(n, rng)) for b in range(2) for zid in (0, 3)]
    with BagWriter(bag_in(tmp_path, 'dicts')) as w:
        for zid, b, cols in plan:
            st, sn, sp, cm, cs = (cols[t] for t in (m.ZONE_STATE, m.ZONE_SENSORS,
                                                    m.ZONE_SETPOINT, m.ZONE_COMMAND,
                                                    m.CONTROLLER_STATE))
            for i in range(n):
                y = SimpleNamespace(**{key: v[i] for key, v in st.items()})
                status = ControllerStatus(
                    sliding_surface=tuple(cs['sliding_surface'][i]),
                    estimates=tuple(cs['estimates'][i]), saturated=bool(cs['saturated'][i]),
                    rejected=int(cs['rejected_inputs'][i]))
                publish_zone(w.write, int(stamps[i]) + b * n * 10_000_000, zid, y,
                             ZoneSensorsData(pressure=sn['pressure'][i], stroke=sn['stroke'][i]),
                             ZoneSetpointData(speed=sp['speed'][i], pressure=sp['pressure'][i]),
                             ZoneCommandData(pfcv_input=cm['pfcv_input'][i],
                                             pprv_input=cm['pprv_input'][i]),
                             'asmc', status)
    with BagWriter(bag_in(tmp_path, 'columns')) as w:
        for zid, b, cols in plan:
            record_blocks.record_zone_block(
                w, zid, 'asmc', stamps + b * n * 10_000_000, cols[m.ZONE_STATE],
                cols[m.ZONE_SENSORS], cols[m.ZONE_SETPOINT], cols[m.ZONE_COMMAND],
                cols[m.CONTROLLER_STATE])
    assert len(records(bag_in(tmp_path, 'columns'))) == 2 * 2 * 5 * n
    assert records(bag_in(tmp_path, 'columns')) == records(bag_in(tmp_path, 'dicts'))
    assert (bag_in(tmp_path, 'columns')).read_bytes() == (bag_in(tmp_path, 'dicts')).read_bytes()
    # any other sink gets the message dicts publish_zone gives it
    got: list[tuple[str, str, dict[str, Any], int]] = []
    want: list[tuple[str, str, dict[str, Any], int]] = []
    zid, _, cols = plan[0]
    record_blocks.record_zone_block(lambda *a: got.append(a), zid, 'asmc', stamps,
                                    cols[m.ZONE_STATE], cols[m.ZONE_SENSORS],
                                    cols[m.ZONE_SETPOINT], cols[m.ZONE_COMMAND],
                                    cols[m.CONTROLLER_STATE])
    with BagReader(bag_in(tmp_path, 'dicts')) as reader:
        want = [(r.topic, r.msgtype, bag.to_dict(r.msg), r.log_time_ns)
                for r in reader.messages() if r.topic.startswith(f'/tbm/zone_{zid}/')][:5 * n]
    assert len(got) == 5 * n
    assert all(isinstance(msg['zone_id'], int) and isinstance(msg['pressure'], float)
               for _, t, msg, _ in got if t == m.ZONE_STATE)
    assert repr([(t, ty, msg, s) for t, ty, msg, s in got]) == repr(want)


def test_attitude_blocks_are_the_shield_runner_topics(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    n = 30
    stamps = 1_000_000_000 + np.arange(n, dtype=np.int64) * 50_000_000
    att = random_columns(m.SHIELD_ATTITUDE, n, rng)
    att['age'] = np.zeros(n)  # the truth's
    meas = random_columns(m.SHIELD_ATTITUDE, n, rng)
    est = random_columns(m.SHIELD_ATTITUDE, n, rng)
    sp = random_columns(m.ATTITUDE_SETPOINT, n, rng)
    status = {key: v for key, v in random_columns(m.CONTROLLER_STATE, n, rng, {
        'sliding_surface': 2, 'estimates': 0}).items() if key not in ('zone_id', 'controller')}
    with BagWriter(bag_in(tmp_path, 'dicts')) as w:
        for i in range(n):  # as simulate_shield's sink calls
            stamp = int(stamps[i])
            w.write(m.ATTITUDE, m.SHIELD_ATTITUDE, m.shield_attitude(
                stamp, att['pitch'][i], att['yaw'][i], att['pitch_rate'][i],
                att['yaw_rate'][i]), stamp)
            keys = ('pitch', 'yaw', 'pitch_rate', 'yaw_rate', 'age')
            w.write(m.ATTITUDE_MEASURED, m.SHIELD_ATTITUDE, m.shield_attitude(
                stamp, *(meas[key][i] for key in keys)), stamp)
            w.write(m.ATTITUDE_ESTIMATE, m.SHIELD_ATTITUDE, m.shield_attitude(
                stamp, *(est[key][i] for key in keys)), stamp)
            w.write(m.ATTITUDE_SETPOINT_TOPIC, m.ATTITUDE_SETPOINT,
                    m.attitude_setpoint(stamp, sp['pitch'][i], sp['yaw'][i]), stamp)
            w.write(m.ATTITUDE_CONTROLLER_STATE, m.CONTROLLER_STATE, m.controller_state(
                stamp, m.ATTITUDE_CONTROLLER_ID, 'smc', ControllerStatus(
                    tuple(status['sliding_surface'][i]), tuple(status['estimates'][i]),
                    bool(status['saturated'][i]), int(status['rejected_inputs'][i]))), stamp)
    with BagWriter(bag_in(tmp_path, 'columns')) as w:
        record_blocks.record(w, stamps, record_blocks.attitude_blocks(att, meas, sp, 'smc',
                                                                      status, estimate=est))
    assert len(records(bag_in(tmp_path, 'columns'))) == 5 * n
    assert (bag_in(tmp_path, 'columns')).read_bytes() == (bag_in(tmp_path, 'dicts')).read_bytes()


def test_scalars_log_times_and_empty_blocks(tmp_path: Path) -> None:
    stamps = np.array([5, 1_000_000_007, 2_000_000_000], dtype=np.int64)
    logs = stamps + 123
    with BagWriter(bag_in(tmp_path, 'a')) as w:
        w.write_columns('/s', m.ZONE_SETPOINT, stamps[:0], {
            'zone_id': 1, 'speed': np.zeros(0), 'pressure': np.zeros(0)})  # nothing written
        w.write_columns('/s', m.ZONE_SETPOINT, stamps, {
            'zone_id': 1, 'speed': 2.5e-4, 'pressure': np.array([1, 2, 3])},
            log_times_ns=logs)
    with BagWriter(bag_in(tmp_path, 'b')) as w:
        for s, log, p in zip(stamps.tolist(), logs.tolist(), (1.0, 2.0, 3.0), strict=True):
            w.write('/s', m.ZONE_SETPOINT, {'header': m.header(s), 'zone_id': 1,
                                            'speed': 2.5e-4, 'pressure': p}, s,
                    log_time_ns=log)
    assert records(bag_in(tmp_path, 'a')) == records(bag_in(tmp_path, 'b'))
    assert (bag_in(tmp_path, 'a')).read_bytes() == (bag_in(tmp_path, 'b')).read_bytes()


def good_status(n: int) -> dict[str, Any]:
    return {'zone_id': 0, 'controller': 'pid', 'sliding_surface': np.zeros((n, 1)),
            'estimates': np.zeros((n, 0)), 'saturated': np.zeros(n, bool),
            'rejected_inputs': np.zeros(n)}


@pytest.mark.parametrize(('change', 'match'), [
    ({'estimates': None}, r"/z: .*ControllerState block lacks fields \['estimates'\]"),
    ({'extra': 1.0}, r"/z: .*has unknown fields \['extra'\]"),
    ({'rejected_inputs': np.zeros(3)}, r'/z: .*ControllerState\.rejected_inputs must be a'
                                       r' scalar or have shape \(4,\), not \(3,\)'),
    ({'sliding_surface': np.zeros(4)}, r'/z: .*\.sliding_surface must have shape \(n, k\)'),
    ({'sliding_surface': np.zeros((5, 2))}, r'sliding_surface must have shape \(n, k\)'
                                            r' with n = 4'),
    ({'controller': 3}, r'/z: .*\.controller is a string constant per block, not int'),
    ({'zone_id': 300}, r'/z: .*\.zone_id \(uint8\) must lie in \[0, 255\], found 300'),
    ({'rejected_inputs': np.array([0, 1.5, 2, 3])}, r'rejected_inputs \(uint32\) must hold'
                                                    r' whole numbers, found 1\.5'),
    ({'rejected_inputs': np.array([0, -1, 2, 3])}, r'rejected_inputs \(uint32\) must lie in'),
    ({'saturated': np.array(['a'] * 4)}, r'saturated \(bool\) must be numeric'),
])
def test_bad_columns_raise_naming_topic_and_field(tmp_path: Path, change: dict[str, Any],
                                                  match: str) -> None:
    fields = good_status(4)
    for key, v in change.items():
        if v is None:
            del fields[key]
        else:
            fields[key] = v
    with BagWriter(bag_in(tmp_path, 'b')) as w:
        with pytest.raises(ValueError, match=match):
            w.write_columns('/z', m.CONTROLLER_STATE, np.arange(4), fields)
        w.write_columns('/z', m.CONTROLLER_STATE, np.arange(4), good_status(4))
    assert len(records(bag_in(tmp_path, 'b'))) == 4  # the bad block wrote nothing


def test_bad_stamps_types_and_blocks(tmp_path: Path) -> None:
    ok = good_status(2)
    with BagWriter(bag_in(tmp_path, 'b')) as w:
        with pytest.raises(ValueError, match=r'/z: stamps_ns must be integers'):
            w.write_columns('/z', m.CONTROLLER_STATE, np.array([0.0, 1.0]), ok)
        with pytest.raises(ValueError, match=r'/z: stamps_ns must lie in \[0, '):
            w.write_columns('/z', m.CONTROLLER_STATE, np.array([-1, 1]), ok)
        with pytest.raises(ValueError, match=r'/z: stamps_ns must have shape \(n,\)'):
            w.write_columns('/z', m.CONTROLLER_STATE, np.zeros((2, 1), int), ok)
        with pytest.raises(ValueError, match=r'/z: log_times_ns must be integers'):
            w.write_columns('/z', m.CONTROLLER_STATE, np.arange(2), ok, log_times_ns=[1])
        with pytest.raises(ValueError, match=r'/d: diagnostic_msgs/msg/DiagnosticArray is not'
                                             r' fixed-layout: field status is'):
            w.write_columns('/d', m.DIAGNOSTIC_ARRAY, np.arange(2), {})
        with pytest.raises(ValueError, match=r'/p: nav_msgs/msg/Path is not fixed-layout'):
            w.write_columns('/p', 'nav_msgs/msg/Path', np.arange(2), {})
        with pytest.raises(ValueError, match=r'/c: .*Clock is not fixed-layout: its first'):
            w.write_columns('/c', 'rosgraph_msgs/msg/Clock', np.arange(2), {})
        with pytest.raises(ValueError, match=r"/u: unknown message type 'tbm_thrust_msgs/msg/No"):
            w.write_columns('/u', 'tbm_thrust_msgs/msg/Nope', np.arange(2), {})
        w.write_columns('/z', m.CONTROLLER_STATE, np.arange(2), ok)
        with pytest.raises(ValueError, match=r'/z: already written as .*ControllerState'):
            w.write_columns('/z', m.ZONE_SETPOINT, np.arange(2),
                            {'zone_id': 0, 'speed': 0.0, 'pressure': 0.0})
        # a bad block among several: nothing of any of them is written
        with pytest.raises(ValueError, match=r'/b: .*ZoneCommand block lacks'):
            w.write_blocks(np.arange(2), [
                columns.Block('/a', m.ZONE_SETPOINT, {'zone_id': 0, 'speed': 0.0,
                                                      'pressure': 0.0}),
                columns.Block('/b', m.ZONE_COMMAND, {'zone_id': 0})])
    assert bag.bag_topics(bag_in(tmp_path, 'b')) == {'/z': m.CONTROLLER_STATE}
    assert len(records(bag_in(tmp_path, 'b'))) == 2


def test_an_interrupt_inside_a_block_waits_for_the_record(tmp_path: Path) -> None:
    """Ctrl-C in the middle of a block's 4th add_message: the record is completed and the
    interrupt raised at the end of its group of samples (writer._GROUP), the rest of the block
    not written; the sequence numbers go on from there; the bag closes whole."""
    old = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    interrupts.install()
    path = bag_in(tmp_path, 'b')
    n = 2 * writer._GROUP + 10
    try:
        with BagWriter(path, chunk_size=256) as w:
            inner = w._writer.add_message
            done: list[int] = []

            def slow_add(*args: Any, **kw: Any) -> None:
                if len(done) == 3:
                    os.kill(os.getpid(), signal.SIGINT)  # arrives now, in the middle
                    time.sleep(0.01)
                inner(*args, **kw)
                done.append(1)
            w._writer.add_message = slow_add  # type: ignore[method-assign]
            with pytest.raises(KeyboardInterrupt):
                w.write_columns(m.ATTITUDE, m.SHIELD_ATTITUDE, np.arange(n), {
                    'pitch': np.zeros(n), 'yaw': np.zeros(n), 'pitch_rate': np.zeros(n),
                    'yaw_rate': np.zeros(n), 'age': np.zeros(n)})
            # sample 0 alone (it registers the channel), then the first group
            assert len(done) == 1 + writer._GROUP
            w._writer.add_message = inner  # type: ignore[method-assign]
            w.write(m.ATTITUDE, m.SHIELD_ATTITUDE, m.shield_attitude(n, 0.0, 0.0, 0.0, 0.0), n)
    finally:
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])
    got = records(path)
    assert [r[4] for r in got] == list(range(1, writer._GROUP + 3))
    assert [r[2] for r in got] == [*range(writer._GROUP + 1), n]


def test_float64_columns_for_bool_and_integer_fields(tmp_path: Path) -> None:
    """A compiled loop returns float64 columns for every numeric field: bool fields convert
    as bool(v) (0.5, -1, NaN are true, -0.0 false), integral floats into integer fields."""
    sat = np.array([0.0, 2.0, 0.5, -0.0, -1.0, math.nan])
    rej = np.array([0.0, 1.0, 7.0, 4294967295.0, 3.0, 0.0])
    n = len(sat)
    stamps = np.arange(n, dtype=np.int64) * 1_000_000
    with BagWriter(bag_in(tmp_path, 'a')) as w:
        w.write_columns('/c', m.CONTROLLER_STATE, stamps, {
            'zone_id': 2.0, 'controller': 'pid', 'sliding_surface': np.ones((n, 1)),
            'estimates': np.zeros((n, 0)), 'saturated': sat, 'rejected_inputs': rej})
    with BagWriter(bag_in(tmp_path, 'b')) as w:
        for i in range(n):
            w.write('/c', m.CONTROLLER_STATE, m.controller_state(
                int(stamps[i]), 2, 'pid', ControllerStatus((1.0,), (), bool(sat[i]),
                                                           int(rej[i]))), int(stamps[i]))
    with BagReader(bag_in(tmp_path, 'a')) as reader:
        assert [r.msg.saturated for r in reader.messages()] == [False, True, True, False,
                                                                 True, True]
    assert (bag_in(tmp_path, 'a')).read_bytes() == (bag_in(tmp_path, 'b')).read_bytes()


def test_columns_read_back_what_the_messages_hold(tmp_path: Path) -> None:
    """BagReader.columns: one pass, the flat topics as arrays equal to the decoded messages
    (stamps as the analysis computes them); a topic with sequences or strings is None."""
    rng = np.random.default_rng(11)
    n = 300
    stamps = np.sort(rng.integers(0, 10**12, n)).astype(np.int64)
    att = {k: rng.normal(size=n) for k in ('pitch', 'yaw', 'pitch_rate', 'yaw_rate', 'age')}
    with BagWriter(tmp_path / 'c.mcap') as w:
        w.write_blocks(stamps, [
            columns.Block(m.ATTITUDE, m.SHIELD_ATTITUDE, att),
            columns.Block(m.ATTITUDE_CONTROLLER_STATE, m.CONTROLLER_STATE,
                          {'zone_id': 255, 'controller': 'smc',
                           'sliding_surface': rng.normal(size=(n, 2)),
                           'estimates': rng.normal(size=(n, 4)), 'saturated': 0.0,
                           'rejected_inputs': 0})])
    with BagReader(tmp_path / 'c.mcap') as r:
        cols = r.columns([m.ATTITUDE, m.ATTITUDE_CONTROLLER_STATE, '/nope'])
        msgs = [x.msg for x in r.messages([m.ATTITUDE])]
    assert cols[m.ATTITUDE_CONTROLLER_STATE] is None
    assert cols['/nope'] is None
    got = cols[m.ATTITUDE]
    assert got is not None
    for k, v in att.items():
        assert np.array_equal(got[k], v)
        assert got[k].tolist() == [getattr(msg, k) for msg in msgs]
    assert got['stamp'].tolist() == [float(x.header.stamp.sec) + 1e-9 * float(
        x.header.stamp.nanosec) for x in msgs]
