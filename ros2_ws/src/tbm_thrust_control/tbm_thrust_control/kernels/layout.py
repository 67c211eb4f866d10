"""The slots of a packed float64 array, declared once.

The kernels and the compiled loops keep their configuration, state and output rows in flat
float64 arrays whose slots are module-level ``int`` constants (numba folds them). A
:class:`Slots` declares such an array field by field, in order, one line a field, and gives
the offset of each as it is declared, so no offset is counted by hand::

    CFG = Slots('C_')
    C_DT = CFG('dt')              # s
    C_TAU_NOM = CFG('tau_nom', 8)  # eight entries
    CFG_SIZE = CFG.size

The same object packs and unpacks the array by field name (:meth:`Slots.pack`,
:meth:`Slots.unpack`), and :meth:`Slots.mismatches` checks that a module's constants are the
declared offsets (a test runs it over every layout).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


class Slots:
    """The fields of one packed array: name -> (offset, width), in declaration order.

    ``prefix`` names the module constants (``prefix + NAME.upper()``); ``start`` is the
    offset of the first field (a block inside a larger row).
    """

    def __init__(self, prefix: str, start: int = 0) -> None:
        self.prefix = prefix
        self.start = start
        self.fields: dict[str, tuple[int, int]] = {}
        self._next = start

    def __call__(self, name: str, width: int = 1) -> int:
        """Declare the next field (``width`` slots) and return its offset."""
        if name in self.fields:
            raise ValueError(f'{self.prefix}{name.upper()}: declared twice')
        if width < 1:
            raise ValueError(f'{self.prefix}{name.upper()}: width {width} < 1')
        offset = self._next
        self.fields[name] = (offset, width)
        self._next += width
        return offset

    @property
    def size(self) -> int:
        """Slots of the array (from 0 to the end of the last field)."""
        return self._next

    @property
    def stop(self) -> int:
        """One past the last field (== size; the end of a block inside a row)."""
        return self._next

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
