"""NFS's improvements beyond the paper: a bounded look-back, a reverse pass, and re-routing.

``nfs`` runs NFS with each back-chain starting at most :data:`LOOK_BACK_DESTINATIONS`
temporary destinations back toward the goal instead of at the goal (``plan_nfs``'s
``look_back``): the paper's rule costs a route of n corners about n²/2 core steps. Where no
back-chain finds more than ``LOOK_BACK_DESTINATIONS + 1`` destinations, which holds for short
routes, the search is the paper's; on long routes ``nfs`` keeps the decisions made nearer the
goal and may come out shorter or longer than ``nfs-paper`` (``benchmarks/field_scale.py``).

NFS chooses the side of each obstacle from that obstacle alone, so it can pass a group of
obstacles on a side that is locally shorter but longer overall. Two cheap repairs, both
bounded in work and both kept only when they shorten the route (so ``nfs`` is never longer than
NFS with the same look-back):

1. **Reverse pass.** NFS from the goal back to the start meets the obstacles from the other
   end, often on the other side; it runs when the forward pass was cheap (at most
   :data:`REVERSE_PASS_MAX_QUERIES` segment queries), which holds on maps of up to a few hundred
   obstacles.
2. **Re-routing.** The obstacles found in the way by either pass (each pass collects them up
   to just past :data:`MAX_REROUTE_OBSTACLES`, see ``plan_nfs``'s ``met_limit``) mark the
   corridor that matters. The exact search restricted to their corners (legs still tested
   against every obstacle), bounded by the best NFS route's length, finds the best route
   through that corridor; it gives up after :data:`MAX_REFINE_EDGE_CHECKS` leg tests, and the
   taut NFS route stands. It runs only when the passes collected at most
   :data:`MAX_REROUTE_OBSTACLES` obstacles: among more, the search never finished within its
   budget on the benchmark's maps (``benchmarks/planning.py``: none of the 15 queries at 1000
   obstacles, 8 of 15 at 400 with every success at 16 or fewer), and only spent the time of
   its leg tests.
"""

from __future__ import annotations

from dataclasses import replace

from rover_nfs.errors import NoRouteError
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.exact import SearchBudgetExceeded, VisibilityNodes, plan_exact
from rover_nfs.planning.nfs import NfsFailure, NfsResult, plan_nfs
from rover_nfs.planning.route import path_length_m
from rover_nfs.planning.scene import Scene

__all__ = ["LOOK_BACK_DESTINATIONS", "MAX_REFINE_EDGE_CHECKS", "MAX_REROUTE_OBSTACLES",
           "REVERSE_PASS_MAX_QUERIES", "plan_nfs_improved"]

#: How far back toward the goal each back-chain of ``nfs`` starts (``plan_nfs``'s
#: ``look_back``). Across ``rover_nfs.testing.orchard(100, 100, seed=0)`` (9,710 trees) the
#: route took 13,370 core steps with every back-chain from the goal and 1,486 with this, and
#: came out 0.30% shorter. On every query of ``benchmarks/planning.py`` (up to 1000 obstacles)
#: the route is the same as with every back-chain from the goal; errors against ``exact`` on
#: seven orchards, for this and other look-backs: ``benchmarks/look_back.py``.
LOOK_BACK_DESTINATIONS = 8

#: Leg tests the re-routing may spend before it keeps NFS's own route.
MAX_REFINE_EDGE_CHECKS = 150

#: The re-routing runs only when the passes met at most this many obstacles.
MAX_REROUTE_OBSTACLES = 16

#: The reverse pass runs only when the forward pass used at most this many segment queries.
REVERSE_PASS_MAX_QUERIES = 64


def plan_nfs_improved(scene: Scene, start: XY, goal: XY) -> NfsResult:
    """NFS pulled taut, with the reverse pass and the re-routing (see module docstring)."""
    forward = plan_nfs(scene, start, goal, shortcut=True, met_limit=MAX_REROUTE_OBSTACLES,
                       look_back=LOOK_BACK_DESTINATIONS)
    best_points = forward.points
    met = set(forward.met_obstacles)
    queries = forward.trace.segment_queries
    if forward.trace.segment_queries <= REVERSE_PASS_MAX_QUERIES:
        try:
            reverse = plan_nfs(scene, goal, start, shortcut=True,
                               met_limit=MAX_REROUTE_OBSTACLES, look_back=LOOK_BACK_DESTINATIONS)
        except NfsFailure:
            reverse = None
        if reverse is not None:
            queries += reverse.trace.segment_queries
            met |= reverse.met_obstacles
            if path_length_m(reverse.points) < path_length_m(best_points):
                best_points = tuple(reversed(reverse.points))
    length_m = path_length_m(best_points)
    if 0 < len(met) <= MAX_REROUTE_OBSTACLES:
        try:
            rerouted = plan_exact(
                scene,
                start,
                goal,
                nodes=VisibilityNodes(scene, subset=met),
                upper_bound_m=length_m,
                max_edge_checks=MAX_REFINE_EDGE_CHECKS,
            )
            queries += rerouted.trace.edges_checked
            if path_length_m(rerouted.points) < length_m:
                best_points = rerouted.points
        except (NoRouteError, SearchBudgetExceeded):
            # Nothing better within the bound, or not found within the budget.
            queries += MAX_REFINE_EDGE_CHECKS
    saved_m = path_length_m(forward.points) - path_length_m(best_points)
    trace = replace(
        forward.trace,
        refined_saving_m=max(saved_m, 0.0),
        segment_queries=queries,
    )
    return NfsResult(points=best_points, trace=trace, met_obstacles=frozenset(met))
