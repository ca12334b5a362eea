"""Interoperability with a ground station nobody here wrote: MAVProxy loads a ``.waypoints``
file into the simulated rover (``wp load``) and lists it back intact (``wp list``).

Needs MAVProxy (``pip install --no-deps MAVProxy pyserial``); skipped where it is missing.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from sitl_fixtures import HOME_LAT_DEG, HOME_LON_DEG, start_rover  # noqa: F401

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("MAVProxy") is None,
    reason="MAVProxy is not installed (pip install --no-deps MAVProxy pyserial)",
)

WAYPOINTS = [
    # seq, current, frame, command, lat, lon, alt
    (0, 1, 0, 16, HOME_LAT_DEG, HOME_LON_DEG, 584.0),
    (1, 0, 3, 16, -35.3631000, 149.1652370, 0.0),
    (2, 0, 3, 16, -35.3631000, 149.1654000, 5.0),
    (3, 0, 3, 16, -35.3632620, 149.1654000, 0.0),
]
_LIST_LINE = re.compile(
    r"^(\d+) (\d+) (-?\d+\.\d+) (-?\d+\.\d+) (-?\d+\.\d+) p1=.* auto=1$")


def _wait(predicate: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_mavproxy_loads_and_lists_a_mission(start_rover, tmp_path: Path) -> None:  # noqa: F811
    rover = start_rover(speedup=5.0)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    mission = tmp_path / "square.waypoints"
    mission.write_text("QGC WPL 110\n" + "".join(
        f"{s}\t{c}\t{f}\t{cmd}\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t{alt:.6f}\t1\n"
        for s, c, f, cmd, lat, lon, alt in WAYPOINTS))
    process = subprocess.Popen(
        [sys.executable, "-m", "MAVProxy.mavproxy", "--master", rover.endpoints[0], "--nowait"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        cwd=tmp_path, bufsize=1)
    lines: list[str] = []
    assert process.stdout is not None and process.stdin is not None
    reader = threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True)
    reader.start()
    try:
        assert _wait(lambda: any("Detected vehicle" in line for line in lines), 15.0), lines
        process.stdin.write(f"wp load {mission.name}\n")
        process.stdin.flush()
        assert _wait(lambda: any("TYPE_MISSION: ACCEPTED" in line for line in lines), 15.0), lines
        process.stdin.write("wp list\n")
        process.stdin.flush()
        assert _wait(lambda: any("Saved 4 waypoints" in line for line in lines), 15.0), lines
    finally:
        # The end of its input is MAVProxy's clean exit: on SIGTERM alone it would go on
        # waiting for a line of input (ten seconds here, then killed).
        process.stdin.close()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=5)
        reader.join(timeout=5)
        process.stdout.close()
    listed = [m.groups() for m in (_LIST_LINE.match(line.strip()) for line in lines) if m]
    assert len(listed) == 4
    for (command, frame, lat, lon, alt), (seq, _cur, sent_frame, _cmd, lat0, lon0, alt0) in zip(
            listed, WAYPOINTS, strict=True):
        assert int(command) == 16
        # frame 0 home reads back as home; MAVProxy truncates coordinates to 1e-7°
        assert int(frame) == (0 if seq == 0 else sent_frame)
        assert abs(float(lat) - lat0) <= 1.01e-7 and abs(float(lon) - lon0) <= 1.01e-7
        assert float(alt) == pytest.approx(alt0, abs=0.01)
    assert len(rover.state.mission_items) == 4
