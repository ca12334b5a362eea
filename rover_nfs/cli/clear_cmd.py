"""``rover-nfs clear``: delete a vehicle's mission (and fence)."""

from __future__ import annotations

import argparse
from typing import Any

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.transfer_common import TRANSFER_EXIT_CODES, add_link_arguments, open_link
from rover_nfs.mission import MissionType

DESCRIPTION = """\
Delete the mission of the vehicle on --connect (with --fence, its geofence too). Done only when
the vehicle acknowledges each clear. ArduPilot refuses to clear a mission it is running.
"""

EPILOG = TRANSFER_EXIT_CODES.replace(
    "  0 done (accepted by the vehicle, and read back and matched unless --no-verify)\n",
    "  0 done\n") + """
examples:
  rover-nfs clear --connect tcp:127.0.0.1:5760
  rover-nfs clear --connect udp:0.0.0.0:14550 --fence
"""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "clear",
        help="delete a vehicle's mission (and fence)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--fence", action="store_true", help="clear the geofence too")
    add_link_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    with open_link(args) as link:
        link.clear(MissionType.MISSION)
        print("cleared the mission")
        if args.fence:
            link.clear(MissionType.FENCE)
            print("cleared the fence")
    return ExitCode.OK
