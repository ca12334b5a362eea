"""``rover-nfs upload``: put a mission file (and a fence) on a vehicle, and prove it arrived."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rover_nfs.cli.arguments import load_map_argument, metres
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.transfer_common import (
    TRANSFER_EXIT_CODES,
    ProgressBars,
    add_link_arguments,
    file_with_suffix,
    map_frame,
    open_link,
)
from rover_nfs.mission import Mission, load_plan, load_waypoints, map_to_fence

DESCRIPTION = """\
Upload FILE (a .waypoints or QGroundControl .plan mission) to the vehicle on --connect, with
its fence: the .plan's geofence and rally points, or --fence MAP (the map's boundary as an
inclusion polygon and each obstacle, inflated by --clearance, as an exclusion polygon), which
replaces the file's geofence. The fence goes first: if it fails, no mission is uploaded.

Each upload counts as done only when the vehicle accepts it and the list read back from the
vehicle matches what was sent, field by field (--no-verify skips the read-back; it is still
made when the vehicle's final acknowledgement is lost, and then decides).
"""

EPILOG = TRANSFER_EXIT_CODES + """
examples:
  rover-nfs upload mission.waypoints --connect tcp:127.0.0.1:5760
  rover-nfs upload mission.plan --connect udp:0.0.0.0:14550 --fence field.json --clearance 2
  rover-nfs upload mission.waypoints --connect /dev/ttyUSB0,57600 --retries 15
"""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload a mission file (and fence) to a vehicle and verify it",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE", type=file_with_suffix(".waypoints", ".plan"),
                        help="the mission: .waypoints (QGC WPL 110) or .plan")
    parser.add_argument("--fence", metavar="MAP",
                        help="upload a geofence built from MAP (a map file or example:NAME)")
    parser.add_argument("--clearance", type=metres, default=0.0, metavar="M",
                        help="metres the fence's exclusion polygons add around each obstacle "
                             "(default: 0)")
    parser.add_argument("--no-verify", action="store_true",
                        help="do not read the upload back (unless the final ACK is lost)")
    add_link_arguments(parser)
    parser.set_defaults(handler=run)


def _load(args: argparse.Namespace) -> list[tuple[str, Mission]]:
    """What to upload, in order (fence, rally points, mission); read before connecting."""
    uploads: list[tuple[str, Mission]] = []
    if Path(args.file).suffix.lower() == ".plan":
        plan = load_plan(args.file)
        mission = plan.mission
        if plan.fence is not None and (plan.fence.polygons or plan.fence.circles) and (
                not args.fence):
            uploads.append(("fence", plan.fence.to_mission()))
        if plan.rally is not None and plan.rally.points:
            uploads.append(("rally", plan.rally.to_mission()))
    else:
        mission = load_waypoints(args.file)
    if args.fence:
        map_ = load_map_argument(args.fence)
        fence = map_to_fence(map_, clearance_m=args.clearance,
                             frame=map_frame(map_, args.fence))
        uploads.insert(0, ("fence", fence.to_mission()))
    uploads.append(("mission", mission))
    return uploads


def run(args: argparse.Namespace) -> int:
    uploads = _load(args)
    with open_link(args) as link, ProgressBars(enabled=not args.quiet) as bars:
        for label, mission in uploads:
            if label == "mission":
                mission = link.mission_for_vehicle(mission)
            report = link.upload(mission, verify=not args.no_verify, progress=bars)
            bars.close()
            print(f"{label}: {report.summary}")
            print(f"  content sha256 {report.content_hash}")
    return ExitCode.OK
