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
                     "version": 1}]
      },
      "rallyPoints": {...}
    }

Positions are ``[lat, lon]``, latitude first, unlike GeoJSON (a position that looks written
the other way round is said to). Rally points are ignored, as are keys this reader does not use
(QGroundControl and its forks add some, such as ``fenceAction`` or ``breachReturn``).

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

How fences become a map, conservatively (the route may only lose room, never gain it):

* an exclusion polygon becomes an obstacle ``exclusion-polygon-N``;
* an exclusion circle becomes an obstacle ``exclusion-circle-N`` that keeps the circle
  (:attr:`Obstacle.circle <rover_nfs.maps.model.Obstacle.circle>`) and is planned around as
  a regular polygon *circumscribing* it (its edges touch the circle from outside), so all of
  the circle is kept out;
* the inclusion zone (polygon, or circle kept as the map's ``boundary_circle`` and planned
  within as an *inscribed* regular polygon, which lies inside the circle) becomes the
  boundary. More than one inclusion zone is an error:
  ArduPilot keeps the vehicle inside all of them, and a map has one boundary; merge them.

N counts exclusion polygons (or circles) from 1 in file order. Circles get
``circle_sides`` sides (16 by default). The local origin is ``mission.plannedHomePosition``
when the plan has one, else the centre of the fence's bounding box (vertices and circle
centres) at altitude 0; the map's ``origin_source`` says which.

:func:`dump_qgc_plan_geofence` writes a whole, minimal plan that QGroundControl loads: an
empty ArduPilot rover mission whose planned home is the map origin, the boundary as the
inclusion polygon and every obstacle as an exclusion polygon, and no rally points. Start,
goal and obstacle ids have no place in a geofence and are not written (read back, such a
plan starts at its home, the origin, and has no goal).

No I/O here; :mod:`rover_nfs.maps.io` reads and writes the files.
"""

from __future__ import annotations

from typing import Any

from shapely.geometry import Polygon

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.geojson import (
    MAX_DISTANCE_FROM_ORIGIN_M,
    LatLon,
    bounding_box_centre,
    check_not_collinear,
    check_position,
    from_local_points,
    to_local_points,
)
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
    Obstacle,
    Point,
    circle_polygon,
    make_polygon,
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

    zones: list[_Zone] = []
    if top.get("geoFence") is not None:
        fence = check_object(top["geoFence"], "geoFence", allow_unknown=True)
        version = fence.get("version")
        if version != 2:
            # QGroundControl itself skips older fences without a word; do not lose them silently.
            raise MapError("only geoFence version 2 is supported (re-save the plan with a "
                           "current QGroundControl)", field="geoFence.version", value=version)
        raw_polygons = fence.get("polygons")
        for i, raw in enumerate([] if raw_polygons is None
                                else check_list(raw_polygons, "geoFence.polygons")):
            zones.append(_parse_polygon_zone(raw, f"geoFence.polygons[{i}]"))
        raw_circles = fence.get("circles")
        for i, raw in enumerate([] if raw_circles is None
                                else check_list(raw_circles, "geoFence.circles")):
            zones.append(_parse_circle_zone(raw, f"geoFence.circles[{i}]"))

    if home is not None:
        origin = GeoOrigin(*home)
        origin_source = "mission.plannedHomePosition"
    elif zones:
        origin_source = "the centre of the geofence's bounding box, at altitude 0"
        lat_deg, lon_deg = bounding_box_centre([p for zone in zones for p in zone.positions])
        origin = GeoOrigin(lat_deg, lon_deg, 0.0)
    else:
        raise MapError("the plan has neither geofence zones nor a planned home position, "
                       "so there is no map in it", field="geoFence")
    origin_note = f"the origin is {origin_source}"
    frame = LocalFrame(origin)

    inclusions = [zone for zone in zones if zone.inclusion]
    if len(inclusions) > 1:
        raise MapError(
            f"{len(inclusions)} inclusion zones ({', '.join(z.path for z in inclusions)}); "
            "a map has one boundary, so merge them into one inclusion polygon",
            field=inclusions[1].path)

    boundary: Polygon | None = None
    boundary_circle: Circle | None = None
    obstacles: list[Obstacle] = []
    counts = {"polygon": 0, "circle": 0}
    for zone in zones:
        points = to_local_points(frame, zone.positions, zone.paths, origin_note=origin_note,
                                 lat_first=True)
        if zone.radius_m is not None:
            circle = Circle(points[0], zone.radius_m)
            if zone.inclusion:
                # Stay within the inscribed polygon: all of it lies inside the circle.
                boundary_circle = circle
                boundary = circle.polygon(circumscribe=False, sides=circle_sides)
            else:
                # Keep out of the circumscribed polygon: all of the circle lies inside it.
                counts["circle"] += 1
                obstacles.append(Obstacle.of_circle(f"exclusion-circle-{counts['circle']}",
                                                    circle, sides=circle_sides))
            continue
        check_not_collinear(zone.positions, zone.path)
        polygon = make_polygon(points, zone.path)
        if zone.inclusion:
            boundary = polygon
        else:
            counts["polygon"] += 1
            obstacles.append(Obstacle(f"exclusion-polygon-{counts['polygon']}", polygon))

    # Home is the origin when there is one, so the start is local (0, 0) exactly.
    start = (0.0, 0.0) if home is not None else None
    goal_point: Point | None = None
    goal_source = None
    if goal is not None:
        (goal_point,) = to_local_points(frame, [goal.position], [goal.path],
                                        origin_note=origin_note, lat_first=True)
        item_path = goal.path.removesuffix(".params")
        goal_source = (f"{item_path}, the last of {goal.count} mission waypoints; the route "
                       "does not visit the others; --visit with this file visits them all"
                       if goal.count > 1
                       else f"{item_path}, the mission's waypoint")
    return Map.create(obstacles, boundary=boundary, boundary_circle=boundary_circle,
                      origin=origin, start=start, goal=goal_point, origin_source=origin_source,
                      start_source="mission.plannedHomePosition" if start is not None else None,
                      goal_source=goal_source, notes=notes)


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
    return {
        "fileType": "Plan",
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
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
