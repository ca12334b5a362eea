"""The record of a run: plan, mission, driven track, picture and summary, in one directory.

Files written by :func:`write_run_record`:

- ``plan.json``: the route as planned (``Route.to_json()``), with the map's name and clearances;
- ``mission.waypoints``: the mission uploaded (QGC WPL 110: Mission Planner, MAVProxy, QGC);
- ``track.csv`` and ``track.json``: the driven track (time, latitude, longitude, local x/y,
  speed);
- ``route.png``: the map with the planned route and the driven track;
- ``summary.json``: how the run ended, its times, distances and the closest approach of the
  driven track to any obstacle.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from shapely.geometry import LineString, Point

from rover_nfs.maps.model import Map
from rover_nfs.planning.route import Route

__all__ = ["TrackPoint", "closest_approach_m", "write_run_record"]


@dataclass(frozen=True)
class TrackPoint:
    """One position of the driven track."""

    time_s: float
    lat_deg: float
    lon_deg: float
    x_m: float
    y_m: float
    speed_m_s: float | None


def closest_approach_m(map_: Map, track: Sequence[TrackPoint]) -> tuple[float, str] | None:
    """The smallest distance of the driven track to any obstacle, and that obstacle's id."""
    if not track or not map_.obstacles:
        return None
    coords = [(p.x_m, p.y_m) for p in track]
    path = LineString(coords) if len(coords) > 1 else Point(coords[0])
    best = min(((path.distance(o.polygon), o.id) for o in map_.obstacles), key=lambda t: t[0])
    return best


def write_run_record(
    directory: str | Path,
    *,
    map_: Map,
    route: Route,
    mission_text: str | None,
    track: Sequence[TrackPoint],
    summary: dict[str, Any],
    planning_clearance_m: float | None = None,
) -> dict[str, Path]:
    """Write the record into ``directory`` (created); returns the paths by kind."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths: dict[str, Path] = {}

    plan = route.to_json()
    plan["map"] = map_.name
    plan["planning_clearance_m"] = planning_clearance_m
    paths["plan"] = out / "plan.json"
    paths["plan"].write_text(json.dumps(plan, indent=1) + "\n", encoding="utf-8")

    if mission_text is not None:
        paths["mission"] = out / "mission.waypoints"
        paths["mission"].write_text(mission_text, encoding="utf-8")

    paths["track_csv"] = out / "track.csv"
    with paths["track_csv"].open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["time_s", "lat_deg", "lon_deg", "x_m", "y_m", "speed_m_s"])
        for p in track:
            writer.writerow([f"{p.time_s:.3f}", f"{p.lat_deg:.7f}", f"{p.lon_deg:.7f}",
                             f"{p.x_m:.3f}", f"{p.y_m:.3f}",
                             "" if p.speed_m_s is None else f"{p.speed_m_s:.2f}"])
    paths["track_json"] = out / "track.json"
    paths["track_json"].write_text(json.dumps([asdict(p) for p in track]) + "\n",
                                   encoding="utf-8")

    approach = closest_approach_m(map_, track)
    driven_m = math.fsum(
        math.dist((a.x_m, a.y_m), (b.x_m, b.y_m)) for a, b in itertools.pairwise(track)
    )
    full_summary = {
        **summary,
        "planned_length_m": route.length_m,
        "driven_length_m": driven_m,
        "track_points": len(track),
        "closest_approach_m": None if approach is None else approach[0],
        "closest_obstacle": None if approach is None else approach[1],
        "planning_clearance_m": planning_clearance_m,
    }
    paths["summary"] = out / "summary.json"
    paths["summary"].write_text(json.dumps(full_summary, indent=1) + "\n", encoding="utf-8")

    from rover_nfs.plotting import plot_route

    paths["picture"] = plot_route(
        map_, route, out / "route.png",
        driven_track=[(p.x_m, p.y_m) for p in track],
        title=f"{map_.name or 'run'}: planned {route.length_m:.1f} m, driven {driven_m:.1f} m",
    )
    return paths
