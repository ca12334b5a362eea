"""``rover-nfs upload``: put a mission file (and a fence) on a vehicle, and prove it arrived."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rover_nfs.cli.arguments import DEFAULT_CLEARANCE_M, load_map_argument, metres
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.transfer_common import (
    TRANSFER_EXIT_CODES,
    ProgressBars,
    add_link_arguments,
    add_transfer_argument,
    file_with_suffix,
    map_frame,
    open_link,
)
from rover_nfs.link import VehicleLink
from rover_nfs.mission import Mission, load_mission_file, map_to_fence
from rover_nfs.mission.files import READ_SUFFIXES
from rover_nfs.run.position import (
    VehiclePositionError,
    distance_words,
    mission_distance_m,
    read_vehicle_fix,
)
from rover_nfs.text import short_number

#: How far from the vehicle a mission's first waypoint may lie without --force: a field is a
#: few hundred metres across; a mission kilometres away is for another place.
DEFAULT_MAX_DISTANCE_M = 1000.0
#: How long to wait for the vehicle's position before uploading without that check.
POSITION_WAIT_S = 3.0

DESCRIPTION = """\
Upload FILE (a QGC WPL 110 mission, .waypoints or the .txt of MAVProxy's `wp save`, or a
QGroundControl .plan; told apart by content) to the vehicle on --connect, with
its fence: the .plan's geofence and rally points, or --fence-map MAP (the map's boundary as an
inclusion polygon and each obstacle, inflated by --clearance, as an exclusion polygon), which
replaces the file's geofence. The fence goes first: if it fails, no mission is uploaded.

Before anything is sent, the mission's first waypoint is compared with where the vehicle
reports it stands: further than --max-distance (a mission for another field, or the wrong
vehicle) is refused unless --force is given. A vehicle that reports no position within a few
seconds (no GPS fix yet) gets a warning, and the upload goes on.

Each upload counts as done only when the vehicle accepts it and the list read back from the
vehicle matches what was sent, field by field (--no-verify skips the read-back; it is still
made when the vehicle's final acknowledgement is lost, and then decides).
"""

EPILOG = TRANSFER_EXIT_CODES + """\
  10 the mission's first waypoint is more than --max-distance from the vehicle (see --force)

examples:
  rover-nfs upload mission.waypoints --connect tcp:127.0.0.1:5760
  rover-nfs upload saved-by-mavproxy.txt --connect udp:0.0.0.0:14550
  rover-nfs upload mission.plan --connect udp:0.0.0.0:14550 --fence-map field.json --clearance 2
  rover-nfs upload mission.waypoints --connect /dev/ttyUSB0,57600 --retries 15
"""


class _FenceNeedsAMap(argparse.Action):
    """``--fence`` is a flag in ``run``, ``mission``, ``download`` and ``clear``; an upload
    needs the fence's map, so point at the option that takes it."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        parser.error("upload takes the fence's map as --fence-map MAP (a map file or "
                     "example:NAME); a .plan file's own geofence goes up without it")


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload a mission file (and fence) to a vehicle and verify it",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE", type=file_with_suffix(*READ_SUFFIXES),
                        help="the mission: .waypoints or .txt (QGC WPL 110), or .plan")
    parser.add_argument("--fence-map", metavar="MAP",
                        help="upload a geofence built from MAP (a map file or example:NAME)")
    parser.add_argument("--fence", nargs="?", action=_FenceNeedsAMap, help=argparse.SUPPRESS)
    parser.add_argument("--clearance", type=metres, default=DEFAULT_CLEARANCE_M, metavar="M",
                        help="metres the fence's exclusion polygons add around each obstacle "
                             f"(default: {short_number(DEFAULT_CLEARANCE_M)})")
    parser.add_argument("--max-distance", type=metres, default=DEFAULT_MAX_DISTANCE_M,
                        metavar="M",
                        help="metres the mission's first waypoint may lie from the vehicle "
                             f"(default: {short_number(DEFAULT_MAX_DISTANCE_M)})")
    parser.add_argument("--force", action="store_true",
                        help="upload even when the mission is further than --max-distance "
                             "from the vehicle (a warning is printed)")
    parser.add_argument("--no-verify", action="store_true",
                        help="do not read the upload back (unless the final ACK is lost)")
    add_link_arguments(parser)
    add_transfer_argument(parser)
    parser.set_defaults(handler=run)


def _load(args: argparse.Namespace) -> list[tuple[str, Mission]]:
    """What to upload, in order (fence, rally points, mission); read before connecting."""
    uploads: list[tuple[str, Mission]] = []
    plan = load_mission_file(args.file)
    mission = plan.mission
    if plan.fence is not None and (plan.fence.polygons or plan.fence.circles) and (
            not args.fence_map):
        uploads.append(("fence", plan.fence.to_mission()))
    if plan.rally is not None and plan.rally.points:
        uploads.append(("rally", plan.rally.to_mission()))
    if args.fence_map:
        map_ = load_map_argument(args.fence_map)
        fence = map_to_fence(map_, clearance_m=args.clearance,
                             frame=map_frame(map_, args.fence_map))
        uploads.insert(0, ("fence", fence.to_mission()))
    uploads.append(("mission", mission))
    return uploads


def check_distance(link: VehicleLink, mission: Mission, *, max_distance_m: float,
                   force: bool) -> None:
    """Refuse (with ``force``: warn about) a mission whose first waypoint is far from the
    vehicle; warn when the vehicle reports no position to compare with."""
    try:
        fix = read_vehicle_fix(link, timeout_s=POSITION_WAIT_S)
    except VehiclePositionError as error:
        print(f"warning: {error}; the mission's distance from it was not checked",
              file=sys.stderr)
        return
    found = mission_distance_m(mission, fix)
    if found is None:
        return
    away_m, seq = found
    if away_m <= max_distance_m:
        return
    text = (f"the mission's first waypoint (item {seq}) is {distance_words(away_m)} from the "
            f"vehicle, which stands at {fix.describe()}: more than --max-distance "
            f"{short_number(max_distance_m)} m")
    if not force:
        raise VehiclePositionError(f"{text}; not uploaded (a mission for another place, or the "
                                   "wrong vehicle?): --force uploads it anyway")
    print(f"warning: {text}; uploading anyway (--force)", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    uploads = _load(args)
    with open_link(args) as link, ProgressBars(enabled=not args.quiet) as bars:
        check_distance(link, uploads[-1][1], max_distance_m=args.max_distance, force=args.force)
        for label, mission in uploads:
            if label == "mission":
                mission = link.mission_for_vehicle(mission)
            report = link.upload(mission, verify=not args.no_verify, progress=bars,
                                 transfer=args.transfer)
            bars.close()
            print(f"{label}: {report.summary}")
            print(f"  content sha256 {report.content_hash}")
    return ExitCode.OK
