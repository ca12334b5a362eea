"""The exceptions rover-nfs raises on purpose.

Every error the package raises deliberately derives from :class:`RoverNfsError`. Where an error
really is one of Python's built-in kinds it subclasses that too (``InputError`` is a
``ValueError``, ``LinkError`` a ``ConnectionError``), so callers can catch either.
The CLI maps each family to its own exit code (see :mod:`rover_nfs.cli.exit_codes`).
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "InputError",
    "LinkError",
    "MapError",
    "NoRouteError",
    "RoverNfsError",
]


class RoverNfsError(Exception):
    """Base class of every error raised on purpose by rover-nfs."""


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

    def __init__(self, reason: str, *, obstacle_id: str | None = None) -> None:
        self.reason = reason
        self.obstacle_id = obstacle_id
        super().__init__(reason)


class LinkError(RoverNfsError, ConnectionError):
    """The MAVLink link could not be opened, or the vehicle stopped answering on it."""
