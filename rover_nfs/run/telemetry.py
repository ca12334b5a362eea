"""What the vehicle last said about itself, kept from its messages (no I/O, no clock).

:class:`TelemetryTracker` takes every received message with the time it arrived, keeps only
those of the vehicle (its system id, and component id unless that is 0), and holds the latest
of each: mode and armed state from ``HEARTBEAT``, position and speed from
``GLOBAL_POSITION_INT``, the GPS fix from ``GPS_RAW_INT``, the current mission item and its
state from ``MISSION_CURRENT``, the reached items, home, the pre-arm health bit of
``SYS_STATUS``, and the status texts, in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.protocol.commands import is_armed

__all__ = ["NOT_FAULTS", "StatusText", "TelemetryTracker", "VehicleState"]

Message = Any


@dataclass(frozen=True)
class StatusText:
    """A ``STATUSTEXT`` with its ``MAV_SEVERITY`` (0 emergency … 7 debug) and arrival time."""

    time_s: float
    severity: int
    text: str

    @property
    def is_error(self) -> bool:
        """Severity ERROR or worse (ArduPilot reports failsafes, crashes and breaches so)."""
        return self.severity <= mavlink2.MAV_SEVERITY_ERROR

    @property
    def is_fault(self) -> bool:
        """An error that is a fault: not one of the news ArduPilot Rover sends at CRITICAL
        (:data:`NOT_FAULTS`; seen on ArduPilot SITL: "EKF failsafe cleared" mid-mission, which
        is the end of a fault)."""
        lowered = self.text.lower()
        return self.is_error and not any(words in lowered for words in NOT_FAULTS)


#: What ArduPilot Rover says at CRITICAL severity that reports no fault (lower case): a
#: failsafe that cleared (``Rover/ekf_check.cpp``: "EKF failsafe cleared"), cruise learning
#: (``Rover/cruise_learn.cpp``), a steering trim saved (``Rover/radio.cpp``), a mission changed
#: under AUTO and restarted (``Rover/mode_auto.cpp``).
NOT_FAULTS = ("failsafe cleared", "cruise learning started", "cruise learned", "trim saved",
              "mission changed, restarted command")


@dataclass
class VehicleState:
    """The latest known state; ``None`` where the vehicle has not said yet."""

    last_heartbeat_s: float | None = None
    custom_mode: int | None = None
    armed: bool = False
    system_status: int | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    speed_m_s: float | None = None
    position_time_s: float | None = None
    mission_current_seq: int | None = None
    #: ``MISSION_CURRENT.mission_state`` (``MISSION_STATE``: 1 none, 2 not started, 3 active,
    #: 4 paused, 5 complete); 0 or ``None`` where the vehicle does not report it.
    mission_state: int | None = None
    #: ``MISSION_CURRENT.total``: the last item's seq (item count − 1); 0 where not reported.
    mission_total: int | None = None
    mission_current_time_s: float | None = None
    #: ``GPS_RAW_INT.fix_type`` (``GPS_FIX_TYPE``: 0-1 no fix, 2 2D, 3 3D, 4+ DGPS/RTK).
    gps_fix_type: int | None = None
    satellites_visible: int | None = None
    reached_seqs: list[int] = field(default_factory=list)
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    prearm_healthy: bool | None = None
    texts: list[StatusText] = field(default_factory=list)


class TelemetryTracker:
    """Keeps :class:`VehicleState` up to date from the vehicle's messages."""

    def __init__(self, target_system: int, target_component: int = 1) -> None:
        self.target_system = target_system
        self.target_component = target_component
        self.state = VehicleState()

    def is_from_vehicle(self, message: Message) -> bool:
        try:
            system, component = message.get_srcSystem(), message.get_srcComponent()
        except AttributeError:
            return False
        if system != self.target_system:
            return False
        return self.target_component == 0 or component == self.target_component

    def receive(self, message: Message, now_s: float) -> bool:
        """Take ``message`` (received at ``now_s``); False when it is not the vehicle's."""
        if not self.is_from_vehicle(message):
            return False
        s = self.state
        kind = message.get_type()
        if kind == "HEARTBEAT":
            if message.type == mavlink2.MAV_TYPE_GCS:
                return False
            s.last_heartbeat_s = now_s
            s.custom_mode = int(message.custom_mode)
            s.armed = is_armed(message)
            s.system_status = int(message.system_status)
        elif kind == "GLOBAL_POSITION_INT":
            if message.lat == 0 and message.lon == 0:
                return True  # no position yet (before the EKF has one)
            s.lat_deg = message.lat / 1e7
            s.lon_deg = message.lon / 1e7
            s.speed_m_s = math.hypot(message.vx, message.vy) / 100.0
            s.position_time_s = now_s
        elif kind == "MISSION_CURRENT":
            s.mission_current_seq = int(message.seq)
            s.mission_state = int(getattr(message, "mission_state", 0) or 0)
            s.mission_total = int(getattr(message, "total", 0) or 0)
            s.mission_current_time_s = now_s
        elif kind == "GPS_RAW_INT":
            s.gps_fix_type = int(message.fix_type)
            s.satellites_visible = int(message.satellites_visible)
        elif kind == "MISSION_ITEM_REACHED":
            if not s.reached_seqs or s.reached_seqs[-1] != message.seq:
                s.reached_seqs.append(int(message.seq))
        elif kind == "HOME_POSITION":
            s.home_lat_deg = message.latitude / 1e7
            s.home_lon_deg = message.longitude / 1e7
        elif kind == "SYS_STATUS":
            bit = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
            if message.onboard_control_sensors_present & bit:
                s.prearm_healthy = bool(message.onboard_control_sensors_health & bit)
        elif kind == "STATUSTEXT":
            text = message.text
            if isinstance(text, bytes):
                text = text.decode("utf-8", errors="replace")
            s.texts.append(StatusText(now_s, int(message.severity), text.rstrip("\x00")))
        return True
