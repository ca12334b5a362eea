"""Fence zones as a map: the one rule every fence source goes by.

A fence (ArduPilot's, as MAVLink mission type 1 carries it) is a set of zones in latitude and
longitude: inclusion and exclusion polygons, inclusion and exclusion circles, and perhaps a
return point; a vehicle may hold rally points beside it. :func:`fence_to_map` turns them into
a :class:`~rover_nfs.maps.model.Map`, and every source of fences goes through it: the
``.plan`` reader (:mod:`rover_nfs.maps.qgc_plan`), polyfence files
(:mod:`rover_nfs.maps.polyfence`) and the fence downloaded from a vehicle
(:class:`rover_nfs.mission.fence.Fence` and :class:`~rover_nfs.mission.fence.Rally` are
taken as they are). The rule, conservative (the route may only lose room, never gain it):

* an **exclusion polygon** is an obstacle named after the zone (``FencePolygon.name``, when the
  source has one; a name given twice is told apart in order, ``pole``, ``pole (2)``), else
  ``exclusion-polygon-N``;
* an **exclusion circle** is a circle obstacle
  (:meth:`Obstacle.of_circle <rover_nfs.maps.model.Obstacle.of_circle>`: planned around as
  the regular polygon that circumscribes it), named after the zone, else
  ``exclusion-circle-N``; N counts the zones of each kind from 1 in the fence's order;
* the **inclusion zones** are the boundary. One inclusion circle alone stays a circle
  (:attr:`Map.boundary_circle <rover_nfs.maps.model.Map.boundary_circle>`). Several
  inclusion zones: ArduPilot keeps the vehicle inside *all* of them
  (``AC_PolyFence_loader::breached``: outside any one is a breach), unless ``FENCE_OPTIONS``
  bit 1 (``INCLUSION_UNION``) is set, and then inside *any* of them: the boundary is their
  intersection (``inclusion_union=False``) or their union (``True``), a circle among them
  taken as its inscribed polygon (which lies inside it). A note says so. An intersection that
  is empty or in pieces, or a union in pieces, is an error naming the zones: a map has one
  boundary. A hole in a union (ground no zone covers) is an obstacle ``inclusion-gap-N``;
* the **return point** and the **rally points** are no obstacles (a rover may drive over
  them): the map's notes give their positions in latitude/longitude, so that ``map check``
  and ``plan`` show them;
* the **origin** is the one given (a vehicle's home, a plan's planned home), else the centre
  of the bounding box of the zones (polygon vertices and circle centres) at altitude 0; the
  map's ``origin_source`` says which.

Zones are read as they are, not inflated or shrunk: whoever plans keeps the clearance from
them. Every point must lie within
:data:`~rover_nfs.maps.geojson.MAX_DISTANCE_FROM_ORIGIN_M` of the origin, every polygon be
simple with an area. Errors are :class:`~rover_nfs.errors.MapError` naming the zone where
the source put it (``source_names``: a ``.plan``'s JSON field, a file's line), positions in
latitude/longitude.

The fence types are described by what is read of them (:class:`FenceLike`,
:class:`RallyLike`), so that this layer needs nothing of the mission layer; readers of files
build :class:`FenceZones`. Pure: no I/O; all vertices are projected in one call, and the
polygons built at once when they are plainly good, so a file of thousands of zones loads as
fast as any map.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.geojson import (
    LatLon,
    _in_degrees,
    bounding_box_centre,
    check_not_collinear,
    latlon_text,
    local_polygons_or_none,
    to_local_points,
)
from rover_nfs.maps.model import (
    CIRCLE_POLYGON_SIDES,
    Circle,
    Map,
    Obstacle,
    Point,
    make_polygon,
)

__all__ = [
    "CircleZone",
    "FenceLike",
    "FencePoint",
    "FenceZones",
    "Place",
    "PolygonZone",
    "RallyLike",
    "RallyPoints",
    "SourceNames",
    "ZoneKind",
    "default_source_names",
    "fence_to_map",
]


class _PolygonLike(Protocol):
    @property
    def vertices(self) -> Sequence[LatLon]: ...
    @property
    def inclusion(self) -> bool: ...
    @property
    def name(self) -> str | None: ...


class _CircleLike(Protocol):
    @property
    def center(self) -> LatLon: ...
    @property
    def radius_m(self) -> float: ...
    @property
    def inclusion(self) -> bool: ...
    @property
    def name(self) -> str | None: ...


class _PointLike(Protocol):
    @property
    def lat_deg(self) -> float: ...
    @property
    def lon_deg(self) -> float: ...


class FenceLike(Protocol):
    """What :func:`fence_to_map` reads of a fence: :class:`rover_nfs.mission.fence.Fence` and
    :class:`FenceZones` are such (polygons of ``(lat_deg, lon_deg)`` vertices, circles, a
    return point)."""

    @property
    def polygons(self) -> Sequence[_PolygonLike]: ...
    @property
    def circles(self) -> Sequence[_CircleLike]: ...
    @property
    def return_point(self) -> _PointLike | None: ...


class RallyLike(Protocol):
    """What :func:`fence_to_map` reads of rally points (:class:`rover_nfs.mission.fence.Rally`)."""

    @property
    def points(self) -> Sequence[_PointLike]: ...


@dataclass(frozen=True, slots=True)
class PolygonZone:
    """A fence polygon as a file gives it: ``(lat_deg, lon_deg)`` vertices, not closed."""

    vertices: tuple[LatLon, ...]
    inclusion: bool
    name: str | None = None


@dataclass(frozen=True, slots=True)
class CircleZone:
    """A fence circle as a file gives it: centre ``(lat_deg, lon_deg)`` and radius."""

    center: LatLon
    radius_m: float
    inclusion: bool
    name: str | None = None


@dataclass(frozen=True, slots=True)
class FencePoint:
    """A position of a fence file that is no zone: its return point, a rally point."""

    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, slots=True)
class FenceZones:
    """A fence as a file gives it, for :func:`fence_to_map` (the mission layer's ``Fence``
    checks more, for uploads; a reader checks what it reads and names it)."""

    polygons: tuple[PolygonZone, ...] = ()
    circles: tuple[CircleZone, ...] = ()
    return_point: FencePoint | None = None


@dataclass(frozen=True, slots=True)
class RallyPoints:
    """Rally points as a file gives them."""

    points: tuple[FencePoint, ...] = ()


@dataclass(frozen=True, slots=True)
class Place:
    """Where a source holds a zone, or one vertex of it: a field path, a line, or both."""

    field: str | None = None
    line: int | None = None

    def text(self) -> str:
        """``line 4``, ``geoFence.polygons[1].polygon``, ``line 4 (field)``: for notes."""
        if self.line is None:
            return self.field or "the fence"
        return f"line {self.line}" + (f" ({self.field})" if self.field else "")


ZoneKind = Literal["polygon", "circle"]
#: ``(kind, zone index, vertex index or None) -> Place``: where the source holds a zone
#: (``fence.polygons[i]`` or ``fence.circles[i]``), or one of a polygon's vertices.
SourceNames = Callable[[ZoneKind, int, "int | None"], Place]


def default_source_names(kind: ZoneKind, index: int, vertex: int | None) -> Place:
    """Zones named as the fence's attributes: ``polygons[2].vertices[0]``, ``circles[1]``.

    >>> default_source_names("polygon", 2, 0).field, default_source_names("circle", 1, None).field
    ('polygons[2].vertices[0]', 'circles[1]')
    """
    field = f"{kind}s[{index}]"
    return Place(field if vertex is None else f"{field}.vertices[{vertex}]")


def _at(err: MapError, place: Place) -> MapError:
    """``err`` (raised with a placeholder field) located at ``place``."""
    return MapError(err.reason, field=place.field, line=place.line,
                    **({"value": err.value} if err.has_value else {}))


def _zones_text(places: Sequence[Place]) -> str:
    return ", ".join(p.text() for p in places)


def fence_to_map(
    fence: FenceLike,
    *,
    origin: GeoOrigin | None = None,
    rally: RallyLike | None = None,
    inclusion_union: bool = False,
    source_names: SourceNames = default_source_names,
    origin_source: str | None = None,
    circle_sides: int = CIRCLE_POLYGON_SIDES,
) -> Map:
    """The map of ``fence``'s zones, by the rule of the module docstring.

    Parameters
    ----------
    fence
        The zones: a :class:`rover_nfs.mission.fence.Fence` (downloaded from a vehicle, or
        decoded from mission items) or a reader's :class:`FenceZones`.
    origin
        The geographic point of local (0, 0) (the vehicle's home); ``None``: the centre of
        the zones' bounding box, at altitude 0.
    rally
        Rally points, said in the notes (no obstacles).
    inclusion_union
        ``FENCE_OPTIONS`` bit 1: several inclusion zones make one boundary as their union
        (``True``) or, as ArduPilot does by default, their intersection.
    source_names
        Where the source holds each zone, for errors and notes (:data:`SourceNames`).
    origin_source
        What ``origin`` is, for the map's ``origin_source`` (default ``given by the caller``).
    circle_sides
        Sides of the polygons that stand for circles.

    Raises
    ------
    MapError
        A fence with no zones and no origin, a point too far from the origin, a polygon that
        is not simple or has no area, inclusion zones that make no single boundary.

    >>> m = fence_to_map(FenceZones(circles=(CircleZone((52.0, 5.0), 10.0, inclusion=False),)))
    >>> m.obstacles[0].id, m.obstacles[0].circle.radius_m, m.origin_source
    ('exclusion-circle-1', 10.0, "the centre of the fence zones' bounding box, at altitude 0")
    """
    if circle_sides < 3:
        raise ValueError(f"circle_sides must be at least 3, got {circle_sides}")
    polygons, circles = list(fence.polygons), list(fence.circles)
    if origin is None:
        positions: list[LatLon] = [(float(lat), float(lon)) for p in polygons
                                   for lat, lon in p.vertices]
        positions += [(float(c.center[0]), float(c.center[1])) for c in circles]
        if not positions:
            raise MapError("the fence has no zones (and no home to place a map at), so there "
                           "is no map in it")
        lat_deg, lon_deg = bounding_box_centre(positions)
        origin = GeoOrigin(lat_deg, lon_deg, 0.0)
        origin_source = "the centre of the fence zones' bounding box, at altitude 0"
    elif origin_source is None:
        origin_source = "given by the caller"
    origin_note = f"the origin is {origin_source}"
    frame = LocalFrame(origin)

    zone_vertices = [_vertices(zone) for zone in polygons]
    built = _local_polygons(zone_vertices, frame, origin_note, source_names)
    inclusions: list[tuple[Place, Polygon, Circle | None]] = []
    obstacles: list[Obstacle] = []
    excluded = {"polygon": 0, "circle": 0}
    names = _Names()
    for i, (zone, polygon) in enumerate(zip(polygons, built, strict=True)):
        if zone.inclusion:
            inclusions.append((source_names("polygon", i, None), polygon, None))
        else:
            excluded["polygon"] += 1
            obstacles.append(Obstacle(
                names.take(zone.name, f"exclusion-polygon-{excluded['polygon']}"), polygon))
    centers = _local_centers(circles, frame, origin_note, source_names)
    for i, (disc, center) in enumerate(zip(circles, centers, strict=True)):
        place = source_names("circle", i, None)
        try:
            circle = Circle(center, disc.radius_m)
        except MapError as err:
            raise _at(err, place) from None
        if disc.inclusion:
            inclusions.append((place, circle.polygon(circumscribe=False, sides=circle_sides),
                               circle))
        else:
            excluded["circle"] += 1
            obstacles.append(Obstacle.of_circle(
                names.take(disc.name, f"exclusion-circle-{excluded['circle']}"), circle,
                sides=circle_sides))

    notes: list[str] = names.notes()
    boundary, boundary_circle = _boundary(inclusions, inclusion_union, obstacles, notes)
    if fence.return_point is not None:
        rp = fence.return_point
        notes.append(f"the fence's return point ({latlon_text(rp.lat_deg, rp.lon_deg)}) is no "
                     "obstacle; ArduPilot Rover does not use it")
    for k, point in enumerate(() if rally is None else rally.points, start=1):
        notes.append(f"rally point {k} ({latlon_text(point.lat_deg, point.lon_deg)}) is no "
                     "obstacle")
    return Map.create(obstacles, boundary=boundary, boundary_circle=boundary_circle,
                      origin=origin, origin_source=origin_source, notes=notes)


class _Names:
    """Obstacle ids from the zones' names, unique: a name given twice is told apart in the
    fence's order (``pole``, ``pole (2)``), as GeoJSON names are; no name, the default."""

    def __init__(self) -> None:
        self.taken: set[str] = set()
        self.repeated: dict[str, int] = {}
        self.last: dict[str, int] = {}  # name -> the last k of ``name (k)`` given

    def take(self, name: str | None, default: str) -> str:
        wanted = name or default
        chosen, k = wanted, self.last.get(wanted, 1)
        while chosen in self.taken:
            k += 1
            chosen = f"{wanted} ({k})"
        if chosen != wanted:
            self.last[wanted] = k
            self.repeated[wanted] = self.repeated.get(wanted, 1) + 1
        self.taken.add(chosen)
        return chosen

    def notes(self) -> list[str]:
        return [f"{count} zones are named {name!r}: read as {name!r}, {name + ' (2)'!r}"
                + (", ..." if count > 2 else "") for name, count in self.repeated.items()]


def _vertices(zone: _PolygonLike) -> list[LatLon]:
    vertices = [(float(lat), float(lon)) for lat, lon in zone.vertices]
    if len(vertices) >= 2 and vertices[0] == vertices[-1]:
        vertices.pop()  # a closing repeat is no vertex of its own
    return vertices


def _local_polygons(zone_vertices: list[list[LatLon]], frame: LocalFrame, origin_note: str,
                    source_names: SourceNames) -> list[Polygon]:
    """Every polygon zone in local metres, checked: all at once when they are plainly good
    (:func:`~rover_nfs.maps.geojson.local_polygons_or_none`, one projection for all: a file
    of thousands of zones loads as fast as any map); else zone by zone, to name what is wrong
    and where."""
    if not zone_vertices:
        return []
    counts = np.array([len(vertices) for vertices in zone_vertices], dtype=np.int64)
    flat = [v for vertices in zone_vertices for v in vertices]
    fast = local_polygons_or_none(frame, np.array(flat, dtype=np.float64).reshape(-1, 2),
                                  counts) if flat else None
    if fast is not None:
        return fast
    built = []
    for i, vertices in enumerate(zone_vertices):
        keys = [str(v) for v in range(len(vertices))]
        try:
            points = to_local_points(frame, vertices, keys, origin_note=origin_note,
                                     lat_first=True)
        except MapError as err:
            raise _at(err, source_names("polygon", i, int(str(err.field)))) from None
        try:
            check_not_collinear(vertices, "zone")
            built.append(make_polygon(points, "zone"))
        except MapError as err:
            raise _at(_in_degrees(err, frame), source_names("polygon", i, None)) from None
    return built


def _local_centers(circles: list[_CircleLike], frame: LocalFrame, origin_note: str,
                   source_names: SourceNames) -> list[Point]:
    """Every circle's centre in local metres, projected in one call."""
    keys = [str(i) for i in range(len(circles))]
    try:
        return to_local_points(frame, [(float(c.center[0]), float(c.center[1])) for c in circles],
                               keys, origin_note=origin_note, lat_first=True)
    except MapError as err:
        raise _at(err, source_names("circle", int(str(err.field)), None)) from None


def _boundary(
    inclusions: list[tuple[Place, Polygon, Circle | None]],
    union: bool,
    obstacles: list[Obstacle],
    notes: list[str],
) -> tuple[Polygon | None, Circle | None]:
    """The boundary the inclusion zones make (see the module docstring); holes of a union are
    appended to ``obstacles``, and what was decided to ``notes``."""
    if not inclusions:
        return None, None
    if len(inclusions) == 1:
        _, polygon, circle = inclusions[0]
        return polygon, circle
    places = [place for place, _, _ in inclusions]
    shapes = [polygon for _, polygon, _ in inclusions]
    how = "union" if union else "intersection"
    combined = shapely.union_all(shapes) if union else shapely.intersection_all(shapes)
    why = ("FENCE_OPTIONS bit 1 (INCLUSION_UNION): the vehicle must stay inside any of them"
           if union else "ArduPilot keeps the vehicle inside all of them")
    if combined.is_empty or combined.area <= 0.0:
        raise MapError(f"the {len(inclusions)} inclusion zones ({_zones_text(places)}) have "
                       f"no ground in common, and {why}: no place is inside the fence",
                       field=places[0].field, line=places[0].line)
    parts = list(getattr(combined, "geoms", [combined]))
    areas = [part.area for part in parts if isinstance(part, Polygon)]
    if len(areas) != 1 or not isinstance(combined, Polygon):
        raise MapError(f"the {how} of the {len(inclusions)} inclusion zones "
                       f"({_zones_text(places)}) is in {max(len(parts), 2)} pieces, and a map "
                       "has one boundary; draw the zones so that they make one",
                       field=places[0].field, line=places[0].line)
    combined = orient(combined)
    boundary = make_polygon(list(combined.exterior.coords)[:-1], "boundary")
    circles = sum(circle is not None for _, _, circle in inclusions)
    notes.append(f"the boundary is the {how} of the {len(inclusions)} inclusion zones "
                 f"({_zones_text(places)}): {why}"
                 + (f"; {'a circle' if circles == 1 else 'circles'} among them taken as "
                    "the inscribed polygon" if circles else ""))
    for k, hole in enumerate(combined.interiors, start=1):
        obstacles.append(Obstacle(f"inclusion-gap-{k}",
                                  make_polygon(list(hole.coords)[:-1], "boundary")))
    if combined.interiors:
        notes.append(f"{len(combined.interiors)} gap(s) no inclusion zone covers, read as "
                     "obstacles inclusion-gap-1, ...")
    return boundary, None
