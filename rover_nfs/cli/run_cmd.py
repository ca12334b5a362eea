"""``rover-nfs run``: from a map to a rover that has driven the route."""

from __future__ import annotations

import argparse
import contextlib
import functools
import math
import sys
from collections.abc import Callable
from typing import Any

from rover_nfs.cli.arguments import (
    DEFAULT_CLEARANCE_M,
    add_corner_arguments,
    latlon,
    load_map_argument,
    metres,
    output_directory,
    point_xy,
    speed_m_s,
)
from rover_nfs.cli.exit_codes import ExitCode, exit_code_for
from rover_nfs.cli.goals import (
    GoalUsageError,
    PlacedGoal,
    TourRequest,
    add_goal_arguments,
    add_tour_arguments,
    tour_request,
)
from rover_nfs.cli.map_source import MAP_HELP, VEHICLE_MAP, download_map, is_vehicle_map
from rover_nfs.cli.output import say
from rover_nfs.cli.plan_cmd import UsageError, usage_error
from rover_nfs.cli.through_cmd import (
    RUN_EXCLUDED,
    check_through_options,
    mission_file_named,
    read_through,
    through_warnings,
)
from rover_nfs.cli.transfer_common import (
    ProgressBars,
    add_link_arguments,
    add_transfer_argument,
    open_link,
    positive_number,
)
from rover_nfs.errors import ErrorKind, InputError, LinkError, MapError, RoverNfsError
from rover_nfs.interrupts import Interrupted, cause_of, shielded
from rover_nfs.link.forward import parse_forward
from rover_nfs.maps.model import Map
from rover_nfs.mission import Plan
from rover_nfs.planning import Planner
from rover_nfs.planning.corner_place import TRACK_MARGIN_M
from rover_nfs.run.driver import RunResult
from rover_nfs.run.field import ACTION_CHOICES, FieldRun
from rover_nfs.run.position import describe_xy
from rover_nfs.run.progress import format_progress
from rover_nfs.run.record import RunRecord
from rover_nfs.run.record.resume import RemainingGoals, read_remaining
from rover_nfs.run.sequencer import (
    Event,
    GoalReached,
    MissionComplete,
    RunConfig,
    RunFailed,
    RunSequencer,
    Stopped,
)

DESCRIPTION = """\
Drive a rover across MAP: wait for the vehicle on --connect, check where it stands (on the map,
inside its boundary, clear of every obstacle), take its position as the start (or --start,
which must be within --start-tolerance of it), plan a route to the goal, upload it as a
mission (and with --fence the map as a geofence), verify it by read-back, wait until the
vehicle is ready, set the mission's first item as current (a finished or interrupted run
leaves the vehicle at another), arm, switch to AUTO, confirm from the vehicle's reports that
it drives the new mission, and follow it to the goal with a progress line.

Several goals (--goal and --goal-latlon, repeated and mixed, in the order given) are one
mission: the legs between them are planned from where the rover stands, with --return back to
the start and --hold S seconds at each goal (--skip-unreachable drops a goal that cannot be
reached, with a warning). The progress line shows the goal being driven to (goal 2/3); each goal
reached is printed (time and position) and kept in the record, and a hold at a goal is no stall.
A run that did not reach every goal says which it reached; --resume RECORD continues with the
goals that run did not reach, in its order, with its hold, return (to where that run started)
and speeds, from where the rover stands now (refused, exit code 3, when RECORD is no run record,
its map is not this one, or every goal was reached).

With --through MISSION (a .waypoints, .txt or .plan mission, from Mission Planner or
QGroundControl), the rover runs that mission instead: every item kept, in order, with
NAV_WAYPOINTs inserted where a leg, a DO_JUMP's leg or a loiter would come too close to an
obstacle, routed from where the rover stands (as `mission --through` does; the summary of what
was inserted where is printed before the upload). Its goals are the mission's own items that
drive to a position (each reported once, at its first visit; the inserted waypoints are none).
A DO_JUMP loop makes the distance left unknown (the progress line says so) and the end is the
vehicle's word once the last lap is under way; a mission that jumps for ever never ends by
itself (a warning says so before arming: stop it with Ctrl-C). Holds, NAV_LOITER_TIME and
NAV_DELAY are waited out without counting as a stall. The goal and tour options, --speed and
--resume are refused with it (exit code 2); an item in an obstacle is exit code 4, before
anything is uploaded.

Rover blends each corner, cutting it by up to WP_RADIUS. The route's legs are planned at
--clearance plus 0.2 m, and each corner is placed (pushed out along its bisector) so that the
track Rover drives through it, worked out from the vehicle's own parameters (WP_SPEED,
WP_RADIUS, ATC_ACCEL_MAX, ATC_TURN_MAX_G, ...), keeps --clearance; runs of small corners (a
circle drawn as a polygon) are merged; --prefer picks between near-equal routes. Where no
placed route keeps it (a narrow gap), the route is planned at --clearance plus WP_RADIUS, as
--corners wide does everywhere. The driving time the model expects is printed with the route
and kept in the record beside the time driven. --wp-radius sets WP_RADIUS on the vehicle
first. A --through mission is routed at --clearance plus WP_RADIUS.

The end is taken from every signal the vehicle gives (last waypoint reached, mission
complete, position within WP_RADIUS of the goal), so one lost message does not hide it. No
progress along the route for --stall-timeout seconds while standing still (or for
--no-progress-timeout seconds at any speed) puts the rover in HOLD and ends the run with exit
code 11; so do Ctrl-C (130), SIGTERM (143), SIGHUP (129), an output nobody reads any more
(141), a link silent for --link-timeout seconds (5), and an error the vehicle reports (8).
A run record is opened before the vehicle is contacted and finished whatever the end, in
--record DIR (refused if it exists and is not empty) or in a new runs/<date-time> folder:
the map, the plan, the mission and fence uploaded, a telemetry log (telemetry.tlog, as
MAVProxy writes it), the driven track (CSV, streamed as it is driven; GPX, KML), a picture,
and summary.json (how it ended, distance and time driven, ...).

Before anything is uploaded, the vehicle's own safety state is read and printed: the fence it
holds (FENCE_ENABLE, FENCE_TYPE, FENCE_ACTION, FENCE_RADIUS, FENCE_MARGIN), its failsafes
(FS_ACTION, FS_GCS_ENABLE, FS_THR_ENABLE, FS_TIMEOUT), home and rally points. The run is refused
(exit code 12, nothing armed) when the vehicle's enabled fence would stop the route (without
--fence it stays on the vehicle), when the vehicle stands outside the map's fence (--fence),
or when a fence or failsafe action that drives a straight line to home or the nearest rally
point (RTL) would drive through an obstacle from some part of the route: --fence-action hold
and --failsafe-action hold set a stopping action for the run, --force runs anyway. Every
parameter the run sets (WP_RADIUS, FENCE_ENABLE, FENCE_ACTION, FS_ACTION) is put back at the
end unless --keep-params, or the rover may still be moving (then they are left, and said so).
"""

EPILOG = """\
exit codes:
  0 every goal reached (or already there), 2 bad arguments, 3 bad map (or a --resume
  RECORD that cannot be resumed), 4 no route, 5 link lost or vehicle silent, 6 vehicle
  refused (upload, current item, arming, AUTO),
  7 read-back differs, 8 vehicle fault during the run (left AUTO or disarmed by itself, an
  error it reported), 9 fence breach, 10 the vehicle is not where the run assumes (off the
  map, outside its boundary, in or near an obstacle, away from --start, no position fix),
  11 no progress (stalled, or in AUTO without running the mission; rover in HOLD),
  12 the vehicle's own fence or failsafe would make the run unsafe (its enabled fence breached
  by the route, the vehicle outside the map's fence, RTL's straight line through an obstacle;
  nothing armed: see --fence, --fence-action, --failsafe-action, --force),
  130 stopped by Ctrl-C, 143 by SIGTERM, 129 by SIGHUP (the terminal or ssh session
  closed), 141 because the output was closed (| head, a tee that died): each with the rover
  in HOLD, confirmed by its heartbeat; 1 internal error

examples:
  rover-nfs run field.json --connect tcp:127.0.0.1:5760 --goal 120,40 --clearance 1.5
  rover-nfs run field.json --connect tcp:127.0.0.1:5760 --goal 40,10 --goal 120,40 \
      --goal 60,80 --hold 10 --return
  rover-nfs run field.json --connect tcp:127.0.0.1:5760 --resume runs/20261222-101500
  rover-nfs run field.json --connect tcp:127.0.0.1:5760 --through patrol.waypoints \
      --clearance 1.5
  rover-nfs run field.json --connect /dev/ttyUSB0,57600 --goal-latlon -35.3621,149.1662 --fence \
      --fence-action hold
"""


def forward_url(text: str) -> str:
    """``--forward``: a forward URL (see :mod:`rover_nfs.link.forward`)."""
    try:
        parse_forward(text)
    except LinkError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The planning and run options that ``run`` and ``demo`` share."""
    parser.add_argument("--forward", action="append", type=forward_url, metavar="URL",
                        help="also share the vehicle with another ground station, as "
                             "MAVProxy's --out (repeatable): udpout:HOST:PORT sends to one "
                             "listening (QGroundControl and Mission Planner on UDP 14550), "
                             "udp:HOST:PORT listens, tcpin:HOST:PORT serves, tcp:HOST:PORT "
                             "connects. It sees the vehicle's messages and its own reach the "
                             "vehicle: it can watch the run and take over (a mode change ends "
                             "the run as the vehicle's own). One that cannot be opened stops "
                             "the run before anything moves (exit 5); one that goes later is "
                             "dropped with a warning")
    parser.add_argument("--planner", choices=[p.value for p in Planner], default="nfs",
                        help="planner (default: nfs)")
    parser.add_argument("--clearance", type=metres, default=DEFAULT_CLEARANCE_M, metavar="M",
                        help="metres the driven track keeps from every obstacle and the "
                             f"boundary (default: {DEFAULT_CLEARANCE_M:g})")
    parser.add_argument("--speed", type=speed_m_s, metavar="M/S",
                        help="driving speed (a DO_CHANGE_SPEED item; default: the vehicle's "
                             "WP_SPEED)")
    parser.add_argument("--wp-radius", type=metres, metavar="M",
                        help="set the vehicle's WP_RADIUS first (default: keep its own)")
    add_corner_arguments(parser, corners_default="placed", choices=("placed", "wide"))
    parser.add_argument("--link-timeout", type=positive_number, default=5.0, metavar="S",
                        help="seconds without a heartbeat that count as a lost link (default: 5)")
    parser.add_argument("--ready-timeout", type=positive_number, default=90.0, metavar="S",
                        help="seconds the vehicle may take to be ready for AUTO (default: 90)")
    defaults = RunConfig()
    parser.add_argument("--stall-timeout", type=positive_number, metavar="S",
                        default=defaults.stall_timeout_s,
                        help="seconds without progress along the route while slower than "
                             f"{defaults.stall_speed_m_s:g} m/s before HOLD "
                             f"(default: {defaults.stall_timeout_s:g})")
    parser.add_argument("--no-progress-timeout", type=positive_number, metavar="S",
                        default=defaults.no_progress_timeout_s,
                        help="seconds without progress at any speed before HOLD "
                             f"(default: {defaults.no_progress_timeout_s:g})")
    parser.add_argument("--fence-action", choices=ACTION_CHOICES, default="keep",
                        help="hold: set FENCE_ACTION 2 (HOLD) for the run, so that a fence "
                             "breach stops the rover instead of driving it home in a straight "
                             "line (put back afterwards; default: keep the vehicle's)")
    parser.add_argument("--failsafe-action", choices=ACTION_CHOICES, default="keep",
                        help="hold: set FS_ACTION 2 (HOLD) for the run, likewise for the GCS "
                             "and throttle failsafes (default: keep the vehicle's)")
    parser.add_argument("--force", action="store_true",
                        help="run even when the vehicle's fence or failsafe makes it unsafe "
                             "(exit code 12 otherwise); the reasons are printed as warnings")
    parser.add_argument("--keep-params", action="store_true",
                        help="leave the parameters the run sets (WP_RADIUS, FENCE_ENABLE, "
                             "FENCE_ACTION, FS_ACTION) as set, instead of putting them back")


def run_config(args: argparse.Namespace) -> RunConfig:
    """The run's bounds from the options :func:`add_run_arguments` added."""
    tolerance_m = getattr(args, "start_tolerance", None)
    return RunConfig(link_timeout_s=args.link_timeout, ready_timeout_s=args.ready_timeout,
                     stall_timeout_s=args.stall_timeout,
                     no_progress_timeout_s=args.no_progress_timeout,
                     start_tolerance_m=tolerance_m if tolerance_m is not None
                     else RunConfig.start_tolerance_m)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "run", help="plan, upload, start and follow a mission on a rover",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("map", metavar="MAP", help=MAP_HELP)
    add_goal_arguments(parser)
    add_tour_arguments(parser)
    parser.add_argument("--through", metavar="MISSION",
                        help="run this mission (.waypoints, .txt or .plan) instead of planning "
                             "to goals: every item kept, waypoints inserted where a leg comes "
                             "closer than the planning clearance to an obstacle (no goal or "
                             "tour option, --speed or --resume with it)")
    parser.add_argument("--resume", metavar="RECORD",
                        help="continue the run recorded in RECORD (its record folder) with the "
                             "goals it did not reach, in its order, with its --hold, --return "
                             "and speeds, from where the rover is now (no goal options then)")
    start = parser.add_mutually_exclusive_group()
    start.add_argument("--start", type=point_xy, metavar="X,Y",
                       help="start in metres (default: where the vehicle is); it must be "
                            "where the vehicle is, within --start-tolerance")
    start.add_argument("--start-latlon", type=latlon, metavar="LAT,LON",
                       help="start in degrees (the same check)")
    parser.add_argument("--start-tolerance", type=positive_number, metavar="M",
                        default=RunConfig().start_tolerance_m,
                        help="metres the vehicle may stand from the start "
                             f"(default: {RunConfig().start_tolerance_m:g})")
    parser.add_argument("--fence", action="store_true",
                        help="also upload the map as a geofence and enable it")
    parser.add_argument("--record", metavar="DIR", type=output_directory,
                        help="run record folder: created if missing, refused if it holds "
                             "anything; the folder it is in must exist (default: a new "
                             "runs/<date-time>, with -2, -3, ... if that exists)")
    add_run_arguments(parser)
    add_link_arguments(parser)
    add_transfer_argument(parser)
    parser.set_defaults(handler=functools.partial(run, parser=parser))


class ProgressLine:
    """The progress display: one line, redrawn in place on a terminal, every 5 s otherwise."""

    def __init__(self, *, quiet: bool, clock: Callable[[], float],
                 goal_number: Callable[[int], int] = lambda visit: visit) -> None:
        self.quiet = quiet
        self.clock = clock  # the link's: the one the run's times are in
        #: The goal's number as the user knows it, by its place in the visiting order.
        self.goal_number = goal_number
        self.tty = sys.stdout.isatty()
        self._last_print_s = -math.inf
        self.driving_since_s: float | None = None

    def event(self, event: Event) -> None:
        if self.quiet and not isinstance(event, (MissionComplete, Stopped, RunFailed)):
            return  # quiet: no progress, but the verdict
        if isinstance(event, GoalReached) and event.goals == 1:
            return  # the end says it
        self.clear()
        print(self.describe(event), flush=True)

    def describe(self, event: Event) -> str:
        """The event in words; a goal with when (into the drive) and where it was reached."""
        if not isinstance(event, GoalReached):
            return str(event)
        when = ""
        if self.driving_since_s is not None:
            minutes, seconds = divmod(int(max(event.time_s - self.driving_since_s, 0.0)), 60)
            when = f" at {minutes:02d}:{seconds:02d}"
        where = ""
        if event.position_xy is not None and event.distance_m is not None:
            where = (f", rover at {describe_xy(event.position_xy)} m, {event.distance_m:.1f} m "
                     "from it")
        number = self.goal_number(event.number)
        # Goals visited in another order than given (--order, a run that resumes another and
        # keeps its numbers): the goal's own number, then its place in this run's order.
        head = (f"goal {number}/{event.goals}" if number == event.number
                else f"goal {number} (visit {event.number}/{event.goals})")
        return f"{head} reached{when}{where} ({event.how}){event.hold_words}"

    def tick(self, sequencer: RunSequencer) -> None:
        self.driving_since_s = sequencer.driving_since_s
        if self.quiet or sequencer.driving_since_s is None or sequencer.finished:
            return
        now_s = self.clock()
        if now_s - self._last_print_s < (0.2 if self.tty else 5.0):
            return
        self._last_print_s = now_s
        phase = sequencer.phase.value
        hold = sequencer.goals.hold if sequencer.goals is not None else None
        held = sequencer.goals.held_item if sequencer.goals is not None else None
        if hold is not None:
            phase = f"holding {hold[1]:g} s at goal {self.goal_number(hold[0])}"
        elif held is not None:
            phase = (f"holding {held[1]:g} s at item {held[0]}" if math.isfinite(held[1])
                     else f"holding at item {held[0]} (until stopped)")
        goal = sequencer.goal_number
        route = sequencer.route
        line = format_progress(waypoint=sequencer.waypoint_number,
                               waypoints=sequencer.waypoint_count,
                               left_m=sequencer.distance_left_m,
                               speed_m_s=sequencer.state.speed_m_s,
                               elapsed_s=now_s - sequencer.driving_since_s,
                               phase=phase, goals=sequencer.goal_count,
                               goal=goal if goal is not None else sequencer.goal_count,
                               left_unknown=None if route is None else route.left_unknown)
        if self.tty:
            print("\r" + line, end="", flush=True)
        else:
            print(line, flush=True)

    def clear(self) -> None:
        """Wipe the progress line (on a terminal) before other output."""
        if self.tty:
            print("\r\033[K", end="")


def _start(args: argparse.Namespace, run: FieldRun) -> tuple[float, float] | None:
    """``--start`` (metres) or ``--start-latlon`` (degrees, in the map's frame)."""
    if args.start_latlon is not None:
        x, y = run.frame.to_local(*args.start_latlon)
        return (float(x), float(y))
    point: tuple[float, float] | None = args.start
    return point


def _tour(args: argparse.Namespace, map_: Map) -> TourRequest:
    """The goals (``--goal``, ``--goal-latlon``, none: the map's) and how to visit them."""
    try:
        return tour_request(args, map_, map_source=args.map)
    except GoalUsageError as error:
        raise InputError(str(error), field="goal") from None


def _resumed_tour(args: argparse.Namespace, remaining: RemainingGoals) -> TourRequest:
    """The goals a record's run left, as the goal options would give them."""
    goals = tuple(PlacedGoal(goal.xy, f"goal {goal.number}") for goal in remaining.goals)
    return TourRequest(goals=goals, returns=remaining.returns,
                       skip_unreachable=remaining.skip_unreachable, hold_s=remaining.hold_s,
                       leg_speeds_m_s=tuple(goal.speed_m_s for goal in remaining.goals))


def _check_resume_alone(args: argparse.Namespace) -> None:
    """``--resume`` is refused alongside goal or tour options: the record says what they
    were."""
    given = [name for name, asked in (
        ("--goal/--goal-latlon", bool(args.goals)), ("--return", args.return_to_start),
        ("--hold", args.hold != 0), ("--skip-unreachable", args.skip_unreachable),
        ("--visit", bool(args.visit)), ("--order", args.order != "given")) if asked]
    if given:
        raise InputError(f"--resume continues the goals, order, hold and way back of the run "
                         f"it resumes: drop {', '.join(given)}", field="--resume",
                         value=args.resume)


def _check_same_map(record: RunRecord, remaining: RemainingGoals, map_source: str) -> None:
    if remaining.map_sha256 is not None and remaining.map_sha256 == record.map_sha256:
        return
    raise InputError(
        f"the run in {remaining.record} drove another map (SHA-256 "
        f"{remaining.map_sha256 or 'not recorded'}; {map_source} is "
        f"{record.map_sha256 or 'not known'}): its goals belong to that map",
        source=str(remaining.record / "summary.json"), field="map.sha256")


def execute(run: FieldRun, args: argparse.Namespace, *, record: RunRecord,
            start: tuple[float, float] | None, goal: tuple[float, float] | None = None,
            tour: TourRequest | None = None, summary: dict[str, Any] | None = None,
            return_to: tuple[float, float] | None = None,
            through: Plan | None = None) -> int:
    """Plan, upload, start, follow and record: what ``run`` and ``demo`` both do.

    ``tour``: the goals and how to visit them (default: ``goal``, or the map's goal), and
    ``return_to`` where its way back ends (default: the start); ``through``: the user's
    mission to run instead (``--through``); ``summary``: more fields for ``summary.json``.

    ``record`` is written as the run goes and finished whatever the end: from the run's
    result, or, when anything raised (Ctrl-C twice, a lost link, a bug), from the exception,
    which then goes on up. The parameters the run set are put back at the end, however it
    ends, once the vehicle is held or at its goal (said on the output).
    """
    run.force, run.keep_params = args.force, args.keep_params
    run.fence_action, run.failsafe_action = args.fence_action, args.failsafe_action
    try:
        result = _plan_upload_follow(run, args, record, start=start, goal=goal, tour=tour,
                                     return_to=return_to, through=through)
    except BaseException as error:
        try:
            run.close()  # the vehicle held first, if the run may have left it driving
        finally:
            _say_restored(run)
            # The record says how that went. It is finished part by part, each guarded;
            # should it fail all the same, the run's own exception is the one that goes on.
            with contextlib.suppress(Exception):
                _finish_record(run, record, error=error, exit_code=_exit_code_of(error),
                               extra=summary)
        raise
    if run.param_changes.changes:
        with shielded():
            run.restore_params()
        _say_restored(run)
    if result.kind is ErrorKind.LINK and not result.holding and run.safety is not None:
        say(f"note: {run.safety.while_link_lost()}")
    code = (ExitCode.OK if result.outcome == "complete"
            else exit_code_for(result.kind, result.stop_cause))
    _finish_record(run, record, result=result, exit_code=code, extra=summary)
    if result.goal_count > 1 and result.outcome != "complete":
        say(_goals_said(run, result, record), on_stdout=True)
    if result.outcome == "complete" and not run.already_at_goal:
        waypoints = len(run.route.points) - 1 if run.route is not None else 0
        if run.through is not None and run.mission_route is not None:
            waypoints = run.mission_route.waypoint_count  # the route's points draw arcs too
        plural = "s" if waypoints != 1 else ""
        goals = f"{result.goal_count} goals" if result.goal_count > 1 else "goal"
        line = (f"done: {goals} reached, {waypoints} waypoint{plural} in "
                f"{result.driving_s or 0:.1f} s")
        if run.driving_plan is not None:
            expected_s = run.driving_plan.time_s
            speedup = getattr(args, "speedup", None)  # the demo's simulated rover runs faster
            line += (f" (expected {expected_s:.1f} s)" if not speedup or speedup == 1 else
                     f" (expected {expected_s:.1f} s of driving: {expected_s / speedup:.1f} s "
                     f"at the simulated rover's speed-up {speedup:g})")
        seqs = set(run.mission_route.waypoint_seqs) if run.mission_route is not None else set()
        reported = len(seqs.intersection(result.reached))
        if reported < waypoints:
            line += (f" ({reported} of them reported reached by the vehicle, the rest lost on "
                     f"the link; the end was seen because {result.how})")
        say(line, on_stdout=True)  # the run's verdict stands, whoever still reads it
    return code


def _goals_said(run: FieldRun, result: RunResult, record: RunRecord) -> str:
    """Which goals a run that did not complete reached, and which not, by their numbers."""
    count = result.goal_count
    reached = [run.goal_number(event.number) for event in result.goals]
    missed = [run.goal_number(visit) for visit in range(len(result.goals) + 1, count + 1)]
    said = ", ".join(map(str, reached)) if reached else "none"
    line = f"goals reached: {said} of {count}"
    if missed:
        line += f"; not reached: {', '.join(map(str, missed))}"
        if run.through is None:  # a mission of one's own is run again as it is
            line += f" (continue with --resume {record.directory})"
    return line


def _say_restored(run: FieldRun) -> None:
    """What became of the parameters the run set (put back, kept, or not put back)."""
    report = run.restore_report
    if report is None:
        return
    lines = report.lines()
    if report.restored:
        say(lines[0], on_stdout=True)
    for line in lines[1 if report.restored else 0:]:
        say(f"warning: {line}")


def _plan_upload_follow(run: FieldRun, args: argparse.Namespace, record: RunRecord, *,
                        start: tuple[float, float] | None, goal: tuple[float, float] | None,
                        tour: TourRequest | None,
                        return_to: tuple[float, float] | None,
                        through: Plan | None = None) -> RunResult:
    quiet = getattr(args, "quiet", False)
    run.corner_allowance(wp_radius_m=args.wp_radius)
    if through is not None:
        with mission_file_named(args.through):
            run.plan_through(through.mission, start=start)
        run.warnings.extend(through_warnings(through))
        route = run.route
        assert route is not None
    elif tour is None:
        route = run.plan(start=start, goal=goal)
    else:
        speeds = tour.leg_speeds_m_s if any(v is not None for v in tour.leg_speeds_m_s) else None
        route = run.plan(start=start, goals=tour.points, return_to_start=tour.returns,
                         skip_unreachable=tour.skip_unreachable, order=tour.order,
                         hold_s=tour.hold_s, leg_speeds_m_s=speeds, return_to=return_to)
    record.save_plan(run)
    for warning in run.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    fix = run.fix
    if fix is not None:
        print(f"vehicle at {fix.describe()}, "
              f"{describe_xy(route.points[0])} m on the map")
    waypoints = len(route.points) - 1
    planned = _planned_with(run)
    if run.driving_plan is not None:
        planned += f"; {run.driving_plan.describe()}"
    legs = run.tour.legs if run.tour is not None else ()
    goals = len(run.tour.order) if run.tour is not None else 1
    hold = (f", holding {run.hold_s} s at {'each' if goals > 1 else 'the'} goal"
            if run.hold_s else "")
    if run.through is not None:
        for line in _through_lines(run):
            print(line)
    elif len(legs) > 1:
        print(f"route: {goals} goal{'s' if goals != 1 else ''}, {waypoints} waypoints, "
              f"{route.length_m:.1f} m ({route.planner}){hold}, {planned}")
        for line in _leg_lines(run):
            print(line)
    else:
        print(f"route: {waypoints} waypoint{'s' if waypoints != 1 else ''} "
              f"({len(route.points) - 2} corners), {route.length_m:.1f} m ({route.planner})"
              f"{hold}, {planned}")
    for line in run.run_safety.describe():
        print(line)
    for line in run.fence_notes:  # made by run_safety, with the map's fence
        print(line)
    if run.already_at_goal:
        several = len(legs) > 1
        reason = (f"already at {'every' if several else 'the'} goal: "
                  f"{run.goal_distance_m:.1f} m from {'the farthest' if several else 'it'}, "
                  f"within WP_RADIUS {run.acceptance_radius_m:g} m")
        print(f"{reason}; nothing to drive (not uploaded, not armed)")
        return RunResult("complete", None, reason, 0.0)
    for warning in run.check_safety():
        print(f"warning: {warning}", file=sys.stderr)
    with ProgressBars(enabled=not quiet) as bars:
        reports = run.upload(progress=bars)
    record.save_uploads(run)
    for report in reports:
        print(f"upload: {report.summary}")
    display = ProgressLine(quiet=quiet, clock=run.link.clock, goal_number=run.goal_number)
    record.begin_track()
    result: RunResult = run.start(on_event=display.event, on_tick=display.tick)
    display.clear()
    return result


def _planned_with(run: FieldRun) -> str:
    """``planned with 3 m = clearance 1 m + WP_RADIUS 2 m``: the planning clearance."""
    assert run.allowance is not None  # read before planning
    plan = run.driving_plan
    if run.through is None and plan is not None and plan.how.startswith("placed"):
        made_of = f"a {TRACK_MARGIN_M:g} m margin, corners placed"
    elif plan is not None and run.through is None and plan.corners == "placed":
        made_of = "the corner radius: no placed route kept the clearance"
    else:
        made_of = f"WP_RADIUS {run.allowance.wp_radius_m:g} m"
    head = f"planned with {run.planning_clearance_m:g} m = clearance {run.clearance_m:g} m"
    if made_of.startswith("WP_RADIUS"):
        return f"{head} + {made_of}"
    return f"{head} + {run.planning_clearance_m - run.clearance_m:g} m ({made_of})"


def _through_lines(run: FieldRun) -> list[str]:
    """What ``--through`` made: the mission, its goals and what it drives, then the summary of
    what was inserted where."""
    result, route, goals = run.through, run.route, run.mission_route
    assert result is not None and route is not None and goals is not None
    loops = " with each DO_JUMP taken once (its repeats on top)" if goals.loops else ""
    planned = _planned_with(run)
    return [f"route: {len(result.new_seq)} mission items, {goals.goal_count} goal"
            f"{'s' if goals.goal_count != 1 else ''}, {route.length_m:.1f} m driven"
            f"{loops} ({result.planner}), {planned}", *result.summary_lines()]


def _leg_lines(run: FieldRun) -> list[str]:
    """One line per leg: ``  leg 2: goal 3 at (120, 40), 4 waypoints, 141.2 m``."""
    assert run.tour is not None
    lines = []
    visit = 0
    for number, leg in enumerate(run.tour.legs, start=1):
        points = len(leg.route.points) - 1
        if leg.goal_index is None:
            to = "back to the start"
        else:
            visit += 1
            to = f"goal {run.goal_number(visit)} at {describe_xy(leg.goal)}"
        lines.append(f"  leg {number}: {to}, {points} waypoint{'s' if points != 1 else ''}, "
                     f"{leg.length_m:.1f} m")
    return lines


def _exit_code_of(error: BaseException) -> ExitCode | None:
    """The exit code an exception out of a run ends the program with, where it is known."""
    if isinstance(error, KeyboardInterrupt):
        return exit_code_for(ErrorKind.INTERRUPTED, cause_of(error))
    if isinstance(error, RoverNfsError):
        return exit_code_for(error.kind)
    return None


def _finish_record(run: FieldRun, record: RunRecord, *, result: RunResult | None = None,
                   error: BaseException | None = None, exit_code: int | None = None,
                   extra: dict[str, Any] | None = None) -> None:
    """Finish the record and say where it is; output that can no longer be written (a closed
    stdout) is dropped, as the record matters more."""
    paths = record.finish(run, result=result, error=error, exit_code=exit_code, extra=extra)
    shown = [name for name in ("summary.json", "route.png", "track.csv", "track.gpx",
                               "telemetry.tlog") if record.directory / name in paths.values()]
    # A closed output (Interrupted) is a stop the run has already handled, or will.
    with contextlib.suppress(Interrupted, OSError, ValueError):
        partial = " (partial)" if error is not None or result is None or (
            result.outcome != "complete") else ""
        print(f"record{partial}: {record.directory} ({', '.join(shown)}, ...)", flush=True)
    for problem in record.errors:
        say(f"warning: run record: {problem}")


def open_record(args: argparse.Namespace, map_: Map | None) -> RunRecord:
    """The run's record, opened before the vehicle is contacted: ``--record DIR`` (refused if
    it exists and holds anything), or a new ``runs/<date-time>`` folder. The map is saved in
    it now (``None``: MAP ``vehicle:``, saved once read from the vehicle)."""
    record = RunRecord.create(args.record) if args.record else RunRecord.create_new("runs")
    if map_ is not None:
        record.save_map(map_, args.map)
    return record


def _file_map(args: argparse.Namespace) -> Map:
    """MAP read from its file (or example), with the origin a run needs."""
    map_ = load_map_argument(args.map)
    if map_.origin is None:
        raise MapError("the map has no geographic origin, so it cannot be driven: add "
                       "\"origin\" (lat_deg, lon_deg, alt_m)", source=args.map, field="origin")
    return map_


def run(args: argparse.Namespace, *, parser: argparse.ArgumentParser) -> int:
    through = None
    if args.through is not None:
        try:
            check_through_options(args, RUN_EXCLUDED)
        except UsageError as error:
            return usage_error(parser, error)
    onboard = is_vehicle_map(args.map)
    if onboard and args.resume:
        raise InputError(f"--resume checks that MAP is the one the recorded run drove, by its "
                         f"file: save the vehicle's fence first (rover-nfs download --fence -o "
                         f"fence.plan) and run that file (MAP {VEHICLE_MAP} is read anew on "
                         "each run)", field="--resume", value=args.resume)
    map_ = None if onboard else _file_map(args)
    if args.through is not None:
        through = read_through(args.through)
    if args.resume:
        _check_resume_alone(args)
    remaining = read_remaining(args.resume) if args.resume else None
    tour = (None if through is not None else _resumed_tour(args, remaining)
            if remaining is not None else None if map_ is None else _tour(args, map_))
    record = open_record(args, map_)
    try:
        if remaining is not None and map_ is not None:
            _check_same_map(record, remaining, args.map)
        link = open_link(args)
    except BaseException:
        record.abandon()  # nothing happened on any vehicle: no record of it
        raise
    vehicle_fence = None
    if map_ is None:
        try:
            # The vehicle's fence is the map: read on the run's own link, and kept as it is.
            held = download_map(link, args)
            map_, vehicle_fence = held.map, held.fence
            print(f"map: {held.map.name} ({VEHICLE_MAP}), its home the origin")
            if through is None:
                tour = _tour(args, map_)
        except BaseException:
            link.close()
            record.abandon()  # only read from the vehicle: nothing to keep a record of
            raise
        record.save_map(map_, None)
    extra: dict[str, Any] = {} if remaining is None else {"resumes": str(remaining.record)}
    with FieldRun(link, map_, clearance_m=args.clearance, planner=args.planner,
                  speed_m_s=args.speed, fence=args.fence, vehicle_fence=vehicle_fence,
                  run_config=run_config(args), transfer=args.transfer,
                  corners=args.corners, prefer=args.prefer) as field_run:
        record.attach(field_run)
        if remaining is not None:
            field_run.goal_numbers = tuple(goal.number for goal in remaining.goals)
            reached = ", ".join(map(str, remaining.reached)) or "none"
            left = ", ".join(str(goal.number) for goal in remaining.goals)
            print(f"resuming {remaining.record}: goals left {left} (reached there: {reached})")
        return execute(field_run, args, record=record, start=_start(args, field_run),
                       tour=tour, summary=extra, through=through,
                       return_to=None if remaining is None else remaining.return_to)
