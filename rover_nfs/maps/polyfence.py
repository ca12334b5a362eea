"""Polyfence files: an ArduPilot fence as MAVProxy and Mission Planner keep it in text, read as
a map, and a map written as one.

**QGC WPL 110 fence files.** MAVProxy's ``fence save FILE`` writes the fence it downloaded
(pymavlink ``mavwp.MissionItemProtocol.save``): the header, then one row per fence item,
numbered from 0, with no home row (a fence has none), the fields tab separated::

    QGC WPL 110
    0 0 0 5001 4.000000 0.000000 0.000000 0.000000 -35.363000 149.165000 0.000000 0
    ...

The commands (``MAV_CMD_NAV_FENCE_*``) are 5001 and 5002, a vertex of an inclusion or an
exclusion polygon, ``param1`` its polygon's vertex count, the vertices of one polygon on
consecutive rows; 5003 and 5004, an inclusion or exclusion circle, ``param1`` its radius in
metres; 5000, the return point. ``x``/``y`` are latitude and longitude in degrees; the frame
is a global one (ArduPilot hands out fence items with frame 0 and takes 0, 3, 5, 6, 10 and
11: ``MissionItemProtocol_Fence::convert_MISSION_ITEM_INT_to_AC_PolyFenceItem``); altitude,
``current`` and ``autocontinue`` mean nothing to a fence and are not read. A comment line
``# text`` above a zone's first row (pymavlink writes an item's comment so) is the zone's
name. A comment ``# origin LAT LON ALT_M`` above the first row (as :func:`dump_polyfence`
writes it) is the map's origin. A ``.waypoints`` file from Mission Planner starts with a home
row (index 0, command 16): above fence rows it is read as the origin (unless it is 0, 0: no
home known).

**The legacy fence format** (ArduPilot's older FENCE_POINT protocol; pymavlink
``mavwp.MAVFenceLoader``, which MAVProxy's ``fence load`` still reads): a ``lat lon`` pair
per line, ``#`` comments; the first point is the return point, the others one inclusion
polygon, closed by repeating its first vertex on the last line.

A fence file and a mission file share the header and the ``.waypoints``/``.txt``
extensions; the content tells them apart (:func:`is_polyfence`): a QGC WPL file whose items
are all fence commands (after a home row, perhaps) is a fence, one with any other command a
mission, which is refused here with the line that shows it (missions are read by
``--through`` and ``--visit``, not as maps).

The zones become the map by the one rule of fences
(:func:`rover_nfs.maps.fence_map.fence_to_map`). Errors name the line (1-based), the field and
the value: a bad row, a vertex count that is not a whole number of at least 3, a polygon
whose rows disagree with its count, a self-intersecting zone, inclusion zones with nothing in
common.

:func:`dump_polyfence` writes a map as a fence file MAVProxy's ``fence load`` takes: the
boundary as an inclusion polygon (or circle), each obstacle as an exclusion polygon (or
circle), the zones as they are in the map (not grown by any clearance), polygons before
circles, each zone's name as the comment above it, the map's origin in a comment at the
top, positions to the last digit (read back: the same floats, in the same local frame).

Pure: text in, map out, and back; :mod:`rover_nfs.maps.io` reads and writes the files.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.fence_map import (
    CircleZone,
    FencePoint,
    FenceZones,
    Place,
    PolygonZone,
    ZoneKind,
    fence_to_map,
)
from rover_nfs.maps.geojson import from_local_points
from rover_nfs.maps.local_json import polygon_points
from rover_nfs.maps.model import Circle, Map
from rover_nfs.maps.wpl import HEADER, WplRow, format_wpl_number, is_wpl, wpl_rows

__all__ = ["FENCE_COMMANDS", "dump_polyfence", "is_polyfence", "parse_polyfence"]

_RETURN_POINT = 5000
_POLYGON_INCLUSION = 5001
_POLYGON_EXCLUSION = 5002
_CIRCLE_INCLUSION = 5003
_CIRCLE_EXCLUSION = 5004
#: The MAV_CMD_NAV_FENCE_* commands, by number.
FENCE_COMMANDS = {
    _RETURN_POINT: "FENCE_RETURN_POINT",
    _POLYGON_INCLUSION: "FENCE_POLYGON_VERTEX_INCLUSION",
    _POLYGON_EXCLUSION: "FENCE_POLYGON_VERTEX_EXCLUSION",
    _CIRCLE_INCLUSION: "FENCE_CIRCLE_INCLUSION",
    _CIRCLE_EXCLUSION: "FENCE_CIRCLE_EXCLUSION",
}
_NAV_WAYPOINT = 16  # Mission Planner's home row
#: The frames whose x/y ArduPilot takes as a fence item's latitude/longitude.
_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
#: A legacy line: two numbers (pymavlink's own test for the format, ``[-0-9.]+\s+[-0-9.]+``).
_LEGACY_LINE = re.compile(r"^\s*[-+0-9.eE]+\s+[-+0-9.eE]+\s*$")
#: The comment that carries a map's origin (:func:`dump_polyfence`).
_ORIGIN_COMMENT = re.compile(r"^#\s*origin\s+(?P<values>.*)$")


def _first_line(text: str) -> str | None:
    """The first line that is neither blank nor a ``#`` comment."""
    for line in text.lstrip("\ufeff").splitlines():
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            return stripped
    return None


def is_polyfence(text: str) -> bool:
    """Whether ``text`` is a fence file: QGC WPL text whose first item is a fence command (or
    a home row, Mission Planner's), or legacy ``lat lon`` lines. A QGC WPL mission is not
    (:func:`parse_polyfence` says why, naming the line).

    >>> is_polyfence("QGC WPL 110\\n0 0 0 5004 5 0 0 0 -35.1 149.2 0 0\\n")
    True
    >>> is_polyfence("# saved\\n-35.1 149.2\\n")
    True
    >>> is_polyfence("QGC WPL 110\\n0 1 0 16 0 0 0 0 1 2 3 1\\n1 0 3 16 0 0 0 0 1 2 3 1")
    False
    """
    if is_wpl(text):
        try:
            rows = wpl_rows(text)
        except MapError:
            return False
        fence_rows = rows[1:] if rows and _is_home(rows[0]) else rows
        return bool(fence_rows) and fence_rows[0].command in FENCE_COMMANDS
    first = _first_line(text)
    return first is not None and _LEGACY_LINE.match(first) is not None


def _is_home(row: WplRow) -> bool:
    return row.index == 0 and row.command == _NAV_WAYPOINT


def parse_polyfence(text: str, *, source: str | None = None) -> Map:
    """A :class:`Map` from the text of a polyfence file (see the module docstring).

    Raises
    ------
    MapError
        For a bad file, naming ``source``, the line and the value.
    """
    try:
        return _parse(text)
    except MapError as err:
        raise err.with_source(source) if source else err from None


def _parse(text: str) -> Map:
    if not is_wpl(text):
        return _parse_legacy(text)
    rows = wpl_rows(text)
    if not rows:
        raise MapError("the file holds no fence items, so there is no map in it", line=1)
    home, home_source = _origin_comment(text)
    if _is_home(rows[0]) and len(rows) > 1:
        first = rows[0]
        if home is None and (first.x, first.y) != (0.0, 0.0):  # 0, 0: no home known
            home = GeoOrigin(_latitude(first.x, first.line), _longitude(first.y, first.line),
                             first.z)
            home_source = f"the home row, line {first.line}"
        rows = rows[1:]
    polygons: list[tuple[PolygonZone, list[int]]] = []
    circles: list[tuple[CircleZone, int]] = []
    return_point: FencePoint | None = None
    return_line = 0
    i = 0
    while i < len(rows):
        row = rows[i]
        _check_fence_row(row)
        if row.command in (_POLYGON_INCLUSION, _POLYGON_EXCLUSION):
            group = _polygon_rows(rows, i)
            polygons.append((PolygonZone(
                tuple((_latitude(r.x, r.line), _longitude(r.y, r.line)) for r in group),
                inclusion=row.command == _POLYGON_INCLUSION, name=row.comment),
                [r.line for r in group]))
            i += len(group)
            continue
        if row.command == _RETURN_POINT:
            if return_point is not None:
                raise MapError(f"a second fence return point (the first is on line "
                               f"{return_line})", line=row.line, field="command",
                               value=row.command)
            return_point = FencePoint(_latitude(row.x, row.line), _longitude(row.y, row.line))
            return_line = row.line
        else:
            radius_m = row.params[0]
            if not (math.isfinite(radius_m) and radius_m > 0.0):
                raise MapError("a fence circle's radius (param1) must be a number of metres "
                               "> 0", line=row.line, field="param1", value=radius_m)
            circles.append((CircleZone((_latitude(row.x, row.line), _longitude(row.y, row.line)),
                                       radius_m, inclusion=row.command == _CIRCLE_INCLUSION,
                                       name=row.comment), row.line))
        i += 1
    return _to_map(FenceZones(tuple(p for p, _ in polygons), tuple(c for c, _ in circles),
                              return_point),
                   [lines for _, lines in polygons], [line for _, line in circles], home,
                   home_source)


def _origin_comment(text: str) -> tuple[GeoOrigin | None, str | None]:
    """The origin a ``# origin LAT LON ALT`` comment above the first row gives (as
    :func:`dump_polyfence` writes it), and where it is; ``(None, None)`` without one."""
    for line_no, raw in enumerate(text.lstrip("\ufeff").splitlines()[1:], start=2):
        stripped = raw.strip()
        if stripped and not stripped.startswith("#"):
            break
        found = _ORIGIN_COMMENT.match(stripped)
        if found is None:
            continue
        try:
            lat_deg, lon_deg, alt_m = (float(v) for v in found["values"].split())
        except ValueError:
            raise MapError("an origin comment is '# origin LAT LON ALT_M', in degrees and "
                           "metres", line=line_no, value=stripped) from None
        if not math.isfinite(alt_m):
            raise MapError("the origin's altitude must be a number of metres", line=line_no,
                           value=stripped)
        return (GeoOrigin(_latitude(lat_deg, line_no), _longitude(lon_deg, line_no), alt_m),
                f"the origin comment, line {line_no}")
    return None, None


def _check_fence_row(row: WplRow) -> None:
    if row.command not in FENCE_COMMANDS:
        raise MapError(
            "not a fence command (5000-5004): a QGC WPL file with mission commands is a "
            "mission, not a map (give it to --through or --visit; a map file holds the "
            "fence)", line=row.line, field="command", value=row.command)
    if row.frame not in _GLOBAL_FRAMES:
        raise MapError("a fence item's frame must be a global one (0, 3, 5, 6, 10 or 11: "
                       "x and y a latitude and a longitude)", line=row.line, field="frame",
                       value=row.frame)


def _polygon_rows(rows: list[WplRow], start: int) -> list[WplRow]:
    """The rows of the polygon whose first vertex is ``rows[start]``: as many consecutive
    rows of its command and count as the count (``param1``) says."""
    first = rows[start]
    kind = "inclusion" if first.command == _POLYGON_INCLUSION else "exclusion"
    count = first.params[0]
    if not (math.isfinite(count) and count == int(count) and count >= 3):
        raise MapError(f"an {kind} polygon's vertex count (param1) must be a whole number, "
                       "at least 3", line=first.line, field="param1", value=count)
    n = int(count)
    group = rows[start:start + n]
    for k, row in enumerate(group):
        if row.command != first.command or row.params[0] != count:
            raise MapError(
                f"the {kind} polygon that starts on line {first.line} has {n} vertices "
                f"(param1) but only {k} rows of them follow: this row is "
                f"{FENCE_COMMANDS.get(row.command, 'another command')} with param1 "
                f"{format_wpl_number(row.params[0])}", line=row.line, field="command",
                value=row.command)
        _check_fence_row(row)
    if len(group) < n:
        raise MapError(f"the {kind} polygon that starts on line {first.line} has {n} "
                       f"vertices (param1) but the file ends after {len(group)}",
                       line=first.line, field="param1", value=count)
    return group


def _latitude(value: float, line: int) -> float:
    return _degrees(value, 90.0, "x/latitude", line)


def _longitude(value: float, line: int) -> float:
    return _degrees(value, 180.0, "y/longitude", line)


def _degrees(value: float, limit_deg: float, field: str, line: int) -> float:
    if math.isfinite(value) and -limit_deg <= value <= limit_deg:
        return value
    hint = ""
    if math.isfinite(value) and abs(value) <= limit_deg * 1e7:
        # A MISSION_ITEM_INT's integer position written as it is (a tool saving items it
        # never sent or got back as degrees writes 1e7 times the degrees).
        hint = (f"; it looks like degrees times 1e7 ({format_wpl_number(value / 1e7)}°): the "
                "file must hold degrees")
    raise MapError(f"must be degrees within ±{limit_deg:g}{hint}", line=line, field=field,
                   value=value)


def _to_map(fence: FenceZones, polygon_lines: list[list[int]], circle_lines: list[int],
            home: GeoOrigin | None, home_source: str | None = None) -> Map:
    def source_names(kind: ZoneKind, index: int, vertex: int | None) -> Place:
        if kind == "circle":
            zone = fence.circles[index]
            return Place(f"{'inclusion' if zone.inclusion else 'exclusion'} circle",
                         circle_lines[index])
        lines = polygon_lines[index]
        if vertex is not None:
            return Place("x/latitude, y/longitude", lines[vertex])
        what = "inclusion" if fence.polygons[index].inclusion else "exclusion"
        return Place(f"the {what} polygon of lines {lines[0]}-{lines[-1]}", lines[0])

    return fence_to_map(fence, origin=home, source_names=source_names,
                        origin_source=home_source)


def _parse_legacy(text: str) -> Map:
    points: list[tuple[float, float, int]] = []
    for line_no, raw in enumerate(text.lstrip("\ufeff").splitlines(), start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        parts = stripped.split()
        if len(parts) != 2:
            raise MapError("expected a latitude and a longitude (a legacy fence file has two "
                           "numbers a line)", line=line_no, value=stripped)
        try:
            lat_deg, lon_deg = float(parts[0]), float(parts[1])
        except ValueError:
            raise MapError("expected two numbers, latitude and longitude", line=line_no,
                           value=stripped) from None
        points.append((_latitude(lat_deg, line_no), _longitude(lon_deg, line_no), line_no))
    if len(points) < 5:
        raise MapError(f"a legacy fence file needs a return point and a polygon of at least 3 "
                       f"vertices closed by repeating the first: at least 5 points, not "
                       f"{len(points)}", line=points[-1][2] if points else 1)
    (ret_lat, ret_lon, _), first, *_, last = points
    if last[:2] != first[:2]:
        raise MapError(f"the last point must repeat the polygon's first vertex (line "
                       f"{first[2]}) to close it, as the legacy fence format has it",
                       line=last[2], value=f"{format_wpl_number(last[0])} "
                                          f"{format_wpl_number(last[1])}")
    vertices = points[1:-1]
    fence = FenceZones((PolygonZone(tuple((lat, lon) for lat, lon, _ in vertices),
                                    inclusion=True),),
                       return_point=FencePoint(ret_lat, ret_lon))
    m = _to_map(fence, [[line for _, _, line in vertices]], [], None)
    return replace(m, notes=("a legacy fence file: its first point is the return point, "
                             "the others one inclusion polygon", *m.notes))


def _row(index: int, command: int, param1: float, lat_deg: float, lon_deg: float) -> str:
    # Frame 0 (MAV_FRAME_GLOBAL) and autocontinue 0, as ArduPilot hands fence items out and
    # MAVProxy writes them; altitude 0 (a fence has none).
    return "\t".join([str(index), "0", "0", str(command), format_wpl_number(param1), "0", "0",
                      "0", format_wpl_number(lat_deg), format_wpl_number(lon_deg), "0", "0"])


def dump_polyfence(map: Map) -> str:
    """``map`` as the text of a QGC WPL 110 fence file (see the module docstring); needs
    ``map.origin``.

    Raises
    ------
    MapError
        If the map has no origin, or has neither boundary nor obstacles (a fence file of no
        zones would read back as no map).
    """
    if map.origin is None:
        raise MapError("a map without an origin cannot be written as a fence file "
                       "(set origin to the geographic point of local (0, 0))", field="origin")
    if map.boundary is None and not map.obstacles:
        raise MapError("a map with neither boundary nor obstacles has no fence to write",
                       field="obstacles")
    frame = LocalFrame(map.origin)
    o = map.origin
    # The origin rides in a comment (a fence has no place for it; every tool skips comments),
    # so that the map reads back in the same local frame.
    lines = [HEADER, f"# origin {format_wpl_number(o.lat_deg)} {format_wpl_number(o.lon_deg)} "
                     f"{format_wpl_number(o.alt_m)}"]
    rows = 0

    def zone(name: str, command: int, param1: float, latlons: list[tuple[float, float]]) -> None:
        nonlocal rows
        lines.append(f"# {' '.join(name.split())}")  # the name, on one line whatever it holds
        for lat_deg, lon_deg in latlons:
            lines.append(_row(rows, command, param1, lat_deg, lon_deg))
            rows += 1

    def polygon(points: list[list[float]], command: int, name: str) -> None:
        latlons = from_local_points(frame, [(x, y) for x, y in points])
        zone(name, command, len(latlons), latlons)

    def circle(disc: Circle, command: int, name: str) -> None:
        zone(name, command, disc.radius_m, from_local_points(frame, [disc.center]))

    if map.boundary_circle is not None:
        circle(map.boundary_circle, _CIRCLE_INCLUSION, "boundary")
    elif map.boundary is not None:
        polygon(polygon_points(map.boundary, "boundary"), _POLYGON_INCLUSION, "boundary")
    # Polygons, then circles: the order they read back in (and ArduPilot's own).
    for i, obs in enumerate(map.obstacles):
        if obs.circle is None:
            polygon(polygon_points(obs.polygon, f"obstacles[{i}]"), _POLYGON_EXCLUSION, obs.id)
    for obs in map.obstacles:
        if obs.circle is not None:
            circle(obs.circle, _CIRCLE_EXCLUSION, obs.id)
    return "\n".join(lines) + "\n"
