"""Planned routes hold no repeated points and no corner on a straight line between its
neighbours (``rover_nfs.planning.route.drop_redundant_points``), and dropping them changes
neither the route's validity nor, beyond the tolerance, its length."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from planning_checks import assert_route_valid
from shapely.geometry import box

from rover_nfs import Map, plan
from rover_nfs.planning import api
from rover_nfs.planning.route import (
    COLLINEAR_TOLERANCE_M,
    _distance_to_segment_m,
    drop_redundant_points,
    path_length_m,
)

TOL_M = COLLINEAR_TOLERANCE_M


def interior_gaps_m(points) -> list[float]:
    """For each interior point: its distance to the segment joining its neighbours."""
    return [_distance_to_segment_m(b, a, c)
            for a, b, c in zip(points, points[1:], points[2:], strict=False)]


def is_subsequence(short, long) -> bool:
    rest = iter(long)
    return all(any(p == q for q in rest) for p in short)


# -- named cases ------------------------------------------------------------------------------

def test_collinear_corners_and_repeated_points_are_dropped() -> None:
    assert drop_redundant_points(((0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 1.0))) == (
        (0.0, 0.0), (2.0, 0.0), (3.0, 1.0))
    assert drop_redundant_points(((0.0, 0.0), (0.0, 0.0), (1.0, 1.0), (1.0, 1.0), (2.0, 0.0),
                                  (2.0, 0.0))) == ((0.0, 0.0), (1.0, 1.0), (2.0, 0.0))
    # A chain of collinear corners goes as a whole, checked again after each drop.
    line = tuple((float(x), 2.0 * x) for x in range(10))
    assert drop_redundant_points(line) == (line[0], line[-1])


def test_endpoints_stay_and_real_corners_stay() -> None:
    assert drop_redundant_points(((1.0, 1.0), (1.0, 1.0))) == ((1.0, 1.0), (1.0, 1.0))
    assert drop_redundant_points(((1.0, 1.0), (1.0, 1.0), (1.0, 1.0))) == ((1.0, 1.0),
                                                                          (1.0, 1.0))
    square = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0))
    assert drop_redundant_points(square) == square
    # Ten times the tolerance off the line: a corner, however slight.
    slight = ((0.0, 0.0), (5.0, 10 * TOL_M), (10.0, 0.0))
    assert drop_redundant_points(slight) == slight
    # Within it: no corner.
    assert drop_redundant_points(((0.0, 0.0), (5.0, 0.9 * TOL_M), (10.0, 0.0))) == (
        (0.0, 0.0), (10.0, 0.0))


def test_a_turn_back_along_the_line_is_kept() -> None:
    # The point is on the line through its neighbours but not between them: the route goes
    # there and comes back, which is no straight leg.
    spike = ((0.0, 0.0), (10.0, 0.0), (5.0, 0.0))
    assert drop_redundant_points(spike) == spike


@pytest.mark.parametrize("clearance_m, n_boxes", [(0.0, 2), (1.0, 2), (1.0, 3)])
def test_exact_route_over_aligned_obstacles_has_no_collinear_corners(
        clearance_m: float, n_boxes: int) -> None:
    # The shortest route runs along the aligned tops of the boxes: the exact planner's
    # visibility graph reaches the far corner through the near ones on that line.
    boxes = [box(6.0 * i, -20.0, 6.0 * i + 2.0, 4.0) for i in range(n_boxes)]
    map_ = Map.create(boxes, boundary=box(-30, -30, 40, 30))
    start, goal = (-5.0, 2.0), (20.0, 2.0)
    raw: list[tuple] = []
    original = api.drop_redundant_points

    def spy(points):
        raw.append(points)
        return original(points)

    api.drop_redundant_points = spy
    try:
        route = plan(map_, start, goal, planner="exact", clearance_m=clearance_m)
    finally:
        api.drop_redundant_points = original
    planner_points = raw[-1]
    assert len(planner_points) > 4  # the case this test is about: corners on the top line
    assert len(route.points) == 4  # start, the two ends of the top line, goal
    assert min(interior_gaps_m(route.points)) > TOL_M
    assert_route_valid(map_, route.points, clearance_m)
    dropped = len(planner_points) - len(route.points)
    saved_m = path_length_m(planner_points) - route.length_m
    assert -1e-9 <= saved_m <= 2 * TOL_M * dropped


def test_every_planner_keeps_its_routes_free_of_collinear_corners() -> None:
    map_ = Map.create([box(6.0 * i, -20.0, 6.0 * i + 2.0, 4.0) for i in range(3)],
                      boundary=box(-30, -30, 40, 30))
    for planner in ("nfs", "nfs-paper", "exact"):
        route = plan(map_, (-5.0, 2.0), (20.0, 2.0), planner=planner, clearance_m=1.0)
        assert all(a != b for a, b in itertools.pairwise(route.points)), planner
        assert min(interior_gaps_m(route.points), default=math.inf) > TOL_M, planner
        assert_route_valid(map_, route.points, 1.0)


# -- properties -------------------------------------------------------------------------------

coordinate = st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coordinate, coordinate)


@st.composite
def routes_with_redundant_points(draw: st.DrawFn) -> list[tuple[float, float]]:
    """Random polylines with points inserted on (or within the tolerance of) their legs,
    repeated points, and runs of collinear points."""
    corners = draw(st.lists(point, min_size=2, max_size=8))
    out = [corners[0]]
    for a, b in itertools.pairwise(corners):
        for t in sorted(draw(st.lists(st.floats(0.0, 1.0), max_size=3))):
            x, y = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
            length = math.dist(a, b)
            offset = draw(st.floats(-TOL_M, TOL_M)) if length > 0 else 0.0
            nx, ny = ((a[1] - b[1]) / length, (b[0] - a[0]) / length) if length > 0 else (0, 0)
            out.append((x + offset * nx, y + offset * ny))
        if draw(st.booleans()):
            out.append(out[-1])  # a repeated point
        out.append(b)
    return out


@settings(max_examples=300, deadline=None)
@given(routes_with_redundant_points())
def test_dropping_keeps_the_route_and_leaves_no_redundant_point(points) -> None:
    kept = drop_redundant_points(points)
    assert kept[0] == points[0] and kept[-1] == points[-1] and len(kept) >= 2
    assert is_subsequence(kept, points)
    assert all(gap > TOL_M for gap in interior_gaps_m(kept))
    dropped = len(points) - len(kept)
    saved_m = path_length_m(points) - path_length_m(kept)
    slack_m = 1e-12 * max(1.0, path_length_m(points))  # the sums' own rounding
    assert -slack_m <= saved_m <= 2 * TOL_M * dropped + slack_m
    assert drop_redundant_points(kept) == kept  # nothing more to drop


@settings(max_examples=200, deadline=None)
@given(st.lists(point, min_size=2, max_size=10))
def test_random_polylines_lose_only_what_is_within_the_tolerance(points) -> None:
    kept = drop_redundant_points(points)
    assert is_subsequence(kept, points) and kept[0] == points[0] and kept[-1] == points[-1]
    assert all(gap > TOL_M for gap in interior_gaps_m(kept))
    # Every point of the original lies within the tolerance per dropped point of the result.
    dropped = len(points) - len(kept)
    for p in points:
        nearest_m = min(_distance_to_segment_m(p, a, b) for a, b in itertools.pairwise(kept))
        assert nearest_m <= TOL_M * dropped + 1e-9
