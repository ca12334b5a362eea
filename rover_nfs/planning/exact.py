"""The exact planner: the true shortest route on the inflated map.

The shortest route among polygonal obstacles bends only at convex obstacle corners (and reflex
corners of the boundary), so it is a shortest path in the visibility graph of those nodes plus
start and goal. This module searches that graph with A* without building it:

- **Bitangent pruning.** A shortest path leaves a corner only along a line that keeps both of
  the corner's neighbours on one side (a tangent); an edge that is not tangent at both ends is
  never used. The test is vectorised over the nodes an expansion can reach.
- **Taut pruning.** A shortest route bends at a corner only to wrap around what is blocked
  there: arriving at u from p, it leaves so that u's obstacle (or, at a reflex corner of the
  boundary, the outside) lies inside the turn. Where it would lie outside, the inside of the
  turn is free near u and cutting the corner is shorter. A* closes u through p on a shortest
  path to u, so when it expands u it drops every edge that turns the wrong way after p→u (the
  argument, and the care taken with signs near zero, are in ``_Graph._taut_at``). Without the
  pruning the search does close some nodes through such edges (nodes first reached on a path
  that is not taut); with it they close later, through a longer path, or not at all, and
  nothing they push then comes before the edges of the route. So the route is the same,
  unless two routes have the same length to within rounding. The argument needs every corner
  a shortcut could bend at: a search over a subset of the corners
  (``VisibilityNodes(subset=...)``) is not pruned.
- **Lazy edges.** Candidate edges go on the heap unchecked; an edge is tested for visibility only
  when it is popped (lazy weighted A*). Most candidate edges are never popped, so most are never
  tested. With the Euclidean heuristic (consistent) the first valid pop of a node is optimal.
- **Upper bound.** Given the length of any valid route (NFS's), a candidate whose
  ``g + edge + h`` exceeds it cannot be on a shortest route and is never pushed: the search
  stays in an ellipse around start and goal, and the corners outside it are left out before
  the search starts.
- **One heap entry per expanded node.** An expanded node's candidate edges are sorted once
  (numpy); the heap holds only the next one of each node, and popping it brings the next. The
  edges are popped in the same order as from a heap of all of them; an edge to a node already
  closed, whose pop would change nothing, is passed over.
- **Known-blocked edges.** Most edges popped are blocked, and those of one node mostly by the
  few obstacles next to it. When a popped edge is blocked, the obstacle blocking it
  (:meth:`~rover_nfs.geometry.SegmentIndex.first_blocking`) is tested at once against all of
  the node's edges still to come, vectorised with the arithmetic of the index's own test, so
  the answers are the ones a walk of the index would give; the edges it blocks need no walk.
  They do not even enter the heap: how many of them would have popped with their target still
  open, each counted as an edge tested, is worked out from the heap keys when the search ends,
  so ``edges_checked`` is what it is without this. (That needs the pops in key order, which
  rounding could in principle upset; the search checks, and runs again without it if so.) With
  ``max_edge_checks`` they are popped and counted one by one, and the budget runs out at the
  same edge.

- **Sector reads.** Testing every open node costs each expansion time in proportion to the
  map. On a large map (from ``SECTOR_READS_MIN_NODES`` nodes, with a bound) an expansion of
  corner u tests only the nodes of its sight lines (:mod:`.sightlines`): those in u's
  tangent arcs (:mod:`.sectors`, strips of nodes sorted both ways), out to a radius of
  ``_OCCLUSION_SPACINGS`` node spacings in full, beyond it only in the directions the
  obstacle parts within that radius leave open (:mod:`.occlusion`), all of it cut to the
  ellipse of the bound from u's distance from the start; of them, those tangent at their
  other end and not hidden behind the same parts. None of that depends on the search, so it
  is made for a block of nearby corners at once, in array operations, the first time one of
  them is expanded; the expansion tests what does (open, taut, the bound with its cost). A
  node left out fails the tangent tests, lies beyond the bound, or is hidden behind a part by
  at least 2 mm (which the walk would find blocked): the route and the nodes expanded are the
  same as with every open node tested; the hidden edges are never candidates, so fewer edges
  are tested. Where the parts near a corner hide little (a sparse field), the reads hold
  nearly as many nodes as a scan tests and cost more: after the first block the sight lines
  give up, and every corner is scanned.

With ``p = prepare(rover_nfs.testing.orchard(70, 70, seed=0), 1.0)``,
``plan_exact(p.exact_scene, p.map.start, p.map.goal).trace`` (no bound, so no sector reads)
shows 9,227 nodes expanded and 936,888 edges tested; with ``taut_pruning=False``, 10,206 and
1,160,861. With NFS's length as the bound (as ``rover_nfs.plan`` gives it) and
``sector_reads=True``: the same 9,227 expanded, and 48,892 edges tested (936,888 without).

Visibility tests go through :class:`~rover_nfs.geometry.SegmentIndex`, so no test looks at
every obstacle.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rover_nfs.errors import NoRouteError
from rover_nfs.geometry import SegmentIndex
from rover_nfs.geometry.index import passes_through_all
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.occlusion import Occluders
from rover_nfs.planning.route import ExactTrace
from rover_nfs.planning.scene import Scene
from rover_nfs.planning.sectors import SectorIndex, tangent
from rover_nfs.planning.sightlines import SightLines
from rover_nfs.text import short_number

__all__ = ["ExactResult", "SearchBudgetExceeded", "VisibilityNodes", "plan_exact"]


class SearchBudgetExceeded(Exception):
    """The search tested more edges than its ``max_edge_checks`` allowed."""

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Slack on the upper bound. The bound usually comes from NFS's route on the convex-hull view,
#: whose corners sit up to a few NODE_OFFSET_M away from the exact view's (the offset direction
#: at a corner depends on the edges beside it), so the exact optimum can exceed that route's
#: length by micrometres. A tenth of a millimetre covers that with room to spare and prunes
#: nothing that matters.
_BOUND_SLACK_M = 1e-4

#: From this many nodes on, an expansion tests only the nodes of its sight lines
#: (:mod:`rover_nfs.planning.sightlines`) instead of every open one (module docstring): below
#: it, testing them all costs little either way (on a 24 × 24 orchard, 2,090 nodes, the
#: reads saved a quarter of 0.2 s).
SECTOR_READS_MIN_NODES = 5_000
#: The strips of the sector reads are this many times the mean spacing of the nodes wide.
_STRIP_SPACINGS = 2.0
#: A corner's tangent arcs are read in full out to this many node spacings, and beyond only
#: where the obstacle parts within it leave them open (:mod:`.occlusion`).
_OCCLUSION_SPACINGS = 6.5

#: A cross product of the taut test counts as signed only beyond this share of the terms it
#: subtracts: thousands of times their rounding (a few 1e-16), and an angle of 1e-12 rad.
_SIGN_TOLERANCE = 1e-12


@dataclass(frozen=True)
class ExactResult:
    points: tuple[XY, ...]
    trace: ExactTrace


class VisibilityNodes:
    """The corners of a scene with their ring neighbours, as arrays for vectorised tests.

    ``subset`` limits the corners to those of the given obstacle indices (boundary corners are
    always included); legs are still tested against every obstacle. ``complete`` says whether
    every corner is there (no subset), which taut pruning needs.
    """

    def __init__(self, scene: Scene, subset: Iterable[int] | None = None) -> None:
        # A subset (the obstacles an NFS query met) reads only its own obstacles' corners, not
        # the whole corner table (an orchard of 10,000 trees has over 90,000).
        table = scene.corner_table if subset is None else scene.corners_of(subset)
        self.xy: FloatArray = np.vstack([table.xy, scene.boundary_nodes])
        self.prev: FloatArray = np.vstack([table.prev, scene.boundary_ring_prev])
        self.next: FloatArray = np.vstack([table.next, scene.boundary_ring_next])
        self.complete = subset is None

    def __len__(self) -> int:
        return len(self.xy)

    def within(self, start: XY, goal: XY, reach_m: float) -> VisibilityNodes:
        """The corners whose distances from ``start`` and ``goal`` add up to at most
        ``reach_m`` (inside the ellipse no route of that length can leave)."""
        keep = (np.hypot(self.xy[:, 0] - start[0], self.xy[:, 1] - start[1])
                + np.hypot(self.xy[:, 0] - goal[0], self.xy[:, 1] - goal[1])) <= reach_m
        out = object.__new__(VisibilityNodes)
        out.xy, out.prev, out.next = self.xy[keep], self.prev[keep], self.next[keep]
        # The corners left out cannot be on a route within the reach, so no shortcut of one
        # needs them: the view stays complete for taut pruning.
        out.complete = self.complete
        return out


def plan_exact(
    scene: Scene,
    start: XY,
    goal: XY,
    *,
    nodes: VisibilityNodes | None = None,
    upper_bound_m: float | None = None,
    max_edge_checks: int | None = None,
    taut_pruning: bool = True,
    occluder_cache: bool = True,
    sector_reads: bool | None = None,
) -> ExactResult:
    """Shortest route from ``start`` to ``goal`` on ``scene`` (both already checked free).

    ``nodes`` restricts the corners searched (default: all); ``upper_bound_m`` prunes every
    candidate that cannot beat a known route; ``max_edge_checks`` bounds the work (raises
    :class:`SearchBudgetExceeded`). Raises :class:`NoRouteError` when the goal cannot be
    reached (within the bound, if one is given).

    For comparisons, ``taut_pruning=False`` turns taut pruning off, and
    ``occluder_cache=False`` the known-blocked edges (every edge popped walks the index; see
    the module docstring): the route is the same either way, and the trace does not depend on
    ``occluder_cache``. ``sector_reads`` forces the sight lines (each corner's candidates read
    from its tangent arcs, see the module docstring) on or off (default: from
    ``SECTOR_READS_MIN_NODES`` nodes on; only with a bound): it changes
    neither the route nor the nodes expanded, and tests fewer edges (``max_edge_checks``
    counts those).
    """
    start = (float(start[0]), float(start[1]))
    goal = (float(goal[0]), float(goal[1]))
    if scene.visible(start, goal):
        return ExactResult((start, goal), ExactTrace(nodes=0, expanded=1, edges_checked=1))
    bound = math.inf if upper_bound_m is None else upper_bound_m * (1 + 1e-9) + _BOUND_SLACK_M
    vis = nodes if nodes is not None else VisibilityNodes(scene)

    def search(skip_known_blocked: bool) -> _AStar | None:
        # A graph per search: a search drops the nodes it closes from the graph's sector
        # strips.
        graph = _Graph(scene, vis, start, goal, bound, taut=taut_pruning,
                       sector_reads=sector_reads)
        run = _AStar(scene, graph, max_edge_checks, occluder_cache=occluder_cache,
                     skip_known_blocked=skip_known_blocked)
        return run if run.run() else None

    done = search(max_edge_checks is None) or search(False)
    assert done is not None  # without skipping, a search always ends
    graph = done.graph
    if not done.closed[graph.goal_id]:
        raise NoRouteError(
            f"no route from ({short_number(start[0])}, {short_number(start[1])}) to "
            f"({short_number(goal[0])}, {short_number(goal[1])}): the goal is cut off by "
            "obstacles or the boundary"
        )
    return ExactResult(
        done.path_points(),
        ExactTrace(nodes=graph.n, expanded=done.expanded, edges_checked=done.checked,
                   upper_bound_m=upper_bound_m),
    )


class _Graph:
    """The nodes one search may use, as arrays: the corners within the bound, then the goal
    (node ``n``) and the start (node ``n + 1``), their heuristic, and the offsets to each
    corner's ring neighbours that the tangent and taut tests need."""

    def __init__(self, scene: Scene, vis: VisibilityNodes, start: XY, goal: XY,
                 bound: float, *, taut: bool, sector_reads: bool | None = None) -> None:
        if math.isfinite(bound):
            # A corner farther from start and goal together than the bound is never pushed
            # (g ≥ its distance from the start): leave it out of every vectorised step.
            vis = vis.within(start, goal, bound)
        self.bound = bound
        n = self.n = len(vis)
        # Taut pruning needs every corner a shortcut could bend around (module docstring).
        self.taut = taut and vis.complete
        self.xy: FloatArray = np.vstack([vis.xy, [goal], [start]])
        self.goal_id, self.start_id = n, n + 1
        #: The same points as plain tuples, for the per-edge code.
        self.points: list[XY] = [(x, y) for x, y in self.xy.tolist()]
        # The columns of the nodes an edge can lead to (every corner and the goal).
        self.x_m: FloatArray = np.ascontiguousarray(self.xy[: n + 1, 0])
        self.y_m: FloatArray = np.ascontiguousarray(self.xy[: n + 1, 1])
        self.h: FloatArray = np.hypot(self.xy[:, 0] - goal[0], self.xy[:, 1] - goal[1])
        self.h_to: FloatArray = self.h[: n + 1]
        #: The bound with a margin for the first cut in :meth:`candidates` (``None``: no
        #: bound).
        self.reach_m = bound + 1e-9 * (1.0 + bound) if math.isfinite(bound) else None
        # Tangent at v: both ring neighbours of v on one side of the line u→v (checked per
        # u). The goal has no tangent constraint: its zero offsets always pass.
        self.vprev_dx = np.concatenate([vis.prev[:, 0] - vis.xy[:, 0], [0.0]])
        self.vprev_dy = np.concatenate([vis.prev[:, 1] - vis.xy[:, 1], [0.0]])
        self.vnext_dx = np.concatenate([vis.next[:, 0] - vis.xy[:, 0], [0.0]])
        self.vnext_dy = np.concatenate([vis.next[:, 1] - vis.xy[:, 1], [0.0]])
        # A direction from each corner into what is blocked there (the obstacle; outside the
        # boundary for its reflex corners): the sum of the offsets to its ring neighbours,
        # which lies inside the cone they span (a convex corner's cone is under 180°).
        cone_dx = (self.vprev_dx[:n] + self.vnext_dx[:n]).tolist()
        cone_dy = (self.vprev_dy[:n] + self.vnext_dy[:n]).tolist()
        self.cone: list[tuple[float, float]] = list(zip(cone_dx, cone_dy, strict=True))
        if sector_reads is None:
            sector_reads = n + 1 >= SECTOR_READS_MIN_NODES
        #: Each corner's nodes that pass the tests not depending on the search, read from
        #: its tangent arcs (needs a bound: the arcs are cut to the ellipse).
        self.sight: SightLines | None = None
        self.sectors: SectorIndex | None = None
        if sector_reads and self.reach_m is not None:
            width_m = float(np.ptp(self.x_m)) + 1.0
            height_m = float(np.ptp(self.y_m)) + 1.0
            spacing_m = math.sqrt(width_m * height_m / (n + 1))
            self.sectors = SectorIndex(self.x_m, self.y_m, _STRIP_SPACINGS * spacing_m)
            occlusion_m = _OCCLUSION_SPACINGS * spacing_m
            occluders = Occluders(*scene.visibility_index.inner_discs(), 0.5 * occlusion_m)
            # Directions are worked out from offsets between coordinates, each rounded to
            # about 1e-16 of their size: an offset of length r points within 2·error/r of
            # its true direction. Nodes within near_m of u are read whatever their
            # direction; beyond it, and from ring neighbours at their distance, the arcs are
            # widened by more than the direction can be off.
            coordinate_error = 4e-16 * (float(np.abs(self.xy).max()) + 1.0)
            near_m = self.sectors.tolerance_m
            offsets = np.minimum(np.hypot(self.vprev_dx[:n], self.vprev_dy[:n]),
                                 np.hypot(self.vnext_dx[:n], self.vnext_dy[:n]))
            with np.errstate(divide="ignore"):
                arc_margin = 1e-9 + 2.0 * coordinate_error * (1.0 / offsets + 1.0 / near_m)
            self.sight = SightLines(
                self.x_m, self.y_m, self.h_to, n,
                (self.vprev_dx, self.vprev_dy, self.vnext_dx, self.vnext_dy),
                start, goal, self.reach_m, self.sectors, occluders, occlusion_m, near_m,
                arc_margin, spacing_m)

    def candidates(self, u: int, g: float, parent: int, open_nodes: _OpenNodes
                   ) -> tuple[FloatArray, FloatArray, IntArray] | None:
        """The edges out of ``u`` (reached at cost ``g`` from ``parent``, -1 for the start)
        worth pushing: to ``open_nodes``, within the bound, tangent at both ends, taut at
        ``u``; as arrays ``(f, g, v)`` sorted as the heap would pop them (by f, then g, then
        node). ``None`` when there are none.

        Each test keeps or drops an edge on its own, so they run in the order that costs
        least: over every open node only a cut by distance, then on fewer and fewer; with
        sight lines, the tests that do not depend on the search were made beforehand, for a
        block of corners at once (:mod:`.sightlines`), and only the others run here."""
        ux, uy = self.points[u]
        sight = self.sight.nodes_from(u) if self.sight is not None and u < self.n else None
        if sight is None:
            v, vdx, vdy = self._scan(ux, uy, g, open_nodes)
            if u < self.n:
                at = np.flatnonzero(self._tangent_at_u(u, vdx, vdy))
                v, vdx, vdy = v[at], vdx[at], vdy[at]
                if self.taut and parent >= 0:
                    at = np.flatnonzero(self._taut_at(u, parent, vdx, vdy))
                    v, vdx, vdy = v[at], vdx[at], vdy[at]
            at = np.flatnonzero(self._tangent_at_v(v, vdx, vdy))
            v, vdx, vdy = v[at], vdx[at], vdy[at]
            g_v = np.hypot(vdx, vdy)
            g_v += g
            f_v = g_v + self.h_to[v]
            at = np.flatnonzero(f_v <= self.bound)
        else:
            # The nodes that passed the tests not depending on the search (tangent at both
            # ends, not hidden, within the bound from u's distance from the start), tested
            # for the rest with the same arithmetic: the same edges as a scan gives.
            v = sight
            vdx, vdy = self.x_m[v] - ux, self.y_m[v] - uy
            keep = ~open_nodes.closed[v]
            if self.taut and parent >= 0:
                keep &= self._taut_at(u, parent, vdx, vdy)
            g_v = np.hypot(vdx, vdy)
            g_v += g
            f_v = g_v + self.h_to[v]
            keep &= f_v <= self.bound
            at = np.flatnonzero(keep)
        if not len(at):
            return None
        v, g_v, f_v = v[at], g_v[at], f_v[at]
        order = np.lexsort((v, g_v, f_v))
        return f_v[order], g_v[order], v[order]

    def _tangent_at_u(self, u: int, dx: FloatArray, dy: FloatArray) -> npt.NDArray[np.bool_]:
        """Which edges from corner ``u`` by offsets ``dx``, ``dy`` keep u's own ring
        neighbours on one side."""
        return tangent(dx, dy, self.vprev_dx[u], self.vprev_dy[u], self.vnext_dx[u],
                       self.vnext_dy[u])

    def _tangent_at_v(self, v: IntArray, dx: FloatArray, dy: FloatArray
                      ) -> npt.NDArray[np.bool_]:
        """Which edges into nodes ``v`` (by offsets ``dx``, ``dy``) keep each one's ring
        neighbours on one side (the goal's zero offsets always do)."""
        return tangent(dx, dy, self.vprev_dx[v], self.vprev_dy[v], self.vnext_dx[v],
                       self.vnext_dy[v])

    def _scan(self, ux: float, uy: float, g: float, open_nodes: _OpenNodes
              ) -> tuple[IntArray, FloatArray, FloatArray]:
        """The open nodes within the bound from u at (``ux``, ``uy``), reached at cost ``g``,
        with their offsets from u: a test of every open node."""
        nodes = open_nodes
        m = len(nodes.ids)
        dx = np.subtract(nodes.x_m, ux, out=nodes.work_dx[:m])
        dy = np.subtract(nodes.y_m, uy, out=nodes.work_dy[:m])
        if self.reach_m is None:
            at = np.flatnonzero(nodes.open)
        else:
            # Within the bound: |uv| ≤ bound - g - h(v). The bound test below computes |uv|
            # with hypot, far too slow for every node; squared, with the margin of reach_m
            # far above the rounding of either side, this keeps every edge that test keeps
            # (and the odd one it drops).
            reach = np.subtract(self.reach_m - g, nodes.h, out=nodes.work_reach[:m])
            np.maximum(reach, 0.0, out=reach)
            reach *= reach
            dist_sq = np.multiply(dx, dx, out=nodes.work_dist_sq[:m])
            dist_sq += np.multiply(dy, dy, out=nodes.work_dy2[:m])
            ok = np.less_equal(dist_sq, reach, out=nodes.work_ok[:m])
            ok &= nodes.open
            at = np.flatnonzero(ok)
        return nodes.ids[at], dx[at], dy[at]

    def _taut_at(self, u: int, parent: int, dx: FloatArray, dy: FloatArray
                 ) -> npt.NDArray[np.bool_]:
        """Which edges u→v (offsets ``dx``, ``dy``, all tangent at u) a shortest route may
        take after ``parent`` → u: those that turn around what is blocked at u.

        Why the others are never taken. A* closes u through ``parent`` p on a shortest path
        to u, so a route through u arrives along p→u. Suppose a shortest route ran p→u→v,
        turning at u (p, u, v not on one line). Both legs are tangent at u, so u's blocked
        cone (under 180°: a convex corner, or the outside at a reflex corner of the
        boundary) lies within one of the four sectors the lines p-u and u-v make at u. If
        that is not the sector inside the turn (between u→p and u→v), the inside of the turn
        is free near u, and cutting the corner there, between points of u→p and u→v close to
        u, is strictly shorter and free. Pulled taut around whatever lies in the triangle p,
        u, v, that shorter route is one of this graph: it bends only at convex corners
        (every corner is a node; with a subset of them this pruning is off), its legs are
        bitangent, and its corners are within the bound, being on a route shorter than the
        shortest. That contradicts the route being shortest. The argument holds for every
        shortest route, so ties do not matter: with several shortest paths to u, each one
        is a way through u, and none can go on to v either.

        The sector is the one holding ``cone`` (strictly inside the cone). A sign within
        rounding of zero (a straight continuation, ``cone`` along a line) decides nothing:
        the edge is kept. Each cross product counts only beyond ``_SIGN_TOLERANCE`` of a
        bound on the terms it subtracts: |x0·y1| + |x1·y0| ≤ (|x0| + |x1|)·(|y0| + |y1|).
        """
        px, py = self.points[parent]
        ux, uy = self.points[u]
        ax, ay = ux - px, uy - py
        cx, cy = self.cone[u]
        # The sign of cross(a, cone) says on which side of p→u the cone lies. Flipping the
        # signs of a and of the cone when it is right of p→u leaves what is tested the same
        # (the cone is inside the turn when cross(a, cone), cross(a, v - u) and
        # cross(v - u, cone) all have one sign) and the cone left of p→u: then the turn is
        # slack when it goes right, or goes left with the cone right of u→v.
        side = ax * cy - ay * cx
        side_tolerance = (abs(ax * cy) + abs(ay * cx)) * _SIGN_TOLERANCE
        size = np.abs(dx)
        size += np.abs(dy)
        if side < -side_tolerance:
            ax, ay, cx, cy = -ax, -ay, -cx, -cy
        turn = ax * dy - ay * dx  # cross(a, v - u): > 0 turning left
        turn_tolerance = size * (_SIGN_TOLERANCE * (abs(ax) + abs(ay)))
        cone_side = dx * cy - dy * cx  # cross(v - u, cone): > 0 with the cone left of u→v
        cone_tolerance = size * (_SIGN_TOLERANCE * (abs(cx) + abs(cy)))
        left = turn > turn_tolerance
        right = turn < -turn_tolerance
        if abs(side) > side_tolerance:
            return ~(right | (left & (cone_side < -cone_tolerance)))
        # The cone along p→u (within rounding): only the line u-v decides.
        return ~((left & (cone_side < -cone_tolerance))
                 | (right & (cone_side > cone_tolerance)))

    def point(self, i: int) -> XY:
        return self.points[i]


#: A heap entry: an edge's (f, g, target, source, rank among the source's edges).
Key = tuple[float, float, int, int, int]


class _OpenNodes:
    """The nodes an edge can still lead to (corners and the goal not yet closed), as the
    arrays :meth:`_Graph.candidates` reads for each expansion: ``ids`` and their columns, an
    ``open`` mask, and scratch space. Closed nodes are only masked at first; once a quarter
    of the rows are closed, the arrays are rebuilt without them (a search closes about half
    of its nodes, so the late expansions read far fewer rows), and so are the graph's sector
    strips. ``closed`` is the search's own mask by node (which a sector read tests)."""

    def __init__(self, graph: _Graph, closed: npt.NDArray[np.bool_]) -> None:
        self.graph = graph
        self.closed = closed
        size = graph.n + 1
        self.work_dx, self.work_dy = np.empty(size), np.empty(size)
        self.work_reach, self.work_dist_sq = np.empty(size), np.empty(size)
        self.work_dy2 = np.empty(size)
        self.work_ok = np.empty(size, dtype=bool)
        #: Each node's row in the arrays (valid for the nodes in ``ids``).
        self.row = np.arange(size)
        self._keep(np.arange(size))

    def _keep(self, ids: npt.NDArray[np.int64]) -> None:
        graph = self.graph
        self.ids = ids
        self.x_m, self.y_m, self.h = graph.x_m[ids], graph.y_m[ids], graph.h_to[ids]
        self.open = np.ones(len(ids), dtype=bool)
        self.row[ids] = np.arange(len(ids))
        self.closed_rows = 0

    def close(self, v: int) -> None:
        self.open[self.row[v]] = False
        self.closed_rows += 1
        if 4 * self.closed_rows > len(self.ids):
            self._keep(self.ids[self.open])
            if self.graph.sectors is not None:
                self.graph.sectors.keep(~self.closed[: self.graph.n + 1])


class _Edges:
    """The candidate edges of one expanded node ``u``, sorted as the heap pops them: their
    keys (arrays ``f``, ``g``, ``v``), which of them an obstacle already found is known to
    block, the non-convex obstacles found blocking some (tested edge by edge), and
    ``next``: the one in the heap (all before it are done). A search holds one per expanded
    node, millions of edges on a large map: 25 bytes each."""

    __slots__ = ("blocked", "f", "g", "next", "others", "v")

    def __init__(self, f: FloatArray, g: FloatArray, v: IntArray) -> None:
        self.f, self.g, self.v = f, g, v
        self.blocked = bytearray(len(v))
        self.others: list[int] = []
        self.next = 0

    def key(self, k: int, u: int) -> Key:
        """The heap entry of the ``k``-th edge (``u``: the node they leave)."""
        return float(self.f[k]), float(self.g[k]), int(self.v[k]), u, k


class _AStar:
    """The lazy A* over a :class:`_Graph`: which nodes are closed, from where, and the work
    done (nodes expanded, edges tested). With ``skip_known_blocked`` (and the occluder
    cache), edges known to be blocked never enter the heap (:meth:`run`)."""

    def __init__(self, scene: Scene, graph: _Graph, max_edge_checks: int | None, *,
                 occluder_cache: bool, skip_known_blocked: bool) -> None:
        self.scene = scene
        self.index = scene.visibility_index
        self.graph = graph
        self.max_edge_checks = max_edge_checks
        self.occluder_cache = occluder_cache
        self.skip_known_blocked = skip_known_blocked and occluder_cache
        self.closed = bytearray(graph.n + 2)
        self.parent = [-1] * (graph.n + 2)
        self.expanded = 0
        self.checked = 0
        self._planes: dict[int, Planes | None] = {}
        #: ``closed`` as an array (a view: it follows every change).
        self._closed_view = np.frombuffer(self.closed, dtype=np.bool_)

    def run(self) -> bool:
        """Search from the start until the goal is closed or the heap runs dry; ``False`` as
        soon as the count of known-blocked edges cannot be trusted (then search again without
        ``skip_known_blocked``).

        Each heap entry is the next edge of one expanded node u: ``(f, g, v, u, k)``, the
        k-th of u's candidates sorted by f. Popping it pushes u's next one. The heap pops the
        edges in the order a heap of every candidate edge would (same keys, all distinct),
        but holds one entry per expanded node instead of thousands.

        An edge whose pop would change nothing is passed over: u's next edge is pushed in its
        place, and the others still pop in the same order (it was not the smallest before its
        time, and the next edge is larger). An edge to a closed node is one; so, with
        ``skip_known_blocked``, is a known-blocked edge, but for the count: it counts as
        tested if it would have popped with its target still open. That count is made at the
        end from the keys. If every edge pushed is larger than the pop that pushed it, the
        pops come in key order, and such an edge would have popped with its target open
        exactly when its key is below the last pop and below the pop that closed its target.
        Only rounding can put a node's first edge below the pop that closed the node (f would
        have to fall along an edge); each expansion checks.
        """
        graph, closed, parent = self.graph, self.closed, self.parent
        goal_id = graph.goal_id
        open_nodes = _OpenNodes(graph, self._closed_view)
        skip = self.skip_known_blocked
        limit = math.inf if self.max_edge_checks is None else self.max_edge_checks
        # The pop that closed each node (skipping: for the count).
        closing: list[Key | None] = [None] * (graph.n + 2)
        last: Key | None = None
        start: Key = (float(graph.h[graph.start_id]), 0.0, graph.start_id, -1, 0)
        heap: list[Key] = [start]
        successors: dict[int, _Edges] = {}
        heappop, heapreplace, heappush = heapq.heappop, heapq.heapreplace, heapq.heappush
        checked = 0
        while heap:
            top = heap[0]
            _f, g, v, u, k = top
            if u >= 0:
                edges = successors[u]
                if closed[v]:
                    free = False
                else:
                    checked += 1
                    if checked > limit:
                        raise SearchBudgetExceeded(f"more than {self.max_edge_checks} edges tested")
                    free = not edges.blocked[k] and self._edge_free(edges, u, k, v)
                blocked, targets = edges.blocked, edges.v
                later, end = k + 1, len(blocked)
                # Known-blocked edges first: they need no look at their target.
                while later < end and ((skip and blocked[later]) or closed[targets[later]]):
                    later += 1
                edges.next = later
                if later < end:
                    heapreplace(heap, edges.key(later, u))
                else:
                    heappop(heap)
                if not free:
                    continue
            else:
                heappop(heap)
            closed[v] = True
            parent[v] = u
            closing[v] = top
            if v == goal_id:
                last = top
                break
            if v < goal_id:  # not the start, which no edge leads to
                open_nodes.close(v)
            self.expanded += 1
            found = graph.candidates(v, g, u, open_nodes)
            if found is not None:
                successors[v] = edges = _Edges(*found)
                first = edges.key(0, v)
                if skip and not first > top:
                    return False
                heappush(heap, first)
        if skip:
            checked += _skipped_pops(successors, closing, last)
        self.checked = checked
        return True

    def _edge_free(self, edges: _Edges, u: int, k: int, v: int) -> bool:
        """Whether ``u``'s ``k``-th edge, to ``v`` (not known to be blocked), is free."""
        a, b = self.graph.points[u], self.graph.points[v]
        index = self.index
        if not self.occluder_cache:
            if index.blocked(a, b):
                return False
        else:
            # The edges out of one node are mostly blocked by the few obstacles next to it.
            # Each one found blocking an edge is tested at once against the node's edges
            # still to come (vectorised, with the very arithmetic of the walk's test, so the
            # answers are the walk's): the edges it blocks are then known blocked (see run).
            # Non-convex ones are tried one edge at a time, before the walk.
            others = edges.others
            for j, i in enumerate(others):
                if index.passes_through(i, a, b):
                    if j:
                        others.insert(0, others.pop(j))
                    return False
            blocking = index.first_blocking(a, b)
            if blocking is not None:
                if not self._mark_blocked(edges, k + 1, blocking, a):
                    others.insert(0, blocking)
                return False
        # Every corner searched is inside the boundary (the corner table holds only those),
        # and so are start and goal: inside a convex boundary so is every leg between them.
        return self.scene.boundary_is_convex or self.scene.segment_inside_boundary(a, b)

    def _mark_blocked(self, edges: _Edges, first: int, obstacle: int, a: XY) -> bool:
        """Mark the edges from ``first`` on that pass through ``obstacle`` as blocked, by
        :func:`~rover_nfs.geometry.index.passes_through_all`; ``False`` (nothing marked) when
        it is not convex."""
        if obstacle in self._planes:
            planes = self._planes[obstacle]
        else:
            planes = self._planes[obstacle] = _half_planes(self.index, obstacle)
        if planes is None:
            return False
        # Only the edges still to be decided: not known blocked, to nodes still open.
        todo = np.frombuffer(edges.blocked, dtype=np.bool_)[first:] == 0
        todo &= ~self._closed_view[edges.v[first:]]
        rest = np.flatnonzero(todo)
        if not len(rest):
            return True
        rest += first
        # The offsets as candidates() made them (the same subtraction).
        targets = edges.v[rest]
        graph = self.graph
        hit = passes_through_all(*planes, a[0], a[1], graph.x_m[targets] - a[0],
                                 graph.y_m[targets] - a[1])
        blocked = edges.blocked
        for j in rest[hit].tolist():
            blocked[j] = 1
        return True

    def path_points(self) -> tuple[XY, ...]:
        """The route found, from the start to the (closed) goal."""
        path = [self.graph.goal_id]
        while path[-1] != self.graph.start_id:
            path.append(self.parent[path[-1]])
        return tuple(self.graph.point(i) for i in reversed(path))


Planes = tuple[FloatArray, FloatArray, FloatArray]


def _half_planes(index: SegmentIndex, obstacle: int) -> Planes | None:
    """The half-planes n·x < c of a convex obstacle of ``index`` as columns (nx, ny, c),
    shaped to broadcast against a row of edges; ``None`` for a non-convex one. They are the
    index's own rows, the ones its test reads."""
    rows = index.convex_half_planes(obstacle)
    if rows is None:
        return None
    return rows[:, 0:1].copy(), rows[:, 1:2].copy(), rows[:, 2:3].copy()


def _skipped_pops(successors: dict[int, _Edges], closing: list[Key | None],
                  last: Key | None) -> int:
    """How many known-blocked edges passed over would have popped with their target open,
    when the pops come in key order (:meth:`_AStar.run`): those below the last pop (``None``:
    the heap ran dry) and below their target's closing pop (``None``: never closed). Keys
    compare as the heap's tuples ``(f, g, v, u, k)`` do, element by element. The edges are
    compared a few hundred thousand at a time (a large map passes over millions)."""
    never: Key = (math.inf, 0.0, 0, 0, 0)
    closed_f, closed_g, _closed_v, closed_u, closed_k = (np.asarray(column) for column in zip(
        *(key if key is not None else never for key in closing), strict=True))
    count = 0
    parts: list[tuple[FloatArray, FloatArray, IntArray, IntArray, IntArray]] = []
    size = 0
    for source, edges in itertools.chain(successors.items(), [(-1, None)]):
        if edges is not None:
            if not edges.next:
                continue
            at = np.flatnonzero(np.frombuffer(edges.blocked, dtype=np.uint8, count=edges.next))
            if not len(at):
                continue
            parts.append((edges.f[at], edges.g[at], edges.v[at], np.full(len(at), source), at))
            size += len(at)
            if size < 1 << 18:
                continue
        if not parts:
            break
        f, g, v, u, k = (np.concatenate(column) for column in zip(*parts, strict=True))
        parts, size = [], 0
        cf, cg, cu, ck = closed_f[v], closed_g[v], closed_u[v], closed_k[v]
        # Below the target's closing key (the target is the same, so v compares equal).
        counted = (f < cf) | ((f == cf) & ((g < cg) | ((g == cg) & (
            (u < cu) | ((u == cu) & (k < ck))))))
        if last is not None:
            lf, lg, lv, lu, lk = last
            counted &= (f < lf) | ((f == lf) & ((g < lg) | ((g == lg) & (
                (v < lv) | ((v == lv) & ((u < lu) | ((u == lu) & (k < lk))))))))
        count += int(np.count_nonzero(counted))
    return count
