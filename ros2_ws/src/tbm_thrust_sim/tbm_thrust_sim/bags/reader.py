"""Reading bags: :class:`BagReader` / :func:`read_messages` decode any ros2msg+cdr MCAP file
(ours or one from ``ros2 bag record -s mcap``) using only the schemas inside the file; flat
topics also as columns, in bulk through the summary's indexes (:meth:`BagReader.columns`,
:mod:`.scan`). All times are nanoseconds
(simulation time for simulated runs).
"""

from __future__ import annotations

import array
import io
import os
import struct
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, Self

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from tbm_thrust_sim.bags import columns, scan
from tbm_thrust_sim.bags.records import MAGIC, BagError, BagMessage, BagTruncatedWarning, bag_file
from tbm_thrust_sim.bags.records import corrupt as _corrupt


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

    A complete file is read through its summary and index. A file without footer (still
    being written, or its writer stopped) raises :class:`BagError`, unless
    ``allow_truncated`` is true: then :attr:`truncated` is set and the messages of every
    complete chunk are read in file order.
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
                raise BagError(f'{self.path}: truncated MCAP file (no footer: still being '
                               'written, or its writer stopped before closing it); '
                               '--allow-truncated reads the readable part')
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
        """The messages on ``topics`` as columns, read in bulk (only the chunks holding them,
        through the summary's chunk and message indexes, :mod:`.scan`; record by record
        through mcap's reader where those cannot serve, e.g. a truncated file): per topic
        ``stamp`` (header stamp, s, as sec + 1e-9 nanosec) and one array per primitive
        field, decoded in one go with the byte layout :mod:`tbm_thrust_sim.bags.columns` writes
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
        datas = self._fixed_rows(plans)
        out: dict[str, dict[str, np.ndarray] | None] = {t: None for t in topics}
        for topic, (msgtype, fields) in plans.items():
            got = datas.get(topic)
            if got is None or not got.size or bytes(got[0, :4]) != columns.ENCAPSULATION:
                continue
            n = int.from_bytes(bytes(got[0, 12:16]), 'little')  # the header's frame_id length
            lay = columns.layout(msgtype, bytes(got[0, 16:16 + max(n - 1, 0)]).decode(),
                                 (), ())
            if got.shape[1] != lay.size:
                continue
            rows = np.ascontiguousarray(got).view(lay.dtype)[:, 0]
            cols = {'stamp': rows['_sec'].astype(float) + 1e-9 * rows['_nanosec'].astype(float)}
            for f in fields:
                cols[f.name] = rows[f.name].copy()
            out[topic] = cols
        return out

    def _fixed_rows(self, topics: Iterable[str]) -> dict[str, np.ndarray | None]:
        """Per topic its messages' bytes as rows uint8 (n, size) in :meth:`records` order,
        None where they differ in size: through the summary's indexes in bulk
        (:mod:`.scan`) where it can serve, else record by record through mcap's reader."""
        wanted = set(topics)
        if self._summary is not None:
            ids = {c.id: c.topic for c in self._summary.channels.values() if c.topic in wanted}
            if len(set(ids.values())) == len(ids):  # one channel per topic
                try:
                    got = scan.fixed_size_messages(self._file, self._summary, ids)
                except scan.ScanError as exc:
                    raise _corrupt(self.path, 'data', exc) from exc
                if got is not None:
                    out: dict[str, np.ndarray | None] = {t: None for t in wanted}
                    for cid, rows in got.items():
                        out[ids[cid]] = None if rows is None else rows[0]
                    return out
        datas: dict[str, list[bytes]] = {t: [] for t in wanted}
        for _, channel, message in self.records(wanted):
            datas[channel.topic].append(message.data)
        return {t: np.frombuffer(b''.join(d), np.uint8).reshape(len(d), -1)
                if d and all(len(x) == len(d[0]) for x in d) else None
                for t, d in datas.items()}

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


def require_types(path: str | os.PathLike[str], topics: dict[str, str],
                  expected: dict[str, str]) -> None:
    """:class:`BagError` naming the first topic of ``expected`` (topic -> type) that the bag
    (``topics``: :meth:`BagReader.topics`) holds with another type (a foreign bag)."""
    for topic, want in expected.items():
        got = topics.get(topic)
        if got is not None and got != want:
            raise BagError(f'{path}: {topic} has type {got or "(no schema)"}; expected {want}')


def to_dict(msg: Any) -> Any:
    """A decoded message as plain dicts/lists (recursively), e.g. to compare or serialise."""
    if hasattr(msg, '__slots__'):
        return {name: to_dict(getattr(msg, name)) for name in msg.__slots__}
    if isinstance(msg, (list, tuple, array.array)):
        return [to_dict(v) for v in msg]
    return msg
