"""The whole job against a real ArduPilot Rover SITL (opt-in).

Set ``ARDUPILOT_SITL_BIN`` to an ``ardurover`` SITL binary (``./waf configure --board sitl &&
./waf rover`` in an ArduPilot checkout: ``build/sitl/bin/ardurover``), and optionally
``ARDUPILOT_SITL_DEFAULTS`` to parameter files (comma separated, e.g.
``Tools/autotest/default_params/rover.parm``). Without the binary these tests are skipped.

ArduPilot SITL listens on every interface; to keep it on loopback, preload a shim that
rewrites ``bind()`` to 127.0.0.1 (``LD_PRELOAD=bindlo.so``, a dozen lines of C around
``dlsym(RTLD_NEXT, "bind")``), or run the tests in a network namespace with loopback only.
Run them one at a time (``python -m pytest -p no:xdist -m ardupilot``): besides the free port
it is given for SERIAL0, every instance binds SERIAL1 and SERIAL2 on fixed ports (5762, 5763),
so two at once collide.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import pytest
from run_fixtures import closest_approach_m

from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.mission import (
    Frame,
    Mission,
    MissionItem,
    MissionType,
    first_difference,
    map_to_fence,
)
from rover_nfs.run import FieldRun, RunConfig
from rover_nfs.run.sequencer import ArmingRefused
from sitl.ardupilot import ARDUPILOT_BIN_ENV, ArduPilotConfig, ArduPilotSitl

BINARY = os.environ.get(ARDUPILOT_BIN_ENV)

pytestmark = [
    pytest.mark.ardupilot,
    pytest.mark.skipif(
        not BINARY,
        reason=f"set {ARDUPILOT_BIN_ENV} to an ArduPilot Rover SITL binary (ardurover) to run "
               "the whole job against real ArduPilot",
    ),
]


def _config(tmp_path: Path) -> ArduPilotConfig:
    map_ = load_example("paper")
    assert map_.origin is not None and map_.start is not None and BINARY
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    defaults = tuple(Path(p) for p in os.environ.get("ARDUPILOT_SITL_DEFAULTS", "").split(",")
                     if p)
    return ArduPilotConfig(binary=Path(BINARY), home=(float(lat), float(lon),
                                                      map_.origin.alt_m, 0.0),
                           port=0, speedup=5.0, defaults=defaults, workdir=tmp_path)


@pytest.mark.timeout(600)
def test_whole_job_against_ardupilot_sitl(tmp_path: Path) -> None:
    map_ = load_example("paper")
    with ArduPilotSitl(_config(tmp_path)) as sitl:
        link = connect(sitl.endpoint, timeout_s=60.0)
        with FieldRun(link, map_, clearance_m=1.0,
                      run_config=RunConfig(ready_timeout_s=180.0)) as run:
            run.plan()
            for report in run.upload():
                assert report.verified
            result = run.start()
            run.write_record(tmp_path / "record", result)
    assert result.outcome == "complete", result.reason
    track = [(p.x_m, p.y_m) for p in result.track]
    assert closest_approach_m(map_, track) >= 1.0


@pytest.mark.timeout(900)
def test_runs_again_and_again_on_one_ardupilot(tmp_path: Path) -> None:
    # ArduPilot leaves a finished mission armed in AUTO, reporting it complete: each new run
    # must leave AUTO, set its first item and enter AUTO again, or it waits for ever.
    map_ = load_example("paper")
    assert map_.start is not None and map_.goal is not None
    results = []
    with ArduPilotSitl(_config(tmp_path)) as sitl:
        link = connect(sitl.endpoint, timeout_s=60.0)
        with FieldRun(link, map_, clearance_m=1.0,
                      run_config=RunConfig(ready_timeout_s=180.0)) as run:
            for goal in (map_.goal, map_.start, map_.goal):
                run.plan(goal=goal)
                run.upload()
                results.append(run.start())
                track = [(p.x_m, p.y_m) for p in results[-1].track]
                assert closest_approach_m(map_, track) >= 1.0
                assert math.dist(track[-1], goal) <= 3.0  # it stands at this run's goal
    assert [r.outcome for r in results] == ["complete"] * 3, results


def _field_mission(n_items: int) -> Mission:
    map_ = load_example("paper")
    assert map_.origin is not None
    frame = LocalFrame(map_.origin)
    home = MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=map_.origin.lat_deg,
                       lon_deg=map_.origin.lon_deg, alt_m=map_.origin.alt_m)
    items = [home]
    for i in range(1, n_items):
        lat, lon = frame.to_latlon(2.0 * i, 1.0 * (i % 5))
        items.append(MissionItem.waypoint(float(lat), float(lon), 0.0, hold_s=float(i % 3)))
    return Mission(tuple(items), home_seq0=True)


@pytest.mark.timeout(600)
def test_run_on_a_freshly_booted_ardupilot(tmp_path: Path) -> None:
    # Right after boot ArduPilot refuses arming for a while ("Arm: Accels/Gyros inconsistent"
    # for about 24 s at speedup 1): the run, started at once with its default bounds, waits
    # for the vehicle instead of giving up after its arming attempts.
    map_ = load_example("paper")
    events: list[object] = []
    with ArduPilotSitl(replace(_config(tmp_path), speedup=1.0)) as sitl:
        link = connect(sitl.endpoint, timeout_s=60.0)
        with FieldRun(link, map_, clearance_m=1.0) as run:
            run.plan()
            for report in run.upload():
                assert report.verified
            result = run.start(on_event=events.append)
    refusals = [str(e) for e in events if isinstance(e, ArmingRefused)]
    assert result.outcome == "complete", (result.reason, refusals)


@pytest.mark.timeout(600)
def test_mavftp_upload_download_and_proof_against_ardupilot_sitl(tmp_path: Path) -> None:
    # Right after the port opens, as a field script would: ArduPilot's storage is not ready
    # for its first seconds, and the upload waits for it. Then: auto picks MAVFTP (ArduPilot
    # advertises it), the copy is proven by reading mission.dat back, and the mission
    # protocol reads the same mission; fences by MAVFTP too.
    notes: list[str] = []
    mission = _field_mission(60)
    map_ = load_example("paper")
    assert map_.origin is not None
    fence = map_to_fence(map_, clearance_m=1.0, frame=LocalFrame(map_.origin)).to_mission()
    with ArduPilotSitl(_config(tmp_path)) as sitl, connect(
            sitl.endpoint, timeout_s=60.0, notice=notes.append) as link:
        assert link.ftp_advertised
        report = link.upload(mission)
        assert (report.transfer, report.verified) == ("MAVFTP", True), notes
        by_ftp = link.download(transfer="ftp")
        by_protocol = link.download(transfer="mission")
        assert first_difference(mission, by_ftp) is None
        assert first_difference(mission, by_protocol) is None
        fence_report = link.upload(fence, transfer="ftp")
        assert (fence_report.transfer, fence_report.verified) == ("MAVFTP", True)
        assert first_difference(fence, link.download(MissionType.FENCE,
                                                     transfer="mission")) is None
        # And the other way: a mission-protocol upload read back by MAVFTP.
        other = _field_mission(12)
        assert link.upload(other, transfer="mission").transfer == "mission protocol"
        assert first_difference(other, link.download(transfer="ftp")) is None


def _vehicle_mode(endpoint: str, timeout_s: float = 10.0) -> int | None:
    """The custom mode in the vehicle's next heartbeat, read on a connection of its own."""
    from rover_nfs.link import open_connection
    from rover_nfs.link.loop import SYSTEM_CLOCK

    connection = open_connection(endpoint)
    try:
        deadline_s = SYSTEM_CLOCK() + timeout_s
        while SYSTEM_CLOCK() < deadline_s:
            message = connection.receive(deadline_s)
            if (message is not None and message.get_type() == "HEARTBEAT"
                    and message.autopilot == 3):
                return int(message.custom_mode)
        return None
    finally:
        connection.close()


@pytest.mark.timeout(600)
def test_sigterm_mid_drive_holds_ardupilot_and_exits_143(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys
    import time

    with ArduPilotSitl(_config(tmp_path)) as sitl:
        process = subprocess.Popen(
            [sys.executable, "-m", "rover_nfs.cli.main", "run", "example:field", "--connect",
             sitl.endpoint, "--timeout", "60", "--ready-timeout", "180",
             "--record", str(tmp_path / "rec")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"})
        lines: list[str] = []
        try:
            assert process.stdout is not None
            for line in process.stdout:
                lines.append(line)
                if "driving the mission" in line:
                    break
            time.sleep(2.0)  # some way along the route
            process.send_signal(signal.SIGTERM)
            out, err = process.communicate(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
        assert process.returncode == 143, "".join(lines) + out + err
        assert "terminated (SIGTERM); the rover is in HOLD" in out
        assert _vehicle_mode(sitl.endpoint) == 4  # HOLD, as the run said
