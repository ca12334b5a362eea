"""``rover-nfs mission``: the default clearance, lat/lon ends, what it says about the frame,
output files whose folder must exist, --fence without a file that holds one, and a .plan it
writes read back as a map with the same ends."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import shapely

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.mission import load_waypoints

FIELD = load_example("field")
assert FIELD.origin is not None
FRAME = LocalFrame(FIELD.origin)


def waypoints_local(path: Path) -> list[tuple[float, float]]:
    """The NAV_WAYPOINTs of a written mission, in the map's metres (home first)."""
    mission = load_waypoints(path)
    out = []
    for item in mission.items:
        if item.command == 16:
            x, y = FRAME.to_local(item.lat_deg, item.lon_deg)
            out.append((float(x), float(y)))
    return out


def test_default_clearance_is_one_metre_and_the_route_keeps_it(tmp_path: Path, capsys) -> None:
    path = tmp_path / "m.waypoints"
    assert main(["mission", "example:field", "-o", str(path)]) == ExitCode.OK
    assert ", clearance 1 m" in capsys.readouterr().out.splitlines()[0]
    points = waypoints_local(path)  # home is seq 0, a NAV_WAYPOINT at the start
    assert points[0] == pytest.approx(FIELD.start, abs=1e-2)
    legs = shapely.LineString(points)
    # The .waypoints file holds 1e-7° (about 1 cm): allow that much.
    assert min(legs.distance(o.polygon) for o in FIELD.obstacles) >= 1.0 - 0.02
    assert main(["mission", "example:field", "--clearance", "0", "-o", str(path)]) == 0
    capsys.readouterr()
    touching = shapely.LineString(waypoints_local(path))
    assert min(touching.distance(o.polygon) for o in FIELD.obstacles) < 0.5  # the default matters


def test_output_says_the_frame(tmp_path: Path, capsys) -> None:
    assert main(["mission", "example:field", "-o", str(tmp_path / "m.waypoints")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("route: nfs, ")
    o = FIELD.origin
    assert o is not None
    assert lines[1] == (f'origin: lat {o.lat_deg:.7f}, lon {o.lon_deg:.7f}, alt {o.alt_m:.2f} m '
                        '("origin" in the file)')
    assert lines[2].startswith("start: x 4.00, y 4.00 m; lat ")
    assert lines[-1] == f"wrote {tmp_path / 'm.waypoints'}: 9 mission items"


def test_goal_latlon_becomes_the_last_waypoint(tmp_path: Path, capsys) -> None:
    lat, lon = (float(v) for v in FRAME.to_latlon(60.0, 4.0))
    path = tmp_path / "m.waypoints"
    assert main(["mission", "example:field", "--goal-latlon", f"{lat!r},{lon!r}",
                 "-o", str(path)]) == ExitCode.OK
    assert "(--goal-latlon)" in capsys.readouterr().out
    last = load_waypoints(path).items[-1]
    assert (last.lat_deg, last.lon_deg) == pytest.approx((lat, lon), abs=1e-7)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--start", "4,4", "--start-latlon", "-35.3632,149.1652"],
         "argument --start-latlon: not allowed with argument --start"),
        (["--goal-latlon", "52.0,5.0"], "from the map's origin (limit 50 km)"),
    ],
)
def test_latlon_mistakes_are_usage_errors(options: list[str], message: str, tmp_path: Path,
                                          capsys) -> None:
    path = tmp_path / "m.waypoints"
    assert main(["mission", "example:field", *options, "-o", str(path)]) == ExitCode.USAGE
    err = capsys.readouterr().err
    assert err.startswith("usage: rover-nfs mission") and message in err
    assert not path.exists()


def test_fence_without_a_file_that_holds_one_is_a_usage_error(tmp_path: Path, capsys) -> None:
    path = tmp_path / "m.waypoints"
    code = main(["mission", "example:field", "--fence", "-o", str(path)])
    assert code == ExitCode.USAGE
    err = capsys.readouterr().err
    assert err.startswith("usage: rover-nfs mission")
    assert ("rover-nfs mission: error: argument --fence: a .waypoints file holds no fence: add "
            "an output that carries one (.plan or .geojson, with -o FILE), or leave out --fence"
            ) in err
    assert not path.exists()
    # With one file that holds it, --fence is fine beside a .waypoints.
    # (30 crates need more than ArduPilot's 672 bytes of fence: the SD card's 2 kB.)
    assert main(["mission", "example:field", "--fence", "--sd-fence", "2", "-o", str(path),
                 "-o", str(tmp_path / "m.geojson")]) == ExitCode.OK


@pytest.mark.parametrize("name", ["m.waypoints", "m.plan", "m.geojson"])
def test_output_into_a_missing_folder_is_refused_at_parse_time(name: str, tmp_path: Path,
                                                               capsys) -> None:
    target = tmp_path / "missing" / name
    assert main(["mission", "example:field", "-o", str(target)]) == ExitCode.USAGE
    err = capsys.readouterr().err
    assert f"argument -o/--output: folder '{target.parent}' does not exist" in err
    assert not target.parent.exists()


def test_output_extension_is_still_checked(tmp_path: Path, capsys) -> None:
    assert main(["mission", "example:field", "-o", str(tmp_path / "m.csv")]) == ExitCode.USAGE
    assert "use one of .waypoints, .txt, .plan, .geojson" in capsys.readouterr().err


def test_a_plan_written_by_mission_reads_back_with_the_routes_ends(tmp_path: Path,
                                                                   capsys) -> None:
    written = tmp_path / "m.plan"
    assert main(["mission", "example:field", "--fence", "--sd-fence", "2",
                 "-o", str(written)]) == ExitCode.OK
    capsys.readouterr()
    assert main(["plan", str(written), "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    start_lat, start_lon = (float(v) for v in FRAME.to_latlon(*FIELD.start))
    goal_lat, goal_lon = (float(v) for v in FRAME.to_latlon(*FIELD.goal))
    assert out["origin"]["source"] == out["start"]["source"] == "mission.plannedHomePosition"
    assert out["points"][0] == [0.0, 0.0]  # home is the origin of a .plan map
    assert out["points_latlon"][0] == pytest.approx([start_lat, start_lon], abs=1e-7)
    assert out["points_latlon"][-1] == pytest.approx([goal_lat, goal_lon], abs=1e-7)
    # The corners placed for the track Rover drives (planned at 1.2 m): 7 of them.
    assert "the last of 8 mission waypoints" in out["goal"]["source"]
    assert math.isfinite(out["length_m"])
