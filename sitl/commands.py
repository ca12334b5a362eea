"""The simulated rover's commands: ``COMMAND_LONG``/``COMMAND_INT`` as ArduPilot Rover answers
them (arming, modes, mission start and current item, message requests and intervals, home);
everything else gets ``COMMAND_ACK`` UNSUPPORTED. Functions of the :class:`~sitl.vehicle.Vehicle`
they act on (sans-I/O, like it)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from sitl.codec import MavMessage, mavlink
from sitl.mission_items import MISSION
from sitl.mission_server import Outgoing, Peer
from sitl.modes import arm_disarm, mission_start, set_mode_from_command
from sitl.telemetry import (
    DEFAULT_RATES_HZ,
    autopilot_version,
    global_position_int,
    gps_raw_int,
    heartbeat,
    home_position,
    sys_status,
)

if TYPE_CHECKING:
    from sitl.vehicle import Vehicle

__all__ = ["handle_command", "requested_message", "set_interval"]

_R = mavlink
_ACCEPTED = _R.MAV_RESULT_ACCEPTED
_FAILED = _R.MAV_RESULT_FAILED
_DENIED = _R.MAV_RESULT_DENIED
_UNSUPPORTED = _R.MAV_RESULT_UNSUPPORTED


def handle_command(vehicle: Vehicle, message: MavMessage, peer: Peer, now_s: float
                   ) -> list[Outgoing]:
    """``COMMAND_LONG`` / ``COMMAND_INT``: what to send back (always a ``COMMAND_ACK``)."""
    command = int(message.command)
    p = [float(message.param1), float(message.param2), float(message.param3),
         float(message.param4)]
    out: list[Outgoing] = []
    result = _UNSUPPORTED
    if command == _R.MAV_CMD_COMPONENT_ARM_DISARM:
        result, out = arm_disarm(vehicle, p[0], p[1], now_s)
    elif command == _R.MAV_CMD_DO_SET_MODE:
        result, out = set_mode_from_command(vehicle, int(p[0]), int(p[1]), now_s)
    elif command == _R.MAV_CMD_MISSION_START:
        result, out = mission_start(vehicle, p[0], p[1], now_s)
    elif command == _R.MAV_CMD_DO_SET_MISSION_CURRENT:
        # ArduPilot checks the index first (DENIED), then whether it could be made
        # current (FAILED: no navigation item from it on).
        if not 0 <= p[0] < vehicle.missions.count(MISSION):
            result = _DENIED
        else:
            ok, out = vehicle._set_current(int(p[0]), now_s)
            result = _ACCEPTED if ok else _FAILED
    elif command == _R.MAV_CMD_GET_HOME_POSITION:
        home = home_position(vehicle.view(now_s))
        if home is not None:
            out.append(Outgoing(home, peer.link))
        result = _ACCEPTED if home is not None else _FAILED
    elif command == _R.MAV_CMD_REQUEST_MESSAGE:
        reply = requested_message(vehicle, int(p[0]), now_s)
        if reply is not None:
            out.append(Outgoing(reply, peer.link))
        result = _ACCEPTED if reply is not None else _FAILED
    elif command == _R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        out.append(Outgoing(autopilot_version(vehicle.ftp is not None), peer.link))
        result = _ACCEPTED
    elif command == _R.MAV_CMD_SET_MESSAGE_INTERVAL:
        result = set_interval(vehicle, int(p[0]), p[1])
    ack = mavlink.MAVLink_command_ack_message(command, result, 0, 0, peer.sysid, peer.compid)
    return [*out, Outgoing(ack, peer.link)]

def requested_message(vehicle: Vehicle, message_id: int, now_s: float) -> MavMessage | None:
    """The message ``MAV_CMD_REQUEST_MESSAGE`` asks for, or ``None`` for one not served."""
    view = vehicle.view(now_s)
    builders: dict[int, Callable[[], MavMessage | None]] = {
        _R.MAVLINK_MSG_ID_HOME_POSITION: lambda: home_position(view),
        _R.MAVLINK_MSG_ID_HEARTBEAT: lambda: heartbeat(view),
        _R.MAVLINK_MSG_ID_SYS_STATUS: lambda: sys_status(view),
        _R.MAVLINK_MSG_ID_GPS_RAW_INT: lambda: gps_raw_int(view),
        _R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: lambda: global_position_int(view),
        _R.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: autopilot_version(
            vehicle.ftp is not None),
        _R.MAVLINK_MSG_ID_MISSION_CURRENT: lambda: vehicle.executor.current_message(
            vehicle.missions.count(MISSION)),
    }
    builder = builders.get(message_id)
    return builder() if builder is not None else None

def set_interval(vehicle: Vehicle, message_id: int, interval_us: float) -> int:
    """``MAV_CMD_SET_MESSAGE_INTERVAL`` (0: the default rate, -1: off); the result."""
    names = {
        _R.MAVLINK_MSG_ID_HEARTBEAT: "HEARTBEAT",
        _R.MAVLINK_MSG_ID_SYS_STATUS: "SYS_STATUS",
        _R.MAVLINK_MSG_ID_GPS_RAW_INT: "GPS_RAW_INT",
        _R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "GLOBAL_POSITION_INT",
        _R.MAVLINK_MSG_ID_MISSION_CURRENT: "MISSION_CURRENT",
    }
    name = names.get(message_id)
    if name is None:
        return _FAILED
    if interval_us == 0:
                vehicle.telemetry.set_interval(name, 1.0 / DEFAULT_RATES_HZ[name])
    elif interval_us < 0:
        vehicle.telemetry.set_interval(name, None)
    else:
        vehicle.telemetry.set_interval(name, interval_us * 1e-6)
    return _ACCEPTED
