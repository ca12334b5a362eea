"""``rover-nfs mission``: plan a route on a map and write it as mission files (and a fence)."""

from __future__ import annotations

import argparse
import functools
import math
import sys
from pathlib import Path
from typing import Any

from rover_nfs.cli.arguments import (
    DEFAULT_CLEARANCE_M,
    add_corner_arguments,
    add_driving_arguments,
    add_planning_arguments,
    driving_params,
    output_file,
    sd_fence_kb,
    speed_m_s,
)
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.goals import add_tour_arguments
from rover_nfs.cli.map_source import (
    MAP_HELP,
    add_vehicle_map_arguments,
    check_map_link,
    load_map_or_vehicle,
)
from rover_nfs.cli.plan_cmd import (
    UsageError,
    add_latlon_arguments,
    driving_lines,
    driving_tour,
    explain_no_route,
    frame_lines,
    leg_lines,
    map_and_tour,
    one_leg,
    plan_request,
    tour_corners,
    tour_goals,
    usage_error,
)
from rover_nfs.cli.transfer_common import file_with_suffix, map_fence, map_frame
from rover_nfs.errors import NoRouteError
from rover_nfs.mission import (
    Command,
    Mission,
    Plan,
    route_to_mission,
    save_mission_file,
)
from rover_nfs.mission.files import FENCE_SUFFIXES, WRITE_SUFFIXES
from rover_nfs.planning import Route, plan, prepare
from rover_nfs.planning.driving import drive_as_planned
from rover_nfs.text import format_number, short_number

DESCRIPTION = """\
Plan a route from START to GOAL around the obstacles of MAP, as `rover-nfs plan` does, and write
it as an ArduPilot mission: home at seq 0 (the route's start), a DO_CHANGE_SPEED if --speed is
given, then one NAV_WAYPOINT per corner and the goal. MAP needs a geographic origin, which ties
its local metres to latitude and longitude; MAP vehicle: with --connect URL is the fence the
vehicle holds, with its home as the origin (see `rover-nfs plan`).

Rover blends each corner, cutting it by up to WP_RADIUS: with --corners placed (the default)
the legs are planned at --clearance plus 0.2 m and each corner is placed so that the track
Rover drives through it (worked out with --wp-speed, --wp-radius, ArduPilot's defaults
otherwise) keeps --clearance, runs of small corners merged (--prefer picks between near-equal
routes); where that cannot be done the route is planned at --clearance plus WP_RADIUS, as
--corners wide does everywhere; --corners none plans the legs at --clearance and leaves the
corners as planned. The driving time the model expects is printed.

Through several goals (--goal and --goal-latlon repeated, --visit FILE; see `rover-nfs plan`),
the mission is one route through them all: each goal is a NAV_WAYPOINT, held --hold S seconds,
and a leg whose speed a --visit file gives starts with a DO_CHANGE_SPEED where it changes.

Each -o FILE is written in the format its extension names: .waypoints or .txt (QGC WPL 110,
for Mission Planner and MAVProxy), .plan (QGroundControl: mission, and with --fence the
geofence) or .geojson (route, waypoints and fence, for a map viewer). Its folder must exist.

With --through MISSION, the route is the one MISSION drives (a Mission Planner or
QGroundControl mission): every item is kept, in order and unchanged, and NAV_WAYPOINTs are
inserted where a leg, a DO_JUMP's leg or a loiter would come closer than --clearance to an
obstacle; DO_JUMP targets are renumbered. An item, leg or loiter that cannot be kept clear is
exit code 4, a mission file that cannot be read 3. For example:
  rover-nfs mission field.geojson --through survey.waypoints --clearance 2 -o survey-clear.plan
"""

EPILOG = """\
exit codes:
  0 files written, 2 bad arguments (such as --fence with no .plan or .geojson output),
  3 bad map (or no origin) or --visit file, 4 no route exists (or a goal cannot be reached),
  1 internal error

examples:
  rover-nfs mission example:field --clearance 2 -o field.waypoints
  rover-nfs mission field.json --clearance 2 --speed 1.5 --fence -o field.plan -o field.geojson
  rover-nfs mission example:field --goal 40,20 --goal 100,45 --hold 10 --return -o stops.plan
  rover-nfs mission field.json --visit stops.csv --skip-unreachable -o stops.waypoints
  rover-nfs mission vehicle: --connect udp:0.0.0.0:14550 --goal-latlon -35.3625,149.1658 \
      -o onboard-fence.waypoints
"""

_with_suffix = file_with_suffix(*WRITE_SUFFIXES)


def _output(text: str) -> str:
    """An output file: the extension picks the format, and its folder must exist."""
    return output_file(_with_suffix(text))


def _altitude(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected metres (got {text!r})") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite (got {text!r})")
    return value


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "mission",
        help="plan a route and write it as a mission (.waypoints, .plan, .geojson)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_planning_arguments(
        parser, clearance_default_m=DEFAULT_CLEARANCE_M,
        clearance_help="metres every leg keeps from obstacles and the boundary, and the "
                       "fence adds around each obstacle (default: "
                       f"{short_number(DEFAULT_CLEARANCE_M)})", map_help=MAP_HELP)
    add_latlon_arguments(parser)
    add_tour_arguments(parser)
    add_corner_arguments(parser, corners_default="placed", choices=("placed", "wide", "none"))
    add_driving_arguments(parser)
    parser.add_argument("-o", "--output", action="append", required=True, metavar="FILE",
                        type=_output,
                        help="file to write (.waypoints, .txt, .plan or .geojson; its folder "
                             "must exist); may be repeated")
    parser.add_argument("--speed", type=speed_m_s, metavar="M/S",
                        help="ground speed for the mission (a DO_CHANGE_SPEED before the first "
                             "waypoint; default: the rover's WP_SPEED)")
    parser.add_argument("--alt", type=_altitude, default=0.0, metavar="M",
                        help="waypoint altitude above home in metres (default: 0)")
    parser.add_argument("--fence", action="store_true",
                        help="also write the geofence (boundary and inflated obstacles) into "
                             "the .plan and .geojson files")
    parser.add_argument("--sd-fence", type=sd_fence_kb, default=0, metavar="KB",
                        help="the vehicle's BRD_SD_FENCE: fit the fence into that many kB of "
                             "SD card instead of ArduPilot's 672 bytes (84 items); a fence "
                             "that does not fit is simplified within the clearance")
    parser.add_argument("--through", metavar="MISSION",
                        help="a mission file (.waypoints, .txt or .plan) to route around the "
                             "map's obstacles instead of planning from START to GOAL: every "
                             "item is kept, and waypoints are inserted where a leg comes "
                             "closer than --clearance to an obstacle")
    add_vehicle_map_arguments(parser, "mission")
    parser.set_defaults(handler=functools.partial(run, parser=parser))


def run(args: argparse.Namespace, *, parser: argparse.ArgumentParser) -> int:
    suffixes = [Path(path).suffix.lower() for path in args.output]
    if args.fence and not any(s in FENCE_SUFFIXES for s in suffixes):
        return usage_error(parser, UsageError(
            f"argument --fence: a {' or '.join(sorted(set(suffixes)))} file holds no fence: add "
            f"an output that carries one ({' or '.join(FENCE_SUFFIXES)}, with -o FILE), or "
            "leave out --fence"))
    problem = check_map_link(args)
    if problem is not None:
        return usage_error(parser, UsageError(problem))
    if args.through is not None:
        from rover_nfs.cli.through_cmd import run_through  # the whole of mission --through

        return run_through(args, parser=parser)
    map_ = load_map_or_vehicle(args)
    frame = map_frame(map_, args.map)
    try:
        map_, request = map_and_tour(args, map_)
    except UsageError as error:
        return usage_error(parser, error)
    legs: list[str] = []
    holds: int | list[int] = request.hold_s
    params = driving_params(args)
    driving = None
    if args.corners != "none":
        driving = driving_tour(args, map_, request, params=params)
    if request.is_tour:
        tour = (driving.tour if driving is not None else
                plan_request(map_, prepare(map_, args.clearance), request, planner=args.planner))
        route = tour.route
        speeds = tour.per_leg(request.speeds_of(range(len(tour.goals))), None)
        goals = len(tour.order)
        holds = tour.per_leg([request.hold_s] * len(tour.goals), 0)
        legs = leg_lines(tour, tour_goals(map_, request))
        summary = (f"route: {route.planner}, {goals} goals, {tour_corners(tour)} corners, "
                   f"{format_number(route.length_m)} m, {_clearance_words(args, route)}")
    else:
        if driving is not None:
            route = driving.tour.legs[0].route
        else:
            try:
                route = plan(map_, planner=args.planner, clearance_m=args.clearance)
            except NoRouteError as error:
                raise explain_no_route(error, map_) from None
        speeds, goals = list(request.leg_speeds_m_s), 1
        summary = _route_summary(route, _clearance_words(args, route))
    if driving is None:
        driving = drive_as_planned(tour if request.is_tour else one_leg(route), params,
                                   corners="none", planning_clearance_m=args.clearance,
                                   hold_s=request.hold_s)
    mission = route_to_mission(route, frame, home_seq0=True, alt_m=args.alt,
                               speed_m_s=args.speed, goal_hold_s=holds,
                               leg_speeds_m_s=speeds or None)
    fence = map_fence(args, map_, frame)
    for warning in route.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(summary)
    for line in [*frame_lines(map_), *legs, *driving_lines(driving)]:
        print(line)
    for path, suffix in zip(args.output, suffixes, strict=True):
        save_mission_file(Plan(mission, fence), path)
        if suffix == ".geojson":
            written = "route and waypoints" + (", fence" if fence is not None else "")
        else:
            written = f"{len(mission)} mission items" + (
                f", fence of {fence.zones_text}" if fence is not None and
                suffix in FENCE_SUFFIXES else "")
        print(f"wrote {path}: {written}{_goals_written(mission, goals, request.hold_s)}")
    return ExitCode.OK


def _route_summary(route: Route, clearance: str) -> str:
    return (f"route: {route.planner}, {len(route.points) - 2} corners, "
            f"{format_number(route.length_m)} m, {clearance}")


def _clearance_words(args: argparse.Namespace, route: Route) -> str:
    """``clearance 1 m`` (the clearance asked, which the driven track keeps), and the legs'
    own when they were planned further out (``legs at 1.2 m``)."""
    words = f"clearance {short_number(args.clearance)} m"
    if route.clearance_m != args.clearance:
        words += f" (legs at {short_number(route.clearance_m)} m)"
    return words


def _goals_written(mission: Mission, goals: int, hold_s: int) -> str:
    """What the mission does at its goals: their number, the hold, the speed changes (nothing
    for one goal without a hold, as before there were several)."""
    if goals == 1 and hold_s == 0:
        return ""
    changes = sum(1 for item in mission.items if item.command == Command.DO_CHANGE_SPEED)
    parts = [f"{goals} goal{'s' if goals != 1 else ''}"]
    if hold_s:
        parts.append(f"a {hold_s} s hold at each")
    if changes:
        parts.append(f"{changes} speed change{'s' if changes != 1 else ''}")
    return f" ({', '.join(parts)})"
