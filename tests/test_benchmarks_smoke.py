"""The benchmark scripts run: their quick paths on tiny inputs (nothing here is timed).

Skipped when the ``[bench]`` peers are not installed (CI installs only ``[test]``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("extremitypathfinder")
pytest.importorskip("pyvisgraph")
pytest.importorskip("pathfinding")

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import aco  # noqa: E402
import gridmap  # noqa: E402
import paper_table  # noqa: E402
import planners  # noqa: E402

from rover_nfs.testing import random_field  # noqa: E402


def test_planners_agree_with_the_peers_on_tiny_maps(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(planners, "SIZES", (3, 6))
    monkeypatch.setattr(planners, "QUERIES", 2)
    monkeypatch.setattr(planners, "TARGET_SIZE", 6)
    png = tmp_path / "query_time.png"
    assert planners.main(["--quick", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    assert "every path valid" in out
    assert "extremitypathfinder 2/2" in out
    assert "NOT MEASURED" not in out
    assert png.stat().st_size > 0


def test_a_peer_over_its_limit_is_shown_as_skipped() -> None:
    history = [planners.Measured("pyvisgraph", 10, prep_s=1.0, query_s=[0.0]),
               planners.Measured("pyvisgraph", 20, prep_s=4.0, query_s=[0.0])]
    assert planners.estimate_s(history, 40) == pytest.approx(16.0)
    row = planners.row(planners.Measured("pyvisgraph", 40, skipped="estimated 16 s > 15 s"), {})
    assert "skipped: estimated 16 s" in row


def test_paper_table_runs_on_a_tiny_set(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(paper_table, "RECTANGLES", 3)
    monkeypatch.setattr(paper_table, "FIELD_M", 150.0)
    monkeypatch.setattr(paper_table, "SIZE_RANGE_M", (15.0, 30.0))
    monkeypatch.setattr(paper_table, "MIN_START_GOAL_M", 100.0)
    monkeypatch.setattr(paper_table, "AcoParams", lambda: aco.AcoParams(ants=5, iterations=3))
    assert paper_table.main(["--maps", "1", "--cell", "3"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    assert "RMS" in out
    assert "every route valid" in out


def test_aco_finds_a_valid_grid_path_and_is_seeded() -> None:
    map_ = random_field(3, seed=1)
    grid = gridmap.rasterise(map_, 1.0, 2.0)
    rows, cols = grid.shape
    start, goal = (rows // 2, 1), (rows // 2, cols - 2)
    params = aco.AcoParams(ants=8, iterations=4)
    first = aco.aco_path(grid, start, goal, params, seed=3)
    assert first.cells[0] == start and first.cells[-1] == goal
    assert all(grid.free[c] for c in first.cells)
    steps = list(zip(first.cells, first.cells[1:], strict=False))
    assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1 for a, b in steps)
    assert aco.aco_path(grid, start, goal, params, seed=3) == first


def test_tour_order_runs_against_ortools_on_small_sets(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("ortools")
    import tour_order

    monkeypatch.setattr(tour_order, "QUICK_SIZES", (4, 16))
    assert tour_order.main(["--quick", "--ortools-s", "0.2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["4"], ["16"])]
    assert [row[0] for row in rows] == ["4", "16"]
    # Both orders' legs planned: two lengths per row, ours never far behind at these sizes.
    assert all(float(row[3]) <= float(row[5]) * 1.01 for row in rows)
