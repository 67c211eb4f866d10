"""ROS parameters of the nodes, made from the :mod:`tbm_thrust_control.spec` metadata: names,
ranges and descriptors, the one-line checks of the loop parameters (zones, mode, rates), and
the answer to a parameter change. rclpy and the message packages are imported inside the
functions, so this module imports without ROS (:mod:`.common` re-exports it)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from tbm_thrust_control.spec import InputError, ParamInfo, check_value

MODES = ('lockstep', 'realtime')


CONTROL_PERIOD = 1e-3
"""Default control period h (s): the embedded runner's ``run.control_period``."""


CONTROL_PERIOD_INFO = ParamInfo(unit='s', lo=1e-5, hi=0.1, doc='plant/controller step h')
"""Its range, as ``tbm_thrust_sim.running.zone_runner.RunParams.control_period`` declares it (a test
keeps the two equal)."""


@dataclasses.dataclass(frozen=True)
class SpecParam:
    """One ROS parameter made from a field of a :mod:`tbm_thrust_control.spec` dataclass."""

    name: str       # ROS name, e.g. 'pid.speed_kp' or 'plant.V_dead'
    field: str      # dataclass field name
    value: float
    info: ParamInfo


def param_prefix(name: str) -> str:
    """A registry name as a ROS parameter prefix ('pid-paper' -> 'pid_paper')."""
    return name.replace('-', '_')


def spec_params(obj: Any, prefix: str, skip: Iterable[str] = ()) -> list[SpecParam]:
    """Parameters for every ranged field of the dataclass instance ``obj``: ROS name
    ``<prefix>.<field>``, default the instance's value (a float, so ``ros2 param set`` takes
    ``1.0``-style values), range and unit from the field's ParamInfo."""
    skipped = set(skip)
    out = []
    for f in dataclasses.fields(obj):
        if 'info' in f.metadata and f.name not in skipped:
            out.append(SpecParam(f'{prefix}.{f.name}', f.name, float(getattr(obj, f.name)),
                                 f.metadata['info']))
    return out


def overrides_of(params: Sequence[SpecParam], values: Mapping[str, Any]) -> dict[str, float]:
    """Field -> value for the parameters whose value (by ROS name in ``values``) differs from
    the default."""
    out = {}
    for p in params:
        v = values.get(p.name, p.value)
        if float(v) != p.value:
            out[p.field] = float(v)
    return out


def zone_list(value: Any, name: str = 'zones') -> list[int]:
    """A ``zones`` parameter as a sorted list of distinct zone ids, else :class:`InputError`.

    ``-p zones:=[]`` reaches the node as an unset value (an empty list has no type in ROS
    parameters): refused with the reason instead of a TypeError.
    """
    if value is None or len(value) == 0:
        raise InputError(f'{name} = []; allowed: a non-empty subset of 0, 1, 2, 3, '
                         f'e.g. -p {name}:=[0]')
    zones = sorted({int(z) for z in value})
    if any(z not in range(4) for z in zones):
        raise InputError(f'{name} = {zones}; allowed: a subset of 0, 1, 2, 3')
    return zones


def check_mode(mode: str) -> str:
    """``mode`` if it is lockstep or realtime, else :class:`InputError`."""
    if mode not in MODES:
        raise InputError(f'mode = {mode!r}; allowed: {", ".join(MODES)}')
    return mode


def check_divides(control_period: float, rate: float, what: str) -> int:
    """Control periods per ``1/rate`` (a whole number >= 1), else :class:`InputError`."""
    ratio = 1.0 / (rate * control_period)
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6:
        raise InputError(f'{what} = {rate:g} Hz must divide the control rate '
                         f'{1 / control_period:g} Hz into whole steps')
    return round(ratio)


def descriptor(info: ParamInfo | None = None, *, doc: str = '', read_only: bool = False,
               integer_range: tuple[int, int] | None = None,
               additional_constraints: str = '') -> Any:
    """A ParameterDescriptor: description '<doc> [unit]', floating-point range from
    ``info`` (lo .. hi, step 0), or an integer range."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(read_only=read_only)
    if info is not None:
        d.description = f'{info.doc} [{info.unit}]'
        d.floating_point_range = [FloatingPointRange(from_value=float(info.lo),
                                                     to_value=float(info.hi), step=0.0)]
    else:
        d.description = doc
    if integer_range is not None:
        d.integer_range = [IntegerRange(from_value=integer_range[0],
                                        to_value=integer_range[1], step=1)]
    if additional_constraints:
        d.additional_constraints = additional_constraints
    return d


def declare_spec(node: Any, params: Sequence[SpecParam], read_only: bool) -> dict[str, float]:
    """Declare ``params`` on ``node``; ROS name -> value (overrides applied)."""
    values = {}
    for p in params:
        values[p.name] = float(node.declare_parameter(
            p.name, p.value, descriptor(p.info, read_only=read_only)).value)
    return values


def declare_control_period(node: Any, doc: str) -> float:
    """Declare the read-only ``control_period`` (s; range of the embedded runner's
    run.control_period) and return it."""
    pinfo = dataclasses.replace(CONTROL_PERIOD_INFO, doc=doc)
    h = float(node.declare_parameter('control_period', CONTROL_PERIOD,
                                     descriptor(pinfo, read_only=True)).value)
    check_value('', 'control_period', h, pinfo)
    return h


def set_result(ok: bool, reason: str = '') -> Any:
    from rcl_interfaces.msg import SetParametersResult

    return SetParametersResult(successful=ok, reason=reason)


def controller_change_error(params: Sequence[Any], values: Mapping[str, float], name: str,
                            gain_specs: Mapping[str, Sequence[Any]],
                            build: Callable[[str, dict[str, float]], object]) -> str | None:
    """Why a parameter change of a controller node is refused (an unknown controller, gains
    the controller refuses: ``build(controller, values)`` raises InputError), or None: the
    controller named after the change and every controller whose gains it touches are built
    with the new values."""
    new = dict(values)
    for p in params:
        if p.name == 'controller':
            name = p.value
        elif p.name in new:
            new[p.name] = float(p.value)
    touched = {n for n, specs in gain_specs.items()
               for s in specs if any(p.name == s.name for p in params)}
    try:
        for n in touched | {name}:
            build(n, new)
    except InputError as exc:
        return str(exc)
    return None
