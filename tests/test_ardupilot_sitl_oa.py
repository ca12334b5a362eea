"""Opt-in, on real ArduPilot Rover SITL: ArduPilot's own test of its on-board planner
(``PolyFenceObjectAvoidanceAuto``: its fence and mission, read from the ArduPilot tree),
driven once by ArduPilot's Dijkstra with the test's parameters and once by
``rover-nfs run --clearance 2.5``, each on a fresh SITL, as ``benchmarks/oa_compare.py``
drives them. rover-nfs keeps at least 2.4 m from every zone (the circle as the true circle),
never breaches, drives no farther and arrives at least 10% sooner.

Like ``test_ardupilot_sitl``: set ``ARDUPILOT_SITL_BIN``, run one at a time with ``flock
/tmp/ardupilot-sitl.lock`` (every SITL binds fixed serial ports).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import pytest
from test_ardupilot_sitl import BINARY

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import oa_compare

from rover_nfs.geodesy import GeoOrigin, LocalFrame

pytestmark = [
    pytest.mark.ardupilot,
    pytest.mark.skipif(not BINARY, reason="set ARDUPILOT_SITL_BIN to an ArduPilot Rover SITL "
                                          "binary (ardurover) to run against real ArduPilot"),
]


@pytest.mark.timeout(900)
def test_rover_nfs_beats_ardupilots_planner_on_its_own_test_at_the_same_clearance() -> None:
    tree = Path(str(BINARY)).resolve().parents[3]
    scenario = tree / oa_compare.SCENARIO
    if not scenario.is_dir():
        pytest.skip(f"no {scenario}: ArduPilot's autotest files are needed")
    fence = oa_compare.read_wpl(scenario / "rover-path-planning-fence.txt")
    mission = oa_compare.read_wpl(scenario / "rover-path-planning-mission.txt")
    zones = oa_compare.fence_zones(fence)
    goal_row = [r for r in mission[1:] if r.command == 16][-1]
    goal = (goal_row.lat_deg, goal_row.lon_deg)
    frame = LocalFrame(GeoOrigin(*oa_compare.START[:3]))
    args = argparse.Namespace(speedup=10.0, clearance=2.5, corners="placed")
    ardupilot = oa_compare.measure(
        oa_compare.ardupilot_side(args, fence, mission, goal, frame), frame, zones, goal)
    with tempfile.TemporaryDirectory() as tmp:
        plan_path = Path(tmp) / "scenario.plan"
        plan_path.write_text(json.dumps(oa_compare.fence_plan(zones, mission)),
                             encoding="utf-8")
        drive, said = oa_compare.rover_nfs_side(args, plan_path, goal, frame)
    assert said.startswith("exit 0,"), said
    ours = oa_compare.measure(drive, frame, zones, goal)
    assert ardupilot["breaches"] == 0 and ours["breaches"] == 0, (ardupilot, ours)
    assert min(ours["closest_m"].values()) >= 2.4, ours  # type: ignore[union-attr]
    assert ours["driven_m"] <= ardupilot["driven_m"], (ours, ardupilot)  # type: ignore[operator]
    assert ours["time_s"] <= 0.9 * ardupilot["time_s"], (ours, ardupilot)  # type: ignore[operator]
