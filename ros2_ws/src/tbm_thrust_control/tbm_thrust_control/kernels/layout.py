"""The slots of a packed float64 array, declared once.

The kernels and the compiled loops keep their configuration, state and output rows in flat
float64 arrays whose slots are module-level ``int`` constants (numba folds them). A
:class:`Slots` declares such an array in one text, a field a line (``name`` or
``name:width``, then what it holds and its unit; a line indented deeper continues the last
one's text), and the module's constants are unpacked
from it in the same order, so no offset is counted by hand::

    CFG = Slots('C_', '''
        dt          s, the control period
        tau_nom:8   nominal tau_1..8
    ''')
    C_DT, C_TAU_NOM = CFG
    CFG_SIZE = CFG.size

A new field is one line of the text and one name in the unpacking (a missing name fails at
import: too many values to unpack). The same object packs and unpacks the array by field
name (:meth:`Slots.pack`, :meth:`Slots.unpack`), and :meth:`Slots.mismatches` checks that the
module's constants are the declared offsets under their declared names (a test runs it over
every layout).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np


class Slots:
    """The fields of one packed array: name -> (offset, width), in declaration order.

    ``prefix`` names the module constants (``prefix + NAME.upper()``); ``spec`` has a field
    a line, ``name[:width] [doc]`` (width 0: an open-ended tail whose length the array's
    owner sets); ``start`` is the offset of the first field (a block inside a larger row).
    """

    def __init__(self, prefix: str, spec: str, start: int = 0) -> None:
        self.prefix = prefix
        self.start = start
        self.fields: dict[str, tuple[int, int]] = {}
        self.docs: dict[str, str] = {}
        offset = start
        last = ''
        lines = [line for line in spec.splitlines() if line.strip()]
        indent = min((len(x) - len(x.lstrip()) for x in lines), default=0)
        for line in lines:
            head, _, doc = line.strip().partition(' ')
            name, _, w = head.partition(':')
            if len(line) - len(line.lstrip()) > indent and last:  # a doc's continuation
                self.docs[last] += ' ' + line.strip()
                continue
            if not name.isidentifier():
                raise ValueError(f'{prefix}: {name!r} is not a field name')
            width = int(w) if w else 1
            if name in self.fields:
                raise ValueError(f'{prefix}{name.upper()}: declared twice')
            if width < 0:
                raise ValueError(f'{prefix}{name.upper()}: width {width} < 0')
            self.fields[name] = (offset, width)
            self.docs[name] = doc.strip()
            offset += width
            last = name
        self.stop = offset
        """One past the last field."""

    def __iter__(self) -> Iterator[int]:
        """The fields' offsets in declaration order (for unpacking into constants)."""
        return (offset for offset, _ in self.fields.values())

    @property
    def size(self) -> int:
        """Slots of the array (from 0 to the end of the last field)."""
        return self.stop

    def pack(self, fields: Mapping[str, Any] | None = None, /, **values: Any) -> np.ndarray:
        """An array of :attr:`size` zeros with ``fields`` and ``values`` (name -> value; a
        mapping for names that are Python keywords) at their fields' slots; a field wider
        than one takes a sequence of its width."""
        arr = np.zeros(self.size)
        for name, value in {**(fields or {}), **values}.items():
            offset, width = self._field(name)
            if width == 1:
                arr[offset] = value
            else:
                arr[offset:offset + width] = value
        return arr

    def unpack(self, arr: np.ndarray) -> dict[str, Any]:
        """Field name -> value (a float, or a view of the array for a wider field); for a
        2-D array (rows of samples) the columns."""
        out: dict[str, Any] = {}
        for name, (offset, width) in self.fields.items():
            if arr.ndim == 1:
                out[name] = float(arr[offset]) if width == 1 else arr[offset:offset + width]
            else:
                out[name] = arr[:, offset] if width == 1 else arr[:, offset:offset + width]
        return out

    def mismatches(self, namespace: Mapping[str, Any]) -> list[str]:
        """Fields whose module constant (``prefix + NAME.upper()`` in ``namespace``) is
        missing or is not the declared offset."""
        out = []
        for name, (offset, _) in self.fields.items():
            const = self.prefix + name.upper()
            if namespace.get(const) != offset:
                out.append(f'{const} = {namespace.get(const)!r}, declared {offset}')
        return out

    def _field(self, name: str) -> tuple[int, int]:
        try:
            return self.fields[name]
        except KeyError:
            raise KeyError(f'{self.prefix}: no field {name!r}; fields: '
                           + ', '.join(self.fields)) from None
