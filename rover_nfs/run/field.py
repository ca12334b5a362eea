"""The Python API for field run scripts: the steps of ``rover-nfs run`` as methods.

::

    from rover_nfs import load_map
    from rover_nfs.run import FieldRun

    field = load_map("paddock.json")
    with FieldRun.connect("/dev/ttyUSB0,57600", field, clearance_m=1.5) as run:
        route = run.plan(goal=(120.0, 40.0))      # from where the rover is now
        run.upload()                               # mission (and fence), verified by read-back
        result = run.start(on_event=print)         # arm, AUTO, follow; Ctrl-C holds the rover
        run.write_record("run-001", result)

Planning accounts for the corners ArduPilot Rover cuts (see :mod:`rover_nfs.run.corners`): the
route is planned with ``clearance_m`` plus the vehicle's ``WP_RADIUS``, so the track it drives
keeps ``clearance_m``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError, MapError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import UploadReport, VehicleLink, connect
from rover_nfs.link.signing import load_signing_key
from rover_nfs.maps.model import Map
from rover_nfs.mission import Mission, dump_waypoints, map_to_fence, route_to_mission
from rover_nfs.planning import Planner, PreparedMap, Route, plan, prepare
from rover_nfs.run.commands import RoverMode, set_message_interval_command, set_mode_command
from rover_nfs.run.corners import CornerAllowance, corner_allowance
from rover_nfs.run.driver import RunResult, run_sequencer
from rover_nfs.run.params import read_params, set_param
from rover_nfs.run.record import write_run_record
from rover_nfs.run.sequencer import Event, RunConfig, RunSequencer

__all__ = ["FieldRun", "hold"]

Point = tuple[float, float]


def hold(link: VehicleLink, *, timeout_s: float = 10.0) -> None:
    """Put the vehicle in HOLD and wait until its heartbeat shows it (or raise LinkError)."""
    target = (link.vehicle.system_id, link.vehicle.component_id)
    deadline_s = time.monotonic() + timeout_s
    next_send_s = 0.0
    while True:
        now_s = time.monotonic()
        if now_s >= deadline_s:
            raise LinkError(f"the vehicle on {link.url} did not confirm HOLD within "
                            f"{timeout_s:g} s")
        if now_s >= next_send_s:
            link.connection.send(set_mode_command(target, RoverMode.HOLD))
            next_send_s = now_s + 1.0
        message = link.connection.receive(min(deadline_s, next_send_s))
        if (message is not None and message.get_type() == "HEARTBEAT"
                and message.get_srcSystem() == target[0]
                and message.type != mavlink2.MAV_TYPE_GCS
                and message.custom_mode == RoverMode.HOLD):
            return


class FieldRun:
    """One vehicle, one map: plan from the vehicle's position, upload, run, record."""

    def __init__(
        self,
        link: VehicleLink,
        map_: Map,
        *,
        clearance_m: float = 1.0,
        planner: str | Planner = Planner.NFS,
        speed_m_s: float | None = None,
        alt_m: float = 0.0,
        fence: bool = False,
        run_config: RunConfig | None = None,
    ) -> None:
        if map_.origin is None:
            raise MapError("the map has no geographic origin, so its routes cannot become a "
                           "mission: add \"origin\" (lat_deg, lon_deg, alt_m) to it",
                           source=map_.name, field="origin")
        self.link = link
        self.map = map_
        self.frame = LocalFrame(map_.origin)
        self.clearance_m = clearance_m
        self.planner = Planner.parse(planner)
        self.speed_m_s = speed_m_s
        self.alt_m = alt_m
        self.fence = fence
        self.run_config = run_config or RunConfig()
        self.allowance: CornerAllowance | None = None
        self.prepared: PreparedMap | None = None
        self.route: Route | None = None
        self.mission: Mission | None = None
        self.uploads: list[UploadReport] = []
        self.warnings: list[str] = []

    @classmethod
    def connect(cls, url: str, map_: Map, *, target_system: int | None = None,
                timeout_s: float = 30.0, signing_key: str | None = None,
                **options: Any) -> FieldRun:
        """Open ``url``, find the vehicle by its heartbeat, and make a run for ``map_``.

        ``signing_key`` (a key file or a passphrase) turns on MAVLink 2 signing.
        """
        key = load_signing_key(signing_key) if signing_key is not None else None
        link = connect(url, target_system=target_system, timeout_s=timeout_s, signing_key=key)
        try:
            return cls(link, map_, **options)
        except BaseException:
            link.close()
            raise

    def __enter__(self) -> FieldRun:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        self.link.close()

    # -- steps ---------------------------------------------------------------------------------

    def vehicle_position(self, *, timeout_s: float = 90.0) -> Point:
        """Where the vehicle is, in the map's metres (waits for its first position fix)."""
        target = (self.link.vehicle.system_id, self.link.vehicle.component_id)
        self.link.connection.send(set_message_interval_command(
            target, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, self.run_config.position_rate_hz))
        deadline_s = time.monotonic() + timeout_s
        while time.monotonic() < deadline_s:
            message = self.link.connection.receive(min(deadline_s, time.monotonic() + 1.0))
            if (message is not None and message.get_type() == "GLOBAL_POSITION_INT"
                    and message.get_srcSystem() == target[0]
                    and not (message.lat == 0 and message.lon == 0)):
                x, y = self.frame.to_local(message.lat / 1e7, message.lon / 1e7)
                return (float(x), float(y))
        raise LinkError(f"no position from the vehicle on {self.link.url} within "
                        f"{timeout_s:g} s (no GPS fix or EKF position yet?)")

    def corner_allowance(self, *, wp_radius_m: float | None = None) -> CornerAllowance:
        """Read ``WP_RADIUS``, ``WP_SPEED`` and ``ATC_STR_RAT_MAX`` (setting ``WP_RADIUS`` first
        when given) and work out the clearance to add at corners."""
        if wp_radius_m is not None:
            set_param(self.link, "WP_RADIUS", wp_radius_m)
        values = read_params(self.link, ["WP_RADIUS", "WP_SPEED", "ATC_STR_RAT_MAX"])
        speed = self.speed_m_s or values["WP_SPEED"] or None
        self.allowance = corner_allowance(values["WP_RADIUS"], speed_m_s=speed,
                                          turn_rate_deg_s=values["ATC_STR_RAT_MAX"])
        self.warnings.extend(self.allowance.warnings)
        return self.allowance

    @property
    def planning_clearance_m(self) -> float:
        allowance = self.allowance.extra_m if self.allowance is not None else 0.0
        return self.clearance_m + allowance

    def plan(self, *, start: Sequence[float] | None = None,
             goal: Sequence[float] | None = None) -> Route:
        """Plan from ``start`` (default: the vehicle's position) to ``goal`` (default: the
        map's), with the corner allowance (read from the vehicle unless already known)."""
        if self.allowance is None:
            self.corner_allowance()
        begin = tuple(start) if start is not None else self.vehicle_position()
        self.prepared = prepare(self.map, self.planning_clearance_m)
        self.route = plan(self.prepared, begin, goal, planner=self.planner)
        self.warnings.extend(self.route.warnings)
        self.mission = self.link.mission_for_vehicle(route_to_mission(
            self.route, self.frame, home_seq0=True, alt_m=self.alt_m, speed_m_s=self.speed_m_s))
        return self.route

    def upload(self, *, verify: bool = True,
               progress: Callable[[Any], None] | None = None) -> list[UploadReport]:
        """Upload the mission (and with ``fence`` the map as a geofence); verified by read-back
        unless ``verify`` is False."""
        if self.mission is None:
            raise RuntimeError("plan() first: there is no mission to upload")
        self.uploads = [self.link.upload(self.mission, verify=verify, progress=progress)]
        if self.fence:
            fence = map_to_fence(self.map, clearance_m=self.clearance_m, frame=self.frame)
            self.uploads.append(self.link.upload(fence.to_mission(), verify=verify,
                                                 progress=progress))
            set_param(self.link, "FENCE_ENABLE", 1.0)
        return self.uploads

    def start(
        self,
        *,
        on_event: Callable[[Event, RunSequencer], None] | None = None,
        on_tick: Callable[[RunSequencer], None] | None = None,
        stop_requested: Callable[[], bool] | None = None,
    ) -> RunResult:
        """Wait until the vehicle is ready, arm, switch to AUTO, and follow the mission to its
        end, a stop (Ctrl-C or ``stop_requested()``), or a failure."""
        if self.mission is None:
            raise RuntimeError("plan() and upload() first")
        sequencer = RunSequencer(
            target_system=self.link.vehicle.system_id,
            target_component=self.link.vehicle.component_id,
            last_seq=len(self.mission.items) - 1,
            config=self.run_config,
        )
        return run_sequencer(self.link, sequencer, frame=self.frame, on_event=on_event,
                             on_tick=on_tick, stop_requested=stop_requested)

    def stop(self, *, timeout_s: float = 10.0) -> None:
        """HOLD now (outside :meth:`start`, e.g. from a script's own error handling)."""
        hold(self.link, timeout_s=timeout_s)

    def write_record(self, directory: str | Path, result: RunResult,
                     **summary: Any) -> dict[str, Path]:
        """Write plan, mission, track, picture and summary of ``result`` into ``directory``."""
        if self.route is None:
            raise RuntimeError("nothing planned yet")
        return write_run_record(
            directory,
            map_=self.map,
            route=self.route,
            mission_text=dump_waypoints(self.mission) if (
                self.mission is not None and self.mission.home_seq0) else None,
            track=result.track,
            summary={
                "outcome": result.outcome,
                "exit_code": result.exit_code,
                "reason": result.reason,
                "driving_s": result.driving_s,
                "reached_waypoints": result.reached,
                "clearance_m": self.clearance_m,
                "wp_radius_m": None if self.allowance is None else self.allowance.wp_radius_m,
                "vehicle": self.link.vehicle.describe(),
                "uploads": [u.summary for u in self.uploads],
                "warnings": self.warnings,
                **summary,
            },
            planning_clearance_m=self.planning_clearance_m,
        )
