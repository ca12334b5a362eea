"""The run record (``rover_nfs.run.record``): opened before anything moves, never over another
run's, complete after a run, and written whatever ended it, part by part.

The runs are on the simulated rover in memory, on a test clock (simulated minutes in wall
milliseconds), through the same ``execute()`` that ``rover-nfs run`` and ``demo`` use.
"""

from __future__ import annotations

import argparse
import csv
import errno
import hashlib
import json
import socket
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

import gpxpy
import pytest
from fastkml import kml
from memory_vehicle import MemoryConnection, TestClock, ground_link, memory_vehicle
from pymavlink import mavutil

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.cli.run_cmd import execute
from rover_nfs.errors import ErrorKind, InputError, LinkError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.io import load_map
from rover_nfs.maps.model import Map
from rover_nfs.run import FieldRun, RunConfig, RunResult
from rover_nfs.run.record import RunRecord
from rover_nfs.run.record import run_record as run_record_module

#: The record's wall clock: a fixed epoch plus the test clock (2027-01-15T08:00:00Z).
EPOCH_S = 1_800_000_000.0
ARGS = argparse.Namespace(wp_radius=None, quiet=True, force=False, keep_params=False,
                          fence_action="keep", failsafe_action="keep")


def _paper_file(tmp_path: Path) -> Path:
    path = tmp_path / "paper.json"
    path.write_bytes(resources.files("rover_nfs.examples")
                     .joinpath("paper-two-obstacles.json").read_bytes())
    return path


def _memory_run(map_: Map, connection_type: type[MemoryConnection] = MemoryConnection,
                **options: Any) -> tuple[FieldRun, TestClock, Any]:
    """A FieldRun on the simulated rover in memory, standing on the map's start."""
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    clock = TestClock()
    vehicle = memory_vehicle(home=(float(lat), float(lon), map_.origin.alt_m),
                             params={"WP_RADIUS": 1.0})
    link = ground_link(connection_type(vehicle, clock))
    run = FieldRun(link, map_, clearance_m=1.0, run_config=RunConfig(ready_timeout_s=60),
                   **options)
    return run, clock, vehicle


def _record(directory: Path, clock: TestClock) -> RunRecord:
    return RunRecord.create(directory, wall_clock=lambda: EPOCH_S + clock.now_s)


def _summary(directory: Path) -> dict[str, Any]:
    return json.loads((directory / "summary.json").read_text(encoding="utf-8"))


def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


# -- the folder ---------------------------------------------------------------------------------

def test_an_existing_record_folder_is_refused_before_connecting(tmp_path: Path, capsys) -> None:
    folder = tmp_path / "rec"
    folder.mkdir()
    (folder / "summary.json").write_text("{\"an\": \"earlier run\"}\n")
    # Nothing listens on the port: had it tried to connect, this would be exit 5.
    code = main(["run", "example:paper", "--connect", f"tcp:127.0.0.1:{_closed_port()}",
                 "--record", str(folder)])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT, err
    assert str(folder) in err and "not empty" in err and "--record DIR" in err
    assert "Traceback" not in err
    assert [p.name for p in folder.iterdir()] == ["summary.json"]  # untouched
    assert (folder / "summary.json").read_text() == "{\"an\": \"earlier run\"}\n"


def test_an_empty_record_folder_is_taken(tmp_path: Path) -> None:
    (tmp_path / "rec").mkdir()
    assert RunRecord.create(tmp_path / "rec").directory == tmp_path / "rec"


def test_the_default_folder_gets_a_suffix_instead_of_replacing_a_record(tmp_path: Path) -> None:
    def fixed() -> float:
        return EPOCH_S

    stamp = datetime.fromtimestamp(EPOCH_S).strftime("%Y%m%d-%H%M%S")
    folders = [RunRecord.create_new(tmp_path / "runs", wall_clock=fixed).directory
               for _ in range(3)]
    assert [f.name for f in folders] == [stamp, f"{stamp}-2", f"{stamp}-3"]
    assert all(f.is_dir() for f in folders)


def test_a_run_that_never_connects_leaves_no_record_folder(tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch,
                                                           capsys) -> None:
    monkeypatch.chdir(tmp_path)
    code = main(["run", "example:paper", "--connect", f"tcp:127.0.0.1:{_closed_port()}",
                 "--timeout", "1"])
    assert code == ExitCode.LINK_ERROR, capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # not even runs/


def test_the_demo_replaces_only_its_own_record(tmp_path: Path) -> None:
    folder = tmp_path / "paper"
    folder.mkdir()
    for name in ("summary.json", "track.gpx", "notes.txt"):
        (folder / name).write_text("old\n")
    with pytest.raises(InputError, match="not empty"):
        RunRecord.create(folder)
    RunRecord.create(folder, overwrite=True)
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt"]  # not a record's file


# -- a complete run -----------------------------------------------------------------------------

def test_a_complete_run_has_every_file_and_summary_field(tmp_path: Path) -> None:
    map_file = _paper_file(tmp_path)
    map_ = load_map(map_file)
    run, clock, _vehicle = _memory_run(map_, fence=True)
    folder = tmp_path / "rec"
    record = _record(folder, clock)
    record.save_map(map_, map_file)
    started_s = clock.now_s
    with run:
        record.attach(run)
        # FENCE_ACTION 1 would drive straight home through the paper's obstacles: HOLD instead.
        args = argparse.Namespace(**{**vars(ARGS), "fence_action": "hold"})
        code = execute(run, args, record=record, start=None, goal=None)
    assert code == ExitCode.OK
    assert run.route is not None
    files = {p.name for p in folder.iterdir()}
    assert files == {"summary.json", "map-source.json", "map.json", "plan.json",
                     "mission.waypoints", "mission.plan", "mission.geojson", "telemetry.tlog",
                     "track.csv", "track.json", "track.gpx", "track.kml", "route.png"}
    summary = _summary(folder)
    assert summary["record_errors"] == []
    assert summary["map"] == {"path": str(map_file), "name": map_.name, "copy": "map-source.json",
                              "sha256": hashlib.sha256(map_file.read_bytes()).hexdigest()}
    assert (folder / "map-source.json").read_bytes() == map_file.read_bytes()
    assert load_map(folder / "map.json").obstacles == map_.obstacles
    started = datetime.fromisoformat(summary["started_utc"])
    assert summary["started_utc"].endswith("Z") and started.tzinfo == UTC
    assert started.timestamp() == pytest.approx(EPOCH_S + started_s, abs=1e-3)
    assert summary["outcome"] == "complete" and summary["partial"] is False
    assert summary["exit_code"] == 0 and summary["kind"] is None and summary["error"] is None
    frame = LocalFrame(map_.origin)  # type: ignore[arg-type]
    goal = summary["goals"][0]["goal"]
    assert (goal["x_m"], goal["y_m"]) == pytest.approx(run.route.points[-1])
    assert (goal["lat_deg"], goal["lon_deg"]) == pytest.approx(
        tuple(float(v) for v in frame.to_latlon(*run.route.points[-1])), abs=1e-8)
    assert (summary["start"]["x_m"], summary["start"]["y_m"]) == pytest.approx(
        run.route.points[0])
    # Distance driven: the sum along the streamed track, within a few % of the route (the
    # rover cuts its corners by up to WP_RADIUS).
    assert summary["driven_length_m"] == pytest.approx(run.route.length_m, rel=0.03)
    assert summary["driving_s"] > 30.0  # 111 m at 2 m/s, in simulated seconds
    # The goal is seen on the position stream (within WP_RADIUS) or on the vehicle's word,
    # whichever comes first, the end on the vehicle's word: a position report apart.
    assert summary["goals"][0]["reached_s"] == pytest.approx(summary["driving_s"], abs=0.1)
    # What the model of Rover's driving expected, beside it.
    assert summary["expected_driving_s"] == pytest.approx(run.driving_plan.time_s)
    assert summary["corners"]["corners"] == "placed"
    assert summary["reached_waypoints"] == [1, 2, 3, 4]
    assert summary["vehicle_params"]["WP_RADIUS"] == 1.0
    assert summary["fence"] is True
    assert [u["type"] for u in summary["uploads"]] == ["mission", "fence"]
    assert summary["versions"]["rover_nfs"] and summary["versions"]["pymavlink"]
    # The streamed track and its files agree.
    with (folder / "track.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == summary["track_points"] > 50
    gpx = gpxpy.parse((folder / "track.gpx").read_text())
    assert len(gpx.tracks[0].segments[0].points) == len(rows)
    assert len(gpx.routes[0].points) == len(run.route.points)
    assert [w.name for w in gpx.waypoints] == ["start", "goal"]
    placemarks = kml.KML.parse(folder / "track.kml").features[0].features  # type: ignore[union-attr]
    assert [p.name for p in placemarks] == ["driven track", "planned route", "start", "goal"]
    # The fence uploaded: the boundary and each obstacle, in QGroundControl's plan.
    plan = json.loads((folder / "mission.plan").read_text())
    assert len(plan["geoFence"]["polygons"]) == 1 + len(map_.obstacles)
    # The telemetry log holds the whole run, the vehicle's reports and our commands.
    log = mavutil.mavlink_connection(str(folder / "telemetry.tlog"))
    types = set()
    while (message := log.recv_match()) is not None:
        types.add(message.get_type())
    log.close()
    assert {"MISSION_ITEM_REACHED", "COMMAND_LONG", "GLOBAL_POSITION_INT"} <= types
    assert summary["telemetry"]["messages"] > 100


# -- other ends ---------------------------------------------------------------------------------

def test_a_stopped_run_records_its_driving_time_and_is_partial_and_streams_its_track(
        tmp_path: Path) -> None:
    map_ = load_map(_paper_file(tmp_path))
    run, clock, _vehicle = _memory_run(map_)
    stop_after_s = 10.0
    with run:
        record = run.open_record(tmp_path / "rec")
        run.plan()
        run.upload()
        driving: list[float] = []
        on_disk_mid_run: list[tuple[int, int]] = []

        def watch(sequencer: Any) -> None:
            if sequencer.driving_since_s is not None and not driving:
                driving.append(sequencer.driving_since_s)
            if driving and clock.now_s - driving[0] > 5.0 and not on_disk_mid_run:
                # What a killed process would leave: the track and the log so far, on disk.
                rows = (tmp_path / "rec" / "track.csv").read_text().count("\n") - 1
                on_disk_mid_run.append((rows, (tmp_path / "rec" / "telemetry.tlog").stat()
                                        .st_size))

        result = run.start(on_tick=watch,
                           stop_requested=lambda: bool(driving)
                           and clock.now_s - driving[0] > stop_after_s)
        paths = run.write_record(tmp_path / "rec", result)
    assert result.outcome == "stopped"
    assert result.driving_s is not None and result.driving_s > stop_after_s
    (rows, tlog_bytes), = on_disk_mid_run
    assert rows > 10 and tlog_bytes > 1000
    summary = _summary(tmp_path / "rec")
    assert paths["summary"] == tmp_path / "rec" / "summary.json" and record.finished
    assert summary["partial"] is True and summary["outcome"] == "stopped"
    assert summary["kind"] == ErrorKind.INTERRUPTED.value
    assert summary["driving_s"] == pytest.approx(result.driving_s)
    assert summary["goals"][0]["reached_s"] is None
    assert summary["driven_length_m"] > 15.0  # 10 s at up to 2 m/s
    assert (tmp_path / "rec" / "telemetry.tlog").stat().st_size > 0


class _LinkDropsWhileDriving(MemoryConnection):
    """The simulated rover's link, failing with ``error`` 5 s into AUTO."""

    error: BaseException = LinkError("receiving on memory:vehicle failed: the other end "
                                      "closed the connection")

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.auto_since_s: float | None = None
        self.closed = False

    def close(self) -> None:
        self.closed = True

    def send(self, message: Any) -> None:
        self._check_open()
        super().send(message)

    def _check_open(self) -> None:
        if self.closed:  # as MavConnection does
            raise LinkError(f"the connection to {self.url} is closed")

    def receive(self, until_s: float) -> Any:
        self._check_open()
        if self.vehicle.mode == 10 and self.auto_since_s is None:
            self.auto_since_s = self.clock.now_s
        if self.auto_since_s is not None and self.clock.now_s - self.auto_since_s > 5.0:
            raise self.error
        return super().receive(until_s)


def test_a_link_that_closes_mid_drive_leaves_a_partial_record(tmp_path: Path) -> None:
    run, clock, _vehicle = _memory_run(load_map(_paper_file(tmp_path)), _LinkDropsWhileDriving)
    folder = tmp_path / "rec"
    record = _record(folder, clock)
    with run:
        record.attach(run)
        code = execute(run, ARGS, record=record, start=None, goal=None)
    assert code == ExitCode.LINK_ERROR
    summary = _summary(folder)
    assert summary["partial"] is True and summary["outcome"] == "failed"
    assert summary["kind"] == "link" and summary["exit_code"] == ExitCode.LINK_ERROR
    assert "the other end closed the connection" in summary["reason"]
    assert summary["driving_s"] == pytest.approx(5.0, abs=0.5)  # AUTO to the link's end
    _assert_track_streamed(folder, summary)


def _assert_track_streamed(folder: Path, summary: dict[str, Any]) -> None:
    assert summary["track_points"] > 10  # streamed while it drove
    assert summary["driven_length_m"] > 3.0
    assert (folder / "plan.json").exists() and (folder / "mission.waypoints").exists()
    assert (folder / "route.png").exists() and (folder / "track.gpx").exists()
    with (folder / "track.csv").open(newline="") as handle:
        assert len(list(csv.DictReader(handle))) == summary["track_points"]


@pytest.mark.parametrize(("error", "outcome", "kind", "exit_code"), [
    # Any exception out of the link, as a bug or an OS error would raise it.
    (BrokenPipeError(errno.EPIPE, "Broken pipe"), "failed", None, None),
    # Ctrl-C, and Ctrl-C again while the rover is being stopped: the run gives up at once.
    (KeyboardInterrupt(), "stopped", "interrupted", ExitCode.INTERRUPTED),
], ids=["BrokenPipeError", "KeyboardInterrupt"])
def test_a_run_that_raises_still_writes_its_record(tmp_path: Path, error: BaseException,
                                                   outcome: str, kind: str | None,
                                                   exit_code: int | None) -> None:
    connection_type = type("Dropping", (_LinkDropsWhileDriving,), {"error": error})
    run, clock, _vehicle = _memory_run(load_map(_paper_file(tmp_path)), connection_type)
    folder = tmp_path / "rec"
    record = _record(folder, clock)
    with run, pytest.raises(type(error)):
        record.attach(run)
        execute(run, ARGS, record=record, start=None, goal=None)
    summary = _summary(folder)
    assert summary["partial"] is True and summary["outcome"] == outcome
    assert summary["kind"] == kind and summary["exit_code"] == exit_code
    assert summary["error"].startswith(type(error).__name__) and str(error) in summary["error"]
    _assert_track_streamed(folder, summary)


def test_a_part_that_fails_is_reported_and_the_others_are_written(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rover_nfs.plotting

    def broken_picture(*_args: Any, **_kwargs: Any) -> None:
        raise RuntimeError("matplotlib cannot draw this")

    def full_disk(*_args: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", "track.gpx")

    monkeypatch.setattr(rover_nfs.plotting, "plot_route", broken_picture)
    monkeypatch.setattr(run_record_module, "write_gpx", full_disk)
    run, _clock, _vehicle = _memory_run(load_map(_paper_file(tmp_path)))
    with run:
        run.plan()
        paths = run.write_record(tmp_path / "rec",
                                 RunResult("failed", ErrorKind.LINK, "link lost", None))
    summary = _summary(tmp_path / "rec")
    assert summary["record_errors"] == [
        "gpx: No space left on device (track.gpx)",
        "picture: RuntimeError: matplotlib cannot draw this"]
    assert "picture" not in paths and "gpx" not in paths
    for part in ("plan", "mission", "track_csv", "kml", "map", "summary"):
        assert paths[part].exists(), part


def test_the_cli_warns_of_a_part_it_could_not_write(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    capsys) -> None:
    import rover_nfs.plotting

    def broken_picture(*_args: Any, **_kwargs: Any) -> None:
        raise RuntimeError("matplotlib cannot draw this")

    monkeypatch.setattr(rover_nfs.plotting, "plot_route", broken_picture)
    map_ = load_map(_paper_file(tmp_path))
    run, clock, _vehicle = _memory_run(map_)
    record = _record(tmp_path / "rec", clock)
    with run:
        record.attach(run)
        code = execute(run, ARGS, record=record, start=None, goal=None)
    captured = capsys.readouterr()
    assert code == ExitCode.OK
    assert "warning: run record: picture: RuntimeError: matplotlib cannot draw this" in \
        captured.err
    assert f"record: {tmp_path / 'rec'}" in captured.out


def test_write_record_refuses_an_existing_folder_unless_told(tmp_path: Path) -> None:
    run, _clock, _vehicle = _memory_run(load_map(_paper_file(tmp_path)))
    result = RunResult("failed", ErrorKind.LINK, "link lost", None)
    with run:
        run.plan()
        run.write_record(tmp_path / "rec", result)
        with pytest.raises(InputError, match="not empty"):
            run.write_record(tmp_path / "rec", result)
        paths = run.write_record(tmp_path / "rec", result, overwrite=True)
    assert paths["summary"].exists()


def test_a_field_run_block_that_raises_finishes_its_open_record(tmp_path: Path) -> None:
    # The Python API: a record opened with open_record() is finished by leaving the block,
    # after the rover has been put in HOLD, and says so.
    run, clock, vehicle = _memory_run(load_map(_paper_file(tmp_path)))

    def broken_callback(sequencer: Any) -> None:
        since_s = sequencer.driving_since_s
        if since_s is not None and clock.now_s - since_s > 5.0:
            raise RuntimeError("a bug in the script's callback")

    with pytest.raises(RuntimeError), run:
        run.open_record(tmp_path / "rec", map_source=_paper_file(tmp_path))
        run.plan()
        run.upload()
        run.start(on_tick=broken_callback)
    assert vehicle.mode == 4  # HOLD
    summary = _summary(tmp_path / "rec")
    assert summary["partial"] is True and summary["outcome"] == "failed"
    assert summary["error"] == "RuntimeError: a bug in the script's callback"
    assert summary["hold_on_exit"] == "the vehicle is in HOLD (confirmed by its heartbeat)"
    assert summary["map"]["sha256"] == hashlib.sha256(
        _paper_file(tmp_path).read_bytes()).hexdigest()
    assert summary["track_points"] > 10 and (tmp_path / "rec" / "route.png").exists()
    # The HOLD on the way out is in the telemetry log too.
    log = mavutil.mavlink_connection(str(tmp_path / "rec" / "telemetry.tlog"))
    commands = []
    while (message := log.recv_match(type="COMMAND_LONG")) is not None:
        commands.append((message.command, message.param2))
    log.close()
    assert commands[-1] == (176, 4)  # MAV_CMD_DO_SET_MODE, HOLD


def test_a_disk_that_fills_mid_run_stops_the_files_not_the_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from rover_nfs.run.record.track import TrackCsv

    written: list[Any] = []
    append = TrackCsv.append

    def filling(self: TrackCsv, point: Any) -> None:
        if len(written) >= 20:
            raise OSError(errno.ENOSPC, "No space left on device")
        written.append(point)
        append(self, point)

    monkeypatch.setattr(TrackCsv, "append", filling)
    run, clock, _vehicle = _memory_run(load_map(_paper_file(tmp_path)))
    record = _record(tmp_path / "rec", clock)
    with run:
        record.attach(run)
        code = execute(run, ARGS, record=record, start=None, goal=None)
    assert code == ExitCode.OK  # the run went on to its goal
    summary = _summary(tmp_path / "rec")
    assert summary["outcome"] == "complete" and summary["track_points"] > 50
    assert summary["record_errors"] == [
        "track_csv: stopped after 20 points: No space left on device"]
    with (tmp_path / "rec" / "track.csv").open(newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 20  # what reached the disk stays
