"""Bulk reading of fixed-size messages through the MCAP summary's indexes.

Why: mcap's :class:`~mcap.reader.SeekingReader` parses every record of every chunk into a
Python object and orders them on a heap: ~7 us per record, 12 s CPU of the 14 s of a 15.2 s
``tbm-sim analyze`` of an hour-long shield bag (1.8 M messages, 25 topics, interleaved in
every chunk; cProfile: ~95 % of the time). The chunks must still be decompressed (each
holds every topic), but nothing else needs to be parsed one record at a time: the chunk
index in the summary says where each chunk and its message indexes are, and a message index
lists, per channel, the offset of each of its messages inside the decompressed chunk. For a
channel whose messages all have one size (the flat types of :mod:`.columns`) the message
records are gathered with one numpy fancy index per chunk.

Checked as mcap checks: the chunk CRC (when the writer set one), and beyond it every
indexed record is a Message of that channel lying inside the chunk; the number of messages
found per channel equals the summary's Statistics. Anything this does not cover (no chunk
or message indexes, no Statistics, an unknown compression) returns None and the caller
reads through mcap's reader instead.

Order: a stable sort by log time of the messages in file order (chunk offset, offset in
the chunk), which is the order mcap's ``iter_messages(log_time_order=True)`` yields them.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Collection
from typing import BinaryIO

import numpy as np
from mcap.records import ChunkIndex
from mcap.summary import Summary

_CHUNK, _MESSAGE, _MESSAGE_INDEX = 0x06, 0x05, 0x07
MESSAGE_HEAD = 31
"""Bytes of a Message record before its data: opcode u8, length u64, channel u16,
sequence u32, log time u64, publish time u64."""
_HEAD = np.dtype({'names': ['opcode', 'length', 'channel', 'sequence', 'log_time',
                            'publish_time'],
                  'formats': ['u1', '<u8', '<u2', '<u4', '<u8', '<u8'],
                  'offsets': [0, 1, 9, 11, 15, 23], 'itemsize': MESSAGE_HEAD})

Rows = tuple[np.ndarray, np.ndarray]
"""(data uint8 (n, size): one message per row, log times uint64 (n,))."""


class ScanError(ValueError):
    """A chunk or message index is not what the summary says (a corrupt file)."""


def fixed_size_messages(file: BinaryIO, summary: Summary, channel_ids: Collection[int], *,
                        validate_crcs: bool = True) -> dict[int, Rows | None] | None:
    """Per channel in ``channel_ids``: its messages as rows (one size) in mcap's log-time
    order, or None where they differ in size; None altogether where the summary cannot
    serve (see the module docstring). :raises ScanError: a corrupt chunk or index."""
    stats = summary.statistics
    if stats is None or not summary.chunk_indexes:
        return None
    wanted = {c for c in channel_ids if c in summary.channels}
    parts: dict[int, list[Rows]] = {c: [] for c in wanted}
    varied: set[int] = set()
    for chunk in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if not chunk.message_index_offsets:
            return None  # which channels it holds is unknown without a scan
        here = sorted(wanted.intersection(chunk.message_index_offsets))
        if not here:
            continue
        file.seek(chunk.chunk_start_offset)
        raw = file.read(chunk.chunk_length + chunk.message_index_length)
        if len(raw) != chunk.chunk_length + chunk.message_index_length:
            raise ScanError(f'chunk at {chunk.chunk_start_offset} runs past the end of file')
        records = _records(raw, chunk, validate_crcs)
        if records is None:
            return None
        buf = np.frombuffer(records, np.uint8)
        for c in here:
            offsets = _index_offsets(raw, chunk, c)
            if c in varied or not offsets.size:
                continue
            if int(offsets[-1]) + MESSAGE_HEAD > buf.size:
                raise ScanError(f'channel {c}: message index points past its chunk')
            head = buf[offsets[:, None] + np.arange(MESSAGE_HEAD)].view(_HEAD)[:, 0]
            if (head['opcode'] != _MESSAGE).any() or (head['channel'] != c).any() or (
                    offsets + 9 + head['length'] > buf.size).any() or (
                    head['length'] < MESSAGE_HEAD - 9).any():
                raise ScanError(f'channel {c}: message index of the chunk at '
                                f'{chunk.chunk_start_offset} does not point at its messages')
            sizes = head['length'] - (MESSAGE_HEAD - 9)
            size = int(sizes[0])
            if (sizes != size).any() or (parts[c] and parts[c][0][0].shape[1] != size):
                varied.add(c)
                continue
            data = buf[offsets[:, None] + (MESSAGE_HEAD + np.arange(size))]
            parts[c].append((data, head['log_time']))
    out: dict[int, Rows | None] = {}
    for c in wanted:
        got = parts[c]
        n = sum(len(t) for _, t in got)
        if c not in varied and n != stats.channel_message_counts.get(c, 0):
            return None  # the indexes do not cover every message: read them all
        if c in varied or not got:
            out[c] = None if c in varied else (np.zeros((0, 0), np.uint8),
                                               np.zeros(0, np.uint64))
            continue
        data = np.concatenate([d for d, _ in got])
        times = np.concatenate([t for _, t in got])
        order = np.argsort(times, kind='stable')
        out[c] = (data[order], times[order])
    return out


def _records(raw: bytes, chunk: ChunkIndex, validate_crcs: bool) -> bytes | None:
    """The decompressed records of the chunk record at the start of ``raw``."""
    opcode, length = struct.unpack_from('<BQ', raw, 0)
    if opcode != _CHUNK or 9 + length != chunk.chunk_length:
        raise ScanError(f'no chunk record at {chunk.chunk_start_offset}')
    _, _, size, crc, n = struct.unpack_from('<QQQII', raw, 9)
    compression = raw[41:41 + n].decode()
    (data_length,) = struct.unpack_from('<Q', raw, 41 + n)
    start = 49 + n
    data = raw[start:start + data_length]
    if len(data) != data_length:
        raise ScanError(f'chunk at {chunk.chunk_start_offset} is shorter than it says')
    if compression == 'zstd':
        import zstandard
        records = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    elif compression == 'lz4':
        import lz4.frame
        records = lz4.frame.decompress(data)
    elif compression == '':
        records = data
    else:
        return None
    if len(records) != size:
        raise ScanError(f'chunk at {chunk.chunk_start_offset}: {len(records)} bytes'
                        f' decompressed, {size} expected')
    if validate_crcs and crc and zlib.crc32(records) != crc:
        raise ScanError(f'chunk at {chunk.chunk_start_offset}: CRC mismatch')
    return records


def _index_offsets(raw: bytes, chunk: ChunkIndex, channel: int) -> np.ndarray:
    """Offsets (int64, file order) of the channel's messages inside the chunk's records."""
    at = chunk.message_index_offsets[channel] - chunk.chunk_start_offset
    if not chunk.chunk_length <= at <= len(raw) - 15:
        raise ScanError(f'channel {channel}: message index outside its chunk')
    opcode, length, cid, nbytes = struct.unpack_from('<BQHI', raw, at)
    if opcode != _MESSAGE_INDEX or cid != channel or nbytes % 16 or 6 + nbytes > length \
            or at + 15 + nbytes > len(raw):
        raise ScanError(f'channel {channel}: no message index at {at} in its chunk')
    entries = np.frombuffer(raw, '<u8', count=nbytes // 8, offset=at + 15).reshape(-1, 2)
    return np.sort(entries[:, 1].astype(np.int64))
