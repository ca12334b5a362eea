"""plan_tour: legs through several goals in the order given, the way back, unreachable goals."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Polygon

from rover_nfs import NoRouteError, load_map, plan, plan_tour, prepare
from rover_nfs.errors import InputError
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.planning import TourTrace

GOALS = [(60.0, 60.0), (119.24, 119.24), (4.0, 100.0)]


@pytest.fixture(scope="module")
def field() -> Map:
    return load_map("example:field")


def test_legs_visit_the_goals_in_the_order_given(field: Map) -> None:
    tour = plan_tour(field, (4.0, 4.0), GOALS)
    assert tour.order == (0, 1, 2)
    assert [leg.goal_index for leg in tour.legs] == [0, 1, 2]
    assert [leg.goal for leg in tour.legs] == GOALS
    assert [tour.points[i] for i in tour.goal_indices] == GOALS
    # Each leg is the route plan() gives between its ends, on the same clearance.
    prepared = prepare(field, 1.0)
    here = (4.0, 4.0)
    for leg in tour.legs:
        alone = plan(prepared, here, leg.goal)
        assert leg.route.points == alone.points
        here = leg.goal
    assert tour.length_m == pytest.approx(sum(leg.length_m for leg in tour.legs))
    route = tour.route
    assert route.points == tour.points and route.goals_at == tour.goal_indices
    assert isinstance(route.trace, TourTrace) and len(route.trace.legs) == 3
    assert route.length_m == pytest.approx(tour.length_m)


def test_the_way_back_ends_at_the_start(field: Map) -> None:
    tour = plan_tour(field, (4.0, 4.0), GOALS[:2], return_to_start=True)
    assert [leg.goal_index for leg in tour.legs] == [0, 1, None]
    assert tour.points[-1] == (4.0, 4.0) and tour.order == (0, 1)
    assert len(tour.goal_indices) == 3


def test_a_goal_on_the_straight_line_is_kept() -> None:
    # Three goals on one line, no obstacles: each is a waypoint, though no corner.
    open_map = Map.create([])
    tour = plan_tour(open_map, (0.0, 0.0), [(10.0, 0.0), (20.0, 0.0), (30.0, 0.0)])
    assert tour.points == ((0.0, 0.0), (10.0, 0.0), (20.0, 0.0), (30.0, 0.0))
    assert tour.goal_indices == (1, 2, 3)


def test_the_legs_keep_the_clearance(field: Map) -> None:
    tour = plan_tour(field, (4.0, 4.0), GOALS, clearance_m=2.0)
    line = LineString(tour.points)
    closest = min(line.distance(o.polygon) for o in field.obstacles)
    assert closest >= 2.0 - 1e-6


def test_an_unreachable_goal_is_named_by_its_number_and_position(field: Map) -> None:
    with pytest.raises(NoRouteError, match=r"goal 2 of 3 \(-50, 0; lat .*outside the boundary"):
        plan_tour(field, (4.0, 4.0), [GOALS[0], (-50.0, 0.0), GOALS[1]])
    inside = field.obstacles[0].polygon.representative_point()
    with pytest.raises(NoRouteError, match=r"goal 1 of 2 .* inside obstacle"):
        plan_tour(field, (4.0, 4.0), [(inside.x, inside.y), GOALS[0]])


def test_skip_unreachable_drops_the_goal_and_says_why(field: Map) -> None:
    tour = plan_tour(field, (4.0, 4.0), [GOALS[0], (-50.0, 0.0), GOALS[1]],
                     skip_unreachable=True)
    assert tour.order == (0, 2)
    (skipped,) = tour.skipped
    assert skipped.goal_index == 1 and skipped.point == (-50.0, 0.0)
    assert "outside the boundary" in skipped.describe(3)
    assert skipped.describe(3).startswith("goal 2 of 3 skipped")


def test_a_walled_in_goal_is_named_and_skipped() -> None:
    # A ring of four walls around (50, 50): the goal is clear of every wall, but cut off.
    walls = [
        Obstacle(name, Polygon(points)) for name, points in (
            ("south", [(40, 40), (60, 40), (60, 42), (40, 42)]),
            ("north", [(40, 58), (60, 58), (60, 60), (40, 60)]),
            ("west", [(40, 42), (42, 42), (42, 58), (40, 58)]),
            ("east", [(58, 42), (60, 42), (60, 58), (58, 58)]))]
    walled = Map.create(walls)
    with pytest.raises(NoRouteError, match=r"goal 1 of 2 \(50, 50\) is enclosed by obstacles"):
        plan_tour(walled, (0.0, 0.0), [(50.0, 50.0), (90.0, 0.0)], planner="exact")
    tour = plan_tour(walled, (0.0, 0.0), [(50.0, 50.0), (90.0, 0.0)], planner="exact",
                     skip_unreachable=True)
    assert tour.order == (1,) and tour.skipped[0].goal_index == 0
    assert math.dist(tour.points[-1], (90.0, 0.0)) == 0.0


def test_no_goal_reachable_is_an_error_listing_them(field: Map) -> None:
    with pytest.raises(NoRouteError, match="no goal can be reached: goal 1 of 2 skipped"):
        plan_tour(field, (4.0, 4.0), [(-50.0, 0.0), (500.0, 0.0)], skip_unreachable=True)


def test_bad_requests_are_input_errors(field: Map) -> None:
    with pytest.raises(InputError, match="at least one goal"):
        plan_tour(field, (4.0, 4.0), [])
    with pytest.raises(InputError, match="unknown order"):
        plan_tour(field, (4.0, 4.0), GOALS, order="fastest")


def test_without_goals_the_maps_goal_is_the_one(field: Map) -> None:
    tour = plan_tour(field)
    assert tour.points == plan(field).points and tour.order == (0,)


def test_the_way_back_may_end_elsewhere(field: Map) -> None:
    # A resumed tour comes back to where the first one started, not where it resumes.
    tour = plan_tour(field, (60.0, 60.0), [GOALS[2]], return_to_start=True,
                     return_to=(4.0, 4.0))
    assert [leg.goal_index for leg in tour.legs] == [0, None]
    assert tour.points[0] == (60.0, 60.0) and tour.points[-1] == (4.0, 4.0)
    assert tour.per_leg(["to goal"], "back") == ["to goal", "back"]
    # Without return_to_start there is no way back, wherever return_to is.
    assert len(plan_tour(field, (60.0, 60.0), [GOALS[2]], return_to=(4.0, 4.0)).legs) == 1
