"""Corners placed for the track ArduPilot Rover drives (planning/corner_place.py,
planning/driving.py): the predicted track of every route keeps the clearance from every
obstacle's true shape, measured here with shapely against the sampled track."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Point, Polygon

from rover_nfs.errors import NoRouteError
from rover_nfs.examples import load_map
from rover_nfs.maps.model import Circle, Map, Obstacle
from rover_nfs.planning.corner_model import DrivingParams
from rover_nfs.planning.corner_place import (
    LENGTH_EXCESS,
    TRACK_MARGIN_M,
    TrueShapes,
    place_corners,
    swing_m,
)
from rover_nfs.planning.driving import DrivingPlan, plan_to_drive
from rover_nfs.testing import orchard, random_field

ROVER_PARM = DrivingParams.from_params({"WP_SPEED": 5, "WP_RADIUS": 3})


def true_clearance_m(map_: Map, track: list[tuple[float, float]]) -> float:
    """The track's closest approach to any obstacle (a circle as the circle) or the boundary."""
    line = LineString(track)
    gaps = []
    for obstacle in map_.obstacles:
        if obstacle.circle is not None:
            gaps.append(line.distance(Point(obstacle.circle.center)) - obstacle.circle.radius_m)
        else:
            gaps.append(-1.0 if line.intersects(obstacle.polygon)
                        else line.distance(obstacle.polygon))
    if map_.boundary is not None:
        gaps.append(line.distance(map_.boundary.exterior) if map_.boundary.contains(line)
                    else -1.0)
    return min(gaps)


def check_plan(map_: Map, plan: DrivingPlan, clearance_m: float) -> None:
    track = plan.prediction.track_xy()
    assert true_clearance_m(map_, track) >= clearance_m + TRACK_MARGIN_M - 1e-6
    assert plan.tour.points[0] == plan.prediction.track_xy()[0]


def wide_length_m(map_: Map, clearance_m: float, params: DrivingParams) -> float | None:
    try:
        return plan_to_drive(map_, None, None, clearance_m=clearance_m, params=params,
                             corners="wide").tour.length_m
    except NoRouteError:
        return None


CASES = [
    ("example:paper", 1.0, DrivingParams()),
    ("example:paper", 2.0, ROVER_PARM),
    ("example:field", 1.0, DrivingParams()),
    ("example:field", 1.0, ROVER_PARM),
]


@pytest.mark.parametrize(("name", "clearance_m", "params"), CASES)
def test_the_example_maps_track_keeps_the_clearance_and_is_no_longer(
        name: str, clearance_m: float, params: DrivingParams) -> None:
    map_ = load_map(name)
    plan = plan_to_drive(map_, None, None, clearance_m=clearance_m, params=params)
    check_plan(map_, plan, clearance_m)
    wide = wide_length_m(map_, clearance_m, params)
    # example:field's start is 3.7 m from a crate: clearance + WP_RADIUS 3 m cannot start.
    assert (wide is None) == (name == "example:field" and params is ROVER_PARM)
    if wide is not None:
        assert plan.tour.length_m <= wide + 1e-6
    # The quickest of the routes considered (all within the length excess here).
    assert plan.time_s <= min(t for _, _, t in plan.candidates) + 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_fields_track_keeps_the_clearance_and_is_no_longer(seed: int) -> None:
    map_ = random_field(12, seed=seed)
    for clearance_m, params in ((1.0, DrivingParams()), (1.5, ROVER_PARM)):
        plan = plan_to_drive(map_, None, None, clearance_m=clearance_m, params=params)
        check_plan(map_, plan, clearance_m)
        wide = wide_length_m(map_, clearance_m, params)
        if wide is not None:
            assert plan.tour.length_m <= wide + 1e-6


@pytest.mark.parametrize("seed", [0])
def test_orchards_track_keeps_the_clearance_between_the_rows(seed: int) -> None:
    # Rows 6 m apart: the flat allowance (1 + 2 m) cannot plan to the goal in an alley at all.
    map_ = orchard(4, 10, seed=seed)
    plan = plan_to_drive(map_, None, None, clearance_m=0.8)
    check_plan(map_, plan, 0.8)
    assert plan.how.startswith("placed")
    assert wide_length_m(map_, 1.0, DrivingParams()) is None


def circle_map(sides: int) -> Map:
    return Map.create(boundary=Polygon([(0, 0), (100, 0), (100, 100), (0, 100)]),
                      obstacles=[Obstacle.of_circle("zone", Circle((50.0, 50.0), 20.0),
                                                    sides=sides)],
                      start=(5.0, 45.0), goal=(95.0, 55.0))


def test_a_drawn_circle_becomes_a_few_corners_that_keep_the_clearance() -> None:
    map_ = circle_map(64)
    timed = plan_to_drive(map_, None, None, clearance_m=2.5, prefer="time")
    shortest = plan_to_drive(map_, None, None, clearance_m=2.5, prefer="length")
    check_plan(map_, timed, 2.5)
    check_plan(map_, shortest, 2.5)
    assert timed.how == "placed, merged" and timed.merged > 0
    assert len(timed.tour.points) < len(shortest.tour.points)
    assert timed.time_s < shortest.time_s
    # --prefer length: the shortest of the routes considered; time: within the excess.
    assert shortest.tour.length_m == pytest.approx(min(length for _, length, _ in
                                                       shortest.candidates))
    assert timed.tour.length_m <= shortest.tour.length_m * (1 + LENGTH_EXCESS)
    # A 16-gon's corners are already few (22.5° each): none within the slack to merge.
    sixteen = plan_to_drive(circle_map(16), None, None, clearance_m=2.5)
    check_plan(circle_map(16), sixteen, 2.5)
    assert sixteen.merged == 0 and len(sixteen.tour.points) <= len(timed.tour.points)


def z_channel_map(*, way_round: bool) -> Map:
    """A wall with a Z-shaped channel 3.2 m wide through it (two 90° turns), and with
    ``way_round`` a 10 m way round its north end."""
    top = 50.0 if way_round else 59.0
    lower = Polygon([(20, 0), (40, 0), (40, 19.4), (32.6, 19.4), (32.6, 8.4), (20, 8.4)])
    upper = Polygon([(20, 11.6), (29.4, 11.6), (29.4, 22.6), (40, 22.6), (40, top), (20, top)])
    return Map.create(boundary=Polygon([(0, 0), (60, 0), (60, 60), (0, 60)]),
                      obstacles=[Obstacle("lower", lower), Obstacle("upper", upper)],
                      start=(5.0, 10.0), goal=(55.0, 21.0))


def test_a_narrow_channel_is_planned_wide_or_refused() -> None:
    # At WP_SPEED 5 the 90° corners are cut by about 2 m: pushing them out that far brings
    # the legs closer than the clearance to the channel's other wall.
    through = plan_to_drive(z_channel_map(way_round=True), None, None, clearance_m=1.2,
                            planner="exact", params=DrivingParams())
    assert through.how == "placed" and through.tour.length_m < 70.0  # slow: it fits
    check_plan(z_channel_map(way_round=True), through, 1.2)
    wide = plan_to_drive(z_channel_map(way_round=True), None, None, clearance_m=1.2,
                         planner="exact", params=ROVER_PARM)
    assert wide.how == "wide" and wide.tour.length_m > 90.0  # round the wall's end
    check_plan(z_channel_map(way_round=True), wide, 1.2)
    with pytest.raises(NoRouteError, match=r"no route keeps the clearance of 1\.2 m"):
        plan_to_drive(z_channel_map(way_round=False), None, None, clearance_m=1.2,
                      planner="exact", params=ROVER_PARM)


def test_placement_pushes_a_corner_out_along_its_bisector() -> None:
    # A square block wrapped by a 90° corner planned at the margin only: the cut (0.77 m with
    # ArduPilot's defaults) would bring the track within the clearance.
    block = Polygon([(10, 10), (20, 10), (20, 20), (10, 20)])
    map_ = Map.create(obstacles=[Obstacle("block", block)])
    corner = (21.2, 8.8)
    route = [(0.0, 8.8), corner, (21.2, 40.0)]
    placed = place_corners(route, TrueShapes(map_), DrivingParams(), 1.0)
    assert placed is not None and placed.pushed == 1
    moved = placed.points[1]
    assert moved[0] > corner[0] and moved[1] < corner[1]  # out, away from the block
    assert true_clearance_m(map_, placed.prediction.track_xy()) >= 1.2 - 1e-6
    # A goal may not move: the same corner held fixed cannot be placed.
    assert place_corners(route, TrueShapes(map_), DrivingParams(), 1.0, fixed=[1]) is None


def test_the_swing_after_sharp_turns_is_allowed_for() -> None:
    assert swing_m(90.0) == 0.0 and swing_m(-135.0) == pytest.approx(1.0)
    # A 150° left turn whose next leg has a wall 2 m away on its outside: the track keeps
    # the clearance of 1 m (the cut is on the inside), the swing of 1.33 m would not.
    heading = math.radians(150.0)
    u = (math.cos(heading), math.sin(heading))
    n = (u[1], -u[0])  # the next leg's right: the outside of a left turn
    b = (40.0, 0.0)
    wall = Polygon([(b[0] + n[0] * d + u[0] * s, b[1] + n[1] * d + u[1] * s)
                    for d, s in ((2.0, 0.0), (2.2, 0.0), (2.2, 12.0), (2.0, 12.0))])
    map_ = Map.create(obstacles=[Obstacle("wall", wall)])
    route = [(0.0, 0.0), b, (b[0] + 30.0 * u[0], b[1] + 30.0 * u[1])]
    assert TrueShapes(map_).line_clearance_m(route) == pytest.approx(2.0)
    assert place_corners(route, TrueShapes(map_), DrivingParams(), 1.0) is None
    assert place_corners(route, TrueShapes(map_), DrivingParams(), 0.5) is not None
