"""The simulated rover's commands: ``COMMAND_LONG``/``COMMAND_INT`` as ArduPilot Rover answers
them (arming, modes, mission start and current item, message requests and intervals, home);
everything else gets ``COMMAND_ACK`` UNSUPPORTED. The vehicle hands each command the parts
it acts on (:class:`CommandParts`); sans-I/O, like the vehicle."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from sitl.codec import MavMessage, mavlink
from sitl.mission_server import Outgoing, Peer
from sitl.modes import ModeSituation, RoverModes
from sitl.navigation import MissionExecutor
from sitl.telemetry import (
    DEFAULT_RATES_HZ,
    TelemetryScheduler,
    TelemetryView,
    autopilot_version,
    global_position_int,
    gps_raw_int,
    heartbeat,
    home_position,
    sys_status,
)

__all__ = ["CommandParts", "handle_command", "requested_message", "set_interval"]

_R = mavlink
_ACCEPTED = _R.MAV_RESULT_ACCEPTED
_FAILED = _R.MAV_RESULT_FAILED
_DENIED = _R.MAV_RESULT_DENIED
_UNSUPPORTED = _R.MAV_RESULT_UNSUPPORTED


@dataclass(frozen=True)
class CommandParts:
    """What a command acts on and reads, handed in by the vehicle for one command."""

    modes: RoverModes
    situation: ModeSituation
    """What the mode and arming rules read of the rest of the vehicle now."""
    view: TelemetryView
    """The vehicle's state now, as telemetry reports it."""
    executor: MissionExecutor
    telemetry: TelemetryScheduler
    mission_count: int
    """Items of the stored flight plan, home included."""
    serves_ftp: bool
    set_current: Callable[[int], tuple[bool, list[Outgoing]]]
    """Make a flight-plan item current: (done, what to say)."""


def handle_command(parts: CommandParts, message: MavMessage, peer: Peer) -> list[Outgoing]:
    """``COMMAND_LONG`` / ``COMMAND_INT``: what to send back (always a ``COMMAND_ACK``)."""
    command = int(message.command)
    p = [float(message.param1), float(message.param2), float(message.param3),
         float(message.param4)]
    out: list[Outgoing] = []
    result = _UNSUPPORTED
    modes, situation = parts.modes, parts.situation
    if command == _R.MAV_CMD_COMPONENT_ARM_DISARM:
        result, out = modes.arm_disarm(p[0], p[1], situation)
    elif command == _R.MAV_CMD_DO_SET_MODE:
        result, out = modes.set_mode_from_command(int(p[0]), int(p[1]), situation)
    elif command == _R.MAV_CMD_MISSION_START:
        result, out = modes.mission_start(p[0], p[1], situation)
    elif command == _R.MAV_CMD_DO_SET_MISSION_CURRENT:
        # ArduPilot checks the index first (DENIED), then whether it could be made
        # current (FAILED: no navigation item from it on).
        if not 0 <= p[0] < parts.mission_count:
            result = _DENIED
        else:
            ok, out = parts.set_current(int(p[0]))
            result = _ACCEPTED if ok else _FAILED
    elif command == _R.MAV_CMD_GET_HOME_POSITION:
        home = home_position(parts.view)
        if home is not None:
            out.append(Outgoing(home, peer.link))
        result = _ACCEPTED if home is not None else _FAILED
    elif command == _R.MAV_CMD_REQUEST_MESSAGE:
        reply = requested_message(parts, int(p[0]))
        if reply is not None:
            out.append(Outgoing(reply, peer.link))
        result = _ACCEPTED if reply is not None else _FAILED
    elif command == _R.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        out.append(Outgoing(autopilot_version(parts.serves_ftp), peer.link))
        result = _ACCEPTED
    elif command == _R.MAV_CMD_SET_MESSAGE_INTERVAL:
        result = set_interval(parts.telemetry, int(p[0]), p[1])
    ack = mavlink.MAVLink_command_ack_message(command, result, 0, 0, peer.sysid, peer.compid)
    return [*out, Outgoing(ack, peer.link)]

def requested_message(parts: CommandParts, message_id: int) -> MavMessage | None:
    """The message ``MAV_CMD_REQUEST_MESSAGE`` asks for, or ``None`` for one not served."""
    view = parts.view
    builders: dict[int, Callable[[], MavMessage | None]] = {
        _R.MAVLINK_MSG_ID_HOME_POSITION: lambda: home_position(view),
        _R.MAVLINK_MSG_ID_HEARTBEAT: lambda: heartbeat(view),
        _R.MAVLINK_MSG_ID_SYS_STATUS: lambda: sys_status(view),
        _R.MAVLINK_MSG_ID_GPS_RAW_INT: lambda: gps_raw_int(view),
        _R.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: lambda: global_position_int(view),
        _R.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: autopilot_version(parts.serves_ftp),
        _R.MAVLINK_MSG_ID_MISSION_CURRENT: lambda: parts.executor.current_message(
            parts.mission_count),
    }
    builder = builders.get(message_id)
    return builder() if builder is not None else None

def set_interval(telemetry: TelemetryScheduler, message_id: int, interval_us: float) -> int:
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
        telemetry.set_interval(name, 1.0 / DEFAULT_RATES_HZ[name])
    elif interval_us < 0:
        telemetry.set_interval(name, None)
    else:
        telemetry.set_interval(name, interval_us * 1e-6)
    return _ACCEPTED
