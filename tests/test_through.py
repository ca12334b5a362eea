"""``mission --through``: a user's mission routed around the map's obstacles.

The routed missions are checked by running them as ArduPilot Rover would (:func:`drive`: jump
counters, loiter circles entered along the line through their centre), independently of how
the router reasons about the legs, and every driven segment is measured with shapely against
the map's true obstacles and boundary.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, box

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import NoRouteError
from rover_nfs.examples import load_example
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.mission import (
    Frame,
    Mission,
    MissionError,
    MissionItem,
    Plan,
    dumps_plan,
    dumps_waypoints,
    load_mission_file,
    loads_plan,
    loads_waypoints,
)
from rover_nfs.mission.through import (
    ThroughResult,
    route_mission_through,
    rover_circle_radius_m,
    rover_circle_turns,
)
from rover_nfs.planning import prepare
from rover_nfs.testing import random_field

MAP = Map(obstacles=[Obstacle("shed", box(20, -5, 30, 5)), Obstacle("tank", box(60, 10, 70, 30)),
                     Obstacle("hut", box(35, 30, 45, 40))],
          boundary=box(-20, -40, 120, 60), origin=GeoOrigin(52.0, 5.0, 10.0))
FRAME = LocalFrame(GeoOrigin(52.0, 5.0, 10.0))
CLEARANCE_M = 1.0
PREPARED = prepare(MAP, CLEARANCE_M)
#: Positions travel as 1e-7° (about 1 cm): inserted waypoints may sit that much inside.
WIRE_M = 0.02

HOME = MissionItem(command=16, frame=0, lat_deg=52.0, lon_deg=5.0, alt_m=10.0)
SERVO = MissionItem(command=183, frame=2, param1=9, param2=1500)
SPEED = MissionItem.change_speed(1.5)


def latlon(x: float, y: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x, y)
    return float(lat), float(lon)


def local(item: MissionItem, frame: LocalFrame = FRAME) -> tuple[float, float]:
    x, y = frame.to_local(item.lat_deg, item.lon_deg)
    return float(x), float(y)


def wp(x: float, y: float, alt_m: float = 0.0, frame: int = Frame.GLOBAL_RELATIVE_ALT,
       **kw: float) -> MissionItem:
    lat, lon = latlon(x, y)
    return MissionItem.waypoint(lat, lon, alt_m, frame=frame, **kw)


def loiter_turns(x: float, y: float, radius_m: float, turns: float) -> MissionItem:
    lat, lon = latlon(x, y)
    return MissionItem(command=18, frame=3, param1=turns, param3=radius_m, lat_deg=lat,
                       lon_deg=lon)


def jump(target: int, repeat: int) -> MissionItem:
    return MissionItem(command=177, frame=2, param1=target, param2=repeat)


def drive(mission: Mission, start: tuple[float, float], frame: LocalFrame = FRAME
          ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The straight segments the rover drives, running the mission as Rover does: DO_JUMP
    with its counter (reset when exhausted), NAV_LOITER_TURNS entered along the line from
    the rover through the centre and left where its turns end, RTL straight home."""
    segments = []
    here = start
    counts: dict[int, int] = {}
    seq = 1 if mission.home_seq0 else 0
    for _ in range(10_000):
        if seq >= len(mission.items):
            return segments
        item = mission.items[seq]
        if item.command == 177:
            runs = counts.get(seq, 0)
            if item.param2 == -1 or runs < item.param2:
                counts[seq] = runs + 1
                seq = int(item.param1)
            else:
                counts[seq] = 0
                seq += 1
            continue
        if item.command in (16, 17, 19) and (item.lat_deg, item.lon_deg) != (0.0, 0.0):
            there = local(item, frame)
            segments.append((here, there))
            here = there
        elif item.command == 20:
            segments.append((here, local(mission.items[0], frame)))
            here = segments[-1][1]
        elif item.command == 18:
            c = local(item, frame)
            r = rover_circle_radius_m(item.param3)
            angle = math.atan2(here[1] - c[1], here[0] - c[0])
            entry = (c[0] + r * math.cos(angle), c[1] + r * math.sin(angle))
            segments.append((here, entry))
            angle -= math.copysign(1.0, item.param3 or 1.0) * 2 * math.pi * rover_circle_turns(
                item.param1)
            here = (c[0] + r * math.cos(angle), c[1] + r * math.sin(angle))
        seq += 1
    raise AssertionError("the mission does not end")


def assert_clear(segments, map_: Map = MAP, clearance_m: float = CLEARANCE_M) -> None:
    assert map_.boundary is not None
    inner = map_.boundary.buffer(-(clearance_m - WIRE_M))
    for p, q in segments:
        line = LineString([p, q]) if p != q else Point(p)
        for o in map_.obstacles:
            assert line.distance(o.polygon) >= clearance_m - WIRE_M, (p, q, o.id)
        assert inner.covers(line), (p, q)


def assert_items_kept(original: Mission, result: ThroughResult) -> None:
    """Every input item is at its new seq, the same on the wire but for renumbered jumps;
    everything else is an inserted NAV_WAYPOINT."""
    out = result.mission
    assert len(result.new_seq) == len(original.items)
    assert list(result.new_seq) == sorted(result.new_seq)
    for old, new in enumerate(result.new_seq):
        before, after = original.items[old], out.items[new]
        if before.command == 177:
            assert after.param1 == result.new_seq[int(before.param1)]
            after = replace(after, param1=before.param1)
        # The wire bytes (NaN equal to NaN, as a vehicle stores it).
        assert after.canonical_bytes(0, 0) == before.canonical_bytes(0, 0)
    inserted = set(range(len(out.items))) - set(result.new_seq)
    assert all(out.items[k].command == 16 and out.items[k].param1 == 0 for k in inserted)
    assert len(inserted) == sum(len(i.points) for i in result.insertions)


def test_a_clear_mission_comes_back_unchanged() -> None:
    mission = Mission((HOME, SPEED, wp(0, 50), SERVO, wp(50, 55), wp(100, 50), jump(2, 3),
                       wp(100, -30)), home_seq0=True)
    result = route_mission_through(mission, PREPARED, FRAME)
    assert result.insertions == ()
    assert result.mission.content_hash() == mission.content_hash()
    assert result.summary_lines()[0].endswith("nothing inserted")


def test_do_items_jump_and_loiter_kept_targets_renumbered_every_driven_leg_clear() -> None:
    items = (HOME, wp(0, 0), SERVO, wp(50, 0, alt_m=3.0), wp(65, 50), jump(3, 2), SPEED,
             wp(100, 0), loiter_turns(25, 0, 12, 2), wp(0, 20), jump(1, 1), wp(40, 50))
    mission = Mission(items, home_seq0=True)
    result = route_mission_through(mission, PREPARED, FRAME)
    assert_items_kept(mission, result)
    out = result.mission
    assert len(out) > len(mission)
    # The jump lands on its own item again, past the detour inserted before that item.
    jumps = [item for item in out.items if item.command == 177]
    assert [out.items[int(j.param1)] for j in jumps] == [items[3], items[1]]
    segments = drive(out, (0.0, 0.0))
    assert_clear(segments)
    # The original mission does run into the shed and the tank.
    with pytest.raises(AssertionError):
        assert_clear(drive(mission, (0.0, 0.0)))
    # Inserted waypoints take the frame and altitude of the item their leg drives to.
    first_detour = out.items[result.new_seq[1] + 2]
    assert (first_detour.frame, first_detour.alt_m) == (3, 3.0)
    # The jump's own leg (item 4 back to 3 through the tank) got a detour before the jump,
    # and the leg after the exhausted jump starts at its end.
    jump_legs = [i for i in result.insertions if i.jump_seq == 5]
    assert [(i.after_seq, i.from_seq, i.to_seq) for i in jump_legs] == [(4, 4, 3)]
    assert any(i.after_seq == 6 and i.from_seq == 4 and i.to_seq == 7
               for i in result.insertions)
    # Routed again, the result needs nothing more.
    assert route_mission_through(out, PREPARED, FRAME).insertions == ()
    lines = result.summary_lines()
    assert any("after item 4: 1 waypoint" in line and "by the DO_JUMP at 5" in line
               for line in lines)


def test_a_jump_for_ever_has_its_leg_routed_and_one_never_taken_has_none() -> None:
    # Items 1 and 2 either side of the shed: the jump back from 2 to 1 crosses it.
    for repeat, jump_legs in ((-1, 1), (0, 0)):
        items = (HOME, wp(0, 0), wp(50, 0), jump(1, repeat), wp(50, 40))
        result = route_mission_through(Mission(items, home_seq0=True), PREPARED, FRAME)
        assert sum(i.jump_seq == 3 for i in result.insertions) == jump_legs
        assert result.mission.items[int(result.mission.items[result.new_seq[3]].param1)] \
            == items[1]


def test_other_sequence_numbers_are_renumbered_and_tags_are_not() -> None:
    set_current = MissionItem(command=224, frame=2, param1=4)
    start = MissionItem(command=300, frame=2, param1=1, param2=4)
    jump_tag = MissionItem(command=601, frame=2, param1=4, param2=1)
    items = (HOME, wp(0, 0), set_current, start, wp(50, 0), jump_tag)
    result = route_mission_through(Mission(items, home_seq0=True), PREPARED, FRAME)
    out, new = result.mission.items, result.new_seq
    assert new[4] > 4
    assert out[new[2]].param1 == new[4]
    assert (out[new[3]].param1, out[new[3]].param2) == (new[1], new[4])
    assert out[new[5]] == jump_tag


def test_a_jump_to_a_do_item_drives_the_detour_after_it() -> None:
    # Item 2 (the servo) is the target; the leg into item 3 runs through the shed, and its
    # detour goes after the servo: a jump to 2 drives it, from wherever it jumps.
    items = (HOME, wp(0, 0), SERVO, wp(50, 0), wp(100, 50), jump(2, 1), wp(50, 50))
    mission = Mission(items, home_seq0=True)
    result = route_mission_through(mission, PREPARED, FRAME)
    assert_items_kept(mission, result)
    assert_clear(drive(result.mission, (0.0, 0.0)))
    assert result.mission.items[int(result.mission.items[result.new_seq[5]].param1)] == SERVO


def test_a_detour_goes_after_the_legs_do_items_and_before_its_condition() -> None:
    within = MissionItem(command=114, frame=2, param1=5.0)  # CONDITION_DISTANCE 5 m
    items = (HOME, wp(0, 0), SERVO, within, SPEED, wp(50, 0))
    result = route_mission_through(Mission(items, home_seq0=True), PREPARED, FRAME)
    # The servo still runs as the leg starts; the condition counts to item 5 on the last
    # stretch, and the summary says it now starts at the inserted waypoints.
    assert [(i.after_seq, i.to_seq) for i in result.insertions] == [(2, 5)]
    assert result.new_seq[2] == 2 and result.new_seq[3] > 3
    assert any(w.startswith("item 3 CONDITION_DISTANCE now starts at the waypoints")
               for w in result.warnings)


def test_start_xy_and_a_home_off_the_map() -> None:
    far_home = MissionItem(command=16, frame=0, lat_deg=52.1, lon_deg=5.0, alt_m=10.0)
    mission = Mission((far_home, wp(40, 0), wp(40, 20)), home_seq0=True)
    result = route_mission_through(mission, PREPARED, FRAME)
    assert result.insertions == ()
    assert len(result.warnings) == 1
    assert "home (item 0)" in result.warnings[0] and "outside the boundary" in \
        result.warnings[0]
    # The vehicle west of the shed: the first leg is routed round it.
    result = route_mission_through(mission, PREPARED, FRAME, start_xy=(0.0, 0.0))
    assert [(i.after_seq, i.from_seq, i.to_seq) for i in result.insertions] == [(0, None, 1)]
    assert_clear(drive(result.mission, (0.0, 0.0)))


def test_a_zero_position_stays_where_the_rover_is() -> None:
    here = MissionItem(command=16, frame=3, param1=5.0)  # lat/lon 0, 0: Rover's "here"
    also_here = MissionItem(command=19, frame=2, param1=5.0)  # in MAV_FRAME_MISSION too
    mission = Mission((HOME, wp(0, 0), here, also_here, wp(50, 0)), home_seq0=True)
    result = route_mission_through(mission, PREPARED, FRAME)
    assert [(i.after_seq, i.from_seq, i.to_seq) for i in result.insertions] == [(3, 1, 4)]
    assert_items_kept(mission, result)
    # A position in frame 2 is refused as the item is made: frame 2 carries raw integers.
    with pytest.raises(MissionError, match=r"LOITER_TIME has a position \(lat 52, lon 5\) in "
                                           r"frame 2 \(MAV_FRAME_MISSION\)"):
        replace(also_here, lat_deg=52.0, lon_deg=5.0)


def test_a_waypoint_in_an_obstacle_is_named_with_its_seq_and_distance() -> None:
    mission = Mission((HOME, wp(0, 0), SERVO, wp(25, 1)), home_seq0=True)
    with pytest.raises(NoRouteError) as caught:
        route_mission_through(mission, PREPARED, FRAME)
    text = str(caught.value)
    assert text.startswith("mission item 3 NAV_WAYPOINT (25, 1; lat 52.0000090, lon ")
    assert "is inside obstacle 'shed' (4 m from its edge)" in text
    assert caught.value.obstacle_id == "shed"
    near = Mission((HOME, wp(31.5, 0)), home_seq0=True)
    with pytest.raises(NoRouteError, match=r"mission item 1 .* 1\.5 m from obstacle 'shed'"):
        route_mission_through(near, prepare(MAP, 2.0), FRAME)


def test_a_loiter_circle_that_does_not_fit_is_named() -> None:
    hits = Mission((HOME, wp(0, 0), loiter_turns(25, 15, 12, 1)), home_seq0=True)
    with pytest.raises(NoRouteError) as caught:
        route_mission_through(hits, PREPARED, FRAME)
    assert str(caught.value).startswith("mission item 2 NAV_LOITER_TURNS: its circle (radius "
                                        "12 m around (25, 15;")
    assert "runs" in str(caught.value) and "obstacle 'shed'" in str(caught.value)
    # Round the shed at 8 m: its corners are 7.07 m from the centre, 0.9 m from the circle.
    tight = Mission((HOME, wp(0, 0), loiter_turns(25, 0, 8, 1)), home_seq0=True)
    with pytest.raises(NoRouteError, match=r"comes 0\.93 m from obstacle 'shed', closer than"):
        route_mission_through(tight, PREPARED, FRAME)
    unlim_lat, unlim_lon = latlon(50, 20)
    disc = MissionItem(command=17, frame=3, param3=12.0, lat_deg=unlim_lat, lon_deg=unlim_lon)
    with pytest.raises(NoRouteError, match="mission item 1 NAV_LOITER_UNLIM: its loiter disc"):
        route_mission_through(Mission((HOME, disc), home_seq0=True), PREPARED, FRAME)


def test_a_loiter_entered_from_its_centre_is_refused() -> None:
    # Rover enters the circle where its heading points: nothing can be checked after it.
    mission = Mission((HOME, wp(50, 20), loiter_turns(50, 20, 3, 1), wp(0, 0)), home_seq0=True)
    with pytest.raises(NoRouteError, match="the drive to item 2 NAV_LOITER_TURNS starts at "
                                           "its centre"):
        route_mission_through(mission, PREPARED, FRAME)


def test_bad_jumps_are_refused() -> None:
    with pytest.raises(MissionError, match="DO_JUMP at seq 2 targets seq 9, which is not"):
        route_mission_through(Mission((HOME, wp(0, 0), jump(9, 1)), home_seq0=True),
                              PREPARED, FRAME)
    onto_jump = Mission((HOME, wp(0, 0), jump(3, 1), jump(1, 1), wp(0, 20)), home_seq0=True)
    with pytest.raises(MissionError, match="lands on the DO_JUMP at seq 3"):
        route_mission_through(onto_jump, PREPARED, FRAME)


def test_rover_keeps_loiter_radius_and_turns_as_ap_mission_stores_them() -> None:
    assert [rover_circle_radius_m(r) for r in (0.0, 0.05, 12.9, -12.9, 255.0, 256.0, 9999.0)] \
        == [0.1, 0.1, 12.0, 12.0, 255.0, 250.0, 2550.0]
    assert [rover_circle_turns(t) for t in (0.0, 0.25, 1.0, 3.9, 1000.0)] == \
        [0.0, 0.25, 1.0, 3.0, 255.0]


MISSION_PLANNER_TEXT = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t52.000000\t5.000000\t10.000000\t1
1\t0\t3\t16\t0.000000\t0.000000\t0.000000\t0.000000\t{a}\t1
2\t0\t3\t183\t9.000000\t1900.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
3\t0\t3\t16\t2.000000\t0.000000\t0.000000\t0.000000\t{b}\t1
4\t0\t3\t177\t1.000000\t2.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
5\t0\t3\t20\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1
"""


def _mp_position(x: float, y: float) -> str:
    lat, lon = latlon(x, y)
    return f"{lat:.8f}\t{lon:.8f}\t2.000000"


def test_a_mission_planner_file_routed_and_written_back() -> None:
    text = MISSION_PLANNER_TEXT.format(a=_mp_position(0, 0), b=_mp_position(50, 0))
    mission = loads_waypoints(text)
    result = route_mission_through(mission, PREPARED, FRAME)
    assert_items_kept(mission, result)
    back = loads_waypoints(dumps_waypoints(result.mission))
    assert back.content_hash() == result.mission.content_hash()
    # The jump's leg (3 back to 1) is driven too; the leg home (RTL, item 5) after the
    # exhausted jump starts at that detour's end, clear of the shed.
    assert_clear(drive(back, local(mission.items[0])))
    assert {(i.to_seq, i.jump_seq) for i in result.insertions} == {(3, None), (1, 4)}


def test_a_qgroundcontrol_plan_routed_and_its_fence_and_rally_kept(tmp_path: Path) -> None:
    lat, lon = latlon(0, 0)
    far_lat, far_lon = latlon(100, 0)
    plan = {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {
            "version": 2, "firmwareType": 3, "vehicleType": 10, "cruiseSpeed": 2,
            "hoverSpeed": 2, "plannedHomePosition": [lat, lon, 10],
            "items": [
                {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 1,
                 "frame": 3, "params": [0, 0, 0, None, far_lat, far_lon, 0]},
                {"type": "SimpleItem", "autoContinue": True, "command": 178, "doJumpId": 2,
                 "frame": 2, "params": [1, 1.2, -1, 0, 0, 0, 0]},
                {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 3,
                 "frame": 3, "params": [0, 0, 0, None, lat, lon, 0]},
            ],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": [[lat, lon, 5]]},
    }
    path = tmp_path / "in.plan"
    path.write_text(json.dumps(plan))
    source = load_mission_file(path)
    result = route_mission_through(source.mission, PREPARED, FRAME)
    assert_items_kept(source.mission, result)
    assert math.isnan(result.mission.items[result.new_seq[1]].param4)  # QGC's null kept
    back = loads_plan(dumps_plan(Plan(result.mission, source.fence, source.rally)))
    assert back.mission.content_hash() == result.mission.content_hash()
    assert_clear(drive(back.mission, (0.0, 0.0)))


FIELD = load_example("field")
assert FIELD.origin is not None
FIELD_FRAME = LocalFrame(FIELD.origin)


def _field_mission(tmp_path: Path, points: list[tuple[float, float]]) -> Path:
    home_lat, home_lon = (float(v) for v in FIELD_FRAME.to_latlon(4.0, 4.0))
    items = [MissionItem(command=16, frame=0, lat_deg=home_lat, lon_deg=home_lon, alt_m=584.0)]
    for x, y in points:
        lat, lon = FIELD_FRAME.to_latlon(x, y)
        items.append(MissionItem.waypoint(float(lat), float(lon), 0.0, frame=3))
    items.append(jump(1, 1))
    path = tmp_path / "survey.waypoints"
    path.write_text(dumps_waypoints(Mission(tuple(items), home_seq0=True)))
    return path


def test_cli_routes_a_mission_through_the_field(tmp_path: Path, capsys) -> None:
    source = _field_mission(tmp_path, [(120.0, 4.0), (120.0, 120.0), (4.0, 120.0)])
    out = tmp_path / "clear.waypoints"
    code = main(["mission", "example:field", "--through", str(source), "--clearance", "2",
                 "-o", str(out), "-o", str(tmp_path / "clear.plan"), "--fence",
                 "--sd-fence", "2"])  # 30 crates need more than ArduPilot's 672 bytes
    printed = capsys.readouterr().out.splitlines()
    assert code == ExitCode.OK
    assert printed[0].startswith("through: 5 items kept, ")
    assert any(line.startswith("  after item ") for line in printed)
    assert printed[-1].startswith(f"wrote {tmp_path / 'clear.plan'}: ")
    assert printed[-1].endswith(", fence of 31 polygons")
    routed = load_mission_file(out).mission
    assert_clear(drive(routed, (4.0, 4.0), FIELD_FRAME), FIELD, 2.0)
    assert shapely.LineString([(4.0, 4.0), (120.0, 4.0)]).distance(
        FIELD.obstacles[14].polygon) < 2.0  # crate-15 is in the way as drawn


def test_cli_refusals(tmp_path: Path, capsys) -> None:
    source = _field_mission(tmp_path, [(120.0, 4.0)])
    out = str(tmp_path / "out.waypoints")
    assert main(["mission", "example:field", "--through", str(source), "--goal", "5,5",
                 "-o", out]) == ExitCode.USAGE
    assert "--through: not allowed with argument --goal" in capsys.readouterr().err
    assert main(["mission", "example:field", "--through", str(tmp_path / "none.waypoints"),
                 "-o", out]) == ExitCode.BAD_INPUT
    assert "none.waypoints" in capsys.readouterr().err
    bad_jump = tmp_path / "bad-jump.waypoints"
    bad_jump.write_text(source.read_text().replace("\t177\t1.0\t", "\t177\t9.0\t"))
    assert main(["mission", "example:field", "--through", str(bad_jump), "-o", out]) == \
        ExitCode.BAD_INPUT
    assert (f"{bad_jump}: items[2]: DO_JUMP at seq 2 targets seq 9, which is not an item"
            in capsys.readouterr().err)
    inside = _field_mission(tmp_path, [(90.0, 67.0)])  # in crate-1
    assert main(["mission", "example:field", "--through", str(inside), "-o", out]) == \
        ExitCode.NO_ROUTE
    err = capsys.readouterr().err
    assert "mission item 1 NAV_WAYPOINT" in err and "inside obstacle 'crate-1'" in err
    assert not Path(out).exists()


@pytest.mark.parametrize("options", [["--visit", "goals.csv"], ["--order", "shortest"],
                                     ["--return"], ["--skip-unreachable"], ["--hold", "5"]])
def test_cli_through_excludes_the_goal_options(options: list[str], tmp_path: Path,
                                               capsys) -> None:
    source = _field_mission(tmp_path, [(120.0, 4.0)])
    out = tmp_path / "out.waypoints"
    assert main(["mission", "example:field", "--through", str(source), *options,
                 "-o", str(out)]) == ExitCode.USAGE
    assert f"--through: not allowed with argument {options[0]}" in capsys.readouterr().err
    assert not out.exists()


FIELDS = [replace(random_field(12, seed=seed), origin=GeoOrigin(52.0, 5.0, 10.0))
          for seed in range(3)]
FIELD_MAPS = [prepare(f, CLEARANCE_M) for f in FIELDS]
#: Points are drawn a little clear of the clearance: lat/lon round trips move them.
ROOMY_MAPS = [prepare(f, CLEARANCE_M + 0.01) for f in FIELDS]


@settings(derandomize=True, database=None, deadline=None, max_examples=20)
@given(data=st.data())
def test_random_missions_keep_their_items_and_drive_clear(data: st.DataObject) -> None:
    k = data.draw(st.integers(0, len(FIELDS) - 1), label="map")
    field_map, prepared, roomy = FIELDS[k], FIELD_MAPS[k], ROOMY_MAPS[k]
    assert field_map.boundary is not None and field_map.start is not None
    x0, y0, x1, y1 = field_map.boundary.bounds

    def free_point(label: str) -> tuple[float, float]:
        point = data.draw(st.tuples(st.floats(x0, x1), st.floats(y0, y1)), label=label)
        try:
            roomy.check_endpoint("point", point)
        except NoRouteError:
            assume(False)
        return point

    items = [MissionItem(command=16, frame=0, lat_deg=52.0, lon_deg=5.0, alt_m=10.0)]
    start = free_point("home")
    items[0] = replace(items[0], lat_deg=latlon(*start)[0], lon_deg=latlon(*start)[1])
    for n in range(data.draw(st.integers(2, 7), label="waypoints")):
        items.append(wp(*free_point(f"waypoint {n}")))
        if data.draw(st.booleans(), label=f"do item after {n}"):
            items.append(data.draw(st.sampled_from([SERVO, SPEED]), label=f"do {n}"))
        if data.draw(st.integers(0, 3), label=f"loiter after {n}") == 0:
            centre = free_point(f"loiter {n}")
            items.append(loiter_turns(*centre, data.draw(st.sampled_from([2.0, 3.0, -3.0])),
                                      data.draw(st.sampled_from([0.5, 1.0, 1.25]))))
    waypoints = [seq for seq, item in enumerate(items) if seq and item.command in (16, 18)]
    for n in range(data.draw(st.integers(0, 2), label="jumps")):
        at = data.draw(st.integers(2, len(items)), label=f"jump {n} at")
        if items[at - 1].command == 177:
            continue
        target = data.draw(st.sampled_from(waypoints), label=f"jump {n} target")
        if target >= at:
            target = max(1, target - 1) if items[target - 1].command != 177 else target
        items.insert(at, jump(target if target < at else 1, data.draw(st.integers(1, 2))))
        waypoints = [seq for seq, item in enumerate(items) if seq and item.command in (16, 18)]
        # Targets after the inserted jump moved one on.
        items = [replace(item, param1=item.param1 + 1) if item.command == 177 and
                 item.param1 > at and seq != at else item for seq, item in enumerate(items)]
    mission = Mission(tuple(items), home_seq0=True)
    try:
        result = route_mission_through(mission, prepared, FRAME)
    except MissionError as error:
        assume("jumps onto jumps" not in str(error))
        raise
    except NoRouteError as error:
        # A circle drawn across an obstacle, or entered from its centre.
        assume("NAV_LOITER_TURNS: its circle" not in str(error)
               and "starts at its centre" not in str(error))
        raise
    assert_items_kept(mission, result)
    assert_clear(drive(result.mission, start), field_map)
    assert route_mission_through(result.mission, prepared, FRAME).insertions == ()


def test_the_benchmark_runs_and_its_result_is_clear(capsys) -> None:
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    import through

    assert through.main(["--quick"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("machine: ")
    assert [line.endswith("clear: routed again, nothing inserted") for line in lines[2:]] == \
        [True, True]
