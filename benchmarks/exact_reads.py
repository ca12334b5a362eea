"""The exact planner with and without sector reads, on the same map in one process.

Each expansion either tests every open corner (``sector_reads=False``) or only the nodes of
its sight lines (``sector_reads=True``, the default from
``rover_nfs.planning.exact.SECTOR_READS_MIN_NODES`` corners on): those in its tangent
directions, beyond a few metres only where the obstacles next to it leave directions open,
tangent at their other end and not hidden, made for blocks of nearby corners at once
(``rover_nfs.planning.sightlines``). The map is prepared once and the bound is NFS's route
length, as ``rover_nfs.plan`` gives it; the two take turns, so a change in the machine's
speed during the run touches both. Printed first: the share of the nodes the sight lines'
block nearest the start reads, and whether they give up on it (where the obstacles near a
corner hide little); then per run the query's wall time, corners expanded and edges tested;
then whether the routes are the same point for point.

    python benchmarks/exact_reads.py                 # the 100×100 orchard, 2 runs each
    python benchmarks/exact_reads.py --trees 70 --runs 3
    python benchmarks/exact_reads.py --random 10000  # a random field of rectangles
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe

from rover_nfs import prepare
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.api import _nfs_route_length
from rover_nfs.planning.exact import VisibilityNodes, _Graph, plan_exact
from rover_nfs.planning.scene import Scene
from rover_nfs.testing import orchard, random_field


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trees", type=int, default=100, metavar="N",
                        help="an orchard of N × N trees (default: 100)")
    parser.add_argument("--runs", type=int, default=2, help="runs of each (default: 2)")
    parser.add_argument("--random", type=int, metavar="N",
                        help="a random field of N rectangles instead of the orchard")
    parser.add_argument("--seed", type=int, default=0, help="map seed (default: 0)")
    args = parser.parse_args(argv)
    print(describe())
    if args.random:
        map_, name = random_field(args.random, seed=args.seed), f"random field {args.random}"
    else:
        map_, name = orchard(args.trees, args.trees, seed=args.seed), \
            f"orchard {args.trees}×{args.trees}"
    prepared = prepare(map_, 1.0)
    start, goal = prepared.map.start, prepared.map.goal
    assert start is not None and goal is not None
    bound_m = _nfs_route_length(prepared, start, goal)
    scene = prepared.exact_scene
    times: dict[bool, list[float]] = {True: [], False: []}
    routes = {}
    print(f"{name}, seed {args.seed}: {len(prepared.map.obstacles):,} obstacles, "
          f"NFS bound {bound_m:.2f} m")
    print(first_block(prepared.exact_scene, start, goal, bound_m))
    print("| sector reads | query s | corners | expanded | edges tested |")
    print("|---|---:|---:|---:|---:|")
    for _ in range(args.runs):
        for reads in (True, False):
            began = time.perf_counter()
            result = plan_exact(scene, start, goal, upper_bound_m=bound_m, sector_reads=reads)
            took_s = time.perf_counter() - began
            times[reads].append(took_s)
            routes[reads] = result.points
            trace = result.trace
            print(f"| {'on' if reads else 'off'} | {took_s:.2f} | {trace.nodes:,} | "
                  f"{trace.expanded:,} | {trace.edges_checked:,} |", flush=True)
    on, off = statistics.median(times[True]), statistics.median(times[False])
    print(f"median query: {on:.2f} s with sector reads, {off:.2f} s without "
          f"(without / with: {off / on:.2f})")
    same = routes[True] == routes[False]
    print(f"routes the same point for point: {'yes' if same else 'NO'}")
    return 0 if same else 1


def first_block(scene: Scene, start: XY, goal: XY, bound_m: float) -> str:
    """What the sight lines' block nearest the start reads (the first a search makes), and
    whether they give up on it (``rover_nfs.planning.sightlines.MAX_READ_SHARE``)."""
    graph = _Graph(scene, VisibilityNodes(scene), start, goal, bound_m, taut=True,
                   sector_reads=True)
    assert graph.sight is not None
    nearest = int(np.argmin(np.hypot(graph.x_m[:graph.n] - start[0],
                                     graph.y_m[:graph.n] - start[1])))
    graph.sight.nodes_from(nearest)
    share = graph.sight.first_share
    said = "-" if share is None else f"{share:.3f}"
    verdict = ("they give up (the search tests every open node)" if graph.sight.gave_up
               else "kept")
    return f"sight lines: the block nearest the start reads {said} of the nodes a corner; {verdict}"


if __name__ == "__main__":
    raise SystemExit(main())
