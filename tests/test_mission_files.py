"""The .waypoints, .plan and GeoJSON formats: round trips, compatibility, errors."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map
from rover_nfs.mission import (
    Fence,
    FenceCircle,
    FencePolygon,
    FenceReturnPoint,
    Frame,
    Mission,
    MissionError,
    MissionItem,
    Plan,
    Rally,
    RallyPoint,
    dumps_plan,
    dumps_waypoints,
    first_difference,
    frames_equivalent,
    load_plan,
    load_waypoints,
    loads_plan,
    loads_waypoints,
    map_to_fence,
    route_to_mission,
    save_plan,
    save_waypoints,
)
from rover_nfs.mission.geojson_export import dump_geojson, save_geojson
from rover_nfs.mission.plan_file import dump_plan, parse_plan
from rover_nfs.planning.route import ExactTrace, Route

FRAME = LocalFrame(GeoOrigin(-35.363261, 149.165230, 584.0))
ROUTE = Route(((0.0, 0.0), (25.0, 3.0), (40.0, 30.5), (12.25, 61.0)), "exact", 2.0,
              ExactTrace())
MISSION = route_to_mission(ROUTE, FRAME, alt_m=0.5, speed_m_s=1.5, hold_s=2.0)
FIELD = Map.create([[(10, 10), (20, 10), (20, 20), (10, 20)]],
                   boundary=[(-20, -20), (80, -20), (80, 80), (-20, 80)])
FENCE = map_to_fence(FIELD, clearance_m=2.0, frame=FRAME)


# -- .waypoints -------------------------------------------------------------------------------

def _as_file_frames(mission: Mission) -> Mission:
    """``mission`` with each ``_INT`` frame replaced by its float twin, as files store it."""
    twin = {Frame.GLOBAL_INT: Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT_INT:
            Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_TERRAIN_ALT_INT: Frame.GLOBAL_TERRAIN_ALT}
    return Mission(tuple(replace(i, frame=twin.get(i.frame, i.frame)) for i in mission.items),
                   mission.mission_type, home_seq0=mission.home_seq0)


def test_waypoints_round_trip_is_exact_up_to_the_frames_int_twin(tmp_path: Path) -> None:
    path = tmp_path / "route.waypoints"
    save_waypoints(MISSION, path)
    text = path.read_text()
    assert text.startswith("QGC WPL 110\n0\t1\t0\t16\t")
    assert all(len(line.split("\t")) == 12 for line in text.splitlines()[1:])
    back = load_waypoints(path)
    assert back == _as_file_frames(MISSION)  # every value exact, 6 read as 3
    assert first_difference(MISSION, back, ardupilot=False) is None  # the same mission
    assert dumps_waypoints(back) == text  # and written again, the same file


def test_waypoints_are_written_in_frame_3_as_mission_planner_writes_them() -> None:
    assert [i.frame for i in MISSION.items] == [0, 2, 6, 6, 6]  # home, speed, waypoints
    rows = [line.split("\t") for line in dumps_waypoints(MISSION).splitlines()[1:]]
    assert [int(row[2]) for row in rows] == [0, 2, 3, 3, 3]
    items = tuple(MissionItem(command=16, frame=f, lat_deg=1.0, lon_deg=2.0) for f in
                  (Frame.GLOBAL_INT, Frame.GLOBAL, Frame.GLOBAL_TERRAIN_ALT_INT,
                   Frame.GLOBAL_RELATIVE_ALT))
    rows = [line.split("\t") for line in
            dumps_waypoints(Mission(items, home_seq0=True)).splitlines()[1:]]
    assert [int(row[2]) for row in rows] == [0, 0, 10, 3]


def test_waypoints_file_verifies_against_what_ardupilot_reads_back() -> None:
    from test_mission_verify import ardupilot_read_back

    loaded = loads_waypoints(dumps_waypoints(MISSION))
    # The vehicle stores 3 whether it got 3 (this file) or 6 (the planned mission).
    assert ardupilot_read_back(loaded) == ardupilot_read_back(MISSION)
    assert first_difference(loaded, ardupilot_read_back(loaded)) is None
    assert first_difference(MISSION, ardupilot_read_back(loaded)) is None
    assert [i.frame for i in ardupilot_read_back(loaded).items[2:]] == [3, 3, 3]


def test_waypoints_file_loads_in_pymavlink_mavwp_to_the_same_items(tmp_path: Path) -> None:
    from pymavlink import mavwp

    path = tmp_path / "route.waypoints"
    save_waypoints(MISSION, path)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(MISSION.items)
    for seq, item in enumerate(MISSION.items):
        wp = loader.wp(seq)
        assert (wp.seq, wp.command, wp.autocontinue) == (
            seq, item.command, int(item.autocontinue))
        assert frames_equivalent(wp.frame, item.frame) and wp.frame in (0, 2, 3)
        assert (wp.param1, wp.param2, wp.param3, wp.param4) == (
            item.param1, item.param2, item.param3, item.param4)
        assert (wp.x, wp.y, wp.z) == (item.lat_deg, item.lon_deg, item.alt_m)  # exact
        assert round(wp.x * 1e7) == item.wire_fields().x


def test_mission_planner_style_file_parses() -> None:
    text = ("QGC WPL 110\r\n"
            "0\t1\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t-35.36326100\t149.16523000"
            "\t584.000000\t1\r\n"
            "1 0 3 16 0 0 0 0 -35.36300000 149.16500000 10.000000 1\r\n"  # spaces, as MAVProxy
            "# a comment line\n\n"
            "2\t0\t6\t178\t1\t2.5\t0\t0\t0\t0\t0\t1\n")
    mission = loads_waypoints(text)
    assert mission.home_seq0 and len(mission) == 3
    assert mission.items[1].lat_deg == -35.363 and mission.items[1].frame == 3
    assert mission.items[2].param2 == 2.5


@pytest.mark.parametrize("text, line, field", [
    ("QGC WPL 100\n", 1, None),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\n", 2, None),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n2\t0\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n",
     3, "index"),
    ("QGC WPL 110\n0\t1\t0\t16\tx\t0\t0\t0\t1\t2\t3\t1\n", 2, "param1"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t91\t2\t3\t1\n", 2, "lat_deg"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t7\n", 2, "autocontinue"),
])
def test_waypoints_errors_name_the_line(text: str, line: int, field: str | None) -> None:
    with pytest.raises(MissionError) as info:
        loads_waypoints(text, source="bad.waypoints")
    assert info.value.line == line and info.value.field == field
    assert str(info.value).startswith(f"bad.waypoints: line {line}")


def test_tiny_and_huge_numbers_are_written_exactly_without_exponents() -> None:
    item = MissionItem(command=16, frame=6, param1=2.220446049250313e-16, param2=1e30,
                       alt_m=1.8e-233)
    text = dumps_waypoints(Mission((item,), home_seq0=True))
    assert "e" not in text.split("\n", 1)[1].lower().replace("nan", "")
    assert loads_waypoints(text).items[0] == replace(item, frame=Frame.GLOBAL_RELATIVE_ALT)


def test_waypoints_need_a_home_line() -> None:
    with pytest.raises(MissionError, match="home"):
        dumps_waypoints(MISSION.without_home())


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(
    st.floats(-90, 90), st.floats(-180, 180), st.floats(-1e4, 1e4),
    st.floats(allow_nan=True, allow_infinity=False, width=32), st.booleans()),
    min_size=1, max_size=8))
def test_waypoints_round_trip_any_values(rows) -> None:
    items = tuple(MissionItem(command=16, frame=6, param1=p, lat_deg=lat, lon_deg=lon,
                              alt_m=alt, autocontinue=ac) for lat, lon, alt, p, ac in rows)
    mission = Mission(items, home_seq0=True)
    text = dumps_waypoints(mission)
    back = loads_waypoints(text)
    # The same mission, its frames the float twin the file stores (6 as 3) ...
    assert first_difference(mission, back, ardupilot=False) is None
    assert back.content_hash() == _as_file_frames(mission).content_hash()
    # ... and loading is the fixed point: the file written again is the same text.
    assert dumps_waypoints(back) == text
    for a, b in zip(mission.items, back.items, strict=True):
        assert (a.lat_deg, a.lon_deg, a.alt_m) == (b.lat_deg, b.lon_deg, b.alt_m)
        assert a.param1 == b.param1 or (math.isnan(a.param1) and math.isnan(b.param1))


# -- .plan ------------------------------------------------------------------------------------

def test_plan_follows_qgroundcontrols_schema() -> None:
    rally = Rally((RallyPoint(-35.3632, 149.1652, 20.0),))
    fence = Fence(FENCE.polygons, (FenceCircle((-35.3631, 149.1651), 12.0, True),),
                  FenceReturnPoint(-35.3633, 149.1653, 15.0))
    data = dump_plan(Plan(MISSION, fence, rally))
    assert (data["fileType"], data["version"], data["groundStation"]) == ("Plan", 1,
                                                                         "rover-nfs")
    mission = data["mission"]
    assert mission["version"] == 2 and mission["firmwareType"] == 3
    assert mission["vehicleType"] == 10 and mission["cruiseSpeed"] == 1.5
    assert mission["plannedHomePosition"] == [MISSION.items[0].lat_deg,
                                              MISSION.items[0].lon_deg, 584.0]
    assert len(mission["items"]) == len(MISSION.items) - 1  # home is not an item
    first = mission["items"][0]
    assert set(first) == {"autoContinue", "command", "doJumpId", "frame", "params", "type"}
    assert first["type"] == "SimpleItem" and len(first["params"]) == 7
    assert [i["doJumpId"] for i in mission["items"]] == [1, 2, 3, 4]
    assert mission["items"][1]["frame"] == 3  # the non-INT twin, as QGroundControl writes
    geofence = data["geoFence"]
    assert geofence["version"] == 2 and geofence["breachReturn"] == [-35.3633, 149.1653, 15.0]
    assert [p["version"] for p in geofence["polygons"]] == [1, 1]
    assert geofence["polygons"][0]["inclusion"] is True
    assert geofence["circles"] == [{"circle": {"center": [-35.3631, 149.1651], "radius": 12.0},
                                    "inclusion": True, "version": 1}]
    assert data["rallyPoints"] == {"points": [[-35.3632, 149.1652, 20.0]], "version": 2}


def test_plan_round_trip(tmp_path: Path) -> None:
    plan = Plan(MISSION, FENCE, Rally((RallyPoint(-35.36, 149.16, 30.0),)))
    path = tmp_path / "field.plan"
    save_plan(plan, path)
    back = load_plan(path)
    assert back.rally == plan.rally and back.fence is not None
    assert [(p.vertices, p.inclusion) for p in back.fence.polygons] == [
        (p.vertices, p.inclusion) for p in FENCE.polygons]  # names are not in the format
    assert back.mission.home_seq0 and len(back.mission) == len(MISSION)
    for a, b in zip(MISSION.items, back.mission.items, strict=True):
        assert (a.command, a.param1, a.param2, a.lat_deg, a.lon_deg, a.alt_m) == (
            b.command, b.param1, b.param2, b.lat_deg, b.lon_deg, b.alt_m)
        assert frames_equivalent(a.frame, b.frame)


def test_nan_params_are_null_in_plan() -> None:
    item = MissionItem(command=16, frame=Frame.GLOBAL_RELATIVE_ALT, param4=math.nan,
                       lat_deg=1.0, lon_deg=2.0)
    text = dumps_plan(Plan(Mission((item,)), planned_home=(1.0, 2.0, 3.0)))
    data = json.loads(text)
    assert data["mission"]["items"][0]["params"][3] is None
    assert data["mission"]["plannedHomePosition"] == [1.0, 2.0, 3.0]
    back = loads_plan(text, home_seq0=False)
    assert math.isnan(back.mission.items[0].param4) and back.planned_home == (1.0, 2.0, 3.0)


QGC_DOCUMENTED_EXAMPLE = {  # the example of QGroundControl's plan format documentation
    "fileType": "Plan",
    "geoFence": {"circles": [{"circle": {"center": [47.39756763610029, 8.544649762407738],
                                         "radius": 319.85}, "inclusion": True, "version": 1}],
                 "polygons": [{"inclusion": True, "polygon": [
                     [47.39807773798406, 8.543834631785785],
                     [47.39983519888905, 8.550024648373267],
                     [47.39641100087146, 8.54499282423751],
                     [47.395590322265186, 8.539435808992085]], "version": 1}],
                 "version": 2},
    "groundStation": "QGroundControl",
    "mission": {"cruiseSpeed": 15, "firmwareType": 12, "globalPlanAltitudeMode": 1,
                "hoverSpeed": 5,
                "items": [{"AMSLAltAboveTerrain": None, "Altitude": 50, "AltitudeMode": 0,
                           "autoContinue": True, "command": 22, "doJumpId": 1, "frame": 3,
                           "params": [15, 0, 0, None, 47.3985099, 8.5451002, 50],
                           "type": "SimpleItem"}],
                "plannedHomePosition": [47.3977419, 8.545594, 487.989],
                "vehicleType": 2, "version": 2},
    "rallyPoints": {"points": [[47.39760401, 8.5509154, 50], [47.39902017, 8.54263274, 50]],
                    "version": 2},
    "version": 1,
}


def test_qgroundcontrols_documented_example_loads() -> None:
    plan = parse_plan(QGC_DOCUMENTED_EXAMPLE)
    home, takeoff = plan.mission.items
    assert (home.lat_deg, home.alt_m) == (47.3977419, 487.989) and home.frame == Frame.GLOBAL
    assert takeoff.command == 22 and math.isnan(takeoff.param4) and takeoff.alt_m == 50
    assert plan.fence.circles[0].radius_m == 319.85 and len(plan.fence.polygons[0].vertices) == 4
    assert len(plan.rally.points) == 2


@pytest.mark.parametrize("change, field", [
    (lambda d: d.update(fileType="Mission"), "fileType"),
    (lambda d: d["mission"]["items"][0].update(type="ComplexItem"), "mission.items[0].type"),
    (lambda d: d["mission"]["items"][0]["params"].pop(), "mission.items[0].params"),
    (lambda d: d["mission"]["items"][0].update(autoContinue=1),
     "mission.items[0].autoContinue"),
    (lambda d: d["geoFence"]["polygons"][0].update(version=2), "geoFence.polygons[0].version"),
    (lambda d: d["mission"].pop("plannedHomePosition"), "mission.plannedHomePosition"),
    (lambda d: d["rallyPoints"]["points"][1].pop(), "rallyPoints.points[1]"),
])
def test_plan_errors_name_the_key(change, field: str) -> None:
    data = json.loads(json.dumps(QGC_DOCUMENTED_EXAMPLE))
    change(data)
    with pytest.raises(MissionError) as info:
        parse_plan(data)
    assert info.value.field == field


def test_plan_text_errors_carry_the_source() -> None:
    with pytest.raises(MissionError) as info:
        loads_plan("{not json", source="x.plan")
    assert info.value.source == "x.plan" and info.value.line == 1


# -- GeoJSON ----------------------------------------------------------------------------------

def test_geojson_is_lon_lat_with_closed_counter_clockwise_rings(tmp_path: Path) -> None:
    fence = Fence(FENCE.polygons, (FenceCircle((-35.3631, 149.1651), 5.0, False),))
    data = dump_geojson(MISSION, fence=fence, rally=Rally((RallyPoint(-35.36, 149.16, 9.0),)))
    assert data["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in data["features"]]
    # DO_CHANGE_SPEED has no position: home and the three waypoints only
    assert kinds[0] == "route" and kinds.count("waypoint") == 3 and kinds.count("home") == 1
    assert kinds.count("fence_inclusion") == 1 and kinds.count("fence_exclusion") == 1
    assert "fence_circle_exclusion" in kinds and "rally_point" in kinds
    line = data["features"][0]["geometry"]["coordinates"]
    positional = [i for i in MISSION.items if i.command == 16]
    assert line == [[i.lon_deg, i.lat_deg] for i in positional]  # lon first
    for feature in data["features"]:
        if feature["geometry"]["type"] != "Polygon":
            continue
        ring = feature["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1]
        area2 = sum(a[0] * b[1] - b[0] * a[1] for a, b in itertools.pairwise(ring))
        assert area2 > 0  # counter-clockwise exterior (RFC 7946 §3.1.6)
        assert all(140 < lon < 160 and -40 < lat < -30 for lon, lat in ring)
    path = tmp_path / "out.geojson"
    save_geojson(MISSION, path, fence=fence)
    assert json.loads(path.read_text())["features"][0]["properties"]["kind"] == "route"


def test_fence_polygon_needs_three_vertices() -> None:
    from rover_nfs.mission import FenceError

    with pytest.raises(FenceError):
        FencePolygon(((1.0, 2.0), (1.0, 2.1), (1.0, 2.0)), inclusion=True)
