"""``rover-nfs run`` through three goals with ``--hold`` against a real ArduPilot Rover SITL
(opt-in, as ``test_ardupilot_sitl``: set ``ARDUPILOT_SITL_BIN``, run one at a time with
``python -m pytest -p no:xdist -m ardupilot tests/test_ardupilot_sitl_goals.py``).

What it shows of ArduPilot Rover (``Rover/mode_auto.cpp``): a goal waypoint with a hold
(param1) is stopped at; the vehicle says "Reached waypoint #N. Loiter for 3 seconds" on
arriving and reports the item reached (``MISSION_ITEM_REACHED``) once the hold is over; the run
sees every goal in order, waits out each hold without taking it for a stall, and ends at the
last goal.
"""

from __future__ import annotations

import json
import math
import os
from datetime import datetime
from pathlib import Path

import pytest
from pymavlink import mavutil
from test_ardupilot_sitl import BINARY, _config

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main

pytestmark = [
    pytest.mark.ardupilot,
    pytest.mark.skipif(not BINARY, reason="set ARDUPILOT_SITL_BIN to an ArduPilot Rover SITL "
                                          "binary (ardurover) to run against real ArduPilot"),
]

GOALS = [(45.0, -20.0), (100.0, 0.0), (45.0, 22.0)]
HOLD_S = 3


def _vehicle_times(tlog: Path) -> tuple[dict[int, float], dict[int, float]]:
    """From the record's telemetry log: when the vehicle said "Reached waypoint #N. Loiter
    ..." and when it reported item N reached (wall seconds), by N."""
    said: dict[int, float] = {}
    reached: dict[int, float] = {}
    log = mavutil.mavlink_connection(str(tlog))
    try:
        while (message := log.recv_match(type=["STATUSTEXT", "MISSION_ITEM_REACHED"])) is not None:
            if message.get_srcSystem() != 1:
                continue
            stamp = float(getattr(message, "_timestamp", 0.0))
            if message.get_type() == "STATUSTEXT" and "Loiter for" in message.text:
                seq = int(message.text.split("#")[1].split(".")[0])
                said.setdefault(seq, stamp)
            elif message.get_type() == "MISSION_ITEM_REACHED":
                reached.setdefault(int(message.seq), stamp)
    finally:
        log.close()
    return said, reached


@pytest.mark.timeout(600)
def test_three_goals_with_a_hold_on_ardupilot_sitl(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from sitl.ardupilot import ArduPilotSitl

    config = _config(tmp_path)
    record = tmp_path / "record"
    goal_args = [arg for x, y in GOALS for arg in ("--goal", f"{x:g},{y:g}")]
    with ArduPilotSitl(config) as sitl:
        code = main(["run", "example:paper", "--connect", sitl.endpoint, "--timeout", "60",
                     "--ready-timeout", "180", "--clearance", "1", *goal_args,
                     "--hold", str(HOLD_S), "--record", str(record)])
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    summary = json.loads((record / "summary.json").read_text(encoding="utf-8"))
    goals = summary["goals"]
    assert [g["number"] for g in goals] == [1, 2, 3] and summary["goals_reached"] == [1, 2, 3]
    times = [g["reached_s"] for g in goals]
    assert times == sorted(times)
    for goal, entry in zip(GOALS, goals, strict=True):
        where = entry["position"]
        assert math.dist((where["x_m"], where["y_m"]), goal) <= 3.0
    # The hold, as the vehicle kept it: from its "Loiter for 3 seconds" to its report of the
    # item reached, in the vehicle's time (the wall's times the speed-up).
    said, reached = _vehicle_times(record / "telemetry.tlog")
    plan = json.loads((record / "plan.json").read_text(encoding="utf-8"))
    waypoint_seqs = _goal_seqs(record, plan)
    assert sorted(said) == waypoint_seqs, (said, waypoint_seqs)
    for seq in waypoint_seqs:
        held_s = (reached[seq] - said[seq]) * config.speedup
        assert HOLD_S - 0.5 <= held_s <= HOLD_S + 2.0, (seq, held_s)
    # The run's own goal events came no later than the vehicle's word of each arrival (the
    # first of its signals: here the position within WP_RADIUS, before Rover has stopped).
    for seq, entry in zip(waypoint_seqs, goals, strict=True):
        seen_s = datetime.fromisoformat(entry["reached_utc"]).timestamp()
        assert seen_s <= said[seq] + 0.1, (seq, entry["how"])
    assert summary["outcome"] == "complete" and "goal 3/3 reached" in out
    assert os.path.exists(record / "route.png")


def _goal_seqs(record: Path, plan: dict) -> list[int]:
    """The mission sequence numbers of the goal waypoints (home at 0; DO items count)."""
    lines = (record / "mission.waypoints").read_text(encoding="utf-8").splitlines()[1:]
    waypoint_seqs = [int(line.split("\t")[0]) for line in lines
                     if line.split("\t")[3] == "16" and line.split("\t")[0] != "0"]
    return [waypoint_seqs[at - 1] for at in plan["goal_indices"]]
