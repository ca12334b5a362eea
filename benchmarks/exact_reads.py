"""The exact planner with and without sector reads, on the same orchard in one process.

Each expansion either tests every open corner (``sector_reads=False``) or only the nodes of
its sight lines (``sector_reads=True``, the default from
``rover_nfs.planning.exact.SECTOR_READS_MIN_NODES`` corners on): those in its tangent
directions, beyond a few metres only where the obstacles next to it leave directions open,
tangent at their other end and not hidden, made for blocks of nearby corners at once
(``rover_nfs.planning.sightlines``). The map is prepared once and the bound is NFS's route
length, as ``rover_nfs.plan`` gives it; the two take turns, so a change in the machine's
speed during the run touches both. Printed per run: the query's wall time, corners expanded
and edges tested; then whether the routes are the same point for point.

    python benchmarks/exact_reads.py                 # the 100×100 orchard, 2 runs each
    python benchmarks/exact_reads.py --trees 70 --runs 3
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe

from rover_nfs import prepare
from rover_nfs.planning.api import _nfs_route_length
from rover_nfs.planning.exact import plan_exact
from rover_nfs.testing import orchard


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trees", type=int, default=100, metavar="N",
                        help="an orchard of N × N trees (default: 100)")
    parser.add_argument("--runs", type=int, default=2, help="runs of each (default: 2)")
    parser.add_argument("--seed", type=int, default=0, help="orchard seed (default: 0)")
    args = parser.parse_args(argv)
    print(describe())
    prepared = prepare(orchard(args.trees, args.trees, seed=args.seed), 1.0)
    start, goal = prepared.map.start, prepared.map.goal
    assert start is not None and goal is not None
    bound_m = _nfs_route_length(prepared, start, goal)
    scene = prepared.exact_scene
    times: dict[bool, list[float]] = {True: [], False: []}
    routes = {}
    print(f"orchard {args.trees}×{args.trees}, seed {args.seed}: "
          f"{len(prepared.map.obstacles):,} obstacles, NFS bound {bound_m:.2f} m")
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
          f"({off / on:.2f}× faster)")
    same = routes[True] == routes[False]
    print(f"routes the same point for point: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
