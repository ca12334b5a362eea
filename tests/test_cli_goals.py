"""``plan`` and ``mission`` through several goals: ``--goal``/``--goal-latlon`` repeated and
mixed, in order; ``--visit FILE``; ``--return``; ``--skip-unreachable``; ``--hold``; the legs in
the text and JSON; one mission through them all, holds and speeds where they belong."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.qgc_plan import dump_qgc_plan_geofence
from rover_nfs.mission import Command, load_mission_file

FIELD = load_example("field")
assert FIELD.origin is not None
FRAME = LocalFrame(FIELD.origin)
A = (40.0, 20.0)
B_LATLON = (-35.3627, 149.1660)
C = (20.0, 100.0)
INSIDE_CRATE = (100.0, 30.0)  # inside crate-7 of example:field
OUTSIDE = (-500.0, 0.0)


def latlon_of(xy: tuple[float, float]) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(*xy)
    return (float(lat), float(lon))


def b_xy() -> tuple[float, float]:
    x, y = FRAME.to_local(*B_LATLON)
    return (float(x), float(y))


def goal_options() -> list[str]:
    return ["--goal", "40,20", "--goal-latlon", f"{B_LATLON[0]},{B_LATLON[1]}", "--goal",
            "20,100"]


def run_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    assert main(["plan", "example:field", *args, "--json"]) == ExitCode.OK
    return json.loads(capsys.readouterr().out)


def write_csv(path: Path, rows: list[list[object]]) -> Path:
    with path.open("w", newline="", encoding="utf-8") as file:
        csv.writer(file).writerows(rows)
    return path


def test_plan_visits_repeated_mixed_goals_in_the_order_given(capsys) -> None:
    out = run_json(capsys, *goal_options())
    legs = out["legs"]
    assert isinstance(legs, list)
    assert [leg["goal"] for leg in legs] == [1, 2, 3]
    assert [leg["points"][-1] for leg in legs] == [list(A), pytest.approx(list(b_xy())),
                                                 list(C)]
    assert out["order"] == [1, 2, 3] and out["skipped"] == [] and out["returns"] is False
    assert [g["source"] for g in out["goals"]] == ["--goal (1st)", "--goal-latlon (2nd)",
                                                   "--goal (3rd)"]
    # The whole route is the legs joined at the goals, and its length is theirs.
    points = out["points"]
    assert points[0] == [4.0, 4.0] and points[-1] == list(C)
    assert [points[i] for i in out["goal_indices"]] == [leg["points"][-1] for leg in legs]
    assert out["length_m"] == pytest.approx(sum(leg["length_m"] for leg in legs))
    assert len(out["points_latlon"]) == len(points)
    assert "goal" not in out


def test_plan_text_prints_each_leg_and_the_total(capsys) -> None:
    assert main(["plan", "example:field", *goal_options()]) == ExitCode.OK
    lines = capsys.readouterr().out.splitlines()
    legs = [line for line in lines if line.startswith("leg ")]
    assert [line.split(":")[0] for line in legs] == ["leg 1/3", "leg 2/3", "leg 3/3"]
    assert legs[0].startswith("leg 1/3: goal 1 of 3 at 40, 20 (--goal (1st)), ")
    assert legs[1].startswith("leg 2/3: goal 2 of 3 at 69.99, 62.25 (--goal-latlon (2nd)), ")
    assert legs[2].endswith(" corner") or legs[2].endswith(" corners")
    total = next(line for line in lines if line.startswith("total: "))
    assert total.startswith("total: 3 goals, 3 legs, ")
    assert lines[0].startswith("nfs: 3 goals, ")
    assert [line.split()[0] + " " + line.split()[1] for line in lines
            if line.strip().startswith("goal ")] == ["goal 1", "goal 2", "goal 3"]


def test_return_comes_back_to_the_start(capsys) -> None:
    out = run_json(capsys, "--goal", "40,20", "--goal", "20,100", "--return")
    assert [leg["goal"] for leg in out["legs"]] == [1, 2, None]
    assert out["points"][-1] == out["points"][0] == [4.0, 4.0]
    assert out["returns"] is True
    assert main(["plan", "example:field", "--goal", "40,20", "--return"]) == ExitCode.OK
    assert "leg 2/2: back to the start, " in capsys.readouterr().out


def test_an_unreachable_goal_is_an_error_naming_it_unless_skipped(capsys) -> None:
    goals = ["--goal", "40,20", "--goal", "-500,0", "--goal", "20,100"]
    assert main(["plan", "example:field", *goals]) == ExitCode.NO_ROUTE
    error = capsys.readouterr().err
    assert "goal 2 of 3 (-500, 0; lat -35.36326" in error
    assert "is outside the boundary, 494 m beyond it" in error
    assert "Traceback" not in error

    out = run_json(capsys, *goals, "--skip-unreachable")
    assert [leg["goal"] for leg in out["legs"]] == [1, 3]
    assert out["order"] == [1, 3]
    assert out["skipped"][0]["goal"] == 2 and out["skipped"][0]["point"] == [-500.0, 0.0]
    assert main(["plan", "example:field", *goals, "--skip-unreachable"]) == ExitCode.OK
    captured = capsys.readouterr()
    assert ("warning: skipped goal 2 of 3 (-500, 0; lat -35.3632609, lon 149.1597289) is "
            "outside the boundary, 494 m beyond it (--goal (2nd))") in captured.err
    assert "total: 2 goals, 1 skipped, 2 legs, " in captured.out


def test_a_goal_from_a_file_that_cannot_be_reached_names_the_file_and_line(
        tmp_path: Path, capsys) -> None:
    path = write_csv(tmp_path / "stops.csv", [["x", "y"], [40, 20], [*INSIDE_CRATE]])
    assert main(["plan", "example:field", "--visit", str(path)]) == ExitCode.NO_ROUTE
    error = capsys.readouterr().err
    assert "goal 2 of 2 (100, 30; " in error and "inside obstacle 'crate-7'" in error
    assert f"(goal 2 is --visit {path} line 3)" in error


def mission_items(path: Path) -> list:  # type: ignore[type-arg]
    return list(load_mission_file(path).mission.items)


def test_mission_holds_at_each_goal_in_order_and_changes_speed_per_leg(
        tmp_path: Path, capsys) -> None:
    # --goal A (no speed of its own), then the file: 1.5 m/s, blank (keeps 1.5), 3 m/s.
    visit = write_csv(tmp_path / "stops.csv", [
        ["x", "y", "speed_m_s", "name"], [*b_xy(), 1.5, "pump"], [*C, "", "tree"],
        [100, 45, 3, "gate"]])
    out = tmp_path / "stops.waypoints"
    assert main(["mission", "example:field", "--goal", "40,20", "--visit", str(visit),
                 "--hold", "7", "-o", str(out)]) == ExitCode.OK
    printed = capsys.readouterr().out
    assert "wrote " in printed and "(4 goals, a 7 s hold at each, 2 speed changes)" in printed
    items = mission_items(out)[1:]  # after home
    goals = [item for item in items if item.command == Command.NAV_WAYPOINT and item.param1]
    expected = [latlon_of(A), latlon_of(b_xy()), latlon_of(C), latlon_of((100.0, 45.0))]
    assert [(g.lat_deg, g.lon_deg) for g in goals] == [pytest.approx(p, abs=1e-7)
                                                       for p in expected]
    assert {g.param1 for g in goals} == {7.0}
    # Each speed change comes right after the goal that ends the leg before it.
    speed_at = [(i, item.param2) for i, item in enumerate(items)
                if item.command == Command.DO_CHANGE_SPEED]
    assert [speed for _, speed in speed_at] == [1.5, 3.0]
    assert [items[i - 1] for i, _ in speed_at] == [goals[0], goals[2]]


def test_a_dropped_goals_speed_stays_with_the_goals_after_it(tmp_path: Path, capsys) -> None:
    # The file's second goal (2 m/s) is inside a crate: dropped, its speed still holds for the
    # third, which gives none of its own. --visit comes after --goal wherever it is written.
    visit = write_csv(tmp_path / "stops.csv", [
        ["x", "y", "speed_m_s"], [*b_xy(), ""], [*INSIDE_CRATE, 2], [*C, ""]])
    out = tmp_path / "stops.waypoints"
    assert main(["mission", "example:field", "--visit", str(visit), "--goal", "40,20",
                 "--skip-unreachable", "-o", str(out)]) == ExitCode.OK
    captured = capsys.readouterr()
    assert "skipped goal 3 of 4 (100, 30; " in captured.err
    assert f"(--visit {visit} line 3)" in captured.err
    assert "leg 1/3: goal 1 of 4 at 40, 20 (--goal)" in captured.out
    items = mission_items(out)[1:]
    (change,) = [i for i, item in enumerate(items) if item.command == Command.DO_CHANGE_SPEED]
    assert items[change].param2 == 2.0
    before = items[change - 1]
    assert (before.lat_deg, before.lon_deg) == pytest.approx(latlon_of(b_xy()), abs=1e-7)
    last = items[-1]
    assert (last.lat_deg, last.lon_deg) == pytest.approx(latlon_of(C), abs=1e-7)


def test_mission_through_mixed_goals_and_back(tmp_path: Path, capsys) -> None:
    out = tmp_path / "tour.plan"
    assert main(["mission", "example:field", *goal_options(), "--return", "--hold", "4",
                 "-o", str(out)]) == ExitCode.OK
    printed = capsys.readouterr().out
    assert printed.startswith("route: nfs, 3 goals, ")
    assert "leg 4/4: back to the start, " in printed
    assert "mission items (3 goals, a 4 s hold at each)" in printed
    waypoints = [i for i in mission_items(out)[1:] if i.command == Command.NAV_WAYPOINT]
    positions = [(w.lat_deg, w.lon_deg) for w in waypoints]

    def index_of(point: tuple[float, float]) -> int:
        (found,) = [i for i, p in enumerate(positions) if p == pytest.approx(point, abs=1e-7)]
        return found

    at = [index_of(latlon_of(p)) for p in (A, b_xy(), C)]
    assert at == sorted(at) and at[-1] < len(waypoints) - 1  # in order, then the way back
    assert (waypoints[-1].lat_deg, waypoints[-1].lon_deg) == pytest.approx(
        latlon_of((4.0, 4.0)), abs=1e-7)
    # The goals hold; the start the way back ends at is no goal, and no other waypoint holds.
    assert [i for i, w in enumerate(waypoints) if w.param1] == at
    assert {waypoints[i].param1 for i in at} == {4.0}


def test_mission_one_goal_with_a_hold(tmp_path: Path, capsys) -> None:
    out = tmp_path / "one.waypoints"
    assert main(["mission", "example:field", "--goal", "40,20", "--hold", "12", "-o",
                 str(out)]) == ExitCode.OK
    assert "(1 goal, a 12 s hold at each)" in capsys.readouterr().out
    waypoints = [i for i in mission_items(out)[1:] if i.command == Command.NAV_WAYPOINT]
    assert [w.param1 for w in waypoints] == [0.0] * (len(waypoints) - 1) + [12.0]


def write_plan_map(path: Path) -> Path:
    """example:field as a .plan, its mission three waypoints (as QGroundControl writes them)."""
    plan = dump_qgc_plan_geofence(FIELD)
    plan["mission"]["items"] = [
        {"AMSLAltAboveTerrain": None, "Altitude": 0, "AltitudeMode": 1, "autoContinue": True,
         "command": 16, "doJumpId": n, "frame": 3,
         "params": [0, 0, 0, None, *latlon_of(point), 0], "type": "SimpleItem"}
        for n, point in enumerate((A, b_xy(), C), start=1)]
    path.write_text(json.dumps(plan, indent=4), encoding="utf-8")
    return path


def test_a_plan_map_says_how_to_visit_all_its_waypoints_and_visit_does(
        tmp_path: Path, capsys) -> None:
    path = str(write_plan_map(tmp_path / "field.plan"))
    assert main(["plan", path]) == ExitCode.OK
    printed = capsys.readouterr().out
    assert ("the last of 3 mission waypoints; the route does not visit the others; --visit "
            "with this file visits them all") in printed
    assert main(["plan", path, "--visit", path, "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert [leg["goal"] for leg in out["legs"]] == [1, 2, 3]
    ends = [leg["points"][-1] for leg in out["legs"]]
    assert ends == [pytest.approx(list(p), abs=1e-6) for p in (A, b_xy(), C)]
    assert out["goals"][0]["source"] == f"--visit {path} mission.items[0]"


def test_plot_draws_a_route_through_several_goals(tmp_path: Path, capsys) -> None:
    picture = tmp_path / "tour.png"
    assert main(["plan", "example:field", *goal_options(), "--return", "--plot",
                 str(picture)]) == ExitCode.OK
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"picture: {picture}" in capsys.readouterr().out


def test_visit_errors_are_clean_and_exit_3(tmp_path: Path, capsys) -> None:
    no_origin = tmp_path / "local.json"
    no_origin.write_text(json.dumps({"frame": "local", "start": [0, 0],
                                     "boundary": [[-50, -50], [50, -50], [50, 50], [-50, 50]]}),
                         encoding="utf-8")
    degrees = write_csv(tmp_path / "degrees.csv", [["lat", "lon"], [-35.3627, 149.166]])
    far = write_csv(tmp_path / "far.csv", [["lat", "lon"], [-35.3627, 149.166], [52.0, 5.0]])
    cases = [
        (["plan", str(no_origin), "--visit", str(degrees)],
         f"{degrees}: line 2: a goal in degrees (lat/lon), and the map has no geographic "
         "origin"),
        (["plan", "example:field", "--visit", str(far)],
         f"{far}: line 3: the goal is 16,"),
        (["plan", "example:field", "--visit", str(tmp_path / "none.csv")],
         f"{tmp_path / 'none.csv'}: no such file"),
        (["mission", "example:field", "--visit", str(write_csv(tmp_path / "bad.csv", [
            ["x", "y"], ["1", "two"]])), "-o", str(tmp_path / "m.waypoints")],
         "bad.csv: line 2: y: expected a number (got 'two')"),
    ]
    for argv, message in cases:
        assert main(argv) == ExitCode.BAD_INPUT, argv
        error = capsys.readouterr().err
        assert message in error and "Traceback" not in error, error
    assert not (tmp_path / "m.waypoints").exists()


def test_an_unknown_order_is_a_usage_error(capsys) -> None:
    assert main(["plan", "example:field", "--goal", "40,20", "--goal", "20,100", "--order",
                 "nearest"]) == ExitCode.USAGE
    assert "invalid choice: 'nearest'" in capsys.readouterr().err


def test_order_shortest_visits_every_goal_once_no_longer_than_as_given(capsys) -> None:
    goals = ["--goal", "100,100", "--goal", "10,90", "--goal", "60,60", "--goal", "100,10"]
    given = run_json(capsys, *goals)
    shortest = run_json(capsys, *goals, "--order", "shortest")
    assert sorted(shortest["order"]) == [1, 2, 3, 4]
    assert [leg["goal"] for leg in shortest["legs"]] == shortest["order"]
    assert shortest["length_m"] <= given["length_m"]
    # Every order of four goals from the start, by the same planner's legs: none shorter.
    from itertools import permutations

    from rover_nfs import plan

    points = {0: (4.0, 4.0), 1: (100.0, 100.0), 2: (10.0, 90.0), 3: (60.0, 60.0),
              4: (100.0, 10.0)}
    legs = {(a, b): plan(FIELD, points[a], points[b], planner="exact").length_m
            for a in points for b in points if a != b and b != 0}
    best = min(sum(legs[a, b] for a, b in zip((0, *order), order, strict=False))
               for order in permutations([1, 2, 3, 4]))
    assert shortest["length_m"] == pytest.approx(best, rel=1e-3)
