"""The command line: options, and a real ``python -m sitl`` process stopped with SIGTERM."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sitl_fixtures import MavClient

from sitl.cli import build_parser, config_from_args


def test_parser_reads_every_option() -> None:
    args = build_parser().parse_args([
        "--listen", "tcp:127.0.0.1:0", "--listen", "udp:127.0.0.1:0",
        "--home", "52.0,5.0,10,90", "--speedup", "4", "--seed", "9", "--ekf-delay-s", "1.5",
        "--loss", "0.2", "--dup", "0.05", "--reorder", "0.05", "--latency-ms", "80",
        "--baud", "57600", "--request-int", "--param", "WP_RADIUS=1.5",
    ])
    config = config_from_args(args)
    assert config.listen == ("tcp:127.0.0.1:0", "udp:127.0.0.1:0")
    assert config.home == (52.0, 5.0, 10.0, 90.0) and config.speedup == 4.0
    assert config.faults.loss == 0.2 and config.faults.baud == 57600 and config.faults.seed == 9
    assert config.request_int and config.params == {"WP_RADIUS": 1.5}


@pytest.mark.parametrize("bad", [["--listen", "serial:/dev/x"], ["--loss", "2"],
                                 ["--home", "95,0"], ["--speedup", "0"]])
def test_bad_options_are_usage_errors(bad: list[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(bad)
    assert exit_info.value.code == 2


def test_process_serves_and_stops_cleanly_on_sigterm(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    process = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--listen", "tcp:127.0.0.1:0", "--speedup", "10",
         "--summary", str(summary)],
        stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()  # "sitl: serving MAVLink on tcp:127.0.0.1:PORT"
        match = re.search(r"(tcp:127\.0\.0\.1:\d+)", line)
        assert match, line
        client = MavClient(match.group(1))
        try:
            assert client.recv("HEARTBEAT", 5.0) is not None
        finally:
            client.close()
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=5)
        if process.stderr is not None:
            process.stderr.close()
    assert "track" in json.loads(summary.read_text())
    time.sleep(0)  # nothing left running


# -- misuse: clear errors, distinct exit codes, never a traceback ---------------------------

def sitl_main(argv: list[str]) -> int:
    from sitl.cli import main

    return main(argv)


def rover_nfs_main(argv: list[str]) -> int:
    from rover_nfs.cli.main import main

    return main(["sitl", *argv])


ENTRY_POINTS = pytest.mark.parametrize("entry", [sitl_main, rover_nfs_main],
                                       ids=["python -m sitl", "rover-nfs sitl"])


@ENTRY_POINTS
def test_unknown_parameter_is_a_usage_error_naming_it_with_close_names(
        entry, capsys: pytest.CaptureFixture[str]) -> None:
    # Was: KeyError, exit 1 and "This is a bug in rover-nfs".
    assert entry(["--param", "WP_RADUIS=1"]) == 2
    err = capsys.readouterr().err
    assert "--param" in err and "unknown parameter 'WP_RADUIS'" in err
    assert "did you mean WP_RADIUS" in err
    assert "bug" not in err and "Traceback" not in err
    assert entry(["--param", "FOO_BAR=1"]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'FOO_BAR'" in err and "MIS_DONE_BEHAVE" in err  # all known


@ENTRY_POINTS
@pytest.mark.parametrize(("value", "message"), [
    ("WP_RADIUS=abc", "WP_RADIUS=abc: value 'abc' is not a number"),
    ("WP_RADIUS=nan", "WP_RADIUS=nan: value 'nan' is not finite"),
    ("WP_RADIUS", "expected NAME=VALUE, e.g. WP_RADIUS=1.5, got 'WP_RADIUS'"),
    ("=3", "expected NAME=VALUE"),
])
def test_bad_parameter_values_say_what_is_wrong(
        entry, value: str, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert entry(["--param", value]) == 2
    err = capsys.readouterr().err
    assert "argument --param: " in err and message in err


@ENTRY_POINTS
@pytest.mark.parametrize(("home", "message"), [
    ("52,5,0,400", "heading must be within 0..360 degrees, got 400"),
    ("52,5,0,-1", "heading must be within 0..360 degrees, got -1"),
    ("52,5,12000", "altitude must be within -500..9000 m above mean sea level, got 12000"),
    ("95,5", "latitude must be within -90..90 degrees, got 95"),
    ("-35.3,200", "longitude must be within -180..180 degrees, got 200"),
    ("52,inf", "home values must be finite numbers"),
    ("52", "expected LAT,LON[,ALT[,HEADING]]"),
    ("52,x", "not numbers: '52,x'"),
])
def test_bad_home_is_refused_saying_which_value(
        entry, home: str, message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert entry(["--home", home]) == 2
    err = capsys.readouterr().err
    assert "argument --home: " in err and message in err


@ENTRY_POINTS
def test_negative_home_coordinates_are_read_as_the_value(
        entry, capsys: pytest.CaptureFixture[str]) -> None:
    # Was (python -m sitl): "argument --home: expected one argument". Parsing gets past
    # --home here and stops at the unknown parameter after it.
    assert entry(["--home", "-35.363261,149.165230,584,353", "--param", "NOPE=1"]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter 'NOPE'" in err and "argument --home" not in err
    assert entry(["--home", "-95.0,149.1"]) == 2
    assert "latitude must be within -90..90 degrees, got -95" in capsys.readouterr().err


def test_negative_home_reaches_the_config() -> None:
    from sitl.cli import _attach_negative_values

    argv = _attach_negative_values(["--home", "-35.363261,149.165230,584,353", "--listen",
                                    "tcp:127.0.0.1:0", "--", "-1,2"])
    assert argv == ["--home=-35.363261,149.165230,584,353", "--listen", "tcp:127.0.0.1:0",
                    "--", "-1,2"]
    config = config_from_args(build_parser().parse_args(argv[:3]))
    assert config.home == (-35.363261, 149.16523, 584.0, 353.0)


@ENTRY_POINTS
@pytest.mark.parametrize(("argv", "message"), [
    (["--loss", "lots"], "argument --loss: expected a probability within 0..1, got 'lots'"),
    (["--speedup", "inf"], "argument --speedup: expected a positive number, got 'inf'"),
    (["--baud", "0"], "argument --baud: must be positive, got 0"),
    (["--sysid", "300"], "argument --sysid: must be a MAVLink system id 1..255, got 300"),
    (["--drop-types", "MISSION_ITEM_REACHD"],
     "argument --drop-types: 'MISSION_ITEM_REACHD' is not a MAVLink message type; did you "
     "mean MISSION_ITEM_REACHED"),
    (["--home", "52,5", "--home-from-map", "example:paper"],
     "argument --home-from-map: not allowed with argument --home"),
])
def test_other_bad_options_are_usage_errors(
        entry, argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert entry(argv) == 2
    assert message in capsys.readouterr().err


@ENTRY_POINTS
def test_help_lists_the_exit_codes(entry, capsys: pytest.CaptureFixture[str]) -> None:
    assert entry(["--help"]) == 0
    out = capsys.readouterr().out
    assert "exit codes:" in out
    for line in ("0  stopped by SIGINT or SIGTERM", "2  bad arguments",
                 "3  unusable input: a map (--map, --home-from-map)",
                 "5  cannot listen on a --listen address"):
        assert line in out


def test_map_takes_a_built_in_example() -> None:
    config = config_from_args(build_parser().parse_args(["--map", "example:paper"]))
    assert config.field_map is not None and len(config.field_map.obstacles) == 2
    assert config.home == (-35.363262, 149.165237, 584.0, 353.0)  # --map does not move home


@ENTRY_POINTS
@pytest.mark.parametrize(("option", "value", "message"), [
    ("--map", "example:nope", "--map example:nope: no built-in example named 'nope'"),
    ("--map", "no-such-map.json", "--map no-such-map.json: "),
    ("--home-from-map", "example:nope", "--home-from-map example:nope: no built-in example"),
])
def test_unusable_map_is_exit_3_naming_the_option(
        entry, option: str, value: str, message: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    assert entry(["--listen", "tcp:127.0.0.1:0", option, value]) == 3
    err = capsys.readouterr().err
    assert f"sitl: error: {message}" in err and "Traceback" not in err


def test_home_from_map_starts_at_the_maps_start_facing_its_goal() -> None:
    from rover_nfs.examples import load_example
    from rover_nfs.geodesy import LocalFrame

    paper = load_example("paper")
    assert paper.origin is not None and paper.start is not None
    lat, lon = LocalFrame(paper.origin).to_latlon(*paper.start)
    config = config_from_args(build_parser().parse_args(["--home-from-map", "example:paper"]))
    assert config.home[:3] == pytest.approx((float(lat), float(lon), paper.origin.alt_m))
    assert config.home[3] == pytest.approx(90.0)  # the goal is due east of the start
    assert config.field_map is not None and config.field_map.name == paper.name
    # With --map as well, that one is the collision monitor's.
    config = config_from_args(build_parser().parse_args(
        ["--home-from-map", "example:paper", "--map", "example:field"]))
    assert config.field_map is not None and config.field_map.name == load_example("field").name
    assert config.home[3] == pytest.approx(90.0)


def test_home_from_the_field_example_faces_north_east() -> None:
    config = config_from_args(build_parser().parse_args(["--home-from-map", "example:field"]))
    assert config.home[3] == pytest.approx(45.0)  # start (4, 4), goal (119.24, 119.24)


def write_map(tmp_path: Path, **keys: object) -> str:
    data = {"frame": "local", "obstacles": [
        {"id": "box", "polygon": [[5, -1], [7, -1], [7, 1], [5, 1]]}], **keys}
    path = tmp_path / "map.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    return str(path)


@ENTRY_POINTS
@pytest.mark.parametrize(("keys", "message"), [
    ({"start": [0, 0], "goal": [10, 0]}, "the map has no geographic origin"),
    ({"origin": {"lat_deg": 52.0, "lon_deg": 5.0}, "goal": [10, 0]},
     "the map has no start point"),
])
def test_home_from_map_needs_an_origin_and_a_start(
        entry, tmp_path: Path, keys: dict[str, object], message: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    path = write_map(tmp_path, **keys)
    assert entry(["--listen", "tcp:127.0.0.1:0", "--home-from-map", path]) == 3
    err = capsys.readouterr().err
    assert f"sitl: error: --home-from-map {path}: {message}" in err


def test_home_from_map_serves_from_the_maps_start(capsys: pytest.CaptureFixture[str]) -> None:
    import threading

    from sitl.cli import run

    args = build_parser().parse_args(["--listen", "tcp:127.0.0.1:0", "--home-from-map",
                                      "example:paper"])
    stop = threading.Event()
    stop.set()  # serve, then stop at once
    assert run(args, stop_event=stop) == 0
    err = capsys.readouterr().err
    assert re.search(r"sitl: serving MAVLink on tcp:127\.0\.0\.1:\d+", err)
    assert "sitl: stopped" in err
