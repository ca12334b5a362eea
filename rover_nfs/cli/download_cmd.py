"""``rover-nfs download``: read a vehicle's mission (and fence) into a file."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Any

from rover_nfs.cli.arguments import output_file
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.transfer_common import (
    TRANSFER_EXIT_CODES,
    ProgressBars,
    add_link_arguments,
    add_transfer_argument,
    file_with_suffix,
    open_link,
)
from rover_nfs.mission import Fence, MissionType, Plan, save_mission_file
from rover_nfs.mission.files import FENCE_SUFFIXES, WRITE_SUFFIXES

DESCRIPTION = """\
Download the mission of the vehicle on --connect into FILE: .waypoints or .txt (QGC WPL 110,
home at line 0, as MAVProxy's `wp save` writes it), .plan (QGroundControl; with --fence, the
geofence too) or .geojson (route and fence).
"""

EPILOG = TRANSFER_EXIT_CODES.replace(
    "  0 done (accepted by the vehicle, and read back and matched unless --no-verify)\n",
    "  0 done\n") + """
examples:
  rover-nfs download --connect tcp:127.0.0.1:5760 -o onboard.waypoints
  rover-nfs download --connect udp:0.0.0.0:14550 -o onboard.plan --fence
"""

_format_of = file_with_suffix(*WRITE_SUFFIXES)


def _output(text: str) -> str:
    # Checked at parse time, so a download is never thrown away at the end for want of a
    # folder to write it in.
    return output_file(_format_of(text))


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "download",
        help="download a vehicle's mission (and fence) into a file",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("-o", "--output", required=True, metavar="FILE", type=_output,
                        help="where to write it: .waypoints, .txt, .plan or .geojson, in a "
                             "folder that exists")
    parser.add_argument("--fence", action="store_true",
                        help="download the geofence too (needs a .plan or .geojson FILE; with "
                             "a .waypoints or .txt FILE it is a usage error)")
    add_link_arguments(parser)
    add_transfer_argument(parser)
    parser.set_defaults(handler=functools.partial(run, parser=parser))


def run(args: argparse.Namespace, *, parser: argparse.ArgumentParser) -> int:
    suffix = Path(args.output).suffix.lower()
    if args.fence and suffix not in FENCE_SUFFIXES:
        # Two options that exclude each other: a usage error, as argparse reports one, before
        # anything is downloaded.
        parser.print_usage(sys.stderr)
        print(f"{parser.prog}: error: argument --fence: a {suffix} file holds no fence: "
              "write a .plan or .geojson (-o FILE) to download the fence too", file=sys.stderr)
        return ExitCode.USAGE
    home = None
    with open_link(args) as link, ProgressBars(enabled=not args.quiet) as bars:
        mission = link.download(MissionType.MISSION, progress=bars, transfer=args.transfer)
        fence = Fence.from_mission(link.download(MissionType.FENCE, progress=bars,
                                                 transfer=args.transfer)) \
            if args.fence else None
        if fence is not None and not mission.items:
            # No mission, so no home at its seq 0: the file's home (its map's origin and
            # start, read back) is the vehicle's, asked for.
            from rover_nfs.run.vehicle_map import read_home_position

            home = read_home_position(link)
    save_mission_file(Plan(mission, fence, planned_home=home), args.output)
    what = f"{len(mission)} mission items"
    if fence is not None:
        what += f" and a fence of {len(fence.polygons)} polygons, {len(fence.circles)} circles"
    print(f"downloaded {what} to {args.output} ({link.last_transfer})")
    return ExitCode.OK
