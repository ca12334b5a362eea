"""Planner soak: thousands of seeded maps of touching, collinear and overlapping obstacles.

Runs the generator and the checks of ``tests/test_robust_planner.py`` on many more maps than
the test suite does, with clearances 0, 0.5 and 2 m in turn, and prints per planner: valid
routes, ``NoRouteError``, NFS fallbacks (with their reasons tallied), invalid routes, hung or
crashed queries, and the slowest query with the map seed and endpoints that reproduce it.

    python benchmarks/planner_soak.py --maps 5000     # a few minutes
    python benchmarks/planner_soak.py --maps 200      # a quick look

Exits 1 if any route was invalid, any query hung or raised something other than
``NoRouteError``, or the planners disagreed on whether a route exists; 0 otherwise.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from machine import describe as describe_machine
from planning_checks import assert_route_valid
from test_robust_planner import (
    CLEARANCES_M,
    CORNER_SLACK_M,
    PLANNERS,
    QUERY_GUARD_S,
    Outcome,
    QueryHung,
    describe,
    random_obstacle_map,
    random_queries,
    run_query,
)

from rover_nfs import NoRouteError, prepare

#: How many problems of each kind to print in full (each with its reproducer).
SHOW_PROBLEMS = 10


def reason_kind(reason: str) -> str:
    """A fallback reason with its coordinates and obstacle names blanked, for tallying."""
    reason = re.sub(r"\([^()]*\)", "(...)", reason)
    reason = re.sub(r"'[^']*'", "'...'", reason)
    return re.sub(r"\d+", "N", reason)


@dataclass
class Tally:
    """The counts for one planner."""

    valid: int = 0
    no_route: int = 0
    invalid: int = 0
    hung: int = 0
    crashed: int = 0
    fallbacks: Counter[str] = field(default_factory=Counter)
    slowest_s: float = 0.0
    slowest_what: str = ""


def soak(n_maps: int, queries_per_map: int, first_seed: int) -> int:
    tallies = {p: Tally() for p in PLANNERS}
    problems: list[str] = []
    disagreements = length_order = boundary_left_nothing = queries = 0
    began = time.perf_counter()
    for seed in range(first_seed, first_seed + n_maps):
        map_ = random_obstacle_map(seed)
        clearance_m = CLEARANCES_M[seed % len(CLEARANCES_M)]
        try:
            prepared = prepare(map_, clearance_m)
        except NoRouteError:
            boundary_left_nothing += 1
            continue
        for start, goal in random_queries(seed, queries_per_map):
            queries += 1
            what = describe(seed, clearance_m, start, goal)
            outcomes: dict[str, Outcome] = {}
            for planner in PLANNERS:
                tally = tallies[planner]
                try:
                    outcome = run_query(prepared, start, goal, planner, what)
                except QueryHung as hung:
                    tally.hung += 1
                    problems.append(f"HUNG {hung}")
                    continue
                except Exception as error:  # anything but NoRouteError is a bug
                    tally.crashed += 1
                    problems.append(f"CRASH {planner}: {type(error).__name__}: {error}: {what}")
                    continue
                outcomes[planner] = outcome
                if outcome.seconds > tally.slowest_s:
                    tally.slowest_s, tally.slowest_what = outcome.seconds, what
                if outcome.route_points is None:
                    tally.no_route += 1
                    continue
                try:
                    assert_route_valid(map_, outcome.route_points, clearance_m)
                    assert outcome.route_points[0] == start
                    assert outcome.route_points[-1] == goal
                except AssertionError as error:
                    tally.invalid += 1
                    problems.append(f"INVALID {planner}: {error}: {what}")
                    continue
                tally.valid += 1
                if outcome.fallback_reason is not None:
                    tally.fallbacks[reason_kind(outcome.fallback_reason)] += 1
            if len(outcomes) == len(PLANNERS):
                found = {p for p, o in outcomes.items() if o.route_points is not None}
                if found not in (set(), set(PLANNERS)):
                    disagreements += 1
                    problems.append(f"DISAGREE routes from {sorted(found)} only: {what}")
                elif found:
                    exact, nfs, paper = (outcomes[p].length_m for p in ("exact", "nfs",
                                                                        "nfs-paper"))
                    if not (exact <= nfs + CORNER_SLACK_M and exact <= paper + CORNER_SLACK_M
                            and nfs <= paper * (1 + 1e-9) + CORNER_SLACK_M):
                        length_order += 1
                        problems.append(f"LENGTH exact {exact:.6f} nfs {nfs:.6f} paper "
                                        f"{paper:.6f}: {what}")
    elapsed_s = time.perf_counter() - began

    print(describe_machine())
    print(f"{n_maps} maps (seeds {first_seed}..{first_seed + n_maps - 1}), {queries} queries "
          f"x {len(PLANNERS)} planners, clearances {', '.join(f'{c:g}' for c in CLEARANCES_M)} m, "
          f"guard {QUERY_GUARD_S:g} s per query; {elapsed_s:.0f} s")
    if boundary_left_nothing:
        print(f"maps whose boundary the clearance left empty (NoRouteError at prepare): "
              f"{boundary_left_nothing}")
    print(f"{'planner':<10} {'valid':>7} {'NoRoute':>8} {'fallback':>8} {'invalid':>7} "
          f"{'hung':>5} {'crashed':>7} {'slowest ms':>10}")
    for planner, t in tallies.items():
        print(f"{planner:<10} {t.valid:>7} {t.no_route:>8} {sum(t.fallbacks.values()):>8} "
              f"{t.invalid:>7} {t.hung:>5} {t.crashed:>7} {t.slowest_s * 1e3:>10.1f}")
    for planner, t in tallies.items():
        print(f"slowest {planner}: {t.slowest_s * 1e3:.1f} ms: {t.slowest_what}")
    for planner in ("nfs", "nfs-paper"):
        if tallies[planner].fallbacks:
            print(f"{planner} fell back to exact because:")
            for kind, count in tallies[planner].fallbacks.most_common():
                print(f"  {count:>6}  {kind}")
    print(f"planners disagreeing on whether a route exists: {disagreements}")
    print(f"queries breaking exact <= nfs <= nfs-paper: {length_order}")
    by_kind = Counter(p.split(" ", 1)[0] for p in problems)
    for kind in by_kind:
        shown = [p for p in problems if p.startswith(kind)][:SHOW_PROBLEMS]
        print(f"{kind}: {by_kind[kind]} (first {len(shown)}):")
        for line in shown:
            print(f"  {line}")
    bad = sum(t.invalid + t.hung + t.crashed for t in tallies.values()) + disagreements
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", type=int, default=5000, help="number of maps (default 5000)")
    parser.add_argument("--queries", type=int, default=3,
                        help="start/goal pairs per map (default 3)")
    parser.add_argument("--first-seed", type=int, default=0,
                        help="seed of the first map (default 0)")
    args = parser.parse_args()
    return soak(args.maps, args.queries, args.first_seed)


if __name__ == "__main__":
    sys.exit(main())
