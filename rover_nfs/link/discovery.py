"""Finding the vehicle on a link by its heartbeat, and telling ArduPilot from other autopilots.

:func:`find_vehicle` listens until a deadline for the first ``HEARTBEAT`` of a vehicle (not a
ground station, gimbal, ADS-B receiver or companion computer), or of system ``target_system``
when one is given (:class:`VehicleDiscovery`, driven by the link's one loop, which sends our own
ground-station heartbeat once a second: a vehicle on ``udpin`` learns where we are from it).
When nothing matches it says what it did hear.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link.connection import MavConnection
from rover_nfs.link.loop import (
    HEARTBEAT_INTERVAL_S,
    SYSTEM_CLOCK,
    Clock,
    Heartbeat,
    drive,
    gcs_heartbeat,
)
from rover_nfs.protocol.codec import Message

__all__ = ["HEARTBEAT_INTERVAL_S", "VehicleDiscovery", "VehicleInfo", "find_vehicle",
           "gcs_heartbeat"]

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


def _is_vehicle(message: Message) -> bool:
    return (message.type not in _NOT_VEHICLES
            and message.autopilot != mavlink2.MAV_AUTOPILOT_INVALID
            and message.get_srcComponent() != mavlink2.MAV_COMP_ID_GIMBAL)


class VehicleDiscovery:
    """The search for a vehicle's heartbeat as a machine for :func:`~rover_nfs.link.loop.drive`
    (sans-I/O: it sends nothing itself; the loop's own heartbeat tells a ``udpin`` vehicle
    where we are). ``found`` is the vehicle, or ``error`` says what was heard instead."""

    def __init__(self, url: str, *, target_system: int | None, timeout_s: float,
                 now_s: float) -> None:
        self.url = url
        self.target_system = target_system
        self.timeout_s = timeout_s
        self.deadline_s = now_s + timeout_s
        self.found: VehicleInfo | None = None
        self.error: LinkError | None = None
        self._heard: dict[tuple[int, int], str] = {}  # (system, component) → what it is
        self._others = 0

    @property
    def finished(self) -> bool:
        return self.found is not None or self.error is not None

    def messages_to_send(self) -> list[Message]:
        return []

    def events(self) -> list[object]:
        return []

    def next_deadline_s(self) -> float | None:
        return None if self.finished else self.deadline_s

    def cancel(self, now_s: float) -> None:
        self.error = LinkError(f"stopped while looking for the vehicle on {self.url}")

    def handle_timer(self, now_s: float) -> None:
        if not self.finished and now_s >= self.deadline_s:
            self.error = LinkError(_nothing_found(self.url, self.timeout_s, self.target_system,
                                                  self._heard, self._others))

    def receive(self, message: Message, now_s: float) -> None:
        if self.finished:
            return
        source = (message.get_srcSystem(), message.get_srcComponent())
        if message.get_type() != "HEARTBEAT":
            self._others += 1
            return
        if not _is_vehicle(message):
            self._heard[source] = _enum_name("MAV_TYPE", message.type, "MAV_")
            return
        if self.target_system is not None and source[0] != self.target_system:
            self._heard[source] = f"vehicle, {_enum_name('MAV_TYPE', message.type, 'MAV_TYPE_')}"
            return
        self.found = VehicleInfo(source[0], source[1], int(message.autopilot), int(message.type))


def find_vehicle(connection: MavConnection, *, target_system: int | None = None,
                 timeout_s: float = 10.0, clock: Clock = SYSTEM_CLOCK,
                 heartbeat: Heartbeat | None = None) -> VehicleInfo:
    """The first vehicle heartbeat (of ``target_system``, if given) within ``timeout_s``.

    Raises :class:`LinkError` naming the connection and what was heard instead.
    """
    search = VehicleDiscovery(connection.url, target_system=target_system, timeout_s=timeout_s,
                              now_s=clock())
    drive(connection, search, clock=clock, heartbeat=heartbeat, raise_interrupt=True)
    if search.found is None:
        assert search.error is not None  # a finished search found a vehicle or failed
        raise search.error
    return search.found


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
