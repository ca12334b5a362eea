"""The uploaded geofence as geometry, and the breach test Rover's fence runs.

Fence items (``mission_type`` 1) become shapely polygons and circles in home-local metres:
inclusion polygons and circles the rover must stay inside, exclusion polygons and circles it
must stay out of. ``FENCE_TYPE`` bit 2 adds the circle of ``FENCE_RADIUS`` around home, bit 4
enables the polygon (uploaded) fences. :meth:`Geofence.breach_distance_m` is how far the rover
is outside the fences it breaches (``AC_Fence::get_breach_distance``: outside an inclusion,
inside an exclusion, beyond the circle), which decides whether Rover still takes
``FENCE_ACTION`` or gives up and holds (more than 100 m). Sans-I/O.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from shapely.geometry import Point, Polygon

from sitl.codec import mavlink
from sitl.mission_items import StoredItem

__all__ = ["Geofence"]

_C = mavlink
_FENCE_TYPE_CIRCLE = 2
_FENCE_TYPE_POLYGON = 4


class Geofence:
    """Inclusion and exclusion zones in local metres."""

    def __init__(self) -> None:
        self.inclusions: list[Polygon] = []
        self.exclusions: list[Polygon] = []

    def load(
        self,
        items: Sequence[StoredItem],
        to_local: Callable[[int, int], tuple[float, float]],
    ) -> None:
        """Rebuild the zones from stored fence items (malformed runs are skipped)."""
        self.inclusions, self.exclusions = [], []
        i = 0
        while i < len(items):
            item = items[i]
            if item.command in (_C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
                n = max(int(item.params[0]), 1)
                run = items[i:i + n]
                if len(run) >= 3:
                    polygon = Polygon([to_local(v.lat_e7, v.lon_e7) for v in run])
                    if polygon.is_valid and polygon.area > 0:
                        target = (self.inclusions if item.command
                                  == _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
                                  else self.exclusions)
                        target.append(polygon)
                i += n
                continue
            if item.command in (_C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                                _C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
                circle = Point(to_local(item.lat_e7, item.lon_e7)).buffer(
                    max(item.params[0], 0.01), quad_segs=32)
                (self.inclusions if item.command == _C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
                 else self.exclusions).append(circle)
            i += 1

    def breach(
        self, xy: tuple[float, float], fence_type: int, radius_m: float
    ) -> str | None:
        """The breached fence ("Polygon", "Circle"), or None when the point is allowed."""
        here = Point(xy)
        if fence_type & _FENCE_TYPE_CIRCLE and radius_m > 0 and here.distance(Point(0, 0)) > (
            radius_m
        ):
            return "Circle"
        if fence_type & _FENCE_TYPE_POLYGON:
            if any(not zone.covers(here) for zone in self.inclusions):
                return "Polygon"
            if any(zone.contains(here) for zone in self.exclusions):
                return "Polygon"
        return None

    def breach_distance_m(
        self, xy: tuple[float, float], fence_type: int, radius_m: float
    ) -> float:
        """How far (m) the point is on the wrong side of the fences it breaches; 0 inside."""
        here = Point(xy)
        depths = [0.0]
        if fence_type & _FENCE_TYPE_CIRCLE and radius_m > 0:
            depths.append(here.distance(Point(0, 0)) - radius_m)
        if fence_type & _FENCE_TYPE_POLYGON:
            depths += [zone.distance(here) for zone in self.inclusions]
            depths += [zone.exterior.distance(here) for zone in self.exclusions
                       if zone.contains(here)]
        return max(depths)
