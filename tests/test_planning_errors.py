"""What the planners say when there is no route, and how NFS handles the boundary."""

from __future__ import annotations

import pytest
from planning_checks import assert_route_valid
from shapely.geometry import Polygon, box

from rover_nfs import InputError, Map, MapError, NoRouteError, Obstacle, plan, prepare
from rover_nfs.planning.nfs import _Search
from rover_nfs.testing import random_field


def crate_map() -> Map:
    return Map.create(
        [Obstacle("crate-1", box(10, 10, 14, 14)), Obstacle("shed", box(20, 0, 26, 6))],
        boundary=box(0, -10, 40, 30),
    )


@pytest.mark.parametrize("planner", ["nfs", "nfs-paper", "exact"])
def test_start_inside_obstacle_names_it(planner: str) -> None:
    expected = r"start \(12, 12\) is inside obstacle 'crate-1'"
    with pytest.raises(NoRouteError, match=expected) as err:
        plan(crate_map(), (12, 12), (35, 20), planner=planner)
    assert err.value.obstacle_id == "crate-1"


def test_goal_within_clearance_says_so() -> None:
    expected = (r"goal \(27.5, 3\) is 1.5 m from obstacle 'shed', closer than the clearance "
                r"2 m$")
    with pytest.raises(NoRouteError, match=expected):
        plan(crate_map(), (2, 2), (27.5, 3), clearance_m=2.0)


def test_goal_outside_boundary() -> None:
    with pytest.raises(NoRouteError, match="goal \\(50, 0\\) is outside the boundary"):
        plan(crate_map(), (2, 2), (50, 0))
    with pytest.raises(NoRouteError, match=r"is 0\.5 m from the boundary, closer than the "
                                           r"clearance 1 m"):
        plan(crate_map(), (2, 2), (39.5, 0), clearance_m=1.0)


def test_goal_enclosed_by_touching_obstacles() -> None:
    walls = [box(0, 0, 10, 1), box(9, 0, 10, 10), box(0, 9, 10, 10), box(0, 0, 1, 10)]
    with pytest.raises(NoRouteError, match="enclosed by obstacles"):
        plan(Map.create(walls), (-5, 5), (5, 5), planner="exact")


@pytest.mark.parametrize("planner", ["nfs", "exact"])
def test_goal_cut_off_by_wall_across_the_field(planner: str) -> None:
    field = Map.create([box(19, -20, 21, 50)], boundary=box(0, 0, 40, 30))
    with pytest.raises(NoRouteError, match="cut off"):
        plan(field, (5, 5), (35, 5), planner=planner)


def test_nfs_without_fallback_reports_why_it_gave_up() -> None:
    field = Map.create([box(19, -20, 21, 50)], boundary=box(0, 0, 40, 30))
    with pytest.raises(NoRouteError, match="NFS gave up: both ways around obstacle"):
        plan(field, (5, 5), (35, 5), planner="nfs-paper", fallback=False)


def test_nfs_takes_the_other_side_when_the_short_one_leaves_the_boundary() -> None:
    # The obstacle nearly touches the top of the field: over it is shorter, but closed.
    field = Map.create([box(10, 4, 14, 19.5)], boundary=box(0, 0, 30, 20))
    for planner in ("nfs-paper", "nfs", "exact"):
        route = plan(field, (5, 15), (25, 15), planner=planner, clearance_m=1.0)
        assert_route_valid(field, route.points, 1.0)
        assert all(y < 4 for _x, y in route.points[1:-1]), route.points
        if planner != "exact":
            assert route.trace.fallback is None


def test_nfs_plans_in_a_u_shaped_field_with_its_pocket_as_an_obstacle() -> None:
    # A U-shaped field: the straight leg leaves the boundary without any obstacle in the way.
    # NFS plans within the hull, around the bay between the arms, to the exact route.
    u_field = Polygon([(0, 0), (30, 0), (30, 30), (20, 30), (20, 10), (10, 10), (10, 30), (0, 30)])
    field = Map.create([], boundary=u_field)
    for planner in ("nfs", "nfs-paper"):
        route = plan(field, (5, 25), (25, 25), planner=planner)
        assert route.trace.fallback is None
        assert_route_valid(field, route.points, 1.0)
        exact = plan(field, (5, 25), (25, 25), planner="exact")
        assert route.length_m == pytest.approx(exact.length_m, abs=1e-5)
        assert [c.kind.value for c in route.changes] == ["boundary-pockets"]
        assert "NFS plans within its convex hull, with its 1 pocket" in route.warnings[0]


def test_missing_start_is_a_map_error() -> None:
    with pytest.raises(MapError, match="no start given"):
        plan(crate_map(), goal=(30, 20))


def test_unknown_planner_lists_choices() -> None:
    with pytest.raises(InputError, match="choose one of 'nfs', 'nfs-paper', 'exact'"):
        plan(crate_map(), (2, 2), (35, 20), planner="dijkstra")


def test_negative_clearance_is_refused() -> None:
    with pytest.raises(InputError, match="clearance_m: must be a finite number of metres >= 0"):
        prepare(crate_map(), -1.0)


def test_prepared_map_refuses_a_different_clearance() -> None:
    prepared = prepare(crate_map(), 1.0)
    with pytest.raises(InputError, match="prepared with clearance_m=1"):
        plan(prepared, (2, 2), (35, 20), clearance_m=2.0)


def test_merging_is_reported_as_a_warning() -> None:
    field = Map.create([Obstacle("a", box(0, 0, 4, 4)), Obstacle("b", box(5, 0, 9, 4))])
    route = plan(field, (-5, 2), (15, 2), clearance_m=1.0)
    assert any("'a', 'b' touch or overlap" in w for w in route.warnings)
    assert_route_valid(field, route.points, 1.0)


def test_clearance_zero_route_may_graze_corners() -> None:
    field = Map.create([box(0, 0, 4, 4)])
    route = plan(field, (-2, -2), (6, 6))
    assert_route_valid(field, route.points, 0.0)
    assert len(route.points) == 3  # around one corner


def test_the_default_core_step_budget_is_twenty_per_node_though_rings_are_made_late() -> None:
    # The NFS view makes node rings when a query first reads one; the budget counts every
    # node, and is worked out only once the steps pass its lower bound.
    scene = prepare(random_field(40, seed=2), 1.0).nfs_scene
    search = _Search(scene, None, 0)
    search.core_steps = search.budget_at_least
    assert not search.over_budget() and "node_rings" not in vars(scene.ring_source)
    budget = 20 * (int(sum(o.convex_mask.sum() for o in scene.obstacles)) + 10)
    assert search.budget == budget
    search.core_steps = budget
    assert not search.over_budget()
    search.core_steps = budget + 1
    assert search.over_budget()
