"""The exact planner's sector reads: each corner reads only the nodes in its tangent arcs, out
to a radius in full and beyond it only where the obstacles near it leave directions open, in
blocks of nearby corners at once (the sight lines).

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

from rover_nfs import Map, plan, prepare
from rover_nfs.geometry import SegmentIndex
from rover_nfs.planning import exact, sightlines
from rover_nfs.planning.exact import VisibilityNodes, _Graph, plan_exact
from rover_nfs.planning.occlusion import SHRINK_M, Occluders, Shadows, open_arcs
from rover_nfs.planning.scene import Scene
from rover_nfs.planning.sectors import Reads, SectorIndex, tangent_arcs
from rover_nfs.testing import orchard, random_endpoints, random_field

TAU = 2.0 * math.pi


def in_arc(angle: float, lo: float, hi: float) -> bool:
    return (angle - lo) % TAU <= hi - lo


def one(*values: float) -> list[np.ndarray]:
    return [np.array([value]) for value in values]


@given(st.floats(0, TAU), st.floats(0.05, math.pi - 0.05), st.floats(0.1, 5.0),
       st.floats(0.1, 5.0), st.integers(0, 2**32 - 1))
def test_tangent_arcs_are_the_directions_that_keep_both_neighbours_on_one_side(
        turn: float, opening: float, p_len: float, n_len: float, seed: int) -> None:
    pdx, pdy = p_len * math.cos(turn), p_len * math.sin(turn)
    ndx, ndy = n_len * math.cos(turn + opening), n_len * math.sin(turn + opening)
    lo, hi, valid = tangent_arcs(*one(pdx, pdy, ndx, ndy), 1e-9)
    assert valid.tolist() == [True]
    arcs = list(zip(lo[0].tolist(), hi[0].tolist(), strict=True))
    for a, b in arcs:
        assert 0.0 < b - a < math.pi
    rng = np.random.default_rng(seed)
    for angle in rng.uniform(0.0, TAU, 200).tolist():
        dx, dy = math.cos(angle), math.sin(angle)
        product = (dx * pdy - dy * pdx) * (dx * ndy - dy * ndx)
        if abs(product) < 1e-9:
            continue  # on a boundary: either answer is right
        assert (product > 0.0) == any(in_arc(angle, a, b) for a, b in arcs)


def test_tangent_arcs_of_many_corners_are_each_corners_own() -> None:
    rng = np.random.default_rng(3)
    offsets = rng.normal(size=(4, 500))
    margins = rng.uniform(0.0, 1e-3, 500)
    lo, hi, valid = tangent_arcs(*offsets, margins)
    for k in range(0, 500, 37):
        lo1, hi1, valid1 = tangent_arcs(*offsets[:, k:k + 1], float(margins[k]))
        assert lo1[0].tolist() == lo[k].tolist() and hi1[0].tolist() == hi[k].tolist()
        assert valid1[0] == valid[k]


def test_parallel_neighbours_give_no_arcs() -> None:
    assert tangent_arcs(*one(1.0, 0.0, -2.0, 0.0), 1e-9)[2].tolist() == [False]
    assert tangent_arcs(*one(1.0, 0.0, 2.0, 1e-12), 1e-9)[2].tolist() == [False]


@pytest.mark.parametrize("seed", range(6))
def test_a_sector_read_holds_every_node_of_the_sector(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(-50.0, 150.0, 3000), rng.uniform(0.0, 80.0, 3000)
    sectors = SectorIndex(x, y, float(rng.uniform(0.5, 8.0)))
    # Forty points read at once, each with its own ellipse and one to three arcs.
    points = rng.uniform((-40.0, 5.0), (140.0, 75.0), (40, 2))
    focus = (float(rng.uniform(-50.0, 150.0)), float(rng.uniform(0.0, 80.0)))
    focal = np.hypot(focus[0] - points[:, 0], focus[1] - points[:, 1])
    reach = focal + rng.exponential(30.0, 40)
    owner, lo, width, radius, near = [], [], [], [], []
    for i in range(40):
        for _ in range(int(rng.integers(1, 4))):
            owner.append(i)
            lo.append(float(rng.uniform(0.0, TAU)))
            width.append(float(rng.uniform(1e-2, 2.5)))
            radius.append(float(rng.choice([math.inf, rng.uniform(1.0, 40.0)])))
            near.append(float(rng.choice([0.0, 0.5])))
    order = rng.permutation(len(owner))  # the reads in any order
    reads = Reads(*(np.array(column)[order] for column in (
        owner, lo, np.add(lo, width), radius, near)))
    of, rows = sectors.rows_in(points[:, 0], points[:, 1], reach, focus, reads)
    assert np.all(np.diff(of) >= 0)  # by owner
    for i in range(40):
        got = rows[of == i]
        dx, dy = x - points[i, 0], y - points[i, 1]
        distance = np.hypot(dx, dy)
        angle = np.arctan2(dy, dx)
        inside = distance + np.hypot(x - focus[0], y - focus[1]) <= reach[i]
        wanted = np.zeros(len(x), dtype=bool)
        for k in np.flatnonzero(reads.owner == i).tolist():
            wanted |= (((angle - reads.lo[k]) % TAU <= reads.hi[k] - reads.lo[k])
                       & (distance <= reads.radius_m[k]) & inside)
            wanted |= distance <= reads.near_m[k]
        assert set(np.flatnonzero(wanted).tolist()) <= set(got.tolist())
        # And not much more than the sector: the read is worth making.
        assert len(np.unique(got)) <= 2 * np.count_nonzero(wanted) + 200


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
    union = unary_union(parts).buffer(1e-6)
    points: list[tuple[float, float]] = []
    while len(points) < 30:
        u = (float(rng.uniform(-5.0, 65.0)), float(rng.uniform(-5.0, 65.0)))
        if not union.contains(Point(u)):
            points.append(u)
    radius = float(rng.uniform(5.0, 8.0))
    xy = np.array(points)
    shadows = occluders.shadows(xy[:, 0], xy[:, 1], radius)
    assert np.all(np.diff(shadows.owner) >= 0)
    for k in range(len(shadows)):
        u = points[int(shadows.owner[k])]
        lo, width, beyond = (float(shadows.lo[k]), float(shadows.width[k]),
                             float(shadows.beyond_m[k]))
        assert beyond <= radius
        assert 0.0 < width < math.pi
        for angle in [*rng.uniform(lo, lo + width, 3).tolist(), lo, lo + width]:
            far = beyond * float(rng.uniform(1.0, 3.0))
            v = (u[0] + far * math.cos(angle), u[1] + far * math.sin(angle))
            # Through some part for at least 2·SHRINK_M (the one that cast it).
            crossed = max(LineString([u, v]).intersection(p).length for p in parts)
            assert crossed >= 2 * SHRINK_M * (1 - 1e-6)
    # What hide() says is hidden is: the segment to it crosses a part.
    owner = rng.integers(0, len(points), 6000)
    dx, dy = rng.uniform(-3 * radius, 3 * radius, (2, 6000))
    hidden = shadows.hide(owner, dx, dy, np.hypot(dx, dy))
    assert np.count_nonzero(hidden) > 50
    for i, x, y in zip(owner[hidden].tolist(), dx[hidden].tolist(), dy[hidden].tolist(),
                       strict=True):
        u = points[i]
        segment = LineString([u, (u[0] + x, u[1] + y)])
        assert max(segment.intersection(p).length for p in parts) >= 2 * SHRINK_M * (1 - 1e-6)
    # Each point is hidden by its own shadows only: the same points asked one owner at a
    # time give the same answers.
    for i in range(0, len(points), 7):
        mine = owner == i
        alone = occluders.shadows(xy[i:i + 1, 0], xy[i:i + 1, 1], radius)
        assert alone.hide(np.zeros(int(mine.sum()), dtype=np.int64), dx[mine], dy[mine],
                          np.hypot(dx[mine], dy[mine])).tolist() == hidden[mine].tolist()


def test_shadows_reach_no_further_than_asked() -> None:
    occluders = Occluders(*SegmentIndex([box(9.0, -1.0, 11.0, 1.0)]).inner_discs(), 6.0)
    origin = np.zeros(1)
    assert not len(occluders.shadows(origin, origin, 4.0))
    shadows = occluders.shadows(origin, origin, 12.0)
    assert len(shadows) == 1
    # The disc inside the square, less SHRINK_M, seen from 10 m.
    assert float(shadows.width[0]) == pytest.approx(2.0 * math.asin((1.0 - SHRINK_M) / 10.0))


arc_lists = st.lists(st.tuples(st.integers(0, 2), st.floats(0, TAU), st.floats(0.0, 3.0)),
                     max_size=8)
shadow_lists = st.lists(st.tuples(st.integers(0, 2), st.floats(-10.0, 10.0),
                                  st.floats(0.0, 3.1)), max_size=12)


@given(arc_lists, shadow_lists, st.integers(0, 2**32 - 1))
def test_open_arcs_are_the_arcs_less_the_shadows(
        arc_spec: list[tuple[int, float, float]], shadow_spec: list[tuple[int, float, float]],
        seed: int) -> None:
    # Three points, each with its own arcs and shadows.
    shadow_spec = sorted(shadow_spec)
    shadows = Shadows(np.array([o for o, _, _ in shadow_spec], dtype=np.int64),
                      np.array([lo for _, lo, _ in shadow_spec]),
                      np.array([w for _, _, w in shadow_spec]), np.ones(len(shadow_spec)))
    owner = np.array([o for o, _, _ in arc_spec], dtype=np.int64)
    lo = np.array([a for _, a, _ in arc_spec])
    hi = lo + np.array([w for _, _, w in arc_spec])
    arc_of, left_lo, left_hi, cutting = open_arcs(owner, lo, hi, shadows)
    rng = np.random.default_rng(seed)
    for point in range(3):
        arcs = [(a, b) for o, a, b in zip(owner.tolist(), lo.tolist(), hi.tolist(), strict=True)
                if o == point]
        mine = [(a, a + w) for o, a, w in shadow_spec if o == point]
        left = [(float(left_lo[k]), float(left_hi[k])) for k in range(len(arc_of))
                if owner[arc_of[k]] == point]
        ends = [e for a, b in mine + arcs for e in (a, b)]
        for angle in rng.uniform(0.0, TAU, 200).tolist():
            if ends and min(abs(math.remainder(angle - e, TAU)) for e in ends) < 1e-8:
                continue  # on an end: open or closed, either answer is right
            in_arcs = any(in_arc(angle, a, b) for a, b in arcs)
            shaded = [in_arc(angle, a, b) for a, b in mine]
            assert any(in_arc(angle, a, b) for a, b in left) == (in_arcs and not any(shaded))
            # A shadow that covers a direction of an arc cuts it.
            for k, inside in enumerate(shaded):
                if inside and in_arcs:
                    assert cutting[[i for i, (o, _, _) in enumerate(shadow_spec)
                                    if o == point][k]]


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


def sight_graph(case: int) -> tuple[_Graph, Scene, tuple[float, float]]:
    scene, start, goal = sector_cases()[case]
    bound = 2.0 * math.dist(start, goal) + 50.0
    graph = _Graph(scene, VisibilityNodes(scene), start, goal, bound, taut=True,
                   sector_reads=True)
    assert graph.sight is not None
    return graph, scene, start


@pytest.mark.parametrize("case", [0, 1, 3, 6, 7])
def test_sight_lines_hold_every_free_edge_tangent_at_both_ends(
        case: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # Made for every corner, however many nodes the reads hold.
    monkeypatch.setattr(sightlines, "MAX_READ_SHARE", 1.0)
    graph, scene, start = sight_graph(case)
    assert graph.sight is not None
    n = graph.n
    x, y = graph.x_m, graph.y_m
    from_start = np.hypot(x - start[0], y - start[1])
    rng = np.random.default_rng(case)
    made = 0
    for u in rng.choice(n, min(n, 60), replace=False).tolist():
        nodes = graph.sight.nodes_from(u)
        if nodes is None:
            continue  # scanned: nearly straight, or arcs too narrow
        made += 1
        assert np.all(np.diff(nodes) > 0)  # sorted, each once
        ux, uy = graph.points[u]
        dx, dy = x - ux, y - uy
        every = np.arange(n + 1)
        tangent = graph._tangent_at_u(u, dx, dy) & graph._tangent_at_v(every, dx, dy)
        within = from_start[u] + np.hypot(dx, dy) + graph.h_to <= graph.bound
        # Everything handed out passes the tests made for it (up to the bound's margin).
        assert np.all(tangent[nodes]) and u not in nodes.tolist()
        assert np.all(from_start[u] + np.hypot(dx, dy)[nodes] + graph.h_to[nodes]
                      <= graph.bound + 1e-3)
        # And every free edge that passes them is there.
        wanted = [v for v in np.flatnonzero(tangent & within).tolist()
                  if v != u and scene.visible(graph.points[u], graph.points[v])]
        assert set(wanted) <= set(nodes.tolist())
    assert made >= 30


def test_a_search_run_again_reads_every_node_again(monkeypatch: pytest.MonkeyPatch) -> None:
    # A search that cannot trust its count of edges passed over runs again without skipping
    # them (exact._AStar.run). The first one drops the nodes it closes from its graph's
    # sector strips, so the second gets a graph of its own.
    prepared = prepare(orchard(24, 24, seed=0), 1.0)
    scene, start, goal = prepared.exact_scene, prepared.map.start, prepared.map.goal
    assert start is not None and goal is not None
    bound = plan(prepared).length_m  # tight: the search closes over a quarter of the nodes
    expected = plan_exact(scene, start, goal, upper_bound_m=bound, sector_reads=True)
    real_run = exact._AStar.run

    def distrusted(search: exact._AStar) -> bool:
        done = real_run(search)
        return False if search.skip_known_blocked else done

    monkeypatch.setattr(exact._AStar, "run", distrusted)
    again = plan_exact(scene, start, goal, upper_bound_m=bound, sector_reads=True)
    assert again.points == expected.points
    assert again.trace.expanded == expected.trace.expanded


def test_sight_lines_give_up_where_the_parts_near_a_corner_hide_little() -> None:
    for map_, clearance, sparse in ((orchard(24, 24, seed=0), 1.0, False),
                                    (random_field(400, seed=0), 1.0, True)):
        prepared = prepare(map_, clearance)
        start, goal = map_.start, map_.goal
        assert start is not None and goal is not None
        graph = _Graph(prepared.exact_scene, VisibilityNodes(prepared.exact_scene), start, goal,
                       2.0 * math.dist(start, goal), taut=True, sector_reads=True)
        assert graph.sight is not None
        asked = range(0, graph.n, max(1, graph.n // 50))
        answered = sum(graph.sight.nodes_from(u) is not None for u in asked)
        assert graph.sight.gave_up == sparse
        if sparse:
            # One block made, then every corner is scanned.
            assert graph.sight.made < graph.n // 4 and answered < len(asked) // 4
        else:
            assert answered >= 0.9 * len(asked)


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
    assert "sight lines: the block nearest the start reads" in out
    assert exact_reads.main(["--random", "60", "--runs", "1"]) == 0
    assert "routes the same point for point: yes" in capsys.readouterr().out
