"""Maps at field scale: obstacles read and prepared all at once give what one by one gave, and
the warnings of an orchard, summed up per kind, still name every merged tree in ``--json``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from rover_nfs import plan, prepare
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import MapError
from rover_nfs.geometry import ring_vertices
from rover_nfs.geometry.polygons import ring_neighbours, ring_next, ring_previous, rings_of
from rover_nfs.maps.io import save_map
from rover_nfs.maps.local_json import _parse_obstacle, dump_local_json, parse_local_json
from rover_nfs.maps.model import make_polygon, make_polygons_or_none
from rover_nfs.planning.changes import ChangeKind
from rover_nfs.testing import orchard

CLEARANCE_M = 1.0


def touching_trees(map_, clearance_m: float, gap_m: float) -> set[str]:
    """Every obstacle whose inflation (mitred, as the planner's) comes within ``gap_m`` of
    another's, by shapely: mitred corners reach further than the clearance, so trees a little
    more than twice the clearance apart can touch."""
    grown = shapely.buffer(np.asarray([o.polygon for o in map_.obstacles]), clearance_m,
                           join_style="mitre", mitre_limit=2.0)
    left, right = shapely.STRtree(grown).query(grown, predicate="dwithin", distance=gap_m)
    return {map_.obstacles[i].id for a, b in zip(left, right, strict=True) if a != b
            for i in (a, b)}


def test_orchard_warnings_are_one_line_per_kind_and_json_names_every_merged_tree(
        tmp_path: Path, capsys) -> None:
    field = orchard(12, 20, seed=3)
    path = tmp_path / "orchard.json"
    save_map(field, path)
    assert main(["plan", str(path), "--clearance", str(CLEARANCE_M), "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    merged = [c for c in out["map_changes"] if c["kind"] == ChangeKind.MERGED.value]
    assert len(merged) > 3  # the orchard has many groups of touching trees
    assert len(out["warnings"]) <= len(ChangeKind)  # ... said in one line per kind
    named = {tree for change in merged for tree in change["obstacles"]}
    # Inflated trees that touch merge; the merge's tolerance is micrometres, so a pair
    # that close could go either way.
    assert touching_trees(field, CLEARANCE_M, 0.0) <= named <= touching_trees(
        field, CLEARANCE_M, 1e-5)
    assert f"{len(merged):,} groups" in out["warnings"][0]


def test_plan_text_says_each_change_only_with_verbose(tmp_path: Path, capsys) -> None:
    path = tmp_path / "orchard.json"
    save_map(orchard(6, 12, seed=1), path)
    assert main(["plan", str(path)]) == ExitCode.OK
    short = capsys.readouterr().err.splitlines()
    assert main(["plan", str(path), "--verbose"]) == ExitCode.OK
    every = capsys.readouterr().err.splitlines()
    assert len(short) <= len(ChangeKind) + 1 < len(every)
    assert "--verbose lists each" in short[-1]


def test_polygons_made_at_once_equal_those_made_one_by_one() -> None:
    rng = np.random.default_rng(5)
    lists = []
    for k in range(40):
        angles = np.sort(rng.uniform(0, 2 * np.pi, size=3 + k % 9))
        ring = (np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(1, 9)
                + rng.uniform(-100, 100, size=2))
        points = ring.tolist()
        if k % 3 == 0:
            points.append(points[0])  # closed
        if k % 4 == 0:
            points = [[int(x), int(y)] for x, y in points]  # ints, perhaps repeated
        lists.append(points)
    lists = [p for p in lists if len({tuple(q) for q in p}) >= 3
             and Polygon(p).convex_hull.area > 0 and Polygon(p).is_valid]
    at_once = make_polygons_or_none(lists)
    assert at_once is not None
    for points, polygon in zip(lists, at_once, strict=True):
        one = make_polygon(points, "p")
        assert list(polygon.exterior.coords) == list(one.exterior.coords)


@pytest.mark.parametrize("bad", [
    [[0, 0], [1, 1], [2, 2]],  # collinear
    [[0, 0], [2, 2], [2, 0], [0, 2]],  # a bow-tie
    [[0, 0], [1, 0], [0, 0]],  # two distinct points
    [[0, 0], [True, 0], [0, 1]],  # a boolean
    [[0, 0], [1, 0], [0, float("nan")]],
    [[0, 0], [1, 0], [0, "1"]],
    [[0, 0], [1, 0, 2], [0, 1]],
    [[0, 0], [1, 0], [0, 60_000]],  # beyond the local limit
])
def test_a_map_with_one_bad_obstacle_reports_it_as_one_by_one_did(bad) -> None:
    good = [[0, 0], [1, 0], [1, 1]]
    data = {"frame": "local", "obstacles": [{"polygon": good}, {"id": "x", "polygon": bad}]}
    with pytest.raises(MapError) as at_once:
        parse_local_json(data)
    with pytest.raises(MapError) as alone:
        _parse_obstacle(data["obstacles"][1], 1)
    assert str(at_once.value) == str(alone.value)
    assert at_once.value.field is not None and at_once.value.field.startswith("obstacles[1]")


def test_orchard_map_reads_back_equal() -> None:
    field = orchard(5, 9, seed=2)
    again = parse_local_json(dump_local_json(field))
    assert again.obstacles == field.obstacles
    assert [o.id for o in again.obstacles] == [o.id for o in field.obstacles]


def test_rings_at_once_equal_rings_one_by_one() -> None:
    field = orchard(4, 6, seed=0)
    polygons = [o.polygon.buffer(1.0, join_style="mitre") for o in field.obstacles]
    polygons.append(Polygon([(0, 0), (1, 0), (2, 0), (2, 2), (0, 2)]))  # a collinear vertex
    xy, offsets = rings_of(polygons)
    prev, nxt = ring_neighbours(xy, offsets)
    for i, polygon in enumerate(polygons):
        ring = ring_vertices(polygon)
        a, b = offsets[i], offsets[i + 1]
        assert np.array_equal(xy[a:b], ring)
        assert np.array_equal(prev[a:b], ring_previous(ring))
        assert np.array_equal(nxt[a:b], ring_next(ring))


def test_an_nfs_query_builds_only_the_nfs_view() -> None:
    field = orchard(6, 10, seed=4)
    prepared = prepare(field, CLEARANCE_M)
    route = plan(prepared)
    assert route.trace.to_json()["fallback"] is None
    assert "nfs_scene" in vars(prepared) and "exact_scene" not in vars(prepared)
    plan(prepared, planner="exact")
    assert "exact_scene" in vars(prepared)


def test_the_floor_merges_what_the_planner_merges_and_imports_nothing_of_ours(
        tmp_path: Path) -> None:
    import subprocess
    import sys

    map_ = orchard(8, 8, seed=1)
    path = tmp_path / "orchard.json"
    save_map(map_, path)
    floor = Path(__file__).resolve().parent.parent / "benchmarks" / "floor.py"
    # The floor is what any planner must at least do: none of this package may be in it.
    probe = (f"import runpy, sys; sys.argv = [{str(floor)!r}, {str(path)!r}, '1.0']; "
             "runpy.run_path(sys.argv[0], run_name='__main__'); "
             "print(sorted(m for m in sys.modules if m.startswith('rover_nfs')))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True, timeout=60)
    counts, ours = done.stdout.splitlines()
    assert ours == "[]"
    groups, merged = (int(word) for word in counts.split())
    prepared = prepare(map_, 1.0)
    merged_clusters = [c for c in prepared._exact_clusters if len(c[0]) > 1]
    assert (groups, merged) == (len(prepared._exact_clusters), len(merged_clusters))
    assert merged > 0
