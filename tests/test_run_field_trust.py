"""A field run you can trust, over real sockets against the simulated rover: it ends, again and
again, through lost messages and stalls, and it checks where the rover stands.

Each test is a scenario a user met: a second run on the same vehicle that never ended, a run
that missed its end when the last "reached" was lost, a rover that stalled, a ``--start`` far
from the rover, a rover far from its map, a mission uploaded to a rover on another continent.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from memory_vehicle import LossyMemoryConnection, TestClock, ground_link
from run_fixtures import memory_rover_on_start, rover_on_start

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.run import FieldRun, RunConfig
from sitl import SimulatedRover, SitlConfig
from sitl.faults import FaultConfig

HOLD, AUTO = 4, 10
#: The simulated rover's speed-up where what is tested is what it does, not when: its drive is
#: the same at any speed-up (fixed simulated physics steps), only sooner over.
FAST = 100.0


def run_cli(*args: str) -> int:
    return main(["run", *args, "--quiet"])


@pytest.fixture(autouse=True)
def _records_in_a_temporary_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every run writes a record, refused ones too: those without --record go to runs/ in the
    working folder, here a temporary one."""
    monkeypatch.chdir(tmp_path)


def test_two_runs_in_a_row_on_one_vehicle_both_end(tmp_path: Path, capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_, speedup=FAST) as rover:
        url = rover.endpoints[0]
        first = run_cli("example:paper", "--connect", url, "--record", str(tmp_path / "1"))
        out1 = capsys.readouterr().out
        assert first == ExitCode.OK, out1
        assert rover.state.mode == AUTO and rover.state.mission_complete  # as ArduPilot: AUTO
        # Back to the start: the same vehicle, still armed in AUTO with a finished mission.
        second = run_cli("example:paper", "--connect", url, "--goal", "0,0",
                         "--record", str(tmp_path / "2"))
        out2 = capsys.readouterr().out
        assert second == ExitCode.OK, out2
        third = run_cli("example:paper", "--connect", url, "--record", str(tmp_path / "3"))
        out3 = capsys.readouterr().out
        assert third == ExitCode.OK, out3
        state = rover.state
    assert "done: goal reached" in out2 and "done: goal reached" in out3
    assert not state.collisions
    _t, x, y = state.track[-1]  # the map's frame: it ended at the map's goal, as run 3 asked
    goal = map_.goal
    assert goal is not None and abs(x - goal[0]) < 2.0 and abs(y - goal[1]) < 2.0


def test_a_run_after_an_interrupted_one_starts_from_the_first_item(tmp_path: Path) -> None:
    map_ = load_example("field")
    # Not FAST: the stop comes from this process's loop, and the rest of the drive after the
    # second waypoint must outlast a loaded machine's delays.
    with rover_on_start(map_, speedup=30.0) as rover:
        with FieldRun(connect(rover.endpoints[0]), map_, clearance_m=1.0) as run:
            run.plan()
            run.upload()
            stop_at: list[float] = []

            def interrupt() -> bool:
                # Stopped on a straight stretch, well clear of every obstacle (a rover stopped
                # in a cut corner must be driven clear before a route can start there).
                state = rover.state
                if not stop_at and state.mode == AUTO and len(state.reached) >= 2 and (
                        state.track and clear_of_obstacles_m(map_, state.track[-1]) > 4.0):
                    stop_at.append(time.monotonic())
                return bool(stop_at)

            first = run.start(stop_requested=interrupt)
            assert first.outcome == "stopped" and rover.state.mode == HOLD
            reached_before = len(rover.state.reached)
            run.plan()  # from where it stopped, to the same goal
            run.upload()
            second = run.start()
        reached = rover.state.reached[reached_before:]
    assert second.outcome == "complete", second
    route = run.mission_route
    assert route is not None
    # Every waypoint of the new mission, from its first: not resumed where the first run was.
    assert list(reached) == list(route.waypoint_seqs)


def clear_of_obstacles_m(map_, track_point) -> float:
    from shapely.geometry import Point

    _t, x, y = track_point
    return min(o.polygon.distance(Point(x, y)) for o in map_.obstacles)


@pytest.mark.parametrize("seed", [7, 8])
def test_lost_reached_messages_do_not_hide_the_end(seed: int) -> None:
    # The vehicle's MISSION_ITEM_REACHED and STATUSTEXT never reach the ground, and 30% of
    # everything else is lost both ways, at 10x speed: the run still ends, complete. In memory,
    # on the test clock (the link's time; the vehicle's runs ten times as fast), through
    # sitl's own fault model: each seed's losses are the same on every run.
    map_ = load_example("paper")
    faults = FaultConfig(loss=0.3, seed=seed, drop_types=frozenset({"MISSION_ITEM_REACHED",
                                                                    "STATUSTEXT"}))
    vehicle = memory_rover_on_start(map_)
    connection = LossyMemoryConnection(vehicle, TestClock(), up=faults, speedup=10.0)
    with FieldRun(ground_link(connection, timeout_s=20.0), map_, clearance_m=1.0,
                  run_config=RunConfig(link_timeout_s=8.0)) as run:
        run.plan()
        run.upload()
        started = connection.clock.now_s
        result = run.start()
        took_s = connection.clock.now_s - started
    assert vehicle.executor.complete
    route = run.mission_route
    assert route is not None  # every waypoint's "reached" was sent, and lost:
    assert connection.dropped_by_type["MISSION_ITEM_REACHED"] == route.waypoint_count
    assert result.outcome == "complete", result
    assert result.reached == []  # none of the vehicle's "reached" made it
    assert result.how is not None and "reached" not in result.how
    assert took_s < 60.0


def test_a_stalled_rover_is_held_and_the_run_ends_with_exit_11(tmp_path: Path, capsys) -> None:
    map_ = load_example("field")
    with rover_on_start(map_, speedup=20.0) as rover:
        blocked: list[float] = []

        def block_when_driving() -> None:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                state = rover.state
                if state.mode == AUTO and state.speed_m_s > 0.5:
                    rover.set_wheels_blocked(True)
                    blocked.append(time.monotonic())
                    return
                time.sleep(0.05)

        watcher = threading.Thread(target=block_when_driving, daemon=True)
        watcher.start()
        code = run_cli("example:field", "--connect", rover.endpoints[0], "--record",
                       str(tmp_path / "rec"), "--stall-timeout", "1")
        ended = time.monotonic()
        watcher.join(timeout=5)
        mode = rover.state.mode
    captured = capsys.readouterr()
    assert code == ExitCode.NO_PROGRESS, captured.out + captured.err
    assert mode == HOLD
    assert "no progress for 1 s" in captured.out
    assert blocked and ended - blocked[0] < 1.0 + 5.0  # stall bound plus HOLD and shutdown


def test_start_far_from_the_rover_is_refused_before_anything_moves(capsys) -> None:
    map_ = load_example("paper")  # the rover stands at its start (0, 0)
    with rover_on_start(map_) as rover:
        code = run_cli("example:paper", "--connect", rover.endpoints[0], "--start=-5,20")
        state = rover.state
    err = capsys.readouterr().err
    assert code == ExitCode.VEHICLE_POSITION, err
    assert "is 20.6 m from the vehicle" in err and "leave the start out" in err
    assert not state.armed and len(state.mission_items) <= 1  # nothing uploaded, not armed


def test_rover_inside_an_obstacle_is_refused_naming_it(capsys) -> None:
    map_ = load_example("paper")
    assert map_.origin is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(25.0, 0.0)  # inside obstacle-1
    rover = SimulatedRover(SitlConfig(listen=("tcp:127.0.0.1:0",),
                                      home=(float(lat), float(lon), 584.0, 0.0),
                                      speedup=20.0, ekf_delay_s=1.0))
    with rover:
        code = run_cli("example:paper", "--connect", rover.endpoints[0])
        armed = rover.state.armed
    err = capsys.readouterr().err
    assert code == ExitCode.VEHICLE_POSITION, err
    assert "inside obstacle 'obstacle-1'" in err and not armed


def test_rover_far_from_the_map_is_told_how_far_in_km(capsys) -> None:
    rover = SimulatedRover(SitlConfig(listen=("tcp:127.0.0.1:0",), home=(52.0, 5.0, 0.0, 0.0),
                                      speedup=20.0, ekf_delay_s=1.0))
    with rover:
        code = run_cli("example:paper", "--connect", rover.endpoints[0])
    err = capsys.readouterr().err
    assert code == ExitCode.VEHICLE_POSITION, err
    assert "16,6" in err and " km from the map's origin" in err  # Canberra from 52 N 5 E
    assert "Traceback" not in err


@pytest.fixture
def canberra_mission(tmp_path: Path) -> Path:
    out = tmp_path / "canberra.waypoints"
    assert main(["mission", "example:paper", "-o", str(out)]) == 0
    return out


def test_upload_of_a_mission_far_from_the_rover_is_refused_unless_forced(
        canberra_mission: Path, capsys) -> None:
    rover = SimulatedRover(SitlConfig(listen=("tcp:127.0.0.1:0",), home=(52.0, 5.0, 0.0, 0.0),
                                      speedup=20.0, ekf_delay_s=0.5))
    with rover:
        url = rover.endpoints[0]
        capsys.readouterr()
        refused = main(["upload", str(canberra_mission), "--connect", url, "--quiet"])
        refused_err = capsys.readouterr().err
        count_after_refusal = len(rover.state.mission_items)
        forced = main(["upload", str(canberra_mission), "--connect", url, "--quiet", "--force"])
        forced_err = capsys.readouterr().err
        count_after_force = len(rover.state.mission_items)
    assert refused == ExitCode.VEHICLE_POSITION, refused_err
    assert "km from the vehicle" in refused_err and "--force" in refused_err
    assert count_after_refusal <= 1
    assert forced == ExitCode.OK, forced_err
    assert "uploading anyway (--force)" in forced_err and count_after_force > 1


def test_upload_says_fence_maps_go_with_fence_map(canberra_mission: Path, capsys) -> None:
    code = main(["upload", str(canberra_mission), "--connect", "tcp:127.0.0.1:1", "--fence",
                 "example:paper"])
    err = capsys.readouterr().err
    assert code == ExitCode.USAGE and "--fence-map MAP" in err


def test_goal_where_the_rover_stands_drives_nothing(capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_) as rover:
        code = run_cli("example:paper", "--connect", rover.endpoints[0], "--goal", "0.3,0")
        state = rover.state
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert "already at the goal" in out and "nothing to drive" in out
    assert not state.armed and len(state.mission_items) <= 1


def test_a_rover_without_a_position_is_told_apart_from_a_silent_one(capsys) -> None:
    map_ = load_example("paper")
    with rover_on_start(map_, ekf_delay_s=600.0) as rover:  # GPS fix, but no EKF position
        code = run_cli("example:paper", "--connect", rover.endpoints[0], "--ready-timeout", "1")
        armed = rover.state.armed
    err = capsys.readouterr().err
    assert code == ExitCode.VEHICLE_POSITION, err
    assert "reported no position within 1 s (GPS: 3D fix" in err and not armed


@pytest.mark.parametrize("args, says", [
    (["--record", "/nonexistent-folder/rec"], "does not exist"),
    (["--start", "1,2", "--start-latlon", "-35.36,149.16"], "not allowed with argument"),
    (["--start-latlon", "149.16,-35.36"], "latitude must be within -90..90"),
    (["--stall-timeout", "0"], "--stall-timeout"),
    (["--start-tolerance", "-1"], "--start-tolerance"),
])
def test_run_option_mistakes_are_argument_errors(args, says, capsys) -> None:
    # Refused before any connection is tried (the port is closed).
    code = main(["run", "example:paper", "--connect", "tcp:127.0.0.1:1", *args])
    err = capsys.readouterr().err
    assert code == ExitCode.USAGE, err
    assert says in err and "Traceback" not in err
