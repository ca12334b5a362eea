"""``rover-nfs plan`` end to end: output, JSON, picture, and an exit code per failure kind."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rover_nfs.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_plan_example_json_has_the_documented_fields(capsys) -> None:
    assert main(["plan", "example:paper", "--planner", "nfs-paper", "--json"]) == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"planner", "points", "length_m", "time_s", "trace"}
    assert out["planner"] == "nfs-paper"
    assert out["points"][0] == [0.0, 0.0] and out["points"][-1] == [100.0, 0.0]
    assert len(out["trace"]["temporary_sources"]) == 3  # nodes 5, 6, 2 of the paper
    assert out["length_m"] == pytest.approx(108.1913, abs=1e-3)


def test_plan_with_plot_writes_a_png(tmp_path: Path, capsys) -> None:
    picture = tmp_path / "route.png"
    code = main(["plan", "example:field", "--clearance", "2", "--plot", str(picture)])
    assert code == ExitCode.OK
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "corners" in capsys.readouterr().out


def test_plan_start_and_goal_override_the_map(capsys) -> None:
    assert main(["plan", "example:paper", "--start", "0,20", "--goal", "100,20", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["points"][0] == [0.0, 20.0] and out["points"][-1] == [100.0, 20.0]


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["plan", "missing.json"], ExitCode.BAD_INPUT, "missing.json: map file not found"),
        (["plan", "example:paper", "--start", "20,0"], ExitCode.NO_ROUTE,
         "start (20, 0) is inside obstacle 'obstacle-1'"),
        (["plan", "example:paper", "--goal", "500,0"], ExitCode.NO_ROUTE, "outside the boundary"),
        (["plan", "example:paper", "--start", "1;2"], ExitCode.USAGE, "expected X,Y"),
        (["plan", "example:paper", "--clearance", "-1"], ExitCode.USAGE, "finite distance >= 0"),
        (["plan", "example:paper", "--planner", "bfs"], ExitCode.USAGE, "invalid choice"),
    ],
)
def test_errors_have_their_exit_code_and_no_traceback(args, code, message) -> None:
    result = run_cli(*args)
    assert result.returncode == code, result.stderr
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_bad_map_file_names_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 0]]}]}')
    result = run_cli("plan", str(bad), "--start", "0,0", "--goal", "1,1")
    assert result.returncode == ExitCode.BAD_INPUT
    assert "bad.json" in result.stderr and "obstacles[0].polygon" in result.stderr
    assert "Traceback" not in result.stderr


def test_help_explains_planners_and_exit_codes() -> None:
    result = run_cli("plan", "--help")
    assert result.returncode == 0
    for word in ("nfs-paper", "exact", "exit codes", "example:field", "--clearance"):
        assert word in result.stdout


def test_no_command_prints_help_and_usage_code() -> None:
    result = run_cli()
    assert result.returncode == ExitCode.USAGE
    assert "plan" in result.stderr
