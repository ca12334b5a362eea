"""End to end over loopback: map → plan → upload → arm → AUTO → goal, against the simulated
rover, which blends corners as ArduPilot Rover does."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from run_fixtures import CuttableRelay, closest_approach_m, rover_on_start
from shapely.geometry import LineString, Point

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import ErrorKind
from rover_nfs.examples import load_example
from rover_nfs.link import connect
from rover_nfs.run import FieldRun, RunConfig
from rover_nfs.run.corners import corner_allowance

CLEARANCE_M = 1.0
#: The simulated rover's speed-up where what is tested is what it does, not when: its drive is
#: the same at any speed-up (fixed simulated physics steps), only sooner over.
FAST = 100.0


# Each map and each way of cornering once (the field's 30 crates with the placed corners,
# whose track the model predicts; the paper's scene with the corners planned wide).
@pytest.mark.parametrize(("name", "corners"), [("field", "placed"), ("paper", "wide")])
def test_rover_reaches_the_goal_keeping_the_clearance_at_corners(name: str, corners: str,
                                                                 tmp_path: Path) -> None:
    map_ = load_example(name)
    with rover_on_start(map_, speedup=FAST) as rover, FieldRun(
            connect(rover.endpoints[0]), map_, clearance_m=CLEARANCE_M, corners=corners) as run:
        route = run.plan()
        # placed: + the margin, each corner pushed out for the cut; wide: + WP_RADIUS.
        extra_m = 0.2 if corners == "placed" else 1.0
        assert run.planning_clearance_m == pytest.approx(CLEARANCE_M + extra_m)
        assert run.driving_plan is not None and run.driving_plan.how == corners
        run.upload()
        result = run.start()
        paths = run.write_record(tmp_path / name, result)
        state = rover.state
    assert result.outcome == "complete", result.reason
    assert state.mission_complete
    assert not state.collisions, state.collisions
    # The simulated rover's own track, in the map's frame: the truth, independent of telemetry.
    track = [(x, y) for _t, x, y in state.track]
    assert len(track) > 50
    approach_m = closest_approach_m(map_, track)
    assert approach_m >= CLEARANCE_M, f"driven {approach_m:.3f} m from an obstacle"
    # It really cut the corners: it passed well inside at least one planned corner.
    assert max(min(((x - cx) ** 2 + (y - cy) ** 2) ** 0.5 for x, y in track)
               for cx, cy in route.points[1:-1]) > 0.3
    # ... as the model of Rover's driving says it does (the simulated rover blends each
    # corner so): never more than a quarter metre off the predicted track.
    predicted = LineString(run.driving_plan.prediction.track_xy())
    assert max(predicted.distance(Point(p)) for p in track) < 0.25
    for kind in ("plan", "mission", "track_csv", "picture", "summary"):
        assert paths[kind].exists()


def test_without_the_corner_allowance_the_cut_corners_come_too_close() -> None:
    # The same run planned with the bare clearance: the corners the rover cuts break it. This is
    # what the allowance is for, and shows the simulated rover cuts corners as Rover does.
    map_ = load_example("paper")
    with rover_on_start(map_, wp_radius_m=2.0, speedup=FAST) as rover, FieldRun(
            connect(rover.endpoints[0]), map_, clearance_m=CLEARANCE_M, corners="wide") as run:
        run.allowance = corner_allowance(0.0)
        run.plan()
        run.upload()
        result = run.start()
        track = [(x, y) for _t, x, y in rover.state.track]
    assert result.outcome == "complete"
    assert closest_approach_m(map_, track) < CLEARANCE_M - 0.2


def test_run_waits_for_the_ekf_before_arming_and_auto() -> None:
    map_ = load_example("paper")
    with rover_on_start(map_, ekf_delay_s=20.0, speedup=FAST) as rover, FieldRun(
            connect(rover.endpoints[0]), map_, clearance_m=CLEARANCE_M) as run:
        run.plan(start=map_.start)  # planning does not need the EKF; arming and AUTO do
        run.upload()
        result = run.start()
        texts = [text for _t, text in rover.state.statustexts]
    assert result.outcome == "complete", result.reason
    # It never tried AUTO too early: the refusal ArduPilot gives was never provoked.
    assert not any("Flight mode change failed" in t for t in texts)
    assert any("EKF3 IMU0 is using GPS" in t for t in texts)


def _wait(predicate, timeout_s: float = 30.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_ctrl_c_holds_the_rover_and_exits_130(tmp_path: Path) -> None:
    map_ = load_example("field")
    with rover_on_start(map_, speedup=20.0) as rover:
        process = subprocess.Popen(
            [sys.executable, "-m", "rover_nfs.cli.main", "run", "example:field", "--connect",
             rover.endpoints[0], "--record", str(tmp_path / "rec")],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        try:
            _wait(lambda: rover.state.mode == 10 and rover.state.speed_m_s > 0.5, 60,
                  "the rover to drive in AUTO")
            process.send_signal(signal.SIGINT)
            out, err = process.communicate(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
                process.communicate()
        assert rover.state.mode == 4  # HOLD
    assert process.returncode == ExitCode.INTERRUPTED, err
    assert "stopped: interrupted (Ctrl-C); the rover is in HOLD" in out
    assert "Traceback" not in err
    assert (tmp_path / "rec" / "track.csv").exists()


def test_lost_link_holds_the_rover_when_it_returns_and_exits_5() -> None:
    map_ = load_example("field")
    with rover_on_start(map_, speedup=10.0) as rover:
        relay = CuttableRelay(int(rover.endpoints[0].rsplit(":", 1)[1]))
        try:
            config = RunConfig(link_timeout_s=1.5, stop_timeout_s=20.0)
            with FieldRun(connect(relay.url), map_, clearance_m=CLEARANCE_M,
                          run_config=config) as run:
                run.plan()
                run.upload()
                cut_at: list[float] = []

                def outage(sequencer) -> None:
                    driving = sequencer.driving_since_s
                    if driving is not None and not cut_at and time.monotonic() - driving > 0.5:
                        cut_at.append(time.monotonic())
                        relay.cut.set()
                    # Longer than the link timeout: lost, HOLD repeated into the silence.
                    if cut_at and time.monotonic() - cut_at[0] > 2.5:
                        relay.cut.clear()  # back in range: the HOLD being repeated gets through

                result = run.start(on_tick=outage)
        finally:
            relay.close()
        assert rover.state.mode == 4
    assert result.outcome == "failed" and result.kind is ErrorKind.LINK
    assert "link lost" in (result.reason or "") and result.holding


def test_rover_nfs_run_cli_reaches_the_goal(tmp_path: Path, capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_, speedup=FAST) as rover:
        code = main(["run", "example:paper", "--connect", rover.endpoints[0], "--record",
                     str(tmp_path / "rec"), "--quiet"])
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "planned with 1.2 m = clearance 1 m + 0.2 m (a 0.2 m margin, corners placed)" in out
    assert "expected driving time 58.1 s (corners placed: 2 pushed, 0 merged" in out
    assert "done: goal reached, 4 waypoints in" in out and "(expected 58.1 s)" in out


def test_run_against_nothing_is_a_link_error(capsys) -> None:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    code = main(["run", "example:paper", "--connect", f"tcp:127.0.0.1:{port}", "--timeout", "1"])
    assert code == ExitCode.LINK_ERROR
    assert "127.0.0.1" in capsys.readouterr().err


def test_demo_runs_both_maps(tmp_path: Path, capsys) -> None:
    code = main(["demo", "--out", str(tmp_path), "--speedup", "100", "--quiet"])
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert out.count("collision monitor: no contact with any obstacle") == 2
    for name in ("paper", "field"):
        assert (tmp_path / name / "route.png").exists()


def test_fence_breach_during_the_run_is_reported_with_its_own_code() -> None:
    # Planned without the corner allowance, the cut corner enters the fence around obstacle 1;
    # the simulated rover's fence action (RTL) takes over and the run says why it ended. (RTL's
    # line home crosses an obstacle from parts of this route, which the run refuses: force.)
    map_ = load_example("paper")
    with rover_on_start(map_, wp_radius_m=2.0, speedup=FAST) as rover, FieldRun(
            connect(rover.endpoints[0]), map_, clearance_m=CLEARANCE_M, fence=True,
            force=True, corners="wide") as run:
        run.allowance = corner_allowance(0.0)
        run.plan()
        run.upload()
        result = run.start()
        mode = rover.state.mode_name
    assert result.outcome == "failed" and result.kind is ErrorKind.FENCE_BREACH
    assert "fence breach" in (result.reason or "")
    assert mode == "RTL"  # the vehicle's own fence action was left to act


def test_vehicle_switching_to_hold_by_itself_ends_the_run_with_the_fault_code() -> None:
    # A second ground station (on the rover's second port) puts it in HOLD mid-mission: to this
    # run, the vehicle left AUTO by itself.
    from rover_nfs.link import open_connection
    from rover_nfs.protocol.commands import RoverMode, set_mode_command

    map_ = load_example("field")
    with rover_on_start(map_, speedup=20.0, listen=("tcp:127.0.0.1:0", "tcp:127.0.0.1:0")) as rover:
        other = open_connection(rover.endpoints[1])
        try:
            with FieldRun(connect(rover.endpoints[0]), map_, clearance_m=CLEARANCE_M) as run:
                run.plan()
                run.upload()
                sent: list[float] = []

                def other_gcs(sequencer) -> None:
                    driving = sequencer.driving_since_s
                    if driving is not None and not sent and time.monotonic() - driving > 0.5:
                        other.send(set_mode_command((1, 1), RoverMode.HOLD))
                        sent.append(time.monotonic())

                result = run.start(on_tick=other_gcs)
        finally:
            other.close()
        assert rover.state.mode == RoverMode.HOLD
    assert result.outcome == "failed" and result.kind is ErrorKind.VEHICLE_FAULT
    assert result.reason == "the vehicle left AUTO by itself: now HOLD"
