"""``rover-nfs run`` over several goals, end to end on the simulated rover in memory, on a test
clock (``open_link`` gives the memory link): one mission through three goals passed in order,
each goal's event printed and recorded; ``--hold`` waited out at each goal; Ctrl-C mid-tour
says which goals were reached, and ``--resume`` continues with the rest from where the rover
stands; ``--resume`` refuses a folder that is no run record, another map, and a run with
nothing left.

The map is the paper's (two obstacles between x 15 and 82.5 m); the goals lie beside and past
them: below the first gap, at the map's goal, above the first gap.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import gpxpy
import pytest
from memory_vehicle import MemoryConnection, TestClock, ground_link
from run_fixtures import memory_rover_on_start

from rover_nfs.cli import run_cmd
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.examples import load_example
from rover_nfs.mission import Command
from rover_nfs.run import FieldRun, RunConfig
from sitl.vehicle import Vehicle

GOALS = [(45.0, -20.0), (100.0, 0.0), (45.0, 22.0)]
GOAL_ARGS = [arg for x, y in GOALS for arg in ("--goal", f"{x:g},{y:g}")]
WP_RADIUS_M = 1.0


class Interrupting(MemoryConnection):
    """A memory link on which Ctrl-C comes once ``when(vehicle)`` holds."""

    def __init__(self, vehicle: Vehicle, clock: TestClock) -> None:
        super().__init__(vehicle, clock)
        self.when: Any = None

    def receive(self, until_s: float) -> Any | None:
        if self.when is not None and self.when(self.vehicle):
            self.when = None
            raise KeyboardInterrupt
        return super().receive(until_s)


@pytest.fixture
def rover(monkeypatch: pytest.MonkeyPatch) -> Interrupting:
    """The simulated rover on the paper map's start; ``run`` reaches it in memory."""
    vehicle = memory_rover_on_start(load_example("paper"), wp_radius_m=WP_RADIUS_M)
    connection = Interrupting(vehicle, TestClock())
    monkeypatch.setattr(run_cmd, "open_link",
                        lambda args: ground_link(connection, timeout_s=20.0))
    return connection


def run(record: Path, *args: str) -> int:
    return main(["run", "example:paper", "--connect", "memory:vehicle", "--record",
                 str(record), *args])


def summary(record: Path) -> dict[str, Any]:
    return json.loads((record / "summary.json").read_text(encoding="utf-8"))


def test_a_three_goal_run_passes_every_goal_in_order(rover: Interrupting, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    code = run(tmp_path / "rec", *GOAL_ARGS)
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    route_line = next(line for line in out.splitlines() if line.startswith("route: "))
    assert route_line.startswith("route: 3 goals, ")
    assert [line.split(",")[0] for line in out.splitlines() if line.startswith("  leg ")] == [
        "  leg 1: goal 1 at (45.0", "  leg 2: goal 2 at (100.0", "  leg 3: goal 3 at (45.0"]
    said = [line for line in out.splitlines() if " reached at " in line]
    assert [line.split(" reached")[0] for line in said] == ["goal 1/3", "goal 2/3", "goal 3/3"]
    assert "done: 3 goals reached" in out
    s = summary(tmp_path / "rec")
    assert s["outcome"] == "complete"
    assert [g["number"] for g in s["goals"]] == [1, 2, 3] and s["goals_reached"] == [1, 2, 3]
    assert s["goals_not_reached"] == []
    times = [g["reached_s"] for g in s["goals"]]
    assert times == sorted(times) and times[0] > 0 and times[-1] <= s["driving_s"]
    utc = [g["reached_utc"] for g in s["goals"]]
    assert utc == sorted(utc) and all(t.endswith("Z") for t in utc)
    for goal, entry in zip(GOALS, s["goals"], strict=True):
        assert (entry["goal"]["x_m"], entry["goal"]["y_m"]) == goal
        where = entry["position"]
        assert math.dist((where["x_m"], where["y_m"]), goal) <= WP_RADIUS_M + 0.5
        assert entry["distance_m"] <= WP_RADIUS_M + 0.5 and "lat_deg" in where
    # One mission: the goals are its waypoints, in order.
    assert s["tour"]["visit_order"] == [1, 2, 3] and s["tour"]["returns"] is False
    assert len(s["uploads"]) == 1
    gpx = gpxpy.parse((tmp_path / "rec" / "track.gpx").read_text(encoding="utf-8"))
    assert [w.name for w in gpx.waypoints] == ["start", "goal 1", "goal 2", "goal 3"]


def test_the_hold_at_each_goal_is_waited_out_without_a_stall(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = run(tmp_path / "rec", *GOAL_ARGS, "--hold", "12", "--stall-timeout", "5")
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "holding 12 s at each goal" in out and "holding 12 s at goal 1" in out
    s = summary(tmp_path / "rec")
    times = [g["reached_s"] for g in s["goals"]]
    # Each leg is over 50 m at 2 m/s (25 s) after a 12 s stop; the end waits out the last.
    assert all(b - a >= 12.0 + 25.0 for a, b in itertools.pairwise(times))
    assert s["driving_s"] - times[-1] >= 12.0
    assert [g["hold_s"] for g in s["goals"]] == [12, 12, 12]


def test_ctrl_c_mid_tour_says_which_goals_were_reached_and_resume_drives_the_rest(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def on_second_leg_clear_of_obstacles(vehicle: Vehicle) -> bool:
        pose = vehicle.unicycle.pose  # home is the map's start: the map's metres
        past_goal_1 = any(text.startswith("Reached waypoint #2")
                          for _t, text in vehicle.events.statustexts)
        return past_goal_1 and pose.x_east_m > 50.0 and (
            pose.y_north_m < -13.0)

    rover.when = on_second_leg_clear_of_obstacles
    first = tmp_path / "first"
    code = run(first, *GOAL_ARGS, "--hold", "2", "--return")
    out = capsys.readouterr().out
    assert code == ExitCode.INTERRUPTED, out
    assert "stopped: interrupted (Ctrl-C)" in out
    assert f"goals reached: 1 of 3; not reached: 2, 3 (continue with --resume {first})" in out
    s = summary(first)
    assert s["outcome"] == "stopped" and s["goals_reached"] == [1]
    assert s["goals_not_reached"] == [2, 3]
    assert [g["reached"] for g in s["goals"]] == [True, False, False]

    second = tmp_path / "second"
    code = run(second, "--resume", str(first))
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert f"resuming {first}: goals left 2, 3 (reached there: 1)" in out
    assert "route: 2 goals, " in out and "  leg 1: goal 2 at (100.0" in out
    assert "  leg 3: back to the start, " in out
    said = [line.split(" reached")[0] for line in out.splitlines() if " reached at " in line]
    assert said == ["goal 2 (visit 1/2)", "goal 3 (visit 2/2)"]
    s = summary(second)
    assert s["resumes"] == str(first) and s["outcome"] == "complete"
    assert s["goals_reached"] == [2, 3] and [g["number"] for g in s["goals"]] == [2, 3]
    assert [g["visit"] for g in s["goals"]] == [1, 2]
    # The hold of the run resumed is kept, and its way back: to where that run started.
    assert s["tour"]["hold_s"] == 2 and [g["hold_s"] for g in s["goals"]] == [2, 2]
    assert s["tour"]["returns"] is True and s["tour"]["return_to"] == [0.0, 0.0]
    end = rover.vehicle.unicycle.pose
    assert math.hypot(end.x_east_m, end.y_north_m) <= WP_RADIUS_M + 0.5
    for goal, entry in zip(GOALS[1:], s["goals"], strict=True):
        assert (entry["goal"]["x_m"], entry["goal"]["y_m"]) == goal


def test_resume_refuses_what_it_cannot_continue(rover: Interrupting, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run(tmp_path / "a", "--resume", str(empty)) == ExitCode.BAD_INPUT
    assert "not a run record" in capsys.readouterr().err

    done = tmp_path / "done"
    assert run(done, *GOAL_ARGS[:2]) == ExitCode.OK
    capsys.readouterr()
    assert run(tmp_path / "b", "--resume", str(done)) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert "every goal of that run was reached (goal 1)" in err and "Traceback" not in err

    other = tmp_path / "other"
    other.mkdir()
    left = summary(done) | {"goals_reached": []}
    left["map"] = left["map"] | {"sha256": "0" * 64}
    (other / "summary.json").write_text(json.dumps(left), encoding="utf-8")
    assert run(tmp_path / "c", "--resume", str(other)) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert "drove another map" in err and "map.sha256" in err

    assert run(tmp_path / "d", "--resume", str(other), "--goal", "1,1") == ExitCode.BAD_INPUT
    assert "drop --goal/--goal-latlon" in capsys.readouterr().err
    # Refused before anything moved: no record of them is left.
    assert not any((tmp_path / name).exists() for name in "abcd")


def test_field_run_plans_a_tour_with_a_speed_per_leg_and_the_way_back() -> None:
    map_ = load_example("paper")
    vehicle = memory_rover_on_start(map_, wp_radius_m=WP_RADIUS_M)
    link = ground_link(MemoryConnection(vehicle, TestClock()), timeout_s=20.0)
    with FieldRun(link, map_, clearance_m=1.0, run_config=RunConfig(ready_timeout_s=60)) as run:
        route = run.plan(goals=GOALS, return_to_start=True, hold_s=4,
                         leg_speeds_m_s=[1.5, None, 2.5])
        assert run.tour is not None and len(run.tour.legs) == 4
        assert route is run.route and route.points[-1] == route.points[0]
        mission = run.mission
        assert mission is not None and run.mission_route is not None
        speeds = [item.param2 for item in mission.items
                  if item.command == Command.DO_CHANGE_SPEED]
        assert speeds == [1.5, 2.5]
        holds = [mission.items[seq].param1 for seq in run.mission_route.goal_seqs]
        assert holds == [4.0, 4.0, 4.0]  # the way back's end is no goal
        assert run.mission_route.goal_count == 3 and not run.already_at_goal
        one = run.plan(goal=GOALS[1])  # one goal: the route as before, no goal indices
        assert one.goal_indices == () and run.mission_route.goal_count == 1


def test_goals_all_within_reach_of_the_rover_need_no_driving(
        rover: Interrupting, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = run(tmp_path / "rec", "--goal", "0.4,0", "--goal", "0,0.5")
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "already at every goal: 0.5 m from the farthest, within WP_RADIUS 1 m" in out
    assert not rover.vehicle.armed
    s = summary(tmp_path / "rec")
    assert s["goals_reached"] == [1, 2] and all(g["reached_s"] == 0.0 for g in s["goals"])


def test_a_hold_at_speed_is_stood_and_waited_out(rover: Interrupting, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    # At 3 m/s the rover arrives at a goal off its line: it must come to stand there and wait
    # out the hold, not circle the goal at its slowest speed until the run gives up.
    code = run(tmp_path / "rec", *GOAL_ARGS, "--speed", "3", "--hold", "2",
               "--stall-timeout", "5")
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "done: 3 goals reached" in out
    texts = [text for _t, text in rover.vehicle.events.statustexts]
    assert sum(text.endswith(". Loiter for 2 seconds") for text in texts) == 3
