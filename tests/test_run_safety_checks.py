"""The checks a run makes on the vehicle's own safety state before arming, as pure functions:
where a route first breaks a fence zone, which target RTL picks (as ArduPilot's AP_Rally does),
the exact swept-triangle test of RTL's straight lines against dense sampling, and the refusals
(``UnsafeRunError``, exit code 12) with what they name."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon, box

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import error_exit_code
from rover_nfs.errors import ErrorKind, UnsafeRunError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.mission.fence import Fence, FenceCircle, FencePolygon, Rally, RallyPoint
from rover_nfs.run.fence_zones import Zone, first_breach, zones_of
from rover_nfs.run.return_paths import RallyRule, blocked_returns, leg_pieces, rtl_target
from rover_nfs.run.safety import (
    SAFETY_PARAMS,
    VehicleSafety,
    check_before_arming,
    vehicle_outside_fence,
)

ORIGIN = GeoOrigin(-35.3632620, 149.1652370, 584.0)
FRAME = LocalFrame(ORIGIN)

#: Rover's defaults, and the simulated rover's FS_TIMEOUT; FENCE_ACTION 1 (RTL).
PARAMS: dict[str, float | None] = {
    "FENCE_ENABLE": 1.0, "FENCE_TYPE": 4.0, "FENCE_ACTION": 1.0, "FENCE_RADIUS": 300.0,
    "FENCE_MARGIN": 2.0, "FS_ACTION": 2.0, "FS_GCS_ENABLE": 0.0, "FS_TIMEOUT": 5.0,
    "FS_THR_ENABLE": 0.0, "RALLY_INCL_HOME": 1.0, "RALLY_LIMIT_KM": 0.3, "BRD_SD_FENCE": 0.0,
}


def latlon(x: float, y: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x, y)
    return (float(lat), float(lon))


def polygon(points: list[tuple[float, float]], *, inclusion: bool) -> FencePolygon:
    return FencePolygon(tuple(latlon(*p) for p in points), inclusion=inclusion)


def shed_map() -> Map:
    """A 100 x 60 field with a shed in the middle of it."""
    return Map.create([Obstacle("shed", box(40, 20, 60, 40))],
                      boundary=box(0, 0, 100, 60), origin=ORIGIN)


def safety(**changes: object) -> VehicleSafety:
    params = dict(PARAMS)
    params.update({k: v for k, v in changes.items() if k.isupper()})  # type: ignore[misc]
    rest = {k: v for k, v in changes.items() if not k.isupper()}
    rest.setdefault("home", latlon(0.0, 0.0))
    return VehicleSafety(params=params, **rest)  # type: ignore[arg-type]


# -- fence zones ---------------------------------------------------------------------------------

def test_the_first_point_outside_an_inclusion_polygon_is_exact() -> None:
    zone = Zone("inclusion polygon 1", True, polygon=box(0, 0, 50, 50))
    breach = first_breach([zone], [(10.0, 10.0), (10.0, 40.0), (80.0, 40.0)])
    assert breach is not None
    assert breach.point == pytest.approx((50.0, 40.0))
    assert breach.along_m == pytest.approx(30.0 + 40.0)


def test_an_exclusion_polygon_is_breached_where_the_route_enters_it_not_where_it_touches() -> None:
    zone = Zone("exclusion polygon 1", False, polygon=box(20, 20, 30, 30))
    # Along its edge: allowed (ArduPilot's breach is inside), then through it.
    assert first_breach([zone], [(0.0, 20.0), (40.0, 20.0)]) is None
    breach = first_breach([zone], [(0.0, 25.0), (40.0, 25.0)])
    assert breach is not None and breach.point == pytest.approx((20.0, 25.0))


def test_circles_inclusion_and_exclusion_are_solved_exactly() -> None:
    keep_in = Zone("the circular fence", True, center=(0.0, 0.0), radius_m=30.0)
    breach = first_breach([keep_in], [(0.0, 0.0), (50.0, 0.0)])
    assert breach is not None and breach.point == pytest.approx((30.0, 0.0))
    keep_out = Zone("exclusion circle 1", False, center=(50.0, 0.0), radius_m=10.0)
    breach = first_breach([keep_out], [(0.0, 0.0), (100.0, 0.0)])
    assert breach is not None and breach.along_m == pytest.approx(40.0)
    # A leg that misses it, and one that starts inside it (breached at once).
    assert first_breach([keep_out], [(0.0, 20.0), (100.0, 20.0)]) is None
    assert first_breach([keep_out], [(50.0, 5.0), (0.0, 5.0)]).along_m == 0.0  # type: ignore[union-attr]


def test_the_earliest_breach_wins_across_zones_and_legs() -> None:
    zones = [Zone("exclusion polygon 1", False, polygon=box(60, -5, 70, 5)),
             Zone("exclusion polygon 2", False, polygon=box(20, 15, 30, 25))]
    breach = first_breach(zones, [(0.0, 0.0), (100.0, 0.0)])
    assert breach is not None and breach.zone.label == "exclusion polygon 1"
    breach = first_breach(zones, [(0.0, 20.0), (100.0, 20.0), (100.0, 0.0), (0.0, 0.0)])
    assert breach is not None and breach.zone.label == "exclusion polygon 2"


def test_zones_follow_fence_type_bits_and_number_polygons_by_kind() -> None:
    fence = Fence((polygon([(0, 0), (100, 0), (100, 60), (0, 60)], inclusion=True),
                   polygon([(40, 20), (60, 20), (60, 40)], inclusion=False),
                   polygon([(70, 20), (80, 20), (80, 40)], inclusion=False)),
                  (FenceCircle(latlon(10, 10), 3.0, inclusion=False),))
    labels = [z.label for z in zones_of(fence, FRAME, circle_home=(0.0, 0.0),
                                        circle_radius_m=300.0)]
    assert labels == ["the circular fence (FENCE_RADIUS 300 m around home)",
                      "inclusion polygon 1", "exclusion polygon 1", "exclusion polygon 2",
                      "exclusion circle 1 (3 m)"]
    assert len(zones_of(fence, FRAME, polygons=False)) == 0


# -- RTL's target, as AP_Rally picks it ------------------------------------------------------------

def test_rtl_goes_home_without_rally_points_and_to_the_nearer_of_home_and_rally() -> None:
    assert rtl_target(RallyRule((0.0, 0.0)), (50.0, 50.0)) == 0
    rule = RallyRule((0.0, 0.0), ((100.0, 0.0), (0.0, 100.0)))
    assert rtl_target(rule, (10.0, 0.0)) == 0  # home is nearer
    assert rtl_target(rule, (90.0, 5.0)) == 1
    assert rtl_target(rule, (5.0, 90.0)) == 2


def test_rally_points_beyond_the_limit_give_home_and_without_incl_home_the_nearest_rally() -> None:
    far = RallyRule((0.0, 0.0), ((400.0, 0.0),), limit_m=300.0)
    assert rtl_target(far, (350.0, 0.0)) == 1  # within 300 m of the rally point
    assert rtl_target(far, (50.0, 0.0)) == 0  # 350 m from it: beyond the limit, home
    no_home = RallyRule((0.0, 0.0), ((100.0, 0.0),), include_home=False)
    assert rtl_target(no_home, (1.0, 0.0)) == 1  # home is much nearer but not a choice
    # Beyond the limit home is used even when not "included" (find_nearest_rally_point fails).
    assert rtl_target(RallyRule((0.0, 0.0), ((400.0, 0.0),), include_home=False,
                                limit_m=300.0), (0.0, 0.0)) == 0


def test_a_leg_is_split_where_the_target_changes() -> None:
    rule = RallyRule((0.0, 0.0), ((100.0, 0.0),))
    pieces = leg_pieces(rule, (0.0, 10.0), (100.0, 10.0))
    assert [p[2] for p in pieces] == [0, 1]
    assert pieces[0][1] == pytest.approx(0.5)  # the bisector x = 50
    limited = RallyRule((0.0, 0.0), ((100.0, 0.0),), limit_m=20.0)
    pieces = leg_pieces(limited, (0.0, 0.0), (100.0, 0.0))
    assert [p[2] for p in pieces] == [0, 1]
    assert pieces[0][1] == pytest.approx(0.8)  # where the rally point comes within 20 m


# -- the swept triangle --------------------------------------------------------------------------

def test_the_lines_home_from_behind_the_shed_go_through_it_exactly_there() -> None:
    # Home at (0, 30), the shed from x 40 to 60; the route runs north at x = 80 from y 0 to 60:
    # the lines home from y in [30 - 10*80/40, 30 + 10*80/40] = [10, 50] cross the shed.
    rule = RallyRule((0.0, 30.0))
    blocked = blocked_returns(shed_map(), [(80.0, 0.0), (80.0, 60.0)], rule)
    assert len(blocked) == 1
    b = blocked[0]
    assert b.obstacle_id == "shed" and b.target == 0
    assert b.from_m == pytest.approx(10.0) and b.to_m == pytest.approx(50.0)
    assert b.first_point == pytest.approx((80.0, 10.0))


def test_lines_that_pass_the_shed_or_a_rally_point_that_sees_the_route_are_clear() -> None:
    assert blocked_returns(shed_map(), [(10.0, 50.0), (90.0, 50.0)], RallyRule((0.0, 55.0))) == []
    # The same route as above, with a rally point beside it (nearer than home everywhere).
    rule = RallyRule((0.0, 30.0), ((90.0, 30.0),))
    assert blocked_returns(shed_map(), [(80.0, 0.0), (80.0, 60.0)], rule) == []


def test_home_inside_an_obstacle_blocks_every_line() -> None:
    blocked = blocked_returns(shed_map(), [(10.0, 10.0), (90.0, 10.0)], RallyRule((50.0, 30.0)))
    assert len(blocked) == 1
    assert (blocked[0].from_m, blocked[0].to_m) == pytest.approx((0.0, 80.0))


def _sampled_blocked(map_: Map, route: list[tuple[float, float]], rule: RallyRule,
                     samples: int) -> list[float]:
    """Distances along the route whose straight line to RTL's target enters an obstacle by
    more than a micrometre, at ``samples`` points per leg."""
    targets = [rule.home, *rule.points]
    shrunk = [o.polygon.buffer(-1e-6) for o in map_.obstacles]
    found = []
    along = 0.0
    for a, b in itertools.pairwise(route):
        ts = np.linspace(0.0, 1.0, samples + 1)
        points = [(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])) for t in ts]
        lines = shapely.linestrings([[p, targets[rtl_target(rule, p)]] for p in points])
        hit = np.zeros(len(points), dtype=bool)
        moving = shapely.length(lines) > 1e-9  # a rover already at its target drives no line
        for polygon in shrunk:
            hit |= shapely.intersects(lines, polygon) & moving
        found += [along + t * math.dist(a, b) for t, h in zip(ts, hit, strict=True) if h]
        along += math.dist(a, b)
    return found


# Centimetres: a planned route has no legs of 1e-100 m, and no point on an edge by 1e-100 m.
coordinate = st.integers(-5000, 15000).map(lambda cm: cm / 100.0)
point = st.tuples(coordinate, coordinate)


@settings(max_examples=60, deadline=None)
@given(route=st.lists(point, min_size=2, max_size=4), home=point,
       rally=st.lists(point, max_size=2), include_home=st.booleans(),
       limit=st.sampled_from([0.0, 60.0]),
       boxes=st.lists(st.tuples(coordinate, coordinate, st.floats(2.0, 30.0),
                                st.floats(2.0, 30.0)), min_size=1, max_size=3))
def test_the_swept_triangles_find_every_blocked_line_dense_sampling_finds(
        route, home, rally, include_home, limit, boxes) -> None:
    obstacles = [Obstacle(f"o{i}", box(x, y, x + w, y + h)) for i, (x, y, w, h) in
                 enumerate(boxes)]
    map_ = Map(obstacles=tuple(obstacles), origin=ORIGIN)
    rule = RallyRule(home, tuple(rally), include_home=include_home, limit_m=limit)
    exact = blocked_returns(map_, route, rule)
    sampled = _sampled_blocked(map_, route, rule, samples=200)
    # Every sampled blocked point lies in a stretch the exact check names.
    for along in sampled:
        assert any(b.from_m - 1e-6 <= along <= b.to_m + 1e-6 for b in exact), (along, exact)
    # And each stretch it names is real: the line from its middle enters that obstacle.
    targets = [rule.home, *rule.points]
    by_id = {o.id: o.polygon for o in obstacles}
    for b in exact:
        if b.to_m - b.from_m < 1e-3:
            continue  # a grazing stretch: too thin to test at its middle
        middle = _point_along(route, 0.5 * (b.from_m + b.to_m))
        if math.dist(middle, b.target_point) < 1e-6:
            continue  # the route passes through the target: no line to test there
        line = LineString([middle, targets[rtl_target(rule, middle)]])
        inside = line.intersection(by_id[b.obstacle_id]).difference(
            by_id[b.obstacle_id].boundary)
        assert inside.length > 0, b


def _point_along(route: list[tuple[float, float]], along_m: float) -> tuple[float, float]:
    p = LineString(route).interpolate(along_m)
    return (float(p.x), float(p.y))


# -- the state and its words ---------------------------------------------------------------------

def test_describe_says_what_the_vehicle_would_do() -> None:
    state = safety(FENCE_TYPE=6.0, FS_GCS_ENABLE=1.0,
                   fence=Fence((polygon([(0, 0), (100, 0), (100, 60)], inclusion=True),
                                polygon([(40, 20), (60, 20), (60, 40)], inclusion=False),
                                polygon([(70, 20), (80, 20), (80, 40)], inclusion=False))),
                   rally=Rally((RallyPoint(*latlon(90, 30)), RallyPoint(*latlon(5, 5)))))
    lines = state.describe()
    assert lines[0] == ("vehicle fence: enabled (FENCE_TYPE 6: circle 300 m, polygons; 3 zones), "
                        "FENCE_ACTION 1 (RTL or Hold), margin 2 m")
    assert lines[1] == ("failsafe: GCS on (FS_GCS_ENABLE 1), throttle off (FS_THR_ENABLE 0), "
                        "after 5 s: FS_ACTION 2 (Hold)")
    assert lines[2] == "home: -35.3632620, 149.1652370"
    assert lines[3] == "rally points: 2 (RALLY_LIMIT_KM 0.3, RALLY_INCL_HOME 1)"
    data = state.to_dict()
    assert set(data["params"]) == set(SAFETY_PARAMS)
    assert data["fence"]["enabled"] is True and len(data["fence"]["polygons"]) == 3
    assert len(data["rally_points"]) == 2 and data["home"] == pytest.approx(list(latlon(0, 0)))


def test_a_parameter_the_vehicle_lacks_is_unknown_and_taken_at_its_strictest() -> None:
    state = safety(FS_THR_ENABLE=None, FS_ACTION=1.0)
    assert "throttle unknown (no FS_THR_ENABLE; taken as on)" in state.describe()[1]
    assert state.failsafe_drives_straight  # RTL on a throttle failsafe that may be on
    with pytest.raises(UnsafeRunError, match="the throttle failsafe"):
        check_before_arming(state.for_run(fence_action=2.0), shed_map(),
                            [(80.0, 0.0), (80.0, 60.0)], FRAME)


def test_for_run_is_the_state_the_run_leaves_and_says_so() -> None:
    map_fence = Fence((polygon([(0, 0), (100, 0), (100, 60), (0, 60)], inclusion=True),))
    state = safety(FENCE_ENABLE=0.0).for_run(fence=map_fence, fence_action=2.0,
                                             failsafe_action=2.0)
    assert state.fence_enabled and state.fence_from_map and state.fence == map_fence
    assert state.value("FENCE_ACTION") == 2.0 and state.value("FS_ACTION") == 2.0
    assert state.describe()[0].startswith("the map's fence: enabled")
    assert "for this run: FENCE_ACTION 2 (Hold) for the run (--fence-action), put back " \
           "afterwards" in state.describe()
    # FS_ACTION was 2 already: not a change.
    assert not any("FS_ACTION" in line for line in state.changes)


# -- the refusals --------------------------------------------------------------------------------

OLD_FENCE = Fence((polygon([(0, 0), (50, 0), (50, 60), (0, 60)], inclusion=True),))


def test_a_route_the_old_enabled_fence_would_breach_is_refused_naming_zone_point_fixes() -> None:
    state = safety(FENCE_ACTION=2.0, fence=OLD_FENCE)
    with pytest.raises(UnsafeRunError) as raised:
        check_before_arming(state, shed_map(), [(10.0, 10.0), (90.0, 10.0)], FRAME)
    text = str(raised.value)
    assert raised.value.kind is ErrorKind.UNSAFE_VEHICLE_SETTINGS
    assert error_exit_code(raised.value) is ExitCode.UNSAFE_VEHICLE_SETTINGS == 12
    assert "the route would breach the fence the vehicle holds" in text
    assert "outside inclusion polygon 1" in text
    assert "at (50.0, 10.0) m (" in text and "40.0 m along the route" in text
    assert "--fence replaces it with the map's" in text and "rover-nfs clear --fence" in text


def test_a_disabled_old_fence_or_a_route_inside_it_is_fine() -> None:
    route = [(10.0, 10.0), (90.0, 10.0)]
    assert check_before_arming(safety(FENCE_ENABLE=0.0, fence=OLD_FENCE), shed_map(), route,
                               FRAME) == []
    assert check_before_arming(safety(FENCE_ACTION=2.0, fence=OLD_FENCE), shed_map(),
                               [(10.0, 10.0), (40.0, 10.0)], FRAME) == []


def test_an_rtl_line_through_an_obstacle_is_refused_and_hold_for_the_run_clears_it() -> None:
    state = safety(fence=Fence((polygon([(-5, -5), (105, -5), (105, 65), (-5, 65)],
                                        inclusion=True),)), home=latlon(0.0, 30.0))
    route = [(10.0, 10.0), (80.0, 10.0), (80.0, 50.0)]
    with pytest.raises(UnsafeRunError) as raised:
        check_before_arming(state, shed_map(), route, FRAME)
    text = str(raised.value)
    assert "a fence breach (FENCE_ACTION 1: RTL or Hold) would switch the rover to RTL" in text
    assert "goes through obstacle 'shed'" in text and "the straight line to home" in text
    assert "--fence-action hold" in text and "--failsafe-action hold" not in text
    assert check_before_arming(state.for_run(fence_action=2.0), shed_map(), route, FRAME) == []
    warnings = check_before_arming(state, shed_map(), route, FRAME, force=True)
    assert any("goes through obstacle 'shed'" in w and "--force" in w for w in warnings)


def test_failsafe_rtl_counts_only_with_a_failsafe_that_acts_in_auto() -> None:
    route = [(80.0, 0.0), (80.0, 60.0)]
    base = dict(FENCE_ENABLE=0.0, FS_ACTION=1.0, home=latlon(0.0, 30.0))
    assert check_before_arming(safety(**base), shed_map(), route, FRAME) == []  # GCS fs off
    assert check_before_arming(safety(FS_GCS_ENABLE=2.0, **base), shed_map(), route,
                               FRAME) == []  # continues in AUTO
    with pytest.raises(UnsafeRunError, match=r"the GCS failsafe \(FS_GCS_ENABLE 1\)"):
        check_before_arming(safety(FS_GCS_ENABLE=1.0, **base), shed_map(), route, FRAME)
    with pytest.raises(UnsafeRunError, match="--failsafe-action hold"):
        check_before_arming(safety(FS_THR_ENABLE=1.0, **base), shed_map(), route, FRAME)


def test_a_vehicle_outside_the_maps_fence_is_refused() -> None:
    map_fence = Fence((polygon([(0, 0), (100, 0), (100, 60), (0, 60)], inclusion=True),
                       polygon([(5, 5), (15, 5), (15, 15), (5, 15)], inclusion=False)))
    state = safety(FENCE_ACTION=2.0).for_run(fence=map_fence)
    with pytest.raises(UnsafeRunError, match=r"stands inside exclusion polygon 1 .* of the "
                                             r"map's fence: ArduPilot would breach it"):
        check_before_arming(state, shed_map(), [(10.0, 10.0), (30.0, 10.0)], FRAME)


def test_the_upload_check_names_the_zone_the_vehicle_stands_in() -> None:
    fence = Fence((polygon([(0, 0), (100, 0), (100, 60), (0, 60)], inclusion=True),
                   polygon([(5, 5), (15, 5), (15, 15), (5, 15)], inclusion=False)))
    assert vehicle_outside_fence(fence, latlon(30.0, 30.0)) == []
    inside = vehicle_outside_fence(fence, latlon(10.0, 10.0))
    assert len(inside) == 1 and "stands inside exclusion polygon 1" in inside[0]
    outside = vehicle_outside_fence(fence, latlon(-20.0, 30.0))
    assert len(outside) == 1 and "stands outside inclusion polygon 1" in outside[0]


def test_a_route_within_fence_margin_of_the_fence_is_a_warning() -> None:
    state = safety(FENCE_ACTION=2.0, fence=OLD_FENCE)
    warnings = check_before_arming(state, shed_map(), [(10.0, 10.0), (49.0, 10.0)], FRAME)
    assert len(warnings) == 1 and "within 1.0 m of inclusion polygon 1's edge" in warnings[0]
    assert "FENCE_MARGIN 2 m" in warnings[0]


def test_with_no_home_reported_the_rtl_line_is_a_warning_not_a_guess() -> None:
    state = VehicleSafety(params=PARAMS, fence=OLD_FENCE, home=None)
    warnings = check_before_arming(state, shed_map(), [(10.0, 10.0), (40.0, 10.0)], FRAME)
    assert any("reported no home" in w for w in warnings)


def test_the_zone_polygons_are_the_fence_polygons_in_local_metres() -> None:
    zone = zones_of(OLD_FENCE, FRAME)[0]
    assert zone.polygon is not None
    assert zone.polygon.symmetric_difference(Polygon([(0, 0), (50, 0), (50, 60), (0, 60)])
                                             ).area < 1e-3


def test_the_circular_fence_around_home_is_checked_with_its_radius() -> None:
    state = safety(FENCE_TYPE=2.0, FENCE_RADIUS=50.0, FENCE_ACTION=2.0)
    with pytest.raises(UnsafeRunError) as raised:
        check_before_arming(state, shed_map(), [(10.0, 10.0), (90.0, 10.0)], FRAME)
    text = str(raised.value)
    assert "outside the circular fence (FENCE_RADIUS 50 m around home)" in text
    assert f"{math.sqrt(50.0 ** 2 - 10.0 ** 2) - 10.0:.1f} m along the route" in text
    # Polygons are not enforced without FENCE_TYPE bit 2.
    assert check_before_arming(safety(FENCE_TYPE=2.0, FENCE_ACTION=2.0, fence=OLD_FENCE),
                               shed_map(), [(10.0, 10.0), (90.0, 10.0)], FRAME) == []


def test_what_could_not_be_read_is_said_and_warned_about() -> None:
    state = safety(FENCE_ACTION=2.0, notes=("the vehicle's rally could not be read (x)",))
    assert state.describe()[-1] == "note: the vehicle's rally could not be read (x)"
    assert check_before_arming(state, shed_map(), [(10.0, 10.0), (40.0, 10.0)], FRAME) == [
        "the vehicle's rally could not be read (x)"]


# -- what the vehicle does while the link is lost -------------------------------------------------

def test_the_words_for_a_lost_link_follow_the_gcs_failsafe() -> None:
    assert "off (FS_GCS_ENABLE 0): in AUTO it drives on" in safety(
        FS_GCS_ENABLE=0.0).while_link_lost()
    on = safety(FS_GCS_ENABLE=1.0, FS_ACTION=2.0).while_link_lost()
    assert "(FS_GCS_ENABLE 1)" in on and on.endswith("FS_ACTION 2 (Hold)")
    assert "lets AUTO go on (FS_GCS_ENABLE 2)" in safety(FS_GCS_ENABLE=2.0).while_link_lost()
    unknown = VehicleSafety(params={**PARAMS, "FS_GCS_ENABLE": None}, home=latlon(0.0, 0.0))
    assert "unknown (no FS_GCS_ENABLE)" in unknown.while_link_lost()
