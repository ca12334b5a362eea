"""GeoJSON (RFC 7946) export of a mission's route and waypoints, a fence and rally points.

Coordinates are [longitude, latitude] (RFC 7946 §3.1.1), altitude left out; polygon rings are
closed and their exterior is counter-clockwise (the right-hand rule of §3.1.6). GeoJSON has no
circle, so a fence circle is the Polygon that stands for it (circumscribed for an exclusion,
inscribed for an inclusion), with ``radius_m`` and the ``circle`` property a map's GeoJSON
gives one (:mod:`rover_nfs.maps.geojson`). Every feature has a
``kind`` property: ``route``, ``home``, ``waypoint``, ``fence_inclusion``,
``fence_exclusion``, ``fence_circle_inclusion``, ``fence_circle_exclusion``,
``fence_return_point`` or ``rally_point``.

The file reads back as a map (:mod:`rover_nfs.maps.geojson`): the fence's features carry the
map's ``role`` too (an inclusion zone the ``boundary``, an exclusion zone an ``obstacle`` with
its ``id``: the obstacle's, or ``exclusion-polygon-N`` / ``exclusion-circle-N`` as a ``.plan``'s
zones are named; a circle, with its ``circle`` property, reads back as the circle), and so
does home (the ``start``); the route, the waypoints, the return point
and the rally points have none and are not read. A fence whose exclusion zones rover-nfs grew
by the clearance (:attr:`Fence.clearance_m <rover_nfs.mission.fence.Fence.clearance_m>`) says
so in each of them, ``clearance_m`` (:mod:`rover_nfs.maps.inflated`): read back, they are not
grown again.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.inflated import GEOJSON_PROPERTY
from rover_nfs.maps.io import check_save_order, write_text_file
from rover_nfs.maps.model import circle_polygon
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.fence import Fence, FenceCircle, FencePolygon, Rally
from rover_nfs.mission.model import Command, Mission

__all__ = ["dump_geojson", "dumps_geojson", "save_geojson"]

_NAV_COMMANDS_WITH_POSITION = frozenset({int(Command.NAV_WAYPOINT)})


def _point(lat_deg: float, lon_deg: float) -> dict[str, Any]:
    return {"type": "Point", "coordinates": [lon_deg, lat_deg]}


def _feature(geometry: dict[str, Any], **properties: Any) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _circle_ring(circle: FenceCircle) -> dict[str, Any]:
    """The Polygon that stands for a fence circle, as a map's GeoJSON draws one
    (:mod:`rover_nfs.maps.geojson`): circumscribed for a zone to keep out of, inscribed for one
    to stay in; its ``circle`` property makes it the circle again when read as a map."""
    frame = LocalFrame(GeoOrigin(circle.center[0], circle.center[1], 0.0))
    ring = circle_polygon((0.0, 0.0), circle.radius_m, circumscribe=not circle.inclusion)
    lats, lons = frame.to_latlon(np.array([p[0] for p in ring]), np.array([p[1] for p in ring]))
    coordinates = [[float(lon), float(lat)] for lat, lon in zip(lats, lons, strict=True)]
    return {"type": "Polygon", "coordinates": [[*coordinates, coordinates[0]]]}


def _ring_ccw(polygon: FencePolygon) -> list[list[float]]:
    ring = [[lon, lat] for lat, lon in polygon.vertices]
    # Shoelace in (lon, lat): positive area is counter-clockwise. Fine at field scale.
    area2 = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(ring, ring[1:] + ring[:1],
                                                           strict=True))
    if area2 < 0:
        ring.reverse()
    return [*ring, ring[0]]


def dump_geojson(
    mission: Mission | None = None,
    *,
    fence: Fence | None = None,
    rally: Rally | None = None,
    home: tuple[float, float, float] | None = None,
) -> dict[str, Any]:
    """A FeatureCollection of the route (LineString through home and the waypoints), one Point
    per positional item, the fence's polygons, circles and return point, and rally points.
    ``home`` (lat_deg, lon_deg, alt_m): written as home when the mission has none of its own
    (an empty one)."""
    features: list[dict[str, Any]] = []
    if home is not None and (mission is None or not mission.home_seq0 or not mission.items):
        features.append(_feature(_point(home[0], home[1]), kind="home", alt_m=home[2],
                                 role="start"))
    if mission is not None:
        line: list[list[float]] = []
        for seq, item in enumerate(mission.items):
            if not item.is_global:
                continue
            is_home = mission.home_seq0 and seq == 0
            if is_home or item.command in _NAV_COMMANDS_WITH_POSITION:
                line.append([item.lon_deg, item.lat_deg])
            roles = {"role": "start"} if is_home else {}
            features.append(_feature(
                _point(item.lat_deg, item.lon_deg),
                kind="home" if is_home else "waypoint", seq=seq, command=item.command,
                alt_m=item.alt_m, **roles,
            ))
        if len(line) >= 2:
            features.insert(0, _feature({"type": "LineString", "coordinates": line},
                                        kind="route"))
    if fence is not None:
        exclusions = {"polygon": 0, "circle": 0}

        def map_role(inclusion: bool, shape: str, name: str | None) -> dict[str, Any]:
            """The properties that make the zone a map's boundary or obstacle."""
            if inclusion:
                return {"role": "boundary"}
            exclusions[shape] += 1
            held = {} if fence.clearance_m is None else {GEOJSON_PROPERTY: fence.clearance_m}
            return {"role": "obstacle", "id": name or f"exclusion-{shape}-{exclusions[shape]}",
                    **held}

        for i, polygon in enumerate(fence.polygons):
            features.append(_feature(
                {"type": "Polygon", "coordinates": [_ring_ccw(polygon)]},
                kind="fence_inclusion" if polygon.inclusion else "fence_exclusion",
                index=i, name=polygon.name,
                **map_role(polygon.inclusion, "polygon", polygon.name),
            ))
        for i, circle in enumerate(fence.circles):
            features.append(_feature(
                _circle_ring(circle),
                kind="fence_circle_inclusion" if circle.inclusion else "fence_circle_exclusion",
                index=i, radius_m=circle.radius_m,
                circle={"center": [circle.center[1], circle.center[0]],
                        "radius_m": circle.radius_m},
                **map_role(circle.inclusion, "circle", circle.name),
            ))
        if fence.return_point is not None:
            rp = fence.return_point
            features.append(_feature(_point(rp.lat_deg, rp.lon_deg), kind="fence_return_point",
                                     alt_m=rp.alt_m))
    if rally is not None:
        for i, point in enumerate(rally.points):
            features.append(_feature(_point(point.lat_deg, point.lon_deg), kind="rally_point",
                                     index=i, alt_m=point.alt_m))
    return {"type": "FeatureCollection", "features": features}


def dumps_geojson(mission: Mission | None = None, *, fence: Fence | None = None,
                  rally: Rally | None = None,
                  home: tuple[float, float, float] | None = None) -> str:
    """:func:`dump_geojson` as text."""
    return json.dumps(dump_geojson(mission, fence=fence, rally=rally, home=home), indent=2,
                      allow_nan=False) + "\n"


def save_geojson(mission: Mission | None, path: str | os.PathLike[str], *,
                 fence: Fence | None = None, rally: Rally | None = None,
                 home: tuple[float, float, float] | None = None) -> None:
    """Write :func:`dump_geojson` to ``path``: the mission (or ``None``, for a fence alone)
    first, then the path, as every ``save_*``."""
    if mission is not None:
        check_save_order("save_geojson", mission, Mission, path)
    elif not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"save_geojson(mission, path): expected a path second, got "
                        f"{type(path).__name__}")
    write_text_file(path, dumps_geojson(mission, fence=fence, rally=rally, home=home),
                    what="GeoJSON file", error=MissionError)
