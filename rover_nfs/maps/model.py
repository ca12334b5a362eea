"""The map model: a field boundary, static obstacles, optional start/goal and geographic origin.

Everything is in a local metric frame: x east, y north, metres from the map's origin. A map is
immutable; the file formats in this package turn text into a :class:`Map` and back, and the
planners read it. Geometry is validated here, once, so that no planner meets a polygon it
cannot use.

A map also says where its frame and endpoints came from (``origin_source``, ``start_source``,
``goal_source``: short phrases such as ``mission.plannedHomePosition`` or ``"origin" in the
file``, set by the readers) and carries what a reader wants its user told (``notes``). They
describe the file, not the field, so they take no part in comparing maps.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.geometry.polygons import convex_turn
from rover_nfs.text import short_number

__all__ = ["CIRCLE_POLYGON_SIDES", "MAX_EXTENT_M", "Circle", "Map", "Obstacle", "Point",
           "circle_polygon", "make_polygon", "make_polygons_or_none", "polygons_of_rings_or_none"]

Point = tuple[float, float]

#: Largest coordinate magnitude (metres from the origin) a map may use: far beyond any field,
#: and far below where squaring a coordinate overflows a float.
MAX_EXTENT_M = 1e7


def _check_point(value: object, field_path: str) -> Point:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise MapError("expected a point [x, y] of two numbers", field=field_path, value=value)
    x, y = float(value[0]), float(value[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise MapError("coordinates must be finite numbers", field=field_path, value=value)
    if max(abs(x), abs(y)) > MAX_EXTENT_M:
        raise MapError(f"coordinates must be within {short_number(MAX_EXTENT_M)} m of the origin",
                       field=field_path, value=value)
    return (x, y)


def make_polygon(points: object, field_path: str) -> Polygon:
    """A valid, counter-clockwise shapely polygon from a list of [x, y] points, or a MapError.

    A closing point equal to the first is accepted and dropped. Fewer than three distinct
    points, zero area and self-intersection are errors that name ``field_path``.
    """
    if not isinstance(points, (list, tuple)):
        raise MapError("expected a list of [x, y] points", field=field_path, value=points)
    coords = [_check_point(p, f"{field_path}[{i}]") for i, p in enumerate(points)]
    if len(coords) >= 2 and coords[0] == coords[-1]:
        coords = coords[:-1]
    if len(set(coords)) < 3:
        raise MapError(
            "a polygon needs at least 3 distinct points", field=field_path, value=len(set(coords))
        )
    poly = Polygon(coords)
    # All points on one line first: GEOS calls that a self-intersection, which misleads. (A
    # bow-tie's lobes cancel to zero signed area too, so test the hull, not the polygon.)
    if poly.convex_hull.area <= 0.0:
        raise MapError("polygon has zero area", field=field_path)
    if not poly.is_valid:
        raise MapError(f"polygon is not simple ({explain_validity(poly)})", field=field_path)
    return shapely.orient_polygons(poly)  # exterior counter-clockwise


def make_polygons_or_none(point_lists: Sequence[object], *,
                          max_distance_m: float = MAX_EXTENT_M) -> list[Polygon] | None:
    """:func:`make_polygon` for every list of points at once, or ``None`` when any of them is
    not plainly good (then call :func:`make_polygon` on each, which names what is wrong).

    Plainly good: lists or tuples of ``[x, y]`` pairs of ints and floats (no booleans), finite,
    each point within ``max_distance_m`` of (0, 0), at least three points once a closing point
    equal to the first is dropped, a convex hull of non-zero area, and a simple polygon. Those
    are :func:`make_polygon`'s checks, so where this gives polygons they are the polygons it
    would give. The checks run over all points in a few numpy and GEOS calls: a map of 10,000
    trees has over 100,000 points, and a Python call per point cost seconds.

    >>> [p.area for p in make_polygons_or_none([[[0, 0], [2, 0], [2, 1]], [[0, 0], [1, 0],
    ...                                         [1, 1], [0, 1], [0, 0]]])]
    [1.0, 1.0]
    >>> make_polygons_or_none([[[0, 0], [1, 1], [2, 2]]]) is None  # collinear: not plain
    True
    """
    if not point_lists:
        return []
    sequence_types = {list, tuple}
    if not set(map(type, point_lists)) <= sequence_types:
        return None
    points: list[Any] = list(itertools.chain.from_iterable(point_lists))  # type: ignore[arg-type]
    if not points or not set(map(type, points)) <= sequence_types or set(map(len, points)) != {2}:
        return None
    values = list(itertools.chain.from_iterable(points))
    # type(), not isinstance(): bool is an int subclass, and ``true`` is no coordinate.
    if not set(map(type, values)) <= {int, float}:
        return None
    try:
        coords = np.array(values, dtype=np.float64).reshape(-1, 2)
    except OverflowError:  # an integer too large for a float
        return None
    counts = np.fromiter(map(len, point_lists), dtype=np.int64,  # type: ignore[arg-type]
                         count=len(point_lists))
    return polygons_of_rings_or_none(coords, counts, max_distance_m=max_distance_m)


def polygons_of_rings_or_none(coords: npt.NDArray[np.float64], counts: npt.NDArray[np.int64],
                              *, max_distance_m: float = MAX_EXTENT_M) -> list[Polygon] | None:
    """:func:`make_polygons_or_none` for rings already in one array: ``coords`` (n, 2) holds
    every ring's points in turn, ``counts`` how many each ring has (a closing point equal to
    the first may be among them). The geographic readers, which project every point of a file
    in one call, give their rings so."""
    if not len(counts):
        return []
    if counts.min() < 1 or not np.isfinite(coords).all() or np.hypot(
            coords[:, 0], coords[:, 1]).max() > max_distance_m or (
            np.abs(coords).max() > MAX_EXTENT_M):
        return None
    ends = np.cumsum(counts)
    starts = ends - counts
    closed = (counts >= 2) & (coords[starts] == coords[np.maximum(ends - 1, 0)]).all(axis=1)
    keep = np.ones(len(coords), dtype=bool)
    keep[(ends - 1)[closed]] = False
    counts = counts - closed
    if counts.min() < 3:
        return None
    coords = coords[keep]
    ring_index = np.repeat(np.arange(len(counts)), counts)
    polygons = shapely.polygons(shapely.linearrings(coords, indices=ring_index))
    # A valid polygon has an area, so its hull has one too: make_polygon's hull test (there
    # to name collinear points rightly) has nothing to add here. GEOS's validity test cost
    # an orchard of 10,000 trees more than building them; a ring that is convex beyond doubt
    # is simple, so only the others need it.
    turn = convex_turn(coords, np.concatenate(([0], np.cumsum(counts))).astype(np.int64))
    unsure = np.flatnonzero(turn == 0)
    if len(unsure) and not shapely.is_valid(polygons[unsure]).all():
        return None
    # orient_polygons leaves a counter-clockwise exterior as it is.
    turned = np.flatnonzero(turn <= 0)
    if len(turned):
        polygons[turned] = shapely.orient_polygons(polygons[turned])
    return list(polygons)


CIRCLE_POLYGON_SIDES = 16
"""Sides of the regular polygon that stands for a circle: the circumscribed 16-gon is at most
2 % wider than its circle, and 16 vertices keep the visibility graph small."""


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


@dataclass(frozen=True)
class Circle:
    """A circle in local metres: a fence's circle zone kept as what it is.

    A map keeps a circle beside the polygon that stands for it (see :class:`Obstacle` and
    :attr:`Map.boundary_circle`), so that a fence written from the map has a circle item and
    a check can measure to the true circle.
    """

    center: Point
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _check_point(self.center, "circle.center"))
        radius = self.radius_m
        if (not isinstance(radius, (int, float)) or isinstance(radius, bool)
                or not math.isfinite(radius) or not 0.0 < radius <= MAX_EXTENT_M):
            raise MapError("a circle's radius must be a number of metres > 0",
                           field="circle.radius_m", value=radius)
        object.__setattr__(self, "radius_m", float(radius))

    def polygon(self, *, circumscribe: bool, sides: int = CIRCLE_POLYGON_SIDES) -> Polygon:
        """The regular polygon around (``circumscribe``) or inside the circle, valid and
        counter-clockwise (:func:`circle_polygon`)."""
        return Polygon(circle_polygon(self.center, self.radius_m, sides=sides,
                                      circumscribe=circumscribe))


@dataclass(frozen=True)
class Obstacle:
    """One static obstacle: a simple polygon in local metres, with a user-facing id.

    An obstacle that is a circle (a fence's exclusion circle) has ``circle`` set, and its
    ``polygon`` is a polygon around the circle (circumscribed: every point of the circle is in
    it), which is what the planners avoid, so a route kept clear of the polygon is as clear of
    the true circle. :meth:`of_circle` builds one.

    ``inflated_m``: the polygon (and circle) already holds this many metres of clearance
    around the real obstacle, as in a file rover-nfs wrote with its obstacles grown by the
    clearance (a ``.plan``'s fence, a GeoJSON export). Planning grows it by what is left of a
    clearance (:meth:`margin_m`), and every check that measures to it counts the same, so the
    obstacle is not grown twice. 0 (as drawn) for every other obstacle.
    """

    id: str
    polygon: Polygon
    circle: Circle | None = None
    inflated_m: float = 0.0

    def __post_init__(self) -> None:
        grown = self.inflated_m
        if type(grown) is float and grown == 0.0:  # nearly every obstacle: checked at once
            return
        if (not isinstance(grown, (int, float)) or isinstance(grown, bool)
                or not math.isfinite(grown) or not 0.0 <= grown <= MAX_EXTENT_M):
            raise MapError("an obstacle's clearance already held must be a number of metres "
                           ">= 0", field=f"obstacle {self.id!r}.inflated_m", value=grown)

    def margin_m(self, clearance_m: float) -> float:
        """How far a route must keep from the polygon to keep ``clearance_m`` from the real
        obstacle: ``clearance_m`` less what the polygon already holds, never below 0.

        >>> Obstacle("shed", Polygon([(0, 0), (1, 0), (1, 1)]), inflated_m=1.5).margin_m(2.0)
        0.5
        """
        return max(clearance_m - self.inflated_m, 0.0)

    @classmethod
    def of_circle(cls, obstacle_id: str, circle: Circle, *,
                  sides: int = CIRCLE_POLYGON_SIDES, inflated_m: float = 0.0) -> Obstacle:
        """An obstacle that is ``circle``, planned around as its circumscribed ``sides``-gon.

        >>> o = Obstacle.of_circle("pole", Circle((0.0, 0.0), 1.0), sides=4)
        >>> round(o.polygon.area, 9), o.circle.radius_m
        (4.0, 1.0)
        """
        return cls(obstacle_id, circle.polygon(circumscribe=True, sides=sides), circle,
                   inflated_m)

    @property
    def is_convex(self) -> bool:
        """True when the polygon equals its convex hull (to 1e-9 of its area)."""
        hull = self.polygon.convex_hull
        return bool(hull.area - self.polygon.area <= 1e-9 * max(hull.area, 1.0))


@dataclass(frozen=True)
class Map:
    """A field: optional boundary, obstacles, optional start/goal and geographic origin.

    ``boundary`` is the polygon the rover must stay inside (``None``: unbounded). When the
    boundary is a circle (a fence's inclusion circle), ``boundary_circle`` is that circle and
    ``boundary`` a polygon inscribed in it (all of it inside the circle).
    ``origin`` ties local (0, 0) to WGS84; maps read from geographic formats always have one.
    Obstacle ids are unique; :meth:`create` checks that and the geometry.

    ``origin_source``, ``start_source`` and ``goal_source`` say where the reader took the
    origin, start and goal from (``None``: not said, as for a map built in code); ``notes`` are
    remarks for the user, such as parts of the file that were not read.
    """

    obstacles: tuple[Obstacle, ...] = ()
    boundary: Polygon | None = None
    start: Point | None = None
    goal: Point | None = None
    origin: GeoOrigin | None = None
    boundary_circle: Circle | None = None
    name: str | None = field(default=None, compare=False)
    origin_source: str | None = field(default=None, compare=False)
    start_source: str | None = field(default=None, compare=False)
    goal_source: str | None = field(default=None, compare=False)
    notes: tuple[str, ...] = field(default=(), compare=False)

    @classmethod
    def create(
        cls,
        obstacles: Iterable[Obstacle | Sequence[Point] | Polygon] = (),
        *,
        boundary: Polygon | Sequence[Point] | None = None,
        start: Point | None = None,
        goal: Point | None = None,
        origin: GeoOrigin | None = None,
        boundary_circle: Circle | None = None,
        name: str | None = None,
        origin_source: str | None = None,
        start_source: str | None = None,
        goal_source: str | None = None,
        notes: Iterable[str] = (),
    ) -> Map:
        """Build a checked map from obstacles given as :class:`Obstacle`, polygons or point lists.

        Unnamed obstacles get ids ``obstacle-1``, ``obstacle-2``, ... in order.

        >>> m = Map.create([[(0, 0), (2, 0), (2, 1), (0, 1)]], start=(-1, 0.5), goal=(3, 0.5))
        >>> m.obstacles[0].id, m.obstacles[0].polygon.area
        ('obstacle-1', 2.0)
        """
        built: list[Obstacle] = []
        for i, item in enumerate(obstacles):
            if isinstance(item, Obstacle):
                built.append(item)
            elif isinstance(item, Polygon):
                built.append(Obstacle(f"obstacle-{i + 1}", make_polygon(
                    list(item.exterior.coords), f"obstacles[{i}]")))
            else:
                built.append(Obstacle(f"obstacle-{i + 1}", make_polygon(item, f"obstacles[{i}]")))
        seen: dict[str, int] = {}
        for i, obs in enumerate(built):
            if obs.id in seen:
                raise MapError(
                    f"duplicate obstacle id (also obstacles[{seen[obs.id]}])",
                    field=f"obstacles[{i}].id",
                    value=obs.id,
                )
            seen[obs.id] = i
        if boundary is not None and not isinstance(boundary, Polygon):
            boundary = make_polygon(list(boundary), "boundary")
        if boundary_circle is not None:
            if boundary is None:
                boundary = boundary_circle.polygon(circumscribe=False)
            elif not boundary_circle.polygon(circumscribe=True, sides=64).buffer(
                    1e-6).contains(boundary):
                raise MapError("the boundary polygon must lie inside its circle",
                               field="boundary")
        checked_start = _check_point(start, "start") if start is not None else None
        checked_goal = _check_point(goal, "goal") if goal is not None else None
        return cls(
            obstacles=tuple(built),
            boundary=boundary,
            start=checked_start,
            goal=checked_goal,
            origin=origin,
            boundary_circle=boundary_circle,
            name=name,
            origin_source=origin_source if origin is not None else None,
            start_source=start_source if checked_start is not None else None,
            goal_source=goal_source if checked_goal is not None else None,
            notes=tuple(notes),
        )

    def obstacle(self, obstacle_id: str) -> Obstacle:
        """The obstacle with this id (KeyError if none)."""
        for obs in self.obstacles:
            if obs.id == obstacle_id:
                return obs
        raise KeyError(obstacle_id)

    def with_endpoints(
        self,
        start: Point | None = None,
        goal: Point | None = None,
        *,
        start_source: str | None = None,
        goal_source: str | None = None,
    ) -> Map:
        """A copy with start and/or goal replaced (``None`` keeps the map's own).

        A replaced endpoint takes the new source (``None``: not said), so that the map never
        claims the file's start for a point given elsewhere.
        """
        from dataclasses import replace

        return replace(
            self,
            start=start if start is not None else self.start,
            goal=goal if goal is not None else self.goal,
            start_source=start_source if start is not None else self.start_source,
            goal_source=goal_source if goal is not None else self.goal_source,
        )
