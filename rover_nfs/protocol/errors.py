"""Errors of mission transfers: what the vehicle answered, or that it did not answer.

Each :class:`TransferError` carries the public ``result`` (:class:`MissionResult`) and its
:class:`~rover_nfs.errors.ErrorKind`; the subclasses also are the built-in kind they really are
where there is one (a timeout is a :class:`TimeoutError`).
:class:`TransferStateError` is a mistake of the caller (starting a transfer while one is
running, or using a transfer after it failed), in the manner of h11's ``LocalProtocolError``.
"""

from __future__ import annotations

from rover_nfs.errors import ErrorKind, RoverNfsError
from rover_nfs.protocol.results import MissionResult

__all__ = [
    "TransferCancelledError",
    "TransferError",
    "TransferStateError",
    "TransferTimeoutError",
    "VehicleRejectedError",
]


class TransferError(RoverNfsError):
    """A transfer ended without success.

    ``result`` is the vehicle's ``MAV_MISSION_RESULT`` (or ``TIMEOUT``), ``reason`` the
    sentence shown to the user, ``operation`` and ``mission_type`` what was being done,
    ``seq`` the item concerned (or ``None``), and ``maybe_completed`` is True when every item
    had reached the vehicle and only the final acknowledgement is missing: a read-back tells.
    """

    kind: ErrorKind | None = ErrorKind.LINK
    #: The vehicle's warnings around the failure (STATUSTEXT), oldest first; the link fills
    #: it in (they often say why: "Only 0 items are supported").
    vehicle_texts: tuple[str, ...] = ()

    def __init__(
        self,
        reason: str,
        *,
        result: MissionResult,
        operation: str,
        mission_type: int,
        seq: int | None = None,
        maybe_completed: bool = False,
    ) -> None:
        self.reason = reason
        self.result = result
        self.operation = operation
        self.mission_type = mission_type
        self.seq = seq
        self.maybe_completed = maybe_completed
        super().__init__(reason)

    def __str__(self) -> str:
        return self.reason


class VehicleRejectedError(TransferError):
    """The vehicle answered with an error (NACK, DENIED, NO_SPACE, ...)."""

    kind = ErrorKind.VEHICLE_REJECTED


class TransferTimeoutError(TransferError, TimeoutError):
    """The vehicle stopped answering (or cancelled the transfer because it stopped hearing us)."""

    kind = ErrorKind.LINK


class TransferCancelledError(TransferError):
    """The transfer was cancelled on our side."""

    kind = ErrorKind.INTERRUPTED


class TransferStateError(RoverNfsError, RuntimeError):
    """A call that the transfer's state does not allow (a programming error of the caller)."""
