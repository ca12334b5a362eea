"""A vehicle on a link: mission transfers run over a pymavlink connection, and their outcome.

:func:`connect` opens a connection string and finds the vehicle by its heartbeat;
:class:`VehicleLink` runs one :class:`~rover_nfs.protocol.MissionTransfer` per operation in the
link's one loop (:func:`~rover_nfs.link.loop.drive`), with the link's clock and heartbeat. The
machine decides everything about the protocol; this module adds what needs the link:
restarting an upload the vehicle cancelled, quoting the vehicle's reason for a refusal, and
reading a mission back to confirm an upload whose final acknowledgement was lost.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from types import TracebackType

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import InputError, LinkError
from rover_nfs.link.connection import MavConnection, open_connection
from rover_nfs.link.discovery import VehicleInfo, find_vehicle
from rover_nfs.link.errors import FtpTransferError, UploadUnconfirmedError
from rover_nfs.link.forward import ForwardingConnection, open_forwards
from rover_nfs.link.ftp_missions import FtpMissions
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock, Heartbeat, drive
from rover_nfs.link.report import UploadReport
from rover_nfs.link.serial_auto import is_auto, open_auto
from rover_nfs.link.signing import SigningKey
from rover_nfs.link.transfer_method import FTP_WORDS, MISSION_WORDS, TransferMethod
from rover_nfs.mission.errors import MissionError, VerifyError
from rover_nfs.mission.model import Mission, MissionType
from rover_nfs.mission.verify import first_difference
from rover_nfs.protocol import (
    MissionResult,
    MissionTransfer,
    Progress,
    TransferComplete,
    TransferConfig,
    TransferError,
    TransferFailed,
    TransferTimeoutError,
    VehicleRejectedError,
)
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.exchanges import CapabilityQuery
from rover_nfs.protocol.ftp_config import FtpConfig
from rover_nfs.protocol.ftp_events import FtpOperation
from rover_nfs.protocol.ftp_timing import RoundTrip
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
#: How long an upload waits for a vehicle whose mission storage is not ready yet: ArduPilot,
#: in its first seconds after boot, refuses every ``MISSION_COUNT`` with ``NO_SPACE`` and
#: "Only 0 items are supported" (seen on Rover SITL: refused 1 s after the port opened,
#: accepted 2 s later).
DEFAULT_STORAGE_WAIT_S = 15.0
#: Pause between those attempts.
STORAGE_RETRY_INTERVAL_S = 1.0
#: How long to wait for the vehicle's ``AUTOPILOT_VERSION`` (asked for once a second).
CAPABILITIES_TIMEOUT_S = 3.0
#: How many of the vehicle's warnings to quote in an error.
_TEXTS_KEPT = 3
#: How long to wait for the vehicle's reason after it refused (radios add ~0.1 s).
_TEXT_GRACE_S = 0.3

ProgressCallback = Callable[[Progress], None]
"""Called with each :class:`~rover_nfs.protocol.Progress` of an operation (upload, then the
read-back download when verifying)."""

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
        self.connection = connection
        self.vehicle = vehicle
        #: Our (system, component), given to every machine on the link so that it ignores
        #: answers addressed to another ground station: the connection's own by default.
        self.source: tuple[int, int] = source if source is not None else getattr(
            connection, "source", None) or (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)
        self.config = config if config is not None else link_config()
        self.upload_attempts = upload_attempts
        #: How long an upload retries while the vehicle's mission storage is not ready.
        self.storage_wait_s = storage_wait_s
        #: Called with a sentence when the link does something the user should know of
        #: (waiting for the vehicle's storage, falling back to another transfer); None: quiet.
        self.notice = notice
        #: MAVFTP's timeouts, retries and window (``None``: :class:`~rover_nfs.protocol.FtpConfig`'s
        #: defaults).
        self.ftp_config = ftp_config
        #: Which transfer carried the last successful upload or download ("MAVFTP" or
        #: "mission protocol"), for reports.
        self.last_transfer: str | None = None
        self._ftp_round_trips: dict[FtpOperation, RoundTrip] = {}
        self._capabilities: int | None = None
        self._capabilities_asked = False
        #: The link's one clock: every loop on it, and every wait, reads this.
        self.clock = clock
        #: Our heartbeat's schedule, kept across the loops run one after another.
        self.heartbeat = heartbeat if heartbeat is not None else Heartbeat()
        self._signing_warned = False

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

    def ftp_round_trip(self, config: FtpConfig, operation: FtpOperation) -> RoundTrip:
        """The link's MAVFTP round-trip estimate for ``operation``, kept from one such
        operation to the next (a new one when ``config`` changes). One per kind: a write's
        replies queue behind its window of writes on a slow radio, a burst read's first packet
        comes at once, and a write timed by the read's round trips would resend too early."""
        known = self._ftp_round_trips.get(operation)
        if known is None or known.config != config:
            known = self._ftp_round_trips[operation] = RoundTrip(config)
        return known

    @property
    def capabilities(self) -> int | None:
        """The vehicle's ``AUTOPILOT_VERSION.capabilities`` (``MAV_PROTOCOL_CAPABILITY_*``
        bits), asked for once per link; ``None`` when it did not say within
        :data:`CAPABILITIES_TIMEOUT_S`."""
        if not self._capabilities_asked:
            self._capabilities_asked = True
            query = CapabilityQuery((self.vehicle.system_id, self.vehicle.component_id),
                                    now_s=self.clock(), timeout_s=CAPABILITIES_TIMEOUT_S,
                                    retry_interval_s=1.0, source=self.source)
            drive(self.connection, query, clock=self.clock, heartbeat=self.heartbeat,
                  raise_interrupt=True)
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
                report = FtpMissions(self, self.ftp_config).upload(
                    mission, progress=progress, retry_unanswered=method is TransferMethod.FTP)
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
        report = self._upload_by_mission_protocol(mission, verify=verify, progress=progress)
        self.last_transfer = MISSION_WORDS
        return report

    def _upload_by_mission_protocol(self, mission: Mission, *, verify: bool,
                                    progress: ProgressCallback | None) -> UploadReport:
        started_s = self.clock()
        sent: Counter[str] = Counter()
        restarts = 0
        acknowledged = True
        storage = self.storage_wait()
        while True:
            try:
                self._run(lambda t, now_s: t.start_upload(mission, now_s), progress, sent)
            except TransferTimeoutError as error:
                if error.maybe_completed:
                    acknowledged = False  # every item went out; only a read-back can tell
                elif (error.result is MissionResult.OPERATION_CANCELLED
                      and restarts + 1 < self.upload_attempts):
                    restarts += 1  # the vehicle gave up hearing us; it takes a new count
                    continue
                else:
                    raise
            except VehicleRejectedError as error:
                # ArduPilot answers an item with MAV_MISSION_ERROR when it is no longer
                # receiving: it rebooted, or it cancelled and that CANCELLED was lost. Its real
                # refusals of an item carry their own codes (INVALID_PARAMn, UNSUPPORTED_FRAME,
                # NO_SPACE ...), so a generic ERROR starts the upload again, within the limit.
                if (error.result is MissionResult.ERROR
                        and restarts + 1 < self.upload_attempts):
                    restarts += 1
                    continue
                if _storage_not_ready(error):
                    if storage.again(_said(error)):
                        continue
                    error.reason = f"{error.reason}; still so after {self.storage_wait_s:g} s"
                raise
            break
        verified = False
        if verify or not acknowledged:
            self._confirm(mission, acknowledged, progress)  # by the mission protocol too
            verified = True
        retries = (sent["MISSION_COUNT"] - 1) + max(sent["MISSION_ITEM_INT"] - len(mission), 0)
        return UploadReport(mission.mission_type, len(mission), self.clock() - started_s,
                            mission.content_hash(), acknowledged, verified, retries, restarts)

    def download(self, mission_type: MissionType = MissionType.MISSION, *,
                 progress: ProgressCallback | None = None,
                 transfer: TransferMethod | str = TransferMethod.AUTO) -> Mission:
        """The vehicle's list of ``mission_type``; for ArduPilot flight plans seq 0 is home.

        ``transfer`` as for :meth:`upload` (``auto`` falls back to the mission protocol when
        MAVFTP fails)."""
        method = TransferMethod.parse(transfer)
        if self.uses_ftp(method):
            try:
                downloaded = FtpMissions(self, self.ftp_config).download(mission_type,
                                                                         progress=progress)
                self.last_transfer = FTP_WORDS
                return downloaded
            except FtpTransferError as error:
                if method is not TransferMethod.AUTO:
                    raise
                self.tell(f"{error}: reading by the {MISSION_WORDS} instead")
        downloaded = self._download_by_mission_protocol(mission_type, progress)
        self.last_transfer = MISSION_WORDS
        return downloaded

    def _download_by_mission_protocol(self, mission_type: MissionType,
                                      progress: ProgressCallback | None) -> Mission:
        home_seq0 = self.vehicle.is_ardupilot
        done = self._run(lambda t, now_s: t.start_download(mission_type, now_s,
                                                           home_seq0=home_seq0), progress)
        assert done.mission is not None  # a completed download always carries its mission
        return done.mission

    def clear(self, mission_type: MissionType = MissionType.MISSION) -> None:
        """Delete the vehicle's list of ``mission_type``."""
        self._run(lambda t, now_s: t.start_clear(mission_type, now_s))

    def set_current(self, seq: int) -> None:
        """Make flight-plan item ``seq`` the vehicle's current one."""
        self._run(lambda t, now_s: t.start_set_current(seq, now_s))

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

    def _confirm(self, mission: Mission, acknowledged: bool,
                 progress: ProgressCallback | None) -> None:
        """Read ``mission``'s list back; raise unless it matches what was sent."""
        try:
            read_back = self._download_by_mission_protocol(mission.mission_type, progress)
        except TransferError as error:
            if acknowledged:
                raise
            raise TransferTimeoutError(
                f"the final acknowledgement of the {mission.mission_type.word} upload "
                f"was lost, and reading it back to confirm failed: {error}",
                result=error.result, operation="upload", mission_type=int(mission.mission_type),
                maybe_completed=True) from error
        difference = first_difference(mission, read_back, ardupilot=self.vehicle.is_ardupilot)
        if difference is not None:
            raise VerifyError(difference) if acknowledged else UploadUnconfirmedError(difference)

    def _run(self, start: Callable[[MissionTransfer, float], None],
             progress: ProgressCallback | None = None,
             sent: Counter[str] | None = None) -> TransferComplete:
        """Run one operation to its end in the link's loop."""
        transfer = MissionTransfer(self.config, self.vehicle.system_id,
                                   self.vehicle.component_id, *self.source)
        operation = _OneOperation(transfer, sent if sent is not None else Counter())
        texts: list[str] = []
        start(transfer, self.clock())

        def on_event(event: object) -> None:
            if isinstance(event, Progress) and progress is not None:
                progress(event)

        # An interrupt is raised once the vehicle has been told (the cancel went out).
        drive(self.connection, operation, clock=self.clock, heartbeat=self.heartbeat,
              on_event=on_event, raise_interrupt=True,
              on_message=lambda message, _now_s: self._note_text(message, texts))
        outcome = operation.outcome
        if isinstance(outcome, TransferFailed):
            if outcome.by_vehicle and not texts:
                self._await_text(texts)
            raise self._hinting(_quoting(outcome.error(), texts))
        assert isinstance(outcome, TransferComplete)
        return outcome

    def storage_wait(self) -> StorageWait:
        """A fresh wait for the vehicle's mission storage, for one upload's retries."""
        return StorageWait(self)

    def pause(self, duration_s: float) -> None:
        """Wait ``duration_s`` on the link's clock, keeping our heartbeat going."""
        drive(self.connection, _Listen(self.clock() + duration_s, done=lambda: False),
              clock=self.clock, heartbeat=self.heartbeat, raise_interrupt=True)

    def tell(self, sentence: str) -> None:
        """Say ``sentence`` to :attr:`notice` (if set)."""
        if self.notice is not None:
            self.notice(sentence)

    def _await_text(self, texts: list[str]) -> None:
        """Listen a moment for the warning that follows a refusal (ArduPilot sends its
        ``MISSION_ACK`` first, then the STATUSTEXT saying why)."""
        wait = _Listen(self.clock() + _TEXT_GRACE_S, done=lambda: bool(texts))
        drive(self.connection, wait, clock=self.clock, heartbeat=self.heartbeat,
              raise_interrupt=True,
              on_message=lambda message, _now_s: self._note_text(message, texts))

    def _hinting(self, error: TransferError) -> TransferError:
        """Add why the vehicle may not hear us, when signatures tell (one side signs)."""
        hint = self.connection.signatures.failure_hint()
        if hint is not None and isinstance(error, TransferTimeoutError):
            error.reason = f"{error.reason} ({hint})"
        return error

    def _note_text(self, message: Message, texts: list[str]) -> None:
        """Keep the vehicle's warnings: they often say why it refused ("Only 655 items are
        supported")."""
        if (message.get_type() == "STATUSTEXT"
                and message.get_srcSystem() == self.vehicle.system_id
                and message.severity <= mavlink2.MAV_SEVERITY_WARNING):
            texts.append(str(message.text))
            del texts[:-_TEXTS_KEPT]


class StorageWait:
    """Retries while the vehicle's mission storage is not ready (ArduPilot's first seconds):
    says so once, pauses :data:`STORAGE_RETRY_INTERVAL_S` between tries, and ends
    ``link.storage_wait_s`` after the first refusal. One per upload, for either transfer."""

    def __init__(self, link: VehicleLink) -> None:
        self.link = link
        self.deadline_s: float | None = None

    def again(self, said: str) -> bool:
        """After a refusal (``said``: what the vehicle answered): True once paused for the
        next try, False when the wait is over."""
        link = self.link
        if self.deadline_s is None:
            self.deadline_s = link.clock() + link.storage_wait_s
            link.tell(f"the vehicle's mission storage is not ready yet ({said}): retrying for "
                      f"up to {link.storage_wait_s:g} s")
        if link.clock() + STORAGE_RETRY_INTERVAL_S > self.deadline_s:
            return False
        link.pause(STORAGE_RETRY_INTERVAL_S)
        return True


class _OneOperation:
    """A :class:`MissionTransfer` running one operation, as a machine for the loop: finished
    once it reports its outcome; counts what it sends (for the upload report's retries)."""

    def __init__(self, transfer: MissionTransfer, sent: Counter[str]) -> None:
        self.transfer = transfer
        self.sent = sent
        self.outcome: TransferComplete | TransferFailed | None = None

    @property
    def finished(self) -> bool:
        return self.outcome is not None

    def messages_to_send(self) -> list[Message]:
        out = self.transfer.messages_to_send()
        for message in out:
            self.sent[message.get_type()] += 1
        return out

    def events(self) -> list[object]:
        out: list[object] = list(self.transfer.events())
        for event in out:
            if isinstance(event, (TransferComplete, TransferFailed)):
                self.outcome = event
        return out

    def receive(self, message: Message, now_s: float) -> None:
        self.transfer.receive(message, now_s)  # it ignores what is not for it

    def handle_timer(self, now_s: float) -> None:
        self.transfer.handle_timer(now_s)

    def next_deadline_s(self) -> float | None:
        return self.transfer.next_deadline_s()

    def expected_message(self) -> Message | None:
        return self.transfer.expected_message()

    def cancel(self, now_s: float) -> None:
        # The vehicle is told (an upload or download it is serving stops at once).
        self.transfer.cancel(now_s)


class _Listen:
    """Listen until ``done()`` or ``until_s``, whichever comes first (what arrives goes to the
    loop's ``on_message``)."""

    def __init__(self, until_s: float, *, done: Callable[[], bool]) -> None:
        self.until_s = until_s
        self.done = done
        self._over = False

    @property
    def finished(self) -> bool:
        return self._over or self.done()

    def messages_to_send(self) -> list[Message]:
        return []

    def events(self) -> list[object]:
        return []

    def receive(self, message: Message, now_s: float) -> None:
        self.handle_timer(now_s)

    def handle_timer(self, now_s: float) -> None:
        self._over = self._over or now_s >= self.until_s

    def next_deadline_s(self) -> float | None:
        return self.until_s

    def cancel(self, now_s: float) -> None:
        self._over = True


def _storage_not_ready(error: TransferError) -> bool:
    """``NO_SPACE`` for a vehicle whose storage is not initialised: ArduPilot then says it
    supports 0 items (a refusal with no text, the text lost on the radio, counts too; a real
    lack of space names the capacity: "Only 655 items are supported")."""
    if error.result is not MissionResult.NO_SPACE:
        return False
    return not error.vehicle_texts or any(
        text.startswith("Only 0 items") for text in error.vehicle_texts)


def _said(error: TransferError) -> str:
    texts = "; ".join(dict.fromkeys(error.vehicle_texts))
    return f"it said: {texts}" if texts else f"it answered {error.result.name}"


def _quoting(error: TransferError, texts: list[str]) -> TransferError:
    error.vehicle_texts = tuple(texts)
    if texts:
        quoted = "; ".join(dict.fromkeys(texts))  # in order, without repeats
        error.reason = f"{error.reason} (the vehicle said: {quoted})"
    return error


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
