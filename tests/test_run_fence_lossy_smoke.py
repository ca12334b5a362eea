"""The lossy ``run --fence`` benchmark runs: one trial of each transfer on the paper's small
map, without loss (the mission protocol's one-second re-requests would make it slow) but with
the default duplication, the simulated rover on 127.0.0.1 port 0; nothing is timed, no verdict
asserted. The benchmark's rover runs in real time, so each trial would wait 3 s for its EKF
before planning: here it runs ten times as fast (the link, and the mission protocol's and
MAVFTP's timers, stay on wall time)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import run_fence_lossy


def test_the_table_has_a_row_per_trial_and_a_verdict(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    real_time = run_fence_lossy.rover_config
    monkeypatch.setattr(run_fence_lossy, "rover_config", lambda map_, faults: dataclasses.replace(
        real_time(map_, faults), speedup=10.0))
    run_fence_lossy.main(["--map", "paper", "--trials", "1", "--mission-trials", "1",
                          "--loss", "0"])
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    rows = [line.split(" | ") for line in out.splitlines()
            if line.startswith(("| auto |", "| mission |"))]
    assert sorted(row[0] for row in rows) == ["| auto", "| mission"]
    assert "MAVFTP" in rows[0][2] or "MAVFTP" in rows[1][2]
    assert "run --fence through 0% loss + 5% dup: fence and mission verified in under" in out
    assert out.rstrip().splitlines()[-1].startswith(("PASS", "FAIL"))
