"""What the simulated rover says about itself, and how often.

Builds ``HEARTBEAT`` (a ground rover with the ArduPilot autopilot type, base mode with the
custom-mode and armed flags, Rover's custom mode), ``SYS_STATUS``, ``GPS_RAW_INT``,
``GLOBAL_POSITION_INT``, ``HOME_POSITION`` and ``AUTOPILOT_VERSION`` (whose capabilities
include MAVFTP on a vehicle that serves it) from a :class:`TelemetryView`, and schedules the
streams in simulated time (:class:`TelemetryScheduler`). Sans-I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.codec import MavMessage, deg_to_e7, mavlink
from sitl.vocabulary import ACRO, AUTO, GUIDED, INITIALISING, LOITER, MANUAL, RTL, SMART_RTL

__all__ = [
    "DEFAULT_RATES_HZ",
    "TelemetryScheduler",
    "TelemetryView",
    "autopilot_version",
    "global_position_int",
    "gps_raw_int",
    "heartbeat",
    "heartbeat_of",
    "home_position",
    "sys_status",
]

_F = mavlink
_SENSORS_PRESENT = (
    _F.MAV_SYS_STATUS_SENSOR_3D_GYRO | _F.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | _F.MAV_SYS_STATUS_SENSOR_3D_MAG | _F.MAV_SYS_STATUS_SENSOR_GPS
    | _F.MAV_SYS_STATUS_AHRS | _F.MAV_SYS_STATUS_SENSOR_BATTERY
)


@dataclass(frozen=True, slots=True)
class TelemetryView:
    """The vehicle state telemetry is built from."""

    now_s: float
    mode: int
    armed: bool
    ekf_ready: bool
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    home_alt_m: float
    heading_deg: float
    speed_m_s: float
    home: tuple[float, float, float] | None  # lat_deg, lon_deg, alt_m (None: not set)
    fence_enabled: bool = False
    fence_breached: bool = False


def heartbeat(view: TelemetryView) -> MavMessage:
    """``HEARTBEAT`` as ArduPilot Rover sends it."""
    return heartbeat_of(view.mode, view.armed)


def heartbeat_of(mode: int, armed: bool) -> MavMessage:
    """``HEARTBEAT`` of a rover in ``mode``, ``armed`` or not: all it says."""
    base_mode = _F.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base_mode |= _F.MAV_MODE_FLAG_SAFETY_ARMED
    if mode in (MANUAL, ACRO):  # Rover's modes with has_manual_input()
        base_mode |= _F.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    elif mode in (AUTO, GUIDED, RTL, SMART_RTL, LOITER):  # is_autopilot_mode()
        base_mode |= _F.MAV_MODE_FLAG_GUIDED_ENABLED | _F.MAV_MODE_FLAG_STABILIZE_ENABLED
        if mode == AUTO:
            base_mode |= _F.MAV_MODE_FLAG_AUTO_ENABLED
    if mode == INITIALISING:
        status = _F.MAV_STATE_CALIBRATING
    elif armed:
        status = _F.MAV_STATE_ACTIVE
    else:
        status = _F.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        _F.MAV_TYPE_GROUND_ROVER, _F.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, mode, status, 3
    )


def sys_status(view: TelemetryView) -> MavMessage:
    """``SYS_STATUS``: sensors healthy, AHRS healthy (and pre-arm good) once the EKF is ready."""
    health = _SENSORS_PRESENT & ~_F.MAV_SYS_STATUS_AHRS
    present = _SENSORS_PRESENT | _F.MAV_SYS_STATUS_PREARM_CHECK
    if view.ekf_ready:
        health |= _F.MAV_SYS_STATUS_AHRS | _F.MAV_SYS_STATUS_PREARM_CHECK
    # The geofence bit is healthy unless breached (ground stations read a clear health bit
    # as a breach), and present/enabled only while the fence is enabled.
    if not view.fence_breached:
        health |= _F.MAV_SYS_STATUS_GEOFENCE
    if view.fence_enabled:
        present |= _F.MAV_SYS_STATUS_GEOFENCE
    return mavlink.MAVLink_sys_status_message(
        present, present, health, 150, 12600, 150, 90, 0, 0, 0, 0, 0, 0
    )


def gps_raw_int(view: TelemetryView) -> MavMessage:
    """``GPS_RAW_INT``: a 3D fix from the first second (the EKF uses it only later)."""
    return mavlink.MAVLink_gps_raw_int_message(
        round(view.now_s * 1e6), _F.GPS_FIX_TYPE_3D_FIX,
        deg_to_e7(view.lat_deg), deg_to_e7(view.lon_deg), round(view.alt_amsl_m * 1000),
        121, 200, round(view.speed_m_s * 100), round(view.heading_deg * 100) % 36000, 10,
    )


def global_position_int(view: TelemetryView) -> MavMessage:
    """``GLOBAL_POSITION_INT``: the EKF's position, zero until it is ready."""
    if not view.ekf_ready:
        return mavlink.MAVLink_global_position_int_message(
            round(view.now_s * 1000) & 0xFFFFFFFF, 0, 0, 0, 0, 0, 0, 0, 65535)
    heading = math.radians(view.heading_deg)
    return mavlink.MAVLink_global_position_int_message(
        round(view.now_s * 1000) & 0xFFFFFFFF,
        deg_to_e7(view.lat_deg), deg_to_e7(view.lon_deg),
        round(view.alt_amsl_m * 1000), round((view.alt_amsl_m - view.home_alt_m) * 1000),
        round(view.speed_m_s * math.cos(heading) * 100),
        round(view.speed_m_s * math.sin(heading) * 100), 0,
        round(view.heading_deg * 100) % 36000,
    )


def home_position(view: TelemetryView) -> MavMessage | None:
    """``HOME_POSITION`` (altitude in mm above mean sea level), or None before home is set."""
    if view.home is None:
        return None
    lat, lon, alt = view.home
    return mavlink.MAVLink_home_position_message(
        deg_to_e7(lat), deg_to_e7(lon), round(alt * 1000), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, round(view.now_s * 1e6),
    )


def autopilot_version(ftp: bool = True) -> MavMessage:
    """``AUTOPILOT_VERSION`` with the capabilities a ground station checks for (MAVFTP's
    ``MAV_PROTOCOL_CAPABILITY_FTP`` when ``ftp``)."""
    capabilities = (
        _F.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | _F.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | _F.MAV_PROTOCOL_CAPABILITY_MISSION_INT | _F.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | _F.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | _F.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | _F.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    )
    if ftp:
        capabilities |= _F.MAV_PROTOCOL_CAPABILITY_FTP
    version = (4 << 24) | (6 << 16) | (0 << 8) | 0  # 4.6.0, development build
    return mavlink.MAVLink_autopilot_version_message(
        capabilities, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18,
    )


#: Stream rates in Hz of simulated time, by message name.
DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "GPS_RAW_INT": 2.0,
    "GLOBAL_POSITION_INT": 4.0,
    "MISSION_CURRENT": 1.0,
}


class TelemetryScheduler:
    """Which streams are due; rates can be changed (``MAV_CMD_SET_MESSAGE_INTERVAL``)."""

    def __init__(self, rates_hz: dict[str, float] | None = None) -> None:
        self.rates_hz = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
        self._next_s: dict[str, float] = {}

    def due(self, now_s: float) -> list[str]:
        """Names of the streams to send now; each is rescheduled one period later."""
        names = []
        for name, rate in self.rates_hz.items():
            if rate <= 0:
                continue
            next_s = self._next_s.get(name, 0.0)
            if now_s >= next_s:
                names.append(name)
                period = 1.0 / rate
                # Keep the phase, but never queue a burst after a stall.
                self._next_s[name] = max(next_s + period, now_s + period / 2)
        return names

    def next_deadline_s(self) -> float:
        """When a stream is next due."""
        active = [self._next_s.get(n, 0.0) for n, r in self.rates_hz.items() if r > 0]
        return min(active) if active else math.inf

    def set_interval(self, name: str, interval_s: float | None) -> None:
        """Send ``name`` every ``interval_s`` (``None`` or ≤ 0: stop it)."""
        self.rates_hz[name] = 0.0 if not interval_s or interval_s <= 0 else 1.0 / interval_s
        self._next_s.pop(name, None)
