"""``rover-nfs run --through`` with a DO_JUMP loop against a real ArduPilot Rover SITL (opt-in,
as ``test_ardupilot_sitl``: set ``ARDUPILOT_SITL_BIN``, and ``ARDUPILOT_SITL_DEFAULTS`` to
``Tools/autotest/default_params/rover.parm`` (without it a fresh SITL refuses to arm: "3D
Accel calibration needed"); run one at a time with
``python -m pytest -p no:xdist -m ardupilot tests/test_ardupilot_sitl_through.py``).

What it shows of ArduPilot Rover (``AP_Mission.cpp``, ``Rover/mode_auto.cpp``): the routed
mission's ``DO_JUMP`` (its target renumbered for the inserted waypoints) sends the rover round
the patrol again, saying "Mission: N Jump 1/1"; the ``NAV_DELAY`` and ``NAV_LOITER_TIME`` are
waited out on both laps without the run taking them for a stall; the run ends at the last item,
after the loop, and the driven track keeps the clearance.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pymavlink import mavutil
from run_fixtures import closest_approach_m
from test_ardupilot_sitl import BINARY, _config
from test_run_through import GOAL_ITEMS, MAP, patrol, write

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.mission import Command, Mission, loads_waypoints

pytestmark = [
    pytest.mark.ardupilot,
    pytest.mark.skipif(not BINARY, reason="set ARDUPILOT_SITL_BIN to an ArduPilot Rover SITL "
                                          "binary (ardurover) to run against real ArduPilot"),
]

CLEARANCE_M = 1.0


def _vehicle_texts(tlog: Path) -> list[str]:
    """The vehicle's status texts in the record's telemetry log, in order."""
    texts: list[str] = []
    log = mavutil.mavlink_connection(str(tlog))
    try:
        while (message := log.recv_match(type="STATUSTEXT")) is not None:
            if message.get_srcSystem() == 1:
                texts.append(message.text)
    finally:
        log.close()
    return texts


@pytest.mark.timeout(600)
def test_a_through_run_with_a_jump_on_ardupilot_sitl(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    from sitl.ardupilot import ArduPilotSitl

    config = _config(tmp_path)
    record = tmp_path / "record"
    # Its NAV_LOITER_TIME has param3 0, which ArduPilot reads back as its direction, 1
    # (AP_Mission::mission_cmd_to_mavlink_int): the read-back check must take that.
    items = list(patrol(1).items)
    assert items[6].command == Command.NAV_LOITER_TIME and items[6].param3 == 0.0
    mission = write(tmp_path / "patrol.waypoints", Mission(tuple(items), home_seq0=True))
    with ArduPilotSitl(config) as sitl:
        code = main(["run", "example:paper", "--connect", sitl.endpoint, "--timeout", "60",
                     "--ready-timeout", "180", "--clearance", f"{CLEARANCE_M:g}",
                     "--through", str(mission), "--record", str(record)])
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    summary = json.loads((record / "summary.json").read_text(encoding="utf-8"))
    assert summary["outcome"] == "complete" and summary["goals_reached"] == [1, 2, 3, 4]
    routed = loads_waypoints((record / "mission.waypoints").read_text(encoding="utf-8"))
    jump_seq = next(k for k, item in enumerate(routed.items) if item.command == 177)
    texts = _vehicle_texts(record / "telemetry.tlog")
    # ArduPilot's words of the jump, and both laps' loiter and delay.
    assert f"Mission: {jump_seq} Jump 1/1" in texts, texts
    assert sum(text.startswith("Delaying") for text in texts) == 2, texts
    # The end came after the loop: the last item, at the last waypoint.
    assert summary["reached_waypoints"][-1] == len(routed.items) - 1
    goal_seqs = [g["seq"] for g in summary["goals"]]
    assert len(goal_seqs) == len(GOAL_ITEMS)
    track = [(p["x_m"], p["y_m"]) for p in json.loads(
        (record / "track.json").read_text(encoding="utf-8"))]
    assert closest_approach_m(MAP, track) >= CLEARANCE_M - 0.1
