"""The timing and retry settings of a mission transfer (defaults from the MAVLink spec)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["TransferConfig"]


@dataclass(frozen=True, slots=True)
class TransferConfig:
    """How long to wait for the vehicle, and how often to ask again.

    The defaults are the MAVLink mission protocol's recommendations. Over a lossy radio, a
    transfer fails when ``max_retries + 1`` exchanges in a row are lost: with a loss rate ``p``
    each way an exchange fails with ``q = 1 - (1 - p)**2``, so downloading ``n`` items fails
    with probability about ``n * q**(max_retries + 1)`` (20 % loss, 100 items: 20 % with 5
    retries, 0.1 % with 10). Raise ``max_retries`` for such links.
    """

    operation_timeout_s: float = 1.5
    """Wait for an answer to a message that starts an operation (``MISSION_COUNT``,
    ``MISSION_REQUEST_LIST``, ``MISSION_CLEAR_ALL``, the set-current command) or that the
    vehicle answers with its next request (an uploaded item), before sending it again.
    ArduPilot re-requests an item itself after about 1 s, so this seldom fires on upload."""

    item_timeout_s: float = 0.25
    """Wait for a requested item during a download before requesting it again."""

    max_retries: int = 5
    """Times one message is sent again without any answer before the transfer fails with
    ``TIMEOUT``. Any answer from the vehicle about the transfer starts the count afresh."""

    stall_timeout_s: float = 30.0
    """Fail with ``TIMEOUT`` when a transfer has made no progress (no new item requested or
    received) for this long, however busily the vehicle answers; a bound for vehicles that
    keep rejecting without giving up (ArduPilot itself cancels an upload after 8 s)."""

    def __post_init__(self) -> None:
        for name in ("operation_timeout_s", "item_timeout_s", "stall_timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if isinstance(self.max_retries, bool) or not isinstance(self.max_retries, int) or (
                self.max_retries < 0):
            raise ValueError(f"max_retries must be a non-negative integer, got "
                             f"{self.max_retries!r}")
