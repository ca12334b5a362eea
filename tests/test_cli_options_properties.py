"""Arbitrary strings and numbers as option values: each option type in
``rover_nfs.cli.arguments`` returns a valid value or raises argparse's ``ArgumentTypeError`` with
one line, and through ``main`` a bad value is argparse's clean error (exit 2, one error line
naming the option), never another exception or exit 1.

In process, no network; ``plan`` on ``example:paper`` takes milliseconds.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from link_fixtures import closed_tcp_port

from rover_nfs.cli.arguments import (
    PICTURE_SUFFIXES,
    latlon,
    metres,
    output_directory,
    output_file,
    picture_path,
    point_xy,
)
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.maps.local_json import MAX_LOCAL_DISTANCE_M

FAST = settings(derandomize=True, database=None, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.too_slow])
THROUGH_MAIN = settings(FAST, max_examples=60)

_TMP = tempfile.TemporaryDirectory(prefix="rover-nfs-cli-options-")
TMP = Path(_TMP.name)
(TMP / "a-folder").mkdir()
(TMP / "a-file.png").write_text("")

# -- values: arbitrary text, and text that looks like what the options take ------------------

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e5, 1e5),
    st.integers(-10**6, 10**6),
    st.sampled_from([0.0, -0.0, 1e-320, 1e308, 50000.0, 50000.0000001, 90.0, 180.0]),
)
number_text = st.one_of(
    numbers.map(repr),
    numbers.map(str),
    st.sampled_from(["nan", "-inf", "1_0", " 1 ", "1e999", "0x10", "", "٣", "1,", "+1", "--1"]),
)
pair_text = st.builds(lambda a, b, sep: f"{a}{sep}{b}", number_text, number_text,
                      st.sampled_from([",", ",", ", ", ";", ",,", " "]))
any_text = st.text(max_size=40)
values = st.one_of(any_text, number_text, pair_text)


def one_line(error: argparse.ArgumentTypeError) -> str:
    message = str(error)
    assert message and "\n" not in message and "\r" not in message, message
    return message


def outcome(convert: Callable[[str], Any], text: str) -> tuple[bool, Any]:
    """``(True, value)`` or ``(False, message)``: any other exception fails the test."""
    try:
        return True, convert(text)
    except argparse.ArgumentTypeError as error:
        return False, one_line(error)


# -- the types on their own -------------------------------------------------------------------

@FAST
@given(values)
@example("1e308,1e308")  # hypot overflows to inf
@example("nan,0")
def test_point_xy(text: str) -> None:
    ok, value = outcome(point_xy, text)
    if ok:
        x, y = value
        assert math.isfinite(x) and math.isfinite(y) and math.hypot(x, y) <= MAX_LOCAL_DISTANCE_M


@FAST
@given(st.floats(-MAX_LOCAL_DISTANCE_M / 2, MAX_LOCAL_DISTANCE_M / 2),
       st.floats(-MAX_LOCAL_DISTANCE_M / 2, MAX_LOCAL_DISTANCE_M / 2))
def test_point_xy_takes_every_point_of_the_largest_map(x: float, y: float) -> None:
    assert point_xy(f"{x!r},{y!r}") == (x, y)


@FAST
@given(values)
def test_metres(text: str) -> None:
    ok, value = outcome(metres, text)
    if ok:
        assert math.isfinite(value) and 0.0 <= value <= MAX_LOCAL_DISTANCE_M


@FAST
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_metres_accepts_exactly_the_distances_a_map_can_have(value: float) -> None:
    ok, result = outcome(metres, repr(value))
    assert ok == (0.0 <= value <= MAX_LOCAL_DISTANCE_M)  # NaN compares False
    if ok:
        assert result == value


@FAST
@given(values)
def test_latlon(text: str) -> None:
    ok, value = outcome(latlon, text)
    if ok:
        lat, lon = value
        assert -90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0


@FAST
@given(st.floats(-100.0, 100.0), st.floats(-200.0, 200.0))
def test_latlon_accepts_exactly_the_earth(lat: float, lon: float) -> None:
    ok, result = outcome(latlon, f"{lat!r},{lon!r}")
    assert ok == (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0)
    if ok:
        assert result == (lat, lon)
    elif not -90.0 <= lat <= 90.0:
        assert "latitude" in result
    else:
        assert "longitude" in result


#: File names: arbitrary text in a folder that exists, in one that does not, and odd forms.
names = st.one_of(
    any_text,
    any_text.map(lambda t: str(TMP / t)),
    any_text.map(lambda t: str(TMP / "missing" / t)),
    st.sampled_from([str(TMP / "a-folder"), str(TMP / "a-folder") + "/", str(TMP / "a-file.png"),
                     str(TMP / ("x" * 300 + ".png")), "", ".", "..", "/", "x.png\0",
                     "\udcff.png", "\ud800.png"]),
    st.builds(lambda t, s: str(TMP / f"{t}{s}"), any_text,
              st.sampled_from([*PICTURE_SUFFIXES, ".PNG", ".txt", ""])),
)


@FAST
@given(names)
def test_output_file(text: str) -> None:
    ok, value = outcome(output_file, text)
    if ok:
        path = Path(value)
        assert value == text and not path.is_dir() and path.parent.is_dir()
    elif text.startswith(str(TMP / "missing") + "/") and "\0" not in text:
        assert "does not exist" in value or "encoded" in value or "cannot use" in value
    assert not (TMP / "missing").exists()  # nothing is ever created


@FAST
@given(names)
def test_output_directory(text: str) -> None:
    ok, value = outcome(output_directory, text)
    if ok:
        path = Path(value)
        assert path.is_dir() or (not path.exists() and path.parent.is_dir())
    assert not (TMP / "missing").exists()


@FAST
@given(names)
def test_picture_path(text: str) -> None:
    ok, value = outcome(picture_path, text)
    if ok:
        assert Path(value).suffix.lower() in PICTURE_SUFFIXES
        assert outcome(output_file, text) == (True, text)


# -- through main ----------------------------------------------------------------------------

def run_main(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_clean(argv: list[str], option: str, code: int, stderr: str,
                 after_parse: set[int]) -> None:
    """Exit 2 with argparse's usage and one error line naming ``option``, or a code the
    command documents for a value that parsed."""
    assert "Traceback" not in stderr and "internal error" not in stderr, (argv, stderr)
    command = argv[0]
    errors = [line for line in stderr.splitlines() if line.startswith(f"rover-nfs {command}: ")]
    if code == ExitCode.USAGE:
        assert stderr.startswith("usage: "), (argv, stderr)
        assert len(errors) == 1 and stderr.splitlines()[-1] == errors[0], (argv, stderr)
        assert errors[0].startswith(f"rover-nfs {command}: error: argument {option}"), (
            argv, stderr)
    else:
        assert code in after_parse, (argv, code, stderr)
        if code != ExitCode.OK:
            assert stderr.count("\n") == 1 and len(errors) == 1, (argv, stderr)


#: What ``plan`` may answer once its options parsed: a route, or none (a point inside an
#: obstacle or outside the boundary, a clearance that leaves no room).
PLAN_AFTER_PARSE = {ExitCode.OK, ExitCode.NO_ROUTE}


@THROUGH_MAIN
@given(st.sampled_from(["--start", "--goal"]), values)
@example("--start", "-5,0")
@example("--goal", "-1e300,0")
@example("--start", "-x,1")
@example("--start", "--")
def test_plan_points_through_main(option: str, value: str) -> None:
    argv = ["plan", "example:paper", option, value]
    code, _, stderr = run_main(argv)
    assert_clean(argv, option, code, stderr, PLAN_AFTER_PARSE)


@THROUGH_MAIN
@given(values)
@example("1e308")
@example("-1")
def test_plan_clearance_through_main(value: str) -> None:
    argv = ["plan", "example:paper", "--clearance", value]
    code, _, stderr = run_main(argv)
    assert_clean(argv, "--clearance", code, stderr, PLAN_AFTER_PARSE)
    ok, _ = outcome(metres, value)
    assert (code != ExitCode.USAGE) == ok  # refused exactly when the type refuses it


#: Degrees around example:paper's origin, so that some values land on the map.
near_paper = st.builds(lambda lat, lon: f"{lat!r},{lon!r}", st.floats(-35.37, -35.36),
                       st.floats(149.16, 149.17))


@THROUGH_MAIN
@given(st.one_of(values, near_paper))
@example("-35.3632,149.1653")
@example("149.1653,-35.3632")  # LAT and LON swapped
def test_plan_goal_latlon_through_main(value: str) -> None:
    argv = ["plan", "example:paper", "--goal-latlon", value]
    code, _, stderr = run_main(argv)
    assert_clean(argv, "--goal-latlon", code, stderr, PLAN_AFTER_PARSE)
    if not outcome(latlon, value)[0]:
        assert code == ExitCode.USAGE


CLOSED_URL = f"tcp:127.0.0.1:{closed_tcp_port()}"


@THROUGH_MAIN
@given(st.sampled_from(["-o", "--output"]), names)
def test_download_output_through_main(option: str, value: str) -> None:
    # Valid names reach the link, which is refused at once (a closed port): exit 5. The
    # point is the rest: a name that cannot be written is exit 2 before any connection.
    argv = ["download", "--connect", CLOSED_URL, "--timeout", "0.01", option, value]
    code, _, stderr = run_main(argv)
    assert_clean(argv, "-o/--output", code, stderr, {ExitCode.LINK_ERROR})
