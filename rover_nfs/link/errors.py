"""Errors the link adds to those of the protocol and mission layers."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rover_nfs.errors import ErrorKind, RoverNfsError
from rover_nfs.mission.errors import VerifyError

if TYPE_CHECKING:
    from rover_nfs.protocol import FtpFailed

__all__ = ["FtpCloseUnconfirmedError", "FtpTransferError", "UploadUnconfirmedError"]


class UploadUnconfirmedError(VerifyError):
    """The vehicle's final acknowledgement (by MAVFTP: its reply to the close) was lost and
    the read-back differs from what was sent: the upload did not complete (exit code 7, as for
    any read-back that differs)."""

    #: What was lost: the mission protocol's final ACK, or MAVFTP's reply to the close.
    lost = "final ACK"

    def __str__(self) -> str:
        return f"{self.lost} lost; read-back differs from what was sent: {self.difference}; " \
               "the upload did not complete"


class FtpCloseUnconfirmedError(UploadUnconfirmedError):
    """By MAVFTP: the vehicle never answered the close, and the copy read back is not what was
    sent."""

    lost = "reply to the close"


class FtpTransferError(RoverNfsError):
    """A MAVFTP operation failed: the vehicle refused (a NAK: ``nak`` names it) or stopped
    answering.

    ``vehicle_copy_may_have_changed`` is False only when the vehicle's file cannot have changed
    (nothing was committed): the mission protocol may then be used instead.
    """

    kind: ErrorKind | None = ErrorKind.LINK

    def __init__(self, reason: str, *, operation: str, path: str,
                 vehicle_copy_may_have_changed: bool, nak: str | None = None,
                 vehicle_answered: bool = True) -> None:
        self.reason = reason
        #: Some reply to MAVFTP came from the vehicle (False: it never answered it at all).
        self.vehicle_answered = vehicle_answered
        self.operation = operation
        self.path = path
        self.vehicle_copy_may_have_changed = vehicle_copy_may_have_changed
        self.nak = nak
        self.kind = ErrorKind.VEHICLE_REJECTED if nak is not None else ErrorKind.LINK
        super().__init__(reason)

    def __str__(self) -> str:
        return self.reason

    @classmethod
    def from_event(cls, event: FtpFailed) -> FtpTransferError:
        nak = None if event.nak_error is None else str(getattr(event.nak_error, "name",
                                                               event.nak_error))
        operation = event.operation.value
        return cls(f"MAVFTP {operation} of {event.path} failed: {event.reason}",
                   operation=operation, path=event.path,
                   vehicle_copy_may_have_changed=event.vehicle_copy_may_have_changed, nak=nak,
                   vehicle_answered=event.vehicle_answered)
