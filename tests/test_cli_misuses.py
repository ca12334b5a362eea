"""The misuses a new user makes, each with a clean error that names the fix and its own exit
code: a missing file or a folder, a MAVProxy ``.txt`` mission, an impossible ``--speed``, a
goal refused for a clearance that is mostly ``WP_RADIUS``, inside versus near an obstacle,
numbers without exponents, and latitude and longitude on maps that have them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil, mavwp
from run_fixtures import rover_on_start
from shapely.geometry import box
from sitl_fixtures import start_rover  # noqa: F401

import rover_nfs
from rover_nfs import Map, NoRouteError, Obstacle
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.examples import load_example
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.mission import MissionError, load_mission_file, load_waypoints
from rover_nfs.run.position import VehicleFix, VehiclePositionError, check_vehicle_on_map
from rover_nfs.run.speed import speed_warning, vehicle_speed_max_m_s

#: Unreachable on purpose: every refusal below comes before the link is opened.
NO_VEHICLE = "tcp:127.0.0.1:1"
#: A number in exponent notation, as ``:g`` writes 1e-05 or 1e+07.
EXPONENT = re.compile(r"\d[eE][+-]?\d")


def assert_clean(code: int, expected: int, err: str) -> None:
    assert code == expected, err
    assert "Traceback" not in err and "internal error" not in err


# -- a missing file, or a folder, from every command that reads one -------------------------


#: Every command that reads a mission or map file, with that file missing.
_MISSING = {
    "upload .waypoints": ["upload", "{missing}.waypoints", "--connect", NO_VEHICLE],
    "upload .txt": ["upload", "{missing}.txt", "--connect", NO_VEHICLE],
    "upload .plan": ["upload", "{missing}.plan", "--connect", NO_VEHICLE],
    "upload --fence-map": ["upload", "{mission}", "--fence-map", "{missing}.json",
                           "--connect", NO_VEHICLE],
    "plan": ["plan", "{missing}.json"],
    "mission": ["mission", "{missing}.geojson", "-o", "{out}"],
    "run": ["run", "{missing}.plan", "--connect", NO_VEHICLE],
}


@pytest.mark.parametrize("case", sorted(_MISSING))
def test_a_missing_file_is_no_such_file_exit_3(case: str, tmp_path: Path, capsys) -> None:
    # Once "internal error: FileNotFoundError ... This is a bug in rover-nfs" (exit 1).
    mission = tmp_path / "m.waypoints"
    mission.write_text("QGC WPL 110\n", encoding="utf-8")
    missing = tmp_path / "nothere"
    argv = [a.format(mission=mission, missing=missing, out=tmp_path / "out.waypoints")
            for a in _MISSING[case]]
    code = main(argv)
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.BAD_INPUT, err)
    assert f"{missing}." in err and ": no such file: check the path of the " in err


@pytest.mark.parametrize(("argv", "what"), [
    (["upload", "{folder}.waypoints", "--connect", NO_VEHICLE], "mission file"),
    (["upload", "{folder}.txt", "--connect", NO_VEHICLE], "mission file"),
    (["upload", "{folder}.plan", "--connect", NO_VEHICLE], "mission file"),
    (["plan", "{folder}.json"], "map file"),
    (["run", "{folder}.geojson", "--connect", NO_VEHICLE], "map file"),
])
def test_a_folder_is_said_to_be_one_exit_3(argv: list[str], what: str, tmp_path: Path,
                                           capsys) -> None:
    # Once "internal error: IsADirectoryError".
    folder = tmp_path / "folder"
    argv = [a.format(folder=folder) for a in argv]
    Path(next(a for a in argv if a.startswith(str(folder)))).mkdir()
    code = main(argv)
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.BAD_INPUT, err)
    assert f"is a folder, not a {what}: name the file itself" in err


def test_the_python_readers_say_the_same(tmp_path: Path) -> None:
    with pytest.raises(MissionError, match=r"nothere\.txt: no such file"):
        load_waypoints(tmp_path / "nothere.txt")
    with pytest.raises(MissionError, match="is a folder, not a mission file"):
        load_mission_file(tmp_path)


# -- .txt missions, as MAVProxy and ArduPilot's autotest write them -------------------------

_HOME = (-35.363261, 149.165230, 584.0)


def _mavproxy_txt(path: Path) -> int:
    """A mission written by pymavlink's own writer (MAVProxy's ``wp save``): ``%f`` columns,
    a comment line, home at seq 0."""
    loader = mavwp.MAVWPLoader()
    mavlink = mavutil.mavlink

    def item(seq: int, frame: int, command: int, p2: float, lat: float, lon: float,
             alt: float) -> object:
        return mavlink.MAVLink_mission_item_message(1, 1, seq, frame, command, 0, 1, 0, p2, 0,
                                                     0, lat, lon, alt)

    loader.add(item(0, 0, 16, 0, *_HOME))
    loader.add(item(1, 3, 178, 1.5, 0, 0, 0), comment="speed 1.5 m/s")
    for seq in range(2, 6):
        loader.add(item(seq, 3, 16, 0, _HOME[0] + 5e-5 * seq, _HOME[1] + 2e-5 * seq, 0.0))
    loader.save(str(path))
    return loader.count()


#: ArduPilot's autotest mission format (Tools/autotest/ArduRover_Tests/*/*.txt): ``%f``
#: columns, a DO_CHANGE_SPEED in frame 3 at 0,0, and no newline after the last line.
_AUTOTEST_TXT = "\n".join([
    "QGC WPL 110",
    "0\t0\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t-35.363261\t149.165230\t584.000000\t1",
    "1\t0\t3\t178\t0.000000\t2.000000\t0.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1",
    "2\t0\t3\t16\t0.000000\t0.000000\t0.000000\t0.000000\t-35.363161\t149.165330\t0.000000\t1",
    "3\t0\t3\t16\t0.000000\t0.000000\t0.000000\t0.000000\t-35.363061\t149.165230\t0.000000\t1",
])


def test_a_txt_mission_written_by_pymavlink_uploads_and_downloads(
        start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0, home=(*_HOME, 0.0))
    url = rover.endpoints[0]
    written = tmp_path / "wp-save.txt"
    count = _mavproxy_txt(written)
    text = written.read_text()
    assert "# speed 1.5 m/s\n" in text and "\t1.500000\t" in text  # pymavlink's own layout
    assert main(["upload", str(written), "--connect", url, "-q"]) == ExitCode.OK
    assert "mission: " in capsys.readouterr().out
    assert len(rover.state.mission_items) == count == 6
    # Downloaded into a .txt, it is QGC WPL that pymavlink reads back, item for item.
    onboard = tmp_path / "onboard.txt"
    assert main(["download", "--connect", url, "-o", str(onboard), "-q"]) == ExitCode.OK
    assert onboard.read_text().startswith("QGC WPL 110\n")
    again = mavwp.MAVWPLoader()
    assert again.load(str(onboard)) == count
    assert [again.wp(i).command for i in range(count)] == [16, 178, 16, 16, 16, 16]
    assert abs(again.wp(5).x - (_HOME[0] + 2.5e-4)) < 1e-6


def test_an_autotest_txt_mission_uploads(start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0, home=(*_HOME, 0.0))
    path = tmp_path / "rover1.txt"
    path.write_text(_AUTOTEST_TXT, encoding="utf-8")
    assert main(["upload", str(path), "--connect", rover.endpoints[0], "-q"]) == ExitCode.OK
    assert [i.command for i in rover.state.mission_items] == [16, 178, 16, 16]


def test_a_txt_that_is_no_mission_is_refused_by_its_content(tmp_path: Path, capsys) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("shopping: bread, milk\n", encoding="utf-8")
    code = main(["upload", str(path), "--connect", NO_VEHICLE])
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.BAD_INPUT, err)
    assert "line 1: not a mission file: expected QGC WPL 110 text (.waypoints or .txt" in err


def test_mission_writes_txt_as_qgc_wpl(tmp_path: Path, capsys) -> None:
    out = tmp_path / "route.txt"
    assert main(["mission", "example:paper", "-o", str(out)]) == ExitCode.OK
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out)) == len(load_mission_file(out).mission) >= 3


# -- --speed --------------------------------------------------------------------------------


@pytest.mark.parametrize("command", [
    ["run", "example:paper", "--connect", NO_VEHICLE],
    ["mission", "example:paper", "-o", "{out}"],
    ["demo"],
])
@pytest.mark.parametrize("speed", ["200", "0.01", "31"])
def test_an_impossible_speed_is_refused_at_parse_time(command: list[str], speed: str,
                                                     tmp_path: Path, capsys) -> None:
    # --speed 200 was accepted and uploaded as a DO_CHANGE_SPEED.
    argv = [a.format(out=tmp_path / "m.waypoints") for a in command] + ["--speed", speed]
    code = main(argv)
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.USAGE, err)
    assert (f"argument --speed: must be within 0.05..30 m/s, what ArduPilot Rover can be asked "
            f"to drive (it ignores a speed below 0.05 m/s and drives no faster than 30 m/s) "
            f"(got '{speed}')") in err
    assert not (tmp_path / "m.waypoints").exists()


def test_a_speed_above_what_the_vehicle_drives_is_warned_of() -> None:
    # Rover's estimate: SPEED_MAX when set, else CRUISE_SPEED / CRUISE_THROTTLE.
    params = {"SPEED_MAX": 0.0, "CRUISE_SPEED": 2.0, "CRUISE_THROTTLE": 40.0}
    assert vehicle_speed_max_m_s(params) == 5.0
    warning = speed_warning(8.0, params)
    assert warning is not None and "8 m/s is more than this vehicle can drive" in warning
    assert "top speed at 5 m/s" in warning
    assert speed_warning(4.5, params) is None
    assert speed_warning(8.0, {"SPEED_MAX": 9.0, **{k: v for k, v in params.items()
                                                   if k != "SPEED_MAX"}}) is None
    assert speed_warning(8.0, {}) is None  # nothing read: nothing said


# -- the WP_RADIUS part of a refused clearance ---------------------------------------------


def test_a_goal_refused_for_its_wp_radius_says_so(tmp_path: Path, capsys) -> None:
    # 1.5 m from obstacle-1: clear of --clearance 1, not of 1 + WP_RADIUS 2.
    map_ = load_example("paper")
    with rover_on_start(map_, wp_radius_m=2.0) as rover:
        code = main(["run", "example:paper", "--connect", rover.endpoints[0], "--goal",
                     "13.5,0", "--quiet", "--record", str(tmp_path / "rec"),
                     "--corners", "wide"])
        armed = rover.state.armed
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.NO_ROUTE, err)
    assert ("goal (13.5, 0; lat -35.3632610, lon 149.1653785) is 1.5 m from obstacle "
            "'obstacle-1', closer than the clearance 3 m (clearance 1 m + WP_RADIUS 2 m)") in err
    assert not armed


def test_a_start_refused_for_its_wp_radius_says_so(tmp_path: Path, capsys) -> None:
    map_ = load_example("paper")
    stands = Map.create(map_.obstacles, boundary=map_.boundary, origin=map_.origin,
                        start=(13.5, 0.0), goal=map_.goal)
    with rover_on_start(stands, wp_radius_m=2.0) as rover:
        code = main(["run", "example:paper", "--connect", rover.endpoints[0], "--quiet",
                     "--record", str(tmp_path / "rec"), "--corners", "wide"])
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.VEHICLE_POSITION, err)
    assert ("is 1.5 m from obstacle 'obstacle-1', closer than the clearance 3 m (clearance 1 m "
            "+ WP_RADIUS 2 m): a route keeps its clearance from every obstacle") in err
    assert "drive it clear first, or plan with a smaller clearance or WP_RADIUS" in err


# -- inside versus near, with the distance --------------------------------------------------

_SHED = Map.create([Obstacle("shed", box(20, 0, 26, 6))], boundary=box(0, -10, 40, 30))


@pytest.mark.parametrize(("goal", "said"), [
    ((23.0, 5.6), "goal (23, 5.6) is inside obstacle 'shed' (0.4 m from its edge)"),
    ((27.2, 3.0), "goal (27.2, 3) is 1.2 m from obstacle 'shed', closer than the clearance "
                  "3 m"),
    ((39.5, 3.0), "goal (39.5, 3) is 0.5 m from the boundary, closer than the clearance 3 m"),
    ((45.0, 3.0), "goal (45, 3) is outside the boundary, 5 m beyond it"),
])
@pytest.mark.parametrize("planner", ["nfs", "exact"])
def test_inside_and_near_are_told_apart_with_the_distance(goal, said, planner) -> None:
    # Once "inside obstacle 'shed' or within its clearance" for both.
    with pytest.raises(NoRouteError) as caught:
        rover_nfs.plan(_SHED, (5.0, 5.0), goal, clearance_m=3.0, planner=planner)
    assert str(caught.value) == said


_FIELD_ORIGIN = GeoOrigin(52.0, 5.0, 0.0)
_FIELD = Map.create([Obstacle("shed", box(20, 0, 26, 6))], boundary=box(0, -10, 40, 30),
                    origin=_FIELD_ORIGIN)


def _fix_at(x: float, y: float) -> VehicleFix:
    lat, lon = LocalFrame(_FIELD_ORIGIN).to_latlon(x, y)
    return VehicleFix(float(lat), float(lon), 3, 10)


def test_the_vehicle_inside_or_near_an_obstacle_is_told_apart() -> None:
    with pytest.raises(VehiclePositionError, match=r"is inside obstacle 'shed' \(0\.4 m from "
                                                   r"its edge\): the map or the vehicle"):
        check_vehicle_on_map(_FIELD, _fix_at(23.0, 5.6), clearance_m=1.0)
    with pytest.raises(VehiclePositionError, match=r"is 0\.8 m from obstacle 'shed', closer "
                                                   r"than the route's clearance 1 m \(clearance "
                                                   r"1 m \+ WP_RADIUS 0 m\): drive it clear"):
        check_vehicle_on_map(_FIELD, _fix_at(26.8, 3.0), clearance_m=1.0,
                             clearance_note="clearance 1 m + WP_RADIUS 0 m")


# -- no exponents, and lat/lon where the map has them ---------------------------------------

_tiny = st.floats(min_value=-1e-4, max_value=1e-4, allow_nan=False)
#: A shed, and a post a fraction of a millimetre across at the origin: goals a hair's breadth
#: from their edges and corners give distances and coordinates that :g wrote as exponents.
_POSTS = [Obstacle("shed", box(20, 0, 26, 6)), Obstacle("post", box(-1e-4, -1e-4, 1e-4, 1e-4))]


@settings(max_examples=80, deadline=None)
@given(dx=_tiny, dy=_tiny, clearance_m=st.sampled_from([0.0, 1e-5, 3e-7, 2.0]),
       near=st.sampled_from([(20.0, 3.0), (0.0, 0.0), (23.0, 6.0), (26.0, 0.0), (40.0, 5.0)]),
       with_origin=st.booleans(), planner=st.sampled_from(["nfs", "exact"]))
def test_no_message_prints_an_exponent(dx: float, dy: float, clearance_m: float,
                                       near: tuple[float, float], with_origin: bool,
                                       planner: str) -> None:
    # Once "goal (-1.83612e-05, 3) is inside obstacle ..." from the :g formats.
    map_ = Map.create(_POSTS, boundary=box(-10, -10, 40, 30),
                      origin=_FIELD_ORIGIN if with_origin else None)
    goal = (near[0] + dx, near[1] + dy)
    try:
        rover_nfs.plan(map_, (-5.0, -5.0), goal, clearance_m=clearance_m, planner=planner)
    except NoRouteError as error:
        assert not EXPONENT.search(str(error)), str(error)


def test_an_error_on_a_latlon_map_gives_lat_and_lon(tmp_path: Path, capsys) -> None:
    path = Path(__file__).parent / "data" / "maps" / "field.geojson"
    geo = rover_nfs.load_map(path)
    assert geo.origin is not None
    pond = geo.obstacles[0].polygon.representative_point()
    lat, lon = LocalFrame(geo.origin).to_latlon(pond.x, pond.y)
    code = main(["plan", str(path), "--goal-latlon", f"{float(lat):.7f},{float(lon):.7f}"])
    err = capsys.readouterr().err
    assert_clean(code, ExitCode.NO_ROUTE, err)
    assert f"lat {float(lat):.7f}, lon {float(lon):.7f}) is inside obstacle 'pond'" in err
    # And from Python the same, with the local metres too.
    with pytest.raises(NoRouteError, match=rf"goal \(-?\d+(\.\d+)?, -?\d+(\.\d+)?; lat "
                                           rf"{float(lat):.7f}, lon {float(lon):.7f}\) is "
                                           r"inside obstacle 'pond'"):
        rover_nfs.plan(geo, goal=(pond.x, pond.y))
