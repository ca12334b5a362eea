"""The MAVLink mission protocol (upload, download, clear, set current) and the MAVFTP client
as state machines, and ArduPilot's mission files.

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
- :mod:`~rover_nfs.protocol.codec`: mission items ⇄ pymavlink messages;
- :mod:`~rover_nfs.protocol.ftp`: :class:`FtpClient`, the ground side of MAVFTP as a machine
  for the link's one loop (``start_write(path, data, now_s)``, ``start_read(path, now_s)``,
  ``start_crc32(path, now_s)``, ``cancel(now_s)``), reporting :class:`FtpProgress`, then
  :class:`FtpComplete` or :class:`FtpFailed` (:mod:`~rover_nfs.protocol.ftp_events`, with
  :class:`FtpOperation` and :class:`FtpStats`); :class:`FtpConfig` its timeouts, retries and
  window (:mod:`~rover_nfs.protocol.ftp_config`); RTT-based timeouts in
  :mod:`~rover_nfs.protocol.ftp_timing`;
- :mod:`~rover_nfs.protocol.ftp_wire`: the MAVFTP payload (:class:`FtpPayload`),
  :class:`FtpOpcode` and :class:`NakError`, and :func:`crc32_ardupilot` (ArduPilot's CRC-32,
  what ``CalcFileCRC32`` answers);
- :mod:`~rover_nfs.protocol.mission_file`: ArduPilot's ``@MISSION/mission.dat``, ``fence.dat``
  and ``rally.dat`` (:func:`mission_file_path`, :func:`encode_mission_file`,
  :func:`decode_mission_file`, which raises :class:`MissionFileError`).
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
from rover_nfs.protocol.ftp import FtpClient
from rover_nfs.protocol.ftp_config import FtpConfig
from rover_nfs.protocol.ftp_events import (
    FtpComplete,
    FtpEvent,
    FtpFailed,
    FtpOperation,
    FtpProgress,
    FtpStats,
)
from rover_nfs.protocol.ftp_wire import FtpOpcode, FtpPayload, NakError, crc32_ardupilot
from rover_nfs.protocol.mission_file import (
    MissionFileError,
    decode_mission_file,
    encode_mission_file,
    mission_file_path,
)
from rover_nfs.protocol.results import MissionResult
from rover_nfs.protocol.transfer import MissionTransfer, TransferState

__all__ = [
    "Event",
    "FtpClient",
    "FtpComplete",
    "FtpConfig",
    "FtpEvent",
    "FtpFailed",
    "FtpOpcode",
    "FtpOperation",
    "FtpPayload",
    "FtpProgress",
    "FtpStats",
    "ItemRequested",
    "MissionFileError",
    "MissionResult",
    "MissionTransfer",
    "NakError",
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
    "crc32_ardupilot",
    "decode_mission_file",
    "encode_mission_file",
    "mission_file_path",
]
