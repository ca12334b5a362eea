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

Several goals are one mission: ``run.plan(goals=[(40, 10), (120, 40)], hold_s=5,
return_to_start=True)`` plans the tour (:func:`~rover_nfs.planning.plan_tour`, in
:attr:`FieldRun.tour`); the run reports each goal reached (``GoalReached`` events,
``RunResult.goals``) and waits out the hold at each without counting it as a stall.

A mission the user already has is run as it is, routed around the map's obstacles from where
the rover stands: ``run.plan_through(mission)`` (:func:`~rover_nfs.mission.through.
route_mission_through`, in :attr:`FieldRun.through`). Its goals are the mission's own items
that drive to a position (``GoalReached`` for each, at its first visit); the waypoints inserted
are none; the vehicle's fence and RTL lines are checked along everything the mission drives
(its ``DO_JUMP`` legs and loiter circles too).

Planning accounts for the corners ArduPilot Rover cuts: with ``corners="placed"`` (the
default) the legs are planned at ``clearance_m`` plus a 0.2 m margin and each corner is placed
for the track the vehicle drives through it, as its own parameters (:attr:`FieldRun.
driving_params`, read from it) make it (see :mod:`rover_nfs.planning.driving`); with
``corners="wide"`` the route is planned with ``clearance_m`` plus the vehicle's ``WP_RADIUS``
everywhere (see :mod:`rover_nfs.run.corners`). Either way the track it drives keeps
``clearance_m``, and :attr:`FieldRun.driving_plan` says the driving time the model expects.
A mission of one's own (:meth:`FieldRun.plan_through`) is routed wide. Planning also checks
where the vehicle stands (see :mod:`rover_nfs.run.position`): on the map, inside its boundary,
clear of every obstacle, and at the start given, if one is; the run checks it again before
arming.

Planning also reads the vehicle's own safety state (:attr:`FieldRun.safety`: its fence,
failsafes, home and rally points, :mod:`rover_nfs.run.vehicle_safety`), and the route is
checked against it before anything is uploaded or armed (:meth:`FieldRun.check_safety`,
:mod:`rover_nfs.run.safety`): a route the vehicle's enabled fence would breach, or an RTL line
through an obstacle, is refused (``UnsafeRunError``) unless ``force``. Every parameter the run
sets is put back by :meth:`FieldRun.restore_params` (called by :meth:`FieldRun.close`), unless
``keep_params`` or the rover may still be moving.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any

from shapely.geometry import Polygon

from rover_nfs.errors import InputError, LinkError, MapError, NoRouteError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.interrupts import shielded, stop_signals
from rover_nfs.link import TransferMethod, UploadReport, VehicleLink, connect
from rover_nfs.link.signing import load_signing_key
from rover_nfs.maps.model import Map
from rover_nfs.mission import (
    Command,
    Fence,
    FenceCapacity,
    Mission,
    fit_map_fence,
    route_to_mission,
)
from rover_nfs.mission.fence_fit import back_to_local
from rover_nfs.mission.through import ThroughResult, route_mission_through
from rover_nfs.planning import (
    DEFAULT_CLEARANCE_M,
    Planner,
    PreparedMap,
    Route,
    check_clearance_m,
    prepare,
)
from rover_nfs.planning.corner_model import DrivingParams
from rover_nfs.planning.corner_place import PREFER_CHOICES, TRACK_MARGIN_M
from rover_nfs.planning.driving import (
    CORNER_CHOICES,
    DrivingPlan,
    check_choice,
    drive_as_planned,
    plan_to_drive,
)
from rover_nfs.planning.route import TourTrace
from rover_nfs.planning.tour import Tour, plan_tour
from rover_nfs.protocol.commands import RoverMode
from rover_nfs.protocol.exchanges import ModeChange
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM
from rover_nfs.run.corners import CornerAllowance, corner_allowance
from rover_nfs.run.driver import RunResult, run_sequencer
from rover_nfs.run.params import (
    ParamChanges,
    RestoreReport,
    read_params,
    read_params_if_present,
)
from rover_nfs.run.position import (
    VehicleFix,
    VehiclePositionError,
    check_start_near_vehicle,
    check_vehicle_on_map,
    read_vehicle_fix,
)
from rover_nfs.run.progress import MissionRoute
from rover_nfs.run.record import RunRecord
from rover_nfs.run.safety import HOLD_ACTION, VehicleSafety, check_before_arming
from rover_nfs.run.sequencer import Event, RunConfig, RunSequencer
from rover_nfs.run.speed import SPEED_PARAMS, speed_warning
from rover_nfs.run.vehicle_safety import read_vehicle_safety
from rover_nfs.text import short_number

__all__ = ["FieldRun", "hold"]

Point = tuple[float, float]

#: The choices of ``fence_action`` and ``failsafe_action``: keep the vehicle's, or HOLD.
ACTION_CHOICES = ("keep", "hold")


def hold(link: VehicleLink, *, timeout_s: float = 10.0) -> None:
    """Put the vehicle in HOLD and wait until its heartbeat shows it (or raise LinkError)."""
    change = ModeChange((link.vehicle.system_id, link.vehicle.component_id), RoverMode.HOLD,
                        now_s=link.clock(), timeout_s=timeout_s, mode_name="HOLD")
    link.run(change)
    if change.error is not None:
        raise LinkError(f"the vehicle on {link.url}: {change.error}")


class FieldRun:
    """One vehicle, one map: plan from the vehicle's position, upload, run, record."""

    #: The run record being written (:meth:`open_record`), if any.
    record: RunRecord | None = None

    def __init__(
        self,
        link: VehicleLink,
        map_: Map,
        *,
        clearance_m: float = DEFAULT_CLEARANCE_M,
        planner: str | Planner = Planner.NFS,
        speed_m_s: float | None = None,
        alt_m: float = 0.0,
        fence: bool = False,
        vehicle_fence: Fence | None = None,
        run_config: RunConfig | None = None,
        transfer: TransferMethod | str = TransferMethod.AUTO,
        force: bool = False,
        fence_action: str = "keep",
        failsafe_action: str = "keep",
        keep_params: bool = False,
        corners: str = "placed",
        prefer: str = "time",
    ) -> None:
        if map_.origin is None:
            raise MapError("the map has no geographic origin, so its routes cannot become a "
                           "mission: add \"origin\" (lat_deg, lon_deg, alt_m) to it",
                           source=map_.name, field="origin")
        self.link = link
        self.map = map_
        self.frame = LocalFrame(map_.origin)
        self.clearance_m = check_clearance_m(clearance_m)
        self.planner = Planner.parse(planner)
        self.speed_m_s = speed_m_s
        self.alt_m = alt_m
        self.fence = fence
        #: The fence the map was read from, as the vehicle holds it (MAP ``vehicle:``,
        #: :mod:`rover_nfs.run.vehicle_map`): it stays on the vehicle as it is. ``fence`` then
        #: enables it rather than uploading another, and planning checks it is still the same.
        self.vehicle_fence = vehicle_fence
        #: How the mission (and fence) travel: MAVFTP or the mission protocol (``auto``).
        self.transfer = TransferMethod.parse(transfer)
        self.run_config = run_config or RunConfig()
        #: How corners are allowed for: ``"placed"`` or ``"wide"`` (see the module).
        self.corners = check_choice(corners, CORNER_CHOICES[:2], "corners")
        #: Among near-equal placed routes, the quickest (``"time"``) or the shortest.
        self.prefer = check_choice(prefer, PREFER_CHOICES, "prefer")
        self.allowance: CornerAllowance | None = None
        #: The vehicle's parameters that shape how it drives the route (read when planning).
        self.driving_params: DrivingParams | None = None
        #: The route to drive, as planned for the vehicle, with its expected driving time.
        self.driving_plan: DrivingPlan | None = None
        self.prepared: PreparedMap | None = None
        self.route: Route | None = None
        #: The goals and legs planned (one leg for one goal; the way back with a return).
        self.tour: Tour | None = None
        #: Each goal's number as the user knows it, by its index in the goals as given
        #: (default 1, 2, ...: a run that resumes another keeps that run's numbers).
        self.goal_numbers: tuple[int, ...] | None = None
        #: The hold at each goal, in whole seconds (the goal waypoints' param1).
        self.hold_s = 0
        #: The speed of the leg to each goal, by goal as given (``None``: not given).
        self.leg_speeds_m_s: tuple[float | None, ...] | None = None
        self.skip_unreachable = False
        self.mission: Mission | None = None
        self.mission_route: MissionRoute | None = None
        #: The user's mission routed by :meth:`plan_through` (``None``: planned from goals).
        self.through: ThroughResult | None = None
        #: The mission :meth:`plan_through` was given, as given.
        self.through_source: Mission | None = None
        #: The sequencer of the latest :meth:`start` (its goals reached so far, even when the
        #: run ended by an exception and has no result).
        self.sequencer: RunSequencer | None = None
        self.fix: VehicleFix | None = None
        self.uploads: list[UploadReport] = []
        self.warnings: list[str] = []
        #: A run began and did not come to its verdict (start() raised: a bug, an exception
        #: from a caller's callback, a second Ctrl-C): leaving the ``with`` block (or
        #: :meth:`close`) puts the vehicle in HOLD first. A verdict has handled the end
        #: itself (HOLD confirmed, or the reason it could not be in ``RunResult.reason``).
        self.may_be_driving = False
        #: How the HOLD on leaving went, in words (``None``: none was needed).
        self.hold_on_exit: str | None = None
        #: Run even when the vehicle's fence or failsafe makes it unsafe (warnings instead).
        self.force = force
        #: ``"hold"``: FENCE_ACTION / FS_ACTION 2 (HOLD) for the run; ``"keep"``: the vehicle's.
        self.fence_action = _action_choice(fence_action, "fence_action")
        self.failsafe_action = _action_choice(failsafe_action, "failsafe_action")
        #: Leave the parameters the run sets as set, instead of putting them back at the end.
        self.keep_params = keep_params
        #: The vehicle's own safety state as read when planning (``None``: not read yet).
        self.safety: VehicleSafety | None = None
        #: Every vehicle parameter read (``None``: the vehicle does not have it).
        self.vehicle_params: dict[str, float | None] = {}
        #: The parameters the run set, with their old values, to put back at the end.
        self.param_changes = ParamChanges(link)
        #: False while the rover may be moving (from the start of a run until it is seen in
        #: HOLD, at its goal, or disarmed): parameters are only put back when it is stopped.
        self.rover_known_stopped = True
        #: What :meth:`restore_params` did (``None``: not yet).
        self.restore_report: RestoreReport | None = None
        self._map_fence: Fence | None = None
        #: What was simplified to fit the map's fence into the vehicle's fence storage
        #: (:attr:`map_fence`; empty when nothing was).
        self.fence_notes: list[str] = []
        self._safety_checked = False

    @classmethod
    def connect(cls, url: str, map_: Map, *, target_system: int | None = None,
                timeout_s: float = 30.0, signing_key: str | None = None,
                source_system: int = DEFAULT_SOURCE_SYSTEM,
                source_component: int = DEFAULT_SOURCE_COMPONENT,
                forward: Sequence[str] = (),
                forward_notice: Callable[[str], None] | None = None,
                **options: Any) -> FieldRun:
        """Open ``url``, find the vehicle by its heartbeat, and make a run for ``map_``.

        ``signing_key`` (a key file or a passphrase) turns on MAVLink 2 signing;
        ``source_system``/``source_component`` are our MAVLink ids; ``forward`` ground stations
        to share the link with (``forward_notice`` hears when one is dropped): as
        :func:`rover_nfs.link.connect`.
        """
        key = load_signing_key(signing_key) if signing_key is not None else None
        link = connect(url, target_system=target_system, timeout_s=timeout_s, signing_key=key,
                       source_system=source_system, source_component=source_component,
                       forward=forward, forward_notice=forward_notice)
        try:
            return cls(link, map_, **options)
        except BaseException:
            link.close()
            raise

    def __enter__(self) -> FieldRun:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        try:
            self.close()
        finally:
            # After the HOLD on leaving, so that the record says how it went.
            if self.record is not None and not self.record.finished:
                self.record.finish(self, error=exc)  # partial: no result came out

    def close(self) -> None:
        """Put the vehicle in HOLD if a run may have left it driving (see
        :attr:`may_be_driving`), put back the parameters the run set (see
        :meth:`restore_params`), then close the link. The HOLD is shielded from signals and
        bounded by the run's ``stop_timeout_s``; its outcome is in :attr:`hold_on_exit`."""
        try:
            with shielded():
                if self.may_be_driving:
                    self._hold_on_exit()
                if self.param_changes.changes:
                    self.restore_params()
        finally:
            self.link.close()

    def _hold_on_exit(self) -> None:
        try:
            hold(self.link, timeout_s=self.run_config.stop_timeout_s)
        except (LinkError, OSError) as error:
            self.hold_on_exit = f"HOLD could not be confirmed: {error}"
            return
        self.may_be_driving = False
        self.rover_known_stopped = True
        self.hold_on_exit = "the vehicle is in HOLD (confirmed by its heartbeat)"

    def restore_params(self) -> RestoreReport:
        """Put back every parameter the run set, last set first, unless ``keep_params``, or
        the rover may still be moving (a run that did not end in HOLD, at its goal or
        disarmed: a lost link, say), when they are left as set and the report says why.
        ``restore_report.lines()`` says what was done."""
        if self.keep_params:
            report = self.param_changes.keep("--keep-params")
        elif not self.rover_known_stopped:
            report = self.param_changes.keep(
                "the rover may still be moving (the run did not end in HOLD or at its goal), "
                "and changing them now could change what it does; set them back once it is "
                "stopped")
        else:
            report = self.param_changes.restore()
        self.restore_report = report
        return report

    # -- steps ---------------------------------------------------------------------------------

    def vehicle_fix(self, *, timeout_s: float | None = None) -> VehicleFix:
        """The vehicle's position as it reports it (waits for its first fix, bounded by the
        run's ``ready_timeout_s``)."""
        wait_s = self.run_config.ready_timeout_s if timeout_s is None else timeout_s
        self.fix = read_vehicle_fix(self.link, timeout_s=wait_s,
                                    rate_hz=self.run_config.position_rate_hz)
        return self.fix

    def vehicle_position(self, *, timeout_s: float | None = None) -> Point:
        """Where the vehicle is, in the map's metres (waits for its first position fix)."""
        fix = self.vehicle_fix(timeout_s=timeout_s)
        x, y = self.frame.to_local(fix.lat_deg, fix.lon_deg)
        return (float(x), float(y))

    def corner_allowance(self, *, wp_radius_m: float | None = None) -> CornerAllowance:
        """Read ``WP_RADIUS``, ``WP_SPEED`` and ``ATC_STR_RAT_MAX`` (setting ``WP_RADIUS`` first
        when given) and work out the clearance to add at corners."""
        if wp_radius_m is not None:
            self.param_changes.set("WP_RADIUS", wp_radius_m)
        values = read_params(self.link, ["WP_RADIUS", "WP_SPEED", "ATC_STR_RAT_MAX"])
        self.vehicle_params.update(values)
        speed = self.speed_m_s or values["WP_SPEED"] or None
        self.allowance = corner_allowance(values["WP_RADIUS"], speed_m_s=speed,
                                          turn_rate_deg_s=values["ATC_STR_RAT_MAX"])
        self.warnings.extend(self.allowance.warnings)
        # The rest of what shapes the track (ArduPilot's defaults where the vehicle lacks one).
        others = read_params_if_present(
            self.link, [name for name in DrivingParams.NAMES if name not in values])
        self.vehicle_params.update(others)
        known = {**values, **{k: v for k, v in others.items() if v is not None}}
        if self.speed_m_s is not None:
            known["WP_SPEED"] = self.speed_m_s  # the mission's DO_CHANGE_SPEED
        self.driving_params = DrivingParams.from_params(known)
        if self.speed_m_s is not None:
            # A speed asked for: can this vehicle drive it? (Its own WP_SPEED it can.)
            limits = read_params_if_present(self.link, SPEED_PARAMS)
            self.vehicle_params.update(limits)
            too_fast = speed_warning(self.speed_m_s, limits)
            if too_fast is not None:
                self.warnings.append(too_fast)
        return self.allowance

    @property
    def clearance_note(self) -> str:
        """What the planning clearance is made of, for messages (``clearance 1 m + WP_RADIUS
        2 m``); empty when nothing is added to the clearance."""
        return self._clearance_and_note(self._corners_now)[1]

    @property
    def _corners_now(self) -> str:
        """How the current plan allows for corners (a mission of one's own: wide)."""
        return "wide" if self.through is not None else self.corners

    def _clearance_and_note(self, corners: str) -> tuple[float, str]:
        """The clearance the legs are planned at for ``corners``, and what it is made of."""
        if corners == "placed":
            return self.clearance_m + TRACK_MARGIN_M, (
                f"clearance {short_number(self.clearance_m)} m + a "
                f"{short_number(TRACK_MARGIN_M)} m margin")
        allowance = self.allowance
        if allowance is None or not allowance.extra_m:
            return self.clearance_m, ""
        return self.clearance_m + allowance.extra_m, (
            f"clearance {short_number(self.clearance_m)} m + WP_RADIUS "
            f"{short_number(allowance.wp_radius_m)} m")

    @property
    def planning_clearance_m(self) -> float:
        """The clearance the legs are planned at: ``clearance_m`` plus the margin of placed
        corners, or plus ``WP_RADIUS`` (``corners="wide"``). A placed route planned wide where
        the placed ones did not keep the clearance says so in :attr:`driving_plan`."""
        if self.driving_plan is not None and self.through is None:
            return self.driving_plan.planning_clearance_m
        return self._clearance_and_note(self._corners_now)[0]

    def plan(self, *, start: Sequence[float] | None = None,
             goal: Sequence[float] | None = None,
             goals: Sequence[Sequence[float]] | None = None,
             return_to_start: bool = False, skip_unreachable: bool = False,
             order: str = "given", hold_s: int = 0,
             leg_speeds_m_s: Sequence[float | None] | None = None,
             return_to: Sequence[float] | None = None) -> Route:
        """Plan from ``start`` (default: the vehicle's position) to ``goal`` (default: the
        map's), or through ``goals`` in ``order`` (:func:`~rover_nfs.planning.plan_tour`: with
        ``return_to_start`` back to the start; ``skip_unreachable`` drops, with a warning, a
        goal that cannot be reached), with the corner allowance (read from the vehicle unless
        already known). ``hold_s``: whole seconds the rover stops at each goal;
        ``leg_speeds_m_s``: a speed (or ``None``: the one before) for the leg to each goal,
        by goal as given; ``return_to``: with ``return_to_start``, where the way back ends
        instead (the start of the run a resumed one continues). Returns the whole route
        (:attr:`route`; the legs are in :attr:`tour`).

        The vehicle's position is checked first (:class:`VehiclePositionError`, exit code 10):
        it must stand on the map, inside its boundary, clear of every obstacle by the planning
        clearance, and within ``run_config.start_tolerance_m`` of ``start`` when one is given.
        Then the vehicle's safety state is read (:attr:`safety`), for :meth:`check_safety`.
        """
        if goal is not None and goals is not None:
            raise InputError("give goal or goals, not both", field="goal")
        targets = [goal] if goal is not None else goals
        if targets is not None and leg_speeds_m_s is not None and (
                len(leg_speeds_m_s) != len(targets)):
            raise InputError(f"needs one speed (or None) per goal, {len(targets)}",
                             field="leg_speeds_m_s", value=len(leg_speeds_m_s))
        self.driving_plan = None
        begin, prepared = self._planning_start(start)
        params = self.driving_params
        if params is None:  # an allowance given, not read: its WP_RADIUS, the rest defaults
            assert self.allowance is not None
            params = DrivingParams(wp_radius_m=self.allowance.wp_radius_m)
        if self.corners == "placed":
            driving = plan_to_drive(
                self.map, begin, targets, clearance_m=self.clearance_m,
                params=params, planner=self.planner, prefer=self.prefer,
                order=order, return_to_start=return_to_start, return_to=return_to,
                skip_unreachable=skip_unreachable, hold_s=hold_s, prepared=prepared,
                keep_out=self._fence_keep_out())
            tour = driving.tour
        else:
            tour = plan_tour(prepared, begin, targets, planner=self.planner, order=order,
                             return_to_start=return_to_start, return_to=return_to,
                             skip_unreachable=skip_unreachable)
            driving = drive_as_planned(tour, params, corners=self.corners,
                                       planning_clearance_m=prepared.clearance_m,
                                       hold_s=hold_s)
        self.driving_plan = driving
        self.tour = tour
        self.through = self.through_source = None
        self.hold_s = hold_s
        self.skip_unreachable = skip_unreachable
        self.leg_speeds_m_s = None if leg_speeds_m_s is None else tuple(leg_speeds_m_s)
        # One goal: the route as plan() makes it; several: the legs joined (goal_indices).
        self.route = tour.legs[0].route if len(tour.legs) == 1 else tour.route
        self.warnings.extend(self.route.warnings)
        self.warnings.extend(skip.describe(len(tour.goals)) for skip in tour.skipped)
        speeds = None if leg_speeds_m_s is None else tour.per_leg(leg_speeds_m_s, None)
        self.mission = self.link.mission_for_vehicle(route_to_mission(
            self.route, self.frame, home_seq0=True, alt_m=self.alt_m, speed_m_s=self.speed_m_s,
            goal_hold_s=tour.per_leg([hold_s] * len(tour.goals), 0), leg_speeds_m_s=speeds))
        self.mission_route = MissionRoute.from_mission(
            self.mission, self.frame, begin, goals_at=self.route.goals_at,
            goal_count=len(tour.order))
        # Read afresh for every plan: home follows a disarmed rover, and settings change.
        self.read_safety()
        self._check_vehicle_fence()
        self._safety_checked = False
        return self.route

    def plan_through(self, mission: Mission, *,
                     start: Sequence[float] | None = None) -> ThroughResult:
        """Run ``mission`` (the user's own) routed around the map's obstacles from where the
        vehicle stands (or ``start``, checked as :meth:`plan` checks it), with the planning
        clearance (``clearance_m`` plus the corner allowance): every item kept, waypoints
        inserted where a leg would come too close (see :func:`~rover_nfs.mission.through.
        route_mission_through`, whose errors it raises: a mission item in an obstacle is a
        ``NoRouteError``). :attr:`route` is then what the mission drives, as one line (each
        ``DO_JUMP`` taken once), for the safety checks, the record and its picture.

        A mission that jumps for ever (or loiters for ever) never completes by itself: a
        warning says so; the run is the user's to stop (Ctrl-C, HOLD confirmed).
        """
        self.driving_plan = None
        begin, prepared = self._planning_start(start, wide=True)
        # Read first: an RTL item drives to the vehicle's home, not to the file's seq 0.
        self.read_safety()
        self._check_vehicle_fence()
        routed = self._with_vehicle_home(mission)
        result = route_mission_through(routed, prepared, self.frame,
                                       planner=self.planner, start_xy=begin)
        vehicle_mission = self.link.mission_for_vehicle(result.mission)
        if vehicle_mission is not result.mission and any(
                item.command == Command.DO_JUMP for item in result.mission.items):
            raise InputError("the vehicle numbers its mission from seq 0 without home, which "
                             "would move every DO_JUMP's target: --through runs a mission "
                             "with jumps on ArduPilot only", field="mission")
        self.tour, self.goal_numbers, self.hold_s = None, None, 0
        self.leg_speeds_m_s, self.skip_unreachable = None, False
        self.through, self.through_source = result, mission
        path = result.driven_path if len(result.driven_path) > 1 else (begin, begin)
        self.route = Route(path, result.planner, prepared.clearance_m, TourTrace(()),
                           warnings=tuple(prepared.warnings))
        self.warnings.extend(prepared.warnings)
        self.warnings.extend(result.warnings)
        self.mission = vehicle_mission
        self.mission_route = MissionRoute.from_through(result, vehicle_mission, self.frame,
                                                       begin)
        if self.mission_route.for_ever:
            self.warnings.append(
                "the mission never ends by itself (a DO_JUMP repeated for ever, or a "
                "NAV_LOITER_UNLIM): the run goes on until you stop it with Ctrl-C, which puts "
                "the rover in HOLD (confirmed by its heartbeat)")
        self._safety_checked = False
        return result

    def _with_vehicle_home(self, mission: Mission) -> Mission:
        """``mission`` with its home (seq 0) where the vehicle reports its home: ArduPilot
        keeps its own home whatever seq 0 says, and an RTL item drives there. Said in a
        warning when the two are more than a metre apart."""
        assert self.safety is not None
        home = self.safety.home
        if not mission.home_seq0 or home is None or not mission.items:
            return mission
        item = mission.items[0]
        if item.is_global and (item.lat_deg, item.lon_deg) != (0.0, 0.0):
            away_m = math.dist(self.frame.to_local(item.lat_deg, item.lon_deg),
                               self.frame.to_local(*home))
            if away_m <= 1.0:
                return mission
            self.warnings.append(
                f"the mission's home (seq 0) is {away_m:.1f} m from the vehicle's: the "
                "vehicle keeps its own, so the mission is routed (and an RTL item checked) "
                "with the vehicle's")
        moved = replace(item, lat_deg=home[0], lon_deg=home[1])
        return replace(mission, items=(moved, *mission.items[1:]))

    def _fence_keep_out(self) -> list[Polygon]:
        """With ``fence``: the map fence's exclusion polygons in the map's metres (mitred at
        their corners, so they reach further than the clearance there), for the placed
        corners' track to keep out of; the fence's circles are the obstacles' own grown."""
        if not self.fence:
            return []
        return [back_to_local(polygon.vertices, self.frame)
                for polygon in self.map_fence.polygons if not polygon.inclusion]

    def _planning_start(self, start: Sequence[float] | None, *, wide: bool = False,
                        ) -> tuple[Point, PreparedMap]:
        """Where the plan starts, checked (see :meth:`plan`), and the map prepared for the
        planning clearance (the corner allowance read from the vehicle unless known);
        ``wide``: with ``WP_RADIUS`` added whatever :attr:`corners` says (a mission of one's
        own: its waypoints are the user's, not placed)."""
        if self.allowance is None:
            self.corner_allowance()
        fix = self.vehicle_fix()
        here = check_vehicle_on_map(self.map, fix, clearance_m=self.clearance_m)
        clearance, note = self._clearance_and_note("wide" if wide else self.corners)
        self.prepared = prepared = prepare(self.map, clearance, clearance_note=note)
        if start is None:
            self._check_planning_start(here)
            return here, prepared
        begin = (float(start[0]), float(start[1]))
        check_start_near_vehicle(begin, here, tolerance_m=self.run_config.start_tolerance_m)
        return begin, prepared

    # -- the vehicle's own safety state --------------------------------------------------------

    def read_safety(self) -> VehicleSafety:
        """Read the vehicle's fence, rally points, failsafe and fence parameters and home."""
        self.safety = read_vehicle_safety(self.link, transfer=self.transfer)
        self.vehicle_params.update(self.safety.params)
        # A serial link that drops out says what the vehicle does meanwhile.
        base: Any = self.link.connection
        while hasattr(base, "connection"):  # the record's log, forwards: wrappers
            base = base.connection
        if hasattr(base, "failsafe_note"):
            base.failsafe_note = self.safety.while_link_lost()
        return self.safety

    @property
    def map_fence(self) -> Fence:
        """The map as a geofence (boundary and obstacles grown by ``clearance_m``), fitted to
        the vehicle's fence storage (its ``BRD_SD_FENCE``, read with its safety state; else
        ArduPilot's 672 bytes): what was simplified is in :attr:`fence_notes`. For a map read
        from the vehicle's fence, that fence as it is."""
        if self.vehicle_fence is not None:
            return self.vehicle_fence
        if self._map_fence is None:
            # Planning reads it before the safety state (its zones are what placed corners
            # keep out of): the storage it must fit is then asked for on its own.
            params = (self.safety.params if self.safety is not None
                      else read_params_if_present(self.link, ["BRD_SD_FENCE"]))
            fitted = fit_map_fence(self.map, clearance_m=self.clearance_m, frame=self.frame,
                                   capacity=FenceCapacity.from_params(params),
                                   without_fence="leave out --fence")
            self._map_fence = fitted.fence
            self.fence_notes = fitted.notes
        return self._map_fence

    def _check_vehicle_fence(self) -> None:
        """A map read from the vehicle's fence stands only while the vehicle holds that fence:
        one changed since (another ground station wrote its own) is refused."""
        assert self.safety is not None
        if self.vehicle_fence is None or self.safety.fence == self.vehicle_fence:
            return
        raise MapError("the vehicle's fence changed after it was read as the map (another "
                       f"ground station wrote one?): it now holds "
                       f"{_zone_words(self.safety.fence)}, the map was read from "
                       f"{_zone_words(self.vehicle_fence)}; run "
                       "again to plan on the fence it holds now", source=self.map.name,
                       field="fence")

    @property
    def run_safety(self) -> VehicleSafety:
        """The vehicle's safety state as this run leaves it (the map's fence with ``fence``,
        HOLD actions with ``fence_action``/``failsafe_action`` ``"hold"``)."""
        if self.safety is None:
            raise RuntimeError("plan() first: the vehicle's safety state is read when planning")
        return self.safety.for_run(
            fence=self.map_fence if self.fence else None,
            fence_kept=self.vehicle_fence is not None,
            fence_action=HOLD_ACTION if self.fence_action == "hold" else None,
            failsafe_action=HOLD_ACTION if self.failsafe_action == "hold" else None)

    def check_safety(self) -> list[str]:
        """Check the planned route against :attr:`run_safety` (see
        :func:`~rover_nfs.run.safety.check_before_arming`): raises ``UnsafeRunError`` (exit
        code 12) unless ``force``; returns the warnings (also added to ``warnings``)."""
        if self.route is None:
            raise RuntimeError("plan() first: there is no route to check")
        found = check_before_arming(self.run_safety, self.map, self.route.points, self.frame,
                                    force=self.force)
        self.warnings.extend(w for w in found if w not in self.warnings)
        self._safety_checked = True
        return found

    def _check_planning_start(self, here: Point) -> None:
        """The route is planned further from the obstacles than the vehicle must keep (the
        corner allowance, mitred corners): a vehicle standing in that margin (stopped in a cut
        corner) is clear of the obstacles but cannot be a route's start."""
        assert self.prepared is not None
        try:
            self.prepared.check_endpoint("the vehicle's position", here)
        except NoRouteError as error:
            # The error says the planning clearance and what it is made of (the prepared
            # map's clearance_note): here only why that stops the run, and the fixes.
            raise VehiclePositionError(
                f"{error}: a route keeps its clearance from every obstacle (mitred at "
                "corners), so it cannot start where the vehicle stands; drive it clear first, "
                "or plan with a smaller clearance or WP_RADIUS") from None

    @property
    def acceptance_radius_m(self) -> float:
        """Within this distance of a waypoint Rover counts it reached (its ``WP_RADIUS``)."""
        if self.allowance is not None and self.allowance.wp_radius_m > 0:
            return self.allowance.wp_radius_m
        return self.run_config.acceptance_radius_m

    @property
    def goal_distance_m(self) -> float | None:
        """Metres from the route's start to its farthest goal in a straight line (``None``: no
        plan): with one goal, to that goal."""
        if self.route is None:
            return None
        start = self.route.points[0]
        if self.through is not None and self.mission_route is not None:
            goals = self.mission_route
            return max(math.dist(start, goals.goal_xy_of(k)) for k in range(goals.goal_count))
        return max(math.dist(start, self.route.points[at]) for at in self.route.goals_at)

    @property
    def already_at_goal(self) -> bool:
        """Every goal is within the acceptance radius of the start: there is nothing to drive
        (Rover would count each waypoint reached where it stands)."""
        if self.through is not None:
            return False  # the user's mission runs as given: its items and holds too
        away = self.goal_distance_m
        return away is not None and away <= self.acceptance_radius_m

    def goal_number(self, visit: int) -> int:
        """The number, as the user knows it, of the goal visited ``visit``-th (1 for the
        first): its place in the goals as given, or :attr:`goal_numbers`'."""
        if self.tour is None or not 1 <= visit <= len(self.tour.order):
            return visit
        index = self.tour.order[visit - 1]
        numbers = self.goal_numbers
        return numbers[index] if numbers is not None and index < len(numbers) else index + 1

    def upload(self, *, verify: bool = True,
               progress: Callable[[Any], None] | None = None) -> list[UploadReport]:
        """Upload the mission (and with ``fence`` the map as a geofence) by ``transfer``;
        verified by read-back unless ``verify`` is False (by MAVFTP always)."""
        if self.mission is None:
            raise RuntimeError("plan() first: there is no mission to upload")
        if not self._safety_checked:
            self.check_safety()
        assert self.safety is not None  # read by plan()
        self.uploads = [self.link.upload(self.mission, verify=verify, progress=progress,
                                         transfer=self.transfer)]
        # The stopping actions go first, so that the fence is never enabled with the old one.
        for name, choice in (("FENCE_ACTION", self.fence_action),
                             ("FS_ACTION", self.failsafe_action)):
            if choice == "hold":
                self.param_changes.set(name, HOLD_ACTION, before=self.safety.value(name))
        if self.fence:
            if self.vehicle_fence is None:  # the vehicle's own fence is the map: it stays
                self.uploads.append(self.link.upload(
                    self.map_fence.to_mission(), verify=verify, progress=progress,
                    transfer=self.transfer))
            self.param_changes.set("FENCE_ENABLE", 1.0,
                                   before=self.safety.value("FENCE_ENABLE"))
        return self.uploads

    def start(
        self,
        *,
        on_event: Callable[[Event], None] | None = None,
        on_tick: Callable[[RunSequencer], None] | None = None,
        stop_requested: Callable[[], bool] | None = None,
    ) -> RunResult:
        """Wait until the vehicle is ready, set the mission's first item, arm, switch to AUTO,
        and follow the mission to its end, a stop (Ctrl-C or ``stop_requested()``), or a
        failure. ``on_event`` gets each :class:`~rover_nfs.run.sequencer.Event` (``print``
        shows them as sentences); ``on_tick`` the sequencer, on every turn of the loop.

        A goal within the acceptance radius of the start needs no driving: the result is
        "complete" at once, and the vehicle is not armed.
        """
        if self.mission is None or self.mission_route is None:
            raise RuntimeError("plan() and upload() first")
        if not self._safety_checked:
            self.check_safety()
        if self.already_at_goal:
            return RunResult("complete", None, f"already at the goal ({self.goal_distance_m:.1f} m "
                             f"from it, within {self.acceptance_radius_m:g} m)", 0.0)
        sequencer = RunSequencer(
            target_system=self.link.vehicle.system_id,
            target_component=self.link.vehicle.component_id,
            route=self.mission_route,
            first_item_seq=1 if self.mission.home_seq0 else 0,
            config=replace(self.run_config, acceptance_radius_m=self.acceptance_radius_m),
            last_item_seq=len(self.mission.items) - 1,
        )
        self.sequencer = sequencer
        # From the first command on, the vehicle may move: until the run has come to its
        # verdict, leaving this object holds it.
        self.may_be_driving = True
        self.rover_known_stopped = False
        with stop_signals():  # SIGTERM and SIGHUP stop the run as Ctrl-C does
            result = run_sequencer(self.link, sequencer, frame=self.frame, on_event=on_event,
                                   on_tick=on_tick, stop_requested=stop_requested)
        self.may_be_driving = False
        # At its goal, seen in HOLD, or disarmed by its last heartbeat: it is not driving.
        self.rover_known_stopped = (result.outcome == "complete" or result.holding
                                    or not sequencer.state.armed)
        return result

    def stop(self, *, timeout_s: float = 10.0) -> None:
        """HOLD now (outside :meth:`start`, e.g. from a script's own error handling)."""
        hold(self.link, timeout_s=timeout_s)

    def open_record(self, directory: str | Path, *, overwrite: bool = False,
                    map_source: str | Path | None = None) -> RunRecord:
        """Begin a run record in ``directory`` now, before anything moves: the map (and its
        file ``map_source``, if given) is saved, and from here on every message on the link
        goes into ``telemetry.tlog`` and every position into ``track.csv``. An existing folder
        that is not empty is refused (:class:`~rover_nfs.errors.InputError`) unless
        ``overwrite``. :meth:`write_record` finishes it; so does leaving the ``with`` block,
        whatever ended it (the record is then marked partial, with the exception)."""
        record = RunRecord.create(directory, overwrite=overwrite)
        record.save_map(self.map, map_source)
        record.attach(self)
        record.begin_track()
        self.record = record
        return record

    def write_record(self, directory: str | Path, result: RunResult, *,
                     overwrite: bool = False, **summary: Any) -> dict[str, Path]:
        """Finish the run record of ``result`` in ``directory`` (the one :meth:`open_record`
        began, or a new one: a folder that exists and is not empty is refused unless
        ``overwrite``); returns its files by part (``summary``, ``plan``, ``mission``,
        ``track_csv``, ``picture``, ...). ``summary``: more fields for ``summary.json``."""
        record = self.record
        if record is None or record.finished or (
                record.directory.resolve() != Path(directory).resolve()):
            record = RunRecord.create(directory, overwrite=overwrite)
            record.save_map(self.map, None)
        return record.finish(self, result=result, extra=summary)


def _zone_words(fence: Fence) -> str:
    count = len(fence.polygons) + len(fence.circles)
    return f"{count} zone{'s' if count != 1 else ''}"


def _action_choice(value: str, name: str) -> str:
    if value not in ACTION_CHOICES:
        raise InputError(f"expected one of {', '.join(ACTION_CHOICES)}", field=name, value=value)
    return value

