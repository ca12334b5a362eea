"""Entry point of ``rover-nfs``: builds the subcommand parser and maps errors to exit codes.

Each subcommand lives in its own module with two functions: ``register(subparsers)`` adds its
parser and sets ``handler`` (a callable taking the parsed arguments and returning an exit code).
Errors the package raises on purpose become one clear line on stderr and their own exit code;
anything else is a bug and is reported as such, still without a traceback unless
``ROVER_NFS_DEBUG=1``. While a subcommand runs, SIGTERM and SIGHUP stop it as Ctrl-C does, and
an output nobody reads any more (a closed pipe, a hung-up terminal) stops it too: a run puts
the rover in HOLD first (:mod:`rover_nfs.interrupts`, :mod:`rover_nfs.cli.output`). Each
way of stopping has its own exit code (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP, 141 closed output).
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
from collections.abc import Sequence

from rover_nfs.cli.exit_codes import ExitCode, exit_code_for
from rover_nfs.cli.output import guarded_output, say
from rover_nfs.errors import ErrorKind, RoverNfsError
from rover_nfs.interrupts import cause_of, stop_signals

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMANDS = ("demo", "plan", "run", "sitl", "mission", "upload", "download", "clear",
               "ports", "map")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole parser; with ``only`` (a name in :data:`SUBCOMMANDS`), one that knows just
    that subcommand, so that running it imports only its own module (a one-shot ``plan`` does
    not load the link, pymavlink and the simulated rover)."""
    parser = argparse.ArgumentParser(
        prog="rover-nfs",
        description=(
            "Plan short, safe routes around static obstacles with Next First Search and "
            "upload them to an ArduPilot rover as a MAVLink mission and geofence."
        ),
        epilog="Run 'rover-nfs COMMAND --help' for the options of one command.",
    )
    from rover_nfs import __version__

    parser.add_argument("--version", action="version", version=f"rover-nfs {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS if only is None else (only,):
        module = importlib.import_module(f"rover_nfs.cli.{name}_cmd")
        module.register(subparsers)
    return parser


def error_exit_code(error: BaseException) -> ExitCode:
    """The exit code for an error the package raised on purpose: its ``kind``'s
    (:func:`~rover_nfs.cli.exit_codes.exit_code_for`). An error without a kind is a bug
    (``INTERNAL_ERROR``): so is :class:`~rover_nfs.protocol.errors.TransferStateError`, a
    transfer used in a way its state does not allow, which no input can cause.
    """
    return exit_code_for(getattr(error, "kind", None))


def _report_bug(prefix: str, error: BaseException) -> int:
    say(f"{prefix}: internal error: {type(error).__name__}: {error}\n"
        "This is a bug in rover-nfs. Run again with ROVER_NFS_DEBUG=1 for the traceback.")
    return ExitCode.INTERNAL_ERROR


#: A value such as ``-30,5`` or ``-35.36,149.16,10``: numbers separated by commas, the first
#: negative. argparse takes any such token for an option, since it is not a plain number.
_NEGATIVE_LIST = re.compile(r"-\d*\.?\d+(?:[eE][-+]?\d+)?(?:,[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)+")


def attach_negative_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--opt -30,5`` written ``--opt=-30,5``, so that argparse reads the
    negative coordinates as the option's value instead of as an unknown option."""
    out: list[str] = []
    for token in argv:
        previous = out[-1] if out else ""
        if (_NEGATIVE_LIST.fullmatch(token) and previous.startswith("--") and "=" not in previous
                and "--" not in out):
            out[-1] = f"{previous}={token}"
        else:
            out.append(token)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rover-nfs`` with ``argv`` (default: ``sys.argv[1:]``); return the exit code.

    Bad arguments, ``--help`` and ``--version`` return their code too (argparse's exit is
    caught), so that callers in the same process get a code and never an exception.
    """
    arguments = attach_negative_values(sys.argv[1:] if argv is None else argv)
    parser = build_parser(arguments[0] if arguments and arguments[0] in SUBCOMMANDS else None)
    try:
        args = parser.parse_args(arguments)
    except SystemExit as exit_:
        code = exit_.code
        return code if isinstance(code, int) else ExitCode.OK if code is None else ExitCode.USAGE
    except Exception as error:  # an argument type that failed other than argparse's way
        if os.environ.get("ROVER_NFS_DEBUG") == "1":
            raise
        return _report_bug("rover-nfs", error)
    if args.command is None:
        parser.print_help(sys.stderr)
        return ExitCode.USAGE
    with stop_signals(), guarded_output():
        return _run_handler(args)


def _run_handler(args: argparse.Namespace) -> int:
    """The subcommand, with every way it can end turned into an exit code and one line."""
    try:
        return int(args.handler(args))
    except KeyboardInterrupt as interrupt:
        # Ctrl-C, SIGTERM, SIGHUP or a closed output outside a run's loop (a run in its loop
        # turns them into a stopped result itself, with the rover in HOLD).
        cause = cause_of(interrupt)
        say(f"rover-nfs {args.command}: {cause.value}")
        return exit_code_for(ErrorKind.INTERRUPTED, cause)
    except RoverNfsError as error:
        code = error_exit_code(error)
        if code != ExitCode.INTERNAL_ERROR:
            say(f"rover-nfs {args.command}: error: {error}")
            return code
        # Raised on purpose but with no code of its own: still a bug, and said so.
        if os.environ.get("ROVER_NFS_DEBUG") == "1":
            raise
        return _report_bug(f"rover-nfs {args.command}", error)
    except Exception as error:  # a bug: say so plainly, and how to see the traceback
        if os.environ.get("ROVER_NFS_DEBUG") == "1":
            raise
        return _report_bug(f"rover-nfs {args.command}", error)

if __name__ == "__main__":
    sys.exit(main())
