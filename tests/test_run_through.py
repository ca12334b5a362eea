"""``rover-nfs run MAP --through MISSION``: the user's own mission, routed around the obstacles
from where the rover stands, run on the simulated rover in memory on a test clock.

The map is the paper's (two obstacles between x 15 and 82.5 m); the rover stands on its start
(0, 0). The patrol below drives through both obstacles as written: its legs get waypoints
inserted, and its DO_JUMP sends it round the patrol twice more before it goes on.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from memory_vehicle import MemoryConnection, TestClock, ground_link
from run_fixtures import closest_approach_m, memory_rover_on_start
from shapely.geometry import Point as shapely_point
from test_run_goals_cli import Interrupting, summary
from test_run_goals_cli import rover as rover  # the fixture: the simulated rover on the start

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.mission import Mission, MissionItem, dumps_waypoints, loads_waypoints
from rover_nfs.mission.through import route_mission_through
from rover_nfs.planning import prepare
from rover_nfs.run import FieldRun, RunConfig
from rover_nfs.run import field as field_module
from rover_nfs.run.goals import GoalTracker
from rover_nfs.run.progress import MissionRoute
from rover_nfs.run.sequencer import RunSequencer
from sitl.mission_items import MISSION
from sitl.vehicle import Vehicle
from sitl.vocabulary import HOLD

MAP = load_example("paper")
assert MAP.origin is not None
FRAME = LocalFrame(MAP.origin)
WP_RADIUS_M = 1.0
CLEARANCE_M = 1.0
LOITER_S = 4


def latlon(x: float, y: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x, y)
    return float(lat), float(lon)


def wp(x: float, y: float) -> MissionItem:
    return MissionItem.waypoint(*latlon(x, y), 0.0)


def loiter_time(x: float, y: float, seconds: float) -> MissionItem:
    lat, lon = latlon(x, y)
    return MissionItem(command=19, frame=3, param1=seconds, lat_deg=lat, lon_deg=lon)


def jump(target: int, repeat: int) -> MissionItem:
    return MissionItem(command=177, frame=2, param1=target, param2=repeat)


HOME = MissionItem(command=16, frame=0, lat_deg=MAP.origin.lat_deg, lon_deg=MAP.origin.lon_deg,
                   alt_m=MAP.origin.alt_m)
SERVO = MissionItem(command=183, frame=2, param1=9, param2=1500)


def delay(seconds: float) -> MissionItem:
    return MissionItem(command=93, frame=2, param1=seconds, param2=-1, param3=-1, param4=-1)


def patrol(repeat: int) -> Mission:
    """Speed, a waypoint in the gap past obstacle 1, a servo and a delay there, one below
    obstacle 2, a loiter past it, the jump back to seq 2 (its leg through obstacle 2), and a
    last waypoint above the gap."""
    return Mission((HOME, MissionItem.change_speed(2.0), wp(46, -14), SERVO, delay(LOITER_S),
                    wp(88, -15), loiter_time(92, 20, LOITER_S), jump(2, repeat), wp(46, 22)),
                   home_seq0=True)


GOAL_ITEMS = (2, 5, 6, 8)


def run(record: Path, *args: str) -> int:
    return main(["run", "example:paper", "--connect", "memory:vehicle", "--record",
                 str(record), "--clearance", f"{CLEARANCE_M:g}", *args])


def write(path: Path, mission: Mission) -> Path:
    path.write_text(dumps_waypoints(mission), encoding="utf-8")
    return path


def test_a_patrol_with_do_items_a_jump_and_a_loiter_runs_clear_to_its_end(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mission = write(tmp_path / "patrol.waypoints", patrol(1))
    code = run(tmp_path / "rec", "--through", str(mission), "--stall-timeout", "3")
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    # The routed mission's summary, before the upload.
    lines = out.splitlines()
    head = next(k for k, line in enumerate(lines) if line.startswith("through: 9 items kept"))
    assert head < next(k for k, line in enumerate(lines) if line.startswith("upload: "))
    assert "route: 9 mission items, 4 goals, " in out
    assert " m driven with each DO_JUMP taken once" in out
    # Each goal reported once (at its first visit), in order; the loop went round twice.
    said = [line.split(" reached")[0] for line in lines if " reached at " in line]
    assert said == ["goal 1/4", "goal 2/4", "goal 3/4", "goal 4/4"]
    vehicle = rover.vehicle
    texts = [text for _t, text in vehicle.events.statustexts]
    assert sum(text.startswith("Mission: ") and " Jump " in text for text in texts) == 1
    # The loiter and the delay waited out on each lap, with a stall timeout below them.
    assert texts.count("Finished active loiter") == 2
    assert texts.count(f"Delaying {LOITER_S} sec") == 2
    assert "done: 4 goals reached" in out
    # The end was the last item, after the last lap, not the loop's passes by earlier.
    s = summary(tmp_path / "rec")
    routed = loads_waypoints((tmp_path / "rec" / "mission.waypoints").read_text())
    last_seq = len(routed.items) - 1
    assert s["outcome"] == "complete" and s["reached_waypoints"][-1] == last_seq
    end = vehicle.unicycle.pose
    assert math.dist((end.x_east_m, end.y_north_m), (46.0, 22.0)) <= WP_RADIUS_M + 0.5
    # Touched nothing, kept the clearance (cut corners included).
    assert vehicle.events.collisions == []
    track = [(p["x_m"], p["y_m"]) for p in json.loads(
        (tmp_path / "rec" / "track.json").read_text())]
    assert closest_approach_m(MAP, track) >= CLEARANCE_M - 0.05
    # The record: the user's mission as given, the routed one, the summary.
    source = loads_waypoints((tmp_path / "rec" / "through-source.waypoints").read_text())
    given = loads_waypoints(mission.read_text(encoding="utf-8"))
    assert source.content_hash() == given.content_hash()
    assert len(routed.items) > len(source.items)
    assert s["through"]["items"] == 9 and s["through"]["inserted"] == len(routed.items) - 9
    assert s["through"]["loops"] is True and s["through"]["ends_by_itself"] is True
    assert (tmp_path / "rec" / "through-summary.txt").read_text().startswith(
        "through: 9 items kept")
    assert [g["seq"] for g in s["goals"]] == [routed.items.index(item) for item in
                                               (given.items[k] for k in GOAL_ITEMS)]
    assert all(g["reached"] for g in s["goals"]) and s["goals"][2]["hold_s"] == LOITER_S
    # Such a run is not resumed: its mission is run again.
    assert run(tmp_path / "again", "--resume", str(tmp_path / "rec")) == ExitCode.BAD_INPUT
    assert "ran a mission of its own (--through)" in capsys.readouterr().err


def test_a_jump_for_ever_is_warned_of_and_runs_until_stopped(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def third_lap(vehicle: Vehicle) -> bool:
        return sum(" Jump " in text for _t, text in vehicle.events.statustexts) >= 2

    rover.when = third_lap
    mission = write(tmp_path / "forever.waypoints", patrol(-1))
    code = run(tmp_path / "rec", "--through", str(mission))
    captured = capsys.readouterr()
    assert code == ExitCode.INTERRUPTED, captured.out
    warning = "the mission never ends by itself"
    assert warning in captured.err
    assert "stopped: interrupted (Ctrl-C)" in captured.out
    assert rover.vehicle.mode == HOLD
    s = summary(tmp_path / "rec")
    assert s["through"]["ends_by_itself"] is False and s["outcome"] == "stopped"
    assert s["goals_reached"] == [1, 2, 3]  # round the loop, never past it


def test_an_item_in_an_obstacle_is_refused_before_anything_is_uploaded(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    items = list(patrol(2).items)
    items[4] = wp(70, 0)  # inside obstacle 2
    mission = write(tmp_path / "bad.waypoints", Mission(tuple(items), home_seq0=True))
    code = run(tmp_path / "rec", "--through", str(mission))
    err = capsys.readouterr().err
    assert code == ExitCode.NO_ROUTE, err
    assert "mission item 4 NAV_WAYPOINT" in err and "obstacle-2" in err
    assert "Traceback" not in err
    assert rover.vehicle.missions.count(MISSION) == 0 and not rover.vehicle.armed


@pytest.mark.parametrize("options", [["--goal", "10,10"], ["--hold", "3"], ["--return"],
                                     ["--order", "shortest"], ["--speed", "2"],
                                     ["--resume", "runs/x"]])
def test_through_refuses_the_goal_options_and_resume(
        options: list[str], rover: Interrupting, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    mission = write(tmp_path / "patrol.waypoints", patrol(2))
    code = run(tmp_path / "rec", "--through", str(mission), *options)
    err = capsys.readouterr().err
    assert code == ExitCode.USAGE, err
    assert f"argument --through: not allowed with argument {options[0]}" in err.replace(
        "--goal/--goal-latlon", "--goal")
    assert not (tmp_path / "rec").exists()


def test_field_run_checks_safety_along_every_driven_transition(
        monkeypatch: pytest.MonkeyPatch) -> None:
    checked: list[tuple[tuple[float, float], ...]] = []

    def check(safety: Any, map_: Any, route: Any, frame: Any, *, force: bool) -> list[str]:
        checked.append(tuple(route))
        return []

    monkeypatch.setattr(field_module, "check_before_arming", check)
    map_ = MAP
    vehicle = memory_rover_on_start(map_, wp_radius_m=WP_RADIUS_M)
    link = ground_link(MemoryConnection(vehicle, TestClock()), timeout_s=20.0)
    with FieldRun(link, map_, clearance_m=CLEARANCE_M,
                  run_config=RunConfig(ready_timeout_s=60)) as field_run:
        result = field_run.plan_through(patrol(2))
        assert field_run.route is not None and field_run.mission_route is not None
        # The safety check's line is what the mission drives: the jump's leg back to seq 2
        # (from the loiter at (92, 20), round obstacle 2, to (46, -14)) is in it, then the
        # way on from the loiter to the last waypoint.
        path = field_run.route.points
        assert path == result.driven_path and path[0] == (0.0, 0.0)
        at_loiter = [k for k, p in enumerate(path) if math.dist(p, (92, 20)) < 0.01]
        assert len(at_loiter) == 2
        back = path[at_loiter[0]:]
        assert math.dist(back[next(k for k, p in enumerate(back) if p[1] < -13)], (46, -14)) < 0.01
        assert path[at_loiter[1] + 1:] and math.dist(path[-1], (46.0, 22.0)) < 0.01
        jump_legs = [i for i in result.insertions if i.jump_seq == 7]
        assert [(i.from_seq, i.to_seq) for i in jump_legs] == [(6, 2)]
        # Planned with the corner allowance: the clearance plus WP_RADIUS.
        assert result.clearance_m == CLEARANCE_M + WP_RADIUS_M
        route = field_run.mission_route
        # The loop comes before the last waypoint: the end is known by it as ever.
        assert route.loops and route.end_jumps == () and not route.for_ever
        assert route.goal_count == 4 and route.goal_seqs == tuple(
            result.new_seq[k] for k in GOAL_ITEMS)
        field_run.check_safety()
        assert checked == [result.driven_path]


def test_a_loop_over_the_last_waypoint_does_not_end_the_run_before_its_last_lap() -> None:
    """A patrol whose last waypoint is passed every lap (the jump is the last item): neither
    its reports nor the position there end the run until the vehicle's last jump was said."""
    items = (HOME, wp(10, -20), wp(10, 20), jump(1, 2))
    mission = Mission(items, home_seq0=True)
    result = route_mission_through(mission, prepare(MAP, 1.0), FRAME, start_xy=(0.0, 0.0))
    route = MissionRoute.from_through(result, result.mission, FRAME, (0.0, 0.0))
    assert route.end_jumps == ((3, 2),) and route.loops
    sequencer = RunSequencer(target_system=1, route=route)
    tracker = sequencer.goals
    assert isinstance(tracker, GoalTracker)
    # Straight into the sequencer's end test (the phases before are tested elsewhere).
    sequencer._running_seen = True
    sequencer._reset_s = sequencer._auto_s = 0.0
    sequencer._on_reached(2, 10.0)  # the last waypoint, lap 1
    assert sequencer._end_signal(10.0) is None
    sequencer._on_mission_text("Mission: 3 Jump 1/2", 11.0)
    sequencer._on_reached(2, 20.0)
    assert sequencer._end_signal(20.0) is None
    sequencer._on_mission_text("Mission: 3 Jump 2/2", 20.0)  # in the same step, after it
    assert sequencer._end_signal(20.0) is None  # the last lap is under way
    sequencer._on_reached(2, 30.0)
    assert sequencer._end_signal(30.0) == "the vehicle reported the last waypoint reached"


def test_the_driven_path_holds_every_segment_the_mission_drives_circles_included() -> None:
    """Against an independent run of the routed mission (test_through's ``drive``: jump
    counters, circles entered along the line through their centre): each segment it drives
    lies on the path, and the path's arcs keep to their circle."""
    from shapely.geometry import LineString
    from test_through import FRAME as THROUGH_FRAME
    from test_through import HOME as THROUGH_HOME
    from test_through import MAP as THROUGH_MAP
    from test_through import PREPARED, drive, loiter_turns
    from test_through import jump as through_jump
    from test_through import wp as through_wp

    items = (THROUGH_HOME, through_wp(0, 0), SERVO, through_wp(50, 0), through_wp(65, 50),
             through_jump(3, 2), through_wp(100, 0), loiter_turns(25, 0, 12, 2.5),
             through_wp(0, 20), through_jump(1, 1), through_wp(40, 50))
    result = route_mission_through(Mission(items, home_seq0=True), PREPARED, THROUGH_FRAME,
                                   start_xy=(0.0, 0.0))
    path = LineString(result.driven_path).buffer(0.01)
    segments = drive(result.mission, (0.0, 0.0), THROUGH_FRAME)
    assert segments and all(LineString([p, q]).difference(path).length == 0.0
                            for p, q in segments if p != q)
    on_circle = [p for p in result.driven_path if abs(math.dist(p, (25.0, 0.0)) - 12.0) < 1e-6]
    assert len(on_circle) >= 36  # a full turn drawn at least every 10 degrees
    assert all(THROUGH_MAP.boundary.covers(shapely_point(p)) for p in result.driven_path)


def test_holds_are_waited_out_on_every_lap_and_a_delay_where_the_rover_stands() -> None:
    """The tracker's holds beyond a goal's first visit: a NAV_DELAY from the moment it is the
    current item, a loiter on a later lap by the vehicle's words or, those lost, by the
    position at it while it is the current item; each over when the item moves on."""
    result = route_mission_through(patrol(2), prepare(MAP, 1.0), FRAME, start_xy=(0.0, 0.0))
    route = MissionRoute.from_through(result, result.mission, FRAME, (0.0, 0.0))
    seq = result.new_seq
    assert route.holds_by_seq == {seq[4]: LOITER_S, seq[6]: LOITER_S}
    tracker = GoalTracker(route, acceptance_radius_m=1.0, margin_s=2.0)
    tracker.on_current(seq[4], 10.0)  # the delay: it waits where it is
    assert tracker.holding(13.0) and tracker.held_item == (seq[4], LOITER_S)
    tracker.on_current(seq[5], 14.5)
    assert not tracker.holding(14.5) and tracker.released_s == 14.5
    tracker.on_text(f"Reached waypoint #{seq[6]}. Loiter for {LOITER_S} seconds", 30.0)
    assert tracker.holding(35.9) and tracker.hold == (3, LOITER_S)  # goal 3: the loiter
    assert not tracker.holding(36.0)  # 30 + 4 + 2
    # The next lap: back to seq 2, on to the loiter, its words lost, the rover there.
    for current, now_s in ((seq[2], 40.0), (seq[5], 60.0), (seq[6], 70.0)):
        tracker.on_current(current, now_s)
    assert not tracker.holding(75.0)
    tracker.on_position((92.3, 19.8), 0.0, 0.0, 80.0)
    assert tracker.holding(85.0) and tracker.held_item == (seq[6], LOITER_S)
    tracker.on_item_reached(seq[6], 84.5)
    assert not tracker.holding(84.5)
    assert [event.number for event in tracker.events()][:3] == [1, 2, 3]


def test_the_mission_is_routed_with_the_vehicles_home() -> None:
    """An RTL item drives to the vehicle's home (ArduPilot keeps its own, whatever seq 0
    says): the mission's seq 0 drawn elsewhere is replaced, and a warning says so."""
    items = list(patrol(2).items)
    items[0] = replace(HOME, **dict(zip(("lat_deg", "lon_deg"), latlon(100.0, 20.0),
                                        strict=True)))
    items.append(MissionItem(command=20, frame=2))  # RTL: from (46, 22) home, through nothing
    vehicle = memory_rover_on_start(MAP, wp_radius_m=WP_RADIUS_M)
    link = ground_link(MemoryConnection(vehicle, TestClock()), timeout_s=20.0)
    with FieldRun(link, MAP, clearance_m=CLEARANCE_M,
                  run_config=RunConfig(ready_timeout_s=60)) as field_run:
        result = field_run.plan_through(Mission(tuple(items), home_seq0=True))
        assert any("the mission's home (seq 0) is 102.0 m from the vehicle's" in w
                   for w in field_run.warnings)
        home = result.mission.items[0]
        assert math.dist(FRAME.to_local(home.lat_deg, home.lon_deg), (0.0, 0.0)) < 0.01
        # The RTL leg ends at the vehicle's home, the start: the last point driven.
        assert math.dist(result.driven_path[-1], (0.0, 0.0)) < 0.01
        assert field_run.mission_route is not None
        assert field_run.mission_route.end_by_vehicle_only  # it ends at home, no waypoint
        assert field_run.through_source is not None
        assert field_run.through_source.items[0] == items[0]  # the record keeps it as given


def test_a_mission_that_ends_with_rtl_ends_on_the_vehicles_word_at_home(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Out past obstacle 1 and back by RTL, whose straight line home runs through it: the leg
    gets its waypoints before the RTL, the run measures progress to home (no stall on the way
    back) and ends when the vehicle says the mission is complete, at home."""
    mission = Mission((HOME, wp(46, -14), MissionItem(command=20, frame=2)), home_seq0=True)
    code = run(tmp_path / "rec", "--through", str(write(tmp_path / "rtl.waypoints", mission)),
               "--stall-timeout", "3", "--no-progress-timeout", "10")
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "after item 1: 2 waypoints" in out and "(leg 1 -> 2)" in out  # before the RTL
    assert "left ? (ends off the waypoints)" in out
    s = summary(tmp_path / "rec")
    assert s["ended_by"] in ("the vehicle reported the mission complete",
                             'the vehicle said "Mission Complete"')
    end = rover.vehicle.unicycle.pose
    assert math.hypot(end.x_east_m, end.y_north_m) <= WP_RADIUS_M + 0.5
    assert rover.vehicle.events.collisions == []


def test_a_loop_that_ends_the_mission_runs_every_lap_before_the_end(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A patrol whose last item is its DO_JUMP back: the rover passes the last waypoint on
    every lap, and only the last pass ends the run."""
    mission = Mission((HOME, wp(46, -14), wp(46, 22), jump(1, 2)), home_seq0=True)
    code = run(tmp_path / "rec", "--through", str(write(tmp_path / "loop.waypoints", mission)))
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    vehicle = rover.vehicle
    texts = [(t, text) for t, text in vehicle.events.statustexts]
    jumps = [t for t, text in texts if " Jump " in text]
    assert len(jumps) == 2
    # The vehicle's own end came after the last jump; the run's with it, not before.
    assert vehicle.executor.complete
    complete_s = next(t for t, text in texts if text == "Mission Complete")
    assert complete_s > jumps[-1]
    s = summary(tmp_path / "rec")
    assert s["outcome"] == "complete" and s["driving_s"] > 3 * 36.0 / 2.5
    end = vehicle.unicycle.pose
    assert math.dist((end.x_east_m, end.y_north_m), (46.0, 22.0)) <= WP_RADIUS_M + 0.5
