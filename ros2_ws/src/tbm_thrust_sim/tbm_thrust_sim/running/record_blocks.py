"""A block of published samples, as columns, to the recorded topics: the columnar form of
``runner.publish_zone`` and of the shield runner's attitude topics (docs/INTERFACE.md).

A compiled loop returns, per block of n published samples, numpy columns: the stamps (ns,
int (n,)) and per topic its fields by message field name — a number column (n,) (or a
scalar, the same in every sample), a ``float64[]`` field as (n, k). :func:`zone_blocks`
and :func:`attitude_blocks` turn them into :class:`tbm_thrust_sim.bags.columns.Block` s with the
topics, types and constant fields ``publish_zone`` / ``simulate_shield`` use;
:func:`record` writes them interleaved sample by sample (the bag is byte for byte the one the
per-sample sink calls write) to a :class:`tbm_thrust_sim.bags.bag.BagWriter`, or, for any other
sink (``(topic, type, dict, stamp_ns)``), as one message dict per sample and topic.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

from tbm_thrust_control import messages as m
from tbm_thrust_sim.bags import columns

Columns = Mapping[str, Any]
"""Field name (as in the .msg file) -> column (n,) / (n, k) or scalar."""


class BlockWriter(Protocol):
    """What :func:`record` needs of a bag writer (:class:`tbm_thrust_sim.bags.bag.BagWriter`)."""

    def write_blocks(self, stamps_ns: Any, blocks: Sequence[columns.Block], *,
                     log_times_ns: Any = None) -> None: ...


def zone_blocks(zone_id: int, controller: str, state: Columns, sensors: Columns,
                setpoint: Columns, command: Columns, status: Columns) -> list[columns.Block]:
    """The five zone topics of a block, in ``publish_zone``'s order (state, sensors,
    setpoint, command, controller_state).

    :param state: ZoneState fields (SI): pressure, speed, stroke, pfcv_flow, pprv_flow,
        pprv_pressure, load_force, pfcv_flow_rate, pprv_pressure_rate, rejected_commands
        (the ``ZoneOutputs`` names).
    :param sensors: ZoneSensors: pressure (Pa), stroke (m) readings.
    :param setpoint: ZoneSetpoint: speed (m/s), pressure (Pa).
    :param command: ZoneCommand: pfcv_input, pprv_input (1).
    :param status: ControllerState: sliding_surface (n, k), estimates (n, k'), saturated,
        rejected_inputs (``ControllerStatus.rejected``).
    """
    def block(leaf: str, msgtype: str, cols: Columns, **const: Any) -> columns.Block:
        return columns.Block(m.zone_topic(zone_id, leaf), msgtype,
                             {'zone_id': zone_id, **const, **cols})
    return [block('state', m.ZONE_STATE, state),
            block('sensors', m.ZONE_SENSORS, sensors),
            block('setpoint', m.ZONE_SETPOINT, setpoint),
            block('command', m.ZONE_COMMAND, command),
            block('controller_state', m.CONTROLLER_STATE, status, controller=controller)]


def attitude_blocks(attitude: Columns, measured: Columns, setpoint: Columns,
                    controller: str, status: Columns, *, estimate: Columns,
                    inclinometer: Columns | None = None) -> list[columns.Block]:
    """The shield runner's attitude topics of a block, in its order: /tbm/attitude (truth),
    /tbm/attitude/measured (guidance reading), /tbm/attitude/inclinometer (where one is
    fitted), /tbm/attitude/estimate (what the attitude law used), /tbm/attitude/setpoint and
    the attitude controller's /tbm/attitude/controller_state (zone_id 255).

    :param attitude: ShieldAttitude: pitch, yaw (rad), pitch_rate, yaw_rate (rad/s), age (s).
    :param measured: ShieldAttitude, the guidance system's reading.
    :param estimate: ShieldAttitude, the attitude controller's fused estimate.
    :param inclinometer: ShieldAttitude, the inclinometer's reading (or None).
    :param setpoint: AttitudeSetpoint: pitch, yaw (rad).
    :param status: ControllerState fields as in :func:`zone_blocks`.
    """
    extra = ([columns.Block(m.ATTITUDE_INCLINOMETER, m.SHIELD_ATTITUDE, inclinometer)]
             if inclinometer is not None else [])
    return [columns.Block(m.ATTITUDE, m.SHIELD_ATTITUDE, {'age': 0.0, **attitude}),
            columns.Block(m.ATTITUDE_MEASURED, m.SHIELD_ATTITUDE, measured), *extra,
            columns.Block(m.ATTITUDE_ESTIMATE, m.SHIELD_ATTITUDE, estimate),
            columns.Block(m.ATTITUDE_SETPOINT_TOPIC, m.ATTITUDE_SETPOINT, setpoint),
            columns.Block(m.ATTITUDE_CONTROLLER_STATE, m.CONTROLLER_STATE,
                          {'zone_id': m.ATTITUDE_CONTROLLER_ID, 'controller': controller,
                           **status})]


Sink = Callable[[str, str, dict, int], None]
"""The runners' sink: (topic, message type, message dict, stamp ns) -> None."""


def record(sink: BlockWriter | Sink, stamps_ns: Any, blocks: Sequence[columns.Block]) -> None:
    """Write ``blocks`` (sharing ``stamps_ns``) sample by sample: through ``write_blocks``
    when ``sink`` has it (a :class:`~tbm_thrust_sim.bags.bag.BagWriter`), else as message dicts
    to the callable ``sink(topic, msgtype, msg, stamp_ns)`` (the runners' Sink)."""
    write_blocks = getattr(sink, 'write_blocks', None)
    if write_blocks is not None:
        write_blocks(stamps_ns, blocks)
        return
    if not callable(sink):
        raise TypeError(f'record: {sink!r} has no write_blocks and is not a sink callable')
    per_topic = [columns.rows(b.msgtype, stamps_ns, b.fields, frame_id=b.frame_id)
                 for b in blocks]
    stamps = columns.stamps_array('stamps_ns', stamps_ns).tolist()
    for i, stamp in enumerate(stamps):
        for b, msgs in zip(blocks, per_topic, strict=True):
            sink(b.topic, b.msgtype, msgs[i], stamp)


def record_zone_block(sink: BlockWriter | Sink, zone_id: int, controller: str, stamps_ns: Any,
                      state: Columns, sensors: Columns, setpoint: Columns, command: Columns,
                      status: Columns) -> None:
    """:func:`record` of :func:`zone_blocks`: what ``publish_zone`` writes for each sample
    of the block."""
    record(sink, stamps_ns, zone_blocks(zone_id, controller, state, sensors, setpoint,
                                        command, status))
