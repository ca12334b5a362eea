"""The shortest visiting order (``plan_tour(order="shortest")``) against OR-Tools' routing solver.

On ``example:field`` (30 obstacles, clearance 1 m), from the map's start through 10, 50 and
200 seeded random goals that a route reaches, end free: our leg lengths
(``rover_nfs.planning.leg_lengths``, one-to-many) and order
(``rover_nfs.planning.order.shortest_order``) against OR-Tools given the same length matrix
(arc costs in whole millimetres, the start fixed, the end free through a zero-cost end node;
first solution by PATH_CHEAPEST_ARC, then its guided local search until a time limit,
``--ortools-s``, 5 s by default). Each order's legs are then planned by the exact planner,
in that order, and the table gives their total length. Times: ours is the lengths plus the
order; OR-Tools' is its solve alone (it runs until its limit). Then the whole
``plan_tour(order="shortest")`` through the largest set, and, unless ``--quick``, a big
map: an orchard of 1,558 trees with 20 goals, where the lengths come leg by leg from NFS.

    pip install -e '.[bench]' && python benchmarks/tour_order.py
    python benchmarks/tour_order.py --quick     # smaller sizes, a shorter limit
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe
from ortools.constraint_solver import pywrapcp, routing_enums_pb2

from rover_nfs import NoRouteError, load_map, plan, prepare
from rover_nfs.planning import plan_tour
from rover_nfs.planning.leg_lengths import leg_lengths
from rover_nfs.planning.order import shortest_order
from rover_nfs.planning.scene import PreparedMap
from rover_nfs.testing import orchard

XY = tuple[float, float]

SIZES = (10, 50, 200)
QUICK_SIZES = (10, 30)
CLEARANCE_M = 1.0
#: The issue's target: our total within this share of OR-Tools'.
TARGET = 0.01


def reachable_goals(prepared: PreparedMap, start: XY, count: int, *, seed: int) -> list[XY]:
    """``count`` seeded goals a route joins to ``start`` (points in the boundary's box; one
    that cannot be planned to is drawn again)."""
    rng = np.random.default_rng(seed)
    assert prepared.map.boundary is not None
    x0, y0, x1, y1 = prepared.map.boundary.bounds
    goals: list[XY] = []
    while len(goals) < count:
        p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
        try:
            plan(prepared, start, p)
        except NoRouteError:
            continue
        goals.append(p)
    return goals


def ortools_order(lengths: np.ndarray, limit_s: float) -> list[int]:
    """OR-Tools' order over ``lengths`` from index 0, end free (module docstring)."""
    n = len(lengths)
    costs = np.zeros((n + 1, n + 1), dtype=np.int64)  # node n: the end, free of cost
    costs[:n, :n] = np.rint(lengths * 1000.0)
    manager = pywrapcp.RoutingIndexManager(n + 1, 1, [0], [n])
    routing = pywrapcp.RoutingModel(manager)
    arcs = routing.RegisterTransitMatrix(costs.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(arcs)
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    search.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    search.time_limit.FromMilliseconds(round(limit_s * 1000))
    solution = routing.SolveWithParameters(search)
    if solution is None:
        raise RuntimeError("OR-Tools found no solution")
    order: list[int] = []
    index = routing.Start(0)
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    return order


def planned_total_m(prepared: PreparedMap, start: XY, goals: list[XY], order: list[int]
                    ) -> float:
    """The legs through ``goals`` in ``order`` (indices into [start, *goals], start first),
    planned by the exact planner: their total length."""
    assert order[0] == 0 and sorted(order) == list(range(len(goals) + 1))
    visits = [goals[i - 1] for i in order[1:]]
    return plan_tour(prepared, start, visits, planner="exact").length_m


def run(sizes: tuple[int, ...], limit_s: float) -> int:
    print(describe())
    prepared = prepare(load_map("example:field"), CLEARANCE_M)
    start = prepared.map.start
    assert start is not None
    print(f"example:field, {len(prepared.map.obstacles)} obstacles, clearance {CLEARANCE_M} m; "
          f"end free; OR-Tools: guided local search, {limit_s:g} s limit")
    print(f"{'goals':>5} {'lengths s':>9} {'order s':>8} {'ours m':>10} {'OR-Tools s':>10} "
          f"{'OR-Tools m':>10} {'ours vs OR-Tools':>16}")
    missed = 0
    for seed, count in enumerate(sizes):
        goals = reachable_goals(prepared, start, count, seed=seed)
        began = time.perf_counter()
        lengths = leg_lengths(prepared, [start, *goals])
        measured = time.perf_counter()
        ours = list(shortest_order(lengths, returns=False))
        ordered = time.perf_counter()
        theirs = ortools_order(lengths, limit_s)
        solved = time.perf_counter()
        ours_m = planned_total_m(prepared, start, goals, ours)
        theirs_m = planned_total_m(prepared, start, goals, theirs)
        share = ours_m / theirs_m - 1.0
        missed += share > TARGET
        print(f"{count:>5} {measured - began:>9.2f} {ordered - measured:>8.2f} {ours_m:>10.1f} "
              f"{solved - ordered:>10.2f} {theirs_m:>10.1f} {share * 100:>+15.2f}%", flush=True)
    print("every size within 1% of OR-Tools' length" if not missed
          else f"{missed} sizes more than 1% longer than OR-Tools'")
    began = time.perf_counter()
    tour = plan_tour(prepared, start, goals, order="shortest")
    print(f"plan_tour(order=\"shortest\") through the {count} goals, legs by nfs: "
          f"{time.perf_counter() - began:.2f} s, {tour.length_m:.1f} m")
    return 0


def big_map() -> None:
    """The lengths and order of 20 goals across an orchard of 1,558 trees (leg by leg)."""
    prepared = prepare(orchard(40, 40, seed=0), CLEARANCE_M)
    start = prepared.map.start
    assert start is not None
    goals = reachable_goals(prepared, start, 20, seed=1)
    began = time.perf_counter()
    lengths = leg_lengths(prepared, [start, *goals])
    measured = time.perf_counter()
    shortest_order(lengths, returns=False)
    ordered = time.perf_counter()
    print(f"orchard(40, 40, seed=0), {len(prepared.map.obstacles)} obstacles, 20 goals: lengths "
          f"{measured - began:.2f} s (leg by leg), order {ordered - measured:.3f} s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"goals {', '.join(map(str, QUICK_SIZES))}, no big map")
    parser.add_argument("--ortools-s", type=float, default=None,
                        help="OR-Tools' time limit per size (default 5 s; 1 s with --quick)")
    args = parser.parse_args(argv)
    limit_s = args.ortools_s if args.ortools_s is not None else (1.0 if args.quick else 5.0)
    status = run(QUICK_SIZES if args.quick else SIZES, limit_s)
    if not args.quick:
        big_map()
    return status


if __name__ == "__main__":
    sys.exit(main())
