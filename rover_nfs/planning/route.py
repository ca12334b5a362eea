"""The result of planning: a :class:`Route` and the planner's explanation trace."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from rover_nfs.maps.model import Point

__all__ = ["ExactTrace", "NfsStep", "NfsTrace", "Route", "path_length_m"]


def path_length_m(points: Sequence[Point]) -> float:
    """Sum of the straight legs between consecutive points, in metres."""
    return math.fsum(math.dist(a, b) for a, b in itertools.pairwise(points))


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
class Route:
    """A planned route in local metres (x east, y north), from start to goal.

    ``points`` includes the start and the goal. ``clearance_m`` is the clearance every leg keeps
    from every original obstacle (and from the boundary). ``warnings`` lists what the planner
    changed about the map (merged obstacles, hulls of non-convex ones).
    """

    points: tuple[Point, ...]
    planner: str
    clearance_m: float
    trace: NfsTrace | ExactTrace
    warnings: tuple[str, ...] = field(default=())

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
            "trace": self.trace.to_json(),
        }
