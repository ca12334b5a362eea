"""The GeoJSON map format (RFC 7946), and the geographic helpers the .plan reader shares.

A GeoJSON map is a ``FeatureCollection``; each feature says what it is in ``properties.role``:

==============  =======================  =====================================================
role            geometry                 meaning
==============  =======================  =====================================================
``obstacle``    Polygon or MultiPolygon  a static obstacle; optional ``properties.id`` (or
                                         the feature's ``id``); a MultiPolygon gives one
                                         obstacle per part, ids ``<id>-1``, ``<id>-2``, ...
``boundary``    Polygon                  the field boundary (at most one)
``start``       Point                    the route start (at most one)
``goal``        Point                    the route goal (at most one)
``origin``      Point                    the geographic point of local (0, 0); its optional
                                         altitude becomes the origin's ``alt_m``
==============  =======================  =====================================================

``role`` is required: a feature without one is an error, not an obstacle by default. Positions
are ``[lon, lat]`` or ``[lon, lat, alt]`` (RFC 7946 order, degrees); the altitude of vertices
is ignored. Rings may be closed or not; polygons with holes are rejected. Unnamed obstacles get
``obstacle-N``, N counting obstacle features from 1.

The local frame's origin is, in order of preference: the ``origin`` argument of
:func:`parse_geojson`, the ``origin`` feature, or the centre of the bounding box of the
boundary (of all obstacles when there is no boundary, of the points when there are neither),
at altitude 0. Every point must lie within :data:`MAX_DISTANCE_FROM_ORIGIN_M` of the origin,
which also catches coordinates written ``[lat, lon]``.

No I/O here: :func:`parse_geojson` takes decoded JSON, :func:`dump_geojson` returns a dict.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from shapely.geometry import MultiPoint, Polygon

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.local_json import (
    check_list,
    check_number,
    check_object,
    check_string,
    join_path,
    polygon_points,
)
from rover_nfs.maps.model import Map, Obstacle, Point, make_polygon

__all__ = ["MAX_DISTANCE_FROM_ORIGIN_M", "dump_geojson", "parse_geojson"]

MAX_DISTANCE_FROM_ORIGIN_M = 50_000.0
"""How far (m) a map point may lie from the origin: the tangent-plane frame is exact to the
millimetre over tens of kilometres, and a rover field is far smaller. A point further out is
almost always a typo or swapped latitude/longitude."""

_POLYGON_ROLES = ("obstacle", "boundary")
_POINT_ROLES = ("start", "goal", "origin")
LatLon = tuple[float, float]


# --- geographic helpers shared with the .plan reader ---------------------------------------


def check_position(value: object, path: str, *, lat_first: bool) -> tuple[float, float, float]:
    """``(lat_deg, lon_deg, alt_m)`` from a JSON position.

    The position is ``[lon, lat]`` (GeoJSON) or, with ``lat_first``, ``[lat, lon]`` (QGC);
    an optional third element is the altitude, 0 when missing. Latitudes must lie in
    [-90, 90] degrees and longitudes in [-180, 180].
    """
    order = "[lat, lon]" if lat_first else "[lon, lat]"
    if not isinstance(value, list) or not 2 <= len(value) <= 3:
        raise MapError(f"expected a position {order} (optionally with altitude)", field=path,
                       value=value)
    first = check_number(value[0], join_path(path, 0))
    second = check_number(value[1], join_path(path, 1))
    alt_m = check_number(value[2], join_path(path, 2)) if len(value) == 3 else 0.0
    lat_deg, lon_deg = (first, second) if lat_first else (second, first)
    lat_index, lon_index = (0, 1) if lat_first else (1, 0)
    if not -90.0 <= lat_deg <= 90.0:
        raise MapError(f"latitude must be within [-90, 90] degrees (positions are {order})",
                       field=join_path(path, lat_index), value=value[lat_index])
    if not -180.0 <= lon_deg <= 180.0:
        raise MapError(f"longitude must be within [-180, 180] degrees (positions are {order})",
                       field=join_path(path, lon_index), value=value[lon_index])
    return lat_deg, lon_deg, alt_m


def bounding_box_centre(positions: Sequence[LatLon]) -> LatLon:
    """The centre ``(lat_deg, lon_deg)`` of the bounding box of ``positions``.

    A box that is narrower across the antimeridian than across Greenwich is taken that way, so
    that a field on 180° longitude does not get an origin on the other side of the Earth.

    >>> bounding_box_centre([(10.0, 179.0), (12.0, -179.0)])
    (11.0, 180.0)
    """
    lats = [lat for lat, _ in positions]
    lons = [lon for _, lon in positions]
    lat_centre = (min(lats) + max(lats)) / 2.0
    lon_centre = (min(lons) + max(lons)) / 2.0
    wrapped = [lon % 360.0 for lon in lons]  # the same points, longitudes in [0, 360)
    if max(wrapped) - min(wrapped) < max(lons) - min(lons):
        lon_centre = (min(wrapped) + max(wrapped)) / 2.0
        if lon_centre > 180.0:
            lon_centre -= 360.0
    return lat_centre, lon_centre


def check_not_collinear(positions: Sequence[LatLon], path: str) -> None:
    """Reject a polygon whose vertices lie on one line of latitude/longitude coordinates.

    Such a polygon has zero area as written; after projection a line of latitude bends
    slightly, so the local polygon would pass as a micrometre-thin sliver instead.
    """
    if len(set(positions)) >= 3 and MultiPoint(positions).convex_hull.area == 0.0:
        raise MapError("polygon has zero area (points are collinear)", field=path)


def to_local_points(
    frame: LocalFrame,
    positions: Sequence[LatLon],
    paths: Sequence[str],
    *,
    origin_note: str | None = None,
) -> list[Point]:
    """``positions`` ``(lat_deg, lon_deg)`` in local metres, each checked to be near the origin.

    ``paths`` name the positions in errors; ``origin_note`` says there where the origin came
    from.
    """
    if not positions:
        return []
    xs, ys = frame.to_local(
        np.array([lat for lat, _ in positions]), np.array([lon for _, lon in positions])
    )
    points = [(float(x), float(y)) for x, y in zip(np.atleast_1d(xs), np.atleast_1d(ys),
                                                   strict=True)]
    for (x, y), path in zip(points, paths, strict=True):
        distance_m = math.hypot(x, y)
        if distance_m > MAX_DISTANCE_FROM_ORIGIN_M:
            raise MapError(
                f"point is {distance_m / 1000.0:.1f} km from the map origin (limit "
                f"{MAX_DISTANCE_FROM_ORIGIN_M / 1000.0:g} km"
                + (f"; {origin_note}" if origin_note else "")
                + "); check the latitude/longitude order and the origin",
                field=path,
            )
    return points


def from_local_points(frame: LocalFrame, points: Sequence[Point]) -> list[LatLon]:
    """Local ``(x_east_m, y_north_m)`` points as ``(lat_deg, lon_deg)``."""
    if not points:
        return []
    lats, lons = frame.to_latlon(np.array([p[0] for p in points]), np.array([p[1] for p in points]))
    return [(float(lat), float(lon)) for lat, lon in zip(np.atleast_1d(lats), np.atleast_1d(lons),
                                                         strict=True)]


# --- the GeoJSON format --------------------------------------------------------------------


class _Ring:
    """One polygon ring read from the file: geographic positions plus their field paths."""

    def __init__(self, path: str, positions: list[LatLon], paths: list[str]) -> None:
        self.path = path
        self.positions = positions
        self.paths = paths


def _found(data: dict[str, Any], key: str) -> dict[str, Any]:
    """``value=data[key]`` for a MapError when the key is there: a missing key has no value."""
    return {"value": data[key]} if key in data else {}


def _parse_ring_list(value: object, path: str, what: str) -> _Ring:
    """The single exterior ring of a Polygon's ``coordinates`` (holes are an error)."""
    rings = check_list(value, path)
    if not rings:
        raise MapError("a Polygon needs at least one ring", field=path)
    if len(rings) > 1:
        raise MapError(
            f"{what} polygons with holes are not supported ({len(rings) - 1} hole(s)); "
            "split the shape into simple polygons",
            field=path,
        )
    ring_path = join_path(path, 0)
    positions, paths = [], []
    for i, raw in enumerate(check_list(rings[0], ring_path)):
        point_path = join_path(ring_path, i)
        lat_deg, lon_deg, _alt_m = check_position(raw, point_path, lat_first=False)
        positions.append((lat_deg, lon_deg))
        paths.append(point_path)
    return _Ring(ring_path, positions, paths)


def parse_geojson(
    data: object, *, source: str | None = None, origin: GeoOrigin | None = None
) -> Map:
    """A :class:`Map` from a decoded GeoJSON FeatureCollection (see the module docstring).

    Parameters
    ----------
    data
        The decoded JSON.
    source
        File name put into errors; ``None`` for in-memory data.
    origin
        The geographic point of local (0, 0); overrides an ``origin`` feature.

    Returns
    -------
    Map
        In local metres around the chosen origin, which the map carries as ``origin``.

    >>> m = parse_geojson({"type": "FeatureCollection", "features": [
    ...     {"type": "Feature", "properties": {"role": "origin"},
    ...      "geometry": {"type": "Point", "coordinates": [5.0, 52.0]}},
    ...     {"type": "Feature", "properties": {"role": "start"},
    ...      "geometry": {"type": "Point", "coordinates": [5.0, 52.001]}}]})
    >>> m.origin, round(m.start[1], 2)
    (GeoOrigin(lat_deg=52.0, lon_deg=5.0, alt_m=0.0), 111.27)
    """
    try:
        return _parse(data, origin)
    except MapError as err:
        raise err.with_source(source) if source else err from None


def _parse(data: object, origin: GeoOrigin | None) -> Map:
    top = check_object(data, "", required=("type", "features"), allow_unknown=True)
    if top["type"] != "FeatureCollection":
        raise MapError("a GeoJSON map must be a FeatureCollection", field="type",
                       value=top["type"])
    features = check_list(top["features"], "features")
    if not features:
        raise MapError("the FeatureCollection has no features", field="features")

    boundary: _Ring | None = None
    obstacles: list[tuple[str, str, _Ring]] = []  # (id, feature path, ring)
    points: dict[str, tuple[str, tuple[float, float, float]]] = {}  # role -> (path, position)
    obstacle_features = 0
    for index, raw_feature in enumerate(features):
        path = f"features[{index}]"
        # Foreign members (bbox, title, styling, ...) are legal GeoJSON, hence allow_unknown.
        feature = check_object(raw_feature, path, required=("type", "geometry"),
                               allow_unknown=True)
        if feature["type"] != "Feature":
            raise MapError("expected a Feature", field=join_path(path, "type"),
                           value=feature["type"])
        properties_path = join_path(path, "properties")
        raw_properties = feature.get("properties")
        properties = {} if raw_properties is None else check_object(
            raw_properties, properties_path, allow_unknown=True)
        geometry_path = join_path(path, "geometry")
        geometry = check_object(feature["geometry"], geometry_path,
                                required=("type", "coordinates"), allow_unknown=True)
        geometry_type = geometry["type"]
        coordinates_path = join_path(geometry_path, "coordinates")
        coordinates = geometry["coordinates"]
        role_path = join_path(properties_path, "role")
        role = properties.get("role")

        if geometry_type in ("Polygon", "MultiPolygon"):
            if role not in _POLYGON_ROLES:
                raise MapError(
                    f"a {geometry_type} feature needs properties.role "
                    f"{' or '.join(repr(r) for r in _POLYGON_ROLES)}",
                    field=role_path, **_found(properties, "role"))
            if role == "boundary":
                if geometry_type != "Polygon":
                    raise MapError("the boundary must be a single Polygon",
                                   field=join_path(geometry_path, "type"), value=geometry_type)
                if boundary is not None:
                    raise MapError(f"more than one boundary (also {boundary.path})",
                                   field=role_path, value=role)
                boundary = _parse_ring_list(coordinates, coordinates_path, "boundary")
                continue
            obstacle_features += 1
            raw_id = properties.get("id", feature.get("id"))
            if raw_id is None:
                base_id = f"obstacle-{obstacle_features}"
            elif isinstance(raw_id, (int, float)) and not isinstance(raw_id, bool):
                base_id = str(raw_id)  # RFC 7946 allows numeric feature ids
            else:
                id_path = (join_path(properties_path, "id") if "id" in properties
                           else join_path(path, "id"))
                base_id = check_string(raw_id, id_path)
            if geometry_type == "Polygon":
                obstacles.append(
                    (base_id, path, _parse_ring_list(coordinates, coordinates_path, "obstacle")))
            else:
                parts = check_list(coordinates, coordinates_path)
                if not parts:
                    raise MapError("a MultiPolygon needs at least one polygon",
                                   field=coordinates_path)
                for part, part_coordinates in enumerate(parts):
                    ring = _parse_ring_list(part_coordinates, join_path(coordinates_path, part),
                                            "obstacle")
                    obstacles.append((f"{base_id}-{part + 1}", path, ring))
        elif geometry_type == "Point":
            if role not in _POINT_ROLES:
                raise MapError(
                    "a Point feature needs properties.role "
                    f"{', '.join(repr(r) for r in _POINT_ROLES[:-1])} or {_POINT_ROLES[-1]!r}",
                    field=role_path, **_found(properties, "role"))
            assert isinstance(role, str)
            if role in points:
                raise MapError(f"more than one {role} point (also {points[role][0]})",
                               field=role_path, value=role)
            points[role] = (path, check_position(coordinates, coordinates_path, lat_first=False))
        else:
            raise MapError(
                "unsupported geometry type; use Polygon or MultiPolygon for obstacles and the "
                "boundary, Point for start, goal and origin",
                field=join_path(geometry_path, "type"), value=geometry_type)

    if origin is not None:
        origin_note = "the origin was given by the caller"
    elif "origin" in points:
        origin_note = f"the origin is {points['origin'][0]}"
    else:
        origin_note = "the origin is the centre of the features' bounding box"
    if origin is None:
        origin = _choose_origin(boundary, obstacles, points)
    frame = LocalFrame(origin)

    def local_polygon(ring: _Ring) -> Polygon:
        check_not_collinear(ring.positions, ring.path)
        local = to_local_points(frame, ring.positions, ring.paths, origin_note=origin_note)
        return make_polygon(local, ring.path)

    seen: dict[str, str] = {}
    built: list[Obstacle] = []
    for obstacle_id, feature_path, ring in obstacles:
        if obstacle_id in seen:
            raise MapError(f"duplicate obstacle id (also {seen[obstacle_id]})",
                           field=feature_path, value=obstacle_id)
        seen[obstacle_id] = feature_path
        built.append(Obstacle(obstacle_id, local_polygon(ring)))

    def local_point(role: str) -> Point | None:
        if role not in points:
            return None
        path, (lat_deg, lon_deg, _alt_m) = points[role]
        return to_local_points(frame, [(lat_deg, lon_deg)], [f"{path}.geometry.coordinates"],
                               origin_note=origin_note)[0]

    raw_name = top.get("name")
    return Map.create(
        built,
        boundary=None if boundary is None else local_polygon(boundary),
        start=local_point("start"),
        goal=local_point("goal"),
        origin=origin,
        name=raw_name if isinstance(raw_name, str) and raw_name.strip() else None,
    )


def _choose_origin(
    boundary: _Ring | None,
    obstacles: list[tuple[str, str, _Ring]],
    points: dict[str, tuple[str, tuple[float, float, float]]],
) -> GeoOrigin:
    if "origin" in points:
        lat_deg, lon_deg, alt_m = points["origin"][1]
        return GeoOrigin(lat_deg, lon_deg, alt_m)
    if boundary is not None:
        positions = boundary.positions
    elif obstacles:
        positions = [p for _, _, ring in obstacles for p in ring.positions]
    else:
        positions = [(lat, lon) for _, (lat, lon, _alt) in points.values()]
    if not positions:
        raise MapError("no positions to place the map origin at", field="features")
    lat_deg, lon_deg = bounding_box_centre(positions)
    return GeoOrigin(lat_deg, lon_deg, 0.0)


def _ring_coordinates(frame: LocalFrame, polygon: Polygon, path: str) -> list[list[float]]:
    points = [(x, y) for x, y in polygon_points(polygon, path)]
    ring = [[lon, lat] for lat, lon in from_local_points(frame, points)]
    # RFC 7946 rings are closed; the exterior stays counter-clockwise (the right-hand rule),
    # since east/north and lon/lat have the same handedness.
    return [*ring, ring[0]]


def _feature(role: str, geometry: dict[str, Any], **properties: str) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"role": role, **properties}, "geometry": geometry}


def dump_geojson(map: Map) -> dict[str, Any]:
    """``map`` as a JSON-ready GeoJSON FeatureCollection; needs ``map.origin``.

    The origin is written as an ``origin`` feature, so :func:`parse_geojson` reads the map back
    in the same local frame (to well under a millimetre).

    Raises
    ------
    MapError
        If the map has no origin: without one, local metres have no latitude/longitude.
    """
    if map.origin is None:
        raise MapError("a map without an origin cannot be written as GeoJSON "
                       "(set origin to the geographic point of local (0, 0))", field="origin")
    frame = LocalFrame(map.origin)
    o = map.origin
    features = [_feature("origin", {"type": "Point", "coordinates": [o.lon_deg, o.lat_deg,
                                                                     o.alt_m]})]
    if map.boundary is not None:
        features.append(_feature("boundary", {
            "type": "Polygon", "coordinates": [_ring_coordinates(frame, map.boundary, "boundary")],
        }))
    for i, obs in enumerate(map.obstacles):
        features.append(_feature("obstacle", {
            "type": "Polygon",
            "coordinates": [_ring_coordinates(frame, obs.polygon, f"obstacles[{i}]")],
        }, id=obs.id))
    for role, point in (("start", map.start), ("goal", map.goal)):
        if point is not None:
            ((lat_deg, lon_deg),) = from_local_points(frame, [point])
            features.append(_feature(role, {"type": "Point", "coordinates": [lon_deg, lat_deg]}))
    out: dict[str, Any] = {"type": "FeatureCollection"}
    if map.name is not None:
        out["name"] = map.name
    out["features"] = features
    return out
