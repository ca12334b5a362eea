"""``rover-nfs plan`` end to end: output, JSON, picture, and an exit code per failure kind."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import shapely

from rover_nfs.cli.arguments import DEFAULT_CLEARANCE_M
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.cli.plan_cmd import format_number
from rover_nfs.examples import load_example
from rover_nfs.geodesy import GeoOrigin, LocalFrame


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rover_nfs.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_plan_example_json_has_the_documented_fields(capsys) -> None:
    # Clearance 0: the paper's figures route through the obstacles' corners themselves.
    assert main(["plan", "example:paper", "--planner", "nfs-paper", "--clearance", "0",
                 "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"planner", "points", "length_m", "time_s", "trace", "origin",
                        "points_latlon", "start", "goal", "notes"}
    assert out["planner"] == "nfs-paper"
    assert out["points"][0] == [0.0, 0.0] and out["points"][-1] == [100.0, 0.0]
    assert len(out["trace"]["temporary_sources"]) == 3  # nodes 5, 6, 2 of the paper
    assert out["length_m"] == pytest.approx(108.1913, abs=1e-3)


def test_plan_with_plot_writes_a_png(tmp_path: Path, capsys) -> None:
    picture = tmp_path / "route.png"
    code = main(["plan", "example:field", "--clearance", "2", "--plot", str(picture)])
    assert code == ExitCode.OK
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "corners" in capsys.readouterr().out


def test_plan_start_and_goal_override_the_map(capsys) -> None:
    assert main(["plan", "example:paper", "--start", "0,20", "--goal", "100,20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["points"][0] == [0.0, 20.0] and out["points"][-1] == [100.0, 20.0]
    assert out["start"]["source"] == "--start" and out["goal"]["source"] == "--goal"


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["plan", "missing.json"], ExitCode.BAD_INPUT, "missing.json: no such file"),
        (["plan", "example:paper", "--start", "20,0"], ExitCode.NO_ROUTE,
         "start (20, 0; lat -35.3632610, lon 149.1654500) is inside obstacle 'obstacle-1'"),
        (["plan", "example:paper", "--goal", "500,0"], ExitCode.NO_ROUTE, "outside the boundary"),
        (["plan", "example:paper", "--start", "1;2"], ExitCode.USAGE, "expected X,Y"),
        (["plan", "example:paper", "--clearance", "-1"], ExitCode.USAGE, "finite distance >= 0"),
        (["plan", "example:paper", "--planner", "bfs"], ExitCode.USAGE, "invalid choice"),
    ],
)
def test_errors_have_their_exit_code_and_no_traceback(args, code, message, capsys) -> None:
    # In this process (main returns, never raises); test_robust_cli runs such errors as real
    # processes.
    result = main(args)
    err = capsys.readouterr().err
    assert result == code, err
    assert message in err
    assert "Traceback" not in err


def test_bad_map_file_names_file_and_field(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 0]]}]}')
    code = main(["plan", str(bad), "--start", "0,0", "--goal", "1,1"])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT
    assert "bad.json" in err and "obstacles[0].polygon" in err
    assert "Traceback" not in err


def test_help_explains_planners_and_exit_codes(capsys) -> None:
    assert main(["plan", "--help"]) == 0
    out = capsys.readouterr().out
    for word in ("nfs-paper", "exact", "exit codes", "example:field", "--clearance"):
        assert word in out


def test_no_command_prints_help_and_usage_code() -> None:
    result = run_cli()
    assert result.returncode == ExitCode.USAGE
    assert "plan" in result.stderr


# --- frames: the origin, start and goal, where each came from, in metres and degrees -------

HOME = GeoOrigin(-35.363261, 149.16523, 584.09)
FRAME = LocalFrame(HOME)


def latlon_of(x_east_m: float, y_north_m: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x_east_m, y_north_m)
    return float(lat), float(lon)


def simple_item(command: int, lat_lon: tuple[float, float] | None, frame: int = 3
                ) -> dict[str, Any]:
    lat, lon = lat_lon if lat_lon is not None else (None, None)
    return {"type": "SimpleItem", "command": command, "frame": frame, "autoContinue": True,
            "doJumpId": 1, "params": [0, 0, 0, None, lat, lon, 0]}


def write_plan(path: Path, items: list[dict[str, Any]],
               obstacle: tuple[float, float, float, float] = (20, -5, 30, 5)) -> Path:
    """A .plan with home at ``HOME`` (local (0, 0)), one square exclusion zone (x0, y0, x1, y1
    in local metres) and ``items``."""
    x0, y0, x1, y1 = obstacle
    zone = [list(latlon_of(x, y)) for x, y in ((x0, y0), (x0, y1), (x1, y1), (x1, y0))]
    path.write_text(json.dumps({
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 3, "vehicleType": 10, "items": items,
                    "plannedHomePosition": [HOME.lat_deg, HOME.lon_deg, HOME.alt_m]},
        "geoFence": {"version": 2, "circles": [], "polygons": [
            {"inclusion": False, "polygon": zone, "version": 1}]},
        "rallyPoints": {"version": 2, "points": []},
    }))
    return path


def mission_plan(tmp_path: Path) -> Path:
    return write_plan(tmp_path / "mission.plan", [
        simple_item(16, latlon_of(10.0, 20.0)),
        simple_item(178, None, frame=2),  # DO_CHANGE_SPEED: no position
        simple_item(16, latlon_of(60.0, 0.0)),
        simple_item(20, None, frame=2),  # RETURN_TO_LAUNCH: no position of its own
    ])


def test_plan_file_starts_at_home_and_ends_at_the_last_waypoint(tmp_path: Path, capsys) -> None:
    path = mission_plan(tmp_path)
    assert main(["plan", str(path), "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert out["points"][0] == [0.0, 0.0]
    assert out["points"][-1] == pytest.approx([60.0, 0.0], abs=1e-6)
    assert out["start"]["source"] == "mission.plannedHomePosition"
    assert out["goal"]["source"].startswith("mission.items[2], the last of 2 mission waypoints")
    assert out["origin"] == {"lat_deg": HOME.lat_deg, "lon_deg": HOME.lon_deg,
                             "alt_m": HOME.alt_m, "source": "mission.plannedHomePosition"}
    assert main(["plan", str(path)]) == ExitCode.OK
    lines = capsys.readouterr().out.splitlines()
    assert "start: x 0.00, y 0.00 m; lat -35.3632610, lon 149.1652300 " \
           "(mission.plannedHomePosition)" in lines
    lat, lon = latlon_of(60.0, 0.0)
    assert any(line.startswith(f"goal: x 60.00, y 0.00 m; lat {lat:.7f}, lon {lon:.7f} "
                               "(mission.items[2], ") for line in lines), lines


def test_human_output_says_the_origin_and_both_frames_of_start_and_goal(capsys) -> None:
    assert main(["plan", "example:field"]) == ExitCode.OK
    lines = capsys.readouterr().out.splitlines()
    field = load_example("field")
    assert field.origin is not None and field.start is not None and field.goal is not None
    o = field.origin
    assert lines[0].startswith("nfs: ")  # the summary stays the first line
    assert lines[1] == (f'origin: lat {o.lat_deg:.7f}, lon {o.lon_deg:.7f}, alt {o.alt_m:.2f} m '
                        '("origin" in the file)')
    frame = LocalFrame(o)
    for line, name, (x, y) in zip(lines[2:4], ("start", "goal"), (field.start, field.goal),
                                  strict=True):
        lat, lon = (float(v) for v in frame.to_latlon(x, y))
        assert line == (f"{name}: x {x:.2f}, y {y:.2f} m; lat {lat:.7f}, lon {lon:.7f} "
                        f'("{name}" in the file)')


def test_json_gives_every_route_point_in_degrees(capsys) -> None:
    assert main(["plan", "example:field", "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    field = load_example("field")
    assert field.origin is not None
    frame = LocalFrame(field.origin)
    assert len(out["points_latlon"]) == len(out["points"]) > 2
    for (lat, lon), (x, y) in zip(out["points_latlon"], out["points"], strict=True):
        back_x, back_y = frame.to_local(lat, lon)
        assert math.hypot(float(back_x) - x, float(back_y) - y) < 1e-6
    assert out["origin"]["source"] == '"origin" in the file'
    assert out["start"]["lat_deg"] == out["points_latlon"][0][0]


def test_map_without_origin_has_no_degrees(tmp_path: Path, capsys) -> None:
    path = tmp_path / "local.json"
    path.write_text(json.dumps({"frame": "local", "start": [0, 0], "goal": [10, 0]}))
    assert main(["plan", str(path), "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert out["origin"] is None and out["points_latlon"] is None
    assert "lat_deg" not in out["start"] and out["start"]["source"] == '"start" in the file'
    assert main(["plan", str(path)]) == ExitCode.OK
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == "origin: none, the map has local metres only (x east, y north)"
    assert lines[2] == 'start: x 0.00, y 0.00 m ("start" in the file)'


@pytest.mark.parametrize("option", ["--start-latlon", "--goal-latlon"])
def test_latlon_endpoints_land_on_their_local_point(option: str, capsys) -> None:
    field = load_example("field")
    assert field.origin is not None
    lat, lon = (float(v) for v in LocalFrame(field.origin).to_latlon(60.0, 4.0))
    assert main(["plan", "example:field", option, f"{lat!r},{lon!r}", "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    end = "start" if option == "--start-latlon" else "goal"
    point = out["points"][0 if end == "start" else -1]
    assert point == pytest.approx([60.0, 4.0], abs=1e-6)
    assert out[end]["source"] == option
    assert (out[end]["lat_deg"], out[end]["lon_deg"]) == pytest.approx((lat, lon), abs=1e-9)


def test_latlon_on_a_map_without_origin_names_the_file_and_the_option(tmp_path: Path,
                                                                       capsys) -> None:
    path = tmp_path / "local.json"
    path.write_text(json.dumps({"frame": "local", "start": [0, 0], "goal": [10, 0]}))
    assert main(["plan", str(path), "--goal-latlon", "-35.36,149.16"]) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"rover-nfs plan: error: {path}: origin: the map has no geographic "
                          "origin, so --goal-latlon cannot be placed")
    assert err.count("\n") == 1


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--start", "0,0", "--start-latlon", "-35.3632,149.1652"],
         "argument --start-latlon: not allowed with argument --start"),
        (["--goal-latlon", "-33.9,18.4"], "from the map's origin (limit 50 km)"),
        (["--goal-latlon", "149.1652,-35.3632"], "latitude must be within -90..90"),
    ],
)
def test_latlon_argument_mistakes_are_usage_errors(options: list[str], message: str,
                                                   capsys) -> None:
    assert main(["plan", "example:field", *options]) == ExitCode.USAGE
    err = capsys.readouterr().err
    assert err.startswith("usage: rover-nfs plan") and message in err
    assert "Traceback" not in err


def test_default_clearance_is_the_shared_default(capsys) -> None:
    assert main(["plan", "example:paper", "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert out["clearance_m"] == DEFAULT_CLEARANCE_M == 1.0
    paper = load_example("paper")
    route = shapely.LineString(out["points"])
    for obstacle in paper.obstacles:
        assert route.distance(obstacle.polygon) >= 1.0 - 1e-6
    assert main(["plan", "--help"]) == 0
    help_text = " ".join(capsys.readouterr().out.split())
    assert "plus a margin (default: 1)" in help_text


def test_numbers_never_show_minus_zero(tmp_path: Path, capsys) -> None:
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps({"frame": "local", "origin": {"lat_deg": 0.0, "lon_deg": -0.0},
                                "start": [-1e-9, -0.0], "goal": [10, -1e-12]}))
    assert main(["plan", str(path)]) == ExitCode.OK
    text = capsys.readouterr().out
    assert "-0.00" not in text and "-0 m" not in text
    assert "start        0.00       0.00" in text
    assert main(["plan", str(path), "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert out["points"][-1] == [10.0, -1e-12]  # a real value keeps its sign
    assert math.copysign(1.0, out["points"][0][1]) == 1.0  # -0.0 is written as 0.0


def test_format_number_drops_the_sign_of_a_zero_only() -> None:
    assert format_number(-0.004) == "0.00" and format_number(-0.005001) == "-0.01"
    assert format_number(-0.0, "g") == "0" and format_number(-1e-7, "7.1f") == "    0.0"
    assert format_number(-3.25, "7.1f") == "   -3.2"


def test_plot_into_a_missing_folder_is_refused_before_planning(tmp_path: Path, capsys) -> None:
    picture = tmp_path / "no" / "such" / "route.png"
    assert main(["plan", "example:paper", "--plot", str(picture)]) == ExitCode.USAGE
    err = capsys.readouterr().err
    assert f"argument --plot: folder '{picture.parent}' does not exist" in err
    assert not (tmp_path / "no").exists()


def test_no_route_from_a_start_the_file_chose_says_where_it_came_from(tmp_path: Path,
                                                                      capsys) -> None:
    path = write_plan(tmp_path / "home-in-zone.plan", [simple_item(16, latlon_of(60.0, 0.0))],
                      obstacle=(-5, -5, 5, 5))
    assert main(["plan", str(path)]) == ExitCode.NO_ROUTE
    err = capsys.readouterr().err
    assert err == ("rover-nfs plan: error: start (0, 0; lat -35.3632610, lon 149.1652300) is "
                   "inside obstacle 'exclusion-polygon-1' (5 m from its edge) (the start is "
                   "mission.plannedHomePosition)\n")
    # Given by the user, the point needs no explanation.
    assert main(["plan", str(path), "--start", "1,1"]) == ExitCode.NO_ROUTE
    assert "the start is" not in capsys.readouterr().err


def test_map_notes_are_shown(tmp_path: Path, capsys) -> None:
    path = write_plan(tmp_path / "survey.plan", [
        simple_item(16, latlon_of(60.0, 0.0)),
        {"type": "ComplexItem", "complexItemType": "survey", "version": 5},
    ])
    assert main(["plan", str(path)]) == ExitCode.OK
    out = capsys.readouterr().out
    assert ("note: mission.items[1] (survey): complex mission items (after the goal) are not "
            "read; the goal is the last simple waypoint") in out.splitlines()
    assert main(["plan", str(path), "--json"]) == ExitCode.OK
    assert json.loads(capsys.readouterr().out)["notes"] == [
        "mission.items[1] (survey): complex mission items (after the goal) are not read; the "
        "goal is the last simple waypoint"]


def test_geojson_written_lat_lon_is_a_bad_file_naming_the_fix(tmp_path: Path, capsys) -> None:
    path = tmp_path / "swapped.geojson"
    ring = [[lat, lon] for lat, lon in (latlon_of(0, 0), latlon_of(10, 0), latlon_of(10, 10))]
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "obstacle", "id": "shed"},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]}))
    assert main(["plan", str(path), "--start", "0,0", "--goal", "1,1"]) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"rover-nfs plan: error: {path}: features[0].geometry.coordinates[0]"
                          "[0][1]: latitude must be within [-90, 90] degrees")
    assert "of the obstacle 'shed' looks written [lat, lon]" in err
    assert "GeoJSON is [lon, lat] (RFC 7946 §3.1.1): swap the two values" in err
