"""NFS against the exact planner on seeded random maps of spaced, rotated rectangles.

For each obstacle count it prepares each map once, then plans several queries (the map's own
start and goal, across the field, plus random pairs at least half the field apart) with
``nfs``, ``nfs-paper`` and ``exact``, and prints per size: median query time of each planner,
how often NFS's length equals the exact one (within 1e-9 relative), and NFS's mean and worst
error (relative to the exact length). Every route is checked for validity with shapely.

    python benchmarks/planning.py            # the full table (a few minutes)
    python benchmarks/planning.py --quick    # fewer maps per size
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe
from shapely.geometry import LineString

from rover_nfs import plan, prepare
from rover_nfs.testing import random_endpoints, random_field

CLEARANCE_M = 1.0
PLANNERS = ("nfs", "nfs-paper", "exact")


def leg_ok(map_, route) -> bool:
    for a, b in zip(route.points, route.points[1:], strict=False):
        leg = LineString([a, b])
        if any(leg.distance(o.polygon) < CLEARANCE_M - 1e-7 for o in map_.obstacles):
            return False
        if map_.boundary is not None and not map_.boundary.covers(leg):
            return False
    return True


def run(sizes: list[int], maps_for) -> int:
    print(describe())
    print(f"clearance {CLEARANCE_M} m; obstacles 5-25 m rectangles, >= 4 m apart, 12% of the field")
    header = (
        f"{'obstacles':>9} {'maps':>4} {'queries':>7} {'prep ms':>8} "
        f"{'nfs ms':>7} {'paper ms':>8} {'exact ms':>8} "
        f"{'nfs=exact':>9} {'nfs mean/worst err':>19} {'paper=exact':>11} {'paper mean/worst':>17}"
    )
    print(header)
    failures = 0
    for n in sizes:
        times: dict[str, list[float]] = {p: [] for p in PLANNERS}
        errors: dict[str, list[float]] = {"nfs": [], "nfs-paper": []}
        prep: list[float] = []
        n_maps = maps_for(n)
        for seed in range(n_maps):
            map_ = random_field(n, seed=seed)
            t0 = time.perf_counter()
            prepared = prepare(map_, CLEARANCE_M)
            _ = prepared.nfs_scene, prepared.exact_scene
            prep.append(time.perf_counter() - t0)
            pairs = [(map_.start, map_.goal)]
            pairs += random_endpoints(map_, 2, seed=seed, clearance_m=CLEARANCE_M)
            for start, goal in pairs:
                lengths = {}
                for planner in PLANNERS:
                    t0 = time.perf_counter()
                    route = plan(prepared, start, goal, planner=planner)
                    times[planner].append(time.perf_counter() - t0)
                    lengths[planner] = route.length_m
                    if not leg_ok(map_, route):
                        failures += 1
                        print(f"INVALID route: {planner}, {n} obstacles, seed {seed}")
                for planner in errors:
                    errors[planner].append(
                        (lengths[planner] - lengths["exact"]) / lengths["exact"]
                    )
        def summary(errs: list[float]) -> tuple[str, str]:
            equal = sum(e <= 1e-9 for e in errs) / len(errs)
            return (f"{equal * 100:8.1f}%",
                    f"{statistics.mean(errs) * 100:8.3f}%/{max(errs) * 100:.2f}%")
        nfs_eq, nfs_err = summary(errors["nfs"])
        paper_eq, paper_err = summary(errors["nfs-paper"])
        med = {p: statistics.median(t) * 1e3 for p, t in times.items()}
        print(
            f"{n:>9} {n_maps:>4} {len(times['exact']):>7} {statistics.median(prep) * 1e3:8.1f} "
            f"{med['nfs']:7.2f} {med['nfs-paper']:8.2f} {med['exact']:8.2f} "
            f"{nfs_eq:>9} {nfs_err:>19} {paper_eq:>11} {paper_err:>17}",
            flush=True,
        )
    if failures:
        print(f"{failures} invalid routes")
        return 1
    print("every route valid (no leg within the clearance of an obstacle, all inside the boundary)")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer maps per size")
    args = parser.parse_args()
    sizes = [2, 5, 10, 25, 100, 400, 1000]
    if args.quick:
        return run(sizes, lambda n: 10 if n <= 25 else 3 if n <= 100 else 1)
    return run(sizes, lambda n: 100 if n <= 25 else 20 if n <= 100 else 5)


if __name__ == "__main__":
    sys.exit(main())
