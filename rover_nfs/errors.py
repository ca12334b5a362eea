"""The exceptions rover-nfs raises on purpose.

Every error the package raises deliberately derives from :class:`RoverNfsError` and carries
its :class:`ErrorKind` (``error.kind``): what kind of failure it is, for callers to branch on.
Where an error really is one of Python's built-in kinds it subclasses that too (``InputError``
is a ``ValueError``, ``LinkError`` a ``ConnectionError``), so callers can catch either. Exit
codes are the CLI's business alone: :mod:`rover_nfs.cli.exit_codes` gives each kind its own.
"""

from __future__ import annotations

import enum
from typing import Any

__all__ = [
    "ErrorKind",
    "InputError",
    "LinkError",
    "MapError",
    "NoRouteError",
    "RoverNfsError",
    "UnsafeRunError",
]


class ErrorKind(enum.Enum):
    """What kind of failure an error (or the end of a run) is."""

    #: A map, mission, key or argument that cannot be used.
    BAD_INPUT = "bad input"
    #: The planner proved there is no collision-free route.
    NO_ROUTE = "no route"
    #: The vehicle could not be reached, or stopped answering.
    LINK = "link"
    #: The vehicle answered, and refused (a NACK, DENIED, arming or AUTO refused).
    VEHICLE_REJECTED = "vehicle refused"
    #: What was read back from the vehicle differs from what was sent.
    VERIFY_FAILED = "read-back differs"
    #: During a run: the vehicle left AUTO or disarmed by itself, or reported an error.
    VEHICLE_FAULT = "vehicle fault"
    #: During a run: the vehicle breached its geofence.
    FENCE_BREACH = "fence breach"
    #: The vehicle is not where it is assumed to be, or reports no position.
    VEHICLE_POSITION = "vehicle position"
    #: During a run: no progress along the route, or AUTO without the mission running.
    NO_PROGRESS = "no progress"
    #: Stopped by the user (Ctrl-C) or the caller.
    INTERRUPTED = "interrupted"
    #: Before arming: the vehicle's own fence or failsafe would make the run unsafe.
    UNSAFE_VEHICLE_SETTINGS = "unsafe vehicle settings"


class RoverNfsError(Exception):
    """Base class of every error raised on purpose by rover-nfs.

    ``kind`` is ``None`` only for errors no input can cause (a caller's programming mistake):
    the CLI reports those as bugs.
    """

    kind: ErrorKind | None = None


def _show_value(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class InputError(RoverNfsError, ValueError):
    """Bad input: says which file, which field (or line) and which value.

    Attributes are public so that callers and the CLI can report them separately:
    ``source`` (file name or ``None`` for in-memory data), ``field`` (a path such as
    ``obstacles[2].polygon[1]``), ``line`` (1-based, for line-oriented formats), ``value``
    (the offending value, or ``None``) and ``reason`` (what is wrong with it).
    """

    kind = ErrorKind.BAD_INPUT
    _NO_VALUE: Any = object()

    def __init__(
        self,
        reason: str,
        *,
        source: str | None = None,
        field: str | None = None,
        line: int | None = None,
        value: Any = _NO_VALUE,
    ) -> None:
        self.reason = reason
        self.source = source
        self.field = field
        self.line = line
        self.has_value = value is not InputError._NO_VALUE
        self.value = value if self.has_value else None
        super().__init__(self._render())

    def _render(self) -> str:
        where = []
        if self.source:
            where.append(str(self.source))
        if self.line is not None:
            where.append(f"line {self.line}")
        if self.field:
            where.append(self.field)
        text = ": ".join([*where, self.reason]) if where else self.reason
        if self.has_value:
            text += f" (got {_show_value(self.value)})"
        return text

    def with_source(self, source: str) -> InputError:
        """The same error, located in file ``source`` (used by the file wrappers)."""
        if self.source:
            return self
        clone = type(self).__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone.source = source
        Exception.__init__(clone, clone._render())
        return clone


class MapError(InputError):
    """A map (file or object) that cannot be used: bad format, bad geometry, bad start/goal."""


class NoRouteError(RoverNfsError):
    """No collision-free route exists; the message says why (goal enclosed, start in obstacle)."""

    kind = ErrorKind.NO_ROUTE

    def __init__(self, reason: str, *, obstacle_id: str | None = None,
                 goal_index: int | None = None) -> None:
        self.reason = reason
        self.obstacle_id = obstacle_id
        #: Of a route through several goals: the goal that cannot be reached (0: the first
        #: given), for a caller that knows where each came from.
        self.goal_index = goal_index
        super().__init__(reason)


class LinkError(RoverNfsError, ConnectionError):
    """The MAVLink link could not be opened, or the vehicle stopped answering on it."""

    kind = ErrorKind.LINK


class UnsafeRunError(RoverNfsError):
    """The vehicle's own fence or failsafe would make the run unsafe (found before arming): a
    route its enabled fence would breach, a vehicle outside the fence being uploaded, or a
    failsafe or fence action that would drive it in a straight line into an obstacle. The
    message names the zone or obstacle, the point of the route, and the fixes."""

    kind = ErrorKind.UNSAFE_VEHICLE_SETTINGS
