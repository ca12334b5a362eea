"""This project's planners against the peers extremitypathfinder and pyvisgraph.

On seeded random maps of spaced, rotated rectangles (``random_field``, seed 0; 10, 25, 100, 400
and 1000 obstacles; clearance 1 m) it measures for each planner, in one run: preparation time,
query time (median over the same queries: the map's own start and goal plus random pairs at
least half the field apart) and path length. Every path is checked with shapely (no leg within
the clearance of an obstacle as given, every leg inside the boundary shrunk by the clearance),
and the exact lengths of ``exact`` and extremitypathfinder must agree to 1e-9 relative.

The peers get the very obstacles the exact planner searches: the node polygons of
``prepared.exact_scene`` (inflated by the clearance plus NODE_OFFSET_M) and, for
extremitypathfinder, the shrunk boundary; so every planner bends at the same corner points.
pyvisgraph takes no boundary. Each peer runs in a child process with a time limit per size; a
size whose time, estimated from the two sizes before it, would pass the limit is skipped and
shown as such.

    pip install -e '.[bench]'
    python benchmarks/planners.py            # the full table (2 to 4 minutes)
    python benchmarks/planners.py --quick    # peers limited to 15 s a size (under a minute)
    python benchmarks/planners.py --plot FILE --profile
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import multiprocessing as mp
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from multiprocessing.connection import Connection
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from checks import path_length, route_problem
from machine import describe

from rover_nfs import plan, prepare
from rover_nfs.geometry import ring_vertices
from rover_nfs.maps.model import Map
from rover_nfs.planning.scene import PreparedMap
from rover_nfs.testing import random_endpoints, random_field

XY = tuple[float, float]
Pairs = list[tuple[XY, XY]]

CLEARANCE_M = 1.0
SEED = 0
SIZES = (10, 25, 100, 400, 1000)
QUERIES = 9  # the map's own start and goal, and 8 random pairs
OURS = ("nfs", "nfs-paper", "exact")
PEERS = ("extremitypathfinder", "pyvisgraph")
TARGET_SIZE = 400
LENGTH_RTOL = 1e-9
DEFAULT_PLOT = Path(__file__).resolve().parent / "query_time.png"


@dataclass
class Measured:
    """One planner on one map: preparation time, per-query times and paths, or why skipped."""

    planner: str
    n: int
    prep_s: float = math.nan
    query_s: list[float] = field(default_factory=list)
    paths: list[list[XY]] = field(default_factory=list)
    skipped: str = ""
    invalid: list[str] = field(default_factory=list)

    @property
    def query_med_s(self) -> float:
        return statistics.median(self.query_s) if self.query_s else math.nan

    @property
    def total_s(self) -> float:
        """Preparation plus one (median) query."""
        return self.prep_s + self.query_med_s

    @property
    def lengths(self) -> list[float]:
        return [path_length(p) for p in self.paths]


def field_map(n: int) -> Map:
    return random_field(n, seed=SEED)


def query_pairs(map_: Map) -> Pairs:
    assert map_.start is not None and map_.goal is not None
    more = random_endpoints(map_, QUERIES - 1, seed=SEED, clearance_m=CLEARANCE_M)
    return [(map_.start, map_.goal), *more]


def prepare_fully(map_: Map) -> PreparedMap:
    """``prepare`` plus what the planners would otherwise build lazily on their first query:
    both views and their corner tables (so query times are queries only)."""
    prepared = prepare(map_, CLEARANCE_M)
    for scene in (prepared.nfs_scene, prepared.exact_scene):
        _ = scene.corner_table
    return prepared


def peer_input(prepared: PreparedMap) -> tuple[list[XY], list[list[XY]]]:
    """The exact planner's node polygons as holes (clockwise, as extremitypathfinder wants
    them) and the shrunk boundary (counter-clockwise)."""
    scene = prepared.exact_scene
    assert scene.boundary is not None
    boundary = [(float(x), float(y)) for x, y in ring_vertices(scene.boundary)]
    holes = [[(float(x), float(y)) for x, y in o.ring[::-1]] for o in scene.obstacles]
    return boundary, holes


# --- the peers, each run in a child process ------------------------------------------------


def run_extremitypathfinder(
    boundary: list[XY], holes: list[list[XY]], pairs: Pairs
) -> tuple[float, list[float], list[list[XY]]]:
    from extremitypathfinder import PolygonEnvironment

    t0 = time.perf_counter()
    env = PolygonEnvironment()
    env.store(boundary, holes)  # 2.7 prepares the visibility graph inside store()
    if not env.prepared:
        env.prepare()
    prep_s = time.perf_counter() - t0
    times, paths = [], []
    for start, goal in pairs:
        t0 = time.perf_counter()
        path, _length = env.find_shortest_path(start, goal)
        times.append(time.perf_counter() - t0)
        paths.append([(float(x), float(y)) for x, y in path])
    return prep_s, times, paths


def run_pyvisgraph(
    _boundary: list[XY], holes: list[list[XY]], pairs: Pairs
) -> tuple[float, list[float], list[list[XY]]]:
    import pyvisgraph as vg

    polygons = [[vg.Point(x, y) for x, y in hole] for hole in holes]
    t0 = time.perf_counter()
    graph = vg.VisGraph()
    graph.build(polygons, workers=1, status=False)
    prep_s = time.perf_counter() - t0
    times, paths = [], []
    for start, goal in pairs:
        t0 = time.perf_counter()
        path = graph.shortest_path(vg.Point(*start), vg.Point(*goal))
        times.append(time.perf_counter() - t0)
        paths.append([(p.x, p.y) for p in path])
    return prep_s, times, paths


PEER_RUNNERS: dict[str, Callable[..., tuple[float, list[float], list[list[XY]]]]] = {
    "extremitypathfinder": run_extremitypathfinder,
    "pyvisgraph": run_pyvisgraph,
}


def _peer_child(peer: str, n: int, conn: Connection) -> None:
    map_ = field_map(n)
    boundary, holes = peer_input(prepare(map_, CLEARANCE_M))
    conn.send(PEER_RUNNERS[peer](boundary, holes, query_pairs(map_)))
    conn.close()


def peer_installed(peer: str) -> bool:
    try:
        metadata.version(peer)
    except metadata.PackageNotFoundError:
        return False
    return True


def measure_peer(peer: str, n: int, limit_s: float) -> Measured:
    """Run ``peer`` on the map of ``n`` obstacles in a child process, stopped at ``limit_s``."""
    forks = "fork" in mp.get_all_start_methods()
    ctx = mp.get_context("fork") if forks else mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    process = ctx.Process(target=_peer_child, args=(peer, n, child), daemon=True)
    process.start()
    child.close()
    result = None
    timed_out = not parent.poll(limit_s)
    if not timed_out:
        try:
            result = parent.recv()
        except EOFError:
            result = None
    if timed_out:
        process.terminate()
    process.join()
    if result is None:
        reason = (
            f"stopped at the {limit_s:g} s limit"
            if timed_out
            else f"failed (exit code {process.exitcode})"
        )
        return Measured(peer, n, skipped=reason)
    prep_s, times, paths = result
    return Measured(peer, n, prep_s=prep_s, query_s=times, paths=paths)


def estimate_s(history: list[Measured], n: int) -> float | None:
    """Preparation plus queries at ``n``, by a power law through the two sizes before."""
    done = [m for m in history if not m.skipped]
    if len(done) < 2:
        return None
    a, b = done[-2], done[-1]
    ta, tb = a.prep_s + sum(a.query_s), b.prep_s + sum(b.query_s)
    exponent = max(1.0, math.log(tb / ta) / math.log(b.n / a.n))
    return tb * (n / b.n) ** exponent


# --- this project's planners ---------------------------------------------------------------


def measure_ours(n: int) -> tuple[Map, PreparedMap, list[Measured]]:
    map_ = field_map(n)
    t0 = time.perf_counter()
    prepared = prepare_fully(map_)
    prep_s = time.perf_counter() - t0
    pairs = query_pairs(map_)
    results = []
    for planner in OURS:
        m = Measured(planner, n, prep_s=prep_s)
        for start, goal in pairs:
            t0 = time.perf_counter()
            route = plan(prepared, start, goal, planner=planner)
            m.query_s.append(time.perf_counter() - t0)
            m.paths.append(list(route.points))
        results.append(m)
    return map_, prepared, results


# --- checks -------------------------------------------------------------------------------


def check(map_: Map, prepared: PreparedMap, pairs: Pairs, m: Measured) -> None:
    for (start, goal), path in zip(pairs, m.paths, strict=True):
        problem = route_problem(map_, prepared.boundary, CLEARANCE_M, start, goal, path)
        if problem:
            m.invalid.append(problem)


def length_disagreements(a: Measured, b: Measured) -> int:
    """How many queries' lengths differ by more than LENGTH_RTOL (relative)."""
    return sum(
        abs(la - lb) > LENGTH_RTOL * lb for la, lb in zip(a.lengths, b.lengths, strict=True)
    )


# --- output -------------------------------------------------------------------------------


def fmt(value: float, spec: str) -> str:
    return "-" if not math.isfinite(value) else format(value, spec)


HEADER = (
    f"{'obst':>5} {'planner':<20} {'prep s':>9} {'query ms':>10} {'length m':>10} {'valid':>5} "
    f"{'q/nfs q':>8} {'q/exact q':>9} {'(p+q)/nfs q':>11} {'(p+q)/exact(p+q)':>16}"
)


def row(m: Measured, ours: dict[str, Measured]) -> str:
    if m.skipped:
        return f"{m.n:>5} {m.planner:<20} skipped: {m.skipped}"
    nfs, exact = ours["nfs"], ours["exact"]
    ratios = ""
    if m.planner in PEERS:
        ratios = (
            f" {m.query_med_s / nfs.query_med_s:8.1f} {m.query_med_s / exact.query_med_s:9.1f}"
            f" {m.total_s / nfs.query_med_s:11.0f} {m.total_s / exact.total_s:16.1f}"
        )
    valid = "yes" if not m.invalid else f"NO:{len(m.invalid)}"
    return (
        f"{m.n:>5} {m.planner:<20} {fmt(m.prep_s, '9.3f')} {fmt(m.query_med_s * 1e3, '10.2f')} "
        f"{fmt(m.lengths[0], '10.3f')} {valid:>5}{ratios}"
    )


def verdict(ok: bool | None) -> str:
    return "NOT MEASURED" if ok is None else "PASS" if ok else "FAIL"


def targets(by_size: dict[int, dict[str, Measured]]) -> list[tuple[str, bool | None, str]]:
    """The issue's targets at TARGET_SIZE obstacles: (text, passed or None, figures)."""
    row_ = by_size.get(TARGET_SIZE, {})
    nfs, exact, epf = row_.get("nfs"), row_.get("exact"), row_.get("extremitypathfinder")
    if nfs is None or exact is None or epf is None or epf.skipped:
        why = "extremitypathfinder not run at this size"
        return [(t, None, why) for t in (
            f"nfs query >= 1000x faster than extremitypathfinder prep+query ({TARGET_SIZE})",
            f"nfs query >= 10x faster than extremitypathfinder query ({TARGET_SIZE})",
            f"exact >= 20x faster than extremitypathfinder, prep+query ({TARGET_SIZE})",
            f"exact lengths equal to extremitypathfinder's, 1e-9 relative ({TARGET_SIZE})",
        )]
    r1 = epf.total_s / nfs.query_med_s
    r2 = epf.query_med_s / nfs.query_med_s
    r3 = epf.total_s / exact.total_s
    bad = length_disagreements(exact, epf)
    worst = max(abs(a - b) / b for a, b in zip(exact.lengths, epf.lengths, strict=True))
    return [
        (f"nfs query >= 1000x faster than extremitypathfinder prep+query ({TARGET_SIZE})",
         r1 >= 1000, f"{r1:.0f}x ({epf.total_s:.2f} s / {nfs.query_med_s * 1e3:.2f} ms)"),
        (f"nfs query >= 10x faster than extremitypathfinder query ({TARGET_SIZE})",
         r2 >= 10, f"{r2:.1f}x ({epf.query_med_s * 1e3:.1f} ms / {nfs.query_med_s * 1e3:.2f} ms)"),
        (f"exact >= 20x faster than extremitypathfinder, prep+query ({TARGET_SIZE})",
         r3 >= 20, f"{r3:.0f}x ({epf.total_s:.2f} s / {exact.total_s * 1e3:.1f} ms)"),
        (f"exact lengths equal to extremitypathfinder's, 1e-9 relative ({TARGET_SIZE})",
         bad == 0, f"{len(exact.lengths) - bad}/{len(exact.lengths)} queries equal, "
         f"worst relative difference {worst:.1e}"),
    ]


def profile_ours(n: int, planner: str, top: int = 14) -> str:
    """cProfile of ``planner``'s queries on the map of ``n`` obstacles (prepared beforehand)."""
    map_ = field_map(n)
    prepared = prepare_fully(map_)
    pairs = query_pairs(map_)
    profiler = cProfile.Profile()
    profiler.enable()
    for start, goal in pairs:
        plan(prepared, start, goal, planner=planner)
    profiler.disable()
    out = io.StringIO()
    stats = pstats.Stats(profiler, stream=out)
    stats.sort_stats("tottime").print_stats(top)
    lines = [ln for ln in out.getvalue().splitlines() if ln.strip()]
    table = next(i for i, ln in enumerate(lines) if "ncalls" in ln)
    return "\n".join([lines[0], *lines[table:]])


def plot(by_size: dict[int, dict[str, Measured]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for planner in (*OURS, *PEERS):
        points = [
            (n, row_[planner].query_med_s * 1e3)
            for n, row_ in sorted(by_size.items())
            if planner in row_ and not row_[planner].skipped
        ]
        skipped = [str(n) for n, row_ in sorted(by_size.items())
                   if planner in row_ and row_[planner].skipped]
        label = f"{planner} (skipped at {', '.join(skipped)})" if skipped else planner
        if points:
            xs, ys = zip(*points, strict=True)
            ax.plot(xs, ys, marker="o", label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("obstacles")
    ax.set_ylabel("median query time (ms), map prepared")
    ax.set_title(f"Query time, random fields (seed {SEED}), clearance {CLEARANCE_M:g} m")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# --- the run ------------------------------------------------------------------------------


def measure_size(
    n: int, limit_s: float, history: dict[str, list[Measured]]
) -> dict[str, Measured]:
    map_, prepared, ours = measure_ours(n)
    by_planner = {m.planner: m for m in ours}
    for peer in PEERS:
        guess = estimate_s(history[peer], n)
        if not peer_installed(peer):
            m = Measured(peer, n, skipped="not installed (pip install -e '.[bench]')")
        elif guess is not None and guess > limit_s:
            m = Measured(peer, n, skipped=f"estimated {guess:.0f} s > the {limit_s:g} s limit")
        else:
            m = measure_peer(peer, n, limit_s)
        history[peer].append(m)
        by_planner[peer] = m
    pairs = query_pairs(map_)
    for m in by_planner.values():
        if not m.skipped:
            check(map_, prepared, pairs, m)
    return by_planner


def report_lengths(by_size: dict[int, dict[str, Measured]]) -> int:
    """Print the length agreements; return how many exact disagreements there were."""
    failures = 0
    for n, row_ in sorted(by_size.items()):
        exact = row_["exact"]
        parts = []
        for other in ("extremitypathfinder", "pyvisgraph", "nfs", "nfs-paper"):
            m = row_[other]
            if m.skipped:
                continue
            bad = length_disagreements(m, exact)
            if other == "extremitypathfinder":
                failures += bad
            parts.append(f"{other} {len(exact.lengths) - bad}/{len(exact.lengths)}")
        print(f"  {n:>4} obstacles: length equal to exact (1e-9 rel.): {', '.join(parts)}")
    return failures


def run(limit_s: float, plot_path: Path, force_profile: bool) -> int:
    print(describe())
    versions = ", ".join(
        f"{p} {metadata.version(p)}" if peer_installed(p) else f"{p} not installed"
        for p in PEERS
    )
    print(f"peers: {versions}; each in a child process, limit {limit_s:g} s per size")
    print(
        f"maps: random_field(n, seed={SEED}), clearance {CLEARANCE_M:g} m, {QUERIES} queries per "
        "map (its own start/goal + random pairs); query = median; prep includes both views"
    )
    print("pyvisgraph has no boundary: it gets the obstacles only (its paths are still checked "
          "against the boundary)")
    print(HEADER)
    history: dict[str, list[Measured]] = {p: [] for p in PEERS}
    by_size: dict[int, dict[str, Measured]] = {}
    for n in SIZES:
        by_size[n] = measure_size(n, limit_s, history)
        ours = {p: by_size[n][p] for p in OURS}
        for planner in (*OURS, *PEERS):
            print(row(by_size[n][planner], ours), flush=True)
    print("ratios: q = median query, p+q = preparation plus median query; peer / ours")
    invalid = [(n, m.planner, m.invalid[0]) for n, r in by_size.items() for m in r.values()
               if m.invalid]
    for n, planner, problem in invalid:
        print(f"INVALID: {planner}, {n} obstacles: {problem}")
    if not invalid:
        print("every path valid (no leg within the clearance of an obstacle, all inside the "
              "boundary)")
    disagreements = report_lengths(by_size)
    print("targets:")
    results = targets(by_size)
    for text, ok, figures in results:
        print(f"  {verdict(ok):<12} {text}: {figures}")
    if force_profile or any(ok is False for _, ok, _ in results):
        for planner in ("nfs", "exact"):
            print(f"profile of {planner}, {QUERIES} queries at {TARGET_SIZE} obstacles "
                  "(by own time):")
            print(profile_ours(TARGET_SIZE, planner))
    plot(by_size, plot_path)
    print(f"plot: {plot_path}")
    return 1 if invalid or disagreements else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="peers limited to 15 s a size")
    parser.add_argument("--plot", type=Path, default=DEFAULT_PLOT, help="PNG of query times")
    parser.add_argument("--profile", action="store_true", help="always profile our planners")
    args = parser.parse_args(argv)
    return run(15.0 if args.quick else 240.0, args.plot, args.profile)


if __name__ == "__main__":
    sys.exit(main())
