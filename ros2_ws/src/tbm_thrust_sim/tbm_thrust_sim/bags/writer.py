"""Writing bags: :class:`BagWriter` takes messages as dicts of fields (``header`` a nested dict,
see :func:`tbm_thrust_control.messages.header`) or as columns, and CDR-encodes them with the
schema text from :mod:`.msgdefs`. Files have profile ``ros2``, schema encoding ``ros2msg``,
message encoding ``cdr``, a summary with Statistics (rosbag2's Jazzy reader needs it) and
per-channel ``offered_qos_profiles`` metadata and the ``rosbag2`` metadata record
(:mod:`.rosbag2_metadata`: ROS distro, counts) as rosbag2 Jazzy writes them, so ``ros2 bag
info/play`` and Foxglove open them. All times are nanoseconds.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from mcap.writer import Writer as McapWriter

# mcap-ros2-support has no public encoder that works with a plain mcap.writer.Writer (its own
# Writer cannot set channel metadata, which rosbag2 needs for QoS), so we use its internal
# serialize_dynamic, the function that Writer itself uses.
from mcap_ros2._dynamic import EncoderFunction, serialize_dynamic

from tbm_thrust_sim.bags import cdr, columns, interrupts, msgdefs, rosbag2_metadata
from tbm_thrust_sim.bags.records import DEFAULT_QOS, BagError, QosProfile, qos_yaml

_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
_GROUP = 256
"""Samples of a block written per interrupt deferral (BagWriter.write_blocks)."""


class _WriteThrough:
    """Unbuffered file for mcap's Writer: every record batch it writes (each finished chunk
    and its message index) goes straight to the OS, so a crashed process leaves all finished
    chunks on disk. No fsync: an OS crash or power loss may still lose data."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, 'wb', buffering=0)  # noqa: SIM115 (closed in close())

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            view = view[self._file.write(view) or 0:]
        return len(data)

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._file.close()


class BagWriter:
    """Writes an MCAP bag; a context manager (``close()`` on exit).

    :param path: output file (``.mcap``); overwritten if it exists.
    :param compression: chunk compression, ``'zstd'``, ``'lz4'`` or ``'none'``.
    :param chunk_size: target uncompressed chunk size in bytes; a crash loses at most the
        chunk being filled.
    :param qos: per-topic offered QoS overrides; other topics get :data:`DEFAULT_QOS`.
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = 'zstd',
                 chunk_size: int = 1024 * 1024,
                 qos: Mapping[str, QosProfile] | None = None) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(
                f'compression must be one of {sorted(_COMPRESSION)}, not {compression!r}')
        self.path = Path(path)
        self._qos = dict(qos or {})
        self._schemas: dict[str, int] = {}          # type name -> schema id
        self._encoders: dict[str, EncoderFunction] = {}
        self._fields: dict[str, frozenset[str]] = {}
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, type name)
        self._sequence: dict[int, int] = {}
        try:
            self._file = _WriteThrough(self.path)
        except OSError as exc:
            raise BagError(f'{self.path}: cannot create bag: {exc.strerror}') from exc
        self._writer = McapWriter(self._file, chunk_size=chunk_size,  # type: ignore[arg-type]
                                  compression=_COMPRESSION[compression], use_statistics=True,
                                  use_summary_offsets=True)
        self._writer.start(profile=Profile.ROS2, library=f'tbm_thrust_sim; {LIBRARY_IDENTIFIER}')
        self._log_span: tuple[int, int] | None = None  # first and last log time written (ns)
        self._write_metadata()  # as rosbag2 on opening a bag: no messages yet
        self._closed = False
        self.last_sample_ns: int | None = None
        """Stamp of the last sample :meth:`write_blocks` wrote whole (every topic)."""

    def write(self, topic: str, msgtype: str, msg: Mapping[str, Any], stamp_ns: int, *,
              log_time_ns: int | None = None) -> None:
        """Write one message.

        :param msgtype: type name, e.g. ``'tbm_thrust_msgs/msg/ZoneState'``.
        :param msg: every field of the type by name (nested dicts for nested messages).
        :param stamp_ns: header stamp in ns; also the publish time, and the log time unless
            ``log_time_ns`` (ns, e.g. receive time in a recorder) is given.
        """
        if self._closed:
            raise BagError(f'{self.path}: write() after close()')
        log_time = stamp_ns if log_time_ns is None else log_time_ns
        if stamp_ns < 0 or log_time < 0:
            raise ValueError(
                f'{topic}: MCAP times must be >= 0 ns (stamp {stamp_ns}, log {log_time})')
        known = self._channels.get(topic)
        if known and known[1] != msgtype:
            raise ValueError(f'{topic}: already written as {known[1]}, not {msgtype}')
        encoder, fields = self._type(msgtype)
        if fields.symmetric_difference(msg):
            missing, unknown = sorted(fields.difference(msg)), sorted(set(msg) - fields)
            raise ValueError(f'{topic}: {msgtype} message'
                             + (f' lacks fields {missing}' if missing else '')
                             + (f' has unknown fields {unknown}' if unknown else ''))
        try:
            data = encoder(msg)
        except (TypeError, ValueError, AttributeError, KeyError, struct.error) as exc:
            raise ValueError(f'{topic}: cannot encode {msgtype} message: {exc}') from exc
        self.write_raw(topic, msgtype, data, log_time, stamp_ns)

    def write_raw(self, topic: str, msgtype: str, data: bytes, log_time_ns: int,
                  publish_time_ns: int, qos: QosProfile | None = None) -> None:
        """Write an already serialized CDR message (a recorder's raw subscription).

        :param qos: the publisher's offered QoS, kept as channel metadata the first time the
            topic is seen (otherwise the writer's per-topic override or :data:`DEFAULT_QOS`).
        """
        if self._closed:
            raise BagError(f'{self.path}: write() after close()')
        known = self._channels.get(topic)
        if known and known[1] != msgtype:
            raise ValueError(f'{topic}: already written as {known[1]}, not {msgtype}')
        self._type(msgtype)  # registers the schema the first time
        if qos is not None and known is None:
            self._qos[topic] = qos
        channel_id = self._channel(topic, msgtype)
        self._sequence[channel_id] += 1
        interrupts.enter()  # a Ctrl-C waits until the record is whole (bags.interrupts)
        try:
            self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data,
                                     publish_time=publish_time_ns,
                                     sequence=self._sequence[channel_id])
            self._span(log_time_ns, log_time_ns)
        finally:
            interrupts.leave()

    def write_columns(self, topic: str, msgtype: str, stamps_ns: Any,
                      fields: Mapping[str, Any], *, frame_id: str = '',
                      log_times_ns: Any = None) -> None:
        """Write a block of n messages of a fixed-layout type given as columns
        (:func:`tbm_thrust_sim.bags.columns.encode_block`: stamps_ns int (n,), a field as (n,) or a
        scalar, a ``T[]`` as (n, k), strings constant). Each record (data, times, sequence)
        is the one :meth:`write` writes for the equivalent dict.

        :param log_times_ns: log times (ns, (n,)); default the stamps.
        :raises ValueError: naming the topic and field, before anything is written.
        """
        self.write_blocks(stamps_ns, [columns.Block(topic, msgtype, fields, frame_id)],
                          log_times_ns=log_times_ns)

    def write_blocks(self, stamps_ns: Any, blocks: Sequence[columns.Block], *,
                     log_times_ns: Any = None) -> None:
        """Write several topics' blocks sharing the stamps (n,), interleaved sample by
        sample in the order of ``blocks``: the same records in the same order as n rounds of
        :meth:`write` calls, one per block (e.g. ``publish_zone`` per sample), so the file is
        byte for byte the one those calls write. All blocks are validated before anything
        is written (ValueError naming the topic and field).

        Interrupts are deferred (as in :meth:`write_raw`) per group of :data:`_GROUP`
        samples (~1-5 ms of writing): a Ctrl-C inside the block is raised after the group,
        leaving the samples before it written, each record whole.
        """
        if self._closed:
            raise BagError(f'{self.path}: write() after close()')
        encoded: list[tuple[str, str, bytes, int]] = []
        stamps: np.ndarray | None = None
        if len({block.topic for block in blocks}) < len(blocks):
            raise ValueError(f'write_blocks: a topic appears twice in'
                             f' {[block.topic for block in blocks]}')
        for block in blocks:
            known = self._channels.get(block.topic)
            if known and known[1] != block.msgtype:
                raise ValueError(
                    f'{block.topic}: already written as {known[1]}, not {block.msgtype}')
            data, size, these = columns.encode_block(block.topic, block.msgtype, stamps_ns,
                                                     block.fields, frame_id=block.frame_id)
            stamps = these
            encoded.append((block.topic, block.msgtype, data, size))
        if stamps is None or not stamps.shape[0]:
            return
        n = stamps.shape[0]
        if log_times_ns is None:
            logs = stamps
        else:
            logs = np.asarray(log_times_ns)
            if logs.shape != (n,) or logs.dtype.kind not in 'iu':
                raise ValueError(f'{encoded[0][0]}: log_times_ns must be integers of shape'
                                 f' ({n},), not {logs.dtype} {logs.shape}')
            if logs.min() < 0:
                raise ValueError(
                    f'{encoded[0][0]}: MCAP times must be >= 0 ns (log {logs.min()})')
        add, sequence = self._writer.add_message, self._sequence
        stamp_list, log_list = stamps.tolist(), logs.tolist()
        rows: list[tuple[int, int, list[bytes]]] = []  # channel id, first sequence, messages
        written = 0
        try:
            interrupts.enter()  # a Ctrl-C waits until the record is whole (interrupts module)
            try:
                for topic, msgtype, data, size in encoded:
                    self._type(msgtype)  # schema and channel registered where write() does:
                    channel_id = self._channel(topic, msgtype)  # just before the first message
                    msgs = [data[k:k + size] for k in range(0, len(data), size)]
                    rows.append((channel_id, sequence[channel_id] + 1, msgs))
                    add(channel_id, log_list[0], msgs[0], stamp_list[0], rows[-1][1])
                    written += 1
            finally:
                interrupts.leave()
            for start in range(1, n, _GROUP):
                interrupts.enter()  # deferred per group of samples: short, always whole records
                try:
                    for i in range(start, min(start + _GROUP, n)):
                        stamp, log = stamp_list[i], log_list[i]
                        for channel_id, first, msgs in rows:
                            add(channel_id, log, msgs[i], stamp, first + i)
                            written += 1
                finally:
                    interrupts.leave()
        finally:  # the sequence counters of what was written (all, or up to the interrupt)
            whole, rest = divmod(written, len(encoded))
            for j, (channel_id, first, _) in enumerate(rows):
                sequence[channel_id] = first - 1 + whole + (j < rest)
            if whole:
                self.last_sample_ns = stamp_list[whole - 1]
            if written:
                some = logs[:whole + (rest > 0)]
                self._span(int(some.min()), int(some.max()))

    def _span(self, lo: int, hi: int) -> None:
        span = self._log_span
        self._log_span = (lo, hi) if span is None else (min(span[0], lo), max(span[1], hi))

    def _write_metadata(self) -> None:
        """The ``rosbag2`` metadata record of what is written so far."""
        topics = [rosbag2_metadata.TopicCount(topic, msgtype, self._qos.get(topic, DEFAULT_QOS),
                                              self._sequence[channel_id])
                  for topic, (channel_id, msgtype) in self._channels.items()]
        span = self._log_span
        text = rosbag2_metadata.serialized_metadata(
            self.path.name, topics, None if span is None else span[0],
            None if span is None else span[1])
        self._writer.add_metadata(rosbag2_metadata.NAME, {rosbag2_metadata.KEY: text})

    def _type(self, msgtype: str) -> tuple[EncoderFunction, frozenset[str]]:
        """Encoder and field names of a type; registers its schema the first time."""
        if msgtype not in self._encoders:
            text = msgdefs.schema_text(msgtype)
            dynamic = serialize_dynamic(msgtype, text)[msgtype]
            flat = cdr.flat_encoder(msgdefs.fields(msgtype))
            if flat is None:
                self._encoders[msgtype] = dynamic
            else:
                fast = flat[0]

                def encoder(msg: Any, fast: cdr.Encoder = fast,
                            dynamic: EncoderFunction = dynamic) -> bytes:
                    try:
                        return fast(msg)
                    except cdr.NotFlatError:
                        return dynamic(msg)
                self._encoders[msgtype] = encoder
            self._fields[msgtype] = frozenset(name for _, name in msgdefs.fields(msgtype))
            self._schemas[msgtype] = self._writer.register_schema(
                msgtype, SchemaEncoding.ROS2, text.encode())
        return self._encoders[msgtype], self._fields[msgtype]

    def _channel(self, topic: str, msgtype: str) -> int:
        if topic in self._channels:
            return self._channels[topic][0]
        qos = qos_yaml([self._qos.get(topic, DEFAULT_QOS)])
        channel_id = self._writer.register_channel(
            topic, MessageEncoding.CDR, self._schemas[msgtype], {'offered_qos_profiles': qos})
        self._channels[topic] = (channel_id, msgtype)
        self._sequence[channel_id] = 0
        return channel_id

    def flush(self) -> None:
        """Close the chunk being filled (if it holds a message) and hand it to the OS: a crash
        after this loses nothing written before it (a truncated bag's complete chunks are
        readable, :class:`BagReader` ``allow_truncated``)."""
        if not self._closed:
            interrupts.enter()
            try:
                self._writer.flush()
            finally:
                interrupts.leave()

    def close(self) -> None:
        """Write the last chunk, the rosbag2 metadata, the summary (with Statistics) and the
        footer; close the file."""
        if not self._closed:
            self._closed = True
            interrupts.enter()
            try:
                self._writer.flush()  # the last chunk, then the metadata, as rosbag2 writes
                self._write_metadata()
                self._writer.finish()
            finally:
                self._file.close()
                interrupts.leave()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
