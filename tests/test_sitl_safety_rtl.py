"""RTL's destination (AP_Rally's nearest rally point or home) and SmartRTL's breadcrumbs, as
pure functions and on the simulated rover driving there."""

from __future__ import annotations

import math

import pytest
from sitl_safety_bench import Bench, bench

from sitl.return_path import Breadcrumbs, best_rally_or_home
from sitl.vehicle import RTL, SMART_RTL

HOME = (0.0, 0.0)


@pytest.mark.parametrize(("rally", "limit_km", "include_home", "expected"), [
    ([], 0.3, True, HOME),  # no rally point: home
    ([(40.0, 60.0), (90.0, 10.0)], 0.3, True, (40.0, 60.0)),  # the nearest, nearer than home
    ([(-60.0, -40.0)], 0.3, True, HOME),  # home is nearer: home
    ([(-60.0, -40.0)], 0.3, False, (-60.0, -40.0)),  # home no candidate: the rally point
    ([(400.0, 80.0)], 0.3, True, HOME),  # the only one beyond RALLY_LIMIT_KM: home
    ([(400.0, 80.0)], 0.3, False, HOME),  # beyond the limit even without home
    ([(400.0, 80.0)], 0.0, False, (400.0, 80.0)),  # no limit
])
def test_best_rally_or_home(rally: list[tuple[float, float]], limit_km: float,
                            include_home: bool, expected: tuple[float, float]) -> None:
    assert best_rally_or_home((50.0, 70.0), HOME, rally, limit_km=limit_km,
                              include_home=include_home) == expected


def rtl_from(b: Bench, route: list[tuple[float, float]], *, after_s: float = 20.0) -> None:
    b.drive_auto(route)
    b.run_until(b.now_s + after_s)
    assert b.set_mode(RTL) == 0
    b.mark = len(b.track)
    b.run_until(b.now_s + 80.0)


def test_rtl_drives_to_the_nearest_rally_point() -> None:
    b = bench(params={"WP_RADIUS": 1.0})
    b.run_until(1.0)
    b.upload_rally([(30.0, 45.0), (-40.0, 30.0)])
    rtl_from(b, [(0.0, 60.0)])  # about 38 m north when RTL starts
    assert math.dist(b.here, (30.0, 45.0)) <= 1.3
    assert b.vehicle.mode == RTL and len(b.said("Reached destination")) == 1


def test_rtl_goes_home_when_home_is_nearer() -> None:
    b = bench(params={"WP_RADIUS": 1.0})
    b.run_until(1.0)
    b.upload_rally([(0.0, 90.0)])
    rtl_from(b, [(0.0, 60.0)], after_s=10.0)  # about 18 m north: home is nearer
    assert math.dist(b.here, HOME) <= 1.3


def test_rtl_without_home_as_a_candidate_takes_the_rally_point() -> None:
    b = bench(params={"WP_RADIUS": 1.0, "RALLY_INCL_HOME": 0})
    b.run_until(1.0)
    b.upload_rally([(0.0, 90.0)])
    rtl_from(b, [(0.0, 60.0)], after_s=10.0)
    assert math.dist(b.here, (0.0, 90.0)) <= 1.3


def test_rtl_ignores_rally_points_beyond_the_limit() -> None:
    b = bench(params={"WP_RADIUS": 1.0, "RALLY_LIMIT_KM": 0.01, "RALLY_INCL_HOME": 0})
    b.run_until(1.0)
    b.upload_rally([(30.0, 45.0)])  # about 31 m from where RTL starts: beyond 10 m
    rtl_from(b, [(0.0, 60.0)])
    assert math.dist(b.here, HOME) <= 1.3


def test_rtl_is_a_straight_line() -> None:
    b = bench(params={"WP_RADIUS": 1.0})
    b.run_until(1.0)
    b.upload_rally([(30.0, 25.0)])
    rtl_from(b, [(0.0, 60.0)])  # from (0, ~38): the rally point is 33 m away, home 38 m
    assert math.dist(b.here, (30.0, 25.0)) <= 1.3
    x0, y0 = b.track[b.mark][1:]
    dx, dy = 30.0 - x0, 25.0 - y0
    for _t, x, y in b.track[b.mark:]:
        # off the line from where RTL began to the rally point (home is 35 m off it): a
        # swing of 3 m at most while the rover turns from north, then on the line
        off = abs(dx * (y - y0) - dy * (x - x0)) / math.hypot(dx, dy)
        assert off < (3.0 if math.dist((x, y), (x0, y0)) < 8.0 else 1.0)


def test_smartrtl_retraces_and_ends_where_it_armed() -> None:
    b = bench(params={"WP_RADIUS": 1.0})
    b.drive_auto([(0.0, 15.0), (20.0, 15.0), (20.0, 35.0)])
    b.run_until(b.now_s + 25.0)
    assert b.set_mode(SMART_RTL) == 0
    b.mark = len(b.track)
    b.run_until(b.now_s + 80.0)
    back = [(x, y) for _t, x, y in b.track[b.mark:]]
    assert min(math.dist(p, (20.0, 15.0)) for p in back) < 2.5
    assert min(math.dist(p, (0.0, 15.0)) for p in back) < 2.5
    assert math.dist(b.here, HOME) <= 1.3 and b.said("Reached destination")


def test_smartrtl_is_refused_before_any_arming() -> None:
    b = bench()
    b.run_until(3.0)
    assert b.set_mode(SMART_RTL) != 0
    assert b.said("Flight mode change failed")


def test_breadcrumbs_keep_points_further_apart_than_the_accuracy() -> None:
    crumbs = Breadcrumbs()
    crumbs.start((0.0, 0.0))
    for i in range(1, 101):
        crumbs.record((0.0, i * 0.5), 2.0, 300)
    assert all(math.dist(a, b) > 2.0 for a, b in zip(crumbs.points, crumbs.points[1:],
                                                    strict=False))
    # a straight path back is one leg
    assert crumbs.return_route(2.0) == [crumbs.points[-1], (0.0, 0.0)]


def test_a_full_path_is_simplified_before_it_is_given_up() -> None:
    crumbs = Breadcrumbs()
    crumbs.start((0.0, 0.0))
    for i in range(1, 40):  # a straight line: simplifies to its two ends
        assert crumbs.record((0.0, 3.0 * i), 2.0, 10) is None
    assert crumbs.active
    zigzag = Breadcrumbs()
    zigzag.start((0.0, 0.0))
    said = [zigzag.record((10.0 * (i % 2), 3.0 * i), 2.0, 10) for i in range(1, 40)]
    assert "SmartRTL deactivated: buffer full" in said and not zigzag.active
