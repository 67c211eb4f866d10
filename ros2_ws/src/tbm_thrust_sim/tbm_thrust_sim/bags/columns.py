"""Columnar CDR encoding: a block of n messages of one fixed-layout type from numpy columns.

Why: a compiled loop hands its published samples back per block, as columns (stamps_ns
int64 (n,), one array (n,) per numeric field, (n, k) per float64[] field). Building one dict
per message per topic and encoding it (:meth:`tbm_thrust_sim.bags.bag.BagWriter.write`) costs far
more than the MCAP writer's ``add_message`` itself; this module writes the whole block with a
few numpy operations instead and gives, message for message, the same bytes.

Fixed layout: within a block every message has the same size and the same field offsets, which
holds for a type made of a ``std_msgs/Header`` (first field; ``frame_id`` constant per block),
primitives, nested messages of primitives (``pose.position.x``) and unbounded primitive
sequences (``T[]``) of a length k constant per block, and strings constant per block.
Strings, sequences of strings or messages, and fixed/bounded arrays are not (ValueError).

Method: the CDR layout (XCDR1 little endian, as in :mod:`tbm_thrust_control.wire`: a 4-byte
encapsulation header 00 01 00 00, then each primitive aligned to its size counted from the end
of that header; a string is a uint32 length with the NUL, its bytes and the NUL; a sequence is
a uint32 count, then its elements, the first one aligned to the element size — no padding when
k = 0) is computed once per block shape as a numpy structured dtype with explicit offsets and
``itemsize`` = the message size. A template row holds every constant byte (encapsulation,
string lengths and text, sequence counts, padding zeros); the columns are assigned into an
(n,) array of that dtype, and one ``tobytes()`` gives the n messages back to back.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any

import numpy as np

from tbm_thrust_sim.bags import msgdefs

ENCAPSULATION = b'\x00\x01\x00\x00'
NS_PER_S = 1_000_000_000
MAX_STAMP_NS = (2**31) * NS_PER_S - 1
"""The header's ``sec`` is an int32: stamps (ns) must lie in [0, MAX_STAMP_NS]."""

_PRIMITIVES: dict[str, np.dtype[Any]] = {
    'float64': np.dtype('<f8'), 'float32': np.dtype('<f4'), 'int64': np.dtype('<i8'),
    'uint64': np.dtype('<u8'), 'int32': np.dtype('<i4'), 'uint32': np.dtype('<u4'),
    'int16': np.dtype('<i2'), 'uint16': np.dtype('<u2'), 'int8': np.dtype('i1'),
    'uint8': np.dtype('u1'), 'byte': np.dtype('u1'), 'char': np.dtype('u1'),
    'bool': np.dtype('u1')}
_HEADERS = ('std_msgs/Header', 'Header', 'std_msgs/msg/Header')


@dataclass(frozen=True)
class _Field:
    """One leaf of a type: ``name`` dotted for nested messages; ``kind`` is 'prim', 'seq'
    (unbounded primitive sequence) or 'string'; ``base`` the primitive type name."""

    name: str
    kind: str
    base: str


@cache
def plan(msgtype: str) -> tuple[_Field, ...]:
    """The leaves of ``msgtype`` after its header, in CDR order. ValueError if the type is
    not fixed-layout (see the module docstring)."""
    fields = msgdefs.fields(msgtype)
    if not fields or fields[0][0] not in _HEADERS or fields[0][1] != 'header':
        raise ValueError(f'{msgtype} is not fixed-layout: its first field is not'
                         ' std_msgs/Header header')
    package = msgtype.split('/')[0]
    out: list[_Field] = []

    def walk(type_name: str, fields: list[tuple[str, str]], prefix: str, depth: int) -> None:
        if depth > 20:
            raise ValueError(f'{msgtype}: message definitions nest too deeply')
        for ftype, name in fields:
            path = prefix + name
            if ftype in _PRIMITIVES:
                out.append(_Field(path, 'prim', ftype))
            elif ftype == 'string':
                out.append(_Field(path, 'string', ftype))
            elif ftype.endswith('[]') and ftype[:-2] in _PRIMITIVES:
                out.append(_Field(path, 'seq', ftype[:-2]))
            elif '[' in ftype or ftype in ('wstring',) or ftype.startswith('string<'):
                raise ValueError(f'{msgtype} is not fixed-layout: field {path} is {ftype}'
                                 ' (supported: primitives, T[] of primitives, strings,'
                                 ' nested messages of those)')
            elif ftype in _HEADERS:
                raise ValueError(f'{msgtype} is not fixed-layout: nested header {path}')
            else:
                nested = ftype if '/' in ftype else f'{type_name.split("/")[0]}/{ftype}'
                walk(nested, msgdefs.fields(nested), path + '.', depth + 1)

    walk(package + '/msg/x', fields[1:], '', 0)
    return tuple(out)


@dataclass(frozen=True)
class Block:
    """One topic's share of a block of samples (:meth:`BagWriter.write_blocks`): its
    ``fields`` as :func:`encode_block` takes them, ``frame_id`` the header's."""

    topic: str
    msgtype: str
    fields: Mapping[str, Any]
    frame_id: str = ''


@dataclass(frozen=True)
class Layout:
    """Byte layout of one block shape: ``dtype`` (structured, explicit offsets, itemsize =
    message size in bytes) with fields ``_sec``, ``_nanosec`` and one per column; ``template``
    one message's constant bytes."""

    dtype: np.dtype[Any]
    template: bytes
    columns: tuple[_Field, ...]

    @property
    def size(self) -> int:
        return int(self.dtype.itemsize)


@lru_cache(maxsize=256)
def layout(msgtype: str, frame_id: str, strings: tuple[tuple[str, str], ...],
           lengths: tuple[tuple[str, int], ...]) -> Layout:
    """The :class:`Layout` of ``msgtype`` for a header ``frame_id``, the constant string
    fields ``strings`` ((name, text)) and the sequence lengths ``lengths`` ((name, k))."""
    text, count = dict(strings), dict(lengths)
    buf = bytearray(ENCAPSULATION)
    names: list[str] = []
    formats: list[Any] = []
    offsets: list[int] = []
    columns: list[_Field] = []

    def align(size: int) -> None:
        buf.extend(b'\0' * (-(len(buf) - 4) % size))

    def slot(name: str, fmt: Any, size: int, align_to: int) -> None:
        align(align_to)
        names.append(name)
        formats.append(fmt)
        offsets.append(len(buf))
        buf.extend(b'\0' * size)

    def string(value: str) -> None:
        raw = value.encode()
        align(4)
        buf.extend((len(raw) + 1).to_bytes(4, 'little') + raw + b'\0')

    slot('_sec', '<i4', 4, 4)
    slot('_nanosec', '<u4', 4, 4)
    string(frame_id)
    for f in plan(msgtype):
        dt = _PRIMITIVES.get(f.base)
        if f.kind == 'string':
            string(text[f.name])
        elif f.kind == 'prim':
            assert dt is not None
            slot(f.name, dt, dt.itemsize, dt.itemsize)
            columns.append(f)
        else:
            assert dt is not None
            k = count[f.name]
            align(4)
            buf.extend(k.to_bytes(4, 'little'))
            if k:
                slot(f.name, (dt, (k,)), dt.itemsize * k, dt.itemsize)
            columns.append(f)
    dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                      'itemsize': len(buf)})
    return Layout(dtype, bytes(buf), tuple(columns))


def field_names(msgtype: str) -> list[str]:
    """The names :func:`encode_block` takes for ``msgtype`` (dotted for nested messages)."""
    return [f.name for f in plan(msgtype)]


def encode_block(topic: str, msgtype: str, stamps_ns: Any, fields: Mapping[str, Any], *,
                 frame_id: str = '') -> tuple[bytes, int, np.ndarray]:
    """CDR bytes of n messages, back to back: (data, message size, stamps as int64 (n,)).

    :param stamps_ns: header stamps, ns, integers (n,) in [0, :data:`MAX_STAMP_NS`].
    :param fields: every field after the header by name (dotted for nested messages): a
        primitive as an array (n,) or a scalar (the same in every message), a ``T[]``
        as an array (n, k), a string as a str. Values convert as the dict path does:
        float fields to float64 (-0.0, subnormals, inf and NaN kept), bool as ``bool(v)``,
        integer fields must hold integral values inside the type's range.
    :raises ValueError: naming ``topic`` and the field: missing or unknown field, wrong
        shape, value out of range, or a type that is not fixed-layout.
    """
    stamps, strings, lengths, values = _validated(topic, msgtype, stamps_ns, fields)
    n = stamps.shape[0]
    lay = layout(msgtype, frame_id, strings, lengths)
    out = np.empty(n, dtype=lay.dtype)
    out.view(np.uint8).reshape(n, lay.size)[:] = np.frombuffer(lay.template, np.uint8)
    sec, nanosec = np.divmod(stamps, NS_PER_S)
    out['_sec'] = sec
    out['_nanosec'] = nanosec
    names = lay.dtype.names or ()
    for name, arr in values.items():
        if name in names:  # an empty sequence has no slot
            out[name] = arr
    return out.tobytes(), lay.size, stamps


def _validated(topic: str, msgtype: str, stamps_ns: Any, fields: Mapping[str, Any]
               ) -> tuple[np.ndarray, tuple[tuple[str, str], ...], tuple[tuple[str, int], ...],
                          dict[str, np.ndarray]]:
    """(stamps int64 (n,), constant strings, sequence lengths, numeric columns converted to
    their CDR dtypes) of a block; ValueError naming the topic and field."""
    try:
        leaves = plan(msgtype)
    except ValueError as exc:  # msgdefs.MsgDefError included
        raise ValueError(f'{topic}: {exc}') from exc
    stamps = stamps_array(topic, stamps_ns)
    n = stamps.shape[0]
    wanted = {f.name for f in leaves}
    missing, unknown = sorted(wanted - set(fields)), sorted(set(fields) - wanted)
    if missing or unknown:
        raise ValueError(f'{topic}: {msgtype} block'
                         + (f' lacks fields {missing}' if missing else '')
                         + (f' has unknown fields {unknown}' if unknown else ''))
    strings: list[tuple[str, str]] = []
    lengths: list[tuple[str, int]] = []
    values: dict[str, np.ndarray] = {}
    for f in leaves:
        v = fields[f.name]
        if f.kind == 'string':
            if not isinstance(v, str):
                raise ValueError(f'{topic}: {msgtype}.{f.name} is a string constant per block,'
                                 f' not {type(v).__name__}')
            strings.append((f.name, v))
            continue
        arr = _numeric(topic, msgtype, f, v)
        if f.kind == 'seq':
            if arr.ndim != 2 or arr.shape[0] != n:
                raise ValueError(f'{topic}: {msgtype}.{f.name} must have shape (n, k) with'
                                 f' n = {n} stamps, not {arr.shape}')
            lengths.append((f.name, int(arr.shape[1])))
        elif arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n):
            raise ValueError(f'{topic}: {msgtype}.{f.name} must be a scalar or have shape'
                             f' ({n},), not {arr.shape}')
        values[f.name] = arr
    return stamps, tuple(strings), tuple(lengths), values


def stamps_array(topic: str, stamps_ns: Any) -> np.ndarray:
    """``stamps_ns`` as int64 (n,); ValueError naming ``topic`` if not integers in range."""
    stamps = np.asarray(stamps_ns)
    if stamps.ndim != 1:
        raise ValueError(f'{topic}: stamps_ns must have shape (n,), not {stamps.shape}')
    if stamps.size and stamps.dtype.kind not in 'iu':
        raise ValueError(f'{topic}: stamps_ns must be integers (ns), not {stamps.dtype}')
    stamps = stamps.astype(np.int64, copy=False)
    if stamps.size and (stamps.min() < 0 or stamps.max() > MAX_STAMP_NS):
        raise ValueError(f'{topic}: stamps_ns must lie in [0, {MAX_STAMP_NS}] ns (int32 s);'
                         f' got [{stamps.min()}, {stamps.max()}]')
    return stamps


def _numeric(topic: str, msgtype: str, f: _Field, value: Any) -> np.ndarray:
    """``value`` as an array of the field's CDR dtype, converted like the dict path."""
    where = f'{topic}: {msgtype}.{f.name}'
    arr = np.asarray(value)
    if arr.dtype.kind not in 'biuf':
        raise ValueError(f'{where} ({f.base}) must be numeric, not {arr.dtype}')
    dt = _PRIMITIVES[f.base]
    if f.base == 'bool':
        return arr.astype(bool).astype(np.uint8)
    if dt.kind == 'f':
        out = arr.astype(dt)
        if dt.itemsize == 4 and arr.dtype.kind == 'f':
            big = np.isfinite(arr) & ~np.isfinite(out)
            if big.any():
                raise ValueError(f'{where}: {arr[big].flat[0].item()!r} is out of float32 range')
        return out
    info = np.iinfo(dt)
    if arr.size:
        if arr.dtype.kind == 'f':
            bad = ~np.isfinite(arr) | (arr != np.trunc(arr))
            if bad.any():
                raise ValueError(f'{where} ({f.base}) must hold whole numbers, found'
                                 f' {arr[bad].flat[0].item()!r}')
        lo, hi = arr.min(), arr.max()
        if lo < info.min or hi > info.max:
            raise ValueError(f'{where} ({f.base}) must lie in [{info.min}, {info.max}],'
                             f' found {(lo if lo < info.min else hi).item()!r}')
    return arr.astype(dt)


def rows(msgtype: str, stamps_ns: Any, fields: Mapping[str, Any], *,
         frame_id: str = '', topic: str = '') -> list[dict[str, Any]]:
    """The same block as message dicts (the :meth:`BagWriter.write` / ROS form), for a sink
    that takes one message at a time; the slow path (a dict per message). Validated as
    :func:`encode_block` validates."""
    stamps, strings, _, values = _validated(topic or msgtype, msgtype, stamps_ns, fields)
    n = stamps.shape[0]
    cols: dict[str, list[Any]] = {name: [text] * n for name, text in strings}
    for f in plan(msgtype):
        arr = values.get(f.name)
        if arr is None:
            continue
        if arr.ndim == 0:
            arr = np.broadcast_to(arr, (n,))
        cols[f.name] = arr.astype(bool).tolist() if f.base == 'bool' else arr.tolist()
    order = [f.name for f in plan(msgtype)]
    out = []
    for i, stamp in enumerate(stamps.tolist()):
        sec, nanosec = divmod(stamp, NS_PER_S)
        msg: dict[str, Any] = {'header': {'stamp': {'sec': sec, 'nanosec': nanosec},
                                          'frame_id': frame_id}}
        for name in order:
            node = msg
            *parents, leaf = name.split('.')
            for p in parents:
                node = node.setdefault(p, {})
            node[leaf] = cols[name][i]
        out.append(msg)
    return out
