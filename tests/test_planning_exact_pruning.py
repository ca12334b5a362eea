"""The exact planner's taut pruning and its known-blocked edges change only the work done.

Checked against a brute-force search (``planning_checks.brute_force_length_m``: Dijkstra over
every pair of nodes, each leg tested with GEOS), and against the planner with each of them
turned off.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from planning_checks import brute_force_length_m
from shapely.geometry import Polygon, box

from rover_nfs import Map, NoRouteError, prepare
from rover_nfs.geometry.index import passes_through_all
from rover_nfs.planning import exact
from rover_nfs.planning.exact import SearchBudgetExceeded, VisibilityNodes, plan_exact
from rover_nfs.planning.route import path_length_m
from rover_nfs.planning.scene import Scene
from rover_nfs.testing import orchard, random_endpoints, random_field

XY = tuple[float, float]


def l_field(seed: int) -> tuple[Map, list[tuple[XY, XY]]]:
    """L-shaped (non-convex) obstacles and boxes in an L-shaped (non-convex) boundary, and a
    few start/goal pairs in free space."""
    rng = np.random.default_rng(seed)
    shapes: list[Polygon] = []
    for i, j in itertools.product(range(4), range(4)):
        x, y = 12.0 * i + float(rng.uniform(0, 3)), 12.0 * j + float(rng.uniform(0, 3))
        if (i + j) % 2:
            shapes.append(Polygon([(x, y), (x + 7, y), (x + 7, y + 2), (x + 2, y + 2),
                                   (x + 2, y + 7), (x, y + 7)]))
        else:
            shapes.append(box(x, y, x + 4, y + 3))
    boundary = Polygon([(-6, -6), (52, -6), (52, 52), (26, 52), (26, 30), (-6, 30)])
    map_ = Map.create(shapes, boundary=boundary)
    prepared = prepare(map_, 0.5)
    free: list[XY] = []
    while len(free) < 6:
        point = (float(rng.uniform(-5, 51)), float(rng.uniform(-5, 51)))
        try:
            prepared.check_endpoint("point", point)
        except NoRouteError:
            continue
        free.append(point)
    return map_, list(zip(free[::2], free[1::2], strict=True))


def trace_of(result: exact.ExactResult) -> tuple[int, int, int]:
    return result.trace.nodes, result.trace.expanded, result.trace.edges_checked


@pytest.mark.parametrize(("n_obstacles", "seed"), [(8, 0), (20, 1), (35, 2)])
def test_route_is_the_brute_force_shortest(n_obstacles: int, seed: int) -> None:
    map_ = random_field(n_obstacles, seed=seed)
    scene = prepare(map_, 0.5).exact_scene
    for start, goal in random_endpoints(map_, 3, seed=seed, clearance_m=0.5):
        reference_m = brute_force_length_m(scene, start, goal)
        plain = plan_exact(scene, start, goal, taut_pruning=False, occluder_cache=False)
        for bound in (None, reference_m):
            found = plan_exact(scene, start, goal, upper_bound_m=bound)
            assert path_length_m(found.points) == pytest.approx(reference_m, abs=1e-9)
            assert found.points == plain.points


def test_route_is_the_brute_force_shortest_among_non_convex_shapes() -> None:
    map_, pairs = l_field(seed=1)
    scene = prepare(map_, 0.5).exact_scene
    assert not scene.boundary_is_convex
    for start, goal in pairs:
        reference_m = brute_force_length_m(scene, start, goal)
        plain = plan_exact(scene, start, goal, taut_pruning=False, occluder_cache=False)
        found = plan_exact(scene, start, goal)
        assert path_length_m(found.points) == pytest.approx(reference_m, abs=1e-9)
        assert found.points == plain.points


def test_taut_pruning_tests_fewer_edges_for_the_same_route() -> None:
    prepared = prepare(orchard(10, 10, seed=0), 1.0)
    scene, start, goal = prepared.exact_scene, prepared.map.start, prepared.map.goal
    assert start is not None and goal is not None
    pruned = plan_exact(scene, start, goal)
    unpruned = plan_exact(scene, start, goal, taut_pruning=False)
    assert pruned.points == unpruned.points
    assert pruned.trace.nodes == unpruned.trace.nodes
    assert pruned.trace.edges_checked < 0.9 * unpruned.trace.edges_checked
    assert pruned.trace.expanded <= unpruned.trace.expanded


def test_a_subset_of_corners_is_not_taut_pruned() -> None:
    # A shortcut of the corner may bend at corners left out: the pruning would not be exact.
    map_ = random_field(30, seed=4)
    scene = prepare(map_, 0.5).exact_scene
    for start, goal in random_endpoints(map_, 4, seed=4, clearance_m=0.5):
        nodes = VisibilityNodes(scene, subset=range(0, len(scene.obstacles), 2))
        assert not nodes.complete
        with_taut = plan_exact(scene, start, goal, nodes=nodes)
        without = plan_exact(scene, start, goal, nodes=nodes, taut_pruning=False)
        assert with_taut.points == without.points
        assert trace_of(with_taut) == trace_of(without)


def known_blocked_cases() -> list[tuple[Scene, XY, XY]]:
    cases = []
    orchard_map = orchard(8, 8, seed=3)
    prepared = prepare(orchard_map, 1.0)
    cases += [(prepared.exact_scene, s, g)
              for s, g in random_endpoints(orchard_map, 4, seed=3, clearance_m=1.0)]
    field = random_field(40, seed=5)
    prepared = prepare(field, 0.5)
    cases += [(prepared.exact_scene, s, g)
              for s, g in random_endpoints(field, 4, seed=5, clearance_m=0.5)]
    # Non-convex obstacles: tested edge by edge, not vectorised.
    l_map, pairs = l_field(seed=2)
    prepared = prepare(l_map, 0.5)
    cases += [(prepared.exact_scene, s, g) for s, g in pairs]
    return cases


def test_known_blocked_edges_change_nothing_but_the_walks() -> None:
    """Same route and the same trace (edges_checked counts the known-blocked edges as the
    popped edges tested they stand for) as with every popped edge walked."""
    for scene, start, goal in known_blocked_cases():
        walked = plan_exact(scene, start, goal, occluder_cache=False)
        known = plan_exact(scene, start, goal)
        assert known.points == walked.points
        assert trace_of(known) == trace_of(walked)
        # With a budget they pop (the count must be right at every test): the same again.
        budgeted = plan_exact(scene, start, goal, max_edge_checks=10**9)
        assert budgeted.points == walked.points
        assert trace_of(budgeted) == trace_of(walked)


def test_a_budget_runs_out_at_the_same_edge() -> None:
    for scene, start, goal in known_blocked_cases():
        needed = plan_exact(scene, start, goal, occluder_cache=False).trace.edges_checked
        if needed < 2:
            continue
        for cache in (False, True):
            with pytest.raises(SearchBudgetExceeded):
                plan_exact(scene, start, goal, max_edge_checks=needed - 1,
                           occluder_cache=cache)
            assert plan_exact(scene, start, goal, max_edge_checks=needed,
                              occluder_cache=cache).trace.edges_checked == needed


def test_the_count_of_edges_passed_over_is_redone_when_it_cannot_be_trusted(
        monkeypatch: pytest.MonkeyPatch) -> None:
    scene, start, goal = known_blocked_cases()[0]
    expected = plan_exact(scene, start, goal)
    real_run = exact._AStar.run

    def pops_out_of_order(search: exact._AStar) -> bool:
        return False if search.skip_known_blocked else real_run(search)

    monkeypatch.setattr(exact._AStar, "run", pops_out_of_order)
    again = plan_exact(scene, start, goal)
    assert again.points == expected.points
    assert trace_of(again) == trace_of(expected)


def test_vectorised_clipping_is_the_index_test_exactly() -> None:
    """Every segment between nodes of an orchard (many of them graze a tree), random ones,
    zero-length ones, ones that run into a tree by about the interior tolerance and ones
    along its edges, against each tree."""
    scene = prepare(orchard(4, 4, seed=2), 1.0).exact_scene
    index = scene.visibility_index
    nodes = [(x, y) for x, y in VisibilityNodes(scene).xy.tolist()]
    rng = np.random.default_rng(7)
    nodes += [(float(x), float(y)) for x, y in rng.uniform(-5.0, 20.0, size=(40, 2))]
    checked = hits = 0

    def compare(obstacle: int, p: XY, ends: list[XY]) -> None:
        nonlocal checked, hits
        planes = exact._half_planes(index, obstacle)
        assert planes is not None
        offsets = np.asarray(ends) - np.asarray(p)
        got = passes_through_all(*planes, p[0], p[1], offsets[:, 0], offsets[:, 1])
        expected = [index.passes_through(obstacle, p, q) for q in ends]
        assert got.tolist() == expected
        checked += len(ends)
        hits += sum(expected)

    for obstacle, polygon in enumerate(index.polygons):
        for p in nodes[::3]:
            compare(obstacle, p, nodes)
        # From outside across each corner, into the tree by 0.5, 1.5 and 3 nm (the interior
        # tolerance is 1 nm), and from the corner itself.
        centre = np.asarray(polygon.centroid.coords[0])
        ring = np.asarray(polygon.exterior.coords[:-1])
        for corner, following in zip(ring, np.roll(ring, -1, axis=0), strict=True):
            inward = (centre - corner) / np.linalg.norm(centre - corner)
            ends = [tuple(map(float, corner + depth * inward)) for depth in (5e-10, 1.5e-9, 3e-9)]
            for p in (tuple(map(float, corner - inward)), tuple(map(float, corner))):
                compare(obstacle, p, ends)
            # Along the tree's edge: parallel to it, on it.
            compare(obstacle, tuple(map(float, corner)), [tuple(map(float, following))])
    assert checked > 10_000
    assert 0 < hits < checked


def test_tangent_and_taut_tests_only_drop_what_the_unpruned_search_never_uses() -> None:
    """Every node the unpruned search closes on the route comes through an edge the taut
    test keeps (the route is taut at every bend)."""
    for n_obstacles, seed in itertools.product((15, 30), (6, 7)):
        map_ = random_field(n_obstacles, seed=seed)
        scene = prepare(map_, 0.5).exact_scene
        for start, goal in random_endpoints(map_, 3, seed=seed, clearance_m=0.5):
            route = plan_exact(scene, start, goal, taut_pruning=False).points
            graph = exact._Graph(scene, VisibilityNodes(scene), start, goal, math.inf,
                                 taut=True)
            index_of = {p: i for i, p in enumerate(graph.points)}
            for p, u, v in zip(route, route[1:], route[2:], strict=False):
                ui = index_of[u]
                keep = graph._taut_at(ui, index_of[p], np.array([v[0] - u[0]]),
                                      np.array([v[1] - u[1]]))
                assert keep.tolist() == [True]
