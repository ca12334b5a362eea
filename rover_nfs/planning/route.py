"""The result of planning: a :class:`Route`, the planner's explanation trace, and the
clean-up every planned route gets (:func:`drop_redundant_points`: no repeated points, no
corners on a straight line between their neighbours)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from rover_nfs.geometry.polygons import NODE_OFFSET_M
from rover_nfs.maps.model import Point
from rover_nfs.planning.changes import MapChange

__all__ = [
    "COLLINEAR_TOLERANCE_M",
    "ExactTrace",
    "NfsStep",
    "NfsTrace",
    "Route",
    "TourTrace",
    "drop_redundant_points",
    "path_length_m",
]

#: A corner this close (metres) to the straight leg joining its neighbours is no corner: it is
#: dropped. Far above the rounding of coordinates (about 1e-11 m at 50 km from the origin), so
#: corners that are collinear up to floating-point noise go; a tenth of
#: :data:`~rover_nfs.geometry.polygons.NODE_OFFSET_M`, the micrometre by which corners sit
#: outside the inflated obstacles, so the leg that replaces a dropped corner comes at most a
#: tenth of that margin closer to them and the route stays valid (it would take ten corners
#: in a row, each off the line by the whole tolerance, to use the margin up).
COLLINEAR_TOLERANCE_M = NODE_OFFSET_M / 10


def path_length_m(points: Sequence[Point]) -> float:
    """Sum of the straight legs between consecutive points, in metres."""
    # map over two slices, not a generator of pairs: NFS's core step calls this twice.
    return math.fsum(map(math.dist, points, points[1:]))


def _distance_to_segment_m(p: Point, a: Point, b: Point) -> float:
    """Distance from ``p`` to the segment ``a``-``b`` (to ``a`` when they coincide)."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length_sq = dx * dx + dy * dy
    t = 0.0 if length_sq == 0.0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy)
                                              / length_sq))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def drop_redundant_points(points: Sequence[Point], tolerance_m: float = COLLINEAR_TOLERANCE_M
                          ) -> tuple[Point, ...]:
    """``points`` without the interior points that lie within ``tolerance_m`` of the segment
    joining their neighbours: repeated points and corners on a straight line.

    The start and the goal are always kept (a route from a point to itself stays two points).
    The result is a subsequence of ``points`` in which no interior point lies within
    ``tolerance_m`` of the segment joining its neighbours (a point dropped makes its
    neighbours neighbours, and they are checked again). Each point dropped moves the route by
    at most ``tolerance_m`` (every point of the two legs it joined is that close to the new
    leg) and shortens it by at most ``2 × tolerance_m``; the route never gets longer.

    >>> drop_redundant_points(((0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 0.0), (2.0, 3.0)))
    ((0.0, 0.0), (2.0, 0.0), (2.0, 3.0))
    """
    kept: list[Point] = []
    for point in points:
        kept.append(point)
        while len(kept) >= 3 and _distance_to_segment_m(kept[-2], kept[-3],
                                                        kept[-1]) <= tolerance_m:
            del kept[-2]
    return tuple(kept)


@dataclass(frozen=True)
class NfsStep:
    """One advance of NFS: from ``source`` the back-chained temporary destinations, in the
    order they were found (first: nearest the goal), and the next temporary source chosen."""

    source: Point
    temporary_destinations: tuple[Point, ...]
    next_source: Point


@dataclass(frozen=True)
class NfsTrace:
    """What NFS did: its steps, the temporary sources in order, and whether it fell back.

    ``fallback`` is ``None`` when NFS itself produced the route, otherwise the name of the
    planner that did (``"exact"``) with ``fallback_reason`` saying why NFS gave up.
    ``skipped_nodes`` counts temporary sources removed by the shortcut pass and
    ``refined_saving_m`` the metres the improvements beyond the paper saved against the forward
    taut route (both ``nfs`` only; see :mod:`rover_nfs.planning.refine`). ``steps`` and
    ``temporary_sources`` are always those of the forward pass.
    """

    steps: tuple[NfsStep, ...] = ()
    temporary_sources: tuple[Point, ...] = ()
    fallback: str | None = None
    fallback_reason: str | None = None
    skipped_nodes: int = 0
    refined_saving_m: float = 0.0
    segment_queries: int = 0

    @property
    def temporary_destinations(self) -> tuple[Point, ...]:
        """Every temporary destination found, step by step, in order."""
        return tuple(p for step in self.steps for p in step.temporary_destinations)

    def to_json(self) -> dict[str, object]:
        return {
            "kind": "nfs",
            "temporary_sources": [list(p) for p in self.temporary_sources],
            "temporary_destinations": [list(p) for p in self.temporary_destinations],
            "steps": [
                {
                    "source": list(s.source),
                    "temporary_destinations": [list(p) for p in s.temporary_destinations],
                    "next_source": list(s.next_source),
                }
                for s in self.steps
            ],
            "fallback": self.fallback,
            "fallback_reason": self.fallback_reason,
            "skipped_nodes": self.skipped_nodes,
            "refined_saving_m": self.refined_saving_m,
            "segment_queries": self.segment_queries,
        }


@dataclass(frozen=True)
class ExactTrace:
    """What the exact planner did: nodes expanded and edges checked for visibility."""

    nodes: int = 0
    expanded: int = 0
    edges_checked: int = 0
    upper_bound_m: float | None = None

    def to_json(self) -> dict[str, object]:
        return {
            "kind": "exact",
            "nodes": self.nodes,
            "expanded": self.expanded,
            "edges_checked": self.edges_checked,
            "upper_bound_m": self.upper_bound_m,
        }


@dataclass(frozen=True)
class TourTrace:
    """What the planners did for a route through several goals: each leg's own trace."""

    legs: tuple[NfsTrace | ExactTrace | TourTrace, ...]

    def to_json(self) -> dict[str, object]:
        return {"kind": "tour", "legs": [trace.to_json() for trace in self.legs]}


@dataclass(frozen=True)
class Route:
    """A planned route in local metres (x east, y north), from start to goal.

    ``points`` includes the start and the goal; the planners' routes hold no repeated points
    and no corner on a straight line between its neighbours (see
    :func:`drop_redundant_points`). ``clearance_m`` is the clearance every leg keeps from every
    original obstacle (and from the boundary). ``warnings`` says what the planner changed
    about the map (merged obstacles, hulls of non-convex ones), one line per kind;
    ``changes`` lists each change. A route through several goals (a
    :class:`~rover_nfs.planning.tour.Tour`'s) says in ``goal_indices`` which of its points
    are the goals; a goal is never dropped as redundant, even on a straight line.
    """

    points: tuple[Point, ...]
    planner: str
    clearance_m: float
    trace: NfsTrace | ExactTrace | TourTrace
    warnings: tuple[str, ...] = field(default=())
    #: Each change behind ``warnings``, group by group (every merged obstacle named).
    changes: tuple[MapChange, ...] = field(default=())
    #: The index in ``points`` of each goal, in visiting order (empty: the last point only).
    goal_indices: tuple[int, ...] = field(default=())

    @property
    def goals_at(self) -> tuple[int, ...]:
        """The index in ``points`` of each goal the route visits (the last point at least)."""
        return self.goal_indices or (len(self.points) - 1,)

    @property
    def length_m(self) -> float:
        return path_length_m(self.points)

    @property
    def start(self) -> Point:
        return self.points[0]

    @property
    def goal(self) -> Point:
        return self.points[-1]

    def to_json(self) -> dict[str, object]:
        return {
            "planner": self.planner,
            "points": [list(p) for p in self.points],
            "length_m": self.length_m,
            "clearance_m": self.clearance_m,
            "warnings": list(self.warnings),
            "map_changes": [c.to_json() for c in self.changes],
            "trace": self.trace.to_json(),
            "goal_indices": list(self.goals_at),
        }
