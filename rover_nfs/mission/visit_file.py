"""The goals a file lists, for ``--visit FILE``: the places to visit, in file order, and the
speed to drive to each where the file gives one.

Read by content, whatever the extension says:

- QGC WPL 110 text (``.waypoints``, ``.txt``; Mission Planner, MAVProxy) and QGroundControl's
  ``.plan``: each positioned navigation item (a command of
  :data:`~rover_nfs.maps.qgc_plan.NAV_POSITION_COMMANDS`: waypoints, spline waypoints,
  loiters) is a goal; home at seq 0 is the start, not a goal, and an item at 0, 0 (MAVLink's
  "where the vehicle is") has no place to visit. A ``DO_CHANGE_SPEED`` sets the speed of every
  goal after it, until the next one; one below 0.05 m/s (MAVLink's -1, "no change") changes
  nothing, as on Rover (``AR_WPNav`` ignores it). The other items (DO commands, jumps, the time
  a loiter waits) are not goals and are not kept: ``mission --through`` keeps a mission whole.
- GeoJSON (RFC 7946, ``[lon, lat]``): each ``Point`` feature is a goal (each point of a
  ``MultiPoint``), with its ``properties.name`` and ``properties.speed_m_s``; a point whose
  ``properties.role`` is ``start`` or ``origin`` (a rover-nfs map's) is not, and features of
  other geometries (a map's obstacles) are passed over.
- KML: each ``Placemark`` with a ``Point``, with its ``name`` and an ``ExtendedData`` value
  ``speed_m_s``; read by fastkml.
- CSV (read by :mod:`csv`) with a header naming its columns: ``lat,lon`` (degrees) or
  ``x,y`` (the map's local metres, east and north), and optionally ``speed_m_s`` and ``name``.

In every format a goal without a speed of its own has the one before it in the file (the
first ones none: the mission's), so each goal's :attr:`VisitPoint.speed_m_s` is the speed in
force where it is, whichever goals are dropped and in whatever order they are visited.

Every mistake is a :class:`~rover_nfs.mission.errors.MissionError` (or the map readers'
``MapError``) naming the file, the line or feature, and the value. Placing the points on a map
(degrees need its origin) is the caller's: :attr:`VisitPoint.in_degrees` says which they are.

:func:`loads_visit` is pure; :func:`load_visit` is the thin file wrapper.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from rover_nfs.errors import InputError
from rover_nfs.maps.geojson import check_position
from rover_nfs.maps.io import read_text_file
from rover_nfs.maps.local_json import MAX_LOCAL_DISTANCE_M, join_path
from rover_nfs.maps.qgc_plan import NAV_POSITION_COMMANDS
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.model import GLOBAL_FRAMES, Command, Mission, command_name
from rover_nfs.mission.plan_file import loads_plan
from rover_nfs.mission.speed import MIN_SPEED_M_S, check_speed_m_s
from rover_nfs.mission.waypoints_file import is_waypoints, loads_waypoints
from rover_nfs.text import short_number

__all__ = ["CSV_COLUMNS", "VisitPoint", "load_visit", "loads_visit"]

#: The columns a CSV file may have (a header names them, in any order).
CSV_COLUMNS = ("lat", "lon", "x", "y", "speed_m_s", "name")
#: What the errors call the file.
_WHAT = "file of goals (mission, GeoJSON, KML or CSV)"
#: Point roles of a rover-nfs GeoJSON map that are not places to visit.
_NOT_GOAL_ROLES = ("start", "origin")


@dataclass(frozen=True)
class VisitPoint:
    """One goal of a file: ``position`` is (lat_deg, lon_deg) when ``in_degrees``, else the
    map's local (x_m, y_m); ``where`` says where in the file it is (``line 3``,
    ``features[2]``, ``mission item 4``) and ``line`` the line when the format has lines."""

    position: tuple[float, float]
    in_degrees: bool
    where: str
    line: int | None = None
    name: str | None = None
    speed_m_s: float | None = None

    @property
    def label(self) -> str:
        """``line 3`` or ``line 3 ('pump')``: where, and the name when the file gives one."""
        return f"{self.where} ({self.name!r})" if self.name else self.where


def load_visit(path: str | os.PathLike[str]) -> tuple[VisitPoint, ...]:
    """The goals in file ``path`` (see the module docstring); a missing, empty or unreadable
    file is a :class:`MissionError` naming it."""
    text = read_text_file(path, what=_WHAT, error=MissionError)
    return loads_visit(text, source=str(path))


def loads_visit(text: str, *, source: str | None = None) -> tuple[VisitPoint, ...]:
    """The goals in ``text``, in file order; errors name ``source`` and the line or feature.

    >>> [p.position for p in loads_visit("lat,lon\\n52.0,5.0\\n52.001,5.002\\n")]
    [(52.0, 5.0), (52.001, 5.002)]
    """
    try:
        points = _read(text.lstrip("\ufeff"), source)
    except InputError as error:
        raise (error.with_source(source) if source else error) from None
    if not points:
        raise MissionError("no goals in it: it has no positioned waypoints, Point features, "
                           "Placemarks with a Point or CSV rows", source=source)
    return _speeds_carried(points)


def _speeds_carried(points: tuple[VisitPoint, ...]) -> tuple[VisitPoint, ...]:
    """Each point with the speed in force where it is in the file: its own, or the one
    before's. So a leg keeps its speed whatever order the goals are visited in, and whichever
    are dropped (as a mission's ``DO_CHANGE_SPEED`` holds until the next)."""
    out: list[VisitPoint] = []
    speed_m_s: float | None = None
    for point in points:
        speed_m_s = point.speed_m_s if point.speed_m_s is not None else speed_m_s
        out.append(dataclasses.replace(point, speed_m_s=speed_m_s))
    return tuple(out)


def _read(text: str, source: str | None) -> tuple[VisitPoint, ...]:
    stripped = text.strip()
    if not stripped:
        raise MissionError("the file is empty: expected a mission, GeoJSON, KML or a CSV "
                           f"with a header ({','.join(CSV_COLUMNS)})", line=1)
    if is_waypoints(stripped):
        mission = loads_waypoints(text, source=source)
        return _mission_points(mission, _waypoints_item_lines(text))
    if stripped.startswith("{"):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise MissionError(f"not valid JSON: {error.msg}", line=error.lineno,
                               value=f"column {error.colno}") from None
        if isinstance(data, dict) and data.get("fileType") == "Plan":
            return _mission_points(loads_plan(text, source=source).mission, None)
        return _geojson_points(data)
    if stripped.startswith("<"):
        return _kml_points(text)
    return _csv_points(text)


# -- missions -----------------------------------------------------------------------------------

def _waypoints_item_lines(text: str) -> list[int]:
    """The line of each item of QGC WPL text, by seq (the reader skips blank and ``#`` lines)."""
    return [number for number, raw in enumerate(text.splitlines()[1:], start=2)
            if raw.strip() and not raw.strip().startswith("#")]


def _mission_points(mission: Mission, lines: list[int] | None) -> tuple[VisitPoint, ...]:
    """Each positioned navigation item after home, with the speed a ``DO_CHANGE_SPEED``
    before it set (see the module docstring)."""
    out: list[VisitPoint] = []
    speed_m_s: float | None = None
    first = 1 if mission.home_seq0 else 0
    for seq in range(first, len(mission.items)):
        item = mission.items[seq]
        line = None if lines is None else lines[seq]
        # A .plan's items are numbered without home (mission.items[0] is seq 1).
        where = f"mission item {seq}" if lines is not None else f"mission.items[{seq - first}]"
        if item.command == Command.DO_CHANGE_SPEED:
            if item.param2 >= MIN_SPEED_M_S:
                try:
                    speed_m_s = check_speed_m_s(item.param2, field=f"{where} param2 (speed)")
                except MissionError as error:
                    raise MissionError(error.reason, line=line, field=error.field,
                                       value=item.param2) from None
            continue
        if item.command not in NAV_POSITION_COMMANDS:
            continue
        if item.frame not in GLOBAL_FRAMES:
            raise MissionError(
                f"{command_name(item.command)} in frame {item.frame}: only a global frame "
                f"({', '.join(map(str, sorted(GLOBAL_FRAMES)))}) gives a place to visit",
                line=line, field=where, value=item.frame)
        if (item.lat_deg == 0.0 and item.lon_deg == 0.0) or math.isnan(item.lat_deg) or \
                math.isnan(item.lon_deg):
            continue  # MAVLink's "where the vehicle is" (or a .plan's null): no place of its own
        out.append(VisitPoint((item.lat_deg, item.lon_deg), True, where, line,
                              speed_m_s=speed_m_s))
    return tuple(out)


# -- GeoJSON ------------------------------------------------------------------------------------

def _geojson_points(data: Any) -> tuple[VisitPoint, ...]:
    if not isinstance(data, dict) or data.get("type") not in ("FeatureCollection", "Feature"):
        raise MissionError('expected a GeoJSON FeatureCollection or Feature (or a .plan with '
                           '"fileType": "Plan")', field="type",
                           value=data.get("type") if isinstance(data, dict) else data)
    if data["type"] == "Feature":
        features: list[tuple[str, Any]] = [("", data)]
    else:
        raw = data.get("features")
        if not isinstance(raw, list):
            raise MissionError("expected an array of features", field="features", value=raw)
        features = [(f"features[{i}]", feature) for i, feature in enumerate(raw)]
    out: list[VisitPoint] = []
    for path, feature in features:
        out.extend(_feature_points(feature, path))
    return tuple(out)


def _feature_points(feature: Any, path: str) -> Iterator[VisitPoint]:
    if not isinstance(feature, dict) or feature.get("type") != "Feature":
        raise MissionError('expected a feature ("type": "Feature")', field=path or "type",
                           value=feature.get("type") if isinstance(feature, dict) else feature)
    properties = feature.get("properties") or {}
    if not isinstance(properties, dict):
        raise MissionError("expected an object", field=join_path(path, "properties"),
                           value=properties)
    geometry = feature.get("geometry")
    if not isinstance(geometry, dict) or geometry.get("type") not in ("Point", "MultiPoint"):
        return  # a line or polygon (a map's obstacle), or no geometry: not a place
    if properties.get("role") in _NOT_GOAL_ROLES:
        return
    name = properties.get("name")
    name = None if name is None else str(name)
    speed_m_s = _property_speed(properties.get("speed_m_s"),
                                join_path(join_path(path, "properties"), "speed_m_s"))
    coordinates_path = join_path(join_path(path, "geometry"), "coordinates")
    coordinates = geometry.get("coordinates")
    positions: list[tuple[str, Any]] = [(coordinates_path, coordinates)]
    if geometry["type"] == "MultiPoint":
        if not isinstance(coordinates, list):
            raise MissionError("expected an array of positions", field=coordinates_path,
                               value=coordinates)
        positions = [(join_path(coordinates_path, i), c) for i, c in enumerate(coordinates)]
    for position_path, position in positions:
        lat_deg, lon_deg, _alt_m = check_position(position, position_path, lat_first=False,
                                                  label=f"the point {name!r}" if name else None)
        yield VisitPoint((lat_deg, lon_deg), True, position_path.removesuffix(
            ".geometry.coordinates") or "the feature", name=name, speed_m_s=speed_m_s)


def _property_speed(value: Any, path: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionError("expected a number of m/s", field=path, value=value)
    return check_speed_m_s(value, field=path)


# -- KML ----------------------------------------------------------------------------------------

def _kml_points(text: str) -> tuple[VisitPoint, ...]:
    """Each Placemark with a Point, in document order, read by fastkml one by one (its reader
    of a whole document groups Folders before Placemarks, losing their order)."""
    from fastkml import Placemark, config
    from pygeoif.geometry import Point as KmlPoint

    try:
        # Bytes, as lxml refuses text that declares its encoding (as KML files do).
        root = config.etree.fromstring(text.encode("utf-8"))
    except SyntaxError as error:  # lxml's XMLSyntaxError
        raise MissionError(f"not valid XML (KML): {error.msg}", line=error.lineno) from None
    out: list[VisitPoint] = []
    for number, element in enumerate(root.iter("{*}Placemark"), start=1):
        where = f"Placemark {number}"
        line = element.sourceline
        namespace = element.tag[:element.tag.index("}") + 1] if "}" in element.tag else ""
        try:
            placemark = Placemark.class_from_element(ns=namespace, element=element,
                                                     strict=False)
        except (ValueError, TypeError, AttributeError) as error:
            raise MissionError(f"a Placemark fastkml cannot read ({error})", line=line,
                               field=where) from None
        geometry = placemark.geometry
        if not isinstance(geometry, KmlPoint):
            continue
        lon_deg, lat_deg = geometry.x, geometry.y
        if not -90.0 <= lat_deg <= 90.0 or not -180.0 <= lon_deg <= 180.0:
            raise MissionError("expected longitude,latitude within [-180, 180], [-90, 90] "
                               "degrees (KML coordinates are lon,lat)", line=line, field=where,
                               value=(lon_deg, lat_deg))
        out.append(VisitPoint((lat_deg, lon_deg), True, where, line, name=placemark.name or None,
                              speed_m_s=_kml_speed(placemark, where, line)))
    return tuple(out)


def _kml_speed(placemark: Any, where: str, line: int | None) -> float | None:
    extended = getattr(placemark, "extended_data", None)
    for element in getattr(extended, "elements", None) or []:
        if getattr(element, "name", None) == "speed_m_s":
            return _number_text(getattr(element, "value", None), f"{where} speed_m_s", line,
                                speed=True)
    return None


# -- CSV ----------------------------------------------------------------------------------------

def _csv_points(text: str) -> tuple[VisitPoint, ...]:
    rows = csv.reader(text.splitlines())
    header: list[str] | None = None
    columns: dict[str, int] = {}
    out: list[VisitPoint] = []
    for row in rows:
        if not any(cell.strip() for cell in row):
            continue
        line = rows.line_num
        if header is None:
            header = [cell.strip().lower() for cell in row]
            columns = _csv_columns(header, line)
            continue
        if len(row) != len(header):
            raise MissionError(f"expected {len(header)} values, as the header names",
                               line=line, value=len(row))
        out.append(_csv_point(row, columns, line))
    return tuple(out)


def _csv_columns(header: list[str], line: int) -> dict[str, int]:
    unknown = [name for name in header if name not in CSV_COLUMNS]
    if unknown:
        raise MissionError("not a known column; the header names lat,lon or x,y, and "
                           "optionally speed_m_s and name (the file is read as CSV: it is "
                           "not a mission, GeoJSON or KML)", line=line, value=unknown[0])
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise MissionError("a column named twice", line=line, value=repeated[0])
    has_degrees = "lat" in header or "lon" in header
    has_metres = "x" in header or "y" in header
    if has_degrees == has_metres:
        raise MissionError("the header needs lat,lon (degrees) or x,y (metres), one pair of "
                           "the two", line=line, value=",".join(header))
    pair = ("lat", "lon") if has_degrees else ("x", "y")
    missing = [name for name in pair if name not in header]
    if missing:
        raise MissionError(f"the header has no {missing[0]} column beside "
                           f"{pair[1 - pair.index(missing[0])]}", line=line,
                           value=",".join(header))
    return {name: header.index(name) for name in header}


def _csv_point(row: list[str], columns: dict[str, int], line: int) -> VisitPoint:
    in_degrees = "lat" in columns
    first, second = ("lat", "lon") if in_degrees else ("x", "y")
    a = _number_text(row[columns[first]], first, line)
    b = _number_text(row[columns[second]], second, line)
    assert a is not None and b is not None
    if in_degrees:
        if not -90.0 <= a <= 90.0:
            raise MissionError("latitude must be within [-90, 90] degrees (lat comes first in "
                               "the header's pair? check the column names)", line=line,
                               field="lat", value=row[columns["lat"]])
        if not -180.0 <= b <= 180.0:
            raise MissionError("longitude must be within [-180, 180] degrees", line=line,
                               field="lon", value=row[columns["lon"]])
    elif math.hypot(a, b) > MAX_LOCAL_DISTANCE_M:
        raise MissionError(f"point is {math.hypot(a, b) / 1000.0:.4g} km from the map's local "
                           f"(0, 0) (limit {short_number(MAX_LOCAL_DISTANCE_M / 1000.0)} km)",
                           line=line, field="x,y", value=f"{row[columns['x']].strip()},"
                                                         f"{row[columns['y']].strip()}")
    speed_m_s = None
    if "speed_m_s" in columns and row[columns["speed_m_s"]].strip():
        speed_m_s = _number_text(row[columns["speed_m_s"]], "speed_m_s", line, speed=True)
    name = row[columns["name"]].strip() or None if "name" in columns else None
    return VisitPoint((a, b), in_degrees, f"line {line}", line, name=name, speed_m_s=speed_m_s)


def _number_text(text: Any, field: str, line: int | None, *, speed: bool = False
                 ) -> float | None:
    """A number written as text (a CSV cell, a KML value): finite, and for ``speed`` a speed
    Rover can be asked for."""
    if text is None:
        return None
    try:
        value = float(str(text).strip())
    except ValueError:
        raise MissionError("expected a number", line=line, field=field, value=text) from None
    if not math.isfinite(value):
        raise MissionError("expected a finite number", line=line, field=field, value=text)
    if speed:
        try:
            return check_speed_m_s(value, field=field)
        except MissionError as error:
            raise MissionError(error.reason, line=line, field=field, value=text) from None
    return value
