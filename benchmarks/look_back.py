"""The look-back of ``nfs``: its error against ``exact`` on orchards, and the routes it changes.

Two checks of ``rover_nfs.planning.refine.LOOK_BACK_DESTINATIONS`` (how far back toward the goal
each back-chain of ``nfs`` starts; ``None`` is the paper's rule, every back-chain from the
goal):

1. On seven seeded orchards (``rover_nfs.testing.orchard``, clearance 1 m, the map's own start
   and goal), ``nfs``'s error against ``exact`` and its core steps, for look-backs of 8, 16 and
   the paper's rule.
2. On every query of ``benchmarks/planning.py`` from 25 obstacles up (390 queries), whether
   ``nfs`` with the project's look-back gives the route it gives with the paper's rule.

    python benchmarks/look_back.py            # both (a few minutes: exact on 100x100 orchards)
    python benchmarks/look_back.py --quick    # the three smaller orchards, planning.py to 400
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe
from planning import CLEARANCE_M as PLANNING_CLEARANCE_M

from rover_nfs import plan, prepare
from rover_nfs.planning import refine
from rover_nfs.testing import orchard, random_endpoints, random_field

ORCHARDS = ((30, 0), (70, 0), (100, 0), (70, 1), (70, 2), (100, 1), (50, 3))
LOOK_BACKS: tuple[int | None, ...] = (8, 16, None)
#: Maps per size of benchmarks/planning.py (its full run) from 25 obstacles up.
PLANNING_MAPS = {25: 100, 100: 20, 400: 5, 1000: 5}
#: The project's look-back, restored after each check.
PROJECT_LOOK_BACK = refine.LOOK_BACK_DESTINATIONS


def core_steps(route) -> int:
    return sum(len(step.temporary_destinations) for step in route.trace.steps)


def orchards(quick: bool) -> None:
    chosen = [o for o in ORCHARDS if not quick or o[0] <= 50]
    errors: dict[int | None, list[float]] = {w: [] for w in LOOK_BACKS}
    print("orchard, clearance 1 m: nfs error against exact (core steps) per look-back")
    for rows, seed in chosen:
        map_ = orchard(rows, rows, seed=seed)
        prepared = prepare(map_, 1.0)
        exact_m = plan(prepared, planner="exact").length_m
        cells = []
        for look_back in LOOK_BACKS:
            refine.LOOK_BACK_DESTINATIONS = look_back
            route = plan(prepared)
            error = route.length_m / exact_m - 1.0
            errors[look_back].append(error)
            cells.append(f"{look_back}: {error * 100:.3f}% ({core_steps(route):,})")
        print(f"  orchard({rows}, {rows}, seed={seed}) exact {exact_m:.3f} m; " + "; ".join(cells),
              flush=True)
    for look_back, values in errors.items():
        print(f"  look-back {look_back}: mean {statistics.mean(values) * 100:.2f}%, worst "
              f"{max(values) * 100:.2f}%")


def planning_queries(quick: bool) -> None:
    project = PROJECT_LOOK_BACK
    same = total = 0
    for n, maps in PLANNING_MAPS.items():
        if quick and n > 400:
            continue
        for seed in range(maps):
            map_ = random_field(n, seed=seed)
            prepared = prepare(map_, PLANNING_CLEARANCE_M)
            pairs = [(map_.start, map_.goal)]
            pairs += random_endpoints(map_, 2, seed=seed, clearance_m=PLANNING_CLEARANCE_M)
            for start, goal in pairs:
                refine.LOOK_BACK_DESTINATIONS = project
                bounded = plan(prepared, start, goal)
                refine.LOOK_BACK_DESTINATIONS = None
                paper = plan(prepared, start, goal)
                total += 1
                same += bounded.points == paper.points
    print(f"benchmarks/planning.py queries, 25 obstacles up: nfs with look-back {project} gives "
          f"the paper's-rule route on {same} of {total}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller orchards and maps only")
    args = parser.parse_args()
    print(describe())
    try:
        orchards(args.quick)
        planning_queries(args.quick)
    finally:
        refine.LOOK_BACK_DESTINATIONS = PROJECT_LOOK_BACK
    return 0


if __name__ == "__main__":
    sys.exit(main())
