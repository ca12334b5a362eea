"""The blocked-segment test and inflation, against GEOS as the reference."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.affinity import rotate, translate
from shapely.geometry import LineString, Polygon, box

from rover_nfs.geometry import SegmentIndex, convex_hull_indices, inflate
from rover_nfs.geometry.index import last_exit


def test_touching_a_corner_or_running_along_an_edge_is_not_blocked() -> None:
    index = SegmentIndex([box(0, 0, 4, 4)])
    assert not index.blocked((-2, -2), (0, 0))  # ends at the corner
    assert not index.blocked((-2, 2), (2, 6))  # grazes corner (0, 4)
    assert not index.blocked((-1, 0), (5, 0))  # along the bottom edge
    assert index.blocked((-1, 0.001), (5, 0.001))  # a millimetre inside
    assert index.blocked((2, 2), (2, 2))  # a point inside


def test_crossings_are_ordered_by_entry() -> None:
    index = SegmentIndex([box(10, 0, 12, 2), box(0, 0, 2, 2), box(5, 0, 7, 2)])
    hits = index.crossings((-1, 1), (13, 1))
    assert [i for i, _, _ in hits] == [1, 2, 0]
    assert all(t0 < t1 for _, t0, t1 in hits)
    assert hits[0][1] == (0 - -1) / 14


def test_non_convex_obstacles_use_their_true_shape() -> None:
    ell = Polygon([(0, 0), (6, 0), (6, 2), (2, 2), (2, 6), (0, 6)])
    index = SegmentIndex([ell])
    assert not index.blocked((3, 3), (5, 5))  # in the notch of the L
    assert index.blocked((1, 7), (1, -1))


def test_a_short_query_looks_at_few_obstacles() -> None:
    boxes = [box(x, y, x + 1, y + 1) for x in range(0, 200, 4) for y in range(0, 200, 4)]
    index = SegmentIndex(boxes)
    assert len(boxes) == 2500
    candidates = index.candidates((10.5, 10.5), (14.5, 11.5))
    assert 0 < len(candidates) < 20
    # And the grid never misses one: every obstacle the segment really crosses is a candidate.
    line = LineString([(0.5, -1.0), (199.0, 198.5)])
    truth = {i for i, b in enumerate(boxes) if shapely.relate_pattern(b, line, "T********")}
    assert truth
    assert truth <= set(index.candidates((0.5, -1.0), (199.0, 198.5)).tolist())
    assert {i for i, _, _ in index.crossings((0.5, -1.0), (199.0, 198.5))} == truth


convex_polygons = st.builds(
    lambda w, h, angle, x, y: translate(rotate(box(-w / 2, -h / 2, w / 2, h / 2), angle), x, y),
    st.floats(0.5, 20), st.floats(0.5, 20), st.floats(0, 180), st.floats(-20, 20),
    st.floats(-20, 20),
)
points = st.tuples(st.floats(-40, 40), st.floats(-40, 40))


@settings(max_examples=400, deadline=None, derandomize=True)
@given(st.lists(convex_polygons, min_size=1, max_size=4), points, points)
def test_blocked_agrees_with_geos(polygons, p, q) -> None:
    index = SegmentIndex(polygons)
    if math.dist(p, q) < 1e-6:
        # GEOS measures a sub-micrometre segment as length 0; the index treats it as the
        # point it is (blocked when inside). Points are tested on their own above.
        return
    line = LineString([p, q])
    expected = any(
        shapely.relate_pattern(poly, line, "T********")
        # GEOS counts a sliver thinner than the tolerance as inside; skip such near-ties.
        and poly.intersection(line).length > 1e-6
        for poly in polygons
    )
    near_tie = any(
        0 < poly.intersection(line).length <= 1e-6 or 0 < poly.exterior.distance(line) < 1e-9
        for poly in polygons
    )
    if not near_tie:
        assert index.blocked(p, q) == expected


@settings(max_examples=200, deadline=None, derandomize=True)
@given(convex_polygons, st.floats(0.0, 5.0))
def test_inflation_contains_the_round_offset_and_stays_convex(polygon, clearance_m) -> None:
    grown = inflate(polygon, clearance_m)
    # (GEOS's own round buffer vanishes for subnormal distances: the polygon is the reference.)
    reference = polygon.buffer(clearance_m) if clearance_m > 1e-12 else polygon
    assert grown.buffer(1e-9).contains(reference)
    hull = grown.convex_hull
    assert hull.area - grown.area <= 1e-9 * hull.area
    assert len(grown.exterior.coords) <= 2 * len(polygon.exterior.coords)


def test_triangle_with_a_sharp_corner_is_bevelled_yet_keeps_clearance() -> None:
    sharp = Polygon([(0, 0), (10, 0), (0, 1)])
    grown = inflate(sharp, 1.0)
    assert grown.buffer(1e-9).contains(sharp.buffer(1.0))
    assert grown.exterior.distance(sharp) >= 1.0 - 1e-9


def test_convex_hull_indices_counter_clockwise_without_collinear() -> None:
    pts = np.array([[0, 0], [2, 0], [4, 0], [4, 4], [0, 4], [2, 2], [0, 0]], dtype=float)
    hull = convex_hull_indices(pts)
    assert sorted(hull) == [0, 2, 3, 4]
    ring = Polygon(pts[hull])
    assert ring.exterior.is_ccw


def test_tiny_clearance_does_not_make_the_obstacle_vanish() -> None:
    # GEOS buffers by a subnormal distance to an empty polygon; the obstacle must stay.
    square = box(0, 0, 1, 1)
    assert inflate(square, 3.2e-260).equals(square)


def _last(crossings):
    return last_exit(crossings) if crossings else None


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.lists(convex_polygons, min_size=1, max_size=40), points, points, st.integers(0, 5))
def test_crossings_from_end_finds_the_last_exit_and_all_when_few(polygons, p, q, all_up_to):
    # Up to 40 obstacles spread the grid over many cells, so the walk from Q really stops early.
    index = SegmentIndex(polygons)
    full = index.crossings(p, q)
    found = index.crossings_from_end(p, q, all_up_to=all_up_to)
    assert set(found) <= set(full)
    assert _last(found) == _last(full)
    if len(full) <= all_up_to:
        assert sorted(found) == sorted(full)
    else:
        assert len(found) > all_up_to


def test_crossings_from_end_stops_walking_at_the_obstacle_nearest_the_end() -> None:
    # A row of 50 boxes: the query from the far side meets only the last ones.
    boxes = [box(x, 0, x + 2, 2) for x in range(0, 200, 4)]
    index = SegmentIndex(boxes)
    full = index.crossings((-1, 1), (201, 1))
    assert len(full) == 50
    found = index.crossings_from_end((-1, 1), (201, 1))
    assert [i for i, _, _ in found] == [49]
    assert found[0] == full[-1]
    assert len(index.crossings_from_end((-1, 1), (201, 1), all_up_to=3)) == 4


def test_crossings_from_end_keeps_walking_past_an_obstacle_found_early() -> None:
    # A long diagonal strip is registered in the cells near Q (its bounding box reaches them)
    # but the segment crosses it far from Q; the small box crossed nearer Q lies in cells the
    # walk reaches later, and must still win.
    strip = Polygon([(58, 0), (60, 0), (100, 40), (98, 40)])
    near_q = box(62, 0, 63, 2)
    filler = [box(x, 60, x + 1, 61) for x in range(0, 100, 5)]  # small cells over the field
    index = SegmentIndex([strip, near_q, *filler])
    found = index.crossings_from_end((0, 1), (100, 1))
    assert _last(found)[0] == 1
    assert _last(found) == _last(index.crossings((0, 1), (100, 1)))
