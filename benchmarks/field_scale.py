"""One-shot planning at field scale: seeded orchards and random fields up to 10,000 obstacles.

Per case the map is written as local JSON and planned as a user would, each time in a new
process: ``rover-nfs plan MAP --json`` (nfs, then ``--planner exact``), with its wall time and
peak memory (the child's maximum resident set); each is the median of several runs, taking
turns with the floor's. Beside it, in the same run, the **floor** (``floor.py``): a new
process that reads the JSON, builds every obstacle with shapely, inflates them and merges the
touching ones (index pairs, a union per group) — what any planner must at least do — and
imports nothing else (json, numpy, shapely). In
this process the steps are timed apart: load, prepare (what ``plan`` builds for nfs; for
exact, its view in addition), and the query. Every route is checked with shapely (no leg
within the clearance of an obstacle as given, all inside the shrunk boundary), and nfs's
length is compared with exact's.

Orchards (``rover_nfs.testing.orchard``): rows 6 m apart, trees 4 m apart (12-gons of
0.4–1.1 m radius, 3% missing), two sheds; start in the south-west headland, goal in the middle
of the top alley. Random fields (``random_field``): spaced rotated rectangles, the map's own
start and goal. Clearance 1 m. Mixed-shape orchards: the 100×100 orchard (``--quick``: the
30×30) with 3% and with half of its trees written as ``rectangle``s (a tree's centre, sides
of its diameter and 0.7 of it, a random heading), the rest as polygons; their floor reads
the same obstacles written as polygons (``floor.py`` reads polygons only), and the one-shot
nfs of that polygon file is timed beside theirs. Formats: the same orchard written in each
geographic map format (GeoJSON, a QGroundControl ``.plan`` geofence, KML, a zipped
shapefile written with pyshp as QGIS exports one, without roles; placed at
``FORMAT_ORIGIN``), planned one-shot from that file against the floor reading that file
(``floor.py`` reads each format: decoding it and putting degrees into metres are work any
reader of it must do).

``--peer`` adds extremitypathfinder at 400 random obstacles (``pip install -e '.[bench]'``,
best in a venv of its own): its preparation plus query against this project's one-shot nfs
(load, prepare and query, as the issue that set the target measured it: 91 ms then, which no
new process reaches — Python with numpy and shapely takes longer to start —; the new process
is shown beside it), and its lengths against ``exact``'s on the nine queries of
``benchmarks/planners.py``.

Before timing, the package's bytecode is compiled (``compileall``), as installing it from a
wheel does: a new process then times planning, not compiling the source of every module it
imports (an editable install in an environment with ``PYTHONDONTWRITEBYTECODE`` set would
otherwise compile it again in every run).

    python benchmarks/field_scale.py                  # the full table and the plot
    python benchmarks/field_scale.py --quick          # small cases only
    python benchmarks/field_scale.py --only 100x100   # the 100×100 orchards only
    python benchmarks/field_scale.py --only kml       # the orchard as KML only
    python benchmarks/field_scale.py --only "as "     # the orchard in every map format
    python benchmarks/field_scale.py --peer --plot benchmarks/field_scale.png
"""

from __future__ import annotations

import argparse
import compileall
import dataclasses
import io
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from checks import route_problem
from machine import describe

import rover_nfs
from rover_nfs import plan, prepare
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.io import cyclic_gc_paused, load_map, save_map
from rover_nfs.maps.kml import parse_kml
from rover_nfs.maps.model import Map, Point
from rover_nfs.testing import orchard, random_field

CLEARANCE_M = 1.0
#: One-shot runs per case for nfs and the floor (the median is shown). Nine: with five, the
#: 100x100 orchard's ratio moved between 1.15x and 1.27x from run to run.
REPEATS = 9
#: One-shot runs of exact per case (the median is shown), each followed by one more floor run.
EXACT_REPEATS = 3
#: A one-shot exact run is stopped after this many seconds.
EXACT_LIMIT_S = 300.0
#: Random fields larger than this are planned with nfs only.
EXACT_MAX_RANDOM = 1000
TARGET_NFS_OVER_FLOOR = 1.5
TARGET_EXACT_OVER_FLOOR = 10.0
TARGET_PEAK_MB = 300.0
TARGET_PEER_SPEEDUP = 1000.0
NFS_TOLERANCE = 0.01
DEFAULT_PLOT = Path(__file__).resolve().parent / "field_scale.png"


@dataclass
class Case:
    name: str
    kind: str  # "orchard", "mixed" (an orchard with rectangles), "format" or "random"
    make: object  # () -> Map
    obstacles_wanted: int = 0
    #: The share of the trees written as rectangles (0: every obstacle a polygon).
    rectangles: float = 0.0
    #: The map format the case is written in (``None``: local JSON), for kind "format".
    fmt: str | None = None
    #: Of the KML case: how long fastkml and parse_kml take to read its file.
    readers: str = ""
    obstacles: int = 0
    load_s: float = 0.0
    prepare_nfs_s: float = 0.0
    prepare_exact_s: float = float("nan")
    query_nfs_s: float = 0.0
    query_exact_s: float = float("nan")
    floor_s: list[float] = field(default_factory=list)
    nfs_s: list[float] = field(default_factory=list)
    #: One-shot nfs of a mixed-shape orchard's obstacles all written as polygons.
    polygons_nfs_s: list[float] = field(default_factory=list)
    exact_s: float = float("nan")
    floor_mb: float = 0.0
    nfs_mb: float = 0.0
    exact_mb: float = float("nan")
    nfs_m: float = float("nan")
    exact_m: float = float("nan")
    problems: list[str] = field(default_factory=list)
    with_exact: bool = False


#: The floor (``floor.py``): a script that imports only what its work needs.
FLOOR_SCRIPT = Path(__file__).resolve().parent / "floor.py"


def floor_args(path: str) -> list[str]:
    return [sys.executable, str(FLOOR_SCRIPT), path, str(CLEARANCE_M)]


#: Runs each child and reports its peak memory. Not the rusage of a child of this process:
#: Linux counts in it the memory of this process at the fork, before the exec.
TIME_COMMAND = "/usr/bin/time"


def run_child(args: list[str], limit_s: float | None = None) -> tuple[float, float, str]:
    """Wall time (s), peak memory (MB) and standard output of ``args`` as a new process; NaNs
    and no output when stopped at ``limit_s``."""
    with tempfile.NamedTemporaryFile("r") as peak:
        t0 = time.perf_counter()
        try:
            done = subprocess.run([TIME_COMMAND, "-f", "%M", "-o", peak.name, *args],
                                  capture_output=True, text=True, timeout=limit_s)
        except subprocess.TimeoutExpired:
            return float("nan"), float("nan"), ""
        wall_s = time.perf_counter() - t0
        peak_kib = float(peak.read().split()[-1])
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited with {done.returncode}: {done.stderr}")
    return wall_s, peak_kib / 1024.0, done.stdout


def plan_args(path: str, planner: str, ends: tuple[Point, Point] | None = None) -> list[str]:
    """``rover-nfs plan PATH --json`` (with ``--start`` and ``--goal`` when given: a .plan
    geofence holds no goal)."""
    given = [] if ends is None else [f"--start={ends[0][0]!r},{ends[0][1]!r}",
                                     f"--goal={ends[1][0]!r},{ends[1][1]!r}"]
    return [sys.executable, "-m", "rover_nfs.cli.main", "plan", path, "--json",
            "--clearance", str(CLEARANCE_M), "--planner", planner, *given]


#: Where a map in local metres is put on the Earth to be written in a geographic format.
FORMAT_ORIGIN = GeoOrigin(-35.363261, 149.165230, 584.0)
#: The file extension each map format is written with.
FORMAT_EXTENSIONS = {"geojson": ".geojson", "qgc-plan": ".plan", "kml": ".kml",
                     "shapefile": ".zip"}
#: The .prj QGIS writes for WGS 84 (WKT1_ESRI).
WGS84_PRJ = ('GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,'
             '298.257223563]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]]')




def write_shapefile(map_: Map, path: Path) -> None:
    """``map_`` (which has an origin) as a zipped shapefile, as QGIS exports one, without
    roles: a layer of polygons (the boundary, named ``field``, then the obstacles; outer
    rings clockwise) with a NAME field, a layer of points named ``home`` and ``goal``, each
    with a WGS 84 ``.prj``; written with pyshp, the format's own library."""
    import shapefile as pyshp

    assert map_.origin is not None and map_.boundary is not None
    frame = LocalFrame(map_.origin)

    def lonlat(points: np.ndarray) -> list[list[float]]:
        lats, lons = frame.to_latlon(points[:, 0], points[:, 1])
        return np.column_stack([lons, lats]).tolist()

    layers = {}
    for layer, shape_type in (("orchard", pyshp.POLYGON), ("points", pyshp.POINT)):
        shp, shx, dbf = io.BytesIO(), io.BytesIO(), io.BytesIO()
        writer = pyshp.Writer(shp=shp, shx=shx, dbf=dbf, shapeType=shape_type)
        writer.field("NAME", "C", 40)
        if shape_type == pyshp.POLYGON:
            for name, polygon in [("field", map_.boundary),
                                  *((o.id, o.polygon) for o in map_.obstacles)]:
                writer.poly([lonlat(np.asarray(polygon.exterior.coords)[::-1])])  # clockwise
                writer.record(name)
        else:
            for name, point in (("home", map_.start), ("goal", map_.goal)):
                writer.point(*lonlat(np.array([point]))[0])
                writer.record(name)
        writer.close()
        layers[layer] = {".shp": shp.getvalue(), ".shx": shx.getvalue(),
                         ".dbf": dbf.getvalue(), ".prj": WGS84_PRJ.encode()}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for layer, files in layers.items():
            for ext, data in files.items():
                archive.writestr(f"{path.stem}/{layer}{ext}", data)


def kml_readers(path: Path) -> str:
    """How long fastkml (the KML library) and ``parse_kml`` take to read the KML at ``path``,
    once each in this process, the cyclic collector paused for both as ``load_map`` pauses
    it: why the map reader reads with lxml rather than fastkml."""
    import fastkml

    data = path.read_bytes()
    with cyclic_gc_paused():
        t0 = time.perf_counter()
        fastkml.kml.KML.from_string(data)
        t1 = time.perf_counter()
        parse_kml(data)
        t2 = time.perf_counter()
    return (f"reading the .kml ({len(data) / 1e6:.1f} MB): fastkml {fastkml.__version__} "
            f"{t1 - t0:.2f} s, parse_kml {t2 - t1:.2f} s")


def check_route(case: Case, map_: Map, planner: str, points: list[list[float]]) -> None:
    prepared = prepare(map_, CLEARANCE_M)
    assert map_.start is not None and map_.goal is not None
    problem = route_problem(map_, prepared.boundary, CLEARANCE_M, map_.start, map_.goal,
                            [(p[0], p[1]) for p in points])
    if problem:
        case.problems.append(f"{planner}: {problem}")


def write_rectangles(path: Path, share: float, polygons_path: Path) -> None:
    """Rewrite the local JSON map at ``path`` with ``share`` of its trees (``tree-*``, chosen
    at random, seeded) as rectangles: the tree's centre, sides of its diameter and 0.7 of it,
    a random heading. The same map, every obstacle a polygon, goes to ``polygons_path``."""
    data = json.loads(path.read_text(encoding="utf-8"))
    trees = [o for o in data["obstacles"] if o["id"].startswith("tree-")]
    rng = np.random.default_rng(0)
    for k in rng.choice(len(trees), size=math.ceil(share * len(trees)), replace=False):
        tree = trees[k]
        xs, ys = zip(*tree.pop("polygon"), strict=True)
        diameter_m = max(xs) - min(xs)
        tree["rectangle"] = {"center": [(max(xs) + min(xs)) / 2.0, (max(ys) + min(ys)) / 2.0],
                             "size": [diameter_m, 0.7 * diameter_m],
                             "heading_deg": float(rng.uniform(0.0, 180.0))}
    path.write_text(json.dumps(data), encoding="utf-8")
    save_map(load_map(path), polygons_path)


def measure(case: Case, folder: Path, with_exact: bool) -> None:
    map_ = case.make()  # type: ignore[operator]
    case.obstacles = len(map_.obstacles)
    case.with_exact = with_exact
    path = str(folder / f"{case.name}.json")
    save_map(map_, path)
    floor_path = path
    ends: tuple[Point, Point] | None = None
    if case.fmt is not None:
        # The same map in the case's format; the floor reads it as local JSON.
        assert map_.start is not None and map_.goal is not None
        ends = (map_.start, map_.goal)
        path = str(folder / f"{case.name}{FORMAT_EXTENSIONS[case.fmt]}")
        placed = dataclasses.replace(map_, origin=FORMAT_ORIGIN)
        if case.fmt == "shapefile":  # read, not written, by rover-nfs
            write_shapefile(placed, Path(path))
            # Its own start and goal, in the frame the file gives (no origin in it).
            map_, ends = load_map(path), None
        else:
            save_map(placed, path, format=case.fmt)
        floor_path = path  # the floor reads the same file (floor.py knows each format)
        if case.fmt == "kml":
            case.readers = kml_readers(Path(path))
    if case.rectangles:
        floor_path = str(folder / f"{case.name}-polygons.json")
        write_rectangles(Path(path), case.rectangles, Path(floor_path))
        map_ = load_map(path)  # the trees the file holds, rectangles among them
    # In this process, step by step: the median of REPEATS runs of each, every run from the
    # file (the first run also pays for anything made once per process).
    steps: list[tuple[float, float, float]] = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        loaded = load_map(path)
        t1 = time.perf_counter()
        prepared = prepare(loaded, CLEARANCE_M)
        _ = prepared.nfs_scene
        t2 = time.perf_counter()
        plan(prepared, *(ends or ()), planner="nfs")
        steps.append((t1 - t0, t2 - t1, time.perf_counter() - t2))
    case.load_s, case.prepare_nfs_s, case.query_nfs_s = (
        statistics.median(column) for column in zip(*steps, strict=True))
    # New processes, nfs and the floor taking turns.
    for _ in range(REPEATS):
        wall_s, peak_mb, _out = run_child(floor_args(floor_path))
        case.floor_s.append(wall_s)
        case.floor_mb = max(case.floor_mb, peak_mb)
        wall_s, peak_mb, out = run_child(plan_args(path, "nfs", ends))
        case.nfs_s.append(wall_s)
        case.nfs_mb = max(case.nfs_mb, peak_mb)
        if case.rectangles:
            case.polygons_nfs_s.append(run_child(plan_args(floor_path, "nfs"))[0])
    nfs = json.loads(out)
    case.nfs_m = nfs["length_m"]
    check_route(case, map_, "nfs", nfs["points"])
    if not with_exact:
        return
    # Exact's one-shot runs EXACT_REPEATS times, each followed by a floor run (the floor's
    # median then spans the exact runs too): one run alone moved by 1.4× with the machine.
    exact_runs: list[tuple[float, float]] = []
    for _ in range(EXACT_REPEATS):
        wall_s, peak_mb, out = run_child(plan_args(path, "exact", ends), EXACT_LIMIT_S)
        if not out:
            return  # stopped at the limit: no step-by-step timing either
        exact_runs.append((wall_s, peak_mb))
        wall_s, peak_mb, _out = run_child(floor_args(floor_path))
        case.floor_s.append(wall_s)
        case.floor_mb = max(case.floor_mb, peak_mb)
    case.exact_s = statistics.median(wall for wall, _ in exact_runs)
    case.exact_mb = max(peak for _, peak in exact_runs)
    exact = json.loads(out)
    case.exact_m = exact["length_m"]
    check_route(case, map_, "exact", exact["points"])
    t0 = time.perf_counter()
    _ = prepared.exact_scene
    case.prepare_exact_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan(prepared, *(ends or ()), planner="exact")
    case.query_exact_s = time.perf_counter() - t0


def cases(quick: bool) -> list[Case]:
    out = [Case(f"orchard-{k}x{k}", "orchard", lambda k=k: orchard(k, k, seed=0), k * k)
           for k in ((10, 30) if quick else (30, 70, 100))]
    mixed = 30 if quick else 100
    out += [Case(f"orchard-{mixed}x{mixed} {share:.0%} rectangles", "mixed",
                 lambda: orchard(mixed, mixed, seed=0), mixed * mixed, rectangles=share)
            for share in (0.03, 0.5)]
    out += [Case(f"orchard-{mixed}x{mixed} as {fmt}", "format",
                 lambda: orchard(mixed, mixed, seed=0), mixed * mixed, fmt=fmt)
            for fmt in FORMAT_EXTENSIONS]
    sizes = (100, 400) if quick else (100, 400, 1000, 3000, 10000)
    out += [Case(f"random-{n}", "random", lambda n=n: random_field(n, seed=0), n)
            for n in sizes]
    return out


def ms(value_s: float) -> str:
    return "-" if value_s != value_s else f"{value_s * 1e3:,.0f}"


def table(rows: list[Case]) -> list[str]:
    lines = [
        "| map | obstacles | load ms | prepare ms (nfs / + exact) | query ms (nfs / exact) | "
        "floor s | one-shot nfs s (× floor) | one-shot exact s (× floor) | peak MB "
        "(floor / nfs / exact) | nfs error |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in rows:
        floor_s = statistics.median(c.floor_s)
        nfs_s = statistics.median(c.nfs_s)
        error = (c.nfs_m - c.exact_m) / c.exact_m if c.exact_m == c.exact_m else float("nan")
        exact = "-" if not c.with_exact else f"over {EXACT_LIMIT_S:g}" if (
            c.exact_s != c.exact_s) else (
            f"{c.exact_s:.2f} ({c.exact_s / floor_s:.1f}×)")
        lines.append(
            f"| {c.name} | {c.obstacles:,} | {ms(c.load_s)} | {ms(c.prepare_nfs_s)} / "
            f"{ms(c.prepare_exact_s)} | {ms(c.query_nfs_s)} / {ms(c.query_exact_s)} | "
            f"{floor_s:.2f} | {nfs_s:.2f} ({nfs_s / floor_s:.2f}×) | {exact} | "
            f"{c.floor_mb:.0f} / {c.nfs_mb:.0f} / "
            f"{'-' if c.exact_mb != c.exact_mb else f'{c.exact_mb:.0f}'} | "
            f"{'-' if error != error else f'{error * 100:.3f}%'} |")
    return lines


def peer(rows: list[Case]) -> list[str]:
    """extremitypathfinder at 400 random obstacles against the one-shot nfs of this run."""
    import planners

    case = next(c for c in rows if c.name == "random-400")
    measured = planners.measure_peer("extremitypathfinder", 400, 900.0)
    if measured.skipped:
        return [f"extremitypathfinder at 400 obstacles: {measured.skipped}"]
    _map, _prepared, ours = planners.measure_ours(400)
    exact = next(m for m in ours if m.planner == "exact")
    equal = sum(abs(a - b) <= planners.LENGTH_RTOL * max(a, b)
                for a, b in zip(exact.lengths, measured.lengths, strict=True))
    peer_s = measured.prep_s + measured.query_s[0]  # the map's own start and goal
    new_process_s = statistics.median(case.nfs_s)
    one_shot_s = case.load_s + case.prepare_nfs_s + case.query_nfs_s
    speedup = peer_s / one_shot_s
    verdict = "met" if speedup >= TARGET_PEER_SPEEDUP and equal == len(exact.lengths) else (
        "NOT met")
    return [
        f"extremitypathfinder at 400 obstacles: preparation {measured.prep_s:.1f} s + query "
        f"{measured.query_s[0] * 1e3:.0f} ms = {peer_s:.1f} s",
        f"one-shot nfs at 400 obstacles (load + prepare + query): {one_shot_s * 1e3:.1f} ms, "
        f"{speedup:,.0f}× faster (target {TARGET_PEER_SPEEDUP:,.0f}×); exact lengths equal to "
        f"its lengths on {equal} of {len(exact.lengths)} queries: {verdict}",
        f"as a new process (`rover-nfs plan`, Python start-up and imports included): "
        f"{new_process_s:.3f} s, {peer_s / new_process_s:,.0f}× faster"]


def targets(rows: list[Case]) -> list[str]:
    big = max((c for c in rows if c.kind == "orchard"), key=lambda c: c.obstacles)
    floor_s = statistics.median(big.floor_s)
    nfs_ratio = statistics.median(big.nfs_s) / floor_s
    # A run stopped at the limit took at least that long.
    exact_ratio = (big.exact_s if big.exact_s == big.exact_s else EXACT_LIMIT_S) / floor_s
    out = [
        f"{big.name}: one-shot nfs {nfs_ratio:.2f}× the floor (target "
        f"{TARGET_NFS_OVER_FLOOR}×): {'met' if nfs_ratio <= TARGET_NFS_OVER_FLOOR else 'NOT met'}",
        f"{big.name}: one-shot exact {'over ' if big.exact_s != big.exact_s else ''}"
        f"{exact_ratio:.1f}× the floor (target "
        f"{TARGET_EXACT_OVER_FLOOR:g}×): "
        f"{'met' if exact_ratio <= TARGET_EXACT_OVER_FLOOR else 'NOT met'}",
        f"{big.name}: peak memory of one-shot nfs {big.nfs_mb:.0f} MB (target < "
        f"{TARGET_PEAK_MB:g} MB): {'met' if big.nfs_mb < TARGET_PEAK_MB else 'NOT met'}",
    ]
    for c in rows:
        if c.kind == "orchard" and c.exact_m == c.exact_m:
            error = (c.nfs_m - c.exact_m) / c.exact_m
            verdict = "met" if error < NFS_TOLERANCE else "NOT met"
            out.append(f"{c.name}: nfs {error * 100:.3f}% longer than exact (target < "
                       f"{NFS_TOLERANCE * 100:g}%): {verdict}")
    out += mixed_targets(rows)
    problems = [f"{c.name} {p}" for c in rows for p in c.problems]
    out.append("every route valid" if not problems else "INVALID: " + "; ".join(problems))
    return out


def mixed_targets(rows: list[Case]) -> list[str]:
    """The one-shot nfs of each mixed-shape orchard against the target over its floor."""
    out = []
    for c in rows:
        if c.kind == "format":
            ratio = statistics.median(c.nfs_s) / statistics.median(c.floor_s)
            out.append(f"{c.name}: one-shot nfs {ratio:.2f}× the floor reading the same "
                       f"file (target {TARGET_NFS_OVER_FLOOR}×): "
                       f"{'met' if ratio <= TARGET_NFS_OVER_FLOOR else 'NOT met'}"
                       + (f"; {c.readers}" if c.readers else ""))
        if c.kind == "mixed":
            nfs_s = statistics.median(c.nfs_s)
            ratio = nfs_s / statistics.median(c.floor_s)
            out.append(f"{c.name}: one-shot nfs {ratio:.2f}× the floor (target "
                       f"{TARGET_NFS_OVER_FLOOR}×): "
                       f"{'met' if ratio <= TARGET_NFS_OVER_FLOOR else 'NOT met'}; "
                       f"{nfs_s:.2f} s against {statistics.median(c.polygons_nfs_s):.2f} s "
                       "with every obstacle written as a polygon")
    return out


def draw(rows: list[Case], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for kind, marker in (("orchard", "s"), ("random", "o")):
        chosen = sorted((c for c in rows if c.kind == kind), key=lambda c: c.obstacles)
        if not chosen:
            continue
        n = [c.obstacles for c in chosen]
        ax.plot(n, [statistics.median(c.floor_s) for c in chosen], marker=marker,
                linestyle=":", color="grey", label=f"floor ({kind})")
        ax.plot(n, [statistics.median(c.nfs_s) for c in chosen], marker=marker,
                color="tab:blue", label=f"nfs ({kind})")
        exact = [(c.obstacles, c.exact_s) for c in chosen if c.exact_s == c.exact_s]
        if exact:
            ax.plot(*zip(*exact, strict=True), marker=marker, linestyle="--",
                    color="tab:red", label=f"exact ({kind})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("obstacles")
    ax.set_ylabel("one-shot `rover-nfs plan` wall time, s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small cases only")
    parser.add_argument("--no-exact", action="store_true", help="skip the exact planner")
    parser.add_argument("--peer", action="store_true",
                        help="add extremitypathfinder at 400 random obstacles")
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help="only the cases whose name contains one of these")
    parser.add_argument("--plot", type=Path, default=DEFAULT_PLOT, metavar="FILE",
                        help=f"the picture (default {DEFAULT_PLOT.name} beside this script)")
    args = parser.parse_args()
    # Bytecode as an installed package has it (see the module docstring).
    compileall.compile_dir(Path(rover_nfs.__file__).parent, quiet=1)
    print(describe())
    print(f"clearance {CLEARANCE_M:g} m; one-shot times are medians of {REPEATS} new "
          f"processes (exact: of {EXACT_REPEATS}, the floor: of {REPEATS} + {EXACT_REPEATS})")
    rows = [c for c in cases(args.quick)
            if not args.only or any(part in c.name for part in args.only)]
    with tempfile.TemporaryDirectory() as folder:
        for case in rows:
            # exact on every orchard, and on random fields up to EXACT_MAX_RANDOM obstacles
            with_exact = not args.no_exact and (
                case.kind == "orchard" or case.obstacles_wanted <= EXACT_MAX_RANDOM)
            measure(case, Path(folder), with_exact=with_exact)
            print(table([case])[-1], flush=True)
    print()
    print("\n".join(table(rows)))
    print()
    # targets() reads the largest orchard's exact run; --no-exact and --only may leave none.
    with_orchard = not args.no_exact and any(c.kind == "orchard" for c in rows)
    lines = targets(rows) if with_orchard else mixed_targets(rows)
    if args.peer:
        lines += peer(rows)
    print("\n".join(lines))
    draw(rows, args.plot)
    print(f"picture: {args.plot}")
    return 1 if any(c.problems for c in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
