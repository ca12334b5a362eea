"""Geofences and rally points as values, and their encoding as mission items (types 1 and 2).

A fence is a set of inclusion/exclusion polygons (vertex lists of (lat_deg, lon_deg)), circles
and an optional return point. On the wire (MAVLink mission type 1) every polygon vertex is
one item: ``MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION`` (5001) or ``_EXCLUSION`` (5002), with
param1 the vertex count of its polygon, the vertices of a polygon sent consecutively; circles
are 5003/5004 with param1 the radius in metres; the return point is 5000. Rally points are
``MAV_CMD_NAV_RALLY_POINT`` (5100) items of mission type 2.

Limits of a particular autopilot (points per polygon, total nodes) are checked where fences are
built for one (:func:`rover_nfs.mission.build.map_to_fence`), not here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from rover_nfs.mission.errors import FenceError
from rover_nfs.mission.model import Command, Frame, Mission, MissionItem, MissionType

__all__ = [
    "Fence",
    "FenceCircle",
    "FenceItem",
    "FencePolygon",
    "FenceReturnPoint",
    "LatLon",
    "Rally",
    "RallyPoint",
]

LatLon = tuple[float, float]

# Fence items carry no altitude (ArduPilot stores only lat/lon), so a global frame with
# integer positions is the right one; ArduPilot reads fence items back with frame 0.
_FENCE_FRAME = Frame.GLOBAL_INT


def _check_latlon(value: object, field_path: str) -> LatLon:
    if (
        not isinstance(value, (tuple, list))
        or len(value) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        raise FenceError("expected (lat_deg, lon_deg)", field=field_path, value=value)
    lat, lon = float(value[0]), float(value[1])
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise FenceError("latitude/longitude out of range", field=field_path, value=value)
    return (lat, lon)


@dataclass(frozen=True, slots=True)
class FencePolygon:
    """A polygon the vehicle must stay inside (``inclusion``) or outside of.

    ``vertices`` are (lat_deg, lon_deg) without a closing repeat; ``name`` is for messages and
    files only (for example the obstacle id) and is not uploaded.
    """

    vertices: tuple[LatLon, ...]
    inclusion: bool
    name: str | None = None

    def __post_init__(self) -> None:
        vertices = tuple(
            _check_latlon(v, f"{self.label}.vertices[{i}]") for i, v in enumerate(self.vertices)
        )
        if len(vertices) >= 2 and vertices[0] == vertices[-1]:
            vertices = vertices[:-1]
        if len(vertices) < 3:
            raise FenceError("a fence polygon needs at least 3 vertices", field=self.label,
                             value=len(vertices))
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "inclusion", bool(self.inclusion))

    @property
    def label(self) -> str:
        """How messages name this polygon."""
        kind = "inclusion polygon" if self.inclusion else "exclusion polygon"
        return f"{kind} {self.name!r}" if self.name else kind

    @property
    def command(self) -> int:
        return (
            Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION
            if self.inclusion
            else Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        )


@dataclass(frozen=True, slots=True)
class FenceCircle:
    """A circle (centre, radius in metres) to stay inside (``inclusion``) or outside of."""

    center: LatLon
    radius_m: float
    inclusion: bool
    name: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _check_latlon(self.center, "circle.center"))
        if not (math.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise FenceError("circle radius must be a positive number of metres",
                             field="circle.radius_m", value=self.radius_m)
        object.__setattr__(self, "inclusion", bool(self.inclusion))

    @property
    def command(self) -> int:
        return (
            Command.NAV_FENCE_CIRCLE_INCLUSION
            if self.inclusion
            else Command.NAV_FENCE_CIRCLE_EXCLUSION
        )


@dataclass(frozen=True, slots=True)
class FenceReturnPoint:
    """Where the vehicle goes on a fence breach (Plane uses it; Rover ignores it)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        _check_latlon((self.lat_deg, self.lon_deg), "return_point")


FenceItem = FencePolygon | FenceCircle | FenceReturnPoint


@dataclass(frozen=True, slots=True)
class Fence:
    """A geofence: polygons, circles and an optional return point.

    ``clearance_m``: the exclusion zones already hold this many metres of clearance around
    the real obstacles (a fence :func:`~rover_nfs.mission.build.map_to_fence` grew); the files
    that hold a fence say so (:mod:`rover_nfs.mission.plan_file`,
    :mod:`rover_nfs.mission.geojson_export`), so that reading one as a map does not grow them
    again. ``None``: drawn as they are, as every fence read from a vehicle (the vehicle keeps
    no such word). It takes no part in comparing fences: the zones are the fence.
    """

    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()
    return_point: FenceReturnPoint | None = None
    clearance_m: float | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "polygons", tuple(self.polygons))
        object.__setattr__(self, "circles", tuple(self.circles))

    @property
    def zones_text(self) -> str:
        """``3 polygons and 1 circle``: the zones, for summaries."""
        def count(n: int, word: str) -> str:
            return f"{n} {word}{'' if n == 1 else 's'}"
        polygons = count(len(self.polygons), "polygon")
        return f"{polygons} and {count(len(self.circles), 'circle')}" if self.circles else polygons

    @property
    def vertex_count(self) -> int:
        """Polygon vertices in total (one mission item each)."""
        return sum(len(p.vertices) for p in self.polygons)

    def to_mission(self) -> Mission:
        """The fence as mission-type-1 items: polygons (inclusions first), circles, return point."""
        items: list[MissionItem] = []
        ordered = sorted(self.polygons, key=lambda p: not p.inclusion)  # stable
        for polygon in ordered:
            for lat, lon in polygon.vertices:
                items.append(MissionItem(
                    command=polygon.command, frame=_FENCE_FRAME,
                    param1=float(len(polygon.vertices)), lat_deg=lat, lon_deg=lon,
                ))
        for circle in self.circles:
            items.append(MissionItem(
                command=circle.command, frame=_FENCE_FRAME, param1=circle.radius_m,
                lat_deg=circle.center[0], lon_deg=circle.center[1],
            ))
        if self.return_point is not None:
            rp = self.return_point
            items.append(MissionItem(
                command=Command.NAV_FENCE_RETURN_POINT, frame=_FENCE_FRAME,
                lat_deg=rp.lat_deg, lon_deg=rp.lon_deg, alt_m=rp.alt_m,
            ))
        return Mission(tuple(items), MissionType.FENCE)

    @classmethod
    def from_mission(cls, mission: Mission) -> Fence:
        """Decode mission-type-1 items (e.g. downloaded) into a fence; errors name the item."""
        if mission.mission_type != MissionType.FENCE:
            raise FenceError("not a fence mission", value=mission.mission_type.name)
        polygons: list[FencePolygon] = []
        circles: list[FenceCircle] = []
        return_point: FenceReturnPoint | None = None
        items = mission.items
        i = 0
        while i < len(items):
            item = items[i]
            where = f"items[{i}]"
            if item.command in (Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
                count = item.param1
                if not (count >= 3 and count == int(count)):
                    raise FenceError("polygon vertex count (param1) must be an integer >= 3",
                                     field=where, value=count)
                n = int(count)
                group = items[i:i + n]
                if len(group) < n or any(
                    g.command != item.command or g.param1 != item.param1 for g in group
                ):
                    raise FenceError(
                        f"polygon announces {n} vertices but fewer consecutive items match",
                        field=where)
                polygons.append(FencePolygon(
                    tuple((g.lat_deg, g.lon_deg) for g in group),
                    inclusion=item.command == Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                ))
                i += n
                continue
            if item.command in (Command.NAV_FENCE_CIRCLE_INCLUSION,
                                Command.NAV_FENCE_CIRCLE_EXCLUSION):
                circles.append(FenceCircle(
                    (item.lat_deg, item.lon_deg), item.param1,
                    inclusion=item.command == Command.NAV_FENCE_CIRCLE_INCLUSION,
                ))
            elif item.command == Command.NAV_FENCE_RETURN_POINT:
                if return_point is not None:
                    raise FenceError("more than one fence return point", field=where)
                return_point = FenceReturnPoint(item.lat_deg, item.lon_deg, item.alt_m)
            else:
                raise FenceError("not a fence command", field=where, value=item.command)
            i += 1
        return cls(tuple(polygons), tuple(circles), return_point)


@dataclass(frozen=True, slots=True)
class RallyPoint:
    """A safe point; ``alt_m`` is above home."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        _check_latlon((self.lat_deg, self.lon_deg), "rally point")


@dataclass(frozen=True, slots=True)
class Rally:
    """The rally (safe) points of a vehicle, in order."""

    points: tuple[RallyPoint, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(self.points))

    @classmethod
    def of(cls, points: Iterable[RallyPoint]) -> Rally:
        return cls(tuple(points))

    def to_mission(self) -> Mission:
        """The rally points as mission-type-2 ``MAV_CMD_NAV_RALLY_POINT`` items."""
        return Mission(
            tuple(
                MissionItem(command=Command.NAV_RALLY_POINT,
                            frame=Frame.GLOBAL_RELATIVE_ALT_INT,
                            lat_deg=p.lat_deg, lon_deg=p.lon_deg, alt_m=p.alt_m)
                for p in self.points
            ),
            MissionType.RALLY,
        )

    @classmethod
    def from_mission(cls, mission: Mission) -> Rally:
        """Decode mission-type-2 items into rally points; errors name the item."""
        if mission.mission_type != MissionType.RALLY:
            raise FenceError("not a rally mission", value=mission.mission_type.name)
        points = []
        for i, item in enumerate(mission.items):
            if item.command != Command.NAV_RALLY_POINT:
                raise FenceError("not a rally point command", field=f"items[{i}]",
                                 value=item.command)
            points.append(RallyPoint(item.lat_deg, item.lon_deg, item.alt_m))
        return cls(tuple(points))
