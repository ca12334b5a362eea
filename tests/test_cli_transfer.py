"""``rover-nfs mission``, ``upload``, ``download`` and ``clear`` end to end against the simulated
rover: files written, what is printed, and an exit code per kind of failure."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from link_fixtures import (  # noqa: F401
    closed_tcp_port,
    drop_first_accepted_ack,
    flight_plan,
    udp_proxy,
)
from pymavlink import mavwp
from sitl_fixtures import start_rover  # noqa: F401

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.mission import load_plan, load_waypoints, save_waypoints

FIELD_MAP = str(Path(__file__).parent / "data" / "maps" / "field.json")


def run_cli(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rover_nfs.cli.main", *args],
                          capture_output=True, text=True, timeout=timeout_s)


def test_mission_writes_waypoints_plan_and_geojson(tmp_path: Path, capsys) -> None:
    outputs = [tmp_path / "m.waypoints", tmp_path / "m.plan", tmp_path / "m.geojson"]
    code = main(["mission", FIELD_MAP, "--clearance", "1", "--speed", "1.5", "--fence",
                 *(arg for path in outputs for arg in ("-o", str(path)))])
    assert code == ExitCode.OK
    out = capsys.readouterr().out
    assert out.startswith("route: nfs, ") and f"wrote {outputs[0]}: " in out
    mission = load_waypoints(outputs[0])
    assert mission.home_seq0 and mission.items[1].command == 178  # DO_CHANGE_SPEED 1.5 m/s
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(outputs[0])) == len(mission)
    plan = load_plan(outputs[1])
    assert plan.fence is not None and len(plan.fence.polygons) == 4  # boundary + 3 obstacles
    assert len(plan.mission) == len(mission)
    kinds = {f["properties"]["kind"] for f in json.loads(outputs[2].read_text())["features"]}
    assert {"route", "home", "waypoint", "fence_inclusion", "fence_exclusion"} <= kinds


def test_mission_needs_a_map_origin(tmp_path: Path, capsys) -> None:
    map_path = tmp_path / "no-origin.json"
    map_path.write_text(json.dumps({"frame": "local", "start": [0, 0], "goal": [10, 0]}))
    code = main(["mission", str(map_path), "-o", str(tmp_path / "m.waypoints")])
    assert code == ExitCode.BAD_INPUT
    assert "the map has no geographic origin" in capsys.readouterr().err
    assert not (tmp_path / "m.waypoints").exists()


def test_mission_fence_needs_a_file_that_holds_one(tmp_path: Path, capsys) -> None:
    code = main(["mission", FIELD_MAP, "--fence", "-o", str(tmp_path / "m.waypoints")])
    assert code == ExitCode.USAGE
    assert "argument --fence: a .waypoints file holds no fence" in capsys.readouterr().err
    assert not (tmp_path / "m.waypoints").exists()


def test_download_fence_needs_a_file_that_holds_one(tmp_path: Path, capsys) -> None:
    url = f"tcp:127.0.0.1:{closed_tcp_port()}"  # never reached: that would be exit 5
    code = main(["download", "--connect", url, "--fence", "-o", str(tmp_path / "m.waypoints")])
    assert code == ExitCode.USAGE
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith("rover-nfs download: error: argument --fence: a .waypoints file "
                           "holds no fence")
    assert not (tmp_path / "m.waypoints").exists()


def test_upload_download_clear_round_trip(start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    # On the map's start: the simulated rover's own home lies in the fence around crate-1,
    # and upload refuses a fence the vehicle stands in.
    from rover_nfs.geodesy import LocalFrame
    from rover_nfs.maps.io import load_map

    field = load_map(FIELD_MAP)
    assert field.origin is not None and field.start is not None
    lat, lon = LocalFrame(field.origin).to_latlon(*field.start)
    rover = start_rover(speedup=20.0, home=(float(lat), float(lon), field.origin.alt_m, 0.0))
    url = rover.endpoints[0]
    mission_file = tmp_path / "m.waypoints"
    assert main(["mission", FIELD_MAP, "--clearance", "1", "-o", str(mission_file)]) == 0
    capsys.readouterr()
    assert main(["upload", str(mission_file), "--connect", url, "--fence-map", FIELD_MAP,
                 "--clearance", "1"]) == ExitCode.OK
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"vehicle: ArduPilot GROUND_ROVER, system 1 component 1 on {url}"
    assert out[1].startswith("fence: ") and out[1].endswith("read-back matches: upload verified")
    assert out[3].startswith("mission: ")
    assert rover.state.fence_items and len(rover.state.mission_items) == len(
        load_waypoints(mission_file))
    # The file holds frame 3, as Mission Planner writes; sent as MISSION_ITEM_INT in that
    # frame, it verified above against the vehicle's read-back.
    frames = [int(line.split("\t")[2]) for line in mission_file.read_text().splitlines()[2:]]
    assert frames and set(frames) == {3}

    downloaded = tmp_path / "onboard.plan"
    assert main(["download", "--connect", url, "-o", str(downloaded), "--fence"]) == 0
    plan = load_plan(downloaded)
    assert plan.fence is not None and len(plan.fence.polygons) == 4
    assert len(plan.mission) == len(load_waypoints(mission_file))
    assert main(["clear", "--connect", url, "--fence"]) == ExitCode.OK
    assert "cleared the mission\ncleared the fence" in capsys.readouterr().out
    assert rover.state.mission_items == () and rover.state.fence_items == ()
    empty = tmp_path / "empty.waypoints"
    assert main(["download", "--connect", url, "-o", str(empty)]) == 0
    assert empty.read_text() == "QGC WPL 110\n"


def test_upload_over_capacity_says_what_the_vehicle_answered(
        start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    mission_file = tmp_path / "big.waypoints"
    save_waypoints(flight_plan(700), mission_file)
    code = main(["upload", str(mission_file), "--connect", rover.endpoints[0],
                 "--transfer", "mission"])
    assert code == ExitCode.VEHICLE_REJECTED == 6
    assert capsys.readouterr().err == (
        "rover-nfs upload: error: vehicle rejected the mission upload of 700 items: "
        "MAV_MISSION_NO_SPACE (the vehicle said: Only 655 items are supported)\n")


def test_upload_over_capacity_by_ftp_says_what_the_vehicle_holds_then_why(
        start_rover, tmp_path: Path, capsys) -> None:  # noqa: F811
    # ArduPilot acknowledges the close of a file it then takes only in part (it clears its
    # mission, then stores items until one does not fit): only the read-back shows it. The
    # mission protocol then says why, and the note says what the vehicle holds meanwhile.
    rover = start_rover(speedup=20.0)
    mission_file = tmp_path / "big.waypoints"
    save_waypoints(flight_plan(700), mission_file)
    code = main(["upload", str(mission_file), "--connect", rover.endpoints[0], "-q"])
    assert code == ExitCode.VEHICLE_REJECTED
    err = capsys.readouterr().err
    assert ("note: by MAVFTP the vehicle's copy is not what was sent (read-back differs from "
            "what was sent: item count: sent 700, read back 655): uploading by the mission "
            "protocol instead\n") in err
    assert err.endswith("MAV_MISSION_NO_SPACE (the vehicle said: Only 655 items are "
                        "supported)\n")


def test_upload_with_a_lost_final_ack_and_no_verify_is_confirmed_by_read_back(
        start_rover, udp_proxy, tmp_path: Path, capsys) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0, listen=["udpin:127.0.0.1:0"])
    proxy = udp_proxy(rover.endpoints[0], drop_first_accepted_ack())
    mission_file = tmp_path / "m.waypoints"
    save_waypoints(flight_plan(12), mission_file)
    # With the spec's 1.5 s timeouts: the last item is sent again, the rover answers ERROR
    # (its upload has ended), and after one more timeout the read-back decides.
    code = main(["upload", str(mission_file), "--connect", proxy.url, "--no-verify", "-q",
                 "--transfer", "mission"])
    assert code == ExitCode.OK
    assert "mission: final ACK lost; read-back matches: upload verified" in \
        capsys.readouterr().out


def test_bad_mission_file_fails_before_connecting(tmp_path: Path, capsys) -> None:
    mission_file = tmp_path / "bad.waypoints"
    mission_file.write_text("QGC WPL 110\n0\t1\t0\t16\n")
    code = main(["upload", str(mission_file), "--connect", "tcp:127.0.0.1:1"])
    assert code == ExitCode.BAD_INPUT
    assert "bad.waypoints: line 2: expected 12 tab-separated fields" in capsys.readouterr().err


def test_no_vehicle_exits_5_without_a_traceback(tmp_path: Path) -> None:
    mission_file = tmp_path / "m.waypoints"
    save_waypoints(flight_plan(3), mission_file)
    url = f"tcp:127.0.0.1:{closed_tcp_port()}"
    result = run_cli("upload", str(mission_file), "--connect", url, "--timeout", "1")
    assert result.returncode == ExitCode.LINK_ERROR == 5
    assert result.stderr == f"rover-nfs upload: error: cannot open {url}: connection refused " \
                            "(is the vehicle or simulator running and listening there?)\n"
    assert result.stdout == ""


def test_subprocess_upload_to_the_simulated_rover(start_rover, tmp_path: Path) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    mission_file = tmp_path / "m.waypoints"
    save_waypoints(flight_plan(30), mission_file)
    result = run_cli("upload", str(mission_file), "--connect", rover.endpoints[0])
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr and result.stderr == ""  # stderr is no TTY: no bar
    assert "mission: 30 mission items uploaded in " in result.stdout
    assert len(rover.state.mission_items) == 30


@pytest.mark.parametrize("output", ["no-such-folder/onboard.waypoints",
                                    "no-such-folder/deeper/onboard.plan"])
def test_download_into_a_missing_folder_is_refused_before_connecting(
        output: str, tmp_path: Path, capsys) -> None:
    # It failed with FileNotFoundError (exit 1, "This is a bug") after the download.
    url = f"tcp:127.0.0.1:{closed_tcp_port()}"  # never reached: that would be exit 5
    target = tmp_path / output
    code = main(["download", "--connect", url, "-o", str(target)])
    assert code == ExitCode.USAGE
    err = capsys.readouterr().err
    assert err.splitlines()[-1] == (
        f"rover-nfs download: error: argument -o/--output: folder {str(target.parent)!r} does "
        f"not exist (for {str(target)!r}): create it first")
    assert not target.parent.exists()


@pytest.mark.parametrize("name, message", [
    ("taken.plan", "expected a file name, got a folder"),  # made a folder below
    ("x.csv", "the extension picks the format"),
    ("x\x00.plan", "cannot contain NUL characters"),
])
def test_download_refuses_bad_output_names(name: str, message: str, tmp_path: Path,
                                           capsys) -> None:
    (tmp_path / "taken.plan").mkdir()
    url = f"tcp:127.0.0.1:{closed_tcp_port()}"
    code = main(["download", "--connect", url, "-o", f"{tmp_path}/{name}"])
    assert code == ExitCode.USAGE
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith("rover-nfs download: error: argument -o/--output: ") and \
        message in last


@pytest.mark.parametrize("command", ["mission", "upload", "download", "clear"])
def test_help_lists_examples_and_exit_codes(command: str, capsys) -> None:
    code = main([command, "--help"])
    captured = capsys.readouterr()
    assert code == 0 and "Traceback" not in captured.err
    assert "exit codes:" in captured.out and "examples:" in captured.out
    assert f"rover-nfs {command} " in captured.out
