"""A vehicle on a link: :func:`connect`, and :class:`VehicleLink`'s mission transfers.

:func:`connect` opens a connection string (with its forwards to other ground stations and its
signing key) and finds the vehicle by its heartbeat. :class:`VehicleLink` holds the
:class:`~rover_nfs.link.session.LinkSession` (connection, clock, heartbeat, ids) and, for each
upload or download, picks the transfer: MAVFTP (:mod:`rover_nfs.link.ftp_missions`) when the
vehicle's capabilities (``AUTOPILOT_VERSION``, asked for once) advertise it, or the mission
protocol (:mod:`rover_nfs.link.mission_protocol`), falling back from the one to the other
when MAVFTP fails before the vehicle's copy could have changed. It also checks a mission's
numbering against the autopilot, and says once when a signed link's vehicle replies unsigned.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import InputError, LinkError
from rover_nfs.link.connection import MavConnection, open_connection
from rover_nfs.link.discovery import VehicleInfo, find_vehicle
from rover_nfs.link.errors import FtpTransferError
from rover_nfs.link.forward import ForwardingConnection, open_forwards
from rover_nfs.link.ftp_missions import FtpMissions, FtpRoundTrips
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock, Heartbeat, Machine
from rover_nfs.link.mission_protocol import MissionProtocol
from rover_nfs.link.report import ProgressCallback, UploadReport
from rover_nfs.link.serial_auto import is_auto, open_auto
from rover_nfs.link.session import LinkSession
from rover_nfs.link.signing import SigningKey
from rover_nfs.link.storage import DEFAULT_STORAGE_WAIT_S, StorageWait
from rover_nfs.link.transfer_method import FTP_WORDS, MISSION_WORDS, TransferMethod
from rover_nfs.mission.errors import MissionError, VerifyError
from rover_nfs.mission.model import Mission, MissionType
from rover_nfs.protocol import TransferConfig
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.exchanges import CapabilityQuery
from rover_nfs.protocol.ftp_config import FtpConfig
from rover_nfs.protocol.identity import (
    DEFAULT_SOURCE_COMPONENT,
    DEFAULT_SOURCE_SYSTEM,
    check_source_ids,
)

__all__ = ["DEFAULT_RETRIES", "DEFAULT_STORAGE_WAIT_S", "DEFAULT_UPLOAD_ATTEMPTS",
           "UNSIGNED_REPLIES_WARNING",
           "ProgressCallback", "VehicleLink", "connect", "link_config"]

#: Retries per message before a transfer gives up. The MAVLink spec's 5 is meant for good
#: links; on a radio losing 20 % each way an exchange fails with q = 0.36, and a download of
#: n items fails with about n·q^(retries+1): 22 % for 100 items with 5 retries, 0.13 % with
#: 10 (0.9 % for 700 items). The price is a later verdict on a vehicle that is really gone:
#: 11 silent timeouts, 16.5 s for a whole operation, 2.75 s for a downloaded item.
DEFAULT_RETRIES = 10
#: Upload attempts when the vehicle cancels (ArduPilot does after 8 s without an item, which
#: at 20 % loss each way befalls about 3 % of 100-item uploads; the retry starts afresh).
DEFAULT_UPLOAD_ATTEMPTS = 3
#: How long to wait for the vehicle's ``AUTOPILOT_VERSION`` (asked for once a second).
CAPABILITIES_TIMEOUT_S = 3.0

#: What :meth:`VehicleLink.signing_warning` says, once, on a signed link whose vehicle does not
#: sign: its replies could come from anyone on the link.
UNSIGNED_REPLIES_WARNING = "the vehicle's replies are not signed"


def link_config(*, retries: int = DEFAULT_RETRIES) -> TransferConfig:
    """The spec's timeouts with the link's retry count (see :data:`DEFAULT_RETRIES`)."""
    return TransferConfig(max_retries=retries)


class VehicleLink:
    """Mission transfers with one vehicle over one connection; use :func:`connect`.

    One operation at a time; each call blocks until it ends, for at most the transfer's
    retry budget (``config``). A context manager: leaving the block closes the connection.
    """

    def __init__(self, connection: MavConnection | ForwardingConnection, vehicle: VehicleInfo,
                 *, config: TransferConfig | None = None,
                 upload_attempts: int = DEFAULT_UPLOAD_ATTEMPTS,
                 clock: Clock = SYSTEM_CLOCK, heartbeat: Heartbeat | None = None,
                 storage_wait_s: float = DEFAULT_STORAGE_WAIT_S,
                 notice: Callable[[str], None] | None = None,
                 ftp_config: FtpConfig | None = None,
                 source: tuple[int, int] | None = None) -> None:
        if upload_attempts < 1:
            raise ValueError(f"upload_attempts must be at least 1, got {upload_attempts!r}")
        #: The link beneath the transfers: connection, vehicle, clock, heartbeat, our ids.
        #: Our ids are the connection's own by default.
        self.session = LinkSession(
            connection, vehicle, clock=clock, heartbeat=heartbeat, notice=notice,
            source=source if source is not None else getattr(connection, "source", None) or (
                DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT))
        self.config = config if config is not None else link_config()
        self.upload_attempts = upload_attempts
        #: How long an upload retries while the vehicle's mission storage is not ready.
        self.storage_wait_s = storage_wait_s
        #: MAVFTP's timeouts, retries and window (``None``: :class:`~rover_nfs.protocol.FtpConfig`'s
        #: defaults).
        self.ftp_config = ftp_config
        #: Which transfer carried the last successful upload or download ("MAVFTP" or
        #: "mission protocol"), for reports.
        self.last_transfer: str | None = None
        self._ftp_round_trips = FtpRoundTrips()
        self._capabilities: int | None = None
        self._capabilities_asked = False
        self._signing_warned = False

    # The session's parts, as the link's (the run layer drives its own machines with them).

    @property
    def connection(self) -> MavConnection | ForwardingConnection:
        return self.session.connection

    @connection.setter
    def connection(self, connection: MavConnection | ForwardingConnection) -> None:
        self.session.connection = connection

    @property
    def vehicle(self) -> VehicleInfo:
        return self.session.vehicle

    @property
    def source(self) -> tuple[int, int]:
        """Our (system, component), given to every machine on the link so that it ignores
        answers addressed to another ground station."""
        return self.session.source

    @property
    def clock(self) -> Clock:
        """The link's one clock: every loop on it, and every wait, reads this."""
        return self.session.clock

    @property
    def heartbeat(self) -> Heartbeat:
        """Our heartbeat's schedule, kept across the loops run one after another."""
        return self.session.heartbeat

    @property
    def notice(self) -> Callable[[str], None] | None:
        """Called with a sentence when the link does something the user should know of
        (waiting for the vehicle's storage, falling back to another transfer); None: quiet."""
        return self.session.notice

    @notice.setter
    def notice(self, notice: Callable[[str], None] | None) -> None:
        self.session.notice = notice

    @property
    def url(self) -> str:
        return self.connection.url

    @property
    def unsigned_replies(self) -> int:
        """Messages from the vehicle's system that arrived unsigned (counted on a signed link
        only; telemetry radios' own RADIO_STATUS excluded)."""
        signatures = self.connection.signatures
        return signatures.unsigned_by_system[self.vehicle.system_id] if signatures.key_set else 0

    def signing_warning(self) -> str | None:
        """:data:`UNSIGNED_REPLIES_WARNING` the first time it applies (a signing key is set and
        the vehicle has replied unsigned), then None: for the caller to show once."""
        if self._signing_warned or not self.unsigned_replies:
            return None
        self._signing_warned = True
        count = self.unsigned_replies
        return f"{UNSIGNED_REPLIES_WARNING} ({count} unsigned message{'s' * (count != 1)} " \
               f"from system {self.vehicle.system_id}; it may not have the key)"

    def __enter__(self) -> VehicleLink:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        """Close the connection (idempotent)."""
        self.connection.close()

    # -- operations --------------------------------------------------------------------------

    def mission_for_vehicle(self, mission: Mission) -> Mission:
        """``mission`` numbered as this vehicle expects: ArduPilot keeps home at seq 0, other
        autopilots get the waypoints from seq 0 (the home item is dropped)."""
        return mission if self.vehicle.is_ardupilot else mission.without_home()

    @property
    def capabilities(self) -> int | None:
        """The vehicle's ``AUTOPILOT_VERSION.capabilities`` (``MAV_PROTOCOL_CAPABILITY_*``
        bits), asked for once per link; ``None`` when it did not say within
        :data:`CAPABILITIES_TIMEOUT_S`."""
        if not self._capabilities_asked:
            self._capabilities_asked = True
            query = CapabilityQuery(self.session.target, now_s=self.clock(),
                                    timeout_s=CAPABILITIES_TIMEOUT_S, retry_interval_s=1.0,
                                    source=self.source)
            self.session.run(query)
            self._capabilities = query.result
        return self._capabilities

    @property
    def ftp_advertised(self) -> bool:
        """The vehicle is ArduPilot and advertises MAVFTP (``MAV_PROTOCOL_CAPABILITY_FTP``)."""
        capabilities = self.capabilities if self.vehicle.is_ardupilot else None
        return capabilities is not None and bool(
            capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_FTP)

    def uses_ftp(self, transfer: TransferMethod | str = TransferMethod.AUTO) -> bool:
        """Whether ``transfer`` means MAVFTP on this vehicle (``auto``: when it advertises it;
        only ArduPilot serves its missions as files)."""
        method = TransferMethod.parse(transfer)
        if method is TransferMethod.AUTO:
            return self.ftp_advertised
        if method is TransferMethod.FTP and not self.vehicle.is_ardupilot:
            raise InputError(f"only ArduPilot serves its missions as files over MAVFTP, and "
                             f"the vehicle is {self.vehicle.describe()}: use the mission "
                             "protocol", field="transfer", value="ftp")
        return method is TransferMethod.FTP

    def upload(self, mission: Mission, *, verify: bool = True,
               progress: ProgressCallback | None = None,
               transfer: TransferMethod | str = TransferMethod.AUTO) -> UploadReport:
        """Upload ``mission`` (its ``mission_type`` says which list) and confirm it.

        ``transfer`` picks MAVFTP or the mission protocol (:class:`TransferMethod`; ``auto``
        falls back to the mission protocol, with a notice, when MAVFTP fails before the
        vehicle's copy could have changed). By MAVFTP the upload is done only when the file
        read back from the vehicle matches (always, ``verify`` or not). By the mission
        protocol success needs the vehicle's final ``ACCEPTED``; with ``verify`` the mission
        is then read back and must match; if that ``ACCEPTED`` is lost the mission is read back
        even without ``verify``, and the upload counts as done only if the read-back matches.
        Raises :class:`~rover_nfs.protocol.TransferError` (rejected, no answer, cancelled),
        :class:`FtpTransferError`, :class:`~rover_nfs.mission.VerifyError` (read-back
        differs) or :class:`LinkError`.
        """
        self._check_numbering(mission)
        method = TransferMethod.parse(transfer)
        if self.uses_ftp(method):
            try:
                report = self._ftp().upload(
                    mission, storage=self.storage_wait(), progress=progress,
                    retry_unanswered=method is TransferMethod.FTP)
                self.last_transfer = FTP_WORDS
                return report
            except FtpTransferError as error:
                if method is not TransferMethod.AUTO or error.vehicle_copy_may_have_changed:
                    raise
                self.tell(f"{error}; the vehicle's {mission.mission_type.word} is "
                           f"unchanged: uploading by the {MISSION_WORDS} instead")
            except VerifyError as error:
                # The vehicle took the file and holds something else (ArduPilot acknowledges
                # the close of a file it then refuses, e.g. beyond its capacity): its state is
                # known, and the mission protocol says why it refuses, if it does.
                if method is not TransferMethod.AUTO:
                    raise
                self.tell(f"by MAVFTP the vehicle's copy is not what was sent ({error}): "
                           f"uploading by the {MISSION_WORDS} instead")
        report = self._mission_protocol().upload(mission, verify=verify, progress=progress,
                                                 storage=self.storage_wait())
        self.last_transfer = MISSION_WORDS
        return report

    def download(self, mission_type: MissionType = MissionType.MISSION, *,
                 progress: ProgressCallback | None = None,
                 transfer: TransferMethod | str = TransferMethod.AUTO) -> Mission:
        """The vehicle's list of ``mission_type``; for ArduPilot flight plans seq 0 is home.

        ``transfer`` as for :meth:`upload` (``auto`` falls back to the mission protocol when
        MAVFTP fails)."""
        method = TransferMethod.parse(transfer)
        if self.uses_ftp(method):
            try:
                downloaded = self._ftp().download(mission_type, progress=progress)
                self.last_transfer = FTP_WORDS
                return downloaded
            except FtpTransferError as error:
                if method is not TransferMethod.AUTO:
                    raise
                self.tell(f"{error}: reading by the {MISSION_WORDS} instead")
        downloaded = self._mission_protocol().download(mission_type, progress=progress)
        self.last_transfer = MISSION_WORDS
        return downloaded

    def clear(self, mission_type: MissionType = MissionType.MISSION) -> None:
        """Delete the vehicle's list of ``mission_type``."""
        self._mission_protocol().clear(mission_type)

    def set_current(self, seq: int) -> None:
        """Make flight-plan item ``seq`` the vehicle's current one."""
        self._mission_protocol().set_current(seq)

    def run(self, machine: Machine, *, on_event: Callable[[Any], None] | None = None,
            on_message: Callable[[Message, float], None] | None = None) -> None:
        """Run ``machine`` to its end in the link's loop (:meth:`LinkSession.run
        <rover_nfs.link.session.LinkSession.run>`: an interrupt is raised once it has
        stopped)."""
        self.session.run(machine, on_event=on_event, on_message=on_message)

    def storage_wait(self) -> StorageWait:
        """A fresh wait for the vehicle's mission storage, for one upload's retries."""
        return StorageWait(self.session, self.storage_wait_s)

    def pause(self, duration_s: float) -> None:
        """Wait ``duration_s`` on the link's clock, keeping our heartbeat going."""
        self.session.pause(duration_s)

    def tell(self, sentence: str) -> None:
        """Say ``sentence`` to :attr:`notice` (if set)."""
        self.session.tell(sentence)

    # -- internals ---------------------------------------------------------------------------

    def _check_numbering(self, mission: Mission) -> None:
        if mission.mission_type != MissionType.MISSION or not mission.items:
            return
        if self.vehicle.is_ardupilot and not mission.home_seq0:
            raise MissionError("ArduPilot takes seq 0 of a flight plan as home, so this "
                               "mission's first item would be lost: give it a home item "
                               "(Mission.with_home)")
        if not self.vehicle.is_ardupilot and mission.home_seq0:
            raise MissionError(f"the vehicle ({self.vehicle.describe()}) is not ArduPilot and "
                               "keeps no home at seq 0: upload mission_for_vehicle(mission)")

    def _mission_protocol(self) -> MissionProtocol:
        return MissionProtocol(self.session, self.config, upload_attempts=self.upload_attempts)

    def _ftp(self) -> FtpMissions:
        return FtpMissions(self.session, self.ftp_config, upload_attempts=self.upload_attempts,
                           round_trips=self._ftp_round_trips)


def connect(url: str, *, target_system: int | None = None, timeout_s: float = 10.0,
            config: TransferConfig | None = None,
            signing_key: SigningKey | None = None,
            clock: Clock = SYSTEM_CLOCK,
            notice: Callable[[str], None] | None = None,
            ftp_config: FtpConfig | None = None,
            source_system: int = DEFAULT_SOURCE_SYSTEM,
            source_component: int = DEFAULT_SOURCE_COMPONENT,
            forward: Sequence[str] = (),
            forward_notice: Callable[[str], None] | None = None) -> VehicleLink:
    """Open ``url`` and find the vehicle on it by its heartbeat, within ``timeout_s``.

    ``url`` is a pymavlink connection string (``tcp:HOST:PORT``, ``udp:``/``udpin:HOST:PORT``,
    ``udpout:HOST:PORT``, ``/dev/ttyUSB0,57600``), or ``auto`` / ``auto,BAUD`` for the serial
    port a vehicle answers on (:mod:`rover_nfs.link.serial_auto`); ``target_system`` picks a
    vehicle by system id (default: the first vehicle heard); ``config`` sets the transfers' timeouts
    and retries (default :func:`link_config`), ``ftp_config`` MAVFTP's; ``signing_key``
    signs what we send (MAVLink 2 signing; see :meth:`VehicleLink.signing_warning`);
    ``notice`` is told, in a sentence, what the link does on its own (see
    :attr:`VehicleLink.notice`). ``source_system``/``source_component`` are our ids (see
    :mod:`rover_nfs.protocol.identity` for the defaults and when to change them).
    ``forward`` are URLs of other ground stations to pass the vehicle's messages on to, and
    theirs to the vehicle (see :mod:`rover_nfs.link.forward`), opened first: one that cannot
    be opened raises :class:`LinkError` before the vehicle's link is opened;
    ``forward_notice`` (default ``notice``) hears when one is dropped later. Raises
    :class:`LinkError` naming ``url``.
    """
    if target_system is not None and not 1 <= target_system <= 255:
        raise ValueError(f"target_system must be within 1..255, got {target_system!r}")
    if not timeout_s > 0:
        raise ValueError(f"timeout_s must be positive, got {timeout_s!r}")
    bad_ids = check_source_ids(source_system, source_component)
    if bad_ids is not None:
        raise InputError(bad_ids)
    forwards = open_forwards(forward, connect_timeout_s=timeout_s)
    try:
        if is_auto(url):  # the serial port a vehicle answers on
            connection = open_auto(url, target_system=target_system, timeout_s=timeout_s,
                                   signing_key=signing_key, clock=clock, notice=notice,
                                   source_system=source_system,
                                   source_component=source_component)
        else:
            connection = open_connection(url, connect_timeout_s=timeout_s,
                                         signing_key=signing_key, clock=clock, notice=notice,
                                         source_system=source_system,
                                         source_component=source_component)
    except BaseException:
        for opened in forwards:
            opened.close()
        raise
    link_connection: MavConnection | ForwardingConnection = connection
    if forwards:
        link_connection = ForwardingConnection(
            connection, forwards, say=forward_notice if forward_notice is not None else notice)
    try:
        heartbeat = Heartbeat()
        vehicle = find_vehicle(connection, target_system=target_system, timeout_s=timeout_s,
                               clock=clock, heartbeat=heartbeat)
    except LinkError:
        link_connection.close()
        hint = connection.signatures.failure_hint()
        if hint is None or not connection.signatures.key_set:
            raise
        # Heartbeats that fail the signature check were dropped: say so rather than "nothing".
        raise LinkError(f"no vehicle heartbeat with a valid signature on {url} within "
                        f"{timeout_s:g} s: {hint}") from None
    except BaseException:
        link_connection.close()
        raise
    return VehicleLink(link_connection, vehicle, config=config, clock=clock,
                       heartbeat=heartbeat, notice=notice, ftp_config=ftp_config)
