"""Whole runs over a serial link: ``rover-nfs run example:field --connect PTY,57600`` on the
simulated rover through a pseudo-terminal paced like a 57600-baud radio, the same with 20 %
loss, and the radio unplugged mid-run and plugged in again (under its name, and under another).

The rover runs at 8x: its telemetry (about 550 bytes a simulated second while driving) then
fills about 75 % of what 57600 baud carries, as a real rover's at 1x fills a tenth of it.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from run_fixtures import rover_on_start
from serial_fixtures import FakePorts

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import ErrorKind
from rover_nfs.examples import load_example
from rover_nfs.link import connect
from rover_nfs.link.connection import SerialConnection
from rover_nfs.run import FieldRun, RunConfig
from sitl import FaultConfig, SimulatedRover

pytestmark = [pytest.mark.skipif(os.name != "posix", reason="pseudo-terminals are POSIX"),
              pytest.mark.slow]

SPEEDUP = 8.0
#: Faster than the default 2 m/s, so that a run takes seconds (the rover warns it may swing
#: wide at corners; the clearance is the e2e tests' business).
SPEED = "6"


def _when(rover: SimulatedRover, condition: Callable[[], bool], action: Callable[[], None],
          timeout_s: float = 60.0) -> threading.Thread:
    """Do ``action`` once ``condition()`` holds (polled from a thread, on wall time)."""

    def watch() -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if condition():
                action()
                return
            time.sleep(0.05)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def _driving(rover: SimulatedRover) -> Callable[[], bool]:
    return lambda: rover.state.mode == 10 and rover.state.speed_m_s > 1.0


def test_rover_nfs_run_reaches_the_goal_over_a_57600_baud_pty(tmp_path: Path, capsys) -> None:
    map_ = load_example("field")
    with rover_on_start(map_, speedup=SPEEDUP, listen=("pty:57600",)) as rover:
        url = rover.endpoints[0]
        assert url.startswith("/dev/") and url.endswith(",57600")
        code = main(["run", "example:field", "--connect", url, "--speed", SPEED,
                     "--record", str(tmp_path / "rec"), "--quiet"])
        state = rover.state
    captured = capsys.readouterr()
    assert code == ExitCode.OK, captured.out + captured.err
    assert f"vehicle: ArduPilot GROUND_ROVER, system 1 component 1 on {url}" in captured.out
    assert "done: goal reached, 8 waypoints in" in captured.out
    assert "note: radio: RSSI" in captured.err
    assert state.mission_complete and not state.collisions


def test_a_run_over_a_57600_baud_pty_losing_20_percent_reaches_the_goal() -> None:
    map_ = load_example("field")
    faults = FaultConfig(loss=0.2, seed=3)
    with rover_on_start(map_, speedup=SPEEDUP, listen=("pty:57600",), faults=faults) as rover:
        with FieldRun(connect(rover.endpoints[0], timeout_s=10), map_, clearance_m=1.0,
                      speed_m_s=float(SPEED)) as run:
            run.plan()
            reports = run.upload()
            result = run.start()
            connection = run.link.connection
        state = rover.state
    assert result.outcome == "complete", result.reason
    assert all(report.verified for report in reports)
    assert state.mission_complete
    assert isinstance(connection, SerialConnection) and connection.radio is not None
    assert connection.radio.rxerrors > 0  # the loss shows in the radio's own counts


def test_radio_unplugged_mid_run_and_back_holds_the_rover_and_exits_5(tmp_path: Path,
                                                                       capsys) -> None:
    map_ = load_example("field")
    link_name = tmp_path / "ttyUSB0"  # as udev's /dev/serial/by-id names the radio
    with rover_on_start(map_, speedup=SPEEDUP, listen=(f"pty:57600:{link_name}",)) as rover:
        def outage() -> None:
            rover.unplug()
            time.sleep(2.5)  # longer than the link timeout: the run sees a lost link
            rover.replug()

        watcher = _when(rover, _driving(rover), outage)
        code = main(["run", "example:field", "--connect", f"{link_name},57600", "--speed",
                     SPEED, "--link-timeout", "1.5", "--record", str(tmp_path / "rec")])
        watcher.join(timeout=10)
        mode = rover.state.mode_name
    captured = capsys.readouterr()
    assert code == ExitCode.LINK_ERROR, captured.out + captured.err
    assert mode == "HOLD"  # the HOLD sent while the radio was gone got through once it was back
    assert f"note: link lost: {link_name}: it disconnected (unplugged?)" in captured.err
    # What the vehicle does meanwhile, read from it before the run (the simulated rover's GCS
    # failsafe is off, as ArduPilot's default).
    assert ("meanwhile: the vehicle's GCS failsafe is off (FS_GCS_ENABLE 0)"
            in captured.err), captured.err
    assert f"note: link back: {link_name} reopened after" in captured.err
    assert "link lost" in captured.out and "Traceback" not in captured.err


def test_radio_back_under_another_name_mid_run_is_found_and_holds_the_rover(
        tmp_path: Path, monkeypatch) -> None:
    map_ = load_example("field")
    ports = FakePorts(monkeypatch)
    first, second = str(tmp_path / "ttyUSB0"), str(tmp_path / "ttyUSB1")
    ports.ports = [ports.radio(first)]
    with rover_on_start(map_, speedup=SPEEDUP, listen=(f"pty:57600:{first}",)) as rover:
        def outage() -> None:
            rover.unplug()
            ports.ports = []
            time.sleep(2.0)
            rover.replug(link=second)
            ports.ports = [ports.radio(second)]

        watcher = _when(rover, _driving(rover), outage)
        config = RunConfig(link_timeout_s=1.5, stop_timeout_s=20.0)
        with FieldRun(connect(f"{first},57600"), map_, clearance_m=1.0,
                      speed_m_s=float(SPEED), run_config=config) as run:
            run.plan()
            run.upload()
            result = run.start()
            connection = run.link.connection
        watcher.join(timeout=10)
        mode = rover.state.mode_name
    assert result.outcome == "failed" and result.kind is ErrorKind.LINK and result.holding
    assert mode == "HOLD"
    assert isinstance(connection, SerialConnection)
    assert connection.device == second and connection.outages[0].device == second
