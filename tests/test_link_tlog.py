"""The telemetry log (``rover_nfs.link.tlog``): what the link sent and received, as a ``.tlog``
that pymavlink and MAVProxy's ``mavlogdump.py`` read back, with the times it was written at."""

from __future__ import annotations

import errno
import io
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from memory_vehicle import MemoryConnection, TestClock, memory_vehicle
from pymavlink import mavutil

from rover_nfs.link import VehicleLink, find_vehicle
from rover_nfs.link.loop import Heartbeat
from rover_nfs.link.tlog import TlogConnection
from rover_nfs.run.params import read_params

#: The wall clock the log is written with: a fixed epoch plus the test clock.
EPOCH_S = 1_800_000_000.0


def _logged_link(clock: TestClock, log: Any) -> tuple[VehicleLink, TlogConnection,
                                                       list[tuple[str, str, float]]]:
    """A memory vehicle's link through a TlogConnection; the list gets (direction, type,
    wall time) of every message as it is logged."""
    seen: list[tuple[str, str, float]] = []
    tlog = TlogConnection(MemoryConnection(memory_vehicle(), clock), log,
                          wall_clock=lambda: EPOCH_S + clock.now_s,
                          on_message=lambda m, d: seen.append((d, m.get_type(),
                                                               EPOCH_S + clock.now_s)))
    beat = Heartbeat()
    info = find_vehicle(tlog, timeout_s=5.0, clock=clock, heartbeat=beat)  # type: ignore[arg-type]
    link = VehicleLink(tlog, info, clock=clock, heartbeat=beat)  # type: ignore[arg-type]
    return link, tlog, seen


def _talk(link: VehicleLink, clock: TestClock) -> None:
    read_params(link, ["WP_RADIUS", "WP_SPEED"])
    link.pause(3.0)  # heartbeats and telemetry both ways


def _read_back(path: Path) -> list[Any]:
    log = mavutil.mavlink_connection(str(path))
    messages = []
    try:
        while (message := log.recv_match()) is not None:
            messages.append(message)
    finally:
        log.close()
    return messages


def test_pymavlink_reads_the_log_back_in_order_with_its_times(tmp_path: Path) -> None:
    clock = TestClock(start_s=10.0)
    path = tmp_path / "telemetry.tlog"
    with path.open("wb", buffering=0) as log:
        link, tlog, seen = _logged_link(clock, log)
        _talk(link, clock)
    messages = _read_back(path)
    assert len(messages) == len(seen) == tlog.messages_logged > 20
    assert [m.get_type() for m in messages] == [t for _d, t, _w in seen]
    assert [m._timestamp for m in messages] == pytest.approx([w for _d, _t, w in seen],
                                                             abs=1e-6)
    # Both ways: the ground station's own messages (system 255) and the vehicle's.
    sent = [m for m in messages if m.get_srcSystem() == 255]
    assert {m.get_type() for m in sent} >= {"HEARTBEAT", "PARAM_REQUEST_READ"}
    assert {m.get_type() for m in messages if m.get_srcSystem() == 1} >= {
        "HEARTBEAT", "PARAM_VALUE", "GLOBAL_POSITION_INT"}
    values = {m.param_id: m.param_value for m in messages if m.get_type() == "PARAM_VALUE"}
    assert "WP_RADIUS" in values


def test_mavproxy_mavlogdump_reads_the_log(tmp_path: Path) -> None:
    # Beside this interpreter (its venv's scripts), or on PATH.
    script = shutil.which("mavlogdump.py", path=os.pathsep.join(
        [str(Path(sys.executable).parent), os.environ.get("PATH", "")]))
    if script is None:
        pytest.skip("MAVProxy/pymavlink's mavlogdump.py is not installed (.ci/run installs it)")
    clock = TestClock()
    path = tmp_path / "telemetry.tlog"
    with path.open("wb", buffering=0) as log:
        link, _tlog, seen = _logged_link(clock, log)
        _talk(link, clock)
    out = subprocess.run([sys.executable, script, "--types", "HEARTBEAT,PARAM_VALUE",
                          str(path)], capture_output=True, text=True, timeout=60, check=True)
    lines = out.stdout.splitlines()
    wanted = [t for _d, t, _w in seen if t in ("HEARTBEAT", "PARAM_VALUE")]
    assert len(lines) == len(wanted) > 3, out.stderr
    assert [line.split(": ", 1)[1].split(" ", 1)[0] for line in lines] == wanted
    # The times are the log's: EPOCH_S is 2027-01-15 08:00 UTC (printed in local time).
    assert all(line[:4] == "2027" for line in lines)


class _FullDisk(io.RawIOBase):
    """A log file whose disk fills after ``room`` writes."""

    def __init__(self, room: int) -> None:
        self.room = room

    def writable(self) -> bool:
        return True

    def write(self, data: Any) -> int:
        if self.room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= 1
        return len(data)


def test_a_log_that_cannot_be_written_stops_and_the_link_goes_on() -> None:
    clock = TestClock()
    link, tlog, seen = _logged_link(clock, _FullDisk(room=5))
    values = read_params(link, ["WP_RADIUS"])  # the link works as before
    assert values["WP_RADIUS"] is not None
    assert tlog.messages_logged == 5 and len(seen) > 5
    assert tlog.error is not None and "No space left on device" in tlog.error
    assert "after 5 messages" in tlog.error
