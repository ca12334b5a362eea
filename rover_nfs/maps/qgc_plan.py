"""A QGroundControl ``.plan`` file read as a map (its geofence, home and last waypoint), and a
map written as a minimal plan.

A ``.plan`` is JSON (QGroundControl "Plan File Format"). The parts read here::

    {
      "fileType": "Plan",
      "version": 1,
      "mission": {
        "plannedHomePosition": [lat, lon, alt_m],
        "items": [{"type": "SimpleItem", "command": 16, "frame": 3,
                   "params": [hold_s, accept_m, pass_m, yaw_deg, lat, lon, alt_m], ...}, ...],
        ...
      },
      "geoFence": {
        "version": 2,
        "polygons": [{"inclusion": false, "polygon": [[lat, lon], ...], "version": 1}],
        "circles": [{"circle": {"center": [lat, lon], "radius": 12.5}, "inclusion": false,
                     "version": 1}],
        "breachReturn": [lat, lon, alt_m]
      },
      "rallyPoints": {"points": [[lat, lon, alt_m], ...], "version": 2}
    }

Positions are ``[lat, lon]``, latitude first, unlike GeoJSON (a position that looks written
the other way round is said to). Keys this reader does not use are ignored (QGroundControl
and its forks add some, such as ``fenceAction``).

**geoFence version 1**, which QGroundControl wrote until its fences had several zones
(``GeoFenceController::save``: ``"version": 1``, an optional ``breachReturn`` ``[lat, lon]``,
and ``QGCMapPolygon::saveToJson``'s ``"polygon"``: the one polygon of ``[lat, lon]`` pairs
the vehicle stays inside)::

    "geoFence": {"version": 1, "breachReturn": [lat, lon], "polygon": [[lat, lon], ...]}

is read as that one inclusion polygon (current QGroundControl drops such a fence without a
word: ``GeoFenceController::load`` returns early for version 1).

The mission gives the map its endpoints: the start is ``plannedHomePosition`` (where the
vehicle is expected to be), the goal the last mission item with a position, that is, the
last ``SimpleItem`` whose command is a navigation command with a place
(:data:`NAV_POSITION_COMMANDS`: ``NAV_WAYPOINT``, ``NAV_SPLINE_WAYPOINT``, the loiters,
``NAV_LAND``, ``NAV_TAKEOFF``) in a global frame (0, 3, 5, 6, 10, 11), whose latitude and
longitude (``params[4]``, ``params[5]``, degrees) are neither ``null`` nor both 0 (MAVLink's
"here"). The map's ``start_source`` and ``goal_source`` say so; the waypoints before the goal
are not route points, and the goal's source says how to visit them all (``--visit`` the same
file: :mod:`rover_nfs.mission.visit_file` reads every one as a goal). Complex items
(surveys, corridor scans) hold no position of their own and are skipped; one after the goal
is mentioned in the map's ``notes``.

The zones become the map by the one rule of fences
(:func:`rover_nfs.maps.fence_map.fence_to_map`): exclusion polygons are obstacles
``exclusion-polygon-N``, exclusion circles circle obstacles ``exclusion-circle-N``, the
inclusion zones the boundary (one inclusion circle stays ``boundary_circle``; several zones
make their intersection, as ArduPilot keeps the vehicle inside all of them, and a note says
so), the breach return and the rally points notes. Errors name the JSON field of the zone
(``geoFence.polygons[1].polygon[3]``). Circles get ``circle_sides`` sides (16 by default).
The local origin is ``mission.plannedHomePosition`` when the plan has one, else the centre of
the zones' bounding box (vertices and circle centres) at altitude 0; the map's
``origin_source`` says which.

:func:`dump_qgc_plan_geofence` writes a whole, minimal plan that QGroundControl loads: an
empty ArduPilot rover mission whose planned home is the map origin, the boundary as the
inclusion polygon and every obstacle as an exclusion polygon, and no rally points. Start,
goal and obstacle ids have no place in a geofence and are not written (read back, such a
plan starts at its home, the origin, and has no goal).

No I/O here; :mod:`rover_nfs.maps.io` reads and writes the files.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from shapely.geometry import Polygon

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.fence_map import (
    CircleZone,
    FencePoint,
    FenceZones,
    Place,
    PolygonZone,
    RallyPoints,
    ZoneKind,
    fence_to_map,
)
from rover_nfs.maps.geojson import (
    MAX_DISTANCE_FROM_ORIGIN_M,
    LatLon,
    check_position,
    from_local_points,
    to_local_points,
)
from rover_nfs.maps.inflated import PLAN_KEY, with_plan_mark
from rover_nfs.maps.local_json import (
    check_lat_deg,
    check_list,
    check_lon_deg,
    check_number,
    check_object,
    join_path,
    json_type_name,
    polygon_points,
)
from rover_nfs.maps.model import (
    CIRCLE_POLYGON_SIDES,
    Circle,
    Map,
    Point,
    circle_polygon,
)

__all__ = [
    "CIRCLE_POLYGON_SIDES",
    "NAV_POSITION_COMMANDS",
    "circle_polygon",
    "dump_qgc_plan_geofence",
    "parse_qgc_plan",
]

#: MAV_CMD navigation commands whose ``params[4]`` and ``params[5]`` are a latitude and a
#: longitude: the mission items that can be a route's goal.
NAV_POSITION_COMMANDS = {
    16: "NAV_WAYPOINT",
    17: "NAV_LOITER_UNLIM",
    18: "NAV_LOITER_TURNS",
    19: "NAV_LOITER_TIME",
    21: "NAV_LAND",
    22: "NAV_TAKEOFF",
    31: "NAV_LOITER_TO_ALT",
    82: "NAV_SPLINE_WAYPOINT",
}

#: MAV_FRAMEs in which x and y are latitude and longitude (GLOBAL, GLOBAL_RELATIVE_ALT,
#: GLOBAL_TERRAIN_ALT and their _INT twins); in the others they are metres or unused.
_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})

# MAVLink enum values written into the mission, so that QGroundControl opens the plan for an
# ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA) ground rover (MAV_TYPE_GROUND_ROVER).
_MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_MAV_TYPE_GROUND_ROVER = 10


class _Zone:
    """One fence zone read from the file, still in latitude/longitude."""

    def __init__(self, path: str, inclusion: bool, positions: list[LatLon], paths: list[str],
                 radius_m: float | None = None) -> None:
        self.path = path
        self.inclusion = inclusion
        self.positions = positions  # polygon vertices, or the circle centre alone
        self.paths = paths
        self.radius_m = radius_m


def _check_inclusion(entry: dict[str, Any], path: str) -> bool:
    inclusion = entry["inclusion"]
    if not isinstance(inclusion, bool):
        raise MapError(f"expected true or false, not {json_type_name(inclusion)}",
                       field=join_path(path, "inclusion"), value=inclusion)
    return inclusion


def _parse_polygon_zone(value: object, path: str) -> _Zone:
    entry = check_object(value, path, required=("polygon", "inclusion"), allow_unknown=True)
    vertices_path = join_path(path, "polygon")
    positions, paths = [], []
    for i, raw in enumerate(check_list(entry["polygon"], vertices_path)):
        point_path = join_path(vertices_path, i)
        lat_deg, lon_deg, _alt_m = check_position(raw, point_path, lat_first=True)
        positions.append((lat_deg, lon_deg))
        paths.append(point_path)
    return _Zone(vertices_path, _check_inclusion(entry, path), positions, paths)


def _parse_circle_zone(value: object, path: str) -> _Zone:
    entry = check_object(value, path, required=("circle", "inclusion"), allow_unknown=True)
    circle_path = join_path(path, "circle")
    circle = check_object(entry["circle"], circle_path, required=("center", "radius"),
                          allow_unknown=True)
    center_path = join_path(circle_path, "center")
    lat_deg, lon_deg, _alt_m = check_position(circle["center"], center_path, lat_first=True)
    radius_path = join_path(circle_path, "radius")
    radius_m = check_number(circle["radius"], radius_path)
    if radius_m <= 0.0:
        raise MapError("circle radius must be > 0 m", field=radius_path, value=circle["radius"])
    if radius_m > MAX_DISTANCE_FROM_ORIGIN_M:
        raise MapError(f"circle radius must be at most {MAX_DISTANCE_FROM_ORIGIN_M:g} m",
                       field=radius_path, value=circle["radius"])
    return _Zone(circle_path, _check_inclusion(entry, path), [(lat_deg, lon_deg)],
                 [center_path], radius_m)


class _Waypoint:
    """The mission item that becomes the goal, still in latitude/longitude."""

    def __init__(self, path: str, position: LatLon, count: int) -> None:
        self.path = path
        self.position = position
        self.count = count  # mission items with a position, this one included


def _check_whole_number(value: object, path: str) -> int:
    number = check_number(value, path)
    if not number.is_integer():
        raise MapError("expected a whole number", field=path, value=value)
    return int(number)


def _last_waypoint(mission: dict[str, Any]) -> tuple[_Waypoint | None, list[str]]:
    """The last mission item with a position (see the module docstring), and notes."""
    raw_items = mission.get("items")
    if raw_items is None:
        return None, []
    last: _Waypoint | None = None
    count = 0
    complex_after: list[str] = []  # complex items after the last positioned item so far
    for i, raw in enumerate(check_list(raw_items, "mission.items")):
        path = f"mission.items[{i}]"
        item = check_object(raw, path, required=("type",), allow_unknown=True)
        if item["type"] != "SimpleItem":
            kind = item.get("complexItemType")
            complex_after.append(f"{path} ({kind})" if isinstance(kind, str) else path)
            continue
        check_object(item, path, required=("command", "frame", "params"), allow_unknown=True)
        command = _check_whole_number(item["command"], join_path(path, "command"))
        frame = _check_whole_number(item["frame"], join_path(path, "frame"))
        if command not in NAV_POSITION_COMMANDS or frame not in _GLOBAL_FRAMES:
            continue
        params_path = join_path(path, "params")
        params = check_list(item["params"], params_path)
        if len(params) != 7:
            raise MapError("expected 7 params (param1..4, latitude, longitude, altitude)",
                           field=params_path, value=len(params))
        if params[4] is None or params[5] is None:  # QGroundControl writes NaN as null
            continue
        lat_deg = check_lat_deg(params[4], join_path(params_path, 4))
        lon_deg = check_lon_deg(params[5], join_path(params_path, 5))
        if lat_deg == 0.0 and lon_deg == 0.0:
            continue  # MAVLink's "where the vehicle is": no place of its own
        count += 1
        last = _Waypoint(params_path, (lat_deg, lon_deg), count)
        complex_after = []
    if not complex_after:
        return last, []
    if last is None:
        return None, [f"{', '.join(complex_after)}: complex mission items are not read, so the "
                      "mission gives no goal"]
    return last, [f"{', '.join(complex_after)}: complex mission items (after the goal) are not "
                  "read; the goal is the last simple waypoint"]


def parse_qgc_plan(
    data: object, *, source: str | None = None, circle_sides: int = CIRCLE_POLYGON_SIDES
) -> Map:
    """A :class:`Map` from the geofence of a decoded QGroundControl plan (see module docstring).

    Parameters
    ----------
    data
        The decoded JSON of a ``.plan`` file.
    source
        File name put into errors; ``None`` for in-memory data.
    circle_sides
        Sides of the polygons that stand for fence circles.

    Raises
    ------
    MapError
        For a bad plan, and for one with neither a geofence nor a planned home position.
    """
    if circle_sides < 3:
        raise ValueError(f"circle_sides must be at least 3, got {circle_sides}")
    try:
        return _parse(data, circle_sides)
    except MapError as err:
        raise err.with_source(source) if source else err from None


def _parse(data: object, circle_sides: int) -> Map:
    top = check_object(data, "", required=("fileType",), allow_unknown=True)
    if top["fileType"] != "Plan":
        raise MapError('a QGroundControl plan has "fileType": "Plan"', field="fileType",
                       value=top["fileType"])
    if "version" in top and top["version"] != 1:
        raise MapError("only plan file version 1 is supported", field="version",
                       value=top["version"])

    home: tuple[float, float, float] | None = None
    goal: _Waypoint | None = None
    notes: list[str] = []
    if top.get("mission") is not None:
        mission = check_object(top["mission"], "mission", allow_unknown=True)
        if mission.get("plannedHomePosition") is not None:
            home = check_position(mission["plannedHomePosition"], "mission.plannedHomePosition",
                                  lat_first=True, label="the planned home")
        goal, notes = _last_waypoint(mission)

    zones, breach_return = _parse_geofence(top.get("geoFence"))
    if not zones and home is None:
        raise MapError("the plan has neither geofence zones nor a planned home position, "
                       "so there is no map in it", field="geoFence")
    polygon_zones = [z for z in zones if z.radius_m is None]
    circle_zones = [z for z in zones if z.radius_m is not None]
    fence = FenceZones(
        tuple(PolygonZone(tuple(z.positions), z.inclusion) for z in polygon_zones),
        tuple(CircleZone(z.positions[0], float(z.radius_m or 0.0), z.inclusion)
              for z in circle_zones),
        breach_return,
    )

    def source_names(kind: ZoneKind, index: int, vertex: int | None) -> Place:
        zone = (polygon_zones if kind == "polygon" else circle_zones)[index]
        return Place(zone.path if vertex is None else zone.paths[vertex])

    origin = None if home is None else GeoOrigin(*home)
    m = fence_to_map(fence, origin=origin, rally=_rally(top.get("rallyPoints")),
                     source_names=source_names, circle_sides=circle_sides,
                     origin_source=None if home is None else "mission.plannedHomePosition")
    assert m.origin is not None and m.origin_source is not None
    frame = LocalFrame(m.origin)

    # Home is the origin when there is one, so the start is local (0, 0) exactly.
    start = (0.0, 0.0) if home is not None else None
    goal_point: Point | None = None
    goal_source = None
    if goal is not None:
        (goal_point,) = to_local_points(frame, [goal.position], [goal.path],
                                        origin_note=f"the origin is {m.origin_source}",
                                        lat_first=True)
        item_path = goal.path.removesuffix(".params")
        goal_source = (f"{item_path}, the last of {goal.count} mission waypoints; the route "
                       "does not visit the others; --visit with this file visits them all"
                       if goal.count > 1
                       else f"{item_path}, the mission's waypoint")
    located = m.with_endpoints(start, goal_point, goal_source=goal_source,
                               start_source="mission.plannedHomePosition")
    # Zones rover-nfs wrote already grown by the clearance are not grown again.
    return with_plan_mark(replace(located, notes=(*m.notes, *notes)), top.get("geoFence"))


def _parse_geofence(value: object) -> tuple[list[_Zone], FencePoint | None]:
    """The zones of the plan's ``geoFence`` and its breach return point: version 2 (polygons
    and circles), or version 1, which older QGroundControl wrote (see the module docstring)."""
    if value is None:
        return [], None
    fence = check_object(value, "geoFence", allow_unknown=True)
    version = fence.get("version")
    breach_return = None
    if fence.get("breachReturn") is not None:
        lat_deg, lon_deg, _alt_m = check_position(fence["breachReturn"], "geoFence.breachReturn",
                                                  lat_first=True, label="the breach return")
        breach_return = FencePoint(lat_deg, lon_deg)
    zones: list[_Zone] = []
    if version == 1:
        if fence.get("polygon") is not None:  # one inclusion polygon (or none drawn)
            zone = _parse_polygon_zone({"polygon": fence["polygon"], "inclusion": True},
                                       "geoFence")
            zones.extend([zone] if zone.positions else [])
        return zones, breach_return
    if version != 2:
        raise MapError("only geoFence versions 1 and 2 are known", field="geoFence.version",
                       value=version)
    raw_polygons = fence.get("polygons")
    for i, raw in enumerate([] if raw_polygons is None
                            else check_list(raw_polygons, "geoFence.polygons")):
        zones.append(_parse_polygon_zone(raw, f"geoFence.polygons[{i}]"))
    raw_circles = fence.get("circles")
    for i, raw in enumerate([] if raw_circles is None
                            else check_list(raw_circles, "geoFence.circles")):
        zones.append(_parse_circle_zone(raw, f"geoFence.circles[{i}]"))
    return zones, breach_return


def _rally(value: object) -> RallyPoints | None:
    """The plan's rally points (``rallyPoints.points``: ``[lat, lon, alt]`` each), for notes."""
    if not isinstance(value, dict) or value.get("points") is None:
        return None
    points = []
    for i, raw in enumerate(check_list(value["points"], "rallyPoints.points")):
        lat_deg, lon_deg, _alt_m = check_position(raw, f"rallyPoints.points[{i}]",
                                                  lat_first=True, label="a rally point")
        points.append(FencePoint(lat_deg, lon_deg))
    return RallyPoints(tuple(points)) if points else None


def _fence_polygon(frame: LocalFrame, polygon: Polygon, path: str, inclusion: bool
                   ) -> dict[str, Any]:
    points = [(x, y) for x, y in polygon_points(polygon, path)]
    # The plan format documents clockwise vertices; the model keeps counter-clockwise ones.
    latlons = from_local_points(frame, points[::-1])
    return {
        "inclusion": inclusion,
        "polygon": [[lat_deg, lon_deg] for lat_deg, lon_deg in latlons],
        "version": 1,
    }


def _fence_circle(frame: LocalFrame, circle: Circle, inclusion: bool) -> dict[str, Any]:
    ((lat_deg, lon_deg),) = from_local_points(frame, [circle.center])
    return {"circle": {"center": [lat_deg, lon_deg], "radius": circle.radius_m},
            "inclusion": inclusion, "version": 1}


def dump_qgc_plan_geofence(map: Map) -> dict[str, Any]:
    """``map`` as a whole JSON-ready ``.plan``: an empty mission plus the map as a geofence.

    The boundary becomes the inclusion polygon and each obstacle an exclusion polygon (a
    circle, boundary or obstacle, a circle zone); the planned home position is the map
    origin. Start, goal and obstacle ids are not written.

    Raises
    ------
    MapError
        If the map has no origin.
    """
    if map.origin is None:
        raise MapError("a map without an origin cannot be written as a .plan "
                       "(set origin to the geographic point of local (0, 0))", field="origin")
    frame = LocalFrame(map.origin)
    polygons: list[dict[str, Any]] = []
    circles: list[dict[str, Any]] = []
    if map.boundary_circle is not None:
        circles.append(_fence_circle(frame, map.boundary_circle, inclusion=True))
    elif map.boundary is not None:
        polygons.append(_fence_polygon(frame, map.boundary, "boundary", inclusion=True))
    for i, obs in enumerate(map.obstacles):
        if obs.circle is not None:
            circles.append(_fence_circle(frame, obs.circle, inclusion=False))
        else:
            polygons.append(_fence_polygon(frame, obs.polygon, f"obstacles[{i}]",
                                           inclusion=False))
    o = map.origin
    geofence: dict[str, Any] = {"circles": circles, "polygons": polygons, "version": 2}
    held = {obs.inflated_m for obs in map.obstacles}
    if len(held) == 1 and held != {0.0}:  # the mark is the fence's: one value for every zone
        geofence[PLAN_KEY] = held.pop()
    return {
        "fileType": "Plan",
        "geoFence": geofence,
        "groundStation": "QGroundControl",
        "mission": {
            "firmwareType": _MAV_AUTOPILOT_ARDUPILOTMEGA,
            "items": [],
            "plannedHomePosition": [o.lat_deg, o.lon_deg, o.alt_m],
            "vehicleType": _MAV_TYPE_GROUND_ROVER,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
