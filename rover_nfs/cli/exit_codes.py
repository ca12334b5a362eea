"""Exit codes of the ``rover-nfs`` command: one per kind of failure, so scripts can branch.

The package's errors and run results carry an :class:`~rover_nfs.errors.ErrorKind`; this is
the one place that turns kinds into numbers (:func:`exit_code_for`).
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum

from rover_nfs.errors import ErrorKind
from rover_nfs.interrupts import StopCause

__all__ = ["EXIT_CODES", "STOP_EXIT_CODES", "ExitCode", "exit_code_for"]


class ExitCode(IntEnum):
    """What ``rover-nfs`` returns to the shell."""

    OK = 0
    INTERNAL_ERROR = 1  #: a bug: please report it with the message printed
    USAGE = 2  #: bad command-line arguments (argparse's own code)
    BAD_INPUT = 3  #: a map, mission or key file that cannot be used
    NO_ROUTE = 4  #: the planner proved there is no collision-free route
    LINK_ERROR = 5  #: the vehicle could not be reached, or stopped answering
    VEHICLE_REJECTED = 6  #: the vehicle answered, and refused (NACK, DENIED, NO_SPACE, ...)
    VERIFY_FAILED = 7  #: read-back after upload differs from what was sent
    VEHICLE_FAULT = 8  #: during a run: unexpected mode change or disarm, vehicle error
    FENCE_BREACH = 9  #: during a run: the vehicle breached its geofence
    VEHICLE_POSITION = 10  #: the vehicle is not where assumed (off the map, in an obstacle,
    #: away from the start or the mission), or reports no position to check
    NO_PROGRESS = 11  #: during a run: no progress along the route (stalled), or AUTO without
    #: the mission running; the vehicle is told to HOLD first
    HUNG_UP = 129  #: stopped by SIGHUP: the terminal or ssh session closed (HOLD first)
    INTERRUPTED = 130  #: stopped by Ctrl-C (the vehicle is told to HOLD first)
    OUTPUT_CLOSED = 141  #: stopped because the output was closed (``| head``; HOLD first)
    TERMINATED = 143  #: stopped by SIGTERM (``kill``, ``systemctl stop``; HOLD first)


#: The exit code of each kind of failure.
EXIT_CODES: Mapping[ErrorKind, ExitCode] = {
    ErrorKind.BAD_INPUT: ExitCode.BAD_INPUT,
    ErrorKind.NO_ROUTE: ExitCode.NO_ROUTE,
    ErrorKind.LINK: ExitCode.LINK_ERROR,
    ErrorKind.VEHICLE_REJECTED: ExitCode.VEHICLE_REJECTED,
    ErrorKind.VERIFY_FAILED: ExitCode.VERIFY_FAILED,
    ErrorKind.VEHICLE_FAULT: ExitCode.VEHICLE_FAULT,
    ErrorKind.FENCE_BREACH: ExitCode.FENCE_BREACH,
    ErrorKind.VEHICLE_POSITION: ExitCode.VEHICLE_POSITION,
    ErrorKind.NO_PROGRESS: ExitCode.NO_PROGRESS,
    ErrorKind.INTERRUPTED: ExitCode.INTERRUPTED,
}


#: The exit code of each way the process is asked to stop (``128 +`` the signal's number, as
#: a shell reports a process the signal ended; a closed output counts as SIGPIPE's 13).
STOP_EXIT_CODES: Mapping[StopCause, ExitCode] = {
    StopCause.INTERRUPT: ExitCode.INTERRUPTED,
    StopCause.TERMINATE: ExitCode.TERMINATED,
    StopCause.HANGUP: ExitCode.HUNG_UP,
    StopCause.OUTPUT_CLOSED: ExitCode.OUTPUT_CLOSED,
}


def exit_code_for(kind: ErrorKind | None, cause: StopCause | None = None) -> ExitCode:
    """The exit code of a failure of ``kind``; no kind is a bug (``INTERNAL_ERROR``).

    An interruption (``kind`` INTERRUPTED) has the code of its ``cause`` when one is known.
    """
    if not isinstance(kind, ErrorKind):
        return ExitCode.INTERNAL_ERROR
    if kind is ErrorKind.INTERRUPTED and cause is not None:
        return STOP_EXIT_CODES[cause]
    return EXIT_CODES[kind]
