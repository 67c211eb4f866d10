"""Typed, validated parameter structures shared by the plant, the controllers and the runner.

A parameter structure is a frozen dataclass whose fields carry metadata made by :func:`param`
(unit, allowed range, one-line doc). The same metadata validates user input (``--set key=value``
on the CLI) and, on a ROS machine, fills the nodes' ``ParameterDescriptor`` ranges.

Errors a user can make raise :class:`InputError`, whose message names the field, the value and
what is allowed; the CLI prints it on one line and exits with status 2.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar('T')


class InputError(ValueError):
    """A user mistake (bad name, out-of-range or non-finite value, unreadable file)."""


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """Metadata of one parameter: unit, closed range [lo, hi] and a one-line description."""

    unit: str
    lo: float
    hi: float
    doc: str


def param(default: float, unit: str, lo: float, hi: float, doc: str) -> Any:
    """A dataclass field with a default and range metadata (see :class:`ParamInfo`)."""
    return dataclasses.field(default=default,
                             metadata={'info': ParamInfo(unit=unit, lo=lo, hi=hi, doc=doc)})


def info(cls: type, name: str) -> ParamInfo:
    """The :class:`ParamInfo` of field ``name`` of parameter class ``cls``."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata['info']
    raise InputError(f'unknown parameter {name!r}; allowed: {", ".join(names(cls))}')


def names(cls: type) -> list[str]:
    """Names of the fields of parameter class ``cls`` that carry range metadata."""
    return [f.name for f in dataclasses.fields(cls) if 'info' in f.metadata]


def check_value(prefix: str, name: str, value: float, pinfo: ParamInfo) -> None:
    """Raise :class:`InputError` unless ``value`` is finite and inside ``pinfo``'s range."""
    label = f'{prefix}{name}'
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f'{label} = {value!r} is not a number; allowed: '
                         f'{pinfo.lo:g} .. {pinfo.hi:g} {pinfo.unit}')
    if not math.isfinite(value):
        raise InputError(f'{label} = {value} is not finite; allowed: '
                         f'{pinfo.lo:g} .. {pinfo.hi:g} {pinfo.unit}')
    if not pinfo.lo <= value <= pinfo.hi:
        raise InputError(f'{label} = {value:g} is out of range; allowed: '
                         f'{pinfo.lo:g} .. {pinfo.hi:g} {pinfo.unit} ({pinfo.doc})')


def validate(obj: Any, prefix: str = '') -> None:
    """Check every ranged field of the dataclass instance ``obj`` (see :func:`check_value`)."""
    for f in dataclasses.fields(obj):
        if 'info' in f.metadata:
            check_value(prefix, f.name, getattr(obj, f.name), f.metadata['info'])


def parse_number(label: str, text: str) -> float:
    """Parse ``text`` as a float, or raise :class:`InputError` naming ``label``."""
    try:
        return float(text)
    except ValueError:
        raise InputError(f'{label} = {text!r} is not a number') from None


def with_overrides(obj: T, overrides: Mapping[str, float], prefix: str = '') -> T:
    """A copy of dataclass ``obj`` with ``overrides`` applied and the result validated.

    Unknown names raise :class:`InputError` listing the allowed ones.
    """
    allowed = names(type(obj))
    for key in overrides:
        if key not in allowed:
            raise InputError(f'unknown parameter {prefix + key!r}; allowed: '
                             + ', '.join(prefix + n for n in allowed))
    new = dataclasses.replace(obj, **dict(overrides))  # type: ignore[type-var]
    validate(new, prefix)
    return new


def describe(obj: Any, prefix: str = '') -> list[tuple[str, Any, str, str]]:
    """(name, default, unit and range, doc) of each ranged field, for help texts and docs.

    ``obj`` is a parameter class (its defaults) or an instance (its values).
    """
    rows = []
    for f in dataclasses.fields(obj):
        if 'info' in f.metadata:
            i: ParamInfo = f.metadata['info']
            value = f.default if isinstance(obj, type) else getattr(obj, f.name)
            rows.append((prefix + f.name, value, f'{i.unit} [{i.lo:g} .. {i.hi:g}]', i.doc))
    return rows
