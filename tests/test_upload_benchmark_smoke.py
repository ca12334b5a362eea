"""The upload benchmark runs: its tables and its client-delay experiment on tiny inputs against
the simulated rover in a child process (nothing here is timed, and no verdict is asserted:
over loopback "faster than the baseline" is decided by the machine's noise).

The benchmark's rover runs in real time, so every connection waits up to a second for its
first heartbeat; over loopback the child here runs ten times as fast (its heartbeats ten a
second; the mission protocol's and MAVFTP's timers stay on wall time). On the radio and lossy
links it keeps real time: telemetry at ten times the rate would crowd the 57600-baud model the
byte bound is judged on, and take the lossy link's losses from the transfers."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import ftp_rows
import upload
import upload_rig


def _no_waits(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(upload, "SETTLE_S", 0.0)
    monkeypatch.setattr(ftp_rows, "SETTLE_S", 0.0)
    monkeypatch.setattr(ftp_rows, "PEER_CHECK_AFTER_S", 0.2)


def _child_rover(monkeypatch: pytest.MonkeyPatch, speedup: float) -> None:
    """The benchmark's child rover at ``speedup`` (see the module docstring), its mission
    storage ready at once (ArduPilot's first 1.5 s after boot have tests of their own: here
    every first upload would wait a second for them)."""
    real_time = "speedup=1.0,"
    assert real_time in upload_rig._ROVER_CHILD  # the child's configuration, as written
    monkeypatch.setattr(upload_rig, "_ROVER_CHILD", upload_rig._ROVER_CHILD.replace(
        real_time, f"speedup={speedup!r}, storage_ready_s=0.0,"))


def _table(out: str, first_header_word: str) -> list[list[str]]:
    """The rows of the table whose header starts with ``first_header_word``'s line."""
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("link ")
                 and first_header_word in line)
    rows = []
    for line in lines[start + 2:]:
        if not line or not line[0].isalnum() or line.startswith(("ours/base", "MAVFTP:")):
            break
        rows.append(line.split())
    return rows


def test_the_tables_have_a_row_per_size_and_a_verdict(monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    _no_waits(monkeypatch)
    _child_rover(monkeypatch, 10.0)
    monkeypatch.setattr(sys, "argv", ["upload.py", "--links", "loopback", "--sizes", "3",
                                      "--loopback-repeats", "2", "--ftp-repeats", "1",
                                      "--peer-repeats", "1"])
    upload.main()
    out = capsys.readouterr().out
    assert out.startswith("machine: ")
    mission_rows = _table(out, "rover-nfs")
    assert [row[:2] for row in mission_rows] == [["loopback", "3"]]
    assert mission_rows[0][-1] in ("0/2", "1/2", "2/2")  # the "faster" column: pairs won
    verified_rows = _table(out, "MAVFTP")
    assert [row[:2] for row in verified_rows] == [["loopback", "3"]]
    assert verified_rows[0][-2:] == ["1/1", "0"]  # pymavlink's put said ok, and was
    assert "loopback, 3 items: faster than the baseline" in out


def test_the_radio_row_splits_the_ftp_upload_and_judges_the_byte_bound(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    _no_waits(monkeypatch)
    _child_rover(monkeypatch, 1.0)
    monkeypatch.setattr(ftp_rows, "TARGET_BOUND_ITEMS", 3)
    row = ftp_rows.measure_verified("radio", 3, 1, 0)
    verdicts = ftp_rows.print_verified([row])
    out = capsys.readouterr().out
    assert [r[:3] for r in _table(out, "MAVFTP")] == [["57600", "baud", "3"]]
    assert "3 items: write " in out and "telemetry" in out
    assert len(verdicts) == 1 and "within 1.3x of the FTP byte bound" in verdicts[0][0]


def test_the_lossy_target_times_both_transfers(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    _no_waits(monkeypatch)
    _child_rover(monkeypatch, 1.0)
    text, _ = ftp_rows.lossy_target(1, n_items=3)
    out = capsys.readouterr().out
    assert "MAVFTP:" in out and "mission protocol:" in out
    assert "at least 5x faster than the mission protocol" in text


def test_the_ftp_byte_bound_counts_every_chunk() -> None:
    data = bytes(range(256)) * 2  # 512 bytes: three WriteFile chunks, three burst packets
    write, read = ftp_rows.ftp_wire_bytes(data, "@MISSION/mission.dat")
    assert write > len(data) and read > len(data)
    assert ftp_rows.ftp_wire_bytes(data + data, "@MISSION/mission.dat")[0] > write + 400


def test_the_client_delay_experiment_prints_one_line_per_delay(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(upload, "SETTLE_S", 0.0)
    _child_rover(monkeypatch, 10.0)
    upload.client_delay_sensitivity([0, 500], n_items=4, rounds=1)
    lines = [line for line in capsys.readouterr().out.splitlines() if "ms per item" in line]
    assert len(lines) == 2
    assert lines[0].split()[0] == "+" and lines[1].split()[1] == "500"
