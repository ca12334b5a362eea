"""The local JSON map format, and the JSON value checks that every JSON map format shares.

A local JSON map is written directly in the planner's metric frame (x east, y north, metres)::

    {
      "frame": "local",
      "name": "north paddock",
      "origin": {"lat_deg": 52.0, "lon_deg": 5.0, "alt_m": 10.0},
      "boundary": [[-50, -50], [50, -50], [50, 50], [-50, 50]],
      "obstacles": [
        {"id": "crate-1", "polygon": [[0, 0], [2, 0], [2, 1], [0, 1]]},
        {"id": "shed", "rectangle": {"center": [10, 5], "size": [6, 4], "heading_deg": 30}}
      ],
      "start": [-40, 0],
      "goal": [40, 0]
    }

Only ``frame`` is required; ``null`` for an optional key means the same as leaving it out.
``origin`` is the geographic point of local (0, 0); without it the map has local metres only
(it can be planned on, but not turned into a mission).
Unknown keys are errors, so that a misspelt ``"obstacle"`` cannot silently drop the obstacles.
Every point (and rectangle centre) must lie within :data:`MAX_LOCAL_DISTANCE_M` of (0, 0),
as points of the geographic formats must lie near their origin.

This module has no I/O: :func:`parse_local_json` takes decoded JSON, :func:`dump_local_json`
returns a JSON-ready dict; :mod:`rover_nfs.maps.io` reads and writes the files.

The ``check_*`` helpers validate decoded JSON values and raise :class:`MapError` naming the
field path (``obstacles[2].rectangle.size[0]``) and the bad value. The GeoJSON and
QGroundControl readers use them too, so that every format reports errors alike.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Collection
from typing import Any

import numpy as np
from shapely.geometry import MultiPoint, Polygon

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps.model import Map, Obstacle, Point, make_polygon, make_polygons_or_none

__all__ = ["MAX_LOCAL_DISTANCE_M", "dump_local_json", "parse_local_json", "rectangle_corners"]

MAX_LOCAL_DISTANCE_M = 50_000.0
"""How far (m) from local (0, 0) a point of a local map may lie: a rover field is far smaller,
and the geographic formats allow the same distance from their origin. A point further out is
almost always a typo (a missing decimal point, a latitude written in metres)."""

_TOP_KEYS = ("frame", "name", "origin", "boundary", "obstacles", "start", "goal")
_ORIGIN_KEYS = ("lat_deg", "lon_deg", "alt_m")
_OBSTACLE_KEYS = ("id", "polygon", "rectangle")
_RECTANGLE_KEYS = ("center", "size", "heading_deg")


# --- checks shared by the JSON map formats -------------------------------------------------


def join_path(path: str, key: str | int) -> str:
    """The field path of ``key`` inside ``path``: ``a.b``, ``a[3]``, or ``key`` at the root."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def json_type_name(value: object) -> str:
    """The JSON name of a decoded value's type, for error messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def check_object(
    value: object,
    path: str,
    *,
    required: Collection[str] = (),
    optional: Collection[str] = (),
    allow_unknown: bool = False,
) -> dict[str, Any]:
    """``value`` as a JSON object with all ``required`` keys and (unless allowed) no others.

    >>> check_object({"a": 1}, "x", required=["a"])
    {'a': 1}
    >>> check_object({"a": 1, "b": 2}, "x", required=["a"])
    Traceback (most recent call last):
    ...
    rover_nfs.errors.MapError: x.b: unknown key 'b' (valid keys: a)
    """
    if not isinstance(value, dict):
        raise MapError(f"expected a JSON object, not {json_type_name(value)}", field=path or None,
                       value=value)
    if not allow_unknown:
        known = list(dict.fromkeys([*required, *optional]))
        for key in value:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise MapError(
                    f"unknown key {key!r} ({hint}valid keys: {', '.join(known)})",
                    field=join_path(path, str(key)),
                )
    for key in required:
        if key not in value:
            raise MapError(f"missing required key {key!r}", field=path or None)
    return value


def check_list(value: object, path: str) -> list[Any]:
    """``value`` as a JSON array."""
    if not isinstance(value, list):
        raise MapError(f"expected an array, not {json_type_name(value)}", field=path, value=value)
    return value


def check_number(value: object, path: str) -> float:
    """``value`` as a finite float; booleans, strings, NaN and infinities are errors.

    >>> check_number(2, "size[0]")
    2.0
    >>> check_number(True, "size[0]")
    Traceback (most recent call last):
    ...
    rover_nfs.errors.MapError: size[0]: expected a number, not a boolean (got True)
    """
    # bool is an int subclass in Python, but ``true`` is never a coordinate in a map file.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"expected a number, not {json_type_name(value)}", field=path, value=value)
    try:
        number = float(value)
    except OverflowError:  # an integer literal too large for a float
        raise MapError("number is too large", field=path, value=value) from None
    if not math.isfinite(number):
        raise MapError("expected a finite number", field=path, value=value)
    return number


def check_string(value: object, path: str) -> str:
    """``value`` as a non-empty string."""
    if not isinstance(value, str):
        raise MapError(f"expected a string, not {json_type_name(value)}", field=path, value=value)
    if not value.strip():
        raise MapError("expected a non-empty string", field=path, value=value)
    return value


def check_pair(value: object, path: str) -> tuple[float, float]:
    """``value`` as an ``[a, b]`` pair of finite numbers."""
    if not isinstance(value, list) or len(value) != 2:
        raise MapError("expected a point [x, y] of two numbers", field=path, value=value)
    return (check_number(value[0], join_path(path, 0)), check_number(value[1], join_path(path, 1)))


def check_point(value: object, path: str) -> Point:
    """``value`` as an ``[x, y]`` point of a local map, within :data:`MAX_LOCAL_DISTANCE_M`."""
    x, y = check_pair(value, path)
    distance_m = math.hypot(x, y)
    if distance_m > MAX_LOCAL_DISTANCE_M:
        raise MapError(
            f"point is {distance_m / 1000.0:.4g} km from local (0, 0) (limit "
            f"{MAX_LOCAL_DISTANCE_M / 1000.0:g} km); coordinates are metres east and north",
            field=path, value=value)
    return (x, y)


def check_lat_deg(value: object, path: str) -> float:
    """``value`` as a latitude in degrees, within [-90, 90]."""
    lat_deg = check_number(value, path)
    if not -90.0 <= lat_deg <= 90.0:
        raise MapError("latitude must be within [-90, 90] degrees", field=path, value=value)
    return lat_deg


def check_lon_deg(value: object, path: str) -> float:
    """``value`` as a longitude in degrees, within [-180, 180]."""
    lon_deg = check_number(value, path)
    if not -180.0 <= lon_deg <= 180.0:
        raise MapError("longitude must be within [-180, 180] degrees", field=path, value=value)
    return lon_deg


def check_polygon(value: object, path: str) -> Polygon:
    """A valid polygon from a JSON array of ``[x, y]`` points (see :func:`make_polygon`)."""
    points = [check_point(p, join_path(path, i)) for i, p in enumerate(check_list(value, path))]
    if len(set(points)) >= 3 and MultiPoint(points).convex_hull.area == 0.0:
        # make_polygon would call collinear points "not simple"; say what is really wrong.
        raise MapError("polygon has zero area (points are collinear)", field=path)
    return make_polygon(points, path)


# --- the local format ----------------------------------------------------------------------


def rectangle_corners(
    center: Point, length_m: float, width_m: float, heading_deg: float = 0.0
) -> list[Point]:
    """The four corners (counter-clockwise) of a rectangle in local east/north metres.

    Parameters
    ----------
    center
        The rectangle's centre ``(x_east_m, y_north_m)``.
    length_m
        The side along the heading direction (``size[0]`` in the file).
    width_m
        The side across the heading direction (``size[1]`` in the file).
    heading_deg
        Compass heading of the length side, degrees clockwise from north: 0 puts the length
        side north–south, 90 east–west.

    >>> [tuple(round(c, 9) for c in p) for p in rectangle_corners((0.0, 0.0), 4.0, 2.0)]
    [(1.0, -2.0), (1.0, 2.0), (-1.0, 2.0), (-1.0, -2.0)]
    >>> [tuple(round(c, 9) for c in p) for p in rectangle_corners((0.0, 0.0), 4.0, 2.0, 90.0)]
    [(-2.0, -1.0), (2.0, -1.0), (2.0, 1.0), (-2.0, 1.0)]
    """
    heading_rad = math.radians(heading_deg)
    # Unit vector of the heading in (east, north), and the one 90° clockwise from it.
    along = (math.sin(heading_rad), math.cos(heading_rad))
    right = (math.cos(heading_rad), -math.sin(heading_rad))
    half_l, half_w = length_m / 2.0, width_m / 2.0
    cx, cy = center
    corners = []
    for sl, sw in ((-1, 1), (1, 1), (1, -1), (-1, -1)):  # back-right, front-right, ...
        corners.append((
            cx + sl * half_l * along[0] + sw * half_w * right[0],
            cy + sl * half_l * along[1] + sw * half_w * right[1],
        ))
    return corners


def _parse_rectangle(value: object, path: str) -> Polygon:
    rect = check_object(value, path, required=("center", "size"), optional=("heading_deg",))
    center = check_point(rect["center"], join_path(path, "center"))
    size_path = join_path(path, "size")
    length_m, width_m = check_pair(rect["size"], size_path)
    for i, side_m in enumerate((length_m, width_m)):
        if side_m <= 0.0:
            raise MapError("rectangle sides must be > 0 m", field=join_path(size_path, i),
                           value=rect["size"][i])
        if side_m > 2.0 * MAX_LOCAL_DISTANCE_M:
            raise MapError(f"rectangle sides must be at most {2.0 * MAX_LOCAL_DISTANCE_M:g} m",
                           field=join_path(size_path, i), value=rect["size"][i])
    heading = rect.get("heading_deg")
    heading_deg = 0.0 if heading is None else check_number(heading, join_path(path, "heading_deg"))
    return make_polygon(rectangle_corners(center, length_m, width_m, heading_deg), path)


def _parse_obstacle(value: object, index: int) -> Obstacle:
    path = f"obstacles[{index}]"
    obs = check_object(value, path, optional=_OBSTACLE_KEYS)
    has_polygon = obs.get("polygon") is not None
    has_rectangle = obs.get("rectangle") is not None
    if has_polygon == has_rectangle:
        raise MapError(
            "an obstacle needs exactly one of 'polygon' or 'rectangle'"
            + (" (it has both)" if has_polygon else ""),
            field=path,
        )
    if has_polygon:
        polygon = check_polygon(obs["polygon"], join_path(path, "polygon"))
    else:
        polygon = _parse_rectangle(obs["rectangle"], join_path(path, "rectangle"))
    raw_id = obs.get("id")
    obstacle_id = f"obstacle-{index + 1}" if raw_id is None else check_string(
        raw_id, join_path(path, "id"))
    return Obstacle(obstacle_id, polygon)


def _plain_rectangle_corners(rects: list[Any]) -> list[list[list[float]]] | None:
    """The corners of every rectangle as :func:`rectangle_corners` gives them, computed for
    all at once, or ``None`` when any of them is not plainly good (then
    :func:`_parse_rectangle` on each names what is wrong).

    Plainly good: an object with ``center`` and ``size`` pairs of ints and floats (no
    booleans) and an optional ``heading_deg`` number, all finite, the centre within
    :data:`MAX_LOCAL_DISTANCE_M` of (0, 0), each side > 0 m and at most twice that. Those are
    :func:`_parse_rectangle`'s checks; the corners are its arithmetic, term by term in the
    same order, so they are its corners bit for bit.
    """
    if not set(map(type, rects)) <= {dict} or not all(
            map(set(_RECTANGLE_KEYS).issuperset, rects)):
        return None
    centers = [rect.get("center") for rect in rects]
    sizes = [rect.get("size") for rect in rects]
    headings = [rect.get("heading_deg") for rect in rects]
    pairs = centers + sizes
    if not set(map(type, pairs)) <= {list} or set(map(len, pairs)) != {2}:
        return None
    headings = [0.0 if h is None else h for h in headings] if None in headings else headings
    values = [*itertools.chain.from_iterable(pairs), *headings]
    # type(), not isinstance(): bool is an int subclass, and ``true`` is no coordinate.
    if not set(map(type, values)) <= {int, float}:
        return None
    try:
        numbers = np.array(values, dtype=np.float64)
    except OverflowError:  # an integer too large for a float
        return None
    if not np.isfinite(numbers).all():
        return None
    n = len(rects)
    center_xy = numbers[:2 * n].reshape(-1, 2)
    size_m = numbers[2 * n:4 * n].reshape(-1, 2)
    # check_point's limit, with a margin for np.hypot and math.hypot rounding apart: a centre
    # that close to the limit goes the one-by-one way, which decides it as it always did.
    if np.hypot(center_xy[:, 0], center_xy[:, 1]).max() > MAX_LOCAL_DISTANCE_M * (1 - 1e-12):
        return None
    if size_m.min() <= 0.0 or size_m.max() > 2.0 * MAX_LOCAL_DISTANCE_M:
        return None
    # The sines and cosines from math, as rectangle_corners takes them: numpy's may differ
    # from them in the last bit.
    heading_rad = list(map(math.radians, headings))
    sin_h = np.array(list(map(math.sin, heading_rad)))
    cos_h = np.array(list(map(math.cos, heading_rad)))
    along, right = (sin_h, cos_h), (cos_h, -sin_h)
    half_l, half_w = size_m[:, 0] / 2.0, size_m[:, 1] / 2.0
    corners = np.empty((n, 4, 2))
    for k, (sl, sw) in enumerate(((-1, 1), (1, 1), (1, -1), (-1, -1))):
        for axis in (0, 1):
            corners[:, k, axis] = (center_xy[:, axis] + sl * half_l * along[axis]
                                   + sw * half_w * right[axis])
    out: list[list[list[float]]] = corners.tolist()
    return out


def _parse_obstacles(raw: list[Any]) -> list[Obstacle]:
    """Every obstacle; when all are plainly good polygons (``{"id": ..., "polygon": [...]}``)
    and rectangles, their points are checked together (:func:`_plain_rectangle_corners`,
    :func:`make_polygons_or_none`), else one by one."""
    # Each test runs over all obstacles in one builtin (map, set, all) rather than a Python
    # expression per obstacle: a map of 10,000 trees spent more time on them than on
    # building its polygons.
    if set(map(type, raw)) <= {dict} and all(map(set(_OBSTACLE_KEYS).issuperset, raw)):
        point_lists = [obs.get("polygon") for obs in raw]
        rects = [obs.get("rectangle") for obs in raw]
        rect_at = [] if rects.count(None) == len(rects) else [
            k for k, rect in enumerate(rects) if rect is not None]
        corners = _plain_rectangle_corners([rects[k] for k in rect_at]) if rect_at else []
        if corners is not None and all(point_lists[k] is None for k in rect_at):
            for k, rect_corners in zip(rect_at, corners, strict=True):
                point_lists[k] = rect_corners
            ids = [obs.get("id") for obs in raw]
            named = [i for i in ids if i is not None] if None in ids else ids
            if (None not in point_lists and set(map(type, named)) <= {str}
                    and all(map(str.strip, named))):
                polygons = make_polygons_or_none(point_lists,
                                                 max_distance_m=MAX_LOCAL_DISTANCE_M)
                if polygons is not None:
                    if named is not ids:
                        ids = [f"obstacle-{k + 1}" if i is None else i
                               for k, i in enumerate(ids)]
                    return list(map(Obstacle, ids, polygons))
    # Something is not plain: the checks one by one say what, and where.
    return [_parse_obstacle(obs, i) for i, obs in enumerate(raw)]


def _parse_origin(value: object) -> GeoOrigin:
    origin = check_object(value, "origin", required=("lat_deg", "lon_deg"), optional=("alt_m",))
    alt = origin.get("alt_m")
    return GeoOrigin(
        check_lat_deg(origin["lat_deg"], "origin.lat_deg"),
        check_lon_deg(origin["lon_deg"], "origin.lon_deg"),
        0.0 if alt is None else check_number(alt, "origin.alt_m"),
    )


def parse_local_json(data: object, *, source: str | None = None) -> Map:
    """A :class:`Map` from a decoded local JSON map (see the module docstring for the layout).

    Parameters
    ----------
    data
        The decoded JSON (``json.loads`` output).
    source
        File name put into errors; ``None`` for in-memory data.

    Raises
    ------
    MapError
        For any bad value; ``field`` is its path, e.g. ``obstacles[2].rectangle.size[0]``.

    >>> m = parse_local_json({"frame": "local", "obstacles": [
    ...     {"rectangle": {"center": [0, 0], "size": [4, 2], "heading_deg": 90}}]})
    >>> m.obstacles[0].id, [round(b, 9) for b in m.obstacles[0].polygon.bounds]
    ('obstacle-1', [-2.0, -1.0, 2.0, 1.0])
    >>> parse_local_json({"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 1], [2, 2]]}]})
    Traceback (most recent call last):
    ...
    rover_nfs.errors.MapError: obstacles[0].polygon: polygon has zero area (points are collinear)
    """
    try:
        return _parse(data)
    except MapError as err:
        raise err.with_source(source) if source else err from None


def _parse(data: object) -> Map:
    top = check_object(data, "", required=("frame",), optional=_TOP_KEYS)
    frame = top["frame"]
    if frame != "local":
        raise MapError(
            "frame must be \"local\" (x east, y north, metres); "
            "for latitude/longitude use GeoJSON or a QGroundControl .plan",
            field="frame",
            value=frame,
        )
    raw_obstacles = top.get("obstacles")
    obstacles = [] if raw_obstacles is None else _parse_obstacles(
        check_list(raw_obstacles, "obstacles"))
    raw_boundary = top.get("boundary")
    boundary = None if raw_boundary is None else check_polygon(raw_boundary, "boundary")
    raw_start, raw_goal = top.get("start"), top.get("goal")
    raw_origin, raw_name = top.get("origin"), top.get("name")
    return Map.create(
        obstacles,  # Map.create reports duplicate ids as obstacles[i].id, our own path
        boundary=boundary,
        start=None if raw_start is None else check_point(raw_start, "start"),
        goal=None if raw_goal is None else check_point(raw_goal, "goal"),
        origin=None if raw_origin is None else _parse_origin(raw_origin),
        name=None if raw_name is None else check_string(raw_name, "name"),
        origin_source='"origin" in the file',
        start_source='"start" in the file',
        goal_source='"goal" in the file',
    )


def polygon_points(polygon: Polygon, field_path: str) -> list[list[float]]:
    """The exterior of ``polygon`` as ``[[x, y], ...]`` without the closing point."""
    if len(polygon.interiors):
        # The model never builds holes; a hand-made Map with one cannot be written faithfully.
        raise MapError("polygons with holes cannot be written", field=field_path)
    return [[float(x), float(y)] for x, y in list(polygon.exterior.coords)[:-1]]


def dump_local_json(map: Map) -> dict[str, Any]:
    """``map`` as a JSON-ready local JSON dict; :func:`parse_local_json` reads it back equal.

    Obstacles are always written as polygons (a rectangle read from a file comes back as its
    four corners).

    >>> dump_local_json(Map.create([[(0, 0), (2, 0), (2, 1)]], start=(-1, 0)))["obstacles"]
    [{'id': 'obstacle-1', 'polygon': [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]]}]
    """
    out: dict[str, Any] = {"frame": "local"}
    if map.name is not None:
        out["name"] = map.name
    if map.origin is not None:
        out["origin"] = {
            "lat_deg": map.origin.lat_deg,
            "lon_deg": map.origin.lon_deg,
            "alt_m": map.origin.alt_m,
        }
    if map.boundary is not None:
        out["boundary"] = polygon_points(map.boundary, "boundary")
    out["obstacles"] = [
        {"id": obs.id, "polygon": polygon_points(obs.polygon, f"obstacles[{i}]")}
        for i, obs in enumerate(map.obstacles)
    ]
    if map.start is not None:
        out["start"] = [float(map.start[0]), float(map.start[1])]
    if map.goal is not None:
        out["goal"] = [float(map.goal[0]), float(map.goal[1])]
    return out
