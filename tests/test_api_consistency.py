"""The Python API and the command line agree: the same default clearance (one constant), the
same ``example:`` maps, the package's own errors for bad arguments, and one argument order for
every ``save_*`` (the object, then the path)."""

from __future__ import annotations

import argparse
import inspect
import json
import math
from pathlib import Path
from typing import Any

import pytest
from shapely.geometry import box

import rover_nfs
from rover_nfs import DEFAULT_CLEARANCE_M, ErrorKind, InputError, Map, MapError, Obstacle
from rover_nfs.cli.arguments import load_map_argument
from rover_nfs.cli.main import build_parser, main
from rover_nfs.examples import EXAMPLES
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.mission import (
    Mission,
    MissionItem,
    Plan,
    first_difference,
    load_plan,
    load_waypoints,
    route_to_mission,
    save_plan,
    save_waypoints,
)
from rover_nfs.mission.geojson_export import save_geojson
from rover_nfs.planning import Planner
from rover_nfs.run import FieldRun, RunConfig

_ORIGIN = GeoOrigin(-35.36, 149.16, 584.0)
_CRATE = Map.create([Obstacle("crate", box(10, -5, 20, 5))], boundary=box(-10, -20, 40, 20),
                    start=(0.0, 0.0), goal=(30.0, 0.0), origin=_ORIGIN)


def _mission() -> Mission:
    route = rover_nfs.plan(_CRATE)
    return route_to_mission(route, LocalFrame(_ORIGIN), home_seq0=True)


# -- one default clearance -----------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_python_plans_the_route_the_command_line_plans_by_default(name: str, capsys) -> None:
    # plan() once defaulted to 0 m and the CLI to 1 m: the same map gave two routes.
    route = rover_nfs.plan(rover_nfs.load_map(f"example:{name}"))
    assert main(["plan", f"example:{name}", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert route.clearance_m == printed["clearance_m"] == DEFAULT_CLEARANCE_M == 1.0
    assert [list(p) for p in route.points] == printed["points"]
    assert math.isclose(route.length_m, printed["length_m"])


def _clearance_default(command: str) -> Any:
    parser = build_parser(command)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command].get_default("clearance")


def test_every_entry_point_takes_its_default_clearance_from_one_constant() -> None:
    def default(function: Any) -> Any:
        return inspect.signature(function).parameters["clearance_m"].default

    assert default(rover_nfs.prepare) == default(FieldRun) == DEFAULT_CLEARANCE_M
    assert rover_nfs.prepare(_CRATE).clearance_m == DEFAULT_CLEARANCE_M
    assert rover_nfs.plan(_CRATE).clearance_m == DEFAULT_CLEARANCE_M
    for command in ("plan", "mission", "run", "upload", "demo"):
        assert _clearance_default(command) == DEFAULT_CLEARANCE_M, command


# -- example maps --------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_maps_load_from_python_as_on_the_command_line(name: str) -> None:
    from_python = rover_nfs.load_map(f"example:{name}")
    assert from_python == load_map_argument(f"example:{name}")
    assert from_python.obstacles and from_python.origin is not None


def test_an_unknown_example_lists_the_ones_there_are() -> None:
    with pytest.raises(MapError, match="no built-in example named 'nope'; choose one of "
                                       "example:field, example:paper"):
        rover_nfs.load_map("example:nope")


def test_load_map_still_reads_files(tmp_path: Path) -> None:
    path = tmp_path / "crate.json"
    rover_nfs.save_map(_CRATE, path)
    assert rover_nfs.load_map(path) == rover_nfs.load_map(str(path)) == _CRATE


# -- the package's errors ------------------------------------------------------------------

_BAD_CALLS = {
    "plan, unknown planner": lambda: rover_nfs.plan(_CRATE, planner="dijkstra"),
    "Planner.parse": lambda: Planner.parse("fast"),
    "plan, negative clearance": lambda: rover_nfs.plan(_CRATE, clearance_m=-1.0),
    "plan, NaN clearance": lambda: rover_nfs.plan(_CRATE, clearance_m=math.nan),
    "plan, infinite clearance": lambda: rover_nfs.plan(_CRATE, clearance_m=math.inf),
    "plan, clearance as text": lambda: rover_nfs.plan(_CRATE, clearance_m="1"),
    "plan, clearance True": lambda: rover_nfs.plan(_CRATE, clearance_m=True),
    "prepare, negative clearance": lambda: rover_nfs.prepare(_CRATE, -0.5),
    "prepare, clearance as text": lambda: rover_nfs.prepare(_CRATE, "2 m"),
    "plan, another clearance than prepared": lambda: rover_nfs.plan(
        rover_nfs.prepare(_CRATE, 1.0), clearance_m=2.0),
    "FieldRun, unknown planner": lambda: FieldRun(None, _CRATE, planner="astar"),  # type: ignore[arg-type]
    "FieldRun, NaN clearance": lambda: FieldRun(None, _CRATE, clearance_m=math.nan),  # type: ignore[arg-type]
    "RunConfig, zero timeout": lambda: RunConfig(link_timeout_s=0),
    "RunConfig, text": lambda: RunConfig(stall_speed_m_s="slow"),  # type: ignore[arg-type]
    "plan, goal of text": lambda: rover_nfs.plan(_CRATE, goal=("30", "east")),
    "route_to_mission, 200 m/s": lambda: route_to_mission(rover_nfs.plan(_CRATE),
                                                          LocalFrame(_ORIGIN), speed_m_s=200.0),
}


@pytest.mark.parametrize("case", sorted(_BAD_CALLS))
def test_bad_arguments_raise_the_packages_input_error(case: str) -> None:
    with pytest.raises(InputError) as caught:
        _BAD_CALLS[case]()
    error = caught.value
    # Still a ValueError, so callers catching that keep working; and a kind to branch on.
    assert isinstance(error, ValueError) and error.kind is ErrorKind.BAD_INPUT
    assert error.field in ("planner", "clearance_m", "link_timeout_s", "stall_speed_m_s",
                           "speed_m_s", "goal")


def test_a_bad_planner_lists_the_valid_choices() -> None:
    with pytest.raises(InputError) as caught:
        rover_nfs.plan(_CRATE, planner="dijkstra")
    assert str(caught.value) == ("planner: unknown planner; choose one of 'nfs', 'nfs-paper', "
                                 "'exact' (got 'dijkstra')")


# -- one argument order --------------------------------------------------------------------


def test_every_save_takes_the_object_then_the_path(tmp_path: Path) -> None:
    mission = _mission()
    save_waypoints(mission, tmp_path / "m.waypoints")
    save_plan(Plan(mission), tmp_path / "m.plan")
    save_geojson(mission, tmp_path / "m.geojson")
    rover_nfs.save_map(_CRATE, tmp_path / "m.json")
    # Read back equal up to the frame twin the files keep (6 as 3; see waypoints_file).
    assert first_difference(mission, load_waypoints(tmp_path / "m.waypoints")) is None
    assert first_difference(mission, load_plan(tmp_path / "m.plan").mission) is None
    assert json.loads((tmp_path / "m.geojson").read_text())["type"] == "FeatureCollection"
    assert rover_nfs.load_map(tmp_path / "m.json") == _CRATE


@pytest.mark.parametrize(("save", "what", "call"), [
    (save_waypoints, "mission", "save_waypoints takes the Mission first, then the path: "
                                "save_waypoints(mission, path)"),
    (save_plan, "plan", "save_plan takes the Plan first, then the path: save_plan(plan, path)"),
    (save_geojson, "mission", "save_geojson takes the Mission first, then the path: "
                              "save_geojson(mission, path)"),
    (rover_nfs.save_map, "map", "save_map takes the Map first, then the path: "
                                "save_map(map, path)"),
])
def test_the_old_argument_order_is_a_type_error_naming_the_new_one(
        save: Any, what: str, call: str, tmp_path: Path) -> None:
    mission = _mission()
    value = {"mission": mission, "plan": Plan(mission), "map": _CRATE}[what]
    target = tmp_path / "old-order"
    with pytest.raises(TypeError) as caught:
        save(target, value)
    assert str(caught.value) == call
    assert not target.exists()  # nothing written on the way


def test_a_save_without_a_path_says_what_it_got(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match=r"save_waypoints\(mission, path\): expected a path "
                                        r"\(str or os.PathLike\) second, got MissionItem"):
        save_waypoints(_mission(), MissionItem.change_speed(1.0))  # type: ignore[arg-type]
