"""What a transfer reports: its progress as it goes, and for an upload how many items, how
long, whether the vehicle confirmed it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rover_nfs.mission.model import MissionType
from rover_nfs.protocol import Progress

__all__ = ["ProgressCallback", "UploadReport"]

ProgressCallback = Callable[[Progress], None]
"""Called with each :class:`~rover_nfs.protocol.Progress` of an operation (upload, then the
read-back download when verifying)."""


@dataclass(frozen=True, slots=True)
class UploadReport:
    """The outcome of a successful :meth:`VehicleLink.upload
    <rover_nfs.link.VehicleLink.upload>`.

    An upload is successful only when the vehicle sent the final ``ACCEPTED``
    (``acknowledged``) or, that acknowledgement lost, the mission read back from the vehicle
    matches what was sent (``verified``); otherwise ``upload`` raises instead.
    """

    mission_type: MissionType
    item_count: int
    """Items sent (home included, for ArduPilot flight plans)."""
    elapsed_s: float
    """Seconds of the link's clock from the first ``MISSION_COUNT`` to the end (read-back
    included)."""
    content_hash: str
    """:meth:`Mission.content_hash <rover_nfs.mission.Mission.content_hash>` of what was sent."""
    acknowledged: bool
    """The vehicle sent the final ``MISSION_ACK ACCEPTED``."""
    verified: bool
    """The mission was read back and matched what was sent."""
    retries: int
    """Messages sent again: answers to the vehicle's repeated requests, and resends on timeout."""
    restarts: int = 0
    """Times the upload started again from ``MISSION_COUNT`` after the vehicle cancelled it
    (ArduPilot does so after 8 s without an item)."""
    transfer: str = "mission protocol"
    """Which transfer carried it: ``"mission protocol"`` or ``"MAVFTP"`` (ArduPilot's
    ``@MISSION`` file, then read back from the vehicle)."""

    @property
    def summary(self) -> str:
        """One line for people, such as ``101 mission items uploaded in 0.42 s (mission
        protocol); read-back matches: upload verified``."""
        what = f"{self.item_count} {self.mission_type.word} items"
        timing = f"{self.elapsed_s:.2f} s ({self.transfer})"
        if not self.acknowledged:
            lost = "reply to the close" if self.transfer == "MAVFTP" else "final ACK"
            text = f"{lost} lost; read-back matches: upload verified ({what}, {timing})"
        elif self.verified:
            text = f"{what} uploaded in {timing}; read-back matches: upload verified"
        else:
            text = f"{what} uploaded in {timing}; accepted by the vehicle (not read back)"
        extras = []
        if self.retries:
            extras.append(f"{self.retries} sent again")
        if self.restarts:
            extras.append(f"restarted {self.restarts}x after the vehicle cancelled")
        return f"{text} [{', '.join(extras)}]" if extras else text
