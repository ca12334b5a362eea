"""Waiting for a vehicle whose mission storage is not ready yet, for either transfer.

ArduPilot, in its first seconds after boot, refuses every ``MISSION_COUNT`` with ``NO_SPACE``
and "Only 0 items are supported", and takes a ``mission.dat`` written over MAVFTP while
keeping only home of it (seen on Rover SITL: refused 1 s after the port opened, accepted 2 s
later). Each transfer tells such a refusal from a real one; :class:`StorageWait` paces the
retries.
"""

from __future__ import annotations

from rover_nfs.link.session import LinkSession

__all__ = ["DEFAULT_STORAGE_WAIT_S", "STORAGE_RETRY_INTERVAL_S", "StorageWait"]

#: How long an upload waits for a vehicle whose mission storage is not ready yet.
DEFAULT_STORAGE_WAIT_S = 15.0
#: Pause between those attempts.
STORAGE_RETRY_INTERVAL_S = 1.0


class StorageWait:
    """Retries while the vehicle's mission storage is not ready (ArduPilot's first seconds):
    says so once, pauses :data:`STORAGE_RETRY_INTERVAL_S` between tries, and ends
    ``wait_s`` after the first refusal. One per upload, for either transfer."""

    def __init__(self, session: LinkSession, wait_s: float = DEFAULT_STORAGE_WAIT_S) -> None:
        self.session = session
        self.wait_s = wait_s
        self.deadline_s: float | None = None

    def again(self, said: str) -> bool:
        """After a refusal (``said``: what the vehicle answered): True once paused for the
        next try, False when the wait is over."""
        session = self.session
        if self.deadline_s is None:
            self.deadline_s = session.clock() + self.wait_s
            session.tell(f"the vehicle's mission storage is not ready yet ({said}): retrying "
                         f"for up to {self.wait_s:g} s")
        if session.clock() + STORAGE_RETRY_INTERVAL_S > self.deadline_s:
            return False
        session.pause(STORAGE_RETRY_INTERVAL_S)
        return True
