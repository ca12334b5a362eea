"""The GeoJSON map format (RFC 7946), and the geographic helpers the .plan reader shares.

A GeoJSON map is a ``FeatureCollection``; each feature may say what it is in
``properties.role``:

==============  =======================  =====================================================
role            geometry                 meaning
==============  =======================  =====================================================
``obstacle``    Polygon or MultiPolygon  a static obstacle; its id is ``properties.id``, else
                                         its name (below), else the feature's ``id``; a
                                         MultiPolygon gives one obstacle per part, ids
                                         ``<id>-1``, ``<id>-2``, ...
``boundary``    Polygon                  the field boundary (at most one); each hole in it (a
                                         pond in the field) is an obstacle,
                                         ``<name> hole 1``, ``<name> hole 2``, ...
``start``       Point                    the route start (at most one)
``goal``        Point                    the route goal (at most one)
``origin``      Point                    the geographic point of local (0, 0); its optional
                                         altitude becomes the origin's ``alt_m``
==============  =======================  =====================================================

A feature's name is the first non-empty string of its ``name``, ``Name``, ``NAME`` and
``title`` properties (geojson.io, QGIS and most GIS tools write one of them).

Files without roles (as geojson.io and QGIS write them) are read by one rule, which applies
to every feature without a ``role`` (an explicit ``role`` always wins, so a file may mix both):

* of the polygons, the one that contains every other polygon of the file (and the start and
  goal points) is the boundary (a Polygon, or a MultiPolygon of one part), unless the file
  has a ``boundary`` already;
* every other polygon is an obstacle; when no polygon contains all the others, all are
  obstacles and the map has no boundary;
* a Point named ``start`` or ``home`` is the start, one named ``goal`` the goal (any case);
  other points are not read, nor are lines (a LineString such as a route drawn on the map).

An obstacle feature with a ``clearance_m`` property already holds that much clearance around
the real obstacle (rover-nfs writes one so: :mod:`rover_nfs.maps.inflated`); it is read with
that :attr:`~rover_nfs.maps.model.Obstacle.inflated_m`, so as not to be grown twice.

What the rule decided is in the map's ``notes`` (``rover-nfs plan`` prints them), and so are
obstacle names that more than one obstacle had: the second ``Tree`` is ``Tree (2)``, the
third ``Tree (3)``, in file order. Duplicate explicit ids remain an error.

A circle (a fence's circle zone: an obstacle, or the boundary) is written as the Polygon that
stands for it (the circumscribed regular polygon of an obstacle, the inscribed one of the
boundary), which every GIS tool shows, with the property ``"circle": {"center": [lon, lat],
"radius_m": r}``; read back, that property makes the feature the circle again
(:class:`~rover_nfs.maps.model.Circle`), its centre checked to lie in the polygon drawn.

Positions are ``[lon, lat]`` or ``[lon, lat, alt]`` (RFC 7946 order, degrees) in WGS 84; a
``crs`` member (which QGIS writes) must name WGS 84. The altitude of vertices is ignored. Rings
may be closed or not; obstacles with holes are rejected. Unnamed obstacles get ``obstacle-N``,
N counting obstacle features from 1. Errors name the feature by index and name, and positions
in latitude/longitude.

The local frame's origin is, in order of preference: the ``origin`` argument of
:func:`parse_geojson`, the ``origin`` feature, or the centre of the bounding box of the
boundary (of all obstacles when there is no boundary, of the start and goal when there are
neither), at altitude 0. The map's ``origin_source`` says which (``"the origin point,
features[0]"``, ``"the centre of the boundary's bounding box, at altitude 0"``, ...), and
``start_source`` / ``goal_source`` name the point features.

Every point must lie within :data:`MAX_DISTANCE_FROM_ORIGIN_M` of the origin. Positions
written ``[lat, lon]`` are caught and named as such, with the fix (:data:`GEOJSON_AXES_FIX`):
a second value outside [-90, 90] that would be a good longitude, or a feature far from the
rest of the map (the origin point, the boundary) that with its two values swapped would lie
among it.

No I/O here: :func:`parse_geojson` takes decoded JSON, :func:`dump_geojson` returns a dict.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from typing import Any

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.inflated import GEOJSON_PROPERTY, held_note, read_mark
from rover_nfs.maps.local_json import (
    MAX_LOCAL_DISTANCE_M,
    check_list,
    check_number,
    check_object,
    check_string,
    join_path,
    polygon_points,
)
from rover_nfs.maps.model import (
    Circle,
    Map,
    Obstacle,
    Point,
    make_polygon,
    polygons_of_rings_or_none,
)
from rover_nfs.text import format_number, short_number

__all__ = ["GEOJSON_AXES_FIX", "MAX_DISTANCE_FROM_ORIGIN_M", "dump_geojson",
           "local_polygons_or_none", "parse_geojson"]

MAX_DISTANCE_FROM_ORIGIN_M = MAX_LOCAL_DISTANCE_M
"""How far (m) a map point may lie from the origin: the tangent-plane frame is exact to the
millimetre over tens of kilometres, and a rover field is far smaller. A point further out is
almost always a typo or swapped latitude/longitude. The same limit as a local map's."""

GEOJSON_AXES_FIX = "GeoJSON is [lon, lat] (RFC 7946 §3.1.1): swap the two values"
"""The fix named whenever GeoJSON positions look written [lat, lon]."""

_EARTH_RADIUS_M = 6_371_008.8  # mean radius: the sphere is within 0.5 % of WGS84 distances
#: Slack on the distance limits when they are measured on the sphere, so that a point the
#: ellipsoidal frame puts just inside a limit is never called outside it.
_SPHERE_SLACK = 1.01

_POLYGON_ROLES = ("obstacle", "boundary")
#: Geometry types that are lines: no area, so no role of a map (one without a role is not read).
_LINE_TYPES = ("LineString", "MultiLineString")
_POINT_ROLES = ("start", "goal", "origin")
#: The properties a feature's name is taken from, in order (see the module docstring).
_NAME_KEYS = ("name", "Name", "NAME", "title")
#: Point names the role rule reads (lower case), and the role each gives.
_POINT_NAMES = {"start": "start", "home": "start", "goal": "goal"}
#: ``crs`` names that mean WGS 84 longitude/latitude (RFC 7946 dropped the member; GDAL and
#: QGIS still write it).
_WGS84_CRS_NAMES = ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84",
                    "urn:ogc:def:crs:EPSG::4326", "EPSG:4326", "CRS84")
_LATLON_DECIMALS = 7  # 1e-7 degrees is about a centimetre
LatLon = tuple[float, float]


# --- geographic helpers shared with the .plan reader ---------------------------------------


def axes_fix(lat_first: bool) -> str:
    """What to do about a position whose two values look swapped, in the format's terms."""
    if lat_first:
        return "a QGroundControl .plan is [lat, lon]: swap the two values"
    return GEOJSON_AXES_FIX


def check_position(value: object, path: str, *, lat_first: bool, label: str | None = None
                   ) -> tuple[float, float, float]:
    """``(lat_deg, lon_deg, alt_m)`` from a JSON position.

    The position is ``[lon, lat]`` (GeoJSON) or, with ``lat_first``, ``[lat, lon]`` (QGC);
    an optional third element is the altitude, 0 when missing. Latitudes must lie in
    [-90, 90] degrees and longitudes in [-180, 180]. A latitude out of range that would be a
    good longitude, beside a longitude that would be a good latitude, is said to look swapped;
    ``label`` (``"the obstacle 'pond'"``) names in that message what the position belongs to.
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
        reason = f"latitude must be within [-90, 90] degrees (positions are {order})"
        if -180.0 <= lat_deg <= 180.0 and -90.0 <= lon_deg <= 90.0:
            swapped_order = "[lon, lat]" if lat_first else "[lat, lon]"
            owner = f" of {label}" if label else ""
            reason += (f": the position {_show(value)}{owner} looks written {swapped_order}, "
                       f"but {axes_fix(lat_first)}")
        raise MapError(reason, field=join_path(path, lat_index), value=value[lat_index])
    if not -180.0 <= lon_deg <= 180.0:
        raise MapError(f"longitude must be within [-180, 180] degrees (positions are {order})",
                       field=join_path(path, lon_index), value=value[lon_index])
    return lat_deg, lon_deg, alt_m


def _show(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def great_circle_m(lat_deg: float, lon_deg: float, lats_deg: Sequence[float] | np.ndarray,
                   lons_deg: Sequence[float] | np.ndarray) -> np.ndarray:
    """Distances (m) on the mean sphere from one point to many, valid anywhere on Earth.

    The local frame's east/north distance shrinks again past a quarter of the globe (a point
    near the antipode projects near the origin), so far-apart points are measured here.
    """
    lat1 = math.radians(lat_deg)
    lat2 = np.radians(np.asarray(lats_deg, dtype=float))
    dlat = lat2 - lat1
    dlon = np.radians(np.asarray(lons_deg, dtype=float) - lon_deg)
    h = np.sin(dlat / 2.0) ** 2 + math.cos(lat1) * np.cos(lat2) * np.sin(dlon / 2.0) ** 2
    return np.asarray(2.0 * _EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(h, 0.0, 1.0))))


def bounding_box_centre(positions: Sequence[LatLon] | np.ndarray) -> LatLon:
    """The centre ``(lat_deg, lon_deg)`` of the bounding box of ``positions``.

    A box that is narrower across the antimeridian than across Greenwich is taken that way, so
    that a field on 180° longitude does not get an origin on the other side of the Earth.

    >>> bounding_box_centre([(10.0, 179.0), (12.0, -179.0)])
    (11.0, 180.0)
    """
    latlon = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    lats, lons = latlon[:, 0], latlon[:, 1]
    lat_centre = float(lats.min() + lats.max()) / 2.0
    lon_centre = float(lons.min() + lons.max()) / 2.0
    wrapped = lons % 360.0  # the same points, longitudes in [0, 360)
    if wrapped.max() - wrapped.min() < lons.max() - lons.min():
        lon_centre = float(wrapped.min() + wrapped.max()) / 2.0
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
    lat_first: bool | None = None,
) -> list[Point]:
    """``positions`` ``(lat_deg, lon_deg)`` in local metres, each checked to be near the origin.

    ``paths`` name the positions in errors; ``origin_note`` says there where the origin came
    from. With ``lat_first`` (the file's order: True for QGC, False for GeoJSON), a point far
    out that would lie near the origin with its two values swapped is said to look swapped.
    """
    if not positions:
        return []
    lats = np.array([lat for lat, _ in positions])
    lons = np.array([lon for _, lon in positions])
    xs, ys = frame.to_local(lats, lons)
    points = [(float(x), float(y)) for x, y in zip(np.atleast_1d(xs), np.atleast_1d(ys),
                                                   strict=True)]
    o = frame.origin
    sphere_m = great_circle_m(o.lat_deg, o.lon_deg, lats, lons)
    for (x, y), path, (lat, lon), around_m in zip(points, paths, positions, sphere_m,
                                                  strict=True):
        distance_m = math.hypot(x, y)
        if around_m > _SPHERE_SLACK * MAX_DISTANCE_FROM_ORIGIN_M:
            distance_m = max(distance_m, float(around_m))  # past where the plane holds
        if distance_m > MAX_DISTANCE_FROM_ORIGIN_M:
            fix = "check the latitude/longitude order and the origin"
            if lat_first is not None and -90.0 <= lon <= 90.0:
                swapped_m = float(great_circle_m(o.lat_deg, o.lon_deg, [lon], [lat])[0])
                if swapped_m <= _SPHERE_SLACK * MAX_DISTANCE_FROM_ORIGIN_M:
                    fix = (f"with its two values swapped it would lie {swapped_m / 1000.0:.1f} "
                           f"km from it, so it looks written in the wrong order: "
                           f"{axes_fix(lat_first)}")
            raise MapError(
                f"point ({latlon_text(lat, lon)}) is {distance_m / 1000.0:.1f} km from the "
                f"map origin (limit {short_number(MAX_DISTANCE_FROM_ORIGIN_M / 1000.0)} km"
                + (f"; {origin_note}" if origin_note else "")
                + f"); {fix}",
                field=path,
            )
    return points


def geographic_frame(map: Map, format_name: str) -> LocalFrame:
    """The frame of ``map``'s origin, for a writer of latitudes and longitudes, or an error
    saying the map cannot be written as ``format_name`` without an origin."""
    if map.origin is None:
        raise MapError(f"a map without an origin cannot be written as {format_name} "
                       "(set origin to the geographic point of local (0, 0))", field="origin")
    return LocalFrame(map.origin)


def latlon_text(lat_deg: float, lon_deg: float) -> str:
    """``lat -35.3632000, lon 149.1652000``: a position as errors show it, never an exponent."""
    return (f"lat {format_number(lat_deg, f'.{_LATLON_DECIMALS}f')}, "
            f"lon {format_number(lon_deg, f'.{_LATLON_DECIMALS}f')}")


def from_local_points(frame: LocalFrame, points: Sequence[Point]) -> list[LatLon]:
    """Local ``(x_east_m, y_north_m)`` points as ``(lat_deg, lon_deg)``."""
    if not points:
        return []
    lats, lons = frame.to_latlon(np.array([p[0] for p in points]), np.array([p[1] for p in points]))
    return [(float(lat), float(lon)) for lat, lon in zip(np.atleast_1d(lats), np.atleast_1d(lons),
                                                         strict=True)]


# --- the GeoJSON format --------------------------------------------------------------------


class _Ring:
    """One polygon ring read from the file: geographic positions plus their field paths.

    A ring whose positions are plainly typed (lists of numbers) keeps them as written
    (``raw``) until they are needed: :func:`_fill_latlon` checks and converts the positions of
    many rings at once, and the lists of positions and of field paths are made only when asked
    for (by an error, or a slow check). A file of 10,000 obstacles has over 100,000 positions,
    and a Python call for each cost seconds.
    """

    def __init__(self, path: str, positions: list[LatLon] | None = None,
                 paths: list[str] | None = None, *, raw: list[list[Any]] | None = None,
                 label: str | None = None) -> None:
        self.path = path
        self.label = label
        self._raw = raw
        self._positions = positions
        self._paths = paths
        self._latlon: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self._raw) if self._raw is not None else len(self.positions)

    @property
    def positions(self) -> list[LatLon]:
        """``(lat_deg, lon_deg)`` of each point, in file order, each checked (an error names
        the point)."""
        if self._positions is None:
            assert self._raw is not None
            self._positions = [
                check_position(raw, join_path(self.path, i), lat_first=False,
                               label=self.label)[:2]
                for i, raw in enumerate(self._raw)]
        return self._positions

    @property
    def paths(self) -> list[str]:
        """The field path of each point (``features[3].geometry.coordinates[0][5]``)."""
        if self._paths is None:
            self._paths = [join_path(self.path, i) for i in range(len(self))]
        return self._paths

    @property
    def latlon(self) -> np.ndarray:
        """The positions as an (n, 2) array of latitude, longitude."""
        if self._latlon is None:
            _fill_latlon([self])
        assert self._latlon is not None
        return self._latlon

    def first(self) -> tuple[str, LatLon]:
        """The first point's field path and position (checked)."""
        if self._latlon is not None:
            lat_deg, lon_deg = self._latlon[0].tolist()
            return join_path(self.path, 0), (lat_deg, lon_deg)
        if self._positions is None and self._raw is not None:
            lat_deg, lon_deg, _alt_m = check_position(
                self._raw[0], join_path(self.path, 0), lat_first=False, label=self.label)
            return join_path(self.path, 0), (lat_deg, lon_deg)
        return self.paths[0], self.positions[0]


def _clearly_areal(latlon: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """For each ring (``counts`` points each, in turn, in ``latlon``), whether its points in
    degrees plainly span an area: its shoelace area is far from zero for its size. False
    means "not plainly" (collinear points, fewer than three distinct ones, a bow-tie whose
    lobes cancel): the caller then checks that ring exactly. Longitudes are taken around the
    ring's first, so that a ring on the antimeridian stays whole."""
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    first_lon = np.repeat(latlon[starts, 1], counts)
    x = (latlon[:, 1] - first_lon + 180.0) % 360.0 - 180.0
    y = latlon[:, 0]
    following = np.arange(1, len(x) + 1)
    following[np.cumsum(counts) - 1] = starts  # each ring's last point goes on to its first
    twice_area = np.add.reduceat(x * y[following] - x[following] * y, starts)
    width = np.maximum.reduceat(x, starts) - np.minimum.reduceat(x, starts)
    height = np.maximum.reduceat(y, starts) - np.minimum.reduceat(y, starts)
    return np.asarray(np.abs(twice_area) > 1e-9 * width * height) & (width * height > 0.0)


def _fill_latlon(rings: Sequence[_Ring]) -> None:
    """Give every ring of ``rings`` its :attr:`_Ring.latlon`, converting the positions of all
    of them in one go when all are plainly good (finite, the latitude within [-90, 90] and
    the longitude within [-180, 180] degrees: :func:`check_position`'s checks); else ring by
    ring, so that the first bad position in file order is the error, named."""
    todo = [ring for ring in rings if ring._latlon is None]
    plain = [ring for ring in todo if ring._raw is not None and ring._positions is None]
    if plain:
        points: list[Any] = list(itertools.chain.from_iterable(ring._raw for ring in plain
                                                               if ring._raw is not None))
        lon_lat: np.ndarray | None = None
        try:
            if set(map(len, points)) == {2}:
                lon_lat = np.array(list(itertools.chain.from_iterable(points)),
                                   dtype=np.float64).reshape(-1, 2)
            else:  # altitudes, checked to be finite, then dropped
                lon_lat = np.array([p[:2] for p in points], dtype=np.float64)
                altitudes = np.array([p[2] for p in points if len(p) == 3], dtype=np.float64)
                if not np.isfinite(altitudes).all():
                    lon_lat = None
        except OverflowError:  # an integer too large for a float
            lon_lat = None
        if lon_lat is not None and np.isfinite(lon_lat).all() and (
                np.abs(lon_lat[:, 1]) <= 90.0).all() and (np.abs(lon_lat[:, 0]) <= 180.0).all():
            latlon = lon_lat[:, ::-1]
            at = 0
            for ring in plain:
                n = len(ring)
                ring._latlon = latlon[at:at + n]
                at += n
    for ring in todo:
        if ring._latlon is None:
            ring._latlon = np.array(ring.positions, dtype=np.float64).reshape(-1, 2)


def _plain(raw_ring: object) -> bool:
    """True when ``raw_ring`` is a list of lists of two or three ints and floats (no
    booleans): positions :func:`_fill_latlon` may convert all at once."""
    if type(raw_ring) is not list or not raw_ring or not set(map(type, raw_ring)) <= {list}:
        return False
    if not set(map(len, raw_ring)) <= {2, 3}:
        return False
    # type(), not isinstance(): bool is an int subclass, and ``true`` is no coordinate.
    return set(map(type, itertools.chain.from_iterable(raw_ring))) <= {int, float}


class _Placed:
    """Where one feature lies, for the check that its axes agree with the others': its first
    position (an actual point of the map) as read, and as written in the file."""

    def __init__(self, label: str, path: str, position: LatLon | None, written: object,
                 ring: _Ring | None = None) -> None:
        self.label = label
        self._path = path
        self._position = position
        self.written = written
        self._ring = ring  # the position is its first, read when first needed

    @property
    def path(self) -> str:
        return self._path if self._ring is None else self._ring.first()[0]

    @property
    def position(self) -> LatLon:
        if self._position is None:
            assert self._ring is not None
            self._position = self._ring.first()[1]
        return self._position

    @property
    def swapped(self) -> LatLon | None:
        """The position with its two values exchanged, if that is a position at all."""
        lat_deg, lon_deg = self.position
        return (lon_deg, lat_deg) if -90.0 <= lon_deg <= 90.0 else None

    def describe(self) -> str:
        return f"{self.label} ({self.path})"


def _found(data: dict[str, Any], key: str) -> dict[str, Any]:
    """``value=data[key]`` for a MapError when the key is there: a missing key has no value."""
    return {"value": data[key]} if key in data else {}


def _parse_rings(value: object, path: str, label: str) -> list[_Ring]:
    """Every ring of a Polygon's ``coordinates``: the exterior, then the holes."""
    rings = check_list(value, path)
    if rings and all(map(_plain, rings)):
        return [_Ring(join_path(path, r), raw=raw, label=label) for r, raw in enumerate(rings)]
    if not rings:
        raise MapError("a Polygon needs at least one ring", field=path)
    parsed = []
    for r, raw_ring in enumerate(rings):
        ring_path = join_path(path, r)
        positions, paths = [], []
        for i, raw in enumerate(check_list(raw_ring, ring_path)):
            point_path = join_path(ring_path, i)
            lat_deg, lon_deg, _alt_m = check_position(raw, point_path, lat_first=False,
                                                      label=label)
            positions.append((lat_deg, lon_deg))
            paths.append(point_path)
        parsed.append(_Ring(ring_path, positions, paths))
    return parsed


def _no_holes(value: object, path: str, what: str) -> None:
    """Refuse a polygon of ``what`` (an obstacle) with holes: only the boundary may have them."""
    rings = value if isinstance(value, list) else []
    if len(rings) > 1:
        raise MapError(
            f"{what} polygons with holes are not supported ({len(rings) - 1} hole(s)); "
            "split the shape into simple polygons",
            field=path,
        )


def _parse_ring_list(value: object, path: str, what: str, label: str) -> _Ring:
    """The single exterior ring of a Polygon's ``coordinates`` (holes are an error)."""
    _no_holes(value, path, what)
    return _parse_rings(value, path, label)[0]


def _placed(label: str, ring: _Ring, raw_coordinates: Any) -> _Placed | None:
    """The first position of ``ring``, with how it was written (``raw_coordinates`` is the
    Polygon's ``coordinates``, already checked)."""
    if not len(ring):
        return None
    return _Placed(label, "", None, raw_coordinates[0][0], ring)


def parse_geojson(
    data: object, *, source: str | None = None, origin: GeoOrigin | None = None,
    labels: Sequence[str] | None = None,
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
    labels
        What errors, notes and sources call each feature instead of ``features[i]``: for a
        reader of another format that hands its features over as GeoJSON (a KML's
        ``Placemark 'Pond' (line 42)``). Field paths inside a feature follow its label.

    Returns
    -------
    Map
        In local metres around the chosen origin, which the map carries as ``origin``, with
        ``origin_source`` saying how it was chosen and ``notes`` what the role rule decided.

    >>> m = parse_geojson({"type": "FeatureCollection", "features": [
    ...     {"type": "Feature", "properties": {"role": "origin"},
    ...      "geometry": {"type": "Point", "coordinates": [5.0, 52.0]}},
    ...     {"type": "Feature", "properties": {"role": "start"},
    ...      "geometry": {"type": "Point", "coordinates": [5.0, 52.001]}}]})
    >>> m.origin, m.origin_source, round(m.start[1], 2)
    (GeoOrigin(lat_deg=52.0, lon_deg=5.0, alt_m=0.0), 'the origin point, features[0]', 111.27)
    """
    try:
        return _parse(data, origin, labels)
    except MapError as err:
        raise err.with_source(source) if source else err from None


def _feature_name(properties: dict[str, Any]) -> str | None:
    """The first non-empty string (or number) among the name properties, stripped."""
    for key in _NAME_KEYS:
        value = properties.get(key)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = short_number(value, 6)
        if isinstance(value, str) and value.strip():
            return value.strip()
    return None


class _Feature:
    """One feature of the collection, its parts checked as far as every kind needs, with the
    field paths the kind-specific readers name in their errors."""

    def __init__(self, index: int, raw_feature: object, label: str | None = None) -> None:
        self.path = f"features[{index}]" if label is None else label
        # Foreign members (bbox, title, styling, ...) are legal GeoJSON, hence allow_unknown.
        self.feature = check_object(raw_feature, self.path, required=("type", "geometry"),
                                    allow_unknown=True)
        if self.feature["type"] != "Feature":
            raise MapError("expected a Feature", field=join_path(self.path, "type"),
                           value=self.feature["type"])
        raw_properties = self.feature.get("properties")
        # check_object only for what is not plainly right: it is there to name the mistake.
        self.properties = raw_properties if type(raw_properties) is dict else (
            {} if raw_properties is None else check_object(
                raw_properties, self.properties_path, allow_unknown=True))
        self.name = _feature_name(self.properties)
        geometry = self.feature["geometry"]
        if type(geometry) is not dict or "type" not in geometry or "coordinates" not in geometry:
            geometry = check_object(geometry, self.geometry_path,
                                    required=("type", "coordinates"), allow_unknown=True)
        self.geometry_type = geometry["type"]
        self.coordinates = geometry["coordinates"]
        self.role = self.properties.get("role")
        # Set by the role rule: the role was not in the file, and the rings it read (one list
        # of rings per polygon part), so that the readers need not read them again.
        self.by_rule = False
        self.parts: list[list[_Ring]] | None = None

    # The field paths errors name: made when one is raised (a file of 10,000 obstacles
    # would otherwise make 40,000 strings for nothing).
    @property
    def properties_path(self) -> str:
        return f"{self.path}.properties"

    @property
    def geometry_path(self) -> str:
        return f"{self.path}.geometry"

    @property
    def coordinates_path(self) -> str:
        return f"{self.path}.geometry.coordinates"

    @property
    def role_path(self) -> str:
        return f"{self.path}.properties.role"

    def describe(self) -> str:
        """``'Pond' (features[3])``, or ``features[3]`` for a feature without a name."""
        return f"{self.name!r} ({self.path})" if self.name else self.path

    def title(self) -> str:
        """``'Pond'``, or ``features[3]`` for a feature without a name: for notes."""
        return repr(self.name) if self.name else self.path

    def polygon_parts(self, label: str | None = None) -> list[list[_Ring]]:
        """The rings of each part of this Polygon or MultiPolygon, read once; ``label`` names
        the feature in errors (default: ``the polygon 'Pond' (features[3])``)."""
        if self.parts is None:
            label = label or f"the polygon {self.describe()}"
            if self.geometry_type == "Polygon":
                self.parts = [_parse_rings(self.coordinates, self.coordinates_path, label)]
            else:
                raw_parts = check_list(self.coordinates, self.coordinates_path)
                self.parts = [_parse_rings(raw, join_path(self.coordinates_path, i), label)
                              for i, raw in enumerate(raw_parts)]
        return self.parts


class _Collected:
    """What the features of one file give, in file order, before the frame is chosen."""

    def __init__(self) -> None:
        self.boundary: _Ring | None = None
        self.boundary_feature = ""  # the boundary feature's path
        # (id, feature path, ring, whether the id is a name that may be made unique)
        self.obstacles: list[tuple[str, str, _Ring, bool]] = []
        # role -> (feature path, (lat_deg, lon_deg, alt_m))
        self.points: dict[str, tuple[str, tuple[float, float, float]]] = {}
        self.placed: list[_Placed] = []  # one per feature, in file order
        self.read_rings: list[_Ring] = []  # every polygon ring, in file order
        self.obstacle_features = 0
        self.notes: list[str] = []
        # feature path -> (lat_deg, lon_deg, radius_m): a Polygon that stands for a circle
        self.circles: dict[str, tuple[float, float, float]] = {}
        # feature path -> the clearance its obstacles already hold (``clearance_m``)
        self.held: dict[str, float] = {}

    def place(self, first: _Placed | None) -> None:
        self.placed.extend([first] if first else [])

    def rings(self) -> list[_Ring]:
        """Every ring read so far, in file order."""
        return self.read_rings


def _parse(data: object, origin: GeoOrigin | None, labels: Sequence[str] | None) -> Map:
    top, raw_features = _feature_list(data)
    features = [_Feature(index, raw, None if labels is None else labels[index])
                for index, raw in enumerate(raw_features)]
    collected = _Collected()
    try:
        collected.notes.extend(_apply_role_rule(features))
        for feature in features:
            if feature.role is None and feature.geometry_type == "Point" and feature.by_rule:
                continue  # a point the rule does not read (the notes say so)
            _read_feature(collected, feature)
        # Every position at once (the checks below read them ring by ring).
        _fill_latlon(collected.rings())
        _check_axes_agree(collected.placed, origin)
        return _build_map(top, collected, origin)
    except MapError as err:
        raise _naming(err, features) from None


_FEATURE_FIELD = re.compile(r"^features\[(\d+)\]")


def _naming(err: MapError, features: list[_Feature]) -> MapError:
    """``err`` with the name of the feature its field is in added to its reason (the field
    gives the feature's index)."""
    found = _FEATURE_FIELD.match(err.field or "")
    name = features[int(found[1])].name if found else None
    if not name or repr(name) in err.reason:
        return err
    return MapError(f"{err.reason} (the feature {name!r})", field=err.field, line=err.line,
                    **({"value": err.value} if err.has_value else {}))


def _feature_list(data: object) -> tuple[dict[str, Any], list[Any]]:
    """The top-level object and its (non-empty) ``features``; a ``crs`` must be WGS 84."""
    top = check_object(data, "", required=("type", "features"), allow_unknown=True)
    if top["type"] != "FeatureCollection":
        raise MapError("a GeoJSON map must be a FeatureCollection", field="type",
                       value=top["type"])
    crs = top.get("crs")
    if crs is not None:
        crs_name = crs.get("properties", {}).get("name") if isinstance(crs, dict) else None
        if not isinstance(crs_name, str) or crs_name.strip() not in _WGS84_CRS_NAMES:
            raise MapError("positions must be WGS 84 longitude/latitude (RFC 7946); export the "
                           "layer as EPSG:4326", field="crs.properties.name",
                           value=crs_name if crs_name is not None else crs)
    features = check_list(top["features"], "features")
    if not features:
        raise MapError("the FeatureCollection has no features", field="features")
    return top, features


def _apply_role_rule(features: list[_Feature]) -> list[str]:
    """Give the features without a role theirs by the rule of the module docstring.

    Returns the notes that say what was decided (none when every feature has a role).
    """
    without = [f for f in features if f.role is None]
    if not without:
        return []
    decided: list[str] = []
    ignored: list[str] = []
    for feature in without:
        if feature.geometry_type != "Point":
            continue
        feature.by_rule = True
        role = _POINT_NAMES.get((feature.name or "").lower())
        if role is None:
            ignored.append(feature.title())
        else:
            feature.role = role
            decided.append(f"the point {feature.title()} is the {role}")
    polygons = [f for f in without if f.geometry_type in ("Polygon", "MultiPolygon")]
    for feature in polygons:
        feature.role, feature.by_rule = "obstacle", True
    boundary_text = ""
    has_boundary = any(f.role == "boundary" for f in features)
    if polygons and not has_boundary:
        boundary = _containing_all(features, polygons)
        if boundary is None:
            boundary_text = "no polygon contains all the others, so the map has no boundary"
        else:
            boundary.role = "boundary"
            polygons.remove(boundary)
            boundary_text = (f"{boundary.title()} (the polygon containing all others) is "
                             "the boundary")
    if polygons:
        decided.insert(0, "1 polygon is an obstacle" if len(polygons) == 1 else
                       f"{len(polygons)} polygons are obstacles")
    if boundary_text:
        decided.insert(0, boundary_text)
    if ignored:
        decided.append(f"point{'s' if len(ignored) > 1 else ''} {', '.join(ignored)} not "
                       "read (named neither start, goal nor home)")
    what = ("no roles in the file" if len(without) == len(features) else
            f"{len(without)} of {len(features)} features without a role")
    return [f"{what}: {', '.join(decided)}"]


def _containing_all(features: list[_Feature], candidates: list[_Feature]) -> _Feature | None:
    """The candidate (a Polygon, or a MultiPolygon of one part) whose exterior covers every
    other polygon part of the file and the start and goal points, or ``None`` (a lone obstacle
    drawn with the start and goal beside it is no boundary).

    Tested in degrees (longitudes taken around the first position, so that a field on the
    antimeridian stays whole): at field scale straight edges in degrees and in local metres
    differ by far less than any gap between a boundary and its obstacles.
    """
    owners: list[_Feature] = []
    shell_rings: list[_Ring] = []
    for feature in features:
        if feature.geometry_type in ("Polygon", "MultiPolygon") and feature.role in _POLYGON_ROLES:
            for rings in feature.polygon_parts():
                owners.append(feature)
                shell_rings.append(rings[0])
    _fill_latlon(shell_rings)
    shells = [ring.latlon for ring in shell_rings]
    if not shells:
        return None
    latlon = np.concatenate(shells)
    counts = np.array([len(shell) for shell in shells])
    ring_of = np.repeat(np.arange(len(shells)), counts)
    # Fewer than three distinct points make no polygon: an error when it is built.
    areal = _clearly_areal(latlon, counts)
    keep = np.flatnonzero(areal | np.array(
        [not ok and len(set(shell_rings[k].positions)) >= 3 for k, ok in enumerate(areal)]))
    if not len(keep):
        return None
    owners = [owners[k] for k in keep]
    taken = np.isin(ring_of, keep)
    lon_ref = float(shells[int(keep[0])][0, 1])
    lon_lat = np.column_stack([(latlon[taken, 1] - lon_ref + 180.0) % 360.0 - 180.0,
                               latlon[taken, 0]])
    _, ring_index = np.unique(ring_of[taken], return_inverse=True)
    polygons = shapely.polygons(shapely.linearrings(lon_lat, indices=ring_index))
    invalid = ~shapely.is_valid(polygons)
    if invalid.any():  # a self-intersection is reported in the frame; here only the cover counts
        polygons[invalid] = shapely.make_valid(polygons[invalid])
    single = {id(f) for f in candidates if len(f.polygon_parts()) == 1}
    areas = shapely.area(polygons)
    order = [i for i in np.argsort(-areas, kind="stable") if id(owners[i]) in single]
    if not order:
        return None
    best = int(order[0])
    others = np.array([i for i in range(len(polygons)) if i != best], dtype=np.int64)
    if len(others) and not shapely.covers(polygons[best], polygons[others]).all():
        return None
    ends = [_lon_lat(f.coordinates, lon_ref) for f in features
            if f.geometry_type == "Point" and f.role in ("start", "goal")]
    placed = [p for p in ends if p is not None]
    if placed and not shapely.covers(polygons[best], shapely.points(placed)).all():
        return None
    return owners[best]


def _lon_lat(coordinates: object, lon_ref: float) -> tuple[float, float] | None:
    """A Point's position as :func:`_containing_all` tests it, or ``None`` when it is not a
    position (the reader reports that, with its place)."""
    try:
        lon, lat = float(coordinates[0]), float(coordinates[1])  # type: ignore[index]
    except (TypeError, ValueError, IndexError, KeyError):
        return None
    if not (math.isfinite(lon) and math.isfinite(lat)):
        return None
    return ((lon - lon_ref + 180.0) % 360.0 - 180.0, lat)


def _read_feature(collected: _Collected, feature: _Feature) -> None:
    """Hand ``feature`` to the reader of its geometry type and role."""
    if feature.geometry_type in ("Polygon", "MultiPolygon"):
        if feature.role not in _POLYGON_ROLES:
            raise MapError(
                f"a {feature.geometry_type} feature needs properties.role "
                f"{' or '.join(repr(r) for r in _POLYGON_ROLES)}",
                field=feature.role_path, **_found(feature.properties, "role"))
        if feature.role == "boundary":
            _read_boundary(collected, feature)
        else:
            _read_obstacle(collected, feature)
    elif feature.geometry_type == "Point":
        _read_point(collected, feature)
    elif feature.role is None and feature.geometry_type in _LINE_TYPES:
        collected.notes.append(f"{feature.title()} (a {feature.geometry_type}) not read: a "
                               "line is neither an obstacle nor the boundary")
    else:
        raise MapError(
            "unsupported geometry type; use Polygon or MultiPolygon for obstacles and the "
            "boundary, Point for start, goal and origin",
            field=join_path(feature.geometry_path, "type"), value=feature.geometry_type)


def _read_boundary(collected: _Collected, feature: _Feature) -> None:
    """The boundary: one Polygon, at most one per file; each of its holes is an obstacle."""
    if feature.geometry_type != "Polygon" and not feature.by_rule:
        raise MapError("the boundary must be a single Polygon",
                       field=join_path(feature.geometry_path, "type"),
                       value=feature.geometry_type)
    if collected.boundary is not None:
        raise MapError(f"more than one boundary (also {collected.boundary.path})",
                       field=feature.role_path, value=feature.role)
    exterior, *holes = feature.polygon_parts("the boundary")[0]
    collected.boundary, collected.boundary_feature = exterior, feature.path
    collected.read_rings.extend([exterior, *holes])
    _read_circle(collected, feature)
    raw = feature.coordinates if feature.geometry_type == "Polygon" else feature.coordinates[0]
    collected.place(_placed("the boundary", exterior, raw))
    name = feature.name or "boundary"
    for k, hole in enumerate(holes, start=1):
        collected.obstacles.append((f"{name} hole {k}", feature.path, hole, True))
    if holes:
        collected.notes.append(
            f"the boundary {feature.title()} has {len(holes)} hole"
            f"{'s' if len(holes) > 1 else ''}, read as the obstacle"
            f"{'s' if len(holes) > 1 else ''} "
            + ", ".join(repr(f"{name} hole {k}") for k in range(1, len(holes) + 1)))


def _obstacle_id(collected: _Collected, feature: _Feature) -> tuple[str, bool]:
    """The obstacle's id: ``properties.id``, else its name, else the feature's ``id``, else
    ``obstacle-N``; and whether it is a name (which duplicates may share)."""
    if "id" not in feature.properties and feature.name is not None:
        return feature.name, True
    raw_id = feature.properties.get("id", feature.feature.get("id"))
    if type(raw_id) is str and raw_id.strip():
        return raw_id, False  # plainly good: what check_string returns
    if raw_id is None:
        return f"obstacle-{collected.obstacle_features}", False
    if isinstance(raw_id, (int, float)) and not isinstance(raw_id, bool):
        return str(raw_id), False  # RFC 7946 allows numeric feature ids
    id_path = (join_path(feature.properties_path, "id") if "id" in feature.properties
               else join_path(feature.path, "id"))
    return check_string(raw_id, id_path), False


def _read_obstacle(collected: _Collected, feature: _Feature) -> None:
    """An obstacle: a Polygon, or a MultiPolygon giving one obstacle per part."""
    collected.obstacle_features += 1
    _read_held(collected, feature)
    base_id, is_name = _obstacle_id(collected, feature)
    label = f"the obstacle {base_id!r}"
    coordinates, coordinates_path = feature.coordinates, feature.coordinates_path
    if feature.geometry_type == "Polygon":
        if feature.parts is not None:
            _no_holes(coordinates, coordinates_path, "obstacle")
            ring = feature.parts[0][0]
        else:
            ring = _parse_ring_list(coordinates, coordinates_path, "obstacle", label)
        collected.obstacles.append((base_id, feature.path, ring, is_name))
        collected.read_rings.append(ring)
        collected.place(_placed(label, ring, coordinates))
        _read_circle(collected, feature)
        return
    parts = check_list(coordinates, coordinates_path)
    if not parts:
        raise MapError("a MultiPolygon needs at least one polygon", field=coordinates_path)
    first = None
    for part, part_coordinates in enumerate(parts):
        part_path = join_path(coordinates_path, part)
        _no_holes(part_coordinates, part_path, "obstacle")
        ring = (feature.parts[part][0] if feature.parts is not None else
                _parse_ring_list(part_coordinates, part_path, "obstacle", label))
        collected.obstacles.append((f"{base_id}-{part + 1}", feature.path, ring, is_name))
        collected.read_rings.append(ring)
        first = first or _placed(label, ring, part_coordinates)
    collected.place(first)


def _read_held(collected: _Collected, feature: _Feature) -> None:
    """An obstacle feature's ``clearance_m``: what it already holds (see
    :mod:`rover_nfs.maps.inflated`)."""
    held_m = read_mark(feature.properties, GEOJSON_PROPERTY, feature.properties_path)
    if held_m:
        collected.held[feature.path] = held_m


def _read_circle(collected: _Collected, feature: _Feature) -> None:
    """A Polygon's ``circle`` property (``{"center": [lon, lat], "radius_m": r}``, as
    :func:`dump_geojson` writes a circle), kept to make the shape that circle."""
    if "circle" not in feature.properties or feature.geometry_type != "Polygon":
        return
    path = join_path(feature.properties_path, "circle")
    circle = check_object(feature.properties["circle"], path, required=("center", "radius_m"))
    lat_deg, lon_deg, _alt_m = check_position(circle["center"], join_path(path, "center"),
                                              lat_first=False, label="a circle's centre")
    radius_m = check_number(circle["radius_m"], join_path(path, "radius_m"))
    if radius_m <= 0.0:
        raise MapError("a circle's radius must be > 0 m", field=join_path(path, "radius_m"),
                       value=circle["radius_m"])
    collected.circles[feature.path] = (lat_deg, lon_deg, radius_m)


def _read_point(collected: _Collected, feature: _Feature) -> None:
    """The start, goal or origin point: at most one of each."""
    role = feature.role
    if role not in _POINT_ROLES:
        raise MapError(
            "a Point feature needs properties.role "
            f"{', '.join(repr(r) for r in _POINT_ROLES[:-1])} or {_POINT_ROLES[-1]!r}",
            field=feature.role_path, **_found(feature.properties, "role"))
    assert isinstance(role, str)
    # The rings read so far first, so that the first bad position in file order is the error.
    _fill_latlon(collected.rings())
    if role in collected.points:
        raise MapError(f"more than one {role} point (also {collected.points[role][0]})",
                       field=feature.role_path if not feature.by_rule else feature.path,
                       value=role if not feature.by_rule else feature.name)
    label = f"the {role} point"
    position = check_position(feature.coordinates, feature.coordinates_path, lat_first=False,
                              label=label)
    collected.points[role] = (feature.path, position)
    collected.placed.append(_Placed(label, feature.coordinates_path, position[:2],
                                    feature.coordinates))


def _unique_ids(obstacles: list[tuple[str, str, _Ring, bool]]) -> tuple[list[str], list[str]]:
    """The obstacles' ids with names shared by several made unique (``Tree``, ``Tree (2)``,
    ... in file order), and the notes that say so. Duplicate explicit ids are an error."""
    seen: dict[str, str] = {}
    for obstacle_id, feature_path, _ring, is_name in obstacles:
        if is_name:
            continue
        if obstacle_id in seen:
            raise MapError(f"duplicate obstacle id (also {seen[obstacle_id]})",
                           field=feature_path, value=obstacle_id)
        seen[obstacle_id] = feature_path
    taken = set(seen)
    ids: list[str] = []
    renamed: dict[str, int] = {}  # name -> how many obstacles have it
    last: dict[str, int] = {}  # name -> the last k of ``name (k)`` given (an orchard of "tree"s)
    for obstacle_id, _path, _ring, is_name in obstacles:
        new_id = obstacle_id
        if is_name and new_id in taken:
            k = last.get(obstacle_id, 1)
            while new_id in taken:
                k += 1
                new_id = f"{obstacle_id} ({k})"
            last[obstacle_id] = k
            renamed[obstacle_id] = renamed.get(obstacle_id, 1) + 1
        taken.add(new_id)
        ids.append(new_id)
    notes = [f"{count} obstacles are named {name!r}: read as {name!r}, {name + ' (2)'!r}"
             + (f", ... {f'{name} ({count})'!r}" if count > 2 else "")
             for name, count in renamed.items()]
    return ids, notes


def _build_map(top: dict[str, Any], collected: _Collected, origin: GeoOrigin | None) -> Map:
    """The map in local metres around the chosen origin, from the features read."""
    points = collected.points
    if origin is not None:
        origin_source = "given by the caller"
    else:
        origin, origin_source = _choose_origin(collected.boundary, collected.obstacles, points)
    origin_note = f"the origin is {origin_source}"
    frame = LocalFrame(origin)

    def local_polygon(ring: _Ring) -> Polygon:
        try:
            check_not_collinear(ring.positions, ring.path)
            local = to_local_points(frame, ring.positions, ring.paths, origin_note=origin_note,
                                    lat_first=False)
            return make_polygon(local, ring.path)
        except MapError as err:
            raise _in_degrees(err, frame) from None

    def local_circle(feature_path: str, drawn: Polygon) -> Circle | None:
        if feature_path not in collected.circles:
            return None
        lat_deg, lon_deg, radius_m = collected.circles[feature_path]
        field = f"{feature_path}.properties.circle"
        (center,) = to_local_points(frame, [(lat_deg, lon_deg)], [f"{field}.center"],
                                    origin_note=origin_note, lat_first=False)
        if not drawn.contains(shapely.Point(center)):
            raise MapError("the circle's centre is outside the polygon drawn for it: the "
                           "shape was changed since it was written; drop the circle property "
                           "or the polygon", field=field)
        return Circle(center, radius_m)

    def obstacle(obstacle_id: str, feature_path: str, polygon: Polygon) -> Obstacle:
        circle = local_circle(feature_path, polygon)
        held_m = collected.held.get(feature_path, 0.0)
        return Obstacle(obstacle_id, polygon, inflated_m=held_m) if circle is None else (
            Obstacle.of_circle(obstacle_id, circle, inflated_m=held_m))

    ids, notes = _unique_ids(collected.obstacles)
    rings = [ring for _, _, ring, _ in collected.obstacles]
    polygons = _local_polygons_or_none(frame, rings)
    if polygons is None:  # one by one, to name what is wrong
        polygons = [local_polygon(ring) for ring in rings]
    built = [obstacle(obstacle_id, path, polygon) for obstacle_id, (_, path, _, _), polygon
             in zip(ids, collected.obstacles, polygons, strict=True)]
    held = [o.inflated_m for o in built if o.inflated_m]
    if held:
        notes.append(held_note(max(held), len(held), len(built)))
    boundary = None if collected.boundary is None else local_polygon(collected.boundary)
    boundary_circle = None
    if boundary is not None:
        boundary_circle = local_circle(collected.boundary_feature, boundary)
        boundary = None if boundary_circle is not None else boundary

    def local_point(role: str) -> Point | None:
        if role not in points:
            return None
        path, (lat_deg, lon_deg, _alt_m) = points[role]
        return to_local_points(frame, [(lat_deg, lon_deg)], [f"{path}.geometry.coordinates"],
                               origin_note=origin_note, lat_first=False)[0]

    def point_source(role: str) -> str | None:
        return f"the {role} point, {points[role][0]}" if role in points else None

    raw_name = top.get("name")
    return Map.create(
        built,
        boundary=boundary,
        boundary_circle=boundary_circle,
        start=local_point("start"),
        goal=local_point("goal"),
        origin=origin,
        name=raw_name if isinstance(raw_name, str) and raw_name.strip() else None,
        origin_source=origin_source,
        start_source=point_source("start"),
        goal_source=point_source("goal"),
        notes=[*collected.notes, *notes],
    )


def _local_polygons_or_none(frame: LocalFrame, rings: list[_Ring]) -> list[Polygon] | None:
    """:func:`local_polygons_or_none` of the rings read from the file."""
    if not rings:
        return []
    _fill_latlon(rings)
    return local_polygons_or_none(frame, np.concatenate([ring.latlon for ring in rings]),
                                  np.array([len(ring) for ring in rings], dtype=np.int64))


def local_polygons_or_none(frame: LocalFrame, latlon: np.ndarray, counts: np.ndarray
                           ) -> list[Polygon] | None:
    """Rings of latitude/longitude (all points (n, 2) in turn in ``latlon``, ``counts`` of
    each ring) as polygons in ``frame``'s local metres, all at once, when all are plainly
    good (as ``check_not_collinear``, ``to_local_points`` and ``make_polygon`` ring by ring
    would find them); else ``None``, and the caller makes them one by one to name what is
    wrong. One projection and a few GEOS calls for a whole file: ring by ring, an orchard of
    10,000 trees took seconds."""
    if not len(counts):
        return []
    if counts.min() < 3:
        return None
    # Collinear in degrees: a sliver once projected (see check_not_collinear).
    if not _clearly_areal(latlon, counts).all():
        return None
    xs, ys = frame.to_local(latlon[:, 0], latlon[:, 1])
    o = frame.origin
    # Past where the plane holds (a quarter of the globe) distances are the sphere's.
    if (great_circle_m(o.lat_deg, o.lon_deg, latlon[:, 0], latlon[:, 1])
            > _SPHERE_SLACK * MAX_DISTANCE_FROM_ORIGIN_M).any():
        return None
    return polygons_of_rings_or_none(np.column_stack([xs, ys]), counts,
                                     max_distance_m=MAX_DISTANCE_FROM_ORIGIN_M)


_GEOS_AT = re.compile(r"^(?P<what>[^\[]*)\[(?P<x>\S+) (?P<y>\S+)\]$")


def _in_degrees(err: MapError, frame: LocalFrame) -> MapError:
    """``err`` with a position GEOS gave in local metres (``polygon is not simple
    (Self-intersection[12.5 -3e-05])``) said in latitude/longitude instead."""
    prefix = "polygon is not simple ("
    if not err.reason.startswith(prefix):
        return err
    found = _GEOS_AT.match(err.reason[len(prefix):-1])
    if found is None:
        return err
    lat_deg, lon_deg = frame.to_latlon(float(found["x"]), float(found["y"]))
    where = latlon_text(float(lat_deg), float(lon_deg))
    return MapError(f"polygon is not simple: {found['what'].strip().lower()} at {where}",
                    field=err.field)


def _check_axes_agree(placed: list[_Placed], origin: GeoOrigin | None) -> None:
    """Refuse features whose positions look written ``[lat, lon]`` while the rest are not.

    A reference is chosen (the caller's origin, else the origin point, else the boundary, else
    the feature nearest the median position); a feature too far from it to belong to one map,
    which with its two values swapped would lie near it, is an error naming both. When most of
    the map disagrees with the reference that way, the reference is the one named. The limits
    are those every map must keep anyway (each point within :data:`MAX_DISTANCE_FROM_ORIGIN_M`
    of the origin, so two points within twice that of each other), measured on the sphere with
    slack, so a map the distance checks accept is never refused here: this only says why.
    """
    if not placed or (origin is None and len(placed) < 2):
        return
    reference: _Placed | None
    limit_m = 2.0 * MAX_DISTANCE_FROM_ORIGIN_M
    if origin is not None:
        reference, reference_at = None, (origin.lat_deg, origin.lon_deg)
        reference_text, limit_m = "the map origin (given by the caller)", MAX_DISTANCE_FROM_ORIGIN_M
    else:
        reference = next((p for p in placed if p.label == "the origin point"), None)
        if reference is not None:
            limit_m = MAX_DISTANCE_FROM_ORIGIN_M
        else:
            reference = next((p for p in placed if p.label == "the boundary"), None)
        if reference is None:
            lats = np.array([p.position[0] for p in placed])
            lons = np.array([p.position[1] for p in placed])
            around_m = great_circle_m(float(np.median(lats)), float(np.median(lons)), lats, lons)
            reference = placed[int(np.argmin(around_m))]
        reference_at, reference_text = reference.position, reference.describe()
    others = [p for p in placed if p is not reference]
    if not others:
        return
    limit_m *= _SPHERE_SLACK
    apart_m = great_circle_m(*reference_at, [p.position[0] for p in others],
                             [p.position[1] for p in others])
    far = [(p, float(d)) for p, d in zip(others, apart_m, strict=True) if d > limit_m]
    if not far:
        return
    swapped_reference = None if reference is None else reference.swapped
    if swapped_reference is not None and len(others) >= 2 and 2 * len(far) > len(others):
        assert reference is not None
        among_m = great_circle_m(*swapped_reference, [p.position[0] for p, _ in far],
                                 [p.position[1] for p, _ in far])
        if float(among_m.max()) <= limit_m:
            example, example_m = far[0]
            raise MapError(
                f"{reference.label} lies {example_m / 1000.0:,.0f} km from {len(far)} of the "
                f"other {len(others)} features (such as {example.describe()}), and among them "
                f"with its two values swapped: it (or they) look written [lat, lon], but "
                f"{GEOJSON_AXES_FIX}",
                field=reference.path, value=reference.written)
    for feature, distance_m in far:
        swapped = feature.swapped
        if swapped is None:
            continue
        swapped_m = float(great_circle_m(*reference_at, [swapped[0]], [swapped[1]])[0])
        if swapped_m <= limit_m:
            raise MapError(
                f"{feature.label} lies {distance_m / 1000.0:,.0f} km from {reference_text}, "
                f"and {swapped_m / 1000.0:,.1f} km from it with its two values swapped: it "
                f"looks written [lat, lon], but {GEOJSON_AXES_FIX}",
                field=feature.path, value=feature.written)


def _choose_origin(
    boundary: _Ring | None,
    obstacles: list[tuple[str, str, _Ring, bool]],
    points: dict[str, tuple[str, tuple[float, float, float]]],
) -> tuple[GeoOrigin, str]:
    """The origin of a file that gives none by the caller, and how it was chosen."""
    if "origin" in points:
        path, (lat_deg, lon_deg, alt_m) = points["origin"]
        return GeoOrigin(lat_deg, lon_deg, alt_m), f"the origin point, {path}"
    positions: np.ndarray
    if boundary is not None:
        positions, what = boundary.latlon, "the boundary's"
    elif obstacles:
        positions = np.concatenate([ring.latlon for _, _, ring, _ in obstacles])
        what = "the obstacles'"
    else:
        positions = np.array([(lat, lon) for _, (lat, lon, _alt) in points.values()],
                             dtype=np.float64).reshape(-1, 2)
        what = "the start and goal points'"
    if not len(positions):
        raise MapError("no positions to place the map origin at", field="features")
    lat_deg, lon_deg = bounding_box_centre(positions)
    return GeoOrigin(lat_deg, lon_deg, 0.0), f"the centre of {what} bounding box, at altitude 0"


def _ring_coordinates(frame: LocalFrame, polygon: Polygon, path: str) -> list[list[float]]:
    points = [(x, y) for x, y in polygon_points(polygon, path)]
    ring = [[lon, lat] for lat, lon in from_local_points(frame, points)]
    # RFC 7946 rings are closed; the exterior stays counter-clockwise (the right-hand rule),
    # since east/north and lon/lat have the same handedness.
    return [*ring, ring[0]]


def _circle_property(frame: LocalFrame, circle: Circle | None) -> dict[str, Any]:
    """``{"circle": {"center": [lon, lat], "radius_m": r}}`` for a circle, else nothing."""
    if circle is None:
        return {}
    ((lat_deg, lon_deg),) = from_local_points(frame, [circle.center])
    return {"circle": {"center": [lon_deg, lat_deg], "radius_m": circle.radius_m}}


def _feature(role: str, geometry: dict[str, Any], **properties: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"role": role, **properties}, "geometry": geometry}


def dump_geojson(map: Map) -> dict[str, Any]:
    """``map`` as a JSON-ready GeoJSON FeatureCollection; needs ``map.origin``.

    The origin is written as an ``origin`` feature, so :func:`parse_geojson` reads the map back
    in the same local frame (to well under a millimetre); circles carry their ``circle``
    property (module docstring), so they read back as circles.

    Raises
    ------
    MapError
        If the map has no origin: without one, local metres have no latitude/longitude.
    """
    frame = geographic_frame(map, "GeoJSON")
    o = frame.origin
    features = [_feature("origin", {"type": "Point", "coordinates": [o.lon_deg, o.lat_deg,
                                                                     o.alt_m]})]
    if map.boundary is not None:
        features.append(_feature("boundary", {
            "type": "Polygon", "coordinates": [_ring_coordinates(frame, map.boundary, "boundary")],
        }, **_circle_property(frame, map.boundary_circle)))
    for i, obs in enumerate(map.obstacles):
        features.append(_feature("obstacle", {
            "type": "Polygon",
            "coordinates": [_ring_coordinates(frame, obs.polygon, f"obstacles[{i}]")],
        }, id=obs.id, **_circle_property(frame, obs.circle)))
        if obs.inflated_m:
            features[-1]["properties"][GEOJSON_PROPERTY] = obs.inflated_m
    for role, point in (("start", map.start), ("goal", map.goal)):
        if point is not None:
            ((lat_deg, lon_deg),) = from_local_points(frame, [point])
            features.append(_feature(role, {"type": "Point", "coordinates": [lon_deg, lat_deg]}))
    out: dict[str, Any] = {"type": "FeatureCollection"}
    if map.name is not None:
        out["name"] = map.name
    out["features"] = features
    return out
