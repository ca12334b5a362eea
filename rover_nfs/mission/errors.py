"""Errors of the mission layer: bad missions, fences ArduPilot cannot take, failed read-backs."""

from __future__ import annotations

from rover_nfs.errors import ErrorKind, InputError, RoverNfsError

__all__ = ["FenceError", "MissionError", "VerifyError"]


class MissionError(InputError):
    """A mission (object or file) that cannot be used: bad item, bad file, bad parameter."""


class FenceError(InputError):
    """A fence that cannot be built or would not fit the vehicle's limits; names the polygon."""


class VerifyError(RoverNfsError):
    """The mission read back from the vehicle differs from the one sent.

    ``difference`` is the first :class:`~rover_nfs.mission.verify.Difference` found.
    """

    kind = ErrorKind.VERIFY_FAILED

    def __init__(self, difference: object) -> None:
        self.difference = difference
        super().__init__(f"read-back differs from what was sent: {difference}")
