"""The link: mission transfers with a real vehicle over a pymavlink connection.

The only part of the package that does I/O on a vehicle link. It opens a connection string,
finds the vehicle by its heartbeat, and runs the sans-I/O
:class:`~rover_nfs.protocol.MissionTransfer`, :class:`~rover_nfs.protocol.FtpClient` (and
every other machine that talks to the vehicle) in its one loop, with a deadline on every wait.
It never prints; callers (the CLI, field scripts) report. Typical use::

    from rover_nfs.link import connect
    from rover_nfs.mission import MissionType

    with connect("tcp:127.0.0.1:5760", timeout_s=10) as link:
        report = link.upload(link.mission_for_vehicle(mission))   # verified by read-back
        print(report.summary)
        fence = link.download(MissionType.FENCE)

Layout:

- :mod:`~rover_nfs.link.connection`: connection strings → :class:`MavConnection`
  (:mod:`~rover_nfs.link.mav_connection`: MAVLink 2, ArduPilot dialect, deadlines, errors as
  :class:`~rover_nfs.errors.LinkError`); a serial device →
  :class:`~rover_nfs.link.serial_link.SerialConnection` (reopened when unplugged and back,
  noise told from MAVLink, the radio's ``RADIO_STATUS``);
- :mod:`~rover_nfs.link.serial_ports`, :mod:`~rover_nfs.link.serial_auto`,
  :mod:`~rover_nfs.link.radio`: the serial ports and what they are, ``--connect auto``, and
  pacing our sends by the radio's transmit buffer;
- :mod:`~rover_nfs.link.loop`: :func:`~rover_nfs.link.loop.drive`, the one loop, and our
  heartbeat's schedule;
- :mod:`~rover_nfs.link.discovery`: :func:`find_vehicle` and :class:`VehicleInfo`;
- :mod:`~rover_nfs.link.vehicle`: :func:`connect` and :class:`VehicleLink` (upload, download,
  clear, set current; the vehicle's capabilities; which transfer carries a list);
- :mod:`~rover_nfs.link.session`: what the transfers run on (connection, clock, heartbeat,
  ids, the link's loop for a machine); :mod:`~rover_nfs.link.storage`: waiting while the
  vehicle's mission storage is not ready;
- :mod:`~rover_nfs.link.mission_protocol`: lists by the mission protocol (restarts, the
  vehicle's reasons quoted, a lost acknowledgement settled by reading back);
- :mod:`~rover_nfs.link.transfer_method`, :mod:`~rover_nfs.link.ftp_missions`: MAVFTP or the
  mission protocol (``transfer="auto"``), and ArduPilot's ``@MISSION`` files over MAVFTP, each
  upload proven by reading the vehicle's copy back;
- :mod:`~rover_nfs.link.report`, :mod:`~rover_nfs.link.errors`: what a transfer reports;
- :mod:`~rover_nfs.link.signing`: MAVLink 2 signing keys (``connect(..., signing_key=...)``);
- :mod:`~rover_nfs.link.forward`: other ground stations sharing the link
  (``connect(..., forward=[...])``), as MAVProxy's ``--out``.
"""

from rover_nfs.link.connection import MavConnection, open_connection
from rover_nfs.link.discovery import VehicleInfo, find_vehicle
from rover_nfs.link.errors import FtpTransferError, UploadUnconfirmedError
from rover_nfs.link.report import UploadReport
from rover_nfs.link.transfer_method import TransferMethod
from rover_nfs.link.vehicle import (
    DEFAULT_RETRIES,
    DEFAULT_STORAGE_WAIT_S,
    DEFAULT_UPLOAD_ATTEMPTS,
    ProgressCallback,
    VehicleLink,
    connect,
    link_config,
)

__all__ = [
    "DEFAULT_RETRIES",
    "DEFAULT_STORAGE_WAIT_S",
    "DEFAULT_UPLOAD_ATTEMPTS",
    "FtpTransferError",
    "MavConnection",
    "ProgressCallback",
    "TransferMethod",
    "UploadReport",
    "UploadUnconfirmedError",
    "VehicleInfo",
    "VehicleLink",
    "connect",
    "find_vehicle",
    "link_config",
    "open_connection",
]
