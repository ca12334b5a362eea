"""The upload benchmark runs: its table and its client-delay experiment on tiny inputs against
the simulated rover in a child process (nothing here is timed, and no verdict is asserted:
over loopback "faster than the baseline" is decided by the machine's noise)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import upload


def test_the_table_has_a_row_per_size_and_a_verdict(monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(upload, "SETTLE_S", 0.0)
    monkeypatch.setattr(sys, "argv", ["upload.py", "--links", "loopback", "--sizes", "3",
                                      "--loopback-repeats", "2"])
    upload.main()
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    rows = [line.split() for line in out.splitlines() if line.startswith("loopback ")]
    assert [row[1] for row in rows] == ["3"]
    assert rows[0][-1] in ("0/2", "1/2", "2/2")  # the "faster" column: pairs won
    assert "loopback, 3 items: faster than the baseline" in out


def test_the_client_delay_experiment_prints_one_line_per_delay(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(upload, "SETTLE_S", 0.0)
    upload.client_delay_sensitivity([0, 500], n_items=4, rounds=1)
    lines = [line for line in capsys.readouterr().out.splitlines() if "ms per item" in line]
    assert len(lines) == 2
    assert lines[0].split()[0] == "+" and lines[1].split()[1] == "500"
