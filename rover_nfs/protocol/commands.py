"""Vehicle commands as fresh pymavlink messages, and ArduPilot Rover's mode numbers."""

from __future__ import annotations

import enum
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

__all__ = [
    "RoverMode",
    "arm_command",
    "command_long",
    "is_armed",
    "mode_name",
    "request_message_command",
    "set_current_command",
    "set_message_interval_command",
    "set_mode_command",
]

Message = Any


class RoverMode(enum.IntEnum):
    """ArduPilot Rover's ``custom_mode`` numbers (the heartbeat reports them)."""

    MANUAL = 0
    ACRO = 1
    STEERING = 3
    HOLD = 4
    LOITER = 5
    FOLLOW = 6
    SIMPLE = 7
    DOCK = 8
    CIRCLE = 9
    AUTO = 10
    RTL = 11
    SMART_RTL = 12
    GUIDED = 15
    INITIALISING = 16


def mode_name(custom_mode: int) -> str:
    try:
        return RoverMode(custom_mode).name
    except ValueError:
        return f"mode {custom_mode}"


def command_long(target: tuple[int, int], command: int, confirmation: int,
                 *params: float) -> Message:
    """``COMMAND_LONG`` of ``command`` to ``target`` (system, component), params 1–7 (the
    missing ones 0)."""
    values = [float(p) for p in params] + [0.0] * (7 - len(params))
    return mavlink2.MAVLink_command_long_message(
        target[0], target[1], command, confirmation & 0xFF, *values
    )


def arm_command(target: tuple[int, int], *, arm: bool, confirmation: int = 0) -> Message:
    """``MAV_CMD_COMPONENT_ARM_DISARM`` (param1 1 = arm, 0 = disarm)."""
    return command_long(target, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, confirmation,
                         1.0 if arm else 0.0)


def set_mode_command(target: tuple[int, int], mode: int, *, confirmation: int = 0) -> Message:
    """``MAV_CMD_DO_SET_MODE`` with the custom-mode flag and ArduPilot's mode number."""
    return command_long(target, mavlink2.MAV_CMD_DO_SET_MODE, confirmation,
                         float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(mode))


def request_message_command(target: tuple[int, int], message_id: int) -> Message:
    """``MAV_CMD_REQUEST_MESSAGE``: send ``message_id`` once."""
    return command_long(target, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, float(message_id))


def set_message_interval_command(target: tuple[int, int], message_id: int,
                                 rate_hz: float) -> Message:
    """``MAV_CMD_SET_MESSAGE_INTERVAL``: stream ``message_id`` at ``rate_hz``."""
    return command_long(target, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, float(message_id),
                         1e6 / rate_hz)


def set_current_command(target: tuple[int, int], seq: int) -> Message:
    """``MAV_CMD_DO_SET_MISSION_CURRENT``: make item ``seq`` the current one (the vehicle
    answers with ``MISSION_CURRENT``; outside AUTO it only moves the index)."""
    return command_long(target, mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT, 0, float(seq))


def is_armed(heartbeat: Message) -> bool:
    return bool(heartbeat.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
