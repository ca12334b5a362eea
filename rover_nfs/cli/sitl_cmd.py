"""``rover-nfs sitl``: run the simulated ArduPilot rover (delegates to :mod:`sitl.cli`)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    from sitl.cli import EXIT_CODES_EPILOG, add_arguments

    parser = subparsers.add_parser(
        "sitl",
        help="run a simulated ArduPilot Rover that speaks MAVLink",
        description=(
            "A simulated ArduPilot Rover for testing missions before a field run. It listens "
            "like ArduPilot SITL (default tcp:127.0.0.1:5760) and runs until SIGINT/SIGTERM."
        ),
        epilog=EXIT_CODES_EPILOG,
        # The epilog is a table of codes: keep its lines as written.
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from sitl.cli import run

    return run(args)
