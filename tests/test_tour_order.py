"""``order="shortest"``: the leg lengths (one-to-many) are the exact planner's, the order is
the brute-force best on small sets, the heuristic beyond never loses to the simple orders,
and plan_tour visits every reachable goal once."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from shapely.geometry import Polygon, box

from rover_nfs import Map, NoRouteError, load_map, plan, prepare
from rover_nfs.errors import InputError
from rover_nfs.planning import leg_lengths as leg_lengths_module
from rover_nfs.planning import order as order_module
from rover_nfs.planning import plan_tour
from rover_nfs.planning.leg_lengths import leg_lengths
from rover_nfs.planning.order import order_length_m, shortest_order
from rover_nfs.planning.scene import PreparedMap
from rover_nfs.testing import random_field

XY = tuple[float, float]


def free_points(prepared: PreparedMap, count: int, *, seed: int) -> list[XY]:
    """``count`` seeded points that the map accepts as goals (the boundary's box, else
    the obstacles')."""
    rng = np.random.default_rng(seed)
    outline = prepared.map.boundary
    x0, y0, x1, y1 = outline.bounds if outline is not None else (-10.0, -10.0, 60.0, 60.0)
    out: list[XY] = []
    while len(out) < count:
        p = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
        try:
            prepared.check_endpoint("p", p)
        except NoRouteError:
            continue
        out.append(p)
    return out


def awkward_map(seed: int) -> Map:
    """Rotated rectangles, an L-shaped obstacle, two boxes that merge after inflation, and a
    boundary with a notch (not convex) on every other seed."""
    field = random_field(5, seed=seed, with_boundary=False)
    shapes = [o.polygon for o in field.obstacles]
    shapes.append(Polygon([(70, 5), (85, 5), (85, 9), (74, 9), (74, 20), (70, 20)]))
    shapes += [box(20, 75, 26, 80), box(26.5, 75, 32, 84)]
    side = max(max(s.bounds[2], s.bounds[3]) for s in shapes) + 10.0
    boundary = (Polygon([(-10, -10), (side, -10), (side, side), (side / 2, side),
                         (side / 2, side - 12), (-10, side - 12)])
                if seed % 2 else box(-10, -10, side, side))
    return Map.create(shapes, boundary=boundary)


def planned_m(prepared: PreparedMap, a: XY, b: XY) -> float:
    try:
        return plan(prepared, a, b, planner="exact").length_m
    except NoRouteError:
        return math.inf


@pytest.mark.parametrize("seed", range(4))
def test_leg_lengths_are_the_exact_planners(seed: int) -> None:
    prepared = prepare(awkward_map(seed), 1.0)
    points = free_points(prepared, 8, seed=seed)
    points.append(points[2])  # the same point twice
    lengths = leg_lengths(prepared, points)
    assert lengths.shape == (9, 9)
    assert np.array_equal(lengths, lengths.T)
    assert np.all(np.diag(lengths) == 0.0)
    for i, j in itertools.combinations(range(len(points)), 2):
        assert lengths[i, j] == pytest.approx(planned_m(prepared, points[i], points[j]),
                                              rel=1e-6, abs=1e-9), (i, j)


def test_big_map_lengths_are_routes_that_exist_close_to_the_shortest(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # The leg-by-leg fallback of big maps, on a small one: NFS's routes, never shorter than
    # the shortest; a point NFS cannot leave (inside the hull of the two merged boxes of
    # awkward_map) is still joined, through an exact leg.
    monkeypatch.setattr(leg_lengths_module, "MAX_GRAPH_NODES", 0)
    prepared = prepare(awkward_map(0), 1.0)
    in_the_hull = (27.5, 76.5)
    points = [*free_points(prepared, 5, seed=3), in_the_hull]
    assert prepared.nfs_scene.obstacle_containing(in_the_hull) is not None
    lengths = leg_lengths(prepared, points)
    assert np.array_equal(lengths, lengths.T)
    for i, j in itertools.combinations(range(len(points)), 2):
        shortest = planned_m(prepared, points[i], points[j])
        assert shortest - 1e-6 <= lengths[i, j] <= shortest * 1.05, (i, j)


def test_points_no_route_joins_are_apart() -> None:
    # A wall across the field: the two halves are not joined.
    map_ = Map.create([box(40, -10, 44, 60)], boundary=box(-10, -10, 90, 60))
    prepared = prepare(map_, 1.0)
    lengths = leg_lengths(prepared, [(0.0, 0.0), (10.0, 30.0), (70.0, 10.0)])
    assert math.isfinite(lengths[0, 1])
    assert math.isinf(lengths[0, 2]) and math.isinf(lengths[1, 2])


def brute_force(lengths: np.ndarray, returns: bool) -> float:
    return min(order_length_m(lengths, (0, *p), returns=returns)
               for p in itertools.permutations(range(1, len(lengths))))


@pytest.mark.parametrize("seed", range(6))
def test_shortest_tour_is_the_brute_force_best_over_planned_lengths(seed: int) -> None:
    prepared = prepare(random_field(6, seed=seed), 1.0)
    rng = np.random.default_rng(seed)
    goals = free_points(prepared, int(rng.integers(2, 8)), seed=seed + 50)
    start = prepared.map.start
    assert start is not None
    points = [start, *goals]
    planned = np.array([[planned_m(prepared, a, b) for b in points] for a in points])
    for returns in (False, True):
        tour = plan_tour(prepared, start, goals, planner="exact", order="shortest",
                         return_to_start=returns)
        assert tour.length_m == pytest.approx(brute_force(planned, returns), rel=1e-6)
        assert sorted(tour.order) == list(range(len(goals)))


def test_exact_order_on_a_matrix_is_brute_forces_up_to_seven_goals() -> None:
    rng = np.random.default_rng(7)
    for goals in range(0, 8):
        xy = rng.uniform(0.0, 100.0, size=(goals + 1, 2))
        lengths = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        for returns in (False, True):
            order = shortest_order(lengths, returns=returns)
            assert order[0] == 0 and sorted(order) == list(range(goals + 1))
            assert order_length_m(lengths, order, returns=returns) == pytest.approx(
                brute_force(lengths, returns))


def nearest_neighbour_m(lengths: np.ndarray, returns: bool) -> float:
    order, left = [0], set(range(1, len(lengths)))
    while left:
        order.append(min(left, key=lambda j: (lengths[order[-1], j], j)))
        left.remove(order[-1])
    return order_length_m(lengths, order, returns=returns)


@pytest.mark.parametrize("returns", [False, True])
def test_heuristic_on_40_goals_beats_simple_orders_and_is_deterministic(returns: bool) -> None:
    prepared = prepare(load_map("example:field"), 1.0)
    start = prepared.map.start
    assert start is not None
    lengths = leg_lengths(prepared, [start, *free_points(prepared, 40, seed=11)])
    order = shortest_order(lengths, returns=returns)
    assert sorted(order) == list(range(41)) and order[0] == 0
    found = order_length_m(lengths, order, returns=returns)
    assert found <= order_length_m(lengths, range(41), returns=returns)
    assert found <= nearest_neighbour_m(lengths, returns) * (1 + 1e-12)
    assert shortest_order(lengths.copy(), returns=returns) == order


def test_an_order_given_better_than_the_search_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    # Points on a line, given in order: the nearest-neighbour tour from the middle
    # zigzags; with no search at all the order given wins, and is returned.
    monkeypatch.setattr(order_module, "KICKS", 0)
    monkeypatch.setattr(order_module, "_descend", lambda _table, path: path)
    x = np.array([0.0, *range(1, 20)])
    lengths = np.abs(x[:, None] - x[None, :])
    assert shortest_order(lengths, returns=False) == tuple(range(20))


def test_bad_matrices_are_refused_by_name() -> None:
    with pytest.raises(InputError, match="lengths: must be a square matrix"):
        shortest_order(np.zeros((2, 3)), returns=False)
    with pytest.raises(InputError, match="lengths: every length must be a finite number"):
        shortest_order([[0.0, math.inf], [math.inf, 0.0]], returns=False)
    with pytest.raises(InputError, match="lengths: must be symmetric"):
        shortest_order([[0.0, 1.0], [2.0, 0.0]], returns=False)


def test_plan_tour_shortest_visits_every_reachable_goal_once() -> None:
    prepared = prepare(load_map("example:field"), 1.0)
    start = prepared.map.start
    assert start is not None
    goals = free_points(prepared, 20, seed=5)
    goals += [goals[3], start]  # a goal twice, and one at the start
    for returns in (False, True):
        tour = plan_tour(prepared, start, goals, order="shortest", return_to_start=returns)
        visited = [leg.goal_index for leg in tour.legs if leg.goal_index is not None]
        assert sorted(visited) == list(range(len(goals))) and tuple(visited) == tour.order
        here = start
        for leg in tour.legs:
            assert leg.route.start == here
            here = leg.route.goal
        assert (here == start) is returns or goals[visited[-1]] == start
        given = plan_tour(prepared, start, goals, return_to_start=returns)
        assert tour.length_m < given.length_m


def test_plan_tour_shortest_with_one_goal_and_goals_at_one_point() -> None:
    prepared = prepare(load_map("example:field"), 1.0)
    start = prepared.map.start
    assert start is not None
    assert plan_tour(prepared, start, [(60.0, 5.0)], order="shortest").order == (0,)
    tour = plan_tour(prepared, start, [start, (60.0, 5.0), start], order="shortest")
    assert sorted(tour.order) == [0, 1, 2] and tour.order[-1] == 1
    assert tour.length_m == pytest.approx(plan(prepared, start, (60.0, 5.0)).length_m)


def test_plan_tour_shortest_names_or_skips_a_goal_no_route_joins() -> None:
    map_ = Map.create([box(40, -10, 44, 60)], boundary=box(-10, -10, 90, 60))
    prepared = prepare(map_, 1.0)
    goals = [(10.0, 30.0), (70.0, 10.0), (5.0, 50.0)]
    with pytest.raises(NoRouteError, match=r"goal 2 of 3 at \(70, 10\) cannot be reached"):
        plan_tour(prepared, (0.0, 0.0), goals, order="shortest")
    tour = plan_tour(prepared, (0.0, 0.0), goals, order="shortest", skip_unreachable=True)
    assert sorted(tour.order) == [0, 2]
    assert [s.goal_index for s in tour.skipped] == [1]


def test_unknown_order_lists_shortest() -> None:
    with pytest.raises(InputError, match="'given', 'shortest'"):
        plan_tour(load_map("example:field"), order="fastest")
