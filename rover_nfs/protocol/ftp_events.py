"""What a MAVFTP client reports: frozen event values, drained with ``FtpClient.events()``."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from rover_nfs.protocol.ftp_wire import NakError

__all__ = ["FtpComplete", "FtpEvent", "FtpFailed", "FtpOperation", "FtpProgress", "FtpStats"]


class FtpOperation(Enum):
    """What a client was started to do."""

    WRITE = "write"
    READ = "read"
    CRC32 = "crc32"


@dataclass(frozen=True, slots=True)
class FtpStats:
    """Counts for reports: ``messages_sent`` (resends included), ``retries`` (resends after a
    timeout), ``replies_ignored`` (duplicates, late replies, other sessions), ``rtt_s`` the
    smoothed round trip (``None``: none measured), ``rtt_samples``, ``timeout_s`` the wait the
    client used last."""

    messages_sent: int = 0
    retries: int = 0
    replies_ignored: int = 0
    rtt_s: float | None = None
    rtt_samples: int = 0
    timeout_s: float = 0.0


@dataclass(frozen=True, slots=True)
class FtpProgress:
    """``done_bytes`` of the file are through (acknowledged, or received); ``total_bytes`` is
    the file's size (``None``: not known yet; a read learns it at the end of the file)."""

    operation: FtpOperation
    done_bytes: int
    total_bytes: int | None


@dataclass(frozen=True, slots=True)
class FtpComplete:
    """The operation ended well: every byte written and acknowledged (write), the whole file
    (``data``, read), or the vehicle's CRC-32 of the file (``crc32``, ArduPilot's
    :func:`~rover_nfs.protocol.ftp_wire.crc32_ardupilot`).

    ``close_confirmed`` is True when the vehicle acknowledged the end of the session
    (``TerminateSession``); False when that acknowledgement never came (the session ends
    by the vehicle's timeout: ArduPilot closes an idle file, and commits a mission file, when
    another session starts 3 s or more after its last reply). A CRC opens no session: True.
    A write is not proof of what the vehicle keeps: read the file back.
    """

    operation: FtpOperation
    path: str
    data: bytes | None = None
    crc32: int | None = None
    close_confirmed: bool = True
    stats: FtpStats | None = None


@dataclass(frozen=True, slots=True)
class FtpFailed:
    """The operation ended without success.

    ``nak_error`` is the vehicle's NAK (``None``: a timeout or a local decision), ``errno``
    the errno of a ``FailErrno`` NAK. ``vehicle_copy_may_have_changed`` is False only when the
    vehicle's copy of the file cannot have changed: nothing was asked to change it (a read, a
    CRC, a refused CreateFile), or for ArduPilot's ``@MISSION`` files, which are parsed only
    when closed and whole, when some part of the file never left us. ``cancelled``: ended by
    :meth:`~rover_nfs.protocol.ftp.FtpClient.cancel`. ``vehicle_answered``: some reply of
    the vehicle's came during the operation (False: it never answered MAVFTP at all).
    """

    operation: FtpOperation
    path: str
    reason: str
    nak_error: NakError | None = None
    errno: int | None = None
    vehicle_copy_may_have_changed: bool = False
    cancelled: bool = False
    stats: FtpStats | None = None
    vehicle_answered: bool = False


FtpEvent = FtpProgress | FtpComplete | FtpFailed
