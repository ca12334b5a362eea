"""Where the vehicle stands, and whether that is where a run or an upload assumes it is.

:func:`read_vehicle_fix` waits (bounded) for the vehicle's position (``GLOBAL_POSITION_INT``),
noting its GPS fix (``GPS_RAW_INT``) so that a vehicle without one is told apart from a silent
link. The checks are pure functions of a :class:`VehicleFix` and a map or a mission; each
raises :class:`VehiclePositionError` (``ErrorKind.VEHICLE_POSITION``; the CLI's exit 10)
with what is wrong, by how much, and what to do:

- :func:`check_vehicle_on_map`: the vehicle is far from the map (said in km), outside its
  boundary, inside an obstacle, or closer to one than the route's planning clearance (each
  message gives where it stands in degrees as well as in the map's metres);
- :func:`check_start_near_vehicle`: a start given by hand is more than a bounded distance from
  the vehicle (planning from the wrong place drives the rover into what the route avoids);
- :func:`mission_distance_m`: how far a mission's first waypoint is from the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shapely.geometry import Point as ShapelyPoint

from rover_nfs.errors import ErrorKind, LinkError, RoverNfsError
from rover_nfs.geodesy import LocalFrame, distance_m
from rover_nfs.link import VehicleLink
from rover_nfs.maps.model import Map
from rover_nfs.mission.model import Mission
from rover_nfs.protocol.exchanges import PositionWait
from rover_nfs.text import format_number, short_number

__all__ = [
    "FAR_FROM_MAP_M",
    "VehicleFix",
    "VehiclePositionError",
    "check_start_near_vehicle",
    "check_vehicle_on_map",
    "describe_xy",
    "distance_words",
    "mission_distance_m",
    "read_vehicle_fix",
]

#: A vehicle further than this from every point of the map is not on it.
FAR_FROM_MAP_M = 1000.0

_NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands up to it move the vehicle

_FIX_NAMES = {0: "no GPS", 1: "no fix", 2: "2D fix", 3: "3D fix", 4: "DGPS", 5: "RTK float",
              6: "RTK fixed", 7: "static", 8: "PPP"}


class VehiclePositionError(RoverNfsError):
    """The vehicle is not where the command assumes (or has no position to check)."""

    kind = ErrorKind.VEHICLE_POSITION


@dataclass(frozen=True)
class VehicleFix:
    """The vehicle's reported position and, where it said, its GPS fix."""

    lat_deg: float
    lon_deg: float
    fix_type: int | None = None
    satellites: int | None = None

    def describe(self) -> str:
        """``52.0000000, 5.0000000 (3D fix, 10 satellites)``; the fix when it was reported."""
        where = f"{self.lat_deg:.7f}, {self.lon_deg:.7f}"
        if self.fix_type is None:
            return where
        name = _FIX_NAMES.get(self.fix_type, f"fix type {self.fix_type}")
        return f"{where} ({name}, {self.satellites or 0} satellites)"


def read_vehicle_fix(link: VehicleLink, *, timeout_s: float, rate_hz: float = 5.0) -> VehicleFix:
    """The vehicle's first position within ``timeout_s``; :class:`VehiclePositionError` saying
    what its GPS reports when it gives none (a silent link is a :class:`LinkError`)."""
    wait = PositionWait((link.vehicle.system_id, link.vehicle.component_id),
                        now_s=link.clock(), timeout_s=timeout_s, rate_hz=rate_hz)
    link.run(wait)
    if wait.result is not None:
        return VehicleFix(*wait.result)
    if not wait.heard:
        raise LinkError(f"the vehicle on {link.url} sent nothing for {short_number(timeout_s)} s")
    fix_type, satellites = wait.fix_type, wait.satellites
    gps = "no GPS report" if fix_type is None else (
        f"GPS: {_FIX_NAMES.get(fix_type, f'fix type {fix_type}')}, {satellites or 0} satellites")
    raise VehiclePositionError(
        f"the vehicle on {link.url} reported no position within {short_number(timeout_s)} s "
        f"({gps}); "
        "it needs a GPS fix and an EKF position first")


def _m(value: float) -> str:
    """Metres to a decimetre, never ``-0.0``."""
    return format_number(value, ".1f")


def describe_xy(xy: tuple[float, float]) -> str:
    """``(12.3, -4.0)``: a point of the map, in metres to a decimetre."""
    return f"({_m(xy[0])}, {_m(xy[1])})"


def _map_radius_m(map_: Map) -> float:
    """How far the furthest point of the map is from its origin."""
    bounds = [map_.boundary.bounds] if map_.boundary is not None else []
    bounds += [o.polygon.bounds for o in map_.obstacles]
    points = [p for p in (map_.start, map_.goal) if p is not None]
    radius = max((math.hypot(x, y) for x, y in points), default=0.0)
    for x0, y0, x1, y1 in bounds:
        radius = max(radius, *(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1)))
    return radius


def check_vehicle_on_map(map_: Map, fix: VehicleFix, *, clearance_m: float,
                         clearance_note: str = "") -> tuple[float, float]:
    """Where the vehicle stands in the map's metres, once it is shown to stand on the map,
    inside its boundary and clear of every obstacle by ``clearance_m``."""
    if map_.origin is None:
        raise VehiclePositionError(f"map {map_.name or ''} has no geographic origin, so the "
                                   "vehicle's position cannot be placed on it")
    origin = map_.origin
    from_origin_m = distance_m(origin.lat_deg, origin.lon_deg, fix.lat_deg, fix.lon_deg)
    off_map_m = from_origin_m - _map_radius_m(map_)
    where = f"at {fix.describe()}"
    if off_map_m > FAR_FROM_MAP_M:
        raise VehiclePositionError(
            f"the vehicle {where} is {distance_words(from_origin_m)} from the map's origin "
            f"({origin.lat_deg:.7f}, {origin.lon_deg:.7f}), far off the map: is this the map "
            "of the field it stands in, and the right vehicle?")
    x, y = LocalFrame(origin).to_local(fix.lat_deg, fix.lon_deg)
    here = (float(x), float(y))
    point = ShapelyPoint(here)
    # Where it stands, in both frames: the user reads the map in metres, the ground station
    # (and a GeoJSON or .plan map's author) in degrees.
    vehicle = (f"the vehicle at {describe_xy(here)} m on the map ({fix.lat_deg:.7f}, "
               f"{fix.lon_deg:.7f})")
    clearance = f"{short_number(clearance_m)} m" + (f" ({clearance_note})" if clearance_note
                                                   else "")
    if map_.boundary is not None:
        if not map_.boundary.covers(point):
            raise VehiclePositionError(
                f"the vehicle {where}, at {describe_xy(here)} m on the map, is outside the "
                f"map's boundary, {_m(map_.boundary.exterior.distance(point))} m from it: "
                "drive it into the field first")
        edge_m = map_.boundary.exterior.distance(point)
        if edge_m < clearance_m:
            raise VehiclePositionError(
                f"{vehicle} is {_m(edge_m)} m from the map's boundary, closer than the "
                f"route's clearance {clearance}: drive it further in first")
    for obstacle in map_.obstacles:
        polygon = obstacle.polygon
        if polygon.covers(point) and obstacle.inflated_m:
            raise VehiclePositionError(
                f"{vehicle} is inside obstacle {obstacle.id!r}, whose polygon holds "
                f"{_m(obstacle.inflated_m)} m of clearance around it: drive it clear first")
        if polygon.covers(point):
            raise VehiclePositionError(
                f"{vehicle} is inside obstacle {obstacle.id!r} "
                f"({_m(polygon.exterior.distance(point))} m from its edge): the map or the "
                "vehicle's position is wrong")
    for obstacle in map_.obstacles:
        gap_m = obstacle.polygon.distance(point)
        if gap_m < obstacle.margin_m(clearance_m):
            raise VehiclePositionError(
                f"{vehicle} is {_m(gap_m)} m from obstacle {obstacle.id!r}, closer than the "
                f"route's clearance {clearance}" + (
                    f" less the {_m(obstacle.inflated_m)} m its polygon already holds"
                    if obstacle.inflated_m else "") + ": drive it clear first")
    return here


def check_start_near_vehicle(start_xy: tuple[float, float], vehicle_xy: tuple[float, float], *,
                             tolerance_m: float) -> None:
    """A start given by hand must be where the vehicle is, within ``tolerance_m``."""
    away_m = math.dist(start_xy, vehicle_xy)
    if away_m > tolerance_m:
        raise VehiclePositionError(
            f"the start {describe_xy(start_xy)} m is {_m(away_m)} m from the vehicle, which "
            f"stands at {describe_xy(vehicle_xy)} m (more than {short_number(tolerance_m)} m): "
            "a route planned from there would be driven from here; leave the start out to "
            "plan from the vehicle")


def mission_distance_m(mission: Mission, fix: VehicleFix) -> tuple[float, int] | None:
    """Metres from the vehicle to the mission's first waypoint, and that waypoint's seq
    (``None`` for a mission with no positioned waypoint)."""
    first = 1 if mission.home_seq0 else 0
    for seq, item in enumerate(mission.items):
        if seq < first or not item.is_global or item.command > _NAV_LAST:
            continue
        if item.lat_deg == 0.0 and item.lon_deg == 0.0:
            continue  # "here": ArduPilot puts such a waypoint at the vehicle
        return distance_m(fix.lat_deg, fix.lon_deg, item.lat_deg, item.lon_deg), seq
    return None


def distance_words(metres: float) -> str:
    """``16,636 km`` or ``2.4 km`` or ``850 m``."""
    if metres >= 100_000:
        return f"{metres / 1000.0:,.0f} km"
    if metres >= 1000:
        return f"{metres / 1000.0:,.1f} km"
    return f"{metres:.0f} m"


