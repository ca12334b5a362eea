"""QGroundControl .plan geofences: zones to obstacles and boundary, circles, origin, round trip."""

from __future__ import annotations

import copy
import doctest
import json
import math
from pathlib import Path
from typing import Any

import pytest
import shapely

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import qgc_plan
from rover_nfs.maps.model import Map
from rover_nfs.maps.qgc_plan import circle_polygon, dump_qgc_plan_geofence, parse_qgc_plan

DATA = Path(__file__).parent / "data" / "maps"
HOME = GeoOrigin(-35.363261, 149.16523, 584.09)
FRAME = LocalFrame(HOME)


def latlon(x_east_m: float, y_north_m: float) -> list[float]:
    lat, lon = FRAME.to_latlon(x_east_m, y_north_m)
    return [float(lat), float(lon)]


def polygon_zone(inclusion: bool, *points: tuple[float, float]) -> dict[str, Any]:
    return {"inclusion": inclusion, "polygon": [latlon(x, y) for x, y in points], "version": 1}


def circle_zone(inclusion: bool, center: tuple[float, float], radius_m: float) -> dict[str, Any]:
    return {"circle": {"center": latlon(*center), "radius": radius_m}, "inclusion": inclusion,
            "version": 1}


def plan(polygons: list[Any] | None = None, circles: list[Any] | None = None,
         home: list[float] | None = None, items: list[Any] | None = None) -> dict[str, Any]:
    data: dict[str, Any] = {
        "fileType": "Plan",
        # Deep copies, so that a test that breaks its plan cannot break BOX for the others.
        "geoFence": {"circles": copy.deepcopy(circles or []),
                     "polygons": copy.deepcopy(polygons or []), "version": 2},
        "groundStation": "QGroundControl",
        "mission": {"firmwareType": 3, "items": copy.deepcopy(items or []), "vehicleType": 10,
                    "version": 2,
                    "plannedHomePosition": home or [HOME.lat_deg, HOME.lon_deg, HOME.alt_m]},
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return data


BOX = polygon_zone(True, (-100, -100), (100, -100), (100, 100), (-100, 100))


def bad(data: object) -> MapError:
    with pytest.raises(MapError) as info:
        parse_qgc_plan(data, source="field.plan")
    assert info.value.source == "field.plan"
    return info.value


def test_doctests() -> None:
    assert doctest.testmod(qgc_plan).failed == 0


def test_sample_file() -> None:
    m = parse_qgc_plan(json.loads((DATA / "field.plan").read_text(encoding="utf-8")))
    assert m.origin == HOME
    assert [o.id for o in m.obstacles] == ["exclusion-polygon-1", "exclusion-circle-1"]
    assert m.boundary is not None
    assert m.boundary.area == pytest.approx(277.98 * 227.2, rel=0.01)  # 0.0025° x 0.0025°
    assert all(m.boundary.contains(o.polygon) for o in m.obstacles)
    assert len(m.obstacles[1].polygon.exterior.coords) == 16 + 1
    # The mission gives the ends: home (the origin) and its one NAV_WAYPOINT.
    assert m.start == (0.0, 0.0) and m.start_source == "mission.plannedHomePosition"
    assert m.goal is not None
    goal_x, goal_y = FRAME.to_local(-35.3624, 149.1660)
    assert m.goal == pytest.approx((float(goal_x), float(goal_y)), abs=1e-9)
    assert m.goal_source == "mission.items[0], the mission's waypoint"
    assert m.origin_source == "mission.plannedHomePosition"
    # Its breach return and rally point are no obstacles, and said so with their positions.
    assert m.notes == (
        "the fence's return point (lat -35.3632000, lon 149.1652000) is no obstacle; "
        "ArduPilot Rover does not use it",
        "rally point 1 (lat -35.3625000, lon 149.1645000) is no obstacle")


def test_positions_are_lat_lon() -> None:
    m = parse_qgc_plan(plan([polygon_zone(False, (0, 100), (10, 100), (10, 110))]))
    min_x, min_y, max_x, max_y = m.obstacles[0].polygon.bounds
    assert (min_x, min_y, max_x, max_y) == pytest.approx((0, 100, 10, 110), abs=1e-6)


def test_exclusion_circle_becomes_a_polygon_containing_the_circle() -> None:
    radius_m = 12.5
    m = parse_qgc_plan(plan(circles=[circle_zone(False, (30.0, -20.0), radius_m)]))
    polygon = m.obstacles[0].polygon
    center = shapely.Point(30.0, -20.0)
    assert polygon.contains(center)
    # Every point of the circle is inside or on the polygon: the nearest edge is >= r away.
    assert polygon.exterior.distance(center) >= radius_m * (1 - 1e-9)
    assert polygon.buffer(1e-6).contains(center.buffer(radius_m, quad_segs=256))
    # ...and not much more: a circumscribed 16-gon has area 16 tan(pi/16) r^2.
    assert polygon.area == pytest.approx(16 * math.tan(math.pi / 16) * radius_m**2, rel=1e-6)
    assert m.obstacles[0].id == "exclusion-circle-1"


def test_inclusion_circle_becomes_an_inscribed_boundary() -> None:
    radius_m = 80.0
    m = parse_qgc_plan(plan(circles=[circle_zone(True, (5.0, 5.0), radius_m)]))
    assert m.boundary is not None
    assert center_distances(m.boundary, (5.0, 5.0)) == pytest.approx([radius_m] * 16, rel=1e-9)
    assert shapely.Point(5.0, 5.0).buffer(radius_m * (1 + 1e-9), quad_segs=256).contains(
        m.boundary)


def center_distances(polygon: shapely.Polygon, center: tuple[float, float]) -> list[float]:
    return [math.dist(p, center) for p in list(polygon.exterior.coords)[:-1]]


def test_circle_sides_can_be_chosen() -> None:
    m = parse_qgc_plan(plan(circles=[circle_zone(False, (0.0, 0.0), 5.0)]), circle_sides=64)
    assert len(m.obstacles[0].polygon.exterior.coords) == 64 + 1
    with pytest.raises(ValueError):
        parse_qgc_plan(plan(), circle_sides=2)


@pytest.mark.parametrize("sides", [3, 4, 7, 16, 33])
def test_circle_polygon_circumscribes_and_inscribes(sides: int) -> None:
    outer = shapely.Polygon(circle_polygon((1.0, 2.0), 3.0, sides=sides, circumscribe=True))
    inner = shapely.Polygon(circle_polygon((1.0, 2.0), 3.0, sides=sides, circumscribe=False))
    assert outer.exterior.is_ccw and inner.exterior.is_ccw
    assert outer.exterior.distance(shapely.Point(1.0, 2.0)) == pytest.approx(3.0)
    assert max(center_distances(inner, (1.0, 2.0))) == pytest.approx(3.0)
    assert outer.contains(inner)


def test_inclusion_polygon_becomes_the_boundary_and_ids_count_per_kind() -> None:
    m = parse_qgc_plan(plan(
        [polygon_zone(False, (0, 0), (5, 0), (5, 5)), BOX,
         polygon_zone(False, (20, 0), (25, 0), (25, 5))],
        [circle_zone(False, (-50, -50), 3.0)]))
    assert m.boundary is not None and m.boundary.area == pytest.approx(200 * 200, rel=1e-6)
    assert [o.id for o in m.obstacles] == [
        "exclusion-polygon-1", "exclusion-polygon-2", "exclusion-circle-1"]


def test_origin_falls_back_to_the_fence_bounding_box_centre() -> None:
    data = plan([BOX])
    del data["mission"]
    m = parse_qgc_plan(data)
    assert m.origin is not None and m.origin.alt_m == 0.0
    assert m.origin_source == "the centre of the fence zones' bounding box, at altitude 0"
    assert m.start is None and m.start_source is None and m.goal is None
    assert m.boundary is not None
    min_x, min_y, max_x, max_y = m.boundary.bounds
    assert ((min_x + max_x) / 2, (min_y + max_y) / 2) == pytest.approx((0.0, 0.0), abs=0.01)


def test_home_without_altitude_is_accepted() -> None:
    m = parse_qgc_plan(plan([BOX], home=[HOME.lat_deg, HOME.lon_deg]))
    assert m.origin == GeoOrigin(HOME.lat_deg, HOME.lon_deg, 0.0)


def test_plan_with_home_but_no_fence_is_an_empty_map() -> None:
    data = plan()
    del data["geoFence"]
    m = parse_qgc_plan(data)
    assert m.origin == HOME and m.obstacles == () and m.boundary is None


def test_extra_keys_from_qgc_and_its_forks_are_ignored() -> None:
    data = plan([{**BOX, "fenceAction": 0, "maxAltitude": 120}])
    data["geoFence"]["breachReturn"] = [HOME.lat_deg, HOME.lon_deg, 10.0]
    assert parse_qgc_plan(data).boundary is not None


def sample_map() -> Map:
    return Map.create(
        [[(0, 0), (2, 0), (2, 1), (0, 1)], [(30.5, 10.25), (41.0, 12.0), (35.0, 25.0)]],
        boundary=[(-120, -80), (150, -80), (150, 90), (-120, 90)],
        origin=HOME,
    )


def test_round_trip_is_within_1_mm() -> None:
    m = sample_map()
    again = parse_qgc_plan(json.loads(json.dumps(dump_qgc_plan_geofence(m), allow_nan=False)))
    assert again.origin == m.origin
    assert m.boundary is not None and again.boundary is not None
    assert shapely.hausdorff_distance(m.boundary, again.boundary) < 1e-3
    assert len(again.obstacles) == len(m.obstacles)
    for a, b in zip(m.obstacles, again.obstacles, strict=True):
        assert shapely.hausdorff_distance(a.polygon, b.polygon) < 1e-3
        assert len(a.polygon.exterior.coords) == len(b.polygon.exterior.coords)


def test_dump_is_a_minimal_plan_qgc_loads() -> None:
    data = dump_qgc_plan_geofence(sample_map())
    assert data["fileType"] == "Plan" and data["version"] == 1
    mission = data["mission"]
    # The keys QGroundControl's mission loader requires, for an ArduPilot rover.
    assert mission["version"] == 2 and mission["items"] == []
    assert mission["firmwareType"] == 3 and mission["vehicleType"] == 10
    assert mission["plannedHomePosition"] == [HOME.lat_deg, HOME.lon_deg, HOME.alt_m]
    fence = data["geoFence"]
    assert fence["version"] == 2 and fence["circles"] == []
    assert [p["inclusion"] for p in fence["polygons"]] == [True, False, False]
    for zone in fence["polygons"]:
        assert zone["version"] == 1
        # Documented winding is clockwise: in (lon, lat) that is a clockwise ring.
        assert not shapely.LinearRing([(lon, lat) for lat, lon in zone["polygon"]]).is_ccw
    assert data["rallyPoints"] == {"points": [], "version": 2}


def test_dump_without_origin_is_an_error() -> None:
    with pytest.raises(MapError) as info:
        dump_qgc_plan_geofence(Map.create([[(0, 0), (1, 0), (1, 1)]]))
    assert info.value.field == "origin"


def test_input_is_not_modified() -> None:
    data = plan([BOX], [circle_zone(False, (0, 0), 3)])
    before = copy.deepcopy(data)
    parse_qgc_plan(data)
    assert data == before


# --- bad input: one test per case ----------------------------------------------------------


def test_not_an_object() -> None:
    err = bad([BOX])
    assert "JSON object" in err.reason


def test_wrong_file_type() -> None:
    data = plan()
    data["fileType"] = "Mission"
    err = bad(data)
    assert err.field == "fileType" and err.value == "Mission"


def test_unsupported_plan_version() -> None:
    data = plan([BOX])
    data["version"] = 2
    err = bad(data)
    assert err.field == "version" and err.value == 2


def test_unknown_geofence_version() -> None:
    data = plan([BOX])
    data["geoFence"]["version"] = 3
    err = bad(data)
    assert err.field == "geoFence.version" and err.value == 3


def test_geofence_version_1_is_one_inclusion_polygon_and_its_breach_return() -> None:
    # As QGroundControl's GeoFenceController::save wrote it (2016-2017): "version": 1, the
    # breach return point as [lat, lon], and QGCMapPolygon::saveToJson's "polygon" of
    # [lat, lon] pairs, the one (inclusion) polygon of the fences of that time.
    data = plan()
    data["geoFence"] = {"breachReturn": latlon(10, 20), "polygon": BOX["polygon"],
                        "version": 1}
    m = parse_qgc_plan(data)
    assert m.boundary is not None and m.boundary.area == pytest.approx(200 * 200, rel=1e-6)
    assert m.obstacles == ()
    # The breach return point is not a zone; QGroundControl kept it, and so do the notes.
    (lat_deg, lon_deg) = latlon(10, 20)
    assert m.notes[0].startswith(f"the fence's return point (lat {lat_deg:.7f}, lon "
                                 f"{lon_deg:.7f}) is no obstacle")
    v2 = parse_qgc_plan(plan([BOX]))
    assert m.boundary.equals_exact(v2.boundary, 1e-9)
    empty = plan()
    empty["geoFence"] = {"polygon": [], "version": 1}
    assert parse_qgc_plan(empty).boundary is None


def test_geofence_version_1_bad_vertex_names_its_field() -> None:
    data = plan()
    data["geoFence"] = {"polygon": [latlon(0, 0), latlon(10, 0), "x"], "version": 1}
    assert bad(data).field == "geoFence.polygon[2]"


def test_polygons_not_a_list() -> None:
    data = plan()
    data["geoFence"]["polygons"] = BOX
    err = bad(data)
    assert err.field == "geoFence.polygons"


def test_two_inclusion_polygons_are_their_intersection() -> None:
    # BOX is -100..100 m square; the second zone overlaps its east half.
    m = parse_qgc_plan(plan([BOX, polygon_zone(True, (0, -150), (150, -150), (150, 150),
                                               (0, 150))]))
    assert m.boundary is not None
    min_x, min_y, max_x, max_y = m.boundary.bounds
    assert (min_x, min_y, max_x, max_y) == pytest.approx((0, -100, 100, 100), abs=0.01)
    assert ("the boundary is the intersection of the 2 inclusion zones "
            "(geoFence.polygons[0].polygon, geoFence.polygons[1].polygon): ArduPilot keeps "
            "the vehicle inside all of them") in m.notes


def test_inclusion_polygon_and_inclusion_circle_are_their_intersection() -> None:
    m = parse_qgc_plan(plan([BOX], [circle_zone(True, (100, 0), 50)]))
    assert m.boundary is not None and m.boundary_circle is None
    min_x, _min_y, max_x, _max_y = m.boundary.bounds
    # The circle's inscribed 16-gon, cut by the box's east edge.
    assert (min_x, max_x) == pytest.approx((100 - 50 * math.cos(math.pi / 16), 100), abs=0.01)
    assert "a circle among them taken as the inscribed polygon" in m.notes[0]


def test_inclusion_zones_with_nothing_in_common_name_them() -> None:
    err = bad(plan([BOX, polygon_zone(True, (300, 0), (350, 0), (350, 50))]))
    assert err.field == "geoFence.polygons[0].polygon"
    assert ("the 2 inclusion zones (geoFence.polygons[0].polygon, "
            "geoFence.polygons[1].polygon) have no ground in common") in err.reason


def test_inclusion_zones_meeting_in_two_pieces_are_refused() -> None:
    # A U-shaped zone over a bar: they overlap in its two arms.
    u_shape = polygon_zone(True, (-90, -90), (90, -90), (90, 90), (50, 90), (50, -50),
                           (-50, -50), (-50, 90), (-90, 90))
    bar = polygon_zone(True, (-95, 60), (95, 60), (95, 80), (-95, 80))
    err = bad(plan([u_shape, bar]))
    assert "intersection of the 2 inclusion zones" in err.reason
    assert "is in 2 pieces" in err.reason


def test_inclusion_not_a_boolean() -> None:
    err = bad(plan([{**BOX, "inclusion": 1}]))
    assert err.field == "geoFence.polygons[0].inclusion" and err.value == 1


def test_inclusion_missing() -> None:
    zone = dict(BOX)
    del zone["inclusion"]
    err = bad(plan([zone]))
    assert err.field == "geoFence.polygons[0]" and "'inclusion'" in err.reason


def test_zero_radius() -> None:
    err = bad(plan(circles=[circle_zone(False, (0, 0), 0.0)]))
    assert err.field == "geoFence.circles[0].circle.radius" and err.value == 0.0


def test_nan_radius() -> None:
    text = json.dumps(plan(circles=[circle_zone(False, (0, 0), 1.5)])).replace("1.5", "NaN")
    err = bad(json.loads(text))
    assert err.field == "geoFence.circles[0].circle.radius" and "finite" in err.reason


def test_infinite_vertex() -> None:
    data = plan([BOX])
    data["geoFence"]["polygons"][0]["polygon"][2][1] = math.inf
    err = bad(data)
    assert err.field == "geoFence.polygons[0].polygon[2][1]"


def test_string_radius() -> None:
    err = bad(plan(circles=[{**circle_zone(False, (0, 0), 1), "circle": {
        "center": latlon(0, 0), "radius": "5 m"}}]))
    assert err.field == "geoFence.circles[0].circle.radius" and "string" in err.reason


def test_circle_center_wrong_type() -> None:
    err = bad(plan(circles=[{**circle_zone(False, (0, 0), 1), "circle": {
        "center": {"lat": 1, "lon": 2}, "radius": 5}}]))
    assert err.field == "geoFence.circles[0].circle.center"


def test_latitude_out_of_range() -> None:
    err = bad(plan([{"inclusion": False, "polygon": [[-95.0, 149.0], [-35.0, 149.0],
                                                      [-35.0, 149.1]], "version": 1}]))
    assert err.field == "geoFence.polygons[0].polygon[0][0]" and err.value == -95.0
    assert "[lat, lon]" in err.reason


def test_longitude_out_of_range() -> None:
    err = bad(plan(home=[-35.0, 200.0, 0.0]))
    assert err.field == "mission.plannedHomePosition[1]" and err.value == 200.0


def test_polygon_with_fewer_than_three_points() -> None:
    err = bad(plan([polygon_zone(False, (0, 0), (5, 0))]))
    assert err.field == "geoFence.polygons[0].polygon" and "3" in err.reason


def test_self_intersecting_polygon() -> None:
    err = bad(plan([polygon_zone(False, (0, 0), (9, 9), (9, 0), (0, 9))]))
    assert err.field == "geoFence.polygons[0].polygon" and "not simple" in err.reason


def test_zero_area_polygon() -> None:
    line = {"inclusion": False, "polygon": [[-35.0, 149.0], [-35.0, 149.001], [-35.0, 149.002]],
            "version": 1}
    err = bad(plan([line], home=[-35.0, 149.001, 0.0]))
    assert err.field == "geoFence.polygons[0].polygon" and "zero area" in err.reason


def test_neither_fence_nor_home() -> None:
    data = plan()
    del data["mission"]
    err = bad(data)
    assert "neither" in err.reason


def test_home_far_from_the_fence() -> None:
    err = bad(plan([BOX], home=[0.0, 0.0, 0.0]))
    assert err.field == "geoFence.polygons[0].polygon[0]"
    assert "plannedHomePosition" in err.reason


# --- the mission's ends: start at home, goal at the last waypoint --------------------------


def item(command: int, at: tuple[float, float] | None, frame: int = 3,
         params: list[Any] | None = None) -> dict[str, Any]:
    """A SimpleItem at local ``at`` (``None``: no position, as QGroundControl writes it)."""
    lat, lon = latlon(*at) if at is not None else (None, None)
    return {"AMSLAltAboveTerrain": None, "Altitude": 0, "AltitudeMode": 1, "autoContinue": True,
            "command": command, "doJumpId": 1, "frame": frame, "type": "SimpleItem",
            "params": params if params is not None else [0, 0, 0, None, lat, lon, 0]}


def test_goal_is_the_last_item_with_a_position() -> None:
    m = parse_qgc_plan(plan([BOX], items=[
        item(16, (10.0, 20.0)),
        item(82, (30.0, -40.0)),  # NAV_SPLINE_WAYPOINT
        item(178, None, frame=2, params=[1, 2.5, -1, 0, 0, 0, 0]),  # DO_CHANGE_SPEED
        item(20, None, frame=2),  # RETURN_TO_LAUNCH
    ]))
    assert m.start == (0.0, 0.0)
    assert m.goal == pytest.approx((30.0, -40.0), abs=1e-6)
    assert m.goal_source == ("mission.items[1], the last of 2 mission waypoints; the route does "
                             "not visit the others; --visit with this file visits them all")


@pytest.mark.parametrize(
    ("last", "why"),
    [
        (item(16, None), "null latitude and longitude"),
        (item(16, None, params=[0, 0, 0, 0, 0.0, 0.0, 0]), "0, 0 is MAVLink's 'here'"),
        (item(16, None, frame=1, params=[0, 0, 0, 0, 500.0, 20.0, 0]), "a local frame: metres"),
        (item(183, None, frame=2, params=[1, 1500, 0, 0, -35.0, 149.0, 0]), "DO_SET_SERVO"),
        ({"type": "ComplexItem", "complexItemType": "survey"}, "a complex item"),
    ],
)
def test_items_without_a_place_of_their_own_are_not_the_goal(last: dict[str, Any],
                                                              why: str) -> None:
    m = parse_qgc_plan(plan([BOX], items=[item(16, (10.0, 20.0)), last]))
    assert m.goal == pytest.approx((10.0, 20.0), abs=1e-6), why
    assert m.goal_source == "mission.items[0], the mission's waypoint"


def test_a_complex_item_after_the_goal_is_noted() -> None:
    m = parse_qgc_plan(plan([BOX], items=[
        {"type": "ComplexItem", "complexItemType": "CorridorScan"},
        item(16, (10.0, 20.0)),
        {"type": "ComplexItem", "complexItemType": "survey"}]))
    assert m.notes == ("mission.items[2] (survey): complex mission items (after the goal) are "
                       "not read; the goal is the last simple waypoint",)


def test_mission_without_positions_gives_a_start_only() -> None:
    m = parse_qgc_plan(plan([BOX], items=[item(20, None, frame=2)]))
    assert m.start == (0.0, 0.0) and m.goal is None and m.goal_source is None
    assert m.notes == ()


def test_a_mission_of_complex_items_alone_says_it_gives_no_goal() -> None:
    m = parse_qgc_plan(plan([BOX], items=[{"type": "ComplexItem"}]))
    assert m.goal is None
    assert m.notes == ("mission.items[0]: complex mission items are not read, so the mission "
                       "gives no goal",)


def test_dumped_geofence_reads_back_starting_at_its_origin() -> None:
    m = Map.create([[(0, 0), (2, 0), (2, 1)]], start=(5.0, 5.0), origin=HOME)
    again = parse_qgc_plan(dump_qgc_plan_geofence(m))
    assert again.start == (0.0, 0.0) and again.goal is None  # as the module docstring says
    assert again.origin_source == "mission.plannedHomePosition"


def test_goal_far_from_home_names_the_item() -> None:
    err = bad(plan([BOX], items=[item(16, None, params=[0, 0, 0, 0, -35.0, 150.0, 0])]))
    assert err.field == "mission.items[0].params" and "km from the map origin" in err.reason
    assert "mission.plannedHomePosition" in err.reason


@pytest.mark.parametrize(
    ("bad_item", "field", "words"),
    [
        ({**item(16, (1, 1)), "command": "16"}, "mission.items[0].command", "string"),
        ({**item(16, (1, 1)), "frame": 3.5}, "mission.items[0].frame", "whole number"),
        (item(16, None, params=[0, 0, 0]), "mission.items[0].params", "7 params"),
        (item(16, None, params=[0, 0, 0, 0, -95.0, 149.0, 0]), "mission.items[0].params[4]",
         "latitude"),
        (item(16, None, params=[0, 0, 0, 0, -35.0, "149", 0]), "mission.items[0].params[5]",
         "string"),
        ({"command": 16}, "mission.items[0]", "'type'"),
        ([16], "mission.items[0]", "JSON object"),
    ],
)
def test_bad_mission_items(bad_item: Any, field: str, words: str) -> None:
    err = bad(plan([BOX], items=[bad_item]))
    assert err.field == field and words in err.reason


def test_mission_items_not_a_list() -> None:
    data = plan([BOX])
    data["mission"]["items"] = {"0": item(16, (1, 1))}
    assert bad(data).field == "mission.items"


def test_position_written_lon_lat_is_said_to_look_swapped() -> None:
    lat, lon = latlon(10.0, 10.0)
    err = bad(plan([{"inclusion": False, "polygon": [[lon, lat], latlon(20, 10), latlon(20, 20)],
                     "version": 1}]))
    assert err.field == "geoFence.polygons[0].polygon[0][0]" and err.value == lon
    assert f"the position [{lon!r}, {lat!r}] looks written [lon, lat]" in err.reason
    assert "a QGroundControl .plan is [lat, lon]: swap the two values" in err.reason


def test_a_point_that_would_be_near_home_swapped_is_said_to_look_swapped() -> None:
    # Near (45, 45.4) both orders are valid positions, 60 km apart: the range check cannot
    # tell, the distance to home can.
    home = [45.0, 45.4, 0.0]
    frame = LocalFrame(GeoOrigin(*home))
    zone = [[float(v) for v in frame.to_latlon(x, y)] for x, y in ((0, 0), (10, 0), (10, 10))]
    zone[1] = zone[1][::-1]
    err = bad(plan([{"inclusion": False, "polygon": zone, "version": 1}], home=home))
    assert err.field == "geoFence.polygons[0].polygon[1]"
    assert "km from the map origin" in err.reason and "swap the two values" in err.reason


def test_home_written_lon_lat_is_said_to_look_swapped() -> None:
    err = bad(plan([BOX], home=[HOME.lon_deg, HOME.lat_deg, 0.0]))
    assert err.field == "mission.plannedHomePosition[0]"
    assert "of the planned home looks written [lon, lat]" in err.reason


def test_circles_are_kept_as_circles_and_written_back_as_circles() -> None:
    m = parse_qgc_plan(plan(circles=[circle_zone(True, (0.0, 0.0), 90.0),
                                     circle_zone(False, (30.0, -20.0), 12.5)]))
    assert m.boundary_circle is not None
    assert m.boundary_circle.center == pytest.approx((0.0, 0.0), abs=1e-6)
    assert m.boundary_circle.radius_m == 90.0
    (pole,) = m.obstacles
    assert pole.circle is not None and pole.circle.radius_m == 12.5
    assert pole.circle.center == pytest.approx((30.0, -20.0), abs=1e-6)
    written = dump_qgc_plan_geofence(m)["geoFence"]
    assert written["polygons"] == []
    assert [(c["inclusion"], c["circle"]["radius"]) for c in written["circles"]] == [
        (True, 90.0), (False, 12.5)]
    again = parse_qgc_plan(dump_qgc_plan_geofence(m))
    assert again.boundary_circle is not None and again.boundary_circle.radius_m == 90.0
    assert again.boundary_circle.center == pytest.approx(m.boundary_circle.center, abs=1e-6)
    assert again.obstacles[0].circle is not None
    assert again.obstacles[0].circle.center == pytest.approx(pole.circle.center, abs=1e-6)
    assert again.obstacles[0].polygon.equals_exact(pole.polygon, 1e-6)
