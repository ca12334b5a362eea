"""``plan`` and ``mission`` with corners placed for the track Rover drives: the expected
driving time and the parameters it was worked out with, ``--corners`` and ``--prefer``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.mission import Command, loads_waypoints
from rover_nfs.planning.corner_model import DrivingParams, predict_route


def run_main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_plan_reports_the_expected_driving_time_and_its_parameters(capsys) -> None:
    code, out, _ = run_main(["plan", "example:field", "--wp-speed", "3", "--json"], capsys)
    assert code == ExitCode.OK
    data = json.loads(out)
    driving = data["driving"]
    assert driving["corners"] == "none"  # plan's route as planned, unless --corners
    assert driving["driving_params"]["WP_SPEED"] == 3.0
    assert driving["driving_params"]["WP_RADIUS"] == 2.0  # ArduPilot's default
    expected = predict_route([tuple(p) for p in data["points"]],
                             DrivingParams(wp_speed_m_s=3.0)).time_s
    assert driving["expected_time_s"] == pytest.approx(expected)
    code, out, _ = run_main(["plan", "example:field", "--corners", "placed"], capsys)
    assert code == ExitCode.OK
    assert "expected driving time" in out and "(corners placed:" in out
    assert "driving parameters: WP_SPEED 2 m/s, WP_RADIUS 2 m" in out


def test_plan_placed_keeps_the_clearance_and_wide_is_longer(capsys) -> None:
    lengths = {}
    for corners in ("placed", "wide"):
        code, out, _ = run_main(["plan", "example:paper", "--corners", corners, "--json"],
                                capsys)
        assert code == ExitCode.OK
        data = json.loads(out)
        lengths[corners] = data["length_m"]
        if corners == "placed":
            assert data["driving"]["closest_m"] >= 1.2 - 1e-9
    assert lengths["placed"] < lengths["wide"]


def test_mission_places_corners_by_default_and_wide_on_request(tmp_path: Path, capsys) -> None:
    written = {}
    for corners in ("placed", "wide", "none"):
        path = tmp_path / f"{corners}.waypoints"
        code, out, _ = run_main(["mission", "example:paper", "--corners", corners, "-o",
                                 str(path)], capsys)
        assert code == ExitCode.OK, out
        assert f"(corners {corners}" in out
        items = loads_waypoints(path.read_text(encoding="utf-8")).items
        written[corners] = [i for i in items[1:] if i.command == Command.NAV_WAYPOINT]
    # The same corners, placed ones pushed out, wide ones planned further out still.
    assert len(written["placed"]) == len(written["wide"]) == len(written["none"])
    assert written["placed"] != written["none"]


def test_prefer_and_corners_are_checked(capsys) -> None:
    code, _, err = run_main(["plan", "example:paper", "--prefer", "fast"], capsys)
    assert code == ExitCode.USAGE and "--prefer" in err
    code, _, err = run_main(["mission", "example:paper", "--corners", "tight", "-o",
                             "x.waypoints"], capsys)
    assert code == ExitCode.USAGE and "--corners" in err
