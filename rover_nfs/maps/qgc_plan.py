"""The geofence of a QGroundControl ``.plan`` file, read as a map and written as a minimal plan.

A ``.plan`` is JSON (QGroundControl "Plan File Format"). The parts read here::

    {
      "fileType": "Plan",
      "version": 1,
      "mission": {"plannedHomePosition": [lat, lon, alt_m], ...},
      "geoFence": {
        "version": 2,
        "polygons": [{"inclusion": false, "polygon": [[lat, lon], ...], "version": 1}],
        "circles": [{"circle": {"center": [lat, lon], "radius": 12.5}, "inclusion": false,
                     "version": 1}]
      },
      "rallyPoints": {...}
    }

Positions are ``[lat, lon]``, latitude first, unlike GeoJSON. Mission items and rally points
are ignored, as are keys this reader does not use (QGroundControl and its forks add some, such
as ``fenceAction`` or ``breachReturn``).

How fences become a map, conservatively (the route may only lose room, never gain it):

* an exclusion polygon becomes an obstacle ``exclusion-polygon-N``;
* an exclusion circle becomes an obstacle ``exclusion-circle-N``: a regular polygon
  *circumscribing* the circle (its edges touch the circle from outside), so all of the
  circle is kept out;
* the inclusion zone (polygon, or circle turned into an *inscribed* regular polygon, which
  lies inside the circle) becomes the boundary. More than one inclusion zone is an error:
  ArduPilot keeps the vehicle inside all of them, and a map has one boundary; merge them.

N counts exclusion polygons (or circles) from 1 in file order. Circles get
``circle_sides`` sides (16 by default). The local origin is ``mission.plannedHomePosition``
when the plan has one, else the centre of the fence's bounding box (vertices and circle
centres) at altitude 0.

:func:`dump_qgc_plan_geofence` writes a whole, minimal plan that QGroundControl loads: an
empty ArduPilot rover mission whose planned home is the map origin, the boundary as the
inclusion polygon and every obstacle as an exclusion polygon, and no rally points. Start,
goal and obstacle ids have no place in a geofence and are not written.

No I/O here; :mod:`rover_nfs.maps.io` reads and writes the files.
"""

from __future__ import annotations

import math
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
    check_list,
    check_number,
    check_object,
    join_path,
    json_type_name,
    polygon_points,
)
from rover_nfs.maps.model import Map, Obstacle, Point, make_polygon

__all__ = [
    "CIRCLE_POLYGON_SIDES",
    "circle_polygon",
    "dump_qgc_plan_geofence",
    "parse_qgc_plan",
]

CIRCLE_POLYGON_SIDES = 16
"""Sides of the regular polygon that stands for a fence circle: the circumscribed 16-gon is at
most 2 % wider than its circle, and 16 vertices keep the visibility graph small."""

# MAVLink enum values written into the mission, so that QGroundControl opens the plan for an
# ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA) ground rover (MAV_TYPE_GROUND_ROVER).
_MAV_AUTOPILOT_ARDUPILOTMEGA = 3
_MAV_TYPE_GROUND_ROVER = 10


def circle_polygon(
    center: Point, radius_m: float, *, sides: int = CIRCLE_POLYGON_SIDES, circumscribe: bool
) -> list[Point]:
    """A regular polygon (counter-clockwise) standing for a circle in local metres.

    Parameters
    ----------
    center
        The circle's centre ``(x_east_m, y_north_m)``.
    radius_m
        The circle's radius.
    sides
        Number of sides, at least 3.
    circumscribe
        True: the polygon contains the circle (its edges are tangent to it; vertices at
        ``radius_m / cos(pi / sides)``), for zones to keep out of. False: the polygon is
        inscribed (vertices on the circle), for zones to stay inside.

    >>> square = circle_polygon((0.0, 0.0), 1.0, sides=4, circumscribe=True)
    >>> [tuple(round(c, 9) for c in p) for p in square]
    [(1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0)]
    """
    if sides < 3:
        raise ValueError(f"a circle polygon needs at least 3 sides, got {sides}")
    step_rad = 2.0 * math.pi / sides
    vertex_radius_m = radius_m / math.cos(step_rad / 2.0) if circumscribe else radius_m
    cx, cy = center
    # Vertices half a step off the x axis, so that a square comes out axis-aligned.
    return [
        (cx + vertex_radius_m * math.cos((k - 0.5) * step_rad),
         cy + vertex_radius_m * math.sin((k - 0.5) * step_rad))
        for k in range(sides)
    ]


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
    if top.get("mission") is not None:
        mission = check_object(top["mission"], "mission", allow_unknown=True)
        if mission.get("plannedHomePosition") is not None:
            home = check_position(mission["plannedHomePosition"], "mission.plannedHomePosition",
                                  lat_first=True)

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
        origin_note = "the origin is mission.plannedHomePosition"
    elif zones:
        origin_note = "the origin is the centre of the fence"
        lat_deg, lon_deg = bounding_box_centre([p for zone in zones for p in zone.positions])
        origin = GeoOrigin(lat_deg, lon_deg, 0.0)
    else:
        raise MapError("the plan has neither geofence zones nor a planned home position, "
                       "so there is no map in it", field="geoFence")
    frame = LocalFrame(origin)

    inclusions = [zone for zone in zones if zone.inclusion]
    if len(inclusions) > 1:
        raise MapError(
            f"{len(inclusions)} inclusion zones ({', '.join(z.path for z in inclusions)}); "
            "a map has one boundary, so merge them into one inclusion polygon",
            field=inclusions[1].path)

    boundary: Polygon | None = None
    obstacles: list[Obstacle] = []
    counts = {"polygon": 0, "circle": 0}
    for zone in zones:
        points = to_local_points(frame, zone.positions, zone.paths, origin_note=origin_note)
        if zone.radius_m is not None:
            kind = "circle"
            # Keep out of all of an exclusion circle; stay within an inclusion circle.
            points = circle_polygon(points[0], zone.radius_m, sides=circle_sides,
                                    circumscribe=not zone.inclusion)
        else:
            kind = "polygon"
            check_not_collinear(zone.positions, zone.path)
        polygon = make_polygon(points, zone.path)
        if zone.inclusion:
            boundary = polygon
        else:
            counts[kind] += 1
            obstacles.append(Obstacle(f"exclusion-{kind}-{counts[kind]}", polygon))
    return Map.create(obstacles, boundary=boundary, origin=origin)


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


def dump_qgc_plan_geofence(map: Map) -> dict[str, Any]:
    """``map`` as a whole JSON-ready ``.plan``: an empty mission plus the map as a geofence.

    The boundary becomes the inclusion polygon and each obstacle an exclusion polygon; the
    planned home position is the map origin. Start, goal and obstacle ids are not written.

    Raises
    ------
    MapError
        If the map has no origin.
    """
    if map.origin is None:
        raise MapError("a map without an origin cannot be written as a .plan "
                       "(set origin to the geographic point of local (0, 0))", field="origin")
    frame = LocalFrame(map.origin)
    polygons = []
    if map.boundary is not None:
        polygons.append(_fence_polygon(frame, map.boundary, "boundary", inclusion=True))
    polygons.extend(
        _fence_polygon(frame, obs.polygon, f"obstacles[{i}]", inclusion=False)
        for i, obs in enumerate(map.obstacles)
    )
    o = map.origin
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": polygons, "version": 2},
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
