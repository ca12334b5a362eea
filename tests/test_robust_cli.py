"""Bad input through ``rover-nfs plan``: one clear line and a documented exit code, never a
traceback.

Property-based over random and mutated argument lists and map files (in-process through
``main(argv)``), named cases through ``load_map`` and the CLI, a 10,000-obstacle map, a 100 MB
file, and a few subprocess runs to show that nothing reaches the terminal as a traceback.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from map_mutations import mutated_bytes, mutated_documents
from shapely.geometry import LineString

from rover_nfs import MapError, NoRouteError, load_map, plan
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.maps import MAX_MAP_FILE_BYTES

#: The codes ``rover-nfs plan`` documents: success, bad arguments, bad file, no route.
DOCUMENTED = {ExitCode.OK, ExitCode.USAGE, ExitCode.BAD_INPUT, ExitCode.NO_ROUTE}

ROBUST = settings(derandomize=True, database=None, deadline=None, max_examples=120,
                  suppress_health_check=[HealthCheck.too_slow])

_TMP = tempfile.TemporaryDirectory(prefix="rover-nfs-robust-cli-")
TMP = Path(_TMP.name)
(TMP / "folder.json").mkdir()
(TMP / "picture-folder.png").mkdir()


def run_main(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` in this process: its exit code, stdout and stderr. It must not raise."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_clean_exit(argv: list[str], code: int, stdout: str, stderr: str) -> None:
    assert code in DOCUMENTED, (argv, code, stderr)
    assert "Traceback" not in stderr and "internal error" not in stderr, (argv, stderr)
    if code in (ExitCode.BAD_INPUT, ExitCode.NO_ROUTE):
        assert stderr.startswith("rover-nfs plan: error: "), stderr
        assert stderr.count("\n") == 1, stderr  # one line
    if code == ExitCode.USAGE:
        assert "usage:" in stderr, stderr  # a usage error, or the help without a command
    if code == ExitCode.OK and stdout.startswith("{"):  # --json: one object, a whole route
        out = json.loads(stdout)
        assert out["points"] and math.isfinite(out["length_m"])


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rover_nfs.cli.main", *args],
                          capture_output=True, text=True, timeout=120)


# --- random and mutated arguments ----------------------------------------------------------

MAPS = ["example:paper", "example:field", "example:", "example:nope", str(TMP / "missing.json"),
        str(TMP / "folder.json"), "", "-", "\u00e9t\u00e9.json"]
VALUES = ["0,0", "1,2", "100,0", "20,0", "500,0", "-5.5,3", "nan,0", "inf,1", "1e308,0",
          "60000,0", "1,2,3", "1;2", ",", "", " ", "x", "0", "-1", "2", "0.5", "1e308", "nan",
          "inf", "-0", "50001", "nfs", "nfs-paper", "exact", "bfs", "NFS", "--json", "-h",
          "x.txt", "x", str(TMP / "picture-folder.png"), str(TMP / "no-dir" / "x.svg")]
OPTIONS = ["--start", "--goal", "--planner", "--clearance", "--json", "--plot", "--help",
           "--star", "--", "-x", "--version"]
tokens = st.one_of(st.sampled_from(OPTIONS), st.sampled_from(VALUES), st.text(max_size=6))


@ROBUST
@given(map_arg=st.sampled_from(MAPS), rest=st.lists(tokens, max_size=6),
       command=st.sampled_from(["plan", "plan", "plan", "", "bogus", "--version", "-h"]))
def test_random_arguments_exit_with_a_documented_code(map_arg: str, rest: list[str],
                                                      command: str) -> None:
    argv = [command, map_arg, *rest] if command else rest
    code, stdout, stderr = run_main(argv)
    assert_clean_exit(argv, code, stdout, stderr)


@st.composite
def option_lists(draw: st.DrawFn) -> list[str]:
    """Well-formed options with random (often bad) values."""
    argv: list[str] = []
    for option in draw(st.lists(st.sampled_from(["--start", "--goal", "--planner",
                                                 "--clearance", "--json"]), max_size=4)):
        argv.append(option)
        if option != "--json":
            argv.append(draw(st.sampled_from(VALUES)))
    return argv


@ROBUST
@given(map_arg=st.sampled_from(["example:paper", "example:field"]), options=option_lists())
def test_well_formed_options_with_bad_values(map_arg: str, options: list[str]) -> None:
    argv = ["plan", map_arg, *options]
    code, stdout, stderr = run_main(argv)
    assert_clean_exit(argv, code, stdout, stderr)


@ROBUST
@given(sample=mutated_documents(), options=option_lists())
def test_mutated_map_files_through_the_cli(sample: tuple[str, Any], options: list[str]) -> None:
    name, doc = sample
    path = TMP / f"cli-{name}"
    path.write_text(json.dumps(doc), encoding="utf-8")
    argv = ["plan", str(path), *options]
    code, stdout, stderr = run_main(argv)
    assert_clean_exit(argv, code, stdout, stderr)
    if code == ExitCode.BAD_INPUT:
        assert str(path) in stderr  # the file is named


@settings(derandomize=True, database=None, deadline=None, max_examples=60)
@given(sample=mutated_bytes())
def test_mutated_file_bytes_through_the_cli(sample: tuple[str, bytes]) -> None:
    name, raw = sample
    path = TMP / f"bytes-{name}"
    path.write_bytes(raw)
    argv = ["plan", str(path), "--json"]
    code, stdout, stderr = run_main(argv)
    assert_clean_exit(argv, code, stdout, stderr)


# --- named cases: through load_map and through the CLI -------------------------------------

SQUARE = [[0, 0], [10, 0], [10, 10], [0, 10]]
GEO_SQUARE = [[149.1650, -35.3630], [149.1651, -35.3630], [149.1651, -35.3629],
              [149.1650, -35.3629]]


def local(**keys: Any) -> str:
    return json.dumps({"frame": "local", "start": [-5, -5], "goal": [20, 20], **keys})


def geojson(*features: dict[str, Any]) -> str:
    return json.dumps({"type": "FeatureCollection", "features": list(features)})


def geo_polygon(ring: list[list[float]], role: str = "obstacle", **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": {"role": role, **props},
            "geometry": {"type": "Polygon", "coordinates": [ring]}}


def qgc(*polygons: list[list[float]]) -> str:
    return json.dumps({"fileType": "Plan", "version": 1, "geoFence": {"version": 2, "polygons": [
        {"inclusion": False, "polygon": p, "version": 1} for p in polygons]}})


#: name -> (file name, content, what load_map's error and the CLI's stderr must say)
BAD_FILES: dict[str, tuple[str, str, list[str]]] = {
    "empty": ("empty.json", "", ["map file is empty"]),
    "empty-plan": ("empty.plan", "\n \n", ["map file is empty"]),
    "bom-only": ("bom.geojson", "\ufeff", ["map file is empty"]),
    "not-json": ("garbage.json", "frame: local\n", ["line 1", "invalid JSON"]),
    "truncated": ("cut.geojson", geojson(geo_polygon(GEO_SQUARE))[:-30],
                  ["invalid JSON"]),
    "wrong-type-top": ("list.json", "[1, 2, 3]", ["expected a JSON object, not an array"]),
    "wrong-type-top-unknown-extension": ("list.txt", "[1, 2, 3]",
                                         ["cannot tell the map format"]),
    "wrong-type-obstacles": ("t1.json", local(obstacles={"a": 1}),
                             ["obstacles", "expected an array, not an object"]),
    "wrong-type-number": ("t2.json", local(start=["1", 2]),
                          ["start[0]", "expected a number, not a string", "'1'"]),
    "wrong-type-geojson": ("t3.geojson", geojson({"type": "Feature", "properties": [],
                                                  "geometry": None}),
                           ["features[0].properties", "expected a JSON object"]),
    "wrong-type-plan": ("t4.plan", json.dumps({"fileType": "Plan", "geoFence": {
        "version": 2, "polygons": [{"inclusion": "no", "polygon": []}]}}),
                        ["geoFence.polygons[0].inclusion", "expected true or false"]),
    "nan": ("nan.json", local(start=[float("nan"), 0]), ["start[0]", "finite", "nan"]),
    "infinity": ("inf.geojson", geojson(geo_polygon([[float("inf"), -35.0], *GEO_SQUARE])),
                 ["coordinates[0][0][0]", "finite"]),
    "negative-infinity-plan": ("inf.plan", qgc([[-35.3, -math.inf], [-35.3, 149.1],
                                                [-35.2, 149.1]]),
                               ["geoFence.polygons[0].polygon[0][1]", "finite"]),
    "latitude-out-of-range": ("lat.plan", qgc([[-95.0, 149.1], [-35.3, 149.1],
                                               [-35.2, 149.2]]),
                              ["polygon[0][0]", "latitude must be within [-90, 90]"]),
    "longitude-out-of-range": ("lon.geojson", geojson(geo_polygon([[190.0, -35.0],
                                                                   *GEO_SQUARE[1:]])),
                               ["coordinates[0][0][0]", "longitude"]),
    "local-point-out-of-range": ("far.json", local(goal=[1e300, 0]),
                                 ["goal", "from local (0, 0) (limit 50 km)"]),
    "geo-point-out-of-range": ("far.geojson", geojson(geo_polygon(GEO_SQUARE), {
        "type": "Feature", "properties": {"role": "goal"},
        "geometry": {"type": "Point", "coordinates": [150.5, -35.36]}}),
                               ["features[1].geometry.coordinates", "km from the map origin"]),
    "two-points": ("two.json", local(obstacles=[{"polygon": [[0, 0], [1, 1]]}]),
                   ["obstacles[0].polygon", "at least 3 distinct points"]),
    "two-points-geojson": ("two.geojson", geojson(geo_polygon(GEO_SQUARE[:2])),
                           ["features[0].geometry.coordinates[0]", "at least 3"]),
    "self-intersecting": ("bowtie.json", local(obstacles=[
        {"polygon": [[0, 0], [10, 10], [10, 0], [0, 10]]}]),
                          ["obstacles[0].polygon", "not simple", "Self-intersection"]),
    "self-intersecting-plan": ("bowtie.plan", qgc([[-35.36, 149.16], [-35.35, 149.17],
                                                   [-35.36, 149.17], [-35.35, 149.16]]),
                               ["geoFence.polygons[0].polygon", "not simple"]),
    "zero-area": ("flat.json", local(boundary=[[0, 0], [5, 0], [10, 0]]),
                  ["boundary", "zero area"]),
    "zero-area-geojson": ("flat.geojson", geojson(geo_polygon(
        [[149.1650, -35.3630], [149.1651, -35.3630], [149.1652, -35.3630]])),
                          ["features[0].geometry.coordinates[0]", "zero area"]),
    "duplicate-ids": ("dup.json", local(obstacles=[{"id": "crate", "polygon": SQUARE},
                                                   {"id": "crate", "polygon": SQUARE}]),
                      ["obstacles[1].id", "duplicate obstacle id", "'crate'"]),
    "duplicate-ids-geojson": ("dup.geojson", geojson(geo_polygon(GEO_SQUARE, id="shed"),
                                                     geo_polygon(GEO_SQUARE, id="shed")),
                              ["features[1]", "duplicate obstacle id", "'shed'"]),
    "duplicate-keys": ("keys.json", '{"frame": "local",\n"frame": "local"}',
                       ["line 2", "'frame' appears twice"]),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_named_bad_file(case: str, tmp_path: Path) -> None:
    name, content, expected = BAD_FILES[case]
    path = tmp_path / name
    path.write_text(content, encoding="utf-8")
    with pytest.raises(MapError) as err:
        load_map(path)
    for text in expected:
        assert text in str(err.value)
    argv = ["plan", str(path)]
    code, stdout, stderr = run_main(argv)
    assert code == ExitCode.BAD_INPUT
    assert_clean_exit(argv, code, stdout, stderr)
    assert stderr == f"rover-nfs plan: error: {err.value}\n"


FIELD = local(
    boundary=[[-20, -20], [40, -20], [40, 40], [-20, 40]],
    obstacles=[{"id": "crate", "polygon": SQUARE},
               {"id": "shed", "rectangle": {"center": [25, 5], "size": [4, 2]}}],
)
#: name -> (extra CLI options, what stderr must say), on FIELD; all exit 4 (no route).
NO_ROUTE = {
    "start-inside-obstacle": (["--start", "5,5"], "start (5, 5) is inside obstacle 'crate'"),
    "goal-inside-obstacle": (["--goal", "25,5"], "goal (25, 5) is inside obstacle 'shed'"),
    "goal-within-clearance": (["--goal", "11,5", "--clearance", "2"],
                              "goal (11, 5) is 1 m from obstacle 'crate', closer than the "
                              "clearance 2 m"),
    "start-outside-boundary": (["--start", "-30,0"], "start (-30, 0) is outside the boundary"),
    "goal-outside-boundary": (["--goal", "39.5,0", "--clearance", "1"],
                              "goal (39.5, 0) is 0.5 m from the boundary, closer than the "
                              "clearance 1 m"),
}


@pytest.mark.parametrize("case", sorted(NO_ROUTE))
@pytest.mark.parametrize("planner", ["nfs", "nfs-paper", "exact"])
def test_named_no_route(case: str, planner: str, tmp_path: Path) -> None:
    path = tmp_path / "field.json"
    path.write_text(FIELD, encoding="utf-8")
    options, message = NO_ROUTE[case]
    argv = ["plan", str(path), "--planner", planner, *options]
    code, stdout, stderr = run_main(argv)
    assert code == ExitCode.NO_ROUTE, stderr
    assert_clean_exit(argv, code, stdout, stderr)
    assert message in stderr
    # The same through the API, naming the obstacle.
    args = dict(zip(options[::2], options[1::2], strict=True))
    point = {k: tuple(float(v) for v in args[f"--{k}"].split(",")) for k in ("start", "goal")
             if f"--{k}" in args}
    with pytest.raises(NoRouteError) as err:
        plan(load_map(path), planner=planner, clearance_m=float(args.get("--clearance", 0)),
             **point)
    assert message in str(err.value)
    if "obstacle" in message:
        assert err.value.obstacle_id == message.split("'")[1]


@pytest.mark.parametrize("planner", ["nfs", "nfs-paper", "exact"])
@pytest.mark.parametrize(
    ("case", "obstacles"),
    [
        # A wall across the whole field: the goal is cut off.
        ("goal-cut-off", [{"id": "wall", "polygon": [[9, -25], [11, -25], [11, 45], [9, 45]]}]),
        # Four touching walls around the goal.
        ("goal-enclosed", [{"id": f"w{i}", "polygon": p} for i, p in enumerate([
            [[14, 14], [26, 14], [26, 15], [14, 15]], [[25, 14], [26, 14], [26, 26], [25, 26]],
            [[14, 25], [26, 25], [26, 26], [14, 26]], [[14, 14], [15, 14], [15, 26], [14, 26]]])]),
    ],
)
def test_named_unreachable_goal(case: str, obstacles: list[dict[str, Any]], planner: str,
                                tmp_path: Path) -> None:
    path = tmp_path / f"{case}.json"
    path.write_text(local(boundary=[[-20, -20], [40, -20], [40, 40], [-20, 40]],
                          obstacles=obstacles), encoding="utf-8")
    argv = ["plan", str(path), "--planner", planner]
    code, stdout, stderr = run_main(argv)
    assert code == ExitCode.NO_ROUTE, stderr
    assert_clean_exit(argv, code, stdout, stderr)
    assert ("cut off" if case == "goal-cut-off" else "enclosed") in stderr


def test_named_10000_obstacles_load_prepare_and_plan(tmp_path: Path) -> None:
    """A 10,000-obstacle map through the CLI (load, prepare, one nfs query) completes and the
    route keeps its clearance. Times are printed, not asserted."""
    rng = np.random.default_rng(7)
    pitch, n_side = 5.0, 100
    obstacles = [
        {"id": f"b{i}-{j}", "rectangle": {
            "center": [i * pitch + (j % 2) * pitch / 2, j * pitch],
            "size": [float(rng.uniform(1, 3)), float(rng.uniform(1, 3))],
            "heading_deg": float(rng.uniform(0, 180))}}
        for i in range(n_side) for j in range(n_side)
    ]
    side = n_side * pitch
    path = tmp_path / "ten-thousand.json"
    path.write_text(local(boundary=[[-10, -10], [side + 10, -10], [side + 10, side + 10],
                                    [-10, side + 10]],
                          obstacles=obstacles, goal=[side + 5, side + 5]), encoding="utf-8")
    began = time.perf_counter()
    code, stdout, stderr = run_main(["plan", str(path), "--clearance", "0.5", "--json"])
    total_s = time.perf_counter() - began
    assert code == ExitCode.OK, stderr
    out = json.loads(stdout)
    print(f"10,000 obstacles: {total_s:.1f} s in all, prepare {out['prepare_time_s']:.1f} s, "
          f"nfs query {out['time_s']:.1f} s, {len(out['points'])} points")
    map_ = load_map(path)
    assert len(map_.obstacles) == 10_000
    points = [tuple(p) for p in out["points"]]
    assert points[0] == (-5.0, -5.0) and points[-1] == (side + 5, side + 5)
    # assert_route_valid's check, vectorised over the obstacles (it loops in Python).
    polygons = np.array([o.polygon for o in map_.obstacles])
    assert map_.boundary is not None
    for a, b in itertools.pairwise(points):
        leg = LineString([a, b])
        assert float(shapely.distance(leg, polygons).min()) >= 0.5 - 1e-7, (a, b)
        assert map_.boundary.covers(leg) and map_.boundary.exterior.distance(leg) >= 0.5 - 1e-7


def test_named_100_mb_file_through_the_cli(tmp_path: Path) -> None:
    path = tmp_path / "huge.plan"
    with open(path, "wb") as file:
        file.truncate(100 * 2**20)
    argv = ["plan", str(path)]
    code, stdout, stderr = run_main(argv)
    assert code == ExitCode.BAD_INPUT
    assert_clean_exit(argv, code, stdout, stderr)
    assert f"{path}: map file is {100 * 2**20} bytes" in stderr
    assert f"limit of {MAX_MAP_FILE_BYTES} bytes" in stderr


# --- a few real processes: nothing reaches the terminal as a traceback ---------------------


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["plan", "{0}/bad.json"], ExitCode.BAD_INPUT, "start[0]: expected a finite number"),
        (["plan", "{0}/huge.json"], ExitCode.BAD_INPUT, "more than the limit"),
        (["plan", "{0}/digits.json"], ExitCode.BAD_INPUT, "too many digits"),
        (["plan", "example:paper", "--plot", "{0}/x.txt"], ExitCode.USAGE, "--plot"),
        (["plan", "example:paper", "--plot", "{0}"], ExitCode.USAGE, "--plot"),
        (["plan", "example:paper", "--clearance", "1e308"], ExitCode.USAGE, "at most 50000 m"),
        (["plan", "example:paper", "--goal", "1e300,0"], ExitCode.USAGE, "more than 50 km"),
    ],
)
def test_subprocess_shows_one_line_and_no_traceback(args: list[str], code: int, message: str,
                                                    tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text('{"frame": "local", "start": [NaN, 0]}')
    (tmp_path / "digits.json").write_text('{"frame": "local", "start": [' + "9" * 5000 + "]}")
    with open(tmp_path / "huge.json", "wb") as file:
        file.truncate(MAX_MAP_FILE_BYTES + 1)
    result = run_cli(*(a.format(tmp_path) for a in args))
    assert result.returncode == code, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr


# --- regressions ---------------------------------------------------------------------------


def test_regression_main_returns_the_code_of_bad_arguments() -> None:
    # main(argv) let argparse's SystemExit escape, so in-process callers got an exception.
    assert run_main(["plan"])[0] == ExitCode.USAGE
    assert run_main(["plan", "example:paper", "--start", "x"])[0] == ExitCode.USAGE
    code, stdout, _ = run_main(["--version"])
    assert code == ExitCode.OK and stdout.startswith("rover-nfs ")
    assert run_main(["plan", "--help"])[0] == ExitCode.OK


@pytest.mark.parametrize("picture", ["route.txt", "route", "route.png.bak"])
def test_regression_plot_with_an_unknown_extension_is_a_usage_error(picture: str,
                                                                    tmp_path: Path) -> None:
    # matplotlib's ValueError ("Format 'txt' is not supported") became an internal error, and
    # only after planning.
    code, _, stderr = run_main(["plan", "example:paper", "--plot", str(tmp_path / picture)])
    assert code == ExitCode.USAGE
    assert "argument --plot" in stderr and ".png, .svg, .pdf" in stderr
    assert not (tmp_path / picture).exists()


def test_regression_plot_that_cannot_be_written_is_a_clear_error(tmp_path: Path,
                                                                 monkeypatch) -> None:
    # An OSError from savefig became an internal error. A name that is a folder is now
    # refused when the arguments are read, before planning:
    target = tmp_path / "taken.png"
    target.mkdir()
    code, stdout, stderr = run_main(["plan", "example:paper", "--plot", str(target)])
    assert code == ExitCode.USAGE and stdout == ""
    assert stderr.splitlines()[-1] == (f"rover-nfs plan: error: argument --plot: expected a "
                                       f"file name, got a folder ({str(target)!r})")
    # ... and a write that fails all the same (a full disk, a device error) is a bad file:
    import errno

    from matplotlib.figure import Figure

    def failing_savefig(self: Figure, *args: Any, **kwargs: Any) -> None:
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(Figure, "savefig", failing_savefig)
    picture = tmp_path / "route.png"
    code, _, stderr = run_main(["plan", "example:paper", "--plot", str(picture)])
    assert code == ExitCode.BAD_INPUT
    assert stderr == (f"rover-nfs plan: error: {picture}: cannot write the picture "
                      "(Input/output error)\n")


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--clearance", "1e308", "must be at most 50000 m"),
        ("--clearance", "50001", "must be at most 50000 m"),
        ("--start", "1e300,0", "point is more than 50 km"),
        ("--goal", "0,-60000", "point is more than 50 km"),
    ],
)
def test_regression_distances_beyond_any_map_are_usage_errors(option: str, value: str,
                                                              message: str) -> None:
    # --clearance 1e308 reached the planner and failed there with a GEOSException (see
    # test_robust_planner's xfail for the planner side); points were unbounded too.
    code, _, stderr = run_main(["plan", "example:paper", option, value])
    assert code == ExitCode.USAGE
    assert f"argument {option}: {message}" in stderr


def test_regression_largest_distances_are_accepted() -> None:
    code, _, stderr = run_main(["plan", "example:paper", "--clearance", "50000"])
    assert code == ExitCode.NO_ROUTE and "leaves no room" in stderr


@pytest.mark.parametrize("missing", ["start", "goal"])
def test_regression_map_without_start_or_goal_names_the_file_and_the_option(
        missing: str, tmp_path: Path) -> None:
    # The planner's "start: no start given, and the map has none" named neither the file nor
    # the option that supplies it.
    path = tmp_path / "no-endpoints.json"
    path.write_text('{"frame": "local"}')
    other = "goal" if missing == "start" else "start"
    code, _, stderr = run_main(["plan", str(path), f"--{other}", "1,1"])
    assert code == ExitCode.BAD_INPUT
    assert stderr == (f"rover-nfs plan: error: {path}: {missing}: the map has no {missing}: "
                      f"give one with --{missing} X,Y\n")


@pytest.mark.parametrize("argv", [
    ["plan", "example:paper", "--start", "-5,0"],
    ["plan", "example:paper", "--goal", "-5.5,-1e1", "--start", "0,0"],
    ["plan", "example:paper", "--start=-5,0"],
])
def test_regression_negative_coordinates_after_an_option(argv: list[str]) -> None:
    # argparse took "-5,0" for an unknown option: "argument --start: expected one argument".
    code, stdout, stderr = run_main([*argv, "--json"])
    assert code == ExitCode.OK, stderr
    out = json.loads(stdout)
    value = argv[argv.index("--start") + 1] if "--start" in argv else "-5,0"
    assert out["points"][0] == [float(v) for v in value.split(",")]


def test_negative_values_are_only_attached_to_options() -> None:
    from rover_nfs.cli.main import attach_negative_values

    assert attach_negative_values(["plan", "-1,2"]) == ["plan", "-1,2"]
    assert attach_negative_values(["--start", "-1,2", "--", "--goal", "-3,4"]) == [
        "--start=-1,2", "--", "--goal", "-3,4"]
    assert attach_negative_values(["--start", "-1"]) == ["--start", "-1"]  # argparse's own case


# --- errors raised on purpose: each has its documented code ---------------------------------


def _package_errors() -> list[type]:
    import importlib
    import pkgutil

    import rover_nfs
    from rover_nfs.errors import RoverNfsError

    for module in pkgutil.walk_packages(rover_nfs.__path__, "rover_nfs."):
        importlib.import_module(module.name)
    found, todo = set(), [RoverNfsError]
    while todo:
        for sub in todo.pop().__subclasses__():
            if sub.__module__.startswith("rover_nfs.") and sub not in found:
                found.add(sub)
                todo.append(sub)
    return sorted(found, key=lambda c: f"{c.__module__}.{c.__qualname__}")


def test_every_error_raised_on_purpose_has_a_documented_code_but_caller_mistakes() -> None:
    from rover_nfs.cli.main import error_exit_code
    from rover_nfs.protocol.errors import TransferStateError

    errors = _package_errors()
    assert len(errors) >= 12  # InputError and its kinds, NoRouteError, LinkError, transfers...
    for cls in errors:
        code = error_exit_code(cls.__new__(cls))
        if cls is TransferStateError:  # a transfer used against its state: a bug, no input
            assert code == ExitCode.INTERNAL_ERROR
        else:
            assert code not in (ExitCode.OK, ExitCode.INTERNAL_ERROR, ExitCode.USAGE), cls


@pytest.mark.parametrize("exit_code", [None, 42, True, "7"])
def test_an_error_raised_on_purpose_without_a_valid_code_is_reported_as_a_bug(
        exit_code: object, monkeypatch) -> None:
    # A RoverNfsError without a code of its own printed "error: ..." like a user's mistake
    # and returned 1; one with a code outside ExitCode escaped main as a ValueError.
    from rover_nfs.cli import clear_cmd
    from rover_nfs.errors import RoverNfsError

    class Odd(RoverNfsError):
        pass

    error = Odd("something the package did not expect")
    if exit_code is not None:
        error.exit_code = exit_code  # type: ignore[attr-defined]

    def handler(args: object) -> int:
        raise error

    monkeypatch.setattr(clear_cmd, "run", handler)
    code, stdout, stderr = run_main(["clear", "--connect", "tcp:127.0.0.1:1"])
    assert code == ExitCode.INTERNAL_ERROR and stdout == ""
    assert stderr == ("rover-nfs clear: internal error: Odd: something the package did not "
                      "expect\nThis is a bug in rover-nfs. Run again with ROVER_NFS_DEBUG=1 "
                      "for the traceback.\n")


def test_an_argument_type_that_fails_unexpectedly_is_reported_without_a_traceback(
        monkeypatch) -> None:
    # argparse lets anything but ArgumentTypeError, TypeError and ValueError out of a type.
    from rover_nfs.cli import arguments

    def broken(text: str) -> float:
        raise OSError("disk on fire")

    monkeypatch.setattr(arguments, "metres", broken)
    code, _, stderr = run_main(["plan", "example:paper", "--clearance", "1"])
    assert code == ExitCode.INTERNAL_ERROR
    assert stderr.startswith("rover-nfs: internal error: OSError: disk on fire\n")
