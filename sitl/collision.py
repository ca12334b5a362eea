"""The collision monitor: where the rover's centre went that it should not have.

Given a :class:`rover_nfs.maps.Map` (local metres), it watches the rover's centre and records
each *entry* into an obstacle polygon and each *exit* from the boundary (one event per
crossing, not per step), keeps the driven track, and writes a JSON run summary. It only
records: it does not stop the rover. Sans-I/O apart from :meth:`CollisionMonitor.write_summary`.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import shapely
from shapely.geometry import Point

from rover_nfs.maps.model import Map

__all__ = ["CollisionEvent", "CollisionMonitor"]


@dataclass(frozen=True, slots=True)
class CollisionEvent:
    """One crossing: the rover's centre entered ``obstacle_id`` or left the boundary."""

    time_s: float
    kind: str  #: "obstacle" or "boundary"
    obstacle_id: str | None
    x_m: float
    y_m: float
    depth_m: float  #: distance inside the obstacle / outside the boundary at that moment

    def describe(self) -> str:
        """Short text for a STATUSTEXT (at most 50 characters)."""
        if self.kind == "obstacle":
            return f"Collision: entered {self.obstacle_id}"[:50]
        return "Collision: left the boundary"


class CollisionMonitor:
    """Watches positions in the map's local frame; see the module docstring."""

    def __init__(self, field_map: Map, *, track_spacing_m: float = 0.5) -> None:
        self.map = field_map
        self.events: list[CollisionEvent] = []
        self.track: list[tuple[float, float, float]] = []  # (t_s, x_m, y_m)
        self._track_spacing_m = track_spacing_m
        self._inside: dict[str, bool] = {o.id: False for o in field_map.obstacles}
        self._outside_boundary = False
        self._min_clearance_m = math.inf
        for obstacle in field_map.obstacles:
            shapely.prepare(obstacle.polygon)
        if field_map.boundary is not None:
            shapely.prepare(field_map.boundary)

    def update(self, time_s: float, x_m: float, y_m: float) -> list[CollisionEvent]:
        """Record the rover at (x, y); returns the crossings this position starts."""
        new: list[CollisionEvent] = []
        here = Point(x_m, y_m)
        last = self.track[-1] if self.track else None
        if last is None or math.hypot(x_m - last[1], y_m - last[2]) >= self._track_spacing_m:
            self.track.append((time_s, x_m, y_m))
        for obstacle in self.map.obstacles:
            distance_m = obstacle.polygon.exterior.distance(here)
            inside = obstacle.polygon.contains(here)
            if not inside:
                self._min_clearance_m = min(self._min_clearance_m, distance_m)
            if inside and not self._inside[obstacle.id]:
                new.append(CollisionEvent(time_s, "obstacle", obstacle.id, x_m, y_m, distance_m))
            self._inside[obstacle.id] = inside
        boundary = self.map.boundary
        if boundary is not None:
            outside = not boundary.covers(here)
            if outside and not self._outside_boundary:
                new.append(CollisionEvent(
                    time_s, "boundary", None, x_m, y_m, boundary.exterior.distance(here)))
            self._outside_boundary = outside
        self.events += new
        return new

    def summary(self) -> dict[str, object]:
        """The run summary: events, minimum clearance to any obstacle and the driven track."""
        return {
            "map": self.map.name,
            "collisions": [asdict(e) for e in self.events],
            "collision_count": len(self.events),
            "min_obstacle_clearance_m": (
                None if math.isinf(self._min_clearance_m) else self._min_clearance_m
            ),
            "track": [{"t_s": t, "x_m": x, "y_m": y} for t, x, y in self.track],
        }

    def write_summary(self, path: str | Path, extra: dict[str, object] | None = None) -> None:
        """Write :meth:`summary` (plus ``extra`` fields) as JSON to ``path``."""
        data = self.summary()
        if extra:
            data.update(extra)
        Path(path).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
