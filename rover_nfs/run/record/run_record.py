"""A run record's life: opened before anything moves, written as the run goes, finished
whatever the end.

:meth:`RunRecord.create` claims the folder (see :mod:`~rover_nfs.run.record.folder`);
:meth:`RunRecord.save_map` keeps the map as read; :meth:`RunRecord.attach` puts the link's
traffic into ``telemetry.tlog`` (:class:`~rover_nfs.link.tlog.TlogConnection`) and, from
:meth:`RunRecord.begin_track` on, the vehicle's positions into ``track.csv`` as they arrive;
:meth:`RunRecord.save_plan` and :meth:`RunRecord.save_uploads` write the plan, the mission and
the fence as soon as there are any; :meth:`RunRecord.finish` writes the rest and
``summary.json``.

Never lost: each part is written on its own, and one that fails (a full disk, a picture
matplotlib cannot draw) is named in :attr:`RunRecord.errors` (and in ``summary.json``'s
``record_errors``) while the others are written all the same.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from datetime import datetime
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

from rover_nfs.examples import EXAMPLE_PREFIX, EXAMPLES
from rover_nfs.geodesy import LocalFrame
from rover_nfs.interrupts import shielded
from rover_nfs.link.tlog import TlogConnection, WallClock
from rover_nfs.maps.io import save_map
from rover_nfs.maps.model import Map
from rover_nfs.mission import Mission, Plan, dumps_plan, dumps_waypoints
from rover_nfs.mission.geojson_export import save_geojson
from rover_nfs.run.record import summary as summaries
from rover_nfs.run.record.folder import claim_folder, claim_new_folder
from rover_nfs.run.record.geo_files import RunGeometry, write_gpx, write_kml
from rover_nfs.run.record.track import (
    TrackCsv,
    TrackPoint,
    closest_approach_m,
    driven_length_m,
)

if TYPE_CHECKING:
    from rover_nfs.link import UploadReport, VehicleLink
    from rover_nfs.mission import Fence
    from rover_nfs.planning import Route
    from rover_nfs.run.corners import CornerAllowance
    from rover_nfs.run.driver import RunResult


class RecordedRun(Protocol):
    """What a record reads of its :class:`~rover_nfs.run.field.FieldRun` (a protocol, so
    that the run, which opens its record, and the record do not import each other)."""

    @property
    def link(self) -> VehicleLink: ...
    @property
    def frame(self) -> LocalFrame: ...
    @property
    def map(self) -> Map: ...
    @property
    def route(self) -> Route | None: ...
    @property
    def mission(self) -> Mission | None: ...
    @property
    def uploads(self) -> Sequence[UploadReport]: ...
    @property
    def fence(self) -> bool: ...
    @property
    def map_fence(self) -> Fence: ...
    @property
    def allowance(self) -> CornerAllowance | None: ...
    @property
    def clearance_m(self) -> float: ...
    @property
    def planning_clearance_m(self) -> float: ...
    @property
    def warnings(self) -> Sequence[str]: ...

__all__ = ["RECORD_FILES", "RunRecord"]

Message = Any

#: Every file a record may hold (patterns): a record replaced on purpose (the demo's) loses
#: all of these first.
RECORD_FILES = ("summary.json", "plan.json", "map.json", "map-source.*", "mission.waypoints",
                "mission.plan", "mission.geojson", "track.csv", "track.json", "track.gpx",
                "track.kml", "route.png", "telemetry.tlog", "through-source.waypoints",
                "through-summary.txt", ".*.partial")

#: What ``GLOBAL_POSITION_INT`` says when the vehicle has no position.
_NO_POSITION = (0, 0)


class RunRecord:
    """One run's record folder, written as the run goes (see the module docstring)."""

    def __init__(self, directory: Path, *, wall_clock: WallClock = time.time) -> None:
        self.directory = directory
        self.wall_clock = wall_clock
        #: When the record was opened: the run's start, in seconds since the Unix epoch.
        self.started_unix_s = wall_clock()
        #: The files written, by part.
        self.paths: dict[str, Path] = {}
        #: The parts that could not be written, one sentence each.
        self.errors: list[str] = []
        #: The track streamed from the vehicle's positions since :meth:`begin_track`.
        self.track: list[TrackPoint] = []
        self.finished = False
        self._map_entry: dict[str, Any] = {}
        self._tlog: TlogConnection | None = None
        self._track_csv: TrackCsv | None = None
        self._frame: LocalFrame | None = None
        self._vehicle_ids: tuple[int, int] | None = None
        self._clock: Callable[[], float] | None = None
        self._track_from_s: float | None = None
        self._track_unix_s: float | None = None
        self._saved: set[str] = set()
        #: The folders this record created (taken back by :meth:`abandon`).
        self._made_folders: list[Path] = []

    # -- opening -------------------------------------------------------------------------------

    @classmethod
    def create(cls, directory: str | Path, *, overwrite: bool = False,
               wall_clock: WallClock = time.time) -> RunRecord:
        """A record in ``directory``: created if missing, refused (:class:`InputError`) if it
        holds anything, unless ``overwrite`` (a previous record there is replaced)."""
        existed = Path(directory).is_dir()
        record = cls(claim_folder(directory, overwrite=overwrite, own_files=RECORD_FILES),
                     wall_clock=wall_clock)
        record._made_folders = [] if existed else [record.directory]
        return record

    @classmethod
    def create_new(cls, parent: str | Path = "runs", *,
                   wall_clock: WallClock = time.time) -> RunRecord:
        """A record in a new folder ``parent/<date-time>`` (local time; ``-2``, ``-3``, … when
        that exists)."""
        stamp = datetime.fromtimestamp(wall_clock()).strftime("%Y%m%d-%H%M%S")
        made_parent = not Path(parent).is_dir()
        record = cls(claim_new_folder(parent, stamp), wall_clock=wall_clock)
        record._made_folders = [record.directory, *([Path(parent)] if made_parent else [])]
        return record

    def abandon(self) -> None:
        """Take back a record of a run that never reached a vehicle (the link did not open):
        the files written so far go, and the folders too that this record made."""
        self.finished = True
        for path in self.paths.values():
            with contextlib.suppress(OSError):
                path.unlink()
        for folder in self._made_folders:
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: nothing else is ever removed

    @property
    def map_sha256(self) -> str | None:
        """The SHA-256 of the map file saved (``None``: no file, or not saved yet)."""
        sha = self._map_entry.get("sha256")
        return sha if isinstance(sha, str) else None

    # -- as the run goes -----------------------------------------------------------------------

    def save_map(self, map_: Map, source: str | Path | None) -> None:
        """Keep the map used: a copy of its file as read (``map-source.<ext>``, with its
        SHA-256 in the summary) and the map as parsed, in local JSON (``map.json``)."""
        self._map_entry = {"path": None if source is None else str(source), "sha256": None,
                           "name": map_.name}
        if source is not None:
            self._part("map_source", lambda: self._copy_map_file(str(source)))
        self._part("map", lambda: self._write_with(
            "map.json", lambda path: save_map(map_, path, format="local-json")))

    def attach(self, run: RecordedRun) -> None:
        """Log every message on ``run``'s link from now on into ``telemetry.tlog``, and open
        ``track.csv`` for the positions :meth:`begin_track` lets in."""
        link = run.link
        self._frame = run.frame
        self._vehicle_ids = (link.vehicle.system_id, link.vehicle.component_id)
        self._clock = link.clock

        def open_tlog() -> Path:
            path = self.directory / "telemetry.tlog"
            # Unbuffered: each message is one write, so a killed process loses none.
            log = path.open("wb", buffering=0)
            self._tlog = TlogConnection(link.connection, log, wall_clock=self.wall_clock,
                                        on_message=self._seen)
            link.connection = cast(Any, self._tlog)
            return path

        self._part("telemetry", open_tlog)
        self._part("track_csv", self._open_track_csv)

    def begin_track(self) -> None:
        """The run begins: its track is the vehicle's positions from now on (``time_s`` 0 is
        now)."""
        if self._clock is not None:
            self._track_from_s = self._clock()
            self._track_unix_s = self.wall_clock()

    def save_plan(self, run: RecordedRun) -> None:
        """``plan.json`` (the route, with the map's name and clearances) and the mission as
        ``mission.waypoints``."""
        if run.route is None or "plan" in self._saved:
            return
        self._saved.add("plan")
        route = run.route
        plan = route.to_json() | {"map": run.map.name,
                                  "planning_clearance_m": run.planning_clearance_m}
        self._part("plan", lambda: self._write_text("plan.json", _json_text(plan)))
        mission = run.mission
        if mission is not None and mission.home_seq0:
            self._part("mission", lambda: self._write_text("mission.waypoints",
                                                           dumps_waypoints(mission)))
        through, source = getattr(run, "through", None), getattr(run, "through_source", None)
        if through is not None and source is not None:
            # The user's mission as given beside the routed one, and what was inserted where.
            self._part("through_source", lambda: self._write_text(
                "through-source.waypoints", dumps_waypoints(source)))
            self._part("through_summary", lambda: self._write_text(
                "through-summary.txt", "\n".join(through.summary_lines()) + "\n"))

    def save_uploads(self, run: RecordedRun) -> None:
        """What was uploaded: the mission and (with ``fence``) the fence, as QGroundControl's
        ``mission.plan`` and as ``mission.geojson``."""
        if not run.uploads or "uploads" in self._saved or run.mission is None:
            return
        self._saved.add("uploads")
        mission = run.mission
        fence = run.map_fence if run.fence else None
        if mission.home_seq0:
            self._part("mission_plan", lambda: self._write_text(
                "mission.plan", dumps_plan(Plan(mission, fence))))
        self._part("mission_geojson", lambda: self._write_with(
            "mission.geojson", lambda path: save_geojson(mission, path, fence=fence)))

    # -- the end -------------------------------------------------------------------------------

    def finish(self, run: RecordedRun, *, result: RunResult | None = None,
               error: BaseException | None = None, exit_code: int | None = None,
               extra: dict[str, Any] | None = None) -> dict[str, Path]:
        """Write what is left and ``summary.json``; returns the files by part. Finishing twice
        changes nothing. ``error``: the exception the run ended with (the record is then
        partial and says so); ``extra``: more summary fields."""
        if self.finished:
            return self.paths
        self.finished = True
        # A stop signal now waits until the record is written, then goes on.
        with shielded():
            return self._finish(run, result, error, exit_code, extra or {})

    def _finish(self, run: RecordedRun, result: RunResult | None, error: BaseException | None,
                exit_code: int | None, extra: dict[str, Any]) -> dict[str, Path]:
        finished_unix_s = self.wall_clock()
        self._close_streams()
        self.save_plan(run)
        self.save_uploads(run)
        # The streamed track, or, for a record that streamed none (finished from a result
        # alone, or begun after the positions came), the run's own.
        track = self.track or (list(result.track) if result is not None else [])
        if track is not self.track or "track_csv" not in self.paths:
            self._part("track_csv", lambda: TrackCsv.write(self.directory / "track.csv", track))
        self._part("track_json", lambda: self._write_text(
            "track.json", json.dumps([asdict(p) for p in track]) + "\n"))
        geometry = self._geometry(run, track)
        self._part("gpx", lambda: write_gpx(self.directory / "track.gpx", geometry))
        self._part("kml", lambda: write_kml(self.directory / "track.kml", geometry))
        driven_m = driven_length_m(track)
        if run.route is not None:
            route = run.route
            self._part("picture", lambda: _picture(run.map, route, track, driven_m,
                                                   self.directory / "route.png"))
        try:
            summary = self._summary(run, track, driven_m, result, error, exit_code, extra,
                                    finished_unix_s)
        except Exception as failure:  # still say how the run ended
            self.errors.append(f"summary: {_describe(failure)}")
            summary = {**summaries.ending(result, error, exit_code),
                       "record_errors": list(self.errors)}
        self._part("summary", lambda: self._write_text("summary.json", _json_text(summary),
                                                       atomic=True))
        return self.paths

    # -- internals -----------------------------------------------------------------------------

    def _part(self, name: str, write: Callable[[], Path | None]) -> None:
        """Write one part; a failure is kept in :attr:`errors`, and the other parts go on."""
        try:
            path = write()
        except Exception as error:  # any failure of one part must not cost the others
            self.errors.append(f"{name}: {_describe(error)}")
        else:
            if path is not None:
                self.paths[name] = path

    def _write_text(self, name: str, text: str, *, atomic: bool = False) -> Path:
        path = self.directory / name
        if not atomic:
            path.write_text(text, encoding="utf-8")
            return path
        # A summary is read by scripts: never leave half of one behind.
        partial = path.with_name(f".{name}.partial")
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, path)
        return path

    def _write_with(self, name: str, write: Callable[[Path], None]) -> Path:
        path = self.directory / name
        write(path)
        return path

    def _copy_map_file(self, source: str) -> Path:
        if source.startswith(EXAMPLE_PREFIX):
            name = EXAMPLES[source[len(EXAMPLE_PREFIX):]]
            data = resources.files("rover_nfs.examples").joinpath(name).read_bytes()
            suffix = Path(name).suffix
        else:
            data = Path(source).read_bytes()
            suffix = Path(source).suffix or ".txt"
        self._map_entry["sha256"] = hashlib.sha256(data).hexdigest()
        path = self.directory / f"map-source{suffix}"
        path.write_bytes(data)
        self._map_entry["copy"] = path.name
        return path

    def _open_track_csv(self) -> Path:
        self._track_csv = TrackCsv(self.directory / "track.csv")
        return self._track_csv.path

    def _seen(self, message: Message, direction: str) -> None:
        """The tap on the link: the vehicle's positions, once the track has begun. It runs
        inside the link's send and receive, so nothing it does may end the run."""
        try:
            self._track_position(message, direction)
        except Exception as error:  # the track stops; the run goes on
            self.errors.append(f"track: stopped after {len(self.track)} points: "
                               f"{_describe(error)}")
            self._track_from_s = None

    def _track_position(self, message: Message, direction: str) -> None:
        if (self._track_from_s is None or direction != "received"
                or message.get_type() != "GLOBAL_POSITION_INT"):
            return
        if (message.get_srcSystem(), message.get_srcComponent()) != self._vehicle_ids:
            return
        if (message.lat, message.lon) == _NO_POSITION:
            return
        assert self._frame is not None and self._clock is not None
        lat, lon = message.lat / 1e7, message.lon / 1e7
        x, y = self._frame.to_local(lat, lon)
        point = TrackPoint(self._clock() - self._track_from_s, lat, lon, float(x), float(y),
                           math.hypot(message.vx, message.vy) / 100.0)
        self.track.append(point)
        if self._track_csv is not None:
            try:
                self._track_csv.append(point)
            except (OSError, ValueError) as error:
                self.errors.append(f"track_csv: stopped after {len(self.track) - 1} points: "
                                   f"{_describe(error)}")
                failed, self._track_csv = self._track_csv, None
                with contextlib.suppress(OSError):
                    failed.close()

    def _close_streams(self) -> None:
        if self._tlog is not None:
            self._tlog.close_log()
            if self._tlog.error is not None:
                self.errors.append(f"telemetry: {self._tlog.error}")
        if self._track_csv is not None:
            csv_file = self._track_csv
            self._track_csv = None
            self._part("track_csv", csv_file.close)

    def _unix_s(self, clock_s: float) -> float | None:
        """A time of the link's clock in Unix seconds, by the track's start (``None``: the
        track never began)."""
        if self._track_from_s is None or self._track_unix_s is None:
            return None
        return self._track_unix_s + (clock_s - self._track_from_s)

    def _geometry(self, run: RecordedRun, track: list[TrackPoint]) -> RunGeometry:
        frame = run.frame
        route = run.route

        def latlon(xy: tuple[float, float]) -> tuple[float, float]:
            lat, lon = frame.to_latlon(xy[0], xy[1])
            return (float(lat), float(lon))

        points = [] if route is None else [latlon(p) for p in route.points]
        start = points[0] if points else None
        goal = points[-1] if points else (None if run.map.goal is None else latlon(run.map.goal))
        origin = run.map.origin
        tour = getattr(run, "tour", None)
        goals: list[tuple[str, tuple[float, float]]] = []
        if tour is not None and len(tour.legs) > 1:
            number = getattr(run, "goal_number", lambda visit: visit)
            goals = [(f"goal {number(visit)}", latlon(tour.goals[index]))
                     for visit, index in enumerate(tour.order, start=1)]
        return RunGeometry(
            name=run.map.name or "run", track=track, route=points, start=start, goal=goal,
            started_unix_s=self._track_unix_s or self.started_unix_s,
            alt_m=0.0 if origin is None else origin.alt_m,
            creator=f"rover-nfs {summaries.versions()['rover_nfs']}", goals=goals)

    def _summary(self, run: RecordedRun, track: list[TrackPoint], driven_m: float,
                 result: RunResult | None, error: BaseException | None, exit_code: int | None,
                 extra: dict[str, Any], finished_unix_s: float) -> dict[str, Any]:
        frame = run.frame
        route = run.route
        start = route.points[0] if route is not None else None
        goals = summaries.goal_entries(run, result, self._unix_s)
        approach = closest_approach_m(run.map, track)
        allowance = run.allowance
        vehicle_params = getattr(run, "vehicle_params", None)
        if vehicle_params is None and allowance is not None:
            vehicle_params = {"WP_RADIUS": allowance.wp_radius_m}
        safety = getattr(run, "safety", None)
        driving = getattr(run, "driving_plan", None)
        restored = getattr(run, "restore_report", None)
        tlog = self._tlog
        return {
            "started_utc": summaries.utc_iso(self.started_unix_s),
            "finished_utc": summaries.utc_iso(finished_unix_s),
            "map": self._map_entry or {"path": None, "sha256": None, "name": run.map.name},
            "start": summaries.place(frame, start),
            "goals": goals,
            "goals_reached": [g["number"] for g in goals if g["reached"]],
            "goals_not_reached": [g["number"] for g in goals if not g["reached"]],
            "tour": summaries.tour_entry(run),
            "through": summaries.through_entry(run),
            **summaries.ending(result, error, exit_code),
            "driving_s": None if result is None else result.driving_s,
            # What the model of Rover's driving expected, beside what it took.
            "expected_driving_s": None if driving is None else driving.time_s,
            "corners": None if driving is None else driving.to_json(),
            "driven_length_m": driven_m,
            "planned_length_m": None if route is None else route.length_m,
            "track_points": len(track),
            "reached_waypoints": [] if result is None else result.reached,
            "ended_by": None if result is None else result.how,
            "holding": None if result is None else result.holding,
            "stop_cause": None if result is None or result.stop_cause is None
            else result.stop_cause.value,
            "hold_on_exit": getattr(run, "hold_on_exit", None),
            "clearance_m": run.clearance_m,
            "planning_clearance_m": run.planning_clearance_m,
            "wp_radius_m": None if allowance is None else allowance.wp_radius_m,
            "closest_approach_m": None if approach is None else approach[0],
            "closest_obstacle": None if approach is None else approach[1],
            "vehicle": run.link.vehicle.describe(),
            "vehicle_params": vehicle_params,
            "safety": None if safety is None else safety.to_dict(),
            "parameters_put_back": None if restored is None else restored.lines(),
            "fence": run.fence,
            "uploads": [summaries.upload_entry(u) for u in run.uploads],
            "warnings": list(run.warnings),
            "telemetry": None if tlog is None else {"file": "telemetry.tlog",
                                                    "messages": tlog.messages_logged},
            "versions": summaries.versions(),
            **extra,
            "files": [*sorted(p.name for p in self.paths.values()), "summary.json"],
            "record_errors": list(self.errors),
        }


def _json_text(data: Any) -> str:
    # default=str: a value of a type JSON lacks (an enum in a safety report) is written as
    # text rather than costing the whole summary.
    return json.dumps(data, indent=1, default=str) + "\n"


def _describe(error: BaseException) -> str:
    if isinstance(error, OSError) and error.strerror:
        where = f" ({error.filename})" if error.filename else ""
        return f"{error.strerror}{where}"
    return f"{type(error).__name__}: {error}"


def _picture(map_: Map, route: Any, track: list[TrackPoint], driven_m: float,
             path: Path) -> Path:
    from rover_nfs.plotting import plot_route

    return plot_route(map_, route, path, driven_track=[(p.x_m, p.y_m) for p in track],
                      title=f"{map_.name or 'run'}: planned {route.length_m:.1f} m, "
                            f"driven {driven_m:.1f} m")
