"""The paper's Table I for this implementation: NFS against grid BFS and ACO, paper-like maps.

Each map is a 500 m square field with a few spaced rectangles (``random_field``, seeded),
start and goal far apart (at least 400 m, with at least two obstacles on the straight line
between them, as in the paper's figures). For each map it prints the actual distance (the
exact planner) and, for each method, the measured distance, the error (measured minus actual,
metres) and the computing time, then the RMS error per method, as in the paper's Table I.

- NFS: ``nfs-paper`` (the paper's procedure) and ``nfs`` (with this project's improvements),
  on the map prepared once (preparation time printed separately).
- BFS: ``pathfinding.BreadthFirstFinder`` (the PyPI package ``pathfinding``) on a ``Grid``
  rasterised from the obstacles inflated by the clearance (see ``gridmap.py``), 8-connected
  with diagonal moves only between two free cells; start and goal snapped to their cells; the
  length runs from the start through the cell centres to the goal.
- ACO: ``benchmarks/aco.py`` on the same grid, seeded with the map's seed.

Also printed, to tell the grid's quantisation from a search's shortfall: the shortest
8-connected grid path (``pathfinding.AStarFinder``, octile heuristic) and 4-connected BFS.
Every route is checked for validity (clearance, boundary) with shapely.

    pip install -e '.[bench]'
    python benchmarks/paper_table.py            # 6 maps, 1 m cells (under a minute)
    python benchmarks/paper_table.py --quick    # 2 maps, 2 m cells
    python benchmarks/paper_table.py --maps 10 --cell 0.5
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from aco import AcoParams, aco_path
from checks import path_length, route_problem
from gridmap import Cell, OccupancyGrid, grid_path_points, rasterise
from machine import describe
from shapely.geometry import LineString
from shapely.strtree import STRtree

from rover_nfs import plan, prepare
from rover_nfs.geometry import inflate
from rover_nfs.maps.model import Map
from rover_nfs.planning.scene import PreparedMap
from rover_nfs.testing import random_endpoints, random_field

XY = tuple[float, float]

CLEARANCE_M = 1.0
FIELD_M = 500.0
RECTANGLES = 8
SIZE_RANGE_M = (30.0, 90.0)
SPACING_M = 10.0
MIN_START_GOAL_M = 400.0
MIN_IN_THE_WAY = 2
METHODS = ("ACO", "BFS", "NFS (nfs-paper)", "NFS (nfs)")
GRID_OPTIMUM = "grid optimum"
BFS4 = "BFS 4-connected"
#: The paper's Table I, for comparison: RMS error in metres.
PAPER_RMS = {"ACO": 4.8957, "BFS": 98.2588, "NFS (nfs-paper)": 0.8563}


@dataclass
class Outcome:
    """One method on one map."""

    length_m: float
    time_s: float
    problem: str = ""
    note: str = ""


@dataclass
class MapRun:
    """One map: its description, actual distance, preparation times and each method's result."""

    seed: int
    start: XY
    goal: XY
    actual_m: float
    prep_s: dict[str, float] = field(default_factory=dict)
    outcomes: dict[str, Outcome] = field(default_factory=dict)
    #: Not in Table I, to explain it: the shortest 8-connected grid path, and 4-connected BFS.
    extra: dict[str, Outcome] = field(default_factory=dict)


def paper_map(seed: int) -> Map:
    """A 500 m field of RECTANGLES spaced rectangles (``random_field`` sizes its field from the
    density, so the density is chosen to give FIELD_M)."""
    mean_side = sum(SIZE_RANGE_M) / 2.0
    density = RECTANGLES * mean_side**2 / FIELD_M**2
    return random_field(
        RECTANGLES, seed=seed, size_range_m=SIZE_RANGE_M, spacing_m=SPACING_M, density=density
    )


def far_endpoints(map_: Map, seed: int, margin_m: float) -> tuple[XY, XY]:
    """The first seeded random start/goal pair at least MIN_START_GOAL_M apart with at least
    MIN_IN_THE_WAY inflated obstacles on the straight line between them."""
    grown = STRtree([inflate(o.polygon, CLEARANCE_M) for o in map_.obstacles])
    for start, goal in random_endpoints(map_, 500, seed=seed, clearance_m=margin_m):
        in_the_way = len(grown.query(LineString([start, goal]), predicate="intersects"))
        if math.dist(start, goal) >= MIN_START_GOAL_M and in_the_way >= MIN_IN_THE_WAY:
            return start, goal
    raise ValueError(f"no start/goal pair {MIN_START_GOAL_M:g} m apart (seed {seed})")


def nfs_points(prepared: PreparedMap, start: XY, goal: XY, planner: str) -> list[XY]:
    return list(plan(prepared, start, goal, planner=planner).points)


def timed(fn: Callable[[], list[XY]]) -> tuple[list[XY], float]:
    t0 = time.perf_counter()
    points = fn()
    return points, time.perf_counter() - t0


def snap(grid: OccupancyGrid, p: XY) -> Cell:
    cell = grid.cell_of(p)
    if not grid.free[cell]:
        raise ValueError(f"the cell of {p} is not free at {grid.cell_m:g} m")
    return cell


def run_bfs(
    grid: OccupancyGrid, start: XY, goal: XY, *, diagonal: bool = True
) -> tuple[list[XY], float, float]:
    """BFS path (start, cell centres, goal), Grid build time and search time; 8-connected
    (diagonal only between two free cells), or 4-connected with ``diagonal=False``."""
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.finder.breadth_first import BreadthFirstFinder

    t0 = time.perf_counter()
    pf_grid = Grid(matrix=grid.free.astype(int))
    build_s = time.perf_counter() - t0
    (sr, sc), (gr, gc) = snap(grid, start), snap(grid, goal)
    moves = DiagonalMovement.only_when_no_obstacle if diagonal else DiagonalMovement.never
    finder = BreadthFirstFinder(diagonal_movement=moves)
    t0 = time.perf_counter()
    nodes, _runs = finder.find_path(pf_grid.node(sc, sr), pf_grid.node(gc, gr), pf_grid)
    search_s = time.perf_counter() - t0
    cells = [(node.y, node.x) for node in nodes]
    return (grid_path_points(grid, start, goal, cells) if cells else []), build_s, search_s


def grid_optimum(grid: OccupancyGrid, start: XY, goal: XY) -> list[XY]:
    """The shortest 8-connected grid path (``pathfinding.AStarFinder``, octile heuristic): what
    the grid itself allows, to tell the grid's quantisation from a search's shortfall."""
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.core.heuristic import octile
    from pathfinding.finder.a_star import AStarFinder

    pf_grid = Grid(matrix=grid.free.astype(int))
    (sr, sc), (gr, gc) = snap(grid, start), snap(grid, goal)
    finder = AStarFinder(heuristic=octile,
                         diagonal_movement=DiagonalMovement.only_when_no_obstacle)
    nodes, _runs = finder.find_path(pf_grid.node(sc, sr), pf_grid.node(gc, gr), pf_grid)
    return grid_path_points(grid, start, goal, [(node.y, node.x) for node in nodes])


def run_aco(
    grid: OccupancyGrid, start: XY, goal: XY, params: AcoParams, seed: int
) -> tuple[list[XY], str]:
    result = aco_path(grid, snap(grid, start), snap(grid, goal), params, seed=seed)
    note = f"{result.arrived}/{result.walked} ants arrived"
    return grid_path_points(grid, start, goal, result.cells), note


def run_map(seed: int, cell_m: float, params: AcoParams) -> MapRun:
    map_ = paper_map(seed)
    start, goal = far_endpoints(map_, seed, CLEARANCE_M + cell_m * math.sqrt(2.0) + 0.01)
    t0 = time.perf_counter()
    prepared = prepare(map_, CLEARANCE_M)
    for scene in (prepared.nfs_scene, prepared.exact_scene):
        _ = scene.corner_table
    prep_s = time.perf_counter() - t0
    actual = plan(prepared, start, goal, planner="exact")
    run = MapRun(seed, start, goal, actual.length_m, prep_s={"prepare": prep_s})
    for name, planner in (("NFS (nfs-paper)", "nfs-paper"), ("NFS (nfs)", "nfs")):
        points, took = timed(partial(nfs_points, prepared, start, goal, planner))
        run.outcomes[name] = Outcome(path_length(points), took,
                                     check(map_, prepared, start, goal, points))
    t0 = time.perf_counter()
    grid = rasterise(map_, CLEARANCE_M, cell_m)
    run.prep_s["rasterise"] = time.perf_counter() - t0
    points, build_s, search_s = run_bfs(grid, start, goal)
    run.prep_s["BFS Grid"] = build_s
    run.outcomes["BFS"] = Outcome(path_length(points), search_s,
                                  check(map_, prepared, start, goal, points))
    t0 = time.perf_counter()
    points, note = run_aco(grid, start, goal, params, seed)
    run.outcomes["ACO"] = Outcome(path_length(points), time.perf_counter() - t0,
                                  check(map_, prepared, start, goal, points), note)
    points, took = timed(lambda: grid_optimum(grid, start, goal))
    run.extra[GRID_OPTIMUM] = Outcome(path_length(points), took,
                                      check(map_, prepared, start, goal, points))
    points, _build_s, search_s = run_bfs(grid, start, goal, diagonal=False)
    run.extra[BFS4] = Outcome(path_length(points), search_s,
                              check(map_, prepared, start, goal, points))
    return run


def check(map_: Map, prepared: PreparedMap, start: XY, goal: XY, points: list[XY]) -> str:
    return route_problem(map_, prepared.boundary, CLEARANCE_M, start, goal, points)


def rms(values: list[float]) -> float:
    return math.sqrt(sum(v * v for v in values) / len(values))


def print_table(runs: list[MapRun]) -> dict[str, float]:
    """The Table I layout; returns the RMS error per method."""
    group = f"{'measured m':>10} {'error m':>8} {'time s':>9}"
    print(f"{'':>3} {'':>9}  " + "  ".join(f"{m:^29}" for m in METHODS))
    print(f"{'No':>3} {'actual m':>9}  " + "  ".join(group for _ in METHODS))
    for i, run in enumerate(runs, 1):
        cells = []
        for method in METHODS:
            o = run.outcomes[method]
            cells.append(f"{o.length_m:10.4f} {o.length_m - run.actual_m:8.4f} {o.time_s:9.6f}")
        print(f"{i:>3} {run.actual_m:9.4f}  " + "  ".join(cells))
    errors = {m: rms([r.outcomes[m].length_m - r.actual_m for r in runs]) for m in METHODS}
    print(f"{'RMS':>3} {'-':>9}  " + "  ".join(
        f"{'-':>10} {errors[m]:8.4f} {'-':>9}" for m in METHODS
    ))
    return errors


def print_details(runs: list[MapRun]) -> int:
    """Maps, preparation times, ACO arrivals and validity; returns the count of bad routes."""
    bad = 0
    for i, run in enumerate(runs, 1):
        prep = ", ".join(f"{k} {v:.3f} s" for k, v in run.prep_s.items())
        aco = run.outcomes["ACO"].note
        best, bfs4 = run.extra[GRID_OPTIMUM].length_m, run.extra[BFS4].length_m
        print(f"  {i}: seed {run.seed}, start ({run.start[0]:.1f}, {run.start[1]:.1f}), goal "
              f"({run.goal[0]:.1f}, {run.goal[1]:.1f}), {math.dist(run.start, run.goal):.1f} m "
              f"apart; preparation: {prep}; ACO: {aco}; shortest grid path "
              f"{best:.4f} m (error {best - run.actual_m:.4f}); 4-connected BFS "
              f"{bfs4:.4f} m (error {bfs4 - run.actual_m:.4f})")
        for method, o in (*run.outcomes.items(), *run.extra.items()):
            if o.problem:
                bad += 1
                print(f"     INVALID {method}: {o.problem}")
    return bad


def print_comparison(errors: dict[str, float], runs: list[MapRun]) -> None:
    print("compared with the paper's Table I (RMS error, m):")
    for method in METHODS:
        paper = PAPER_RMS.get(method)
        ref = f"paper {paper:.4f}" if paper is not None else "not in the paper"
        worst = max(r.outcomes[method].length_m - r.actual_m for r in runs)
        mean_t = sum(r.outcomes[method].time_s for r in runs) / len(runs)
        print(f"  {method:<16} here {errors[method]:9.4f} ({ref}); worst error {worst:.4f} m; "
              f"mean time {mean_t:.6f} s")
    grid_rms = rms([r.extra[GRID_OPTIMUM].length_m - r.actual_m for r in runs])
    print(f"  {GRID_OPTIMUM:<16} here {grid_rms:9.4f} (the shortest 8-connected path, A*: the "
          "floor for BFS and ACO on this grid)")
    bfs4_rms = rms([r.extra[BFS4].length_m - r.actual_m for r in runs])
    print(f"  {BFS4:<16} here {bfs4_rms:9.4f} (the same BFS without diagonal moves)")
    target = errors["NFS (nfs-paper)"] < PAPER_RMS["NFS (nfs-paper)"]
    print(f"  target NFS RMS below the paper's {PAPER_RMS['NFS (nfs-paper)']}: "
          f"{'PASS' if target else 'FAIL'} (nfs-paper {errors['NFS (nfs-paper)']:.4f}, "
          f"nfs {errors['NFS (nfs)']:.4f})")


def run(maps: int, cell_m: float, params: AcoParams) -> int:
    print(describe())
    print(f"maps: {maps} seeded fields of {FIELD_M:g} m, {RECTANGLES} rectangles "
          f"{SIZE_RANGE_M[0]:g}-{SIZE_RANGE_M[1]:g} m, >= {SPACING_M:g} m apart; start and goal "
          f">= {MIN_START_GOAL_M:g} m apart; clearance {CLEARANCE_M:g} m")
    print(f"grid: {cell_m:g} m cells, a cell blocked when its square touches an inflated obstacle "
          "or leaves the shrunk boundary; 8-connected, diagonal only between two free cells")
    print(f"ACO: {params.describe()}")
    print("actual = exact planner; error = measured - actual; time = one query, map prepared "
          "(NFS: prepare(); BFS: Grid build; both listed below)")
    runs = [run_map(seed, cell_m, params) for seed in range(maps)]
    errors = print_table(runs)
    bad = print_details(runs)
    if not bad:
        print("every route valid (no leg within the clearance of an obstacle, all inside the "
              "boundary)")
    print_comparison(errors, runs)
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 maps on 2 m cells")
    parser.add_argument("--maps", type=int, default=None, help="number of maps (default 6)")
    parser.add_argument("--cell", type=float, default=None, help="grid cell size, m (default 1)")
    args = parser.parse_args(argv)
    maps = args.maps or (2 if args.quick else 6)
    cell_m = args.cell or (2.0 if args.quick else 1.0)
    return run(maps, cell_m, AcoParams())


if __name__ == "__main__":
    sys.exit(main())
