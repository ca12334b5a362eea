"""The driven track: its points, the CSV file it streams into, its length and closest approach.

``track.csv`` is written one row at a time, flushed after each, as positions arrive: a process
that is killed mid-run still leaves the track up to its last position.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from shapely.geometry import LineString, Point

from rover_nfs.maps.model import Map

__all__ = ["TRACK_COLUMNS", "TrackCsv", "TrackPoint", "closest_approach_m", "driven_length_m"]

TRACK_COLUMNS = ("time_s", "lat_deg", "lon_deg", "x_m", "y_m", "speed_m_s")


@dataclass(frozen=True)
class TrackPoint:
    """One position of the driven track (``time_s``: seconds since the run began)."""

    time_s: float
    lat_deg: float
    lon_deg: float
    x_m: float
    y_m: float
    speed_m_s: float | None


def driven_length_m(track: Sequence[TrackPoint]) -> float:
    """Metres along the track: the sum of its legs."""
    return math.fsum(math.dist((a.x_m, a.y_m), (b.x_m, b.y_m))
                     for a, b in itertools.pairwise(track))


def closest_approach_m(map_: Map, track: Sequence[TrackPoint]) -> tuple[float, str] | None:
    """The smallest distance of the driven track to any obstacle, and that obstacle's id."""
    if not track or not map_.obstacles:
        return None
    coords = [(p.x_m, p.y_m) for p in track]
    path = LineString(coords) if len(coords) > 1 else Point(coords[0])
    best = min(((path.distance(o.polygon), o.id) for o in map_.obstacles), key=lambda t: t[0])
    return best


def _row(p: TrackPoint) -> list[str]:
    return [f"{p.time_s:.3f}", f"{p.lat_deg:.7f}", f"{p.lon_deg:.7f}", f"{p.x_m:.3f}",
            f"{p.y_m:.3f}", "" if p.speed_m_s is None else f"{p.speed_m_s:.2f}"]


class TrackCsv:
    """``track.csv``, open for appending: a header, then one flushed row per :meth:`append`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._handle: TextIO = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._handle)
        self._writer.writerow(TRACK_COLUMNS)
        self._handle.flush()

    def append(self, point: TrackPoint) -> None:
        self._writer.writerow(_row(point))
        self._handle.flush()

    def close(self) -> Path:
        self._handle.close()
        return self.path

    @classmethod
    def write(cls, path: Path, track: Sequence[TrackPoint]) -> Path:
        """The whole of ``track`` into ``path`` at once."""
        out = cls(path)
        try:
            for point in track:
                out._writer.writerow(_row(point))
        finally:
            out.close()
        return path
