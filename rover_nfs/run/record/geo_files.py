"""The run on a map of the world: ``track.gpx`` and ``track.kml``.

Both hold the driven track (with its times), the planned route, and the start and goal (each
goal, "goal 1", "goal 2", ..., of a route through several), in WGS84: GPX (gpxpy writes it) for
GPS tools and loggers, KML (fastkml writes it) for Google Earth and QGroundControl. Each writer
takes the points already converted to latitude and longitude, so neither needs the map's frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

from rover_nfs.run.record.track import TrackPoint

__all__ = ["LatLon", "RunGeometry", "write_gpx", "write_kml"]

LatLon = tuple[float, float]


@dataclass(frozen=True)
class RunGeometry:
    """What the GPX and KML files show: ``started_unix_s`` is the wall-clock time of the
    track's ``time_s`` 0; ``alt_m`` the map origin's height (AMSL)."""

    name: str
    track: Sequence[TrackPoint]
    route: Sequence[LatLon]
    start: LatLon | None
    goal: LatLon | None
    started_unix_s: float
    alt_m: float = 0.0
    creator: str = "rover-nfs"
    #: The goals of a route through several, named (instead of the one ``goal``).
    goals: Sequence[tuple[str, LatLon]] = ()

    def marks(self) -> list[tuple[str, LatLon]]:
        """The named points: the start, then the goal or each goal."""
        goals = list(self.goals) or ([("goal", self.goal)] if self.goal is not None else [])
        return ([("start", self.start)] if self.start is not None else []) + goals


def write_gpx(path: Path, run: RunGeometry) -> Path:
    """The run as GPX 1.1: a track (``trk``) driven, a route (``rte``) planned, and the start
    and goal as waypoints (``wpt``)."""
    import gpxpy.gpx

    gpx = gpxpy.gpx.GPX()
    gpx.creator = run.creator
    gpx.name = run.name
    t0 = datetime.fromtimestamp(run.started_unix_s, UTC)
    for label, point in run.marks():
        gpx.waypoints.append(gpxpy.gpx.GPXWaypoint(point[0], point[1], elevation=run.alt_m,
                                                   name=label))
    if run.route:
        route = gpxpy.gpx.GPXRoute(name="planned route")
        route.points.extend(gpxpy.gpx.GPXRoutePoint(lat, lon, elevation=run.alt_m)
                            for lat, lon in run.route)
        gpx.routes.append(route)
    track = gpxpy.gpx.GPXTrack(name="driven track")
    segment = gpxpy.gpx.GPXTrackSegment()
    segment.points.extend(
        gpxpy.gpx.GPXTrackPoint(p.lat_deg, p.lon_deg, elevation=run.alt_m,
                                time=t0 + timedelta(seconds=p.time_s), speed=p.speed_m_s)
        for p in run.track)
    track.segments.append(segment)
    gpx.tracks.append(track)
    path.write_text(gpx.to_xml(version="1.1"), encoding="utf-8")
    return path


#: KML colours are aabbggrr: the driven track red, the planned route blue (as in route.png).
_TRACK_COLOUR = "ff0000ff"
_ROUTE_COLOUR = "ffff0000"


def write_kml(path: Path, run: RunGeometry) -> Path:
    """The run as KML 2.2: the driven track and the planned route as lines (clamped to the
    ground), the start and goal as points."""
    import pygeoif.geometry as geo
    from fastkml import Document, Placemark, kml
    from fastkml.styles import LineStyle, Style

    def line(name: str, points: Sequence[LatLon], colour: str) -> Placemark:
        style = Style(styles=[LineStyle(color=colour, width=3.0)])
        return Placemark(name=name, styles=[style], geometry=geo.LineString(
            [(lon, lat, run.alt_m) for lat, lon in points]))

    features: list[Placemark] = []
    if len(run.track) >= 2:
        features.append(line("driven track", [(p.lat_deg, p.lon_deg) for p in run.track],
                             _TRACK_COLOUR))
    if len(run.route) >= 2:
        features.append(line("planned route", run.route, _ROUTE_COLOUR))
    for label, point in run.marks():
        features.append(Placemark(name=label, geometry=geo.Point(point[1], point[0])))
    document = kml.KML(features=[Document(name=run.name, features=features)])
    path.write_text(document.to_string(prettyprint=True) + "\n", encoding="utf-8")
    return path
