"""Next First Search: the paper's planner, made precise (see docs/NFS.md of the project).

The core step overcomes one convex obstacle O on the way from S to T: the shortest path around
O goes along one of the two chains of the convex hull of {S, T} ∪ corners(O); the shorter chain
that stays inside the boundary wins. This is the general form of the paper's four cases.

The procedure then alternates two loops:

1. *Back-chaining*: from the current source toward a target (first the goal), take the obstacle
   in the way nearest the target, overcome it, and make the last corner before the target the
   new target; repeat until the source sees the target. The targets found are the temporary
   destinations.
2. *Advance*: the last temporary destination found (the first on the path from the source) is
   the next temporary source. Repeat from it toward the goal until a source sees the goal.

Termination, which the paper leaves open: a temporary destination repeated within one
back-chain, a temporary source repeated, or more core steps than ``max_core_steps`` stop the
search with :class:`NfsFailure`; the caller decides what to do (``rover_nfs.plan`` falls back to
the exact planner and says so in the trace).

``look_back=k`` departs from the paper where its routes grow long: each back-chain starts at
most k temporary destinations back toward the goal (on the previous back-chain) instead of at
the goal, so a route of n corners costs about k·n core steps instead of n²/2; where no
back-chain finds more than k + 1 destinations the search is the paper's (``plan_nfs``).

``shortcut=True`` adds one improvement beyond the paper: the finished route is pulled taut by
dropping the temporary sources that the route can skip (a later point is directly visible).
By the triangle inequality that never lengthens the route.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rover_nfs.geometry.index import last_exit
from rover_nfs.geometry.polygons import extend_convex_ring, ring_edges
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.route import NfsStep, NfsTrace, path_length_m
from rover_nfs.planning.scene import Scene

__all__ = ["NfsFailure", "NfsResult", "overcome_obstacle", "plan_nfs"]


class NfsFailure(Exception):
    """NFS could not finish (cycle, step limit, both detours outside the boundary, ...)."""

    def __init__(self, reason: str, steps: tuple[NfsStep, ...] = (), queries: int = 0) -> None:
        super().__init__(reason)
        self.reason = reason
        self.steps = steps
        self.queries = queries


@dataclass(frozen=True)
class NfsResult:
    points: tuple[XY, ...]
    trace: NfsTrace
    #: Indices (into ``scene.obstacles``) of obstacles found in the way during the search, as
    #: many as ``plan_nfs``'s ``met_limit`` says.
    met_obstacles: frozenset[int]


def _as_xy(p: object) -> XY:
    a = np.asarray(p, dtype=np.float64)
    return (float(a[0]), float(a[1]))


def overcome_obstacle(scene: Scene, obstacle: int, source: XY, target: XY) -> list[XY]:
    """The corners of the shorter way around ``scene.obstacles[obstacle]`` from source to target.

    Returns the corners in order from the source, excluding source and target. Raises
    :class:`NfsFailure` when neither side stays inside the boundary, or when source or target
    is not a vertex of the hull (it lies within the node offset of the obstacle).
    """
    o = scene.obstacles[obstacle]
    corners: Sequence[XY] = o.node_points
    edges: Sequence[tuple[float, float, float, float]] | None = o.node_edges
    if source in corners or target in corners:
        # A source or target that is itself a corner of O appears once, as source or target.
        corners = [p for p in corners if p != source and p != target]
        edges = None
    sides = _hull_chains(corners, source, target, edges)
    if sides is None:
        sides = _hull_chains_by_insertion(scene, obstacle, corners, source, target)
    best: list[XY] | None = None
    best_length_m = math.inf
    # Chains are corners of O: whether each is inside the boundary was worked out once.
    outside = scene.nodes_outside_boundary(obstacle)
    for chain in sides:
        full = [source, *chain, target]
        if outside and not outside.isdisjoint(chain):
            continue
        if not scene.boundary_is_convex and not all(
            scene.segment_inside_boundary(a, b) for a, b in itertools.pairwise(full)
        ):
            continue
        length_m = path_length_m(full)
        if length_m < best_length_m:
            best, best_length_m = chain, length_m
    if best is None:
        raise NfsFailure(
            f"both ways around obstacle {scene.obstacles[obstacle].label!r} leave the boundary"
        )
    return best


def _hull_chains_by_insertion(scene: Scene, obstacle: int, corners: Sequence[XY], source: XY,
                              target: XY) -> list[list[XY]]:
    """The two chains of the convex hull of {source, target} ∪ ``corners`` (of obstacle O,
    without source and target) between source and target, each from the source's end: the
    hull made by inserting the source, then the target, into the corner ring. The general
    case behind :func:`_hull_chains`."""
    with_source = extend_convex_ring(corners, source) if len(corners) >= 3 else None
    hull = extend_convex_ring(with_source, target) if with_source is not None else None
    if hull is None:
        raise NfsFailure(
            f"source {source} or target {target} lies on the convex hull of obstacle "
            f"{scene.obstacles[obstacle].label!r}: the core step is undefined there"
        )
    start = hull.index(source)
    ring = hull[start:] + hull[:start]
    t_pos = ring.index(target)
    return [ring[1:t_pos], list(reversed(ring[t_pos + 1 :]))]


def _seen_run(edges: Sequence[tuple[float, float, float, float]], point: XY
              ) -> tuple[int, int] | None:
    """The edges ``(ax, ay, bx - ax, by - ay)`` that ``point`` sees from outside, when they
    form one run: ``(first, count)``; ``None`` for none, all, or several runs. The same test,
    in the same arithmetic, as :func:`extend_convex_ring`'s."""
    px, py = point
    sees = [ex * (py - ay) - ey * (px - ax) < 0.0 for ax, ay, ex, ey in edges]
    count = sees.count(True)
    if count == 0 or count == len(sees):
        return None
    first = sees.index(True)
    if first == 0 and sees[-1]:
        first = len(sees) - sees[::-1].index(False)  # the run wraps round the end
    # One run: no edge seen after the first ``count`` from ``first`` round the ring.
    if first + count <= len(sees):
        after = sees[first + count:]
        before = sees[:first]
    else:
        after = sees[first + count - len(sees):first]
        before = []
    if True in after or True in before:
        return None
    return first, count


def _hull_chains(ring: Sequence[XY], source: XY, target: XY,
                 edges: Sequence[tuple[float, float, float, float]] | None = None,
                 ) -> list[list[XY]] | None:
    """:func:`_hull_chains_by_insertion` for the usual case, in one pass over the ring: the
    source and target see disjoint runs of the ring's edges and neither sees an edge of the
    other's tangents, so the hull is the source, the corners from its tangent point round to
    the target's, the target, and the corners from its other tangent point round to the
    source's. The same predicates as inserting one point, then the other, so where this gives
    chains they are the chains of :func:`_hull_chains_by_insertion`; ``None`` otherwise (then
    call that). ``edges``: the ring's :func:`ring_edges`, when already made."""
    n = len(ring)
    if n < 3:
        return None
    if edges is None:
        edges = ring_edges(ring)
    seen_by_source = _seen_run(edges, source)
    seen_by_target = _seen_run(edges, target)
    if seen_by_source is None or seen_by_target is None:
        return None
    s_first, s_count = seen_by_source
    t_first, t_count = seen_by_target
    # Corners kept after the source goes in: from the end of its run round to its start.
    s_end = (s_first + s_count) % n
    kept = n - s_count + 1
    # The target's run must lie among the kept corners' edges (kept - 1 of them).
    t_at = (t_first - s_end) % n
    if t_at + t_count > kept - 1:
        return None
    # ...and the target must not see the two edges the source added.
    tx, ty = target
    (ax, ay), (bx, by) = ring[s_first], source  # edge: ring[s_first] → source
    if (bx - ax) * (ty - ay) - (by - ay) * (tx - ax) < 0.0:
        return None
    (ax, ay), (bx, by) = source, ring[s_end]  # edge: source → ring[s_end]
    if (bx - ax) * (ty - ay) - (by - ay) * (tx - ax) < 0.0:
        return None
    rotated = [*ring[s_end:], *ring[:s_end]][:kept]
    return [rotated[:t_at + 1], rotated[t_at + t_count:][::-1]]


class _Search:
    """The counters and records one :func:`plan_nfs` call keeps across its back-chains: what a
    :class:`NfsFailure` carries (steps so far, leg queries) and what bounds the search."""

    def __init__(self, scene: Scene, max_core_steps: int | None, met_limit: int) -> None:
        self.scene = scene
        self.max_core_steps = max_core_steps
        # Every node ring has at least three convex corners, so the default budget is at
        # least this: below it the ring sizes (made only for the obstacles met) are not needed.
        self.budget_at_least = (max_core_steps if max_core_steps is not None
                                else 20 * (3 * len(scene.obstacles) + 10))
        self.met_limit = met_limit
        self.core_steps = 0
        self.queries = 0
        self.steps: list[NfsStep] = []
        self.met: set[int] = set()

    @property
    def budget(self) -> int:
        """Core steps allowed: ``max_core_steps``, by default 20 per node (plus 200)."""
        if self.max_core_steps is not None:
            return self.max_core_steps
        return 20 * (self.scene.node_count + 10)

    def over_budget(self) -> bool:
        return self.core_steps > self.budget_at_least and self.core_steps > self.budget

    def failure(self, reason: str) -> NfsFailure:
        return NfsFailure(reason, tuple(self.steps), self.queries)


def plan_nfs(
    scene: Scene,
    start: XY,
    goal: XY,
    *,
    shortcut: bool = False,
    max_core_steps: int | None = None,
    met_limit: int = 0,
    look_back: int | None = None,
) -> NfsResult:
    """Plan with NFS on ``scene`` (start and goal already checked to be in free space).

    ``look_back`` (a count of temporary destinations) bounds how far back toward the goal each
    back-chain starts; ``None``, the paper's rule, starts every one at the goal. Back-chaining
    from the goal for every source costs a route of n corners about n²/2 core steps: across an
    orchard of 10,000 trees, a route of 170 corners took 13,370. With ``look_back=k`` the
    back-chain from a new source starts at the temporary destination k before it on the
    previous back-chain (the goal when that chain was shorter), and a source that sees that
    destination looks k further; the decisions nearer the goal are kept. Where no back-chain
    finds more than k + 1 destinations this is the paper's search exactly.

    ``met_limit`` bounds what the search collects in ``met_obstacles`` (the re-routing of
    :mod:`rover_nfs.planning.refine` searches their corners). Each query walks back from its
    target until it knows the obstacle in the way nearest the target, which is all NFS itself
    needs; while fewer than ``met_limit`` obstacles are collected, it walks on until it has
    found enough crossings (new or found before) to take the count past ``met_limit``, or has
    reached the source. So the collection is every obstacle crossed while the legs cross few,
    and the ones nearest the targets otherwise. The route does not depend on it.
    """
    if look_back is not None and look_back < 1:
        raise ValueError(f"look_back must be at least 1 (or None), got {look_back!r}")
    start, goal = _as_xy(start), _as_xy(goal)
    search = _Search(scene, max_core_steps, met_limit)
    route = [start]
    visited_sources = {start}
    source = start
    # The goal, then the temporary destinations of the latest back-chain in the order found;
    # each back-chain starts at trail[anchor] (always the goal under the paper's rule).
    trail = [goal]
    anchor = 0
    while True:
        destinations = _back_chain(scene, search, source, trail[: anchor + 1])
        if not destinations:
            if anchor > 0:
                # The source sees the destination the chain started at: start further back.
                anchor = max(anchor - (look_back or anchor), 0)
                continue
            search.steps.append(NfsStep(source, (), goal))
            route.append(goal)
            break
        next_source = destinations[-1]
        search.steps.append(NfsStep(source, tuple(destinations), next_source))
        if next_source in visited_sources:
            raise search.failure(f"temporary source {next_source} repeated: the advance cycles")
        visited_sources.add(next_source)
        route.append(next_source)
        source = next_source
        trail = [*trail[: anchor + 1], *destinations[:-1]]
        anchor = 0 if look_back is None else max(len(trail) - 1 - look_back, 0)
    sources = tuple(route[1:-1])
    skipped = 0
    queries = search.queries
    if shortcut:
        route, skipped, extra = _pull_taut(scene, route)
        queries += extra
    trace = NfsTrace(
        steps=tuple(search.steps),
        temporary_sources=sources,
        skipped_nodes=skipped,
        segment_queries=queries,
    )
    return NfsResult(points=tuple(route), trace=trace, met_obstacles=frozenset(search.met))


def _back_chain(scene: Scene, search: _Search, source: XY, targets: list[XY]) -> list[XY]:
    """Step 1 of NFS.md's procedure from ``source``: the temporary destinations, in the order
    found (the last is the one ``source`` sees), or none when ``source`` sees ``targets[-1]``,
    where the chain starts (``targets``: the goal, then the destinations kept on the way to it).

    This loop owns the termination rules within one back-chain, which the paper leaves open: a
    temporary destination repeated (among ``targets`` too), a core step past the budget, a
    detour that leaves the boundary or has no corner between its ends each end the search with
    :class:`NfsFailure` (carrying the steps so far), and it is where ``search.met`` grows.
    """
    target = targets[-1]
    destinations: list[XY] = []
    seen_targets = set(targets)
    while True:
        search.queries += 1
        # The step needs only the obstacle nearest the target; more only while ``met`` is
        # short of its limit (see plan_nfs's docstring).
        in_way = scene.index.crossings_from_end(
            source, target, all_up_to=max(search.met_limit - len(search.met), 0))
        if not in_way:
            if not scene.segment_inside_boundary(source, target):
                raise search.failure(
                    f"the leg {source} → {target} leaves the boundary and no obstacle "
                    "explains it (non-convex boundary)")
            return destinations
        search.met.update(c[0] for c in in_way)
        nearest_target = last_exit(in_way)[0]
        search.core_steps += 1
        if search.over_budget():
            raise search.failure(f"no route after {search.budget} core steps")
        try:
            chain = overcome_obstacle(scene, nearest_target, source, target)
        except NfsFailure as failure:
            raise search.failure(failure.reason) from None
        if not chain:
            raise search.failure(
                f"obstacle {scene.obstacles[nearest_target].label!r} blocks {source} → "
                f"{target} but no corner lies between them")
        new_target = chain[-1]
        if new_target in seen_targets:
            raise search.failure(
                f"temporary destination {new_target} repeated: back-chaining cycles")
        seen_targets.add(new_target)
        destinations.append(new_target)
        target = new_target


def _pull_taut(scene: Scene, route: list[XY]) -> tuple[list[XY], int, int]:
    """Drop the points the route can skip: from each kept point, skip ahead while the point
    after the next is directly visible.

    Legs are tested nearest first and the skipping stops at the first blocked one, so a route
    of n points costs about n short leg tests, not the n²/2 (mostly long, mostly blocked) of
    looking for the farthest visible point. On ``benchmarks/planning.py``'s maps no kept leg
    skips more than three points.
    """
    out = [route[0]]
    i = 0
    queries = 0
    last = len(route) - 1
    while i < last:
        j = i + 1
        while j < last:
            queries += 1
            if not scene.visible(route[i], route[j + 1]):
                break
            j += 1
        out.append(route[j])
        i = j
    return out, len(route) - len(out), queries
