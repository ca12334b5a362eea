"""A map's fence made to fit the vehicle's fence storage, simplified within the clearance's slack.

:func:`rover_nfs.mission.build.map_to_fence` draws each zone of a map (the boundary, each
obstacle grown by the clearance) as it is; when the fence does not fit the vehicle
(:class:`~rover_nfs.mission.fence_capacity.FenceCapacity`), :func:`fit_zones` redraws zones
with fewer items, in this order, until it fits:

1. an exclusion polygon around a nearly round obstacle becomes one circle (13 bytes instead of
   2 + 8 per vertex): the circle about the obstacle's smallest enclosing circle's centre with
   the largest radius inside the obstacle grown by the clearance, when that radius is at least
   the obstacle's farthest vertex plus ``clearance - tolerance``;
2. exclusion polygons lose vertices: the zone is redrawn on the obstacle grown by the clearance
   (less the rounding margin), as few of that outline's vertices as keep every chord outside
   the obstacle grown by ``clearance - tolerance``, largest polygons first;
3. the boundary loses vertices where a chord stays inside the map's boundary (so the rover is
   never let out) and outside the boundary shrunk by ``clearance - tolerance``.

So every zone redrawn lies between the obstacle grown by ``clearance - tolerance`` and the
obstacle grown by the clearance (the boundary: between the map's boundary and the boundary
shrunk by that much). A route planned with the clearance keeps that far from every obstacle,
so it never enters a redrawn exclusion zone, nor leaves the redrawn boundary; each zone still
holds its obstacle. Each of these is checked on the zone as it travels (its vertices on the
1e-7° grid, read back to local metres); a zone that fails a check is left as it was.

Pure: geometry on values, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from rover_nfs.geodesy import LocalFrame
from rover_nfs.geometry.polygons import MITRE_LIMIT
from rover_nfs.maps.model import Circle
from rover_nfs.mission.errors import FenceError
from rover_nfs.mission.fence import Fence, FenceCircle, FencePolygon
from rover_nfs.mission.fence_capacity import (
    CIRCLE_BYTES,
    SD_FENCE_PARAM,
    FenceCapacity,
    fence_item_count,
    fence_storage_bytes,
    polygon_bytes,
)
from rover_nfs.mission.model import degrees_to_e7, e7_to_degrees

__all__ = [
    "ROUNDING_MARGIN_M",
    "FittedFence",
    "Zone",
    "ZoneChange",
    "back_to_local",
    "fence_circle",
    "fit_zones",
    "to_fence_vertices",
]

FloatArray = npt.NDArray[np.float64]

#: Vertices travel as 1e-7 degree integers: rounding moves a vertex by up to ~0.8 cm. Zones
#: are drawn this much inside (exclusions: outside) what they must keep to, so that it holds
#: after rounding too (checked).
ROUNDING_MARGIN_M = 0.02

#: Segments per quarter circle of the outlines a redrawn exclusion zone picks vertices from.
_QUAD_SEGS = 8
#: Starting vertices tried by the chord walk (evenly spaced); the fewest vertices found wins.
_WALK_STARTS = 8
#: How many zone changes a note lists (the rest are counted).
_CHANGES_LISTED = 8
#: How many zones a refusal names.
_LARGEST_NAMED = 3


def to_fence_vertices(polygon: Polygon, frame: LocalFrame) -> tuple[tuple[float, float], ...]:
    """Clockwise (as QGroundControl writes fences) lat/lon vertices, already on the 1e-7° grid."""
    oriented = shapely.orient_polygons(polygon, exterior_cw=True)
    coords = np.asarray(oriented.exterior.coords)[:-1]
    lats, lons = frame.to_latlon(coords[:, 0], coords[:, 1])
    return tuple(
        (e7_to_degrees(degrees_to_e7(float(lat))), e7_to_degrees(degrees_to_e7(float(lon))))
        for lat, lon in zip(np.atleast_1d(lats), np.atleast_1d(lons), strict=True)
    )


def back_to_local(vertices: Sequence[tuple[float, float]], frame: LocalFrame) -> Polygon:
    """The polygon of fence ``vertices`` in local metres (what the vehicle will hold)."""
    lats = np.array([v[0] for v in vertices])
    lons = np.array([v[1] for v in vertices])
    xs, ys = frame.to_local(lats, lons)
    return Polygon(np.column_stack([xs, ys]))


def _on_grid(frame: LocalFrame, x: float, y: float) -> tuple[float, float]:
    lat, lon = frame.to_latlon(x, y)
    return (e7_to_degrees(degrees_to_e7(float(lat))), e7_to_degrees(degrees_to_e7(float(lon))))


def fence_circle(circle: Circle, frame: LocalFrame, *, inclusion: bool, name: str
                 ) -> FenceCircle:
    """``circle`` as a fence circle, its centre on the 1e-7° grid (the radius travels as a
    float: ArduPilot stores it so)."""
    return FenceCircle(_on_grid(frame, *circle.center), circle.radius_m, inclusion=inclusion,
                       name=name)


@dataclass(frozen=True)
class Zone:
    """One zone of a map's fence: ``item`` as drawn, and what it stands for: ``shape`` is the
    map's boundary (``inclusion``) or the obstacle's polygon, in local metres (``None``: a
    circle of the map, which is already as small as a zone gets). ``field`` names it in errors
    (``obstacles[3]``)."""

    field: str
    item: FencePolygon | FenceCircle
    shape: Polygon | None = None

    @property
    def inclusion(self) -> bool:
        return self.item.inclusion

    @property
    def label(self) -> str:
        """``exclusion zone 'pond'``, ``the boundary``: how notes name the zone."""
        name = self.item.name
        if self.item.inclusion:
            return "the boundary" if name == "boundary" else f"inclusion zone {name!r}"
        return f"exclusion zone {name!r}"

    @property
    def bytes(self) -> int:
        """Storage bytes the zone takes (``fence_capacity``'s sizes)."""
        if isinstance(self.item, FencePolygon):
            return polygon_bytes(len(self.item.vertices))
        return CIRCLE_BYTES


@dataclass(frozen=True)
class ZoneChange:
    """A zone redrawn: ``before`` and ``after`` vertex counts (``after`` 0: now a circle)."""

    label: str
    before: int
    after: int

    def text(self) -> str:
        """``exclusion zone 'pond': 24 → 9 vertices``."""
        after = "a circle" if self.after == 0 else f"{self.after} vertices"
        return f"{self.label}: {self.before} vertices → {after}"


@dataclass(frozen=True)
class FittedFence:
    """A map's fence as it will be uploaded, and how it was made to fit ``capacity``:
    ``changes`` (empty: drawn as it is), and the bytes and items of the fence as first drawn."""

    fence: Fence
    capacity: FenceCapacity
    changes: tuple[ZoneChange, ...] = ()
    drawn_bytes: int = 0
    drawn_items: int = 0

    @property
    def notes(self) -> list[str]:
        """What was simplified, for the command to print (empty when nothing was)."""
        if not self.changes:
            return []
        lines = [
            f"the fence was simplified to fit the vehicle's {self.capacity.describe()}: it "
            f"{self.capacity.needs(self.fence)} ({self.drawn_bytes} bytes and "
            f"{self.drawn_items} items as first drawn); each zone still holds its obstacle "
            "and stays within the clearance of the route"]
        lines += [f"  {change.text()}" for change in self.changes[:_CHANGES_LISTED]]
        if len(self.changes) > _CHANGES_LISTED:
            lines.append(f"  and {len(self.changes) - _CHANGES_LISTED} more zones")
        return lines


def _assemble(zones: Sequence[Zone]) -> Fence:
    return Fence(tuple(z.item for z in zones if isinstance(z.item, FencePolygon)),
                 tuple(z.item for z in zones if isinstance(z.item, FenceCircle)))


def fit_zones(zones: Sequence[Zone], *, clearance_m: float, tolerance_m: float,
              frame: LocalFrame, capacity: FenceCapacity,
              without_fence: str = "leave the fence out") -> FittedFence:
    """The fence of ``zones``, simplified (see the module docstring) until ``capacity`` holds
    it; ``tolerance_m`` (below ``clearance_m``) is how much of the clearance a redrawn zone may
    give up.

    Raises :class:`FenceError` when even simplified it does not fit, naming what it needs and
    what the vehicle holds, the largest zones, and the fixes (``without_fence`` says how to
    run without it).
    """
    if not 0.0 <= tolerance_m <= clearance_m:
        raise FenceError("must be at least 0 and at most the clearance",
                         field="tolerance_m", value=tolerance_m)
    current = list(zones)
    drawn = _assemble(current)
    fitted = FittedFence(drawn, capacity, (), fence_storage_bytes(drawn),
                         fence_item_count(drawn))
    if capacity.fits(drawn):
        return fitted
    changes: list[ZoneChange] = []
    steps: tuple[tuple[Callable[[Zone], FencePolygon | FenceCircle | None],
                       Callable[[Zone], bool]], ...] = (
        (lambda z: _as_circle(z, clearance_m, tolerance_m, frame), _is_exclusion_polygon),
        (lambda z: _fewer_vertices(z, clearance_m, tolerance_m, frame), _is_exclusion_polygon),
        (lambda z: _smaller_boundary(z, clearance_m, tolerance_m, frame),
         lambda z: z.inclusion and isinstance(z.item, FencePolygon)),
    )
    for redraw, applies in steps:
        order = sorted((i for i, z in enumerate(current) if z.shape is not None and applies(z)),
                       key=lambda i: -current[i].bytes)
        for i in order:
            zone = current[i]
            item = redraw(zone)
            if item is None:
                continue
            assert isinstance(zone.item, FencePolygon)
            after = len(item.vertices) if isinstance(item, FencePolygon) else 0
            changes.append(ZoneChange(zone.label, len(zone.item.vertices), after))
            current[i] = Zone(zone.field, item, zone.shape)
            fence = _assemble(current)
            if capacity.fits(fence):
                return FittedFence(fence, capacity, tuple(changes), fitted.drawn_bytes,
                                   fitted.drawn_items)
    raise _does_not_fit(_assemble(current), current, capacity, fitted, without_fence)


def _does_not_fit(fence: Fence, zones: Sequence[Zone], capacity: FenceCapacity,
                  drawn: FittedFence, without_fence: str) -> FenceError:
    largest = sorted(zones, key=lambda z: -z.bytes)[:_LARGEST_NAMED]
    named = ", ".join(f"{z.label} {z.bytes} bytes" for z in largest)
    simplified = ("even simplified within the clearance's slack"
                  if fence != drawn.fence else "and cannot be simplified within the clearance")
    return FenceError(
        f"the fence does not fit the vehicle: it {capacity.needs(fence)}, {simplified} "
        f"({drawn.drawn_bytes} bytes and {drawn.drawn_items} items as drawn), and the vehicle "
        f"holds {capacity.describe()}; largest zones: {named}. Use fewer or simpler obstacles, "
        f"set {SD_FENCE_PARAM} (kB of the SD card for the fence, then reboot) on a board with "
        f"an SD card, or {without_fence}",
        field="fence", value=fence_storage_bytes(fence))


def _is_exclusion_polygon(zone: Zone) -> bool:
    return not zone.inclusion and isinstance(zone.item, FencePolygon)


# -- step 1: a nearly round obstacle's zone as a circle -------------------------------------------

def _as_circle(zone: Zone, clearance_m: float, tolerance_m: float, frame: LocalFrame
               ) -> FenceCircle | None:
    obstacle = zone.shape
    assert obstacle is not None
    if clearance_m <= 2 * ROUNDING_MARGIN_M:
        return None
    middle = shapely.centroid(shapely.minimum_bounding_circle(obstacle))
    center = _on_grid(frame, float(middle.x), float(middle.y))
    cx, cy = (float(v) for v in frame.to_local(*center))
    inside = Point(cx, cy)
    if not obstacle.contains(inside):
        return None
    # A disc about a point of the obstacle as wide as its distance to the edge lies in the
    # obstacle, so grown by the clearance it lies in the obstacle grown by the clearance.
    radius_m = obstacle.exterior.distance(inside) + clearance_m - ROUNDING_MARGIN_M
    corners = np.asarray(obstacle.exterior.coords)
    farthest_m = float(np.max(np.hypot(corners[:, 0] - cx, corners[:, 1] - cy)))
    if radius_m < farthest_m + (clearance_m - tolerance_m):
        return None  # not round enough: the circle would give up more than the tolerance
    return FenceCircle(center, radius_m, inclusion=False, name=zone.item.name)


# -- steps 2 and 3: fewer vertices --------------------------------------------------------------

def _chords(ring: FloatArray, i: int, ks: npt.NDArray[np.int64]) -> npt.NDArray[np.object_]:
    n = len(ring)
    starts = np.repeat(ring[i % n][None, :], len(ks), axis=0)
    return shapely.linestrings(np.stack([starts, ring[ks % n]], axis=1))


def _walk(ring: FloatArray, allowed: Callable[[npt.NDArray[np.object_]], npt.NDArray[np.bool_]]
          ) -> list[int] | None:
    """The fewest of ``ring``'s vertices found (in ring order) such that every chord between
    two consecutive ones is ``allowed``: from each of a few starting vertices, the farthest
    allowed chord each time (an edge of the ring always is)."""
    n = len(ring)
    best: list[int] | None = None
    for start in sorted({round(k * n / _WALK_STARTS) % n for k in range(_WALK_STARTS)}):
        path = [start]
        i = start
        while i < start + n:
            ks = np.arange(i + 2, start + n + 1)
            ok = allowed(_chords(ring, i, ks)) if len(ks) else np.zeros(0, dtype=bool)
            bad = np.flatnonzero(~ok)
            reach = int(ks[bad[0] - 1]) if len(bad) and bad[0] > 0 else (
                i + 1 if len(bad) else start + n)
            if reach < start + n:
                path.append(reach % n)
            i = reach
        if len(path) >= 3 and (best is None or len(path) < len(best)):
            best = path
    return best


def _fewest_vertices(outer: Polygon, inner: BaseGeometry, *, fewer_than: int) -> Polygon | None:
    """As few of ``outer``'s vertices as keep every chord inside ``outer`` and clear of
    ``inner`` (:func:`_walk`), when that is fewer than ``fewer_than``."""
    cover = outer.buffer(1e-7)  # a chord along an edge is covered despite rounding
    shapely.prepare(inner)
    shapely.prepare(cover)
    ring = np.asarray(shapely.orient_polygons(outer).exterior.coords, dtype=float)[:-1]

    def allowed(chords: npt.NDArray[np.object_]) -> npt.NDArray[np.bool_]:
        return ~shapely.intersects(inner, chords) & shapely.covered_by(chords, cover)

    path = _walk(ring, allowed)
    return None if path is None or len(path) >= fewer_than else Polygon(ring[path])


def _inner_offset(obstacle: Polygon, distance_m: float) -> Polygon:
    """The obstacle grown by ``distance_m``, a polygon that contains the true (round) growth:
    GEOS's arcs are inscribed, so its radius is scaled up to cover them."""
    scale = 1.0 / math.cos(math.pi / (4 * _QUAD_SEGS))
    return obstacle.buffer(distance_m * scale, quad_segs=_QUAD_SEGS)


def _fewer_vertices(zone: Zone, clearance_m: float, tolerance_m: float, frame: LocalFrame
                    ) -> FencePolygon | None:
    obstacle = zone.shape
    assert obstacle is not None and isinstance(zone.item, FencePolygon)
    keep_m = clearance_m - tolerance_m
    if clearance_m - ROUNDING_MARGIN_M <= keep_m / math.cos(math.pi / (4 * _QUAD_SEGS)):
        return None  # no slack between what the zone must hold and where it must end
    outer = obstacle.buffer(clearance_m - ROUNDING_MARGIN_M, quad_segs=_QUAD_SEGS)
    if not isinstance(outer, Polygon):
        return None
    inner = _inner_offset(obstacle, keep_m) if keep_m > 0 else obstacle
    chosen = _fewest_vertices(outer, inner, fewer_than=len(zone.item.vertices))
    if chosen is None:
        return None
    vertices = to_fence_vertices(chosen, frame)
    held = back_to_local(vertices, frame)
    # As it travels: a valid polygon that holds the obstacle (grown by what it must keep) and
    # lies within the obstacle grown by the clearance, which the route keeps out of.
    if not (held.is_valid and held.contains(obstacle) and held.contains(inner.buffer(-1e-6))
            and held.within(obstacle.buffer(clearance_m, quad_segs=32))):
        return None
    return FencePolygon(vertices, inclusion=False, name=zone.item.name)


def _smaller_boundary(zone: Zone, clearance_m: float, tolerance_m: float, frame: LocalFrame
                      ) -> FencePolygon | None:
    boundary = zone.shape
    assert boundary is not None and isinstance(zone.item, FencePolygon)
    keep_m = clearance_m - tolerance_m
    if keep_m <= 0 or boundary.interiors:
        return None
    inner = boundary.buffer(-keep_m, join_style="mitre", mitre_limit=MITRE_LIMIT)
    planned = boundary.buffer(-clearance_m, join_style="mitre", mitre_limit=MITRE_LIMIT)
    if inner.is_empty or planned.is_empty:
        return None
    chosen = _fewest_vertices(boundary, inner, fewer_than=len(zone.item.vertices))
    if chosen is None:
        return None
    # Every chord is inside the map's boundary (a subset of its vertices, each the same point
    # on the grid as before), and the room the planner routes in (the boundary shrunk by the
    # clearance) is inside the new one.
    if not (chosen.is_valid and boundary.buffer(1e-7).contains(chosen)
            and chosen.contains(planned)):
        return None
    return FencePolygon(to_fence_vertices(chosen, frame), inclusion=True, name=zone.item.name)
