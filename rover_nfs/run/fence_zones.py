"""A vehicle's geofence as zones in a map's metres, and where a route first breaks one.

Each zone is one inclusion or exclusion polygon or circle of a :class:`~rover_nfs.mission.Fence`
(ArduPilot's polygon fence, ``FENCE_TYPE`` bit 2), or the circle of ``FENCE_RADIUS`` around home
(bit 1), placed in the map's local frame. ArduPilot breaches at once when the vehicle is outside
an inclusion zone or inside an exclusion zone (``AC_Fence::check_fence_polygon``,
``check_fence_circle``); ``FENCE_MARGIN`` only warns and, with avoidance, slows the vehicle near
the edge. So the route's first breach is found exactly, leg by leg (shapely for polygons, the
quadratic for circles), and coming within the margin is a warning.

Pure functions on values: no I/O, no clock.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from shapely.geometry import LineString, Polygon
from shapely.geometry import Point as ShapelyPoint

from rover_nfs.geodesy import LocalFrame
from rover_nfs.mission.fence import Fence

__all__ = ["Breach", "Zone", "first_breach", "zones_of"]

Point = tuple[float, float]

#: Shorter than this (metres) a piece of a leg outside or inside a zone is rounding, not a breach.
_EPS_M = 1e-6


@dataclass(frozen=True)
class Zone:
    """One zone of a fence in local metres: a polygon, or a circle (``center``, ``radius_m``)."""

    label: str  #: how messages name it: "inclusion polygon 1", "the circular fence (FENCE_RADIUS)"
    inclusion: bool
    polygon: Polygon | None = None
    center: Point | None = None
    radius_m: float = 0.0

    @property
    def where(self) -> Point:
        """A point that locates the zone for the user (a polygon's centroid, a circle's centre)."""
        if self.polygon is not None:
            c = self.polygon.centroid
            return (float(c.x), float(c.y))
        assert self.center is not None
        return self.center

    def allows(self, point: Point) -> bool:
        """True when a vehicle standing at ``point`` does not breach this zone."""
        if self.polygon is not None:
            inside = bool(self.polygon.covers(ShapelyPoint(point)))
            if self.inclusion:
                return inside
            return not inside or bool(self.polygon.boundary.distance(ShapelyPoint(point))
                                      <= _EPS_M)
        assert self.center is not None
        away_m = math.dist(point, self.center)
        return away_m < self.radius_m if self.inclusion else away_m >= self.radius_m

    def edge_distance_m(self, geometry: LineString | ShapelyPoint) -> float:
        """How close ``geometry`` (inside the allowed side) comes to the zone's edge."""
        if self.polygon is not None:
            return float(self.polygon.boundary.distance(geometry))
        assert self.center is not None
        centre = ShapelyPoint(self.center)
        if self.inclusion:  # the furthest point from the centre is a vertex of the line
            far_m = max(math.dist(c, self.center) for c in geometry.coords)
            return self.radius_m - far_m
        return float(geometry.distance(centre)) - self.radius_m

    def first_breach_on_leg(self, a: Point, b: Point) -> float | None:
        """The fraction ``t`` of leg ``a``→``b`` where it first breaches the zone (``None``)."""
        if self.polygon is not None:
            return _polygon_breach(self.polygon, self.inclusion, a, b)
        assert self.center is not None
        return _circle_breach(self.center, self.radius_m, self.inclusion, a, b)


def _fraction_along(a: Point, b: Point, point: tuple[float, ...]) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return 0.0
    return min(max(((point[0] - a[0]) * dx + (point[1] - a[1]) * dy) / length2, 0.0), 1.0)


def _pieces(geometry: object) -> list[LineString]:
    parts = getattr(geometry, "geoms", [geometry])
    return [p for p in parts if isinstance(p, LineString) and p.length > _EPS_M]


def _polygon_breach(polygon: Polygon, inclusion: bool, a: Point, b: Point) -> float | None:
    if a == b:
        return None
    leg = LineString([a, b])
    # Outside an inclusion polygon; strictly inside an exclusion one (its edge is allowed).
    bad = leg.difference(polygon) if inclusion else leg.intersection(polygon).difference(
        polygon.boundary)
    pieces = _pieces(bad)
    if not pieces:
        return None
    return min(_fraction_along(a, b, c) for piece in pieces for c in piece.coords)


def _circle_breach(center: Point, radius_m: float, inclusion: bool, a: Point,
                   b: Point) -> float | None:
    # |a + t (b - a) - c|² - r² = A t² + B t + C: outside where positive, inside where negative.
    dx, dy = b[0] - a[0], b[1] - a[1]
    fx, fy = a[0] - center[0], a[1] - center[1]
    qa = dx * dx + dy * dy
    qb = 2.0 * (fx * dx + fy * dy)
    qc = fx * fx + fy * fy - radius_m * radius_m
    if inclusion and qc >= 0.0:
        return 0.0
    if not inclusion and qc < 0.0:
        return 0.0
    disc = qb * qb - 4.0 * qa * qc
    if qa == 0.0 or disc <= 0.0:
        return None  # a point, or a line that misses (or only touches) the circle
    root = math.sqrt(disc)
    t_in, t_out = (-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)
    if inclusion:  # starts inside: leaves at the larger root
        return t_out if t_out <= 1.0 else None
    return t_in if 0.0 <= t_in <= 1.0 else None


@dataclass(frozen=True)
class Breach:
    """Where a route first breaks a zone: the point, how far along the route, and the zone."""

    zone: Zone
    point: Point
    along_m: float


def first_breach(zones: Sequence[Zone], route: Sequence[Point]) -> Breach | None:
    """The first point of ``route`` (a polyline in local metres) outside an inclusion zone or
    inside an exclusion zone; among zones breached at the same point, the first listed."""
    along_m = 0.0
    for a, b in itertools.pairwise(route):
        found = [(t, i) for i, zone in enumerate(zones)
                 if (t := zone.first_breach_on_leg(a, b)) is not None]
        if found:
            t, i = min(found)
            point = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
            return Breach(zones[i], point, along_m + t * math.dist(a, b))
        along_m += math.dist(a, b)
    if len(route) == 1:
        for zone in zones:
            if not zone.allows(route[0]):
                return Breach(zone, route[0], 0.0)
    return None


def zones_of(fence: Fence, frame: LocalFrame, *, polygons: bool = True,
             circle_home: Point | None = None, circle_radius_m: float | None = None) -> list[Zone]:
    """The zones ArduPilot enforces: the fence's polygons and circles (``polygons``: its
    ``FENCE_TYPE`` has bit 2), and the circle of ``circle_radius_m`` around ``circle_home``
    (bit 1), all in ``frame``'s metres. Polygons and circles are numbered from 1 in the fence's
    order, inclusions and exclusions each on their own."""
    zones: list[Zone] = []
    if circle_home is not None and circle_radius_m is not None and circle_radius_m > 0:
        zones.append(Zone(f"the circular fence (FENCE_RADIUS {circle_radius_m:g} m around home)",
                          True, center=circle_home, radius_m=circle_radius_m))
    if not polygons:
        return zones
    counts = {True: 0, False: 0}
    for polygon in fence.polygons:
        counts[polygon.inclusion] += 1
        xs, ys = frame.to_local(np.array([v[0] for v in polygon.vertices]),
                                np.array([v[1] for v in polygon.vertices]))
        kind = "inclusion" if polygon.inclusion else "exclusion"
        name = f" {polygon.name!r}" if polygon.name else ""
        zones.append(Zone(f"{kind} polygon {counts[polygon.inclusion]}{name}", polygon.inclusion,
                          polygon=Polygon(list(zip(map(float, xs), map(float, ys),
                                                   strict=True)))))
    counts = {True: 0, False: 0}
    for circle in fence.circles:
        counts[circle.inclusion] += 1
        x, y = frame.to_local(*circle.center)
        kind = "inclusion" if circle.inclusion else "exclusion"
        zones.append(Zone(f"{kind} circle {counts[circle.inclusion]} ({circle.radius_m:g} m)",
                          circle.inclusion, center=(float(x), float(y)),
                          radius_m=circle.radius_m))
    return zones
