"""The MAVLink mission protocol (upload, download, clear, set current) as a state machine.

This package contains no networking code at all and never reads a clock: a
:class:`MissionTransfer` is fed received messages and the time, and hands back the messages
to send, the events that happened and when it next needs attention. The link layer runs it
over a pymavlink connection; tests run it against a fake vehicle with an explicit clock.

Layout:

- :mod:`~rover_nfs.protocol.transfer`: :class:`MissionTransfer`, filtering and lifecycle;
- :mod:`~rover_nfs.protocol.operations`: the four operations and their transitions;
- :mod:`~rover_nfs.protocol.config`: :class:`TransferConfig` (timeouts, retries);
- :mod:`~rover_nfs.protocol.events`, :mod:`~rover_nfs.protocol.results`,
  :mod:`~rover_nfs.protocol.errors`: what it reports;
- :mod:`~rover_nfs.protocol.codec`: mission items ⇄ pymavlink messages.
"""

from rover_nfs.protocol.config import TransferConfig
from rover_nfs.protocol.errors import (
    TransferCancelledError,
    TransferError,
    TransferStateError,
    TransferTimeoutError,
    VehicleRejectedError,
)
from rover_nfs.protocol.events import (
    Event,
    ItemRequested,
    Operation,
    Progress,
    TransferComplete,
    TransferFailed,
    VehicleNack,
)
from rover_nfs.protocol.results import MissionResult
from rover_nfs.protocol.transfer import MissionTransfer, TransferState

__all__ = [
    "Event",
    "ItemRequested",
    "MissionResult",
    "MissionTransfer",
    "Operation",
    "Progress",
    "TransferCancelledError",
    "TransferComplete",
    "TransferConfig",
    "TransferError",
    "TransferFailed",
    "TransferState",
    "TransferStateError",
    "TransferTimeoutError",
    "VehicleNack",
    "VehicleRejectedError",
]
