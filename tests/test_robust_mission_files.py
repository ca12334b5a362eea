"""Bad mission files: random and mutated ``.waypoints`` and ``.plan`` text gives a mission or
the project's own error naming the line or field, never another exception; the CLI never
shows a traceback for them."""

from __future__ import annotations

import json
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from rover_nfs.cli.main import main
from rover_nfs.errors import InputError
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.mission import (
    Mission,
    dumps_waypoints,
    loads_plan,
    loads_waypoints,
    route_to_mission,
)
from rover_nfs.mission.plan_file import Plan, dumps_plan
from rover_nfs.planning import plan

_MAP = load_example("paper")
_MISSION: Mission = route_to_mission(plan(_MAP, clearance_m=1.0), LocalFrame(_MAP.origin),
                                     speed_m_s=1.5)
VALID_WAYPOINTS = dumps_waypoints(_MISSION)
VALID_PLAN = dumps_plan(Plan(mission=_MISSION))

_JUNK = ["", "nan", "inf", "-inf", "1e999", "-1", "abc", "\t", "3.5.1", "0x10", "1" * 400,
         "\x00", "é", "[]", "{}", "null", "true"]


def mutate_lines(text: str, rng: random.Random) -> str:
    lines = text.split("\n")
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(lines))
        fields = lines[i].split("\t")
        action = rng.randrange(5)
        if action == 0 and fields:
            fields[rng.randrange(len(fields))] = rng.choice(_JUNK)
        elif action == 1 and len(fields) > 1:
            del fields[rng.randrange(len(fields))]
        elif action == 2:
            fields.append(rng.choice(_JUNK))
        elif action == 3:
            lines.insert(i, rng.choice(lines))
        else:
            lines[i] = lines[i][: rng.randrange(len(lines[i]) + 1)]
        if action in (0, 1, 2):
            lines[i] = "\t".join(fields)
    return "\n".join(lines)


def mutate_json(value, rng: random.Random):
    if isinstance(value, dict) and value:
        key = rng.choice(list(value))
        choice = rng.randrange(4)
        if choice == 0:
            del value[key]
        elif choice == 1:
            value[key] = rng.choice([None, "x", -1, 1e308, float("nan"), [], {}, True])
        else:
            value[key] = mutate_json(value[key], rng)
    elif isinstance(value, list) and value:
        i = rng.randrange(len(value))
        if rng.random() < 0.3:
            del value[i]
        else:
            value[i] = mutate_json(value[i], rng)
    else:
        value = rng.choice([None, "x", -1e9, float("inf"), [], {}, 0, True, value])
    return value


def parses_or_says_where(parse, text: str) -> None:
    try:
        result = parse(text)
    except InputError as error:
        assert error.line is not None or error.field is not None, str(error)
        assert str(error)
        return
    assert isinstance(result, (Mission, Plan))


@settings(max_examples=300)
@given(st.integers(0, 2**32 - 1))
def test_mutated_waypoints_files(seed: int) -> None:
    text = mutate_lines(VALID_WAYPOINTS, random.Random(seed))
    parses_or_says_where(lambda t: loads_waypoints(t, source="m.waypoints"), text)


@settings(max_examples=300)
@given(st.integers(0, 2**32 - 1))
def test_mutated_plan_files(seed: int) -> None:
    rng = random.Random(seed)
    data = json.loads(VALID_PLAN)
    for _ in range(rng.randint(1, 4)):
        data = mutate_json(data, rng)
    parses_or_says_where(lambda t: loads_plan(t, source="m.plan"), json.dumps(data))


@settings(max_examples=150)
@given(st.text(max_size=300))
def test_random_text_as_either_format(text: str) -> None:
    parses_or_says_where(lambda t: loads_waypoints(t, source="m.waypoints"), text)
    parses_or_says_where(lambda t: loads_plan(t, source="m.plan"), text)


def test_named_bad_waypoints_cases() -> None:
    cases = {
        "empty file": "",
        "wrong header": "QGC WPL 120\n",
        "too few fields": "QGC WPL 110\n0\t1\t0\t16\n",
        "NaN latitude": "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tnan\t0\t0\t1\n",
        "infinite altitude": "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\tinf\t1\n",
        "latitude out of range": "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t91\t0\t0\t1\n",
    }
    for name, text in cases.items():
        try:
            loads_waypoints(text, source="m.waypoints")
        except InputError as error:
            assert "m.waypoints" in str(error), name
        else:
            raise AssertionError(f"{name}: accepted")


def test_upload_cli_with_mutated_files_exits_cleanly(tmp_path, capsys) -> None:
    path = tmp_path / "m.waypoints"
    for seed in range(40):
        path.write_text(mutate_lines(VALID_WAYPOINTS, random.Random(seed)), encoding="utf-8")
        # Nothing listens on port 9 of loopback: a file that parses fails on the link instead.
        code = main(["upload", str(path), "--connect", "tcp:127.0.0.1:9", "--timeout", "0.2"])
        err = capsys.readouterr().err
        assert code in (3, 5), (seed, err)
        assert "Traceback" not in err and "internal error" not in err


def test_a_position_in_frame_2_is_refused_naming_the_line(tmp_path, capsys) -> None:
    # ArduPilot reads a waypoint's x/y as a position whatever the frame; frame 2 carries raw
    # integers, so -35.3621 would travel as -35: a point near 0°N 0°E, accepted, verified.
    from rover_nfs.cli.exit_codes import ExitCode
    from rover_nfs.cli.main import main

    path = tmp_path / "frame2.waypoints"
    path.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.36\t149.16\t584\t1\n"
                    "1\t0\t2\t16\t0\t0\t0\t0\t-35.3621\t149.1652\t10\t1\n", encoding="utf-8")
    assert main(["upload", str(path), "--connect", "tcp:127.0.0.1:1"]) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: line 3: frame: MAV_CMD_NAV_WAYPOINT has a position (lat -35.3621, lon " \
           "149.1652) in frame 2 (MAV_FRAME_MISSION)" in err
