"""The exact planner's sector reads: each expansion reads only the nodes in its tangent arcs,
out to a radius in full and beyond it only where the obstacles near it leave directions open.

Each piece is checked against brute force (every node, every direction), and the planner with
the reads against the planner that tests every open node: the same route, the same nodes
expanded, fewer edges tested.
"""

from __future__ import annotations

import functools
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import unary_union

from rover_nfs import Map, prepare
from rover_nfs.geometry import SegmentIndex
from rover_nfs.planning.exact import plan_exact
from rover_nfs.planning.occlusion import SHRINK_M, Occluders, open_arcs
from rover_nfs.planning.scene import Scene
from rover_nfs.planning.sectors import Read, SectorIndex, tangent_arcs
from rover_nfs.testing import orchard, random_endpoints, random_field

TAU = 2.0 * math.pi


def in_arc(angle: float, lo: float, hi: float) -> bool:
    return (angle - lo) % TAU <= hi - lo


@given(st.floats(0, TAU), st.floats(0.05, math.pi - 0.05), st.floats(0.1, 5.0),
       st.floats(0.1, 5.0), st.integers(0, 2**32 - 1))
def test_tangent_arcs_are_the_directions_that_keep_both_neighbours_on_one_side(
        turn: float, opening: float, p_len: float, n_len: float, seed: int) -> None:
    pdx, pdy = p_len * math.cos(turn), p_len * math.sin(turn)
    ndx, ndy = n_len * math.cos(turn + opening), n_len * math.sin(turn + opening)
    arcs = tangent_arcs(pdx, pdy, ndx, ndy, 1e-9)
    assert arcs is not None and len(arcs) == 2
    for lo, hi in arcs:
        assert 0.0 < hi - lo < math.pi
    rng = np.random.default_rng(seed)
    for angle in rng.uniform(0.0, TAU, 200).tolist():
        dx, dy = math.cos(angle), math.sin(angle)
        product = (dx * pdy - dy * pdx) * (dx * ndy - dy * ndx)
        if abs(product) < 1e-9:
            continue  # on a boundary: either answer is right
        assert (product > 0.0) == any(in_arc(angle, lo, hi) for lo, hi in arcs)


def test_parallel_neighbours_give_no_arcs() -> None:
    assert tangent_arcs(1.0, 0.0, -2.0, 0.0, 1e-9) is None
    assert tangent_arcs(1.0, 0.0, 2.0, 1e-12, 1e-9) is None


@pytest.mark.parametrize("seed", range(6))
def test_a_sector_read_holds_every_node_of_the_sector(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-50.0, 150.0, 3000), rng.uniform(0.0, 80.0, 3000)
    sectors = SectorIndex(x, y, float(rng.uniform(0.5, 8.0)))
    for _ in range(40):
        ux, uy = (float(v) for v in rng.uniform((-40.0, 5.0), (140.0, 75.0)))
        focus = (float(rng.uniform(-50.0, 150.0)), float(rng.uniform(0.0, 80.0)))
        focal = math.hypot(focus[0] - ux, focus[1] - uy)
        reach = focal + float(rng.exponential(30.0))
        reads = []
        for _ in range(int(rng.integers(1, 4))):
            lo = float(rng.uniform(0.0, TAU))
            reads.append(Read(lo, lo + float(rng.uniform(1e-2, 2.5)),
                              float(rng.choice([math.inf, rng.uniform(1.0, 40.0)])),
                              float(rng.choice([0.0, 0.5]))))
        rows = sectors.rows_in(ux, uy, reads, focus, reach)
        assert np.all(np.diff(rows) > 0)  # sorted, each once
        dx, dy = x - ux, y - uy
        distance = np.hypot(dx, dy)
        angle = np.arctan2(dy, dx)
        inside = distance + np.hypot(x - focus[0], y - focus[1]) <= reach
        wanted = np.zeros(len(x), dtype=bool)
        for lo, hi, radius, near in reads:
            wanted |= ((angle - lo) % TAU <= hi - lo) & (distance <= radius) & inside
            wanted |= distance <= near
        assert set(np.flatnonzero(wanted).tolist()) <= set(rows.tolist())
        # And not much more than the sector: the read is worth making.
        assert len(rows) <= 2 * np.count_nonzero(wanted) + 200


def random_parts(rng: np.random.Generator, count: int) -> list[Polygon]:
    parts: list[Polygon] = []
    while len(parts) < count:
        cx, cy = rng.uniform(0.0, 60.0, 2)
        if rng.random() < 0.5:
            sides, radius = int(rng.integers(3, 13)), float(rng.uniform(0.3, 2.5))
            turn = float(rng.uniform(0.0, TAU))
            part = Polygon([(cx + radius * math.cos(turn + TAU * k / sides),
                             cy + radius * math.sin(turn + TAU * k / sides))
                            for k in range(sides)])
        else:
            w, h = rng.uniform(0.2, 4.0, 2)
            part = box(cx, cy, cx + w, cy + h)
        parts.append(part)
    return parts


@pytest.mark.parametrize("seed", range(5))
def test_a_shadow_hides_everything_beyond_its_radius(seed: int) -> None:
    rng = np.random.default_rng(seed)
    parts = random_parts(rng, 60)
    # Parts that are not convex are left out, and so are parts with holes (a disc could
    # cover the hole) and parts too thin to hold a disc.
    parts.append(Polygon([(0, 0), (6, 0), (6, 6), (5, 6), (5, 1), (0, 1)]))
    parts.append(Polygon(box(40.0, 40.0, 50.0, 50.0).exterior,
                         [box(41.0, 41.0, 49.0, 49.0).exterior]))
    parts.append(box(30.0, 30.0, 40.0, 30.0015))
    occluders = Occluders(*SegmentIndex(parts).inner_discs(), 4.0)
    assert len(occluders) == len(parts) - 3
    union = unary_union(parts)
    checked = hidden_points = 0
    while checked < 30:
        u = (float(rng.uniform(-5.0, 65.0)), float(rng.uniform(-5.0, 65.0)))
        if union.buffer(1e-6).contains(Point(u)):
            continue
        radius = float(rng.uniform(2.0, 8.0))
        shadows = occluders.shadows(*u, radius)
        for (lo, hi), beyond in zip(shadows.arcs(), shadows.beyond_m.tolist(), strict=True):
            assert beyond <= radius
            assert 0.0 < hi - lo < math.pi
            for angle in [*rng.uniform(lo, hi, 5).tolist(), lo, hi]:
                far = beyond * float(rng.uniform(1.0, 3.0))
                v = (u[0] + far * math.cos(angle), u[1] + far * math.sin(angle))
                # Through some part for at least 2·SHRINK_M (the one that cast it).
                crossed = max(LineString([u, v]).intersection(p).length for p in parts)
                assert crossed >= 2 * SHRINK_M * (1 - 1e-6)
        # What hide() says is hidden is: the segment to it crosses a part.
        dx, dy = rng.uniform(-3 * radius, 3 * radius, (2, 200))
        hidden = shadows.hide(dx, dy, np.hypot(dx, dy))
        hidden_points += int(np.count_nonzero(hidden))
        for x, y in zip(dx[hidden].tolist(), dy[hidden].tolist(), strict=True):
            segment = LineString([u, (u[0] + x, u[1] + y)])
            assert max(segment.intersection(p).length for p in parts) >= 2 * SHRINK_M * (1 - 1e-6)
        checked += 1
    assert hidden_points > 100


def test_shadows_reach_no_further_than_asked() -> None:
    occluders = Occluders(*SegmentIndex([box(9.0, -1.0, 11.0, 1.0)]).inner_discs(), 6.0)
    assert not occluders.shadows(0.0, 0.0, 4.0)
    (lo, hi), = occluders.shadows(0.0, 0.0, 12.0).arcs()
    # The disc inside the square, less SHRINK_M, seen from 10 m.
    assert hi - lo == pytest.approx(2.0 * math.asin((1.0 - SHRINK_M) / 10.0))


@given(st.lists(st.tuples(st.floats(0, TAU), st.floats(0.0, 3.0)), max_size=8),
       st.lists(st.tuples(st.floats(-10.0, 10.0), st.floats(0.0, 3.1)), max_size=8),
       st.integers(0, 2**32 - 1))
def test_open_arcs_are_the_arcs_less_the_shadows(
        arc_spec: list[tuple[float, float]], shadow_spec: list[tuple[float, float]],
        seed: int) -> None:
    arcs = [(lo, lo + width) for lo, width in arc_spec]
    shadows = [(lo, lo + width) for lo, width in shadow_spec]
    left = open_arcs(arcs, shadows)
    ends = [e for lo, hi in shadows + arcs for e in (lo, hi)]
    rng = np.random.default_rng(seed)
    for angle in rng.uniform(0.0, TAU, 300).tolist():
        if ends and min(abs(math.remainder(angle - e, TAU)) for e in ends) < 1e-9:
            continue  # on an end: open or closed, either answer is right
        wanted = (any(in_arc(angle, lo, hi) for lo, hi in arcs)
                  and not any(in_arc(angle, lo, hi) for lo, hi in shadows))
        assert any(in_arc(angle, lo, hi) for lo, hi in left) == wanted


@functools.cache
def sector_cases() -> list[tuple[Scene, tuple[float, float], tuple[float, float]]]:
    cases = []
    for map_, clearance in ((orchard(14, 14, seed=2), 1.0), (random_field(120, seed=7), 0.5)):
        prepared = prepare(map_, clearance)
        cases += [(prepared.exact_scene, s, g)
                  for s, g in random_endpoints(map_, 3, seed=1, clearance_m=clearance)]
    # Corners within micrometres of each other (boxes a hair apart, nothing inflated): their
    # directions are unsure, and they are read whatever their direction.
    boxes = [box(4.0 * i, 3.0 * j, 4.0 * i + 2.0, 3.0 * j + 2.0 + 1e-6 * i)
             for i in range(8) for j in range(6)]
    boxes += [box(4.0 * i + 2.0 + 2e-6, 3.0 * j + 0.5, 4.0 * i + 3.0, 3.0 * j + 1.5)
              for i in range(8) for j in range(6)]
    tight = Map.create(boxes, boundary=box(-3.0, -3.0, 35.0, 20.0))
    prepared = prepare(tight, 0.0)
    cases += [(prepared.exact_scene, s, g)
              for s, g in random_endpoints(tight, 3, seed=2, clearance_m=0.0)]
    return cases


@pytest.mark.parametrize("case", range(9))
def test_sector_reads_change_neither_the_route_nor_the_nodes_expanded(case: int) -> None:
    scene, start, goal = sector_cases()[case]
    bound = 2.0 * math.dist(start, goal) + 50.0
    read = plan_exact(scene, start, goal, upper_bound_m=bound, sector_reads=True)
    scanned = plan_exact(scene, start, goal, upper_bound_m=bound, sector_reads=False)
    assert read.points == scanned.points
    assert read.trace.expanded == scanned.trace.expanded
    assert read.trace.edges_checked <= scanned.trace.edges_checked


def test_sector_reads_test_far_fewer_edges_on_an_orchard() -> None:
    prepared = prepare(orchard(24, 24, seed=0), 1.0)
    scene, start, goal = prepared.exact_scene, prepared.map.start, prepared.map.goal
    assert start is not None and goal is not None
    bound = 1.2 * math.dist(start, goal)
    read = plan_exact(scene, start, goal, upper_bound_m=bound, sector_reads=True)
    scanned = plan_exact(scene, start, goal, upper_bound_m=bound, sector_reads=False)
    assert read.points == scanned.points
    assert read.trace.edges_checked < 0.6 * scanned.trace.edges_checked


def test_the_sector_reads_benchmark_runs_and_finds_the_same_route(
        capsys: pytest.CaptureFixture[str]) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    import exact_reads

    assert exact_reads.main(["--trees", "10", "--runs", "1"]) == 0
    out = capsys.readouterr().out
    assert "routes the same point for point: yes" in out
    assert out.count("| on |") == 1 and out.count("| off |") == 1
