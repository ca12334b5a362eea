"""Mission items ⇄ pymavlink messages, and the builders of every message the transfer sends.

Messages are instances of ``pymavlink.dialects.v20.ardupilotmega``'s classes whose fields are
never changed once built (an upload builds its items once and sends an item again as the same
object): the link packs them with its own ``MAVLink`` object (``mav.send(message)``), which
sets the source ids and sequence numbers. Importing the dialect
module directly, rather than through ``mavutil``, keeps the choice of MAVLink 2 free of
process-wide environment variables.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.mission.model import MissionItem, WireFields

__all__ = [
    "MAV_CMD_DO_SET_MISSION_CURRENT",
    "Message",
    "ack",
    "clear_all",
    "count",
    "item_from_message",
    "item_int",
    "mav_result_name",
    "request_int",
    "request_list",
    "set_current_command",
    "set_current_legacy",
]

#: A pymavlink message object (pymavlink ships no type information).
Message = Any

MAV_CMD_DO_SET_MISSION_CURRENT = mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT


def item_int(item: MissionItem, seq: int, mission_type: int, target_system: int,
             target_component: int) -> Message:
    """``MISSION_ITEM_INT`` for ``item`` at ``seq``, with ``current=0`` (on upload 2 and 3 mean
    guided-goto and altitude change to ArduPilot, and 1 is not the uploader's to set)."""
    w = item.wire_fields()
    return mavlink2.MAVLink_mission_item_int_message(
        target_system, target_component, seq, w.frame, w.command, 0, w.autocontinue,
        w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z, mission_type,
    )


def item_from_message(message: Message) -> MissionItem:
    """The item a received ``MISSION_ITEM_INT`` or legacy float ``MISSION_ITEM`` carries.

    A ``MISSION_ITEM`` holds latitude and longitude as float32 degrees (about 1 m of
    precision): the item keeps what arrived, and a verification against what was sent will
    say so.
    """
    if message.get_type() == "MISSION_ITEM_INT":
        return MissionItem.from_wire(WireFields(
            command=message.command, frame=message.frame, param1=message.param1,
            param2=message.param2, param3=message.param3, param4=message.param4,
            x=message.x, y=message.y, z=message.z, autocontinue=message.autocontinue,
        ))
    return MissionItem(
        command=message.command, frame=message.frame, param1=message.param1,
        param2=message.param2, param3=message.param3, param4=message.param4,
        lat_deg=message.x, lon_deg=message.y, alt_m=message.z,
        autocontinue=bool(message.autocontinue),
    )


def count(n: int, mission_type: int, target_system: int, target_component: int) -> Message:
    return mavlink2.MAVLink_mission_count_message(target_system, target_component, n,
                                                  mission_type)


def request_list(mission_type: int, target_system: int, target_component: int) -> Message:
    return mavlink2.MAVLink_mission_request_list_message(target_system, target_component,
                                                         mission_type)


def request_int(seq: int, mission_type: int, target_system: int,
                target_component: int) -> Message:
    return mavlink2.MAVLink_mission_request_int_message(target_system, target_component, seq,
                                                        mission_type)


def ack(result: int, mission_type: int, target_system: int, target_component: int) -> Message:
    return mavlink2.MAVLink_mission_ack_message(target_system, target_component, result,
                                                mission_type)


def clear_all(mission_type: int, target_system: int, target_component: int) -> Message:
    return mavlink2.MAVLink_mission_clear_all_message(target_system, target_component,
                                                      mission_type)


def set_current_command(seq: int, confirmation: int, target_system: int,
                        target_component: int) -> Message:
    """``COMMAND_LONG MAV_CMD_DO_SET_MISSION_CURRENT`` (param2 = 0: keep the mission's counters)."""
    return mavlink2.MAVLink_command_long_message(
        target_system, target_component, MAV_CMD_DO_SET_MISSION_CURRENT, confirmation & 0xFF,
        float(seq), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    )


def set_current_legacy(seq: int, target_system: int, target_component: int) -> Message:
    """The deprecated ``MISSION_SET_CURRENT``, for vehicles that do not know the command."""
    return mavlink2.MAVLink_mission_set_current_message(target_system, target_component, seq)


def mav_result_name(value: int) -> str:
    """``"MAV_RESULT_DENIED"`` for 2 (the number itself when unknown)."""
    entry = mavlink2.enums["MAV_RESULT"].get(value)
    return entry.name if entry is not None else str(value)
