"""MCAP bags in the rosbag2 layout (docs/INTERFACE.md), written and read without ROS.

Writing: :class:`BagWriter` takes messages as dicts of fields (``header`` a nested dict, see
:func:`header`) and CDR-encodes them with the schema text from :mod:`tbm_thrust_sim.msgdefs`.
Files have profile ``ros2``, schema encoding ``ros2msg``, message encoding ``cdr``, a summary with
Statistics (rosbag2's Jazzy reader needs it) and per-channel ``offered_qos_profiles`` metadata as
rosbag2 Jazzy writes it, so ``ros2 bag info/play`` and Foxglove open them.

Reading: :class:`BagReader` / :func:`read_messages` decode any ros2msg+cdr MCAP file (ours or one
from ``ros2 bag record -s mcap``) using only the schemas inside the file. All times are
nanoseconds (simulation time for simulated runs).
"""

from __future__ import annotations

import array
import io
import os
import struct
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, NamedTuple, Self

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from mcap.writer import Writer as McapWriter

# mcap-ros2-support has no public encoder that works with a plain mcap.writer.Writer (its own
# Writer cannot set channel metadata, which rosbag2 needs for QoS), so we use its internal
# serialize_dynamic, the function that Writer itself uses.
from mcap_ros2._dynamic import EncoderFunction, serialize_dynamic
from mcap_ros2.decoder import DecoderFactory

from tbm_thrust_control.messages import header as header  # re-export
from tbm_thrust_sim import cdr, columns, interrupts, msgdefs

MAGIC = b'\x89MCAP0\r\n'
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
_GROUP = 256
"""Samples of a block written per interrupt deferral (BagWriter.write_blocks)."""
# rmw's RMW_DURATION_INFINITE, (sec, nsec): what rmw reports for an unset deadline/lifespan/lease.
INFINITE = (9223372036, 854775807)


class BagError(Exception):
    """A bag file is missing, not MCAP, truncated or corrupt (message names the file)."""


class BagTruncatedWarning(UserWarning):
    """A truncated bag was read; only the messages of its complete chunks were returned."""


class BagMessage(NamedTuple):
    """One decoded message. ``msg`` is mcap_ros2's decoded object (attributes = fields)."""

    topic: str
    msgtype: str      # e.g. 'tbm_thrust_msgs/msg/ZoneState'
    log_time_ns: int  # ns
    msg: Any


@dataclass(frozen=True)
class QosProfile:
    """Offered QoS of a topic, serialised as rosbag2 Jazzy does (rosbag2_storage/qos.cpp,
    metadata version 9: enums as rmw's string names, durations as {sec, nsec}).

    The default is rclcpp's default publisher QoS: reliable, volatile, keep_last depth 10;
    durations infinite and liveliness automatic, as rmw reports them for such a publisher.
    """

    history: str = 'keep_last'        # keep_last | keep_all | system_default
    depth: int = 10
    reliability: str = 'reliable'     # reliable | best_effort | system_default
    durability: str = 'volatile'      # volatile | transient_local | system_default
    deadline: tuple[int, int] = INFINITE   # (s, ns)
    lifespan: tuple[int, int] = INFINITE   # (s, ns)
    liveliness: str = 'automatic'     # automatic | manual_by_topic | system_default
    liveliness_lease_duration: tuple[int, int] = INFINITE  # (s, ns)
    avoid_ros_namespace_conventions: bool = False

    def yaml_lines(self) -> list[str]:
        """This profile as the lines of one YAML mapping, in rosbag2's key order."""
        def duration(key: str, value: tuple[int, int]) -> list[str]:
            return [f'{key}:', f'  sec: {value[0]}', f'  nsec: {value[1]}']
        return [
            f'history: {self.history}', f'depth: {self.depth}',
            f'reliability: {self.reliability}', f'durability: {self.durability}',
            *duration('deadline', self.deadline), *duration('lifespan', self.lifespan),
            f'liveliness: {self.liveliness}',
            *duration('liveliness_lease_duration', self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions: '
            + ('true' if self.avoid_ros_namespace_conventions else 'false'),
        ]


DEFAULT_QOS = QosProfile()


def qos_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` channel metadata: a YAML list, formatted like yaml-cpp's
    ``YAML::Dump`` output that rosbag2 writes (block style, no trailing newline)."""
    lines = []
    for profile in profiles:
        body = profile.yaml_lines()
        lines += ['- ' + body[0]] + ['  ' + line for line in body[1:]]
    return '\n'.join(lines)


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
        interrupts.enter()  # a Ctrl-C waits until the record is whole (tbm_thrust_sim.interrupts)
        try:
            self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data,
                                     publish_time=publish_time_ns,
                                     sequence=self._sequence[channel_id])
        finally:
            interrupts.leave()

    def write_columns(self, topic: str, msgtype: str, stamps_ns: Any,
                      fields: Mapping[str, Any], *, frame_id: str = '',
                      log_times_ns: Any = None) -> None:
        """Write a block of n messages of a fixed-layout type given as columns
        (:func:`tbm_thrust_sim.columns.encode_block`: stamps_ns int (n,), a field as (n,) or a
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
        """Write the last chunk, the summary (with Statistics) and the footer; close the file."""
        if not self._closed:
            self._closed = True
            interrupts.enter()
            try:
                self._writer.finish()
            finally:
                self._file.close()
                interrupts.leave()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class _Prefix(io.RawIOBase):
    """The first ``size`` bytes of a file, for reading only the complete records."""

    def __init__(self, file: BinaryIO, size: int) -> None:
        self._file, self._left = file, size

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        n = self._file.readinto(memoryview(buffer)[:self._left])  # type: ignore[attr-defined]
        self._left -= n
        return n


class BagReader:
    """Reads an MCAP bag (a ``.mcap`` file, or a rosbag2 directory holding exactly one).

    A complete file is read through its summary and index. A file without footer (recording
    interrupted) raises :class:`BagError`, unless ``allow_truncated`` is true: then
    :attr:`truncated` is set and the messages of every complete chunk are read in file order.
    """

    def __init__(self, path: str | os.PathLike[str], *, allow_truncated: bool = False) -> None:
        self.path = bag_file(Path(path))
        try:
            self._file: BinaryIO = open(self.path, 'rb')  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise BagError(f'{self.path}: cannot open bag: {exc.strerror}') from exc
        try:
            self._size = os.fstat(self._file.fileno()).st_size
            if self._file.read(8) != MAGIC:
                what = 'empty file' if self._size == 0 else 'bad magic bytes'
                raise BagError(f'{self.path}: not an MCAP file ({what})')
            self._file.seek(-8, os.SEEK_END)
            self.truncated = self._size < 16 or self._file.read(8) != MAGIC
            if self.truncated and not allow_truncated:
                raise BagError(f'{self.path}: truncated MCAP file (no footer; recording'
                               ' interrupted?); read it with allow_truncated=True')
            self._end = self._complete_records_end() if self.truncated else self._size
            self._file.seek(0)
            self._reader = SeekingReader(self._file, validate_crcs=True)
            self._summary = None if self.truncated else self._reader.get_summary()
        except BagError:
            self._file.close()
            raise
        except Exception as exc:  # whatever mcap raises on a broken footer or summary
            self._file.close()
            raise _corrupt(self.path, 'footer or summary', exc) from exc

    def topics(self) -> dict[str, str]:
        """Topic name -> message type name, for every channel in the bag."""
        schemas, channels = self._schemas_and_channels()
        return {c.topic: schemas[c.schema_id].name if c.schema_id in schemas else ''
                for c in channels.values()}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Decoded messages (all, or those on ``topics``), in log-time order for a complete
        file, in file order for a truncated one."""
        wanted = None if topics is None else set(topics)
        factory = DecoderFactory()
        decoders: dict[int, Any] = {}
        try:
            for schema, channel, message in self._raw(wanted):
                decoder = decoders.get(channel.id)
                if decoder is None:
                    decoder = factory.decoder_for(channel.message_encoding, schema)
                    if decoder is None:
                        raise BagError(
                            f'{self.path}: cannot decode topic {channel.topic}: encoding'
                            f' {channel.message_encoding!r}, schema'
                            f' {schema.encoding if schema else None!r} (need cdr + ros2msg)')
                    decoders[channel.id] = decoder
                yield BagMessage(channel.topic, schema.name if schema else '', message.log_time,
                                 decoder(message.data))
        except BagError:
            raise
        except Exception as exc:  # whatever mcap, zstd, lz4 or the CDR decoder raise
            raise _corrupt(self.path, 'data', exc) from exc

    def columns(self, topics: Iterable[str]) -> dict[str, dict[str, np.ndarray] | None]:
        """The messages on ``topics`` as columns, read in one pass over the file: per topic
        ``stamp`` (header stamp, s, as sec + 1e-9 nanosec) and one array per primitive
        field, decoded in one go with the byte layout :mod:`tbm_thrust_sim.columns` writes
        (CDR little endian). None for a topic whose type is not flat (sequences, strings
        besides the header's frame_id), whose messages differ in size or encoding, or
        without messages: read those with :meth:`messages`."""
        types = self.topics()
        plans: dict[str, tuple[str, tuple[Any, ...]]] = {}
        for topic in topics:
            msgtype = types.get(topic)
            try:
                fields = columns.plan(msgtype) if msgtype else None
            except (ValueError, KeyError):
                fields = None
            if msgtype and fields is not None and all(f.kind == 'prim' for f in fields):
                plans[topic] = (msgtype, fields)
        datas: dict[str, list[bytes]] = {t: [] for t in plans}
        for _, channel, message in self.records(plans):
            datas[channel.topic].append(message.data)
        out: dict[str, dict[str, np.ndarray] | None] = {t: None for t in topics}
        for topic, (msgtype, fields) in plans.items():
            got = datas[topic]
            if not got or got[0][:4] != columns.ENCAPSULATION:
                continue
            n = int.from_bytes(got[0][12:16], 'little')  # the header's frame_id length
            lay = columns.layout(msgtype, bytes(got[0][16:16 + max(n - 1, 0)]).decode(),
                                 (), ())
            if any(len(d) != lay.size for d in got):
                continue
            rows = np.frombuffer(b''.join(got), dtype=lay.dtype)
            cols = {'stamp': rows['_sec'].astype(float) + 1e-9 * rows['_nanosec'].astype(float)}
            for f in fields:
                cols[f.name] = rows[f.name].copy()
            out[topic] = cols
        return out

    def channels(self) -> dict[int, tuple[Channel, Schema | None]]:
        """Channel id -> (channel, its schema) for every channel in the bag."""
        schemas, channels = self._schemas_and_channels()
        return {cid: (ch, schemas.get(ch.schema_id)) for cid, ch in channels.items()}

    def records(self, topics: Iterable[str] | None = None
                ) -> Iterator[tuple[Schema | None, Channel, Message]]:
        """The undecoded messages (all, or those on ``topics``) with their schema and
        channel, in the order of :meth:`messages`; a broken chunk raises :class:`BagError`."""
        try:
            yield from self._raw(None if topics is None else set(topics))
        except Exception as exc:  # whatever mcap, zstd or lz4 raise
            raise _corrupt(self.path, 'data', exc) from exc

    def _raw(self, topics: set[str] | None) -> Iterator[tuple[Schema | None, Channel, Message]]:
        if not self.truncated:  # mcap walks the file itself if it has no summary
            yield from self._reader.iter_messages(topics=topics)
            return
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for record in self._records():
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                if topics is None or channel.topic in topics:
                    yield schemas.get(channel.schema_id), channel, record

    def _schemas_and_channels(self) -> tuple[dict[int, Schema], dict[int, Channel]]:
        if self._summary is not None:
            return self._summary.schemas, self._summary.channels
        try:
            records = [r for r in self._records() if isinstance(r, (Schema, Channel))]
        except Exception as exc:  # whatever mcap, zstd or lz4 raise
            raise _corrupt(self.path, 'records', exc) from exc
        return ({r.id: r for r in records if isinstance(r, Schema)},
                {r.id: r for r in records if isinstance(r, Channel)})

    def _records(self) -> Iterator[Any]:
        """Every record in the complete part of the file (chunks opened, CRCs checked)."""
        self._file.seek(0)
        stream = io.BufferedReader(_Prefix(self._file, self._end))
        if self.truncated:
            stream.read(8)  # magic, already checked; StreamReader would want it at the end too
        try:
            yield from StreamReader(stream, skip_magic=self.truncated, validate_crcs=True).records
        except EndOfFile:
            if not self.truncated:
                raise
            # A truncated file ends after its last complete record: done.

    def _complete_records_end(self) -> int:
        """Offset after the last record that lies wholly inside a truncated file."""
        end = 8
        self._file.seek(end)
        while True:
            head = self._file.read(9)
            if len(head) < 9:
                return end
            _, length = struct.unpack('<BQ', head)
            if end + 9 + length > self._size:
                return end
            end += 9 + length
            self._file.seek(end)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def read_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None, *,
                  allow_truncated: bool = False) -> Iterator[BagMessage]:
    """Decoded messages of a bag (see :class:`BagReader`). Opening errors raise
    :class:`BagError` at once; a truncated bag read with ``allow_truncated`` emits a
    :class:`BagTruncatedWarning` (use :class:`BagReader` to test ``.truncated`` instead)."""
    reader = BagReader(path, allow_truncated=allow_truncated)
    if reader.truncated:
        warnings.warn(f'{reader.path}: truncated bag, reading the complete chunks only',
                      BagTruncatedWarning, stacklevel=2)

    def generate() -> Iterator[BagMessage]:
        with reader:
            yield from reader.messages(topics)
    return generate()


def bag_topics(path: str | os.PathLike[str], *, allow_truncated: bool = False) -> dict[str, str]:
    """Topic name -> message type name (``pkg/msg/Type``) of a bag."""
    with BagReader(path, allow_truncated=allow_truncated) as reader:
        return reader.topics()


def to_dict(msg: Any) -> Any:
    """A decoded message as plain dicts/lists (recursively), e.g. to compare or serialise."""
    if hasattr(msg, '__slots__'):
        return {name: to_dict(getattr(msg, name)) for name in msg.__slots__}
    if isinstance(msg, (list, tuple, array.array)):
        return [to_dict(v) for v in msg]
    return msg


def _corrupt(path: Path, where: str, exc: Exception) -> BagError:
    return BagError(f'{path}: corrupt MCAP {where}: {type(exc).__name__}: {exc}')


def bag_file(path: Path) -> Path:
    """``path`` if it is a bag file, else the single ``*.mcap`` in the directory ``path``."""
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if len(files) != 1:
            raise BagError(f'{path}: a bag directory must hold exactly one .mcap file,'
                           f' found {len(files)}')
        return files[0]
    if not path.exists():
        raise BagError(f'{path}: no such bag file')
    return path
