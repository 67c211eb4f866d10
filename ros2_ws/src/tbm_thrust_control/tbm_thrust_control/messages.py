"""Topic names and core data -> message dicts (docs/INTERFACE.md), shared by the embedded
runner and the ROS nodes. A dict has the message's field names; the header is a nested dict.
The bag module encodes these dicts to CDR; the nodes fill message classes from them.

Lives in the controller package (the simulator imports it; ``tbm_thrust_control.messages``
re-exports it), so that the controller nodes depend on ``tbm_thrust_msgs`` and this package
only.
"""

from __future__ import annotations

from typing import Any

from tbm_thrust_control.base import (
    ControllerStatus,
    ZoneCommandData,
    ZoneSensorsData,
    ZoneSetpointData,
)

ZONE_STATE = 'tbm_thrust_msgs/msg/ZoneState'
ZONE_SETPOINT = 'tbm_thrust_msgs/msg/ZoneSetpoint'
ZONE_COMMAND = 'tbm_thrust_msgs/msg/ZoneCommand'
ZONE_SENSORS = 'tbm_thrust_msgs/msg/ZoneSensors'
CONTROLLER_STATE = 'tbm_thrust_msgs/msg/ControllerState'
SHIELD_ATTITUDE = 'tbm_thrust_msgs/msg/ShieldAttitude'
ATTITUDE_SETPOINT = 'tbm_thrust_msgs/msg/AttitudeSetpoint'

ATTITUDE_CONTROLLER_ID = 255
"""ControllerState.zone_id of the attitude controller."""


def header(stamp_ns: int, frame_id: str = '') -> dict[str, Any]:
    """A ``std_msgs/Header`` dict for a stamp in ns: {'stamp': {'sec', 'nanosec'}, 'frame_id'}."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return {'stamp': {'sec': sec, 'nanosec': nanosec}, 'frame_id': frame_id}


def zone_topic(zone_id: int, leaf: str, namespace: str = '/tbm') -> str:
    """``/tbm/zone_<i>/<leaf>``; leaf is state, sensors, setpoint, command or
    controller_state."""
    return f'{namespace}/zone_{zone_id}/{leaf}'


def zone_state(stamp_ns: int, zone_id: int, y: Any) -> dict[str, Any]:
    """ZoneState from the plant outputs (SI; a ``tbm_thrust_sim.plant.zone.ZoneOutputs``)."""
    return {'header': header(stamp_ns), 'zone_id': zone_id,
            'pressure': float(y.pressure), 'speed': float(y.speed), 'stroke': float(y.stroke),
            'pfcv_flow': float(y.pfcv_flow), 'pprv_flow': float(y.pprv_flow),
            'pprv_pressure': float(y.pprv_pressure), 'load_force': float(y.load_force),
            'pfcv_flow_rate': float(y.pfcv_flow_rate),
            'pprv_pressure_rate': float(y.pprv_pressure_rate),
            'rejected_commands': int(y.rejected_commands)}


def zone_sensors(stamp_ns: int, zone_id: int, y: ZoneSensorsData) -> dict[str, Any]:
    """ZoneSensors: the pressure (Pa) and stroke (m) readings."""
    return {'header': header(stamp_ns), 'zone_id': zone_id, 'pressure': float(y.pressure),
            'stroke': float(y.stroke)}


def zone_setpoint(stamp_ns: int, zone_id: int, sp: ZoneSetpointData) -> dict[str, Any]:
    """ZoneSetpoint: desired speed (m/s) and pressure (Pa)."""
    return {'header': header(stamp_ns), 'zone_id': zone_id, 'speed': float(sp.speed),
            'pressure': float(sp.pressure)}


def zone_command(stamp_ns: int, zone_id: int, cmd: ZoneCommandData) -> dict[str, Any]:
    """ZoneCommand: valve inputs in [0, 1]."""
    return {'header': header(stamp_ns), 'zone_id': zone_id,
            'pfcv_input': float(cmd.pfcv_input), 'pprv_input': float(cmd.pprv_input)}


def controller_state(stamp_ns: int, zone_id: int, controller: str,
                     st: ControllerStatus) -> dict[str, Any]:
    """ControllerState of a zone controller (or the attitude controller, id 255)."""
    return {'header': header(stamp_ns), 'zone_id': zone_id, 'controller': controller,
            'sliding_surface': [float(s) for s in st.sliding_surface],
            'estimates': [float(e) for e in st.estimates], 'saturated': bool(st.saturated),
            'rejected_inputs': int(st.rejected)}


def shield_attitude(stamp_ns: int, pitch: float, yaw: float, pitch_rate: float,
                    yaw_rate: float, age: float = 0.0) -> dict[str, Any]:
    """ShieldAttitude: pitch, yaw (rad, REP-103), rates (rad/s) and the reading's age (s;
    0 for the truth and estimates)."""
    return {'header': header(stamp_ns), 'pitch': float(pitch), 'yaw': float(yaw),
            'pitch_rate': float(pitch_rate), 'yaw_rate': float(yaw_rate), 'age': float(age)}


def attitude_setpoint(stamp_ns: int, pitch: float, yaw: float) -> dict[str, Any]:
    """AttitudeSetpoint: desired pitch and yaw (rad)."""
    return {'header': header(stamp_ns), 'pitch': float(pitch), 'yaw': float(yaw)}


ATTITUDE = '/tbm/attitude'
ATTITUDE_MEASURED = '/tbm/attitude/measured'
"""The guidance system's reading (ShieldAttitude; rates = its trend over one update; age:
how old the fix is)."""
ATTITUDE_INCLINOMETER = '/tbm/attitude/inclinometer'
"""The inclinometer's reading where one is fitted (ShieldAttitude: pitch, its trend and age;
yaw and its rate NaN: a dual-axis inclinometer reads pitch and roll)."""
ATTITUDE_ESTIMATE = '/tbm/attitude/estimate'
"""The attitude controller's fused estimate (ShieldAttitude: pitch, yaw and the rates its
observer gives; what the attitude law uses)."""
ATTITUDE_SETPOINT_TOPIC = '/tbm/attitude/setpoint'
ATTITUDE_CONTROLLER_STATE = '/tbm/attitude/controller_state'

DIAGNOSTICS = '/diagnostics'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2


def diagnostic_array(stamp_ns: int, statuses: list[tuple[int, str, str, dict[str, str]]]
                     ) -> dict[str, Any]:
    """diagnostic_msgs/DiagnosticArray from (level, name, message, key/values) tuples."""
    return {'header': header(stamp_ns), 'status': [
        {'level': level, 'name': name, 'message': text, 'hardware_id': 'tbm',
         'values': [{'key': k, 'value': v} for k, v in values.items()]}
        for level, name, text, values in statuses]}
