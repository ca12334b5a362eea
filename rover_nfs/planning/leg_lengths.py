"""The planned length between every pair of a set of points (a tour's start and goals).

:func:`leg_lengths` gives the matrix a visiting order is chosen over: entry ``[i, j]`` is the
length of the route the exact planner gives from ``points[i]`` to ``points[j]``
(``plan(prepared, a, b, planner="exact").length_m``, to within rounding), ``inf`` where there
is none.

How, one-to-many rather than pair by pair. A shortest route among the obstacles bends only at
the corners the exact planner searches (:class:`~rover_nfs.planning.exact.VisibilityNodes`:
convex obstacle corners and reflex corners of the boundary), along edges tangent at both ends
(:func:`~rover_nfs.planning.sectors.tangent`; a point has no ring neighbours, so every line
through it is tangent). So the visibility graph over those corners and the points, with those
edges only, holds every shortest route between the points, and every path in it is a route
that can be driven (each edge is tested free). Its edges are tested all at once: for each
blocking part of the scene (:attr:`~rover_nfs.planning.scene.Scene.visibility_index`), the
edges whose boxes meet its box are clipped against its half-planes in one array operation,
with the arithmetic of :class:`~rover_nfs.geometry.SegmentIndex`'s own convex test (parts that
are not convex go to that index edge by edge, as they do in a search); on a boundary that is
not convex, the edges are tested inside it in one GEOS call. Then Dijkstra from each point
(:func:`scipy.sparse.csgraph.dijkstra`) gives its length to all the others at once. On
``example:field`` (120 corners) with 200 goals that takes 0.05 s
(``benchmarks/tour_order.py``).

A big map (more than :data:`MAX_GRAPH_NODES` corners and points together: an orchard of
thousands of trees has tens of thousands of corners) would make the graph's edges, about the
square of its nodes, too many to test or to hold; and the exact planner pair by pair, though
bounded by NFS's route, took 145 s for the 210 pairs of 20 goals across
``orchard(40, 40, seed=0)`` (1,558 trees). There the lengths are NFS's routes' instead,
planned pair by pair (once per pair: the lengths are the same both ways), 2–4 s for those 20
goals (``benchmarks/tour_order.py``): routes that exist, within a fraction of a percent of the
shortest (``benchmarks/planning.py``), time in proportion to the
pairs and memory that of one query. A point NFS plans no leg from (in its view it lies inside
the hull of obstacles merged around it) gets one exact leg to its nearest point, and a pair
without a leg of its own the shortest chain of legs through the others (Floyd–Warshall,
:func:`scipy.sparse.csgraph.shortest_path`): still a route that exists. Only a pair that no
chain joins is searched exactly (it may not be connected at all).

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra, shortest_path

from rover_nfs.errors import NoRouteError
from rover_nfs.geometry.index import passes_through_all
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.api import Planner, plan
from rover_nfs.planning.exact import VisibilityNodes
from rover_nfs.planning.scene import PreparedMap, Scene
from rover_nfs.planning.sectors import tangent

__all__ = ["MAX_GRAPH_NODES", "leg_lengths"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: Up to this many nodes (the scene's corners and the distinct points together) the lengths
#: come from one visibility graph; beyond, pair by pair (module docstring). The graph's cost
#: grows with the square of its nodes: 4,607 (``orchard(20, 20, seed=0)``, a start and 20
#: goals) took 1.5 s and 41 MB at most; 10,268 (a 30 × 30 orchard) 11 s and 186 MB.
MAX_GRAPH_NODES = 5_000

#: Rows of the pair table worked on at once (the candidate test makes a few arrays of
#: rows × nodes floats: at 5,000 nodes, 64 rows are 2.6 MB each).
_BLOCK_ROWS = 64


def leg_lengths(prepared: PreparedMap, points: Sequence[XY]) -> FloatArray:
    """The planned length (metres) between every pair of ``points``, as an (n, n) array:
    ``[i, j]`` is the exact planner's route length from ``points[i]`` to ``points[j]``
    (``inf`` where the two are not connected; 0 on the diagonal). Symmetric.

    Every point must be one :meth:`~rover_nfs.planning.scene.PreparedMap.check_endpoint`
    accepts (a tour's start and goals are checked before they are ordered).
    """
    xy = np.asarray([(float(x), float(y)) for x, y in points], dtype=np.float64).reshape(-1, 2)
    if not len(xy):
        return np.zeros((0, 0))
    # Points given twice are one node: the graph then has no zero-length edge between points.
    unique, inverse = np.unique(xy, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    scene = prepared.exact_scene
    corners = VisibilityNodes(scene)
    if len(corners) + len(unique) <= MAX_GRAPH_NODES:
        lengths = _graph_lengths(scene, corners, unique)
    else:
        lengths = _pairwise_lengths(prepared, unique)
    # The two directions sum the same edges in another order: keep one value for both.
    lengths = np.minimum(lengths, lengths.T)
    np.fill_diagonal(lengths, 0.0)
    out: FloatArray = lengths[np.ix_(inverse, inverse)]
    return out


def _graph_lengths(scene: Scene, corners: VisibilityNodes, points: FloatArray) -> FloatArray:
    """The lengths between ``points`` (distinct) over the visibility graph of ``corners``
    and the points (module docstring)."""
    n, m = len(corners), len(points)
    xy = np.vstack([corners.xy, points])
    zeros = np.zeros(m)
    prev_dx = np.concatenate([corners.prev[:, 0] - corners.xy[:, 0], zeros])
    prev_dy = np.concatenate([corners.prev[:, 1] - corners.xy[:, 1], zeros])
    next_dx = np.concatenate([corners.next[:, 0] - corners.xy[:, 0], zeros])
    next_dy = np.concatenate([corners.next[:, 1] - corners.xy[:, 1], zeros])
    first, second = _tangent_pairs(xy, (prev_dx, prev_dy, next_dx, next_dy))
    free = _free_edges(scene, xy[first], xy[second])
    first, second = first[free], second[free]
    weights = np.hypot(xy[second, 0] - xy[first, 0], xy[second, 1] - xy[first, 1])
    size = n + m
    graph = csr_matrix((weights, (first, second)), shape=(size, size))
    found = dijkstra(graph, directed=False, indices=np.arange(n, size))
    lengths: FloatArray = np.asarray(found, dtype=np.float64)[:, n:]
    return lengths


def _tangent_pairs(xy: FloatArray, offsets: tuple[FloatArray, FloatArray, FloatArray,
                                                  FloatArray]) -> tuple[IntArray, IntArray]:
    """The pairs ``i < j`` of nodes whose edge is tangent at both ends (the test the exact
    planner applies, with ring-neighbour ``offsets`` per node: zero for a point), as two
    index arrays."""
    prev_dx, prev_dy, next_dx, next_dy = offsets
    size = len(xy)
    firsts: list[IntArray] = []
    seconds: list[IntArray] = []
    columns = np.arange(size)
    for low in range(0, size, _BLOCK_ROWS):
        rows = np.arange(low, min(low + _BLOCK_ROWS, size))
        dx = xy[None, :, 0] - xy[rows, None, 0]
        dy = xy[None, :, 1] - xy[rows, None, 1]
        keep = columns[None, :] > rows[:, None]
        keep &= tangent(dx, dy, prev_dx[rows, None], prev_dy[rows, None],
                        next_dx[rows, None], next_dy[rows, None])
        keep &= tangent(dx, dy, prev_dx[None, :], prev_dy[None, :], next_dx[None, :],
                        next_dy[None, :])
        at_row, at_column = np.nonzero(keep)
        firsts.append(rows[at_row])
        seconds.append(at_column.astype(np.int64))
    return np.concatenate(firsts), np.concatenate(seconds)


def _free_edges(scene: Scene, a: FloatArray, b: FloatArray) -> BoolArray:
    """Which segments ``a[k]`` → ``b[k]`` are free: through no blocking part (the test
    :meth:`~rover_nfs.planning.scene.Scene.visible` makes), and inside the boundary."""
    index = scene.visibility_index
    free = np.ones(len(a), dtype=bool)
    if not len(a):
        return free
    low = np.minimum(a, b)
    high = np.maximum(a, b)
    d = b - a
    if index.polygons:
        boxes = shapely.bounds(np.asarray(index.polygons, dtype=object))
        for part, (x0, y0, x1, y1) in enumerate(boxes.tolist()):
            # Boxes that only touch are kept: running along an edge is decided below.
            near = np.flatnonzero(free & (low[:, 0] <= x1) & (high[:, 0] >= x0)
                                  & (low[:, 1] <= y1) & (high[:, 1] >= y0))
            if not len(near):
                continue
            planes = index.convex_half_planes(part)
            if planes is None:
                hit = np.fromiter((index.passes_through(part, a[k], b[k]) for k in near.tolist()),
                                  dtype=bool, count=len(near))
            else:
                hit = passes_through_all(planes[:, 0:1], planes[:, 1:2], planes[:, 2:3],
                                         a[near, 0], a[near, 1], d[near, 0], d[near, 1])
            free[near[hit]] = False
    if not scene.boundary_is_convex:
        # Every node is inside the boundary: inside a convex one, so is every edge.
        assert scene.boundary is not None  # a convex boundary is what no boundary counts as
        inside = np.flatnonzero(free)
        lines = shapely.linestrings(np.stack([a[inside], b[inside]], axis=1))
        free[inside[~shapely.covers(scene.boundary, lines)]] = False
    return free


def _pairwise_lengths(prepared: PreparedMap, points: FloatArray) -> FloatArray:
    """The lengths between ``points`` (distinct) leg by leg, for a map too big for the graph
    (module docstring)."""
    m = len(points)
    xy = [(float(x), float(y)) for x, y in points.tolist()]

    # Pairs an exact search found not connected: no chain can join them either.
    apart = np.zeros((m, m), dtype=bool)

    def leg_m(i: int, j: int, planner: Planner) -> float:
        try:
            return plan(prepared, xy[i], xy[j], planner=planner, fallback=False).length_m
        except NoRouteError:
            apart[i, j] = apart[j, i] = planner is Planner.EXACT
            return math.inf

    lengths = np.full((m, m), math.inf)
    np.fill_diagonal(lengths, 0.0)
    for i in range(m):
        for j in range(i + 1, m):
            lengths[i, j] = lengths[j, i] = leg_m(i, j, Planner.NFS)
    # A point NFS plans no leg from (in its view it lies inside the hull of obstacles merged
    # around it): one exact leg, to the nearest point that the exact planner reaches.
    for i in range(m):
        if m > 1 and not np.isfinite(np.delete(lengths[i], i)).any():
            by_distance = np.argsort(np.hypot(*(points - points[i]).T), kind="stable")
            for j in by_distance[1:].tolist():
                lengths[i, j] = lengths[j, i] = leg_m(i, j, Planner.EXACT)
                if math.isfinite(lengths[i, j]):
                    break
    # A pair without a leg of its own goes through the others: the shortest chain of legs.
    chained: FloatArray = shortest_path(lengths, method="FW", directed=False)
    # A pair still apart and not known to be: only an exact search can tell.
    unknown = np.triu(~np.isfinite(chained) & ~apart, 1)
    for i, j in zip(*np.nonzero(unknown), strict=True):
        chained[i, j] = chained[j, i] = leg_m(int(i), int(j), Planner.EXACT)
    return chained
