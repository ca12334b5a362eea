"""A simulated rover (``sitl.Vehicle``) in memory on explicit time, for the safety tests: a
ground station at system 255 that uploads missions, fences and rally points over the mission
protocol, sends heartbeats and commands, and a clock that moves only when told."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.mission_items import FENCE, MISSION, RALLY
from sitl.mission_server import Peer
from sitl.vehicle import AUTO, Vehicle, VehicleConfig

GCS = Peer(link=1, sysid=255, compid=190)
HOME = (-35.363262, 149.165237)
EKF_S = 2.0


def offset_e7(east_m: float, north_m: float) -> tuple[int, int]:
    """Home-local metres (east, north) as 1e-7 degrees."""
    lat = HOME[0] + north_m / 111_320.0
    lon = HOME[1] + east_m / (111_320.0 * math.cos(math.radians(HOME[0])))
    return round(lat * 1e7), round(lon * 1e7)


@dataclass
class Bench:
    vehicle: Vehicle
    now_s: float = 0.0
    texts: list[tuple[float, str]] = field(default_factory=list)
    acks: list[tuple[int, int]] = field(default_factory=list)  # (command, result)
    #: Where the rover was at each step: (time s, east m, north m).
    track: list[tuple[float, float, float]] = field(default_factory=list)
    #: An index into ``track`` a test may set (e.g. where something began).
    mark: int = 0
    #: The ground station's heartbeat interval (``None``: it sends none by itself).
    heartbeat_every_s: float | None = None
    _next_heartbeat_s: float = 0.0

    def _take(self, outgoing: list[Any]) -> list[Any]:
        messages = [o.message for o in outgoing]
        for m in messages:
            if m.get_type() == "STATUSTEXT":
                self.texts.append((self.now_s, m.text))
            elif m.get_type() == "COMMAND_ACK":
                self.acks.append((int(m.command), int(m.result)))
        return messages

    def send(self, message: Any, peer: Peer = GCS) -> list[Any]:
        return self._take(self.vehicle.handle(message, peer, self.now_s))

    def heartbeat(self, peer: Peer = GCS) -> None:
        self.send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID,
                                                0, 0, 0, 3), peer)

    def run_until(self, until_s: float, *, stop: Callable[[Bench], bool] | None = None,
                  step_s: float = 0.05) -> None:
        """Advance to ``until_s`` (or until ``stop`` is true), with heartbeats if asked."""
        while self.now_s < until_s - 1e-9:
            self.now_s = round(self.now_s + step_s, 9)
            if self.heartbeat_every_s is not None and self.now_s >= self._next_heartbeat_s:
                self._next_heartbeat_s = self.now_s + self.heartbeat_every_s
                self.heartbeat()
            self._take(self.vehicle.update(self.now_s))
            self.track.append((self.now_s, *self.here))
            if stop is not None and stop(self):
                return

    def command(self, cmd: int, *params: float) -> int:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        return self.acks[-1][1]

    def arm(self) -> int:
        return self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def set_mode(self, mode: int) -> int:
        return self.command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def upload(self, mission_type: int, items: Sequence[tuple[int, float, float, float]]) -> None:
        """Upload ``items`` (command, param1, east m, north m) of ``mission_type``."""
        out = self.send(mav.MAVLink_mission_count_message(1, 1, len(items), mission_type))
        for seq, (cmd, p1, east, north) in enumerate(items):
            lat, lon = offset_e7(east, north)
            out = self.send(mav.MAVLink_mission_item_int_message(
                1, 1, seq, 0 if mission_type == FENCE else 3, cmd, 0, 1, p1, 0, 0, 0, lat, lon,
                0.0, mission_type))
        assert out[-1].type == mav.MAV_MISSION_ACCEPTED, out

    def upload_route(self, points: Sequence[tuple[float, float]]) -> None:
        """A mission of waypoints (east, north) after home."""
        items = [(mav.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0)]
        items += [(mav.MAV_CMD_NAV_WAYPOINT, 0.0, e, n) for e, n in points]
        self.upload(MISSION, items)

    def upload_fence_polygon(self, corners: Sequence[tuple[float, float]], *,
                             exclusion: bool = False) -> None:
        cmd = (mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION if exclusion
               else mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)
        self.upload(FENCE, [(cmd, float(len(corners)), e, n) for e, n in corners])

    def upload_rally(self, points: Sequence[tuple[float, float]]) -> None:
        self.upload(RALLY, [(mav.MAV_CMD_NAV_RALLY_POINT, 0.0, e, n) for e, n in points])

    def drive_auto(self, route: Sequence[tuple[float, float]]) -> None:
        """Boot, upload ``route``, arm and start AUTO."""
        self.run_until(EKF_S + 0.5)
        self.upload_route(route)
        assert self.arm() == mav.MAV_RESULT_ACCEPTED
        assert self.set_mode(AUTO) == mav.MAV_RESULT_ACCEPTED

    @property
    def here(self) -> tuple[float, float]:
        pose = self.vehicle.unicycle.pose
        return pose.x_east_m, pose.y_north_m

    def said(self, text: str) -> list[float]:
        """When the vehicle sent a STATUSTEXT ``text`` (exactly)."""
        return [t for t, s in self.texts if s == text]


def bench(*, params: dict[str, float] | None = None, **config: Any) -> Bench:
    """A rover at ``HOME`` facing north, booting at 0 s, its EKF ready after ``EKF_S``, its
    position streams off (the tests read the vehicle itself)."""
    vehicle = Vehicle(VehicleConfig(home_lat_deg=HOME[0], home_lon_deg=HOME[1],
                                    home_heading_deg=0.0, boot_s=0.5, ekf_delay_s=EKF_S,
                                    storage_ready_s=0.0, **config))
    for name, value in (params or {}).items():
        vehicle.params.set(name, value)
    for stream in ("GLOBAL_POSITION_INT", "GPS_RAW_INT"):
        vehicle.telemetry.set_interval(stream, None)  # no one reads them here; they cost
    return Bench(vehicle)
