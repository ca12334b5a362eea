"""Independent checks of planned routes, written with shapely only (not the planner's code)."""

from __future__ import annotations

import heapq
import itertools
import math

import shapely
from shapely.geometry import LineString, Point

from rover_nfs.maps.model import Map

#: Slack for floating-point noise in the checks (metres).
CHECK_TOLERANCE_M = 1e-7


def assert_route_valid(map_: Map, points, clearance_m: float) -> None:
    """Every leg keeps ``clearance_m`` from every original obstacle and from the boundary."""
    assert len(points) >= 2
    for a, b in itertools.pairwise(points):
        leg = LineString([a, b]) if a != b else Point(a)
        for obstacle in map_.obstacles:
            gap_m = leg.distance(obstacle.polygon)
            assert gap_m >= clearance_m - CHECK_TOLERANCE_M, (
                f"leg {a} -> {b} passes {gap_m:.6f} m from obstacle {obstacle.id!r} "
                f"(clearance {clearance_m} m)"
            )
        if map_.boundary is not None:
            assert map_.boundary.covers(leg), f"leg {a} -> {b} leaves the boundary"
            edge_gap_m = map_.boundary.exterior.distance(leg)
            assert edge_gap_m >= clearance_m - CHECK_TOLERANCE_M, (
                f"leg {a} -> {b} passes {edge_gap_m:.6f} m from the boundary"
            )


def brute_force_length_m(scene, start, goal) -> float:
    """Shortest path over the full visibility graph: every pair of nodes, tested with GEOS."""
    table = scene.corner_table
    nodes = [tuple(map(float, p)) for p in table.xy] + [
        tuple(map(float, p)) for p in scene.boundary_nodes
    ]
    nodes = [tuple(start), *nodes, tuple(goal)]
    blocking = [o.blocking for o in scene.obstacles]
    # Only the shapes whose boxes a line meets can block it: the tree picks them (GEOS), the
    # test on each is the same.
    tree = shapely.STRtree(blocking)

    def free(a, b) -> bool:
        line = LineString([a, b])
        if scene.boundary is not None and not scene.boundary.covers(line):
            return False
        return not any(shapely.relate_pattern(blocking[i], line, "T********")
                       for i in tree.query(line).tolist())

    n = len(nodes)
    dist = [math.inf] * n
    dist[0] = 0.0
    done = [False] * n
    heap = [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        if u == n - 1:
            return d
        for v in range(n):
            if not done[v] and free(nodes[u], nodes[v]):
                nd = d + math.dist(nodes[u], nodes[v])
                if nd < dist[v]:
                    dist[v] = nd
                    heapq.heappush(heap, (nd, v))
    return math.inf
