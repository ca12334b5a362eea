"""The timing, retry and window settings of a MAVFTP client (:class:`FtpConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rover_nfs.protocol.ftp_wire import MAX_DATA_BYTES

__all__ = ["ARDUPILOT_REQUEST_QUEUE", "FtpConfig"]

#: ArduPilot queues at most this many MAVFTP requests (``ObjectBuffer<pending_ftp>(5)`` in
#: ``GCS_MAVLINK::ftp_init``, one queue for every link and ground station) and drops what does
#: not fit, silently, "treating it like lost data".
ARDUPILOT_REQUEST_QUEUE = 5


@dataclass(frozen=True, slots=True)
class FtpConfig:
    """How long to wait for the vehicle, how often to ask again, and how much to keep in flight.

    Timeouts follow the round trips the client measures (RFC 6298's smoothed RTT plus four
    times its variation, from replies to requests sent once only), within
    ``[min_timeout_s, max_timeout_s]``; after ``resends_before_backoff`` resends of the same
    request, each waits ``backoff`` times longer.
    """

    initial_timeout_s: float = 1.0
    """Wait for a reply before any round trip has been measured, in seconds."""

    min_timeout_s: float = 0.2
    """Shortest wait for a reply, in seconds: a floor under the measured timeout (ArduPilot's
    FTP thread polls its queue every 2 ms, but a loaded vehicle or radio adds jitter)."""

    max_timeout_s: float = 4.0
    """Longest wait for a reply, in seconds, however slow the measured round trips and however
    many resends."""

    backoff: float = 2.0
    """Past ``resends_before_backoff``, each resend of one request waits this many times longer
    than the one before (within ``max_timeout_s``); 1 keeps the measured timeout."""

    resends_before_backoff: int = 3
    """Resends of one request at the measured timeout before the waits grow. A radio that
    loses packets at random is best asked again at once (seen on ArduPilot SITL through 20 %
    loss each way: a 60-item upload took 2.3 s median, 4.3 s at most, with no growth, against
    3.1 s and 8.7 s doubling from the first resend); growing waits after a few cover an
    outage of the link without giving up."""

    max_retries: int = 8
    """Times one request is sent again without any reply before the operation fails. Any
    progress (a reply to any request of ours) starts every count afresh."""

    window: int = ARDUPILOT_REQUEST_QUEUE - 1
    """Requests (WriteFile, ReadFile) in flight at once. ArduPilot drops requests beyond its
    queue of :data:`ARDUPILOT_REQUEST_QUEUE`; one place is left for a resend or another
    ground station."""

    chunk_bytes: int = MAX_DATA_BYTES
    """Data bytes per WriteFile and ReadFile (at most 239)."""

    burst_bytes: int = MAX_DATA_BYTES
    """Data bytes per packet of a BurstReadFile (the request's ``size``; at most 239)."""

    session: int | None = None
    """The session number to ask for (ArduPilot uses the client's); ``None``: a new number
    for each client of this process, so that a session an earlier client left open is not
    taken for ours (ArduPilot frees an idle session after 3 s when another one starts)."""

    def __post_init__(self) -> None:
        for name in ("initial_timeout_s", "min_timeout_s", "max_timeout_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if self.min_timeout_s > self.max_timeout_s:
            raise ValueError(f"min_timeout_s ({self.min_timeout_s}) must not exceed "
                             f"max_timeout_s ({self.max_timeout_s})")
        if isinstance(self.backoff, bool) or not isinstance(self.backoff, (int, float)) or not (
                1.0 <= self.backoff <= 10.0):
            raise ValueError(f"backoff must be a number in 1..10, got {self.backoff!r}")
        _check_int("resends_before_backoff", self.resends_before_backoff, 0, 1000)
        _check_int("max_retries", self.max_retries, 0, 1000)
        _check_int("window", self.window, 1, 64)
        _check_int("chunk_bytes", self.chunk_bytes, 1, MAX_DATA_BYTES)
        _check_int("burst_bytes", self.burst_bytes, 1, MAX_DATA_BYTES)
        if self.session is not None:
            _check_int("session", self.session, 0, 255)


def _check_int(name: str, value: object, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")
