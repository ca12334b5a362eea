"""What a mission transfer reports: frozen event values, drained with ``events()``."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from rover_nfs.mission.model import Mission, MissionType
from rover_nfs.protocol.errors import (
    TransferCancelledError,
    TransferError,
    TransferTimeoutError,
    VehicleRejectedError,
)
from rover_nfs.protocol.results import MissionResult

__all__ = [
    "Event",
    "ItemRequested",
    "Operation",
    "Progress",
    "TransferComplete",
    "TransferFailed",
    "VehicleNack",
]


class Operation(Enum):
    """The four operations of the mission protocol."""

    UPLOAD = "upload"
    DOWNLOAD = "download"
    CLEAR = "clear"
    SET_CURRENT = "set current"


@dataclass(frozen=True, slots=True)
class ItemRequested:
    """During an upload the vehicle asked for item ``seq`` (and was sent it)."""

    mission_type: MissionType
    seq: int
    total: int


@dataclass(frozen=True, slots=True)
class Progress:
    """``done`` of ``total`` items are through: acknowledged by the vehicle's next request
    (upload) or received (download)."""

    operation: Operation
    mission_type: MissionType
    done: int
    total: int


@dataclass(frozen=True, slots=True)
class VehicleNack:
    """A ``MISSION_ACK`` with an error that does not end the transfer (such as
    ``INVALID_SEQUENCE`` for a duplicate item, which ArduPilot sends and then carries on)."""

    operation: Operation
    mission_type: MissionType
    result: MissionResult


@dataclass(frozen=True, slots=True)
class TransferComplete:
    """The operation succeeded: the vehicle sent the final ``ACCEPTED`` (upload, clear), the
    last item arrived (download, with ``mission``), or the current item is ``seq``."""

    operation: Operation
    mission_type: MissionType
    count: int = 0
    mission: Mission | None = None
    seq: int | None = None


@dataclass(frozen=True, slots=True)
class TransferFailed:
    """The operation ended without success; the transfer refuses to start another.

    ``by_vehicle`` tells a vehicle's answer from a local decision (timeout, cancel);
    ``maybe_completed`` that every item reached the vehicle and only the final acknowledgement
    is missing. :meth:`error` is the exception to raise for it.
    """

    operation: Operation
    mission_type: MissionType
    result: MissionResult
    reason: str
    seq: int | None = None
    by_vehicle: bool = False
    maybe_completed: bool = False

    def error(self) -> TransferError:
        """The :class:`TransferError` subclass for this failure, with its ``kind``."""
        # A lost final acknowledgement and a vehicle that gave up on us are link trouble.
        if self.result is MissionResult.TIMEOUT or self.maybe_completed or (
            self.result is MissionResult.OPERATION_CANCELLED and self.by_vehicle
        ):
            cls: type[TransferError] = TransferTimeoutError
        elif self.result is MissionResult.OPERATION_CANCELLED:
            cls = TransferCancelledError
        elif self.by_vehicle:
            cls = VehicleRejectedError
        else:
            cls = TransferError
        return cls(
            self.reason,
            result=self.result,
            operation=self.operation.value,
            mission_type=int(self.mission_type),
            seq=self.seq,
            maybe_completed=self.maybe_completed,
        )


Event = ItemRequested | Progress | VehicleNack | TransferComplete | TransferFailed
