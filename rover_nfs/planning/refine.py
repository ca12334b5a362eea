"""NFS's improvement beyond the paper: re-route optimally among the obstacles NFS met.

NFS chooses the side of each obstacle from that obstacle alone, so it can pass a group of
obstacles on a side that is locally shorter but longer overall. The obstacles it found in the
way mark the corridor that matters; the exact search restricted to their corners (legs still
tested against every obstacle), bounded by NFS's own route length, finds the best route through
that corridor. It is kept only when it is shorter, so the result is never worse than NFS's.

The re-routing is bounded: after :data:`MAX_REFINE_EDGE_CHECKS` leg tests it gives up and NFS's
taut route stands. On maps of a few dozen obstacles it finishes far below the bound; on maps of
hundreds, where the corridor holds many corners, the bound keeps an NFS query in milliseconds.
"""

from __future__ import annotations

from dataclasses import replace

from rover_nfs.errors import NoRouteError
from rover_nfs.planning.exact import SearchBudgetExceeded, VisibilityNodes, plan_exact
from rover_nfs.planning.nfs import NfsResult
from rover_nfs.planning.route import path_length_m
from rover_nfs.planning.scene import Scene

__all__ = ["MAX_REFINE_EDGE_CHECKS", "refine_among_met_obstacles"]

#: Leg tests the re-routing may spend before it keeps NFS's own route.
MAX_REFINE_EDGE_CHECKS = 150


def refine_among_met_obstacles(scene: Scene, result: NfsResult) -> NfsResult:
    """``result`` or, when shorter, the best route through the corners of the obstacles met."""
    if not result.met_obstacles:
        return result
    length_m = path_length_m(result.points)
    try:
        best = plan_exact(
            scene,
            result.points[0],
            result.points[-1],
            nodes=VisibilityNodes(scene, subset=result.met_obstacles),
            upper_bound_m=length_m,
            max_edge_checks=MAX_REFINE_EDGE_CHECKS,
        )
    except (NoRouteError, SearchBudgetExceeded):
        # Nothing better within the bound, or not found within the budget: NFS's route stands.
        return result
    saved_m = length_m - path_length_m(best.points)
    if saved_m <= 1e-9 * length_m:
        return result
    trace = replace(
        result.trace,
        refined_saving_m=saved_m,
        segment_queries=result.trace.segment_queries + best.trace.edges_checked,
    )
    return replace(result, points=best.points, trace=trace)
