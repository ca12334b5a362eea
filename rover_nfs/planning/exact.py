"""The exact planner: the true shortest route on the inflated map.

The shortest route among polygonal obstacles bends only at convex obstacle corners (and reflex
corners of the boundary), so it is a shortest path in the visibility graph of those nodes plus
start and goal. This module searches that graph with A* without building it:

- **Bitangent pruning.** A shortest path leaves a corner only along a line that keeps both of
  the corner's neighbours on one side (a tangent); an edge that is not tangent at both ends is
  never used. The test is vectorised over all nodes.
- **Lazy edges.** Candidate edges go on the heap unchecked; an edge is tested for visibility only
  when it is popped (lazy weighted A*). Most candidate edges are never popped, so most are never
  tested. With the Euclidean heuristic (consistent) the first valid pop of a node is optimal.
- **Upper bound.** Given the length of any valid route (NFS's), a candidate whose
  ``g + edge + h`` exceeds it cannot be on a shortest route and is never pushed: the search
  stays in an ellipse around start and goal, and the corners outside it are left out before
  the search starts.
- **One heap entry per expanded node.** An expanded node's candidate edges are sorted once
  (numpy); the heap holds only the next untested one of each node, and popping it brings the
  next. The edges are popped in the same order as from a heap of all of them.

Visibility tests go through :class:`~rover_nfs.geometry.SegmentIndex`, so no test looks at
every obstacle.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rover_nfs.errors import NoRouteError
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.route import ExactTrace
from rover_nfs.planning.scene import Scene

__all__ = ["ExactResult", "SearchBudgetExceeded", "VisibilityNodes", "plan_exact"]


class SearchBudgetExceeded(Exception):
    """The search tested more edges than its ``max_edge_checks`` allowed."""

FloatArray = npt.NDArray[np.float64]

#: Slack on the upper bound. The bound usually comes from NFS's route on the convex-hull view,
#: whose corners sit up to a few NODE_OFFSET_M away from the exact view's (the offset direction
#: at a corner depends on the edges beside it), so the exact optimum can exceed that route's
#: length by micrometres. A tenth of a millimetre covers that with room to spare and prunes
#: nothing that matters.
_BOUND_SLACK_M = 1e-4


@dataclass(frozen=True)
class ExactResult:
    points: tuple[XY, ...]
    trace: ExactTrace


class VisibilityNodes:
    """The corners of a scene with their ring neighbours, as arrays for vectorised tests.

    ``subset`` limits the corners to those of the given obstacle indices (boundary corners are
    always included); legs are still tested against every obstacle.
    """

    def __init__(self, scene: Scene, subset: Iterable[int] | None = None) -> None:
        # A subset (the obstacles an NFS query met) reads only its own obstacles' rings: the
        # NFS view makes the rings of the others only if something needs them all.
        table = scene.corner_table if subset is None else scene.corners_of(subset)
        self.xy: FloatArray = np.vstack([table.xy, scene.boundary_nodes])
        self.prev: FloatArray = np.vstack([table.prev, scene.boundary_ring_prev])
        self.next: FloatArray = np.vstack([table.next, scene.boundary_ring_next])

    def __len__(self) -> int:
        return len(self.xy)

    def within(self, start: XY, goal: XY, reach_m: float) -> VisibilityNodes:
        """The corners whose distances from ``start`` and ``goal`` add up to at most
        ``reach_m`` (inside the ellipse no route of that length can leave)."""
        keep = (np.hypot(self.xy[:, 0] - start[0], self.xy[:, 1] - start[1])
                + np.hypot(self.xy[:, 0] - goal[0], self.xy[:, 1] - goal[1])) <= reach_m
        out = object.__new__(VisibilityNodes)
        out.xy, out.prev, out.next = self.xy[keep], self.prev[keep], self.next[keep]
        return out


def _cross(ax: FloatArray, ay: FloatArray, bx: FloatArray, by: FloatArray) -> FloatArray:
    return ax * by - ay * bx


def plan_exact(
    scene: Scene,
    start: XY,
    goal: XY,
    *,
    nodes: VisibilityNodes | None = None,
    upper_bound_m: float | None = None,
    max_edge_checks: int | None = None,
) -> ExactResult:
    """Shortest route from ``start`` to ``goal`` on ``scene`` (both already checked free).

    ``nodes`` restricts the corners searched (default: all); ``upper_bound_m`` prunes every
    candidate that cannot beat a known route; ``max_edge_checks`` bounds the work (raises
    :class:`SearchBudgetExceeded`). Raises :class:`NoRouteError` when the goal cannot be
    reached (within the bound, if one is given).
    """
    start = (float(start[0]), float(start[1]))
    goal = (float(goal[0]), float(goal[1]))
    if scene.visible(start, goal):
        return ExactResult((start, goal), ExactTrace(nodes=0, expanded=1, edges_checked=1))
    bound = math.inf if upper_bound_m is None else upper_bound_m * (1 + 1e-9) + _BOUND_SLACK_M
    graph = _Graph(scene, nodes if nodes is not None else VisibilityNodes(scene), start, goal,
                   bound)
    search = _AStar(scene, graph, max_edge_checks)
    search.run()
    if not search.closed[graph.goal_id]:
        raise NoRouteError(
            f"no route from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, {goal[1]:g}): the goal "
            "is cut off by obstacles or the boundary"
        )
    return ExactResult(
        search.path_points(),
        ExactTrace(nodes=graph.n, expanded=search.expanded, edges_checked=search.checked,
                   upper_bound_m=upper_bound_m),
    )


class _Graph:
    """The nodes one search may use, as arrays: the corners within the bound, then the goal
    (node ``n``) and the start (node ``n + 1``), their heuristic, and the offsets to each
    corner's ring neighbours that the tangent tests need."""

    def __init__(self, scene: Scene, vis: VisibilityNodes, start: XY, goal: XY,
                 bound: float) -> None:
        if math.isfinite(bound):
            # A corner farther from start and goal together than the bound is never pushed
            # (g ≥ its distance from the start): leave it out of every vectorised step.
            vis = vis.within(start, goal, bound)
        self.vis = vis
        self.bound = bound
        n = self.n = len(vis)
        self.xy: FloatArray = np.vstack([vis.xy, [goal], [start]])
        self.goal_id, self.start_id = n, n + 1
        self.h: FloatArray = np.hypot(self.xy[:, 0] - goal[0], self.xy[:, 1] - goal[1])
        # Tangent at v: both ring neighbours of v on one side of the line u→v (checked per
        # u). The goal has no tangent constraint: its zero offsets always pass.
        self.vprev_dx = np.concatenate([vis.prev[:, 0] - vis.xy[:, 0], [0.0]])
        self.vprev_dy = np.concatenate([vis.prev[:, 1] - vis.xy[:, 1], [0.0]])
        self.vnext_dx = np.concatenate([vis.next[:, 0] - vis.xy[:, 0], [0.0]])
        self.vnext_dy = np.concatenate([vis.next[:, 1] - vis.xy[:, 1], [0.0]])

    def candidates(self, u: int, g: float, closed: npt.NDArray[np.bool_]
                   ) -> tuple[list[float], list[float], list[int]] | None:
        """The edges out of ``u`` (reached at cost ``g``) worth pushing: to open nodes,
        tangent at both ends, within the bound; as ``(f, g, v)`` lists sorted as the heap
        would pop them (by f, then g, then node). ``None`` when there are none."""
        n, vis = self.n, self.vis
        ux, uy = self.xy[u]
        dx = self.xy[: n + 1, 0] - ux
        dy = self.xy[: n + 1, 1] - uy
        ok = ~closed[: n + 1]
        c1 = _cross(dx, dy, self.vprev_dx, self.vprev_dy)
        c2 = _cross(dx, dy, self.vnext_dx, self.vnext_dy)
        ok &= (c1 * c2) >= 0.0
        if u < n:
            # Tangent at u: u's own neighbours on one side of u→v.
            pdx, pdy = vis.prev[u, 0] - ux, vis.prev[u, 1] - uy
            ndx, ndy = vis.next[u, 0] - ux, vis.next[u, 1] - uy
            ok &= (_cross(dx, dy, pdx, pdy) * _cross(dx, dy, ndx, ndy)) >= 0.0
        dist = np.hypot(dx, dy)
        g_new = g + dist
        f_new = g_new + self.h[: n + 1]
        ok &= f_new <= self.bound
        candidates = np.flatnonzero(ok)
        if not len(candidates):
            return None
        order = np.lexsort((candidates, g_new[candidates], f_new[candidates]))
        v_sorted = candidates[order]
        return f_new[v_sorted].tolist(), g_new[v_sorted].tolist(), v_sorted.tolist()

    def point(self, i: int) -> XY:
        return (float(self.xy[i, 0]), float(self.xy[i, 1]))


class _AStar:
    """The lazy A* over a :class:`_Graph`: which nodes are closed, from where, and the work
    done (nodes expanded, edges tested)."""

    def __init__(self, scene: Scene, graph: _Graph, max_edge_checks: int | None) -> None:
        self.scene = scene
        self.graph = graph
        self.max_edge_checks = max_edge_checks
        self.closed = np.zeros(graph.n + 2, dtype=bool)
        self.parent = np.full(graph.n + 2, -1, dtype=np.int64)
        self.expanded = 0
        self.checked = 0

    def run(self) -> None:
        """Search from the start until the goal is closed or the heap runs dry."""
        graph, closed = self.graph, self.closed
        # Each heap entry is the next untested edge of one expanded node: (f, g, v, u, k), the
        # k-th of u's candidates sorted by f. Popping it pushes u's (k + 1)-th. The heap pops
        # the edges in the order a heap of every candidate edge would (same keys), but holds
        # one entry per expanded node instead of thousands.
        heap: list[tuple[float, float, int, int, int]] = [
            (graph.h[graph.start_id], 0.0, graph.start_id, -1, 0)]
        successors: dict[int, tuple[list[float], list[float], list[int]]] = {}
        while heap:
            _f, g, u, par, k = heapq.heappop(heap)
            if par >= 0:
                f_list, g_list, v_list = successors[par]
                if k + 1 < len(v_list):
                    heapq.heappush(heap, (f_list[k + 1], g_list[k + 1], v_list[k + 1], par,
                                          k + 1))
            if closed[u]:
                continue
            if par >= 0 and not self._leg_usable(par, u):
                continue
            closed[u] = True
            self.parent[u] = par
            if u == graph.goal_id:
                return
            self.expanded += 1
            found = graph.candidates(u, g, closed)
            if found is not None:
                successors[u] = found
                f_sorted, g_sorted, v_sorted = found
                heapq.heappush(heap, (f_sorted[0], g_sorted[0], v_sorted[0], u, 0))

    def _leg_usable(self, par: int, u: int) -> bool:
        """Whether the popped edge ``par → u`` is free; counts the test against the budget."""
        self.checked += 1
        if self.max_edge_checks is not None and self.checked > self.max_edge_checks:
            raise SearchBudgetExceeded(f"more than {self.max_edge_checks} edges tested")
        a, b = self.graph.point(par), self.graph.point(u)
        if self.scene.visibility_index.blocked(a, b):
            return False
        # Every corner searched is inside the boundary (the corner table holds only those),
        # and so are start and goal: inside a convex boundary so is every leg between them.
        return self.scene.boundary_is_convex or self.scene.segment_inside_boundary(a, b)

    def path_points(self) -> tuple[XY, ...]:
        """The route found, from the start to the (closed) goal."""
        path = [self.graph.goal_id]
        while path[-1] != self.graph.start_id:
            path.append(int(self.parent[path[-1]]))
        return tuple(self.graph.point(i) for i in reversed(path))
