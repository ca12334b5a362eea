"""Route checks shared by the benchmarks: length, and validity against the map with shapely.

Not run on its own; ``benchmarks/planners.py`` and ``benchmarks/paper_table.py`` use it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from shapely.geometry import LineString, Polygon
from shapely.strtree import STRtree

from rover_nfs.maps.model import Map

XY = tuple[float, float]

#: Slack on the clearance and the boundary: far below any distance that matters, above rounding.
TOLERANCE_M = 1e-7


def path_length(points: Sequence[XY]) -> float:
    """Length of a polyline in metres (infinite for no path)."""
    if not points:
        return math.inf
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


def path_problem(
    map_: Map, shrunk_boundary: Polygon | None, clearance_m: float, path: Sequence[XY]
) -> str:
    """Why ``path`` is no valid route ('' when it is): a leg within ``clearance_m`` of an
    obstacle as given, or outside ``shrunk_boundary`` (the boundary shrunk by the clearance)."""
    if len(path) < 2:
        return "no path"
    tree = STRtree([o.polygon for o in map_.obstacles])
    inside = shrunk_boundary.buffer(TOLERANCE_M) if shrunk_boundary is not None else None
    for a, b in itertools.pairwise(path):
        leg = LineString([a, b])
        near = tree.query(leg, predicate="dwithin", distance=clearance_m - TOLERANCE_M)
        if len(near):
            return f"leg {a}->{b} within the clearance of {map_.obstacles[int(near[0])].id}"
        if inside is not None and not inside.covers(leg):
            return f"leg {a}->{b} outside the boundary"
    return ""


def route_problem(
    map_: Map,
    shrunk_boundary: Polygon | None,
    clearance_m: float,
    start: XY,
    goal: XY,
    path: Sequence[XY],
) -> str:
    """:func:`path_problem`, and that the path runs from ``start`` to ``goal``."""
    if not path or math.dist(path[0], start) > 1e-9 or math.dist(path[-1], goal) > 1e-9:
        return "does not join start and goal"
    return path_problem(map_, shrunk_boundary, clearance_m, path)
