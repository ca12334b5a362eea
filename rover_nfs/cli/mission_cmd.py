"""``rover-nfs mission``: plan a route on a map and write it as mission files (and a fence)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from rover_nfs.cli.arguments import add_planning_arguments, load_map_argument
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.transfer_common import file_with_suffix, map_frame, positive_number
from rover_nfs.errors import InputError
from rover_nfs.mission import Plan, map_to_fence, route_to_mission, save_plan, save_waypoints
from rover_nfs.mission.geojson_export import save_geojson
from rover_nfs.planning import plan

DESCRIPTION = """\
Plan a route from START to GOAL around the obstacles of MAP, as `rover-nfs plan` does, and write
it as an ArduPilot mission: home at seq 0 (the route's start), a DO_CHANGE_SPEED if --speed is
given, then one NAV_WAYPOINT per corner and the goal. MAP needs a geographic origin, which ties
its local metres to latitude and longitude.

Each -o FILE is written in the format its extension names: .waypoints (QGC WPL 110, for
Mission Planner and MAVProxy), .plan (QGroundControl: mission, and with --fence the geofence)
or .geojson (route, waypoints and fence, for a map viewer).
"""

EPILOG = """\
exit codes:
  0 files written, 2 bad arguments, 3 bad map (or no origin), 4 no route exists,
  1 internal error

examples:
  rover-nfs mission example:field --clearance 2 -o field.waypoints
  rover-nfs mission field.json --clearance 2 --speed 1.5 --fence -o field.plan -o field.geojson
"""

_SUFFIXES = (".waypoints", ".plan", ".geojson")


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
        parser, clearance_default_m=0.0,
        clearance_help="metres every leg keeps from obstacles and the boundary, and the "
                       "fence adds around each obstacle (default: 0)")
    parser.add_argument("-o", "--output", action="append", required=True, metavar="FILE",
                        type=file_with_suffix(*_SUFFIXES),
                        help="file to write (.waypoints, .plan or .geojson); may be repeated")
    parser.add_argument("--speed", type=positive_number, metavar="M/S",
                        help="ground speed for the mission (a DO_CHANGE_SPEED before the first "
                             "waypoint; default: the rover's WP_SPEED)")
    parser.add_argument("--alt", type=_altitude, default=0.0, metavar="M",
                        help="waypoint altitude above home in metres (default: 0)")
    parser.add_argument("--fence", action="store_true",
                        help="also write the geofence (boundary and inflated obstacles) into "
                             "the .plan and .geojson files")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    suffixes = [Path(path).suffix.lower() for path in args.output]
    if args.fence and all(s == ".waypoints" for s in suffixes):
        raise InputError("a .waypoints file holds no fence: add a .plan or .geojson output "
                         "(-o FILE) for --fence")
    map_ = load_map_argument(args.map)
    frame = map_frame(map_, args.map)
    route = plan(map_, args.start, args.goal, planner=args.planner, clearance_m=args.clearance)
    mission = route_to_mission(route, frame, home_seq0=True, alt_m=args.alt,
                               speed_m_s=args.speed)
    fence = map_to_fence(map_, clearance_m=args.clearance, frame=frame) if args.fence else None
    for warning in route.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"route: {route.planner}, {len(route.points) - 2} corners, {route.length_m:.2f} m, "
          f"clearance {route.clearance_m:g} m")
    for path, suffix in zip(args.output, suffixes, strict=True):
        if suffix == ".waypoints":
            save_waypoints(path, mission)
            written = f"{len(mission)} mission items"
        elif suffix == ".plan":
            save_plan(path, Plan(mission, fence))
            written = f"{len(mission)} mission items" + (
                f", fence of {len(fence.polygons)} polygons" if fence is not None else "")
        else:
            save_geojson(path, mission, fence=fence)
            written = "route and waypoints" + (", fence" if fence is not None else "")
        print(f"wrote {path}: {written}")
    return ExitCode.OK
