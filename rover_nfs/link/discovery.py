"""Finding the vehicle on a link by its heartbeat, and telling ArduPilot from other autopilots.

:func:`find_vehicle` listens until a deadline for the first ``HEARTBEAT`` of a vehicle (not a
ground station, gimbal, ADS-B receiver or companion computer), or of system ``target_system``
when one is given, while sending our own ground-station heartbeat once a second (a vehicle on
``udpin`` learns where we are from it). When nothing matches it says what it did hear.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link.connection import MavConnection
from rover_nfs.protocol.codec import Message

__all__ = ["HEARTBEAT_INTERVAL_S", "VehicleInfo", "find_vehicle", "gcs_heartbeat"]

#: How often a ground station says it is there (MAVLink's heartbeat rate).
HEARTBEAT_INTERVAL_S = 1.0

# Heartbeats of these types come from equipment around a vehicle, not from a vehicle.
_NOT_VEHICLES = frozenset({
    mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_GIMBAL, mavlink2.MAV_TYPE_ADSB,
    mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_TYPE_CAMERA,
})


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink2.enums[enum].get(value)
    return entry.name.removeprefix(prefix) if entry is not None else str(value)


@dataclass(frozen=True, slots=True)
class VehicleInfo:
    """Who answered: MAVLink ids and what its heartbeat says it is."""

    system_id: int
    component_id: int
    autopilot: int
    """``MAV_AUTOPILOT`` of the heartbeat (3: ArduPilot)."""
    vehicle_type: int
    """``MAV_TYPE`` of the heartbeat (10: ground rover)."""

    @property
    def is_ardupilot(self) -> bool:
        """True for ArduPilot, whose flight plans keep home at seq 0 (``home_seq0``)."""
        return self.autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA

    def describe(self) -> str:
        """``"ArduPilot GROUND_ROVER, system 1 component 1"``."""
        autopilot = "ArduPilot" if self.is_ardupilot else _enum_name(
            "MAV_AUTOPILOT", self.autopilot, "MAV_AUTOPILOT_")
        kind = _enum_name("MAV_TYPE", self.vehicle_type, "MAV_TYPE_")
        return f"{autopilot} {kind}, system {self.system_id} component {self.component_id}"


def gcs_heartbeat() -> Message:
    """Our heartbeat: a ground station, no autopilot, active."""
    return mavlink2.MAVLink_heartbeat_message(
        mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
        mavlink2.MAV_STATE_ACTIVE, 3)


def _is_vehicle(message: Message) -> bool:
    return (message.type not in _NOT_VEHICLES
            and message.autopilot != mavlink2.MAV_AUTOPILOT_INVALID
            and message.get_srcComponent() != mavlink2.MAV_COMP_ID_GIMBAL)


def find_vehicle(connection: MavConnection, *, target_system: int | None = None,
                 timeout_s: float = 10.0) -> VehicleInfo:
    """The first vehicle heartbeat (of ``target_system``, if given) within ``timeout_s``.

    Raises :class:`LinkError` naming the connection and what was heard instead.
    """
    deadline_s = time.monotonic() + timeout_s
    next_heartbeat_s = time.monotonic()
    heard: dict[tuple[int, int], str] = {}  # (system, component) → what it is
    others = 0
    while True:
        now_s = time.monotonic()
        if now_s >= next_heartbeat_s:
            connection.send(gcs_heartbeat())
            next_heartbeat_s = now_s + HEARTBEAT_INTERVAL_S
        if now_s >= deadline_s:
            raise LinkError(_nothing_found(connection.url, timeout_s, target_system, heard,
                                           others))
        message = connection.receive(min(deadline_s, next_heartbeat_s))
        if message is None:
            continue
        source = (message.get_srcSystem(), message.get_srcComponent())
        if message.get_type() != "HEARTBEAT":
            others += 1
            continue
        if not _is_vehicle(message):
            heard[source] = _enum_name("MAV_TYPE", message.type, "MAV_")
            continue
        if target_system is not None and source[0] != target_system:
            heard[source] = f"vehicle, {_enum_name('MAV_TYPE', message.type, 'MAV_TYPE_')}"
            continue
        return VehicleInfo(source[0], source[1], int(message.autopilot), int(message.type))


def _nothing_found(url: str, timeout_s: float, target_system: int | None,
                   heard: dict[tuple[int, int], str], others: int) -> str:
    wanted = "vehicle heartbeat" if target_system is None else \
        f"heartbeat from system {target_system}"
    text = f"no {wanted} on {url} within {timeout_s:g} s"
    if heard:
        sources = ", ".join(f"system {s} component {c} ({what})"
                            for (s, c), what in sorted(heard.items()))
        text += f"; heard heartbeats from {sources}"
        vehicles = sorted({s for (s, _), what in heard.items() if what.startswith("vehicle")})
        if vehicles:
            text += f" (is the target system {vehicles[0]}?)"
    elif others:
        text += f"; heard {others} other messages but no heartbeat"
    else:
        text += "; heard nothing at all (check the address, port, baud rate and that the " \
                "vehicle or simulator is running)"
    return text
