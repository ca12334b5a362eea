"""Where RTL would drive from each point of a route, and whether that straight line is clear.

ArduPilot Rover's RTL (and the fence or failsafe actions that switch to it) drives a straight
line from wherever the rover is to the target ``AP_Rally::calc_best_rally_or_home_location``
picks (Rover/mode_rtl.cpp): the nearest rally point, unless every rally point is further than
``RALLY_LIMIT_KM`` (then home), or ``RALLY_INCL_HOME`` is 1 and home is nearer (then home);
home when there are no rally points (:func:`rtl_target`).

The check is exact, not sampled: along one leg the target changes only where the leg crosses
the bisector of two candidates or a rally point's limit circle, so the leg is split there
(:func:`leg_pieces`); from one piece to one fixed target the straight lines sweep exactly the
triangle (piece start, piece end, target), and those lines enter an obstacle if and only if
that triangle meets the obstacle's interior. Where it does, the part of the piece whose lines
enter it is the projection, from the target, of the triangle's overlap with the obstacle onto
the piece: its extremes are the projections of the overlap's vertices (:func:`blocked_returns`).

Pure functions of local metres: no I/O, no clock.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from shapely.geometry import LineString, Polygon

from rover_nfs.maps.model import Map

__all__ = ["BlockedReturn", "RallyRule", "blocked_returns", "leg_pieces", "rtl_target"]

Point = tuple[float, float]

#: Overlaps smaller than this (m²) are rounding at a shared edge, not a line entering.
_AREA_EPS_M2 = 1e-9


@dataclass(frozen=True)
class RallyRule:
    """What RTL chooses between: ``home``, the rally ``points``, ``RALLY_INCL_HOME`` and the
    rally limit in metres (``RALLY_LIMIT_KM`` x 1000; 0 means no limit)."""

    home: Point
    points: tuple[Point, ...] = ()
    include_home: bool = True
    limit_m: float = 0.0

    def names(self) -> list[str]:
        """How messages name each candidate: index 0 is home, then rally point 1, 2, ..."""
        return ["home"] + [f"rally point {i}" for i in range(1, len(self.points) + 1)]


def rtl_target(rule: RallyRule, here: Point) -> int:
    """Which candidate RTL drives to from ``here``: 0 for home, k for rally point k.

    As ``AP_Rally::find_nearest_rally_point`` then ``calc_best_rally_or_home_location``: the
    nearest rally point (the first of equals); home if all are beyond the limit; with home
    included, home unless the rally point is strictly nearer.
    """
    if not rule.points:
        return 0
    distances = [math.dist(here, p) for p in rule.points]
    nearest = min(range(len(distances)), key=distances.__getitem__)
    if rule.limit_m > 0 and distances[nearest] > rule.limit_m:
        return 0
    if rule.include_home and not distances[nearest] < math.dist(here, rule.home):
        return 0
    return nearest + 1


def _candidates(rule: RallyRule) -> list[Point]:
    return [rule.home, *rule.points]


def _changes_on_leg(rule: RallyRule, a: Point, b: Point) -> list[float]:
    """The fractions of leg a→b where the target may change: bisectors of two candidates
    (|p-u|² = |p-v|² is linear along the leg) and rally limit circles (quadratic)."""
    d = (b[0] - a[0], b[1] - a[1])
    cuts: list[float] = []
    points = _candidates(rule)
    for i, u in enumerate(points):
        for v in points[i + 1:]:
            # |a + t d - u|² - |a + t d - v|² = 2 t d·(v - u) + (|a-u|² - |a-v|²)
            slope = 2.0 * (d[0] * (v[0] - u[0]) + d[1] * (v[1] - u[1]))
            offset = math.dist(a, u) ** 2 - math.dist(a, v) ** 2
            if slope != 0.0:
                cuts.append(-offset / slope)
    if rule.limit_m > 0:
        qa = d[0] ** 2 + d[1] ** 2
        for r in rule.points:
            fx, fy = a[0] - r[0], a[1] - r[1]
            qb = 2.0 * (fx * d[0] + fy * d[1])
            qc = fx * fx + fy * fy - rule.limit_m ** 2
            disc = qb * qb - 4.0 * qa * qc
            if qa > 0.0 and disc > 0.0:
                root = math.sqrt(disc)
                cuts += [(-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)]
    return sorted({t for t in cuts if 0.0 < t < 1.0})


def leg_pieces(rule: RallyRule, a: Point, b: Point) -> list[tuple[float, float, int]]:
    """Leg a→b split where RTL's target changes: ``(t0, t1, target)`` pieces covering [0, 1]."""
    ts = [0.0, *_changes_on_leg(rule, a, b), 1.0]
    pieces: list[tuple[float, float, int]] = []
    for t0, t1 in itertools.pairwise(ts):
        mid = 0.5 * (t0 + t1)
        target = rtl_target(rule, (a[0] + mid * (b[0] - a[0]), a[1] + mid * (b[1] - a[1])))
        if pieces and pieces[-1][2] == target:
            pieces[-1] = (pieces[-1][0], t1, target)
        else:
            pieces.append((t0, t1, target))
    return pieces


@dataclass(frozen=True)
class BlockedReturn:
    """The straight line to ``target`` (0 home, k rally point k) from the route between
    ``from_m`` and ``to_m`` along it (first from ``first_point``) enters ``obstacle_id``."""

    obstacle_id: str
    target: int
    target_point: Point
    first_point: Point
    from_m: float
    to_m: float


def _cross(u: Point, v: Point) -> float:
    return u[0] * v[1] - u[1] * v[0]


def _projected_range(a: Point, b: Point, target: Point,
                     overlap: object) -> tuple[float, float]:
    """The fractions of a→b whose lines to ``target`` pass through ``overlap`` (a part of the
    triangle a, b, target): the extremes of its vertices projected from the target."""
    ab = (b[0] - a[0], b[1] - a[1])
    at = (a[0] - target[0], a[1] - target[1])
    fractions = []
    for part in getattr(overlap, "geoms", [overlap]):
        if not isinstance(part, Polygon):
            continue
        for q in part.exterior.coords:
            tq = (q[0] - target[0], q[1] - target[1])
            denominator = _cross(ab, tq)
            if math.hypot(*tq) < 1e-9 or denominator == 0.0:
                # The target itself says no direction; a target inside the obstacle puts
                # overlap vertices on both sides of the triangle (fractions 0 and 1) anyway.
                continue
            fractions.append(min(max(-_cross(at, tq) / denominator, 0.0), 1.0))
    return (min(fractions), max(fractions)) if fractions else (0.0, 1.0)


def _collinear_range(a: Point, b: Point, target: Point,
                     obstacle: Polygon) -> tuple[float, float] | None:
    """For a piece a→b on one line with its target, the fractions whose segment to the target
    passes through the obstacle's interior (``None``: none). On that line a point is
    ``a + u (b - a)``; the segment from fraction s to the target covers u between s and the
    target's u, and enters an inside interval (u0, u1) when the two overlap."""
    ab = (b[0] - a[0], b[1] - a[1])
    length2 = ab[0] ** 2 + ab[1] ** 2
    if length2 == 0.0:  # one point: its segment to the target is all there is
        inside = LineString([a, target]).intersection(obstacle).difference(obstacle.boundary)
        return (0.0, 1.0) if inside.length > 1e-9 else None

    def u_of(p: tuple[float, ...]) -> float:
        return ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / length2

    hull = LineString(sorted([a, b, target], key=u_of))
    u_target = u_of(target)
    ranges = []
    for piece in _line_pieces(hull.intersection(obstacle).difference(obstacle.boundary)):
        u0, u1 = sorted(u_of(c) for c in (piece.coords[0], piece.coords[-1]))
        if u_target >= u1:
            low, high = 0.0, min(u1, 1.0)
        elif u_target <= u0:
            low, high = max(u0, 0.0), 1.0
        else:
            low, high = 0.0, 1.0
        if low < high:
            ranges.append((low, high))
    if not ranges:
        return None
    return (min(r[0] for r in ranges), max(r[1] for r in ranges))


def _line_pieces(geometry: object) -> list[LineString]:
    parts = getattr(geometry, "geoms", [geometry])
    return [p for p in parts if isinstance(p, LineString) and p.length > 1e-9]


def blocked_returns(map_: Map, route: Sequence[Point], rule: RallyRule) -> list[BlockedReturn]:
    """Every (piece of the route, obstacle) where RTL's straight line from the route to its
    target enters the obstacle, in route order; empty when every line keeps out of them."""
    targets = _candidates(rule)
    found: list[BlockedReturn] = []
    along_m = 0.0
    legs = list(itertools.pairwise(route)) or [(route[0], route[0])]
    for a, b in legs:
        length_m = math.dist(a, b)
        for t0, t1, target in leg_pieces(rule, a, b):
            p0 = (a[0] + t0 * (b[0] - a[0]), a[1] + t0 * (b[1] - a[1]))
            p1 = (a[0] + t1 * (b[0] - a[0]), a[1] + t1 * (b[1] - a[1]))
            goal = targets[target]
            sweep = Polygon([p0, p1, goal])
            degenerate = sweep.area <= _AREA_EPS_M2
            for obstacle in map_.obstacles:
                if degenerate:
                    found_range = _collinear_range(p0, p1, goal, obstacle.polygon)
                    if found_range is None:
                        continue
                    s0, s1 = found_range
                else:
                    overlap = sweep.intersection(obstacle.polygon)
                    if overlap.area <= _AREA_EPS_M2:
                        continue
                    s0, s1 = _projected_range(p0, p1, goal, overlap)
                first = (p0[0] + s0 * (p1[0] - p0[0]), p0[1] + s0 * (p1[1] - p0[1]))
                found.append(BlockedReturn(
                    obstacle.id, target, goal, first,
                    along_m + (t0 + s0 * (t1 - t0)) * length_m,
                    along_m + (t0 + s1 * (t1 - t0)) * length_m))
        along_m += length_m
    found.sort(key=lambda blocked: blocked.from_m)
    return found
