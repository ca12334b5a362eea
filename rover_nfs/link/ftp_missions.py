"""Mission lists as ArduPilot's ``@MISSION`` files over MAVFTP, each upload proven by reading
the vehicle's copy back.

ArduPilot serves its mission, fence and rally points as files
(``@MISSION/mission.dat``, ``fence.dat``, ``rally.dat``) and parses and commits a file written
to it when the session is closed. The client decides the timing, so a lossy radio costs a
round trip per lost packet instead of the mission protocol's one second; but a lost reply to
the close leaves the outcome open. So an upload here is done only when the file read back
from the vehicle, decoded, matches what was sent (as the mission protocol's read-back is
compared, :func:`~rover_nfs.mission.first_difference`): also when the close's reply was lost,
never on the vehicle's word alone. A failure says what is known of the vehicle's copy.

:class:`FtpMissions` runs one :class:`~rover_nfs.protocol.FtpClient` operation at a time in the
link's one loop (:meth:`~rover_nfs.link.session.LinkSession.run`).
"""

from __future__ import annotations

from collections.abc import Callable

from rover_nfs.link.errors import FtpCloseUnconfirmedError, FtpTransferError
from rover_nfs.link.report import ProgressCallback, UploadReport
from rover_nfs.link.session import LinkSession
from rover_nfs.link.storage import StorageWait
from rover_nfs.link.transfer_method import FTP_WORDS
from rover_nfs.mission.errors import MissionError, VerifyError
from rover_nfs.mission.model import Mission, MissionType
from rover_nfs.mission.verify import first_difference
from rover_nfs.protocol import (
    FtpClient,
    FtpComplete,
    FtpConfig,
    FtpFailed,
    FtpOperation,
    FtpProgress,
    NakError,
    Operation,
    Progress,
    decode_mission_file,
    encode_mission_file,
    mission_file_path,
)
from rover_nfs.protocol.ftp_timing import RoundTrip
from rover_nfs.protocol.mission_file import HEADER_BYTES, ITEM_BYTES

__all__ = ["FtpMissions", "FtpRoundTrips"]

#: The NAKs of a vehicle that has a file open (ours, if a close was lost; another station's).
_BUSY_NAKS = (NakError.FAIL.name, NakError.INVALID_SESSION.name)


class FtpRoundTrips:
    """A link's MAVFTP round-trip estimates, kept from one operation to the next: one per
    kind of operation (a write's replies queue behind its window of writes on a slow radio, a
    burst read's first packet comes at once, and a write timed by the read's round trips
    would resend too early), a new one when the config changes."""

    def __init__(self) -> None:
        self._known: dict[FtpOperation, RoundTrip] = {}

    def of(self, config: FtpConfig, operation: FtpOperation) -> RoundTrip:
        """The estimate for ``operation`` under ``config``."""
        known = self._known.get(operation)
        if known is None or known.config != config:
            known = self._known[operation] = RoundTrip(config)
        return known


class FtpMissions:
    """Upload and download mission lists over MAVFTP on ``session``; an upload that fails is
    made ``upload_attempts`` times in all."""

    def __init__(self, session: LinkSession, config: FtpConfig | None = None, *,
                 upload_attempts: int = 1, round_trips: FtpRoundTrips | None = None) -> None:
        self.session = session
        self.config = config if config is not None else FtpConfig()
        self.upload_attempts = upload_attempts
        self.round_trips = round_trips if round_trips is not None else FtpRoundTrips()
        #: Requests sent again by the last operations (for the upload report).
        self.retries = 0

    def upload(self, mission: Mission, *, storage: StorageWait,
               progress: ProgressCallback | None = None,
               retry_unanswered: bool = True) -> UploadReport:
        """Write ``mission`` as its ``@MISSION`` file, then read it back and compare.

        An attempt that fails (the vehicle rebooted and forgot our session, it stopped
        answering, the copy could not be read, the reply to the close was lost and the copy is
        not ours) is made again from the start, up to ``upload_attempts`` in all;
        one the vehicle never answered at all only with ``retry_unanswered`` (a caller that
        would rather use the mission protocol says False). Raises :class:`FtpTransferError`
        (``vehicle_copy_may_have_changed`` False when the vehicle still holds what it held),
        :class:`~rover_nfs.mission.VerifyError` (the vehicle took the file and holds something
        else) or :class:`FtpCloseUnconfirmedError` (no reply to the close, and the copy differs).
        """
        clock = self.session.clock
        started_s = clock()
        self.retries = 0
        attempt = 0
        while True:
            attempt += 1
            try:
                read_back, acknowledged = self._write_and_read(mission, progress)
            except FtpTransferError as error:
                if attempt >= self.upload_attempts or not (
                        error.vehicle_answered or retry_unanswered):
                    raise
                self._pause_if_busy(error)
                continue
            # ArduPilot's first seconds: the file is taken, and nothing of it kept.
            if _kept_only_home(mission, read_back) and storage.again(
                    "it kept only home of the file"):
                attempt -= 1  # waiting for the storage is not a failed attempt
                continue
            difference = first_difference(mission, read_back, ardupilot=True)
            if difference is None:
                break
            if acknowledged:
                raise VerifyError(difference)  # the vehicle took the file: this is its verdict
            if attempt >= self.upload_attempts:
                raise FtpCloseUnconfirmedError(difference)
            # No reply to the close, and not our copy: the close may never have arrived.
        return UploadReport(mission.mission_type, len(mission), clock() - started_s,
                            mission.content_hash(), acknowledged, True, self.retries,
                            restarts=attempt - 1, transfer=FTP_WORDS)

    def _pause_if_busy(self, error: FtpTransferError) -> None:
        """After ``Fail`` or ``InvalidSession`` (the vehicle has a file open, e.g. ours from an
        attempt whose close was lost), wait as long as ArduPilot takes to free it."""
        if error.nak in _BUSY_NAKS:
            self.session.pause(self._busy_wait_s)

    @property
    def _busy_wait_s(self) -> float:
        # ArduPilot frees an idle session after 3 s; the longest timeout (4 s by default) is
        # past that, and scales with the client's timing.
        return self.config.max_timeout_s

    def _write_and_read(self, mission: Mission, progress: ProgressCallback | None
                        ) -> tuple[Mission, bool]:
        """Write the file, read the vehicle's copy back: (the copy, close acknowledged)."""
        path = mission_file_path(mission.mission_type)
        data = encode_mission_file(mission)
        write_error: FtpTransferError | None = None
        written: FtpComplete | None = None
        try:
            written = self._run(FtpOperation.WRITE,
                                lambda client, now_s: client.start_write(path, data, now_s),
                                _item_progress(Operation.UPLOAD, mission.mission_type,
                                               len(mission), progress))
        except FtpTransferError as error:
            if not error.vehicle_copy_may_have_changed:
                raise
            write_error = error  # the close may have been carried out: the copy tells
        try:
            read_back = self._read_after_write(mission.mission_type, progress)
        except FtpTransferError as read_error:
            raise _unproven(mission.mission_type, write_error, read_error) from read_error
        return read_back, written is not None and written.close_confirmed

    def download(self, mission_type: MissionType = MissionType.MISSION, *,
                 progress: ProgressCallback | None = None) -> Mission:
        """The vehicle's list of ``mission_type`` read as its ``@MISSION`` file."""
        self.retries = 0
        return self._read(mission_type, progress)

    # -- internals ---------------------------------------------------------------------------

    def _read_after_write(self, mission_type: MissionType,
                          progress: ProgressCallback | None) -> Mission:
        """Read the copy back; while our write's file may still be open on the vehicle (its
        close unanswered) ArduPilot refuses a new open with ``Fail`` until it has been idle
        for 3 s, then closes (and commits) it: so a refused open is tried again, bounded."""
        try:
            return self._read(mission_type, progress)
        except FtpTransferError as error:
            if error.nak not in _BUSY_NAKS:
                raise
        self.session.pause(self._busy_wait_s)
        return self._read(mission_type, progress)

    def _read(self, mission_type: MissionType, progress: ProgressCallback | None) -> Mission:
        path = mission_file_path(mission_type)
        done = self._run(FtpOperation.READ, lambda client, now_s: client.start_read(path, now_s),
                         _item_progress(Operation.DOWNLOAD, mission_type, None, progress))
        assert done.data is not None  # a completed read carries its bytes
        try:
            return decode_mission_file(done.data, home_seq0=mission_type == MissionType.MISSION)
        except MissionError as error:
            raise FtpTransferError(
                f"the vehicle's {path} cannot be read as a {mission_type.word} "
                f"file: {error}", operation="read", path=path,
                vehicle_copy_may_have_changed=False) from error

    def _run(self, operation: FtpOperation, start: Callable[[FtpClient, float], None],
             on_progress: Callable[[FtpProgress], None]) -> FtpComplete:
        session = self.session
        client = FtpClient(self.config, *session.target, *session.source,
                           round_trip=self.round_trips.of(self.config, operation))
        start(client, session.clock())
        outcome: list[FtpComplete | FtpFailed] = []

        def on_event(event: object) -> None:
            if isinstance(event, FtpProgress):
                on_progress(event)
            elif isinstance(event, (FtpComplete, FtpFailed)):
                outcome.append(event)

        try:
            session.run(client, on_event=on_event)
        finally:
            self.retries += client.stats.retries
        assert outcome, "a finished client has reported its end"
        event = outcome[-1]
        if isinstance(event, FtpFailed):
            raise FtpTransferError.from_event(event)
        return event


def _kept_only_home(mission: Mission, read_back: Mission) -> bool:
    """A mission of waypoints read back as home alone: ArduPilot took the file while its
    storage had room for nothing (in its first seconds after boot)."""
    return (mission.mission_type is MissionType.MISSION and len(mission) > 1
            and len(read_back) <= 1)


def _unproven(mission_type: MissionType, write_error: FtpTransferError | None,
              read_error: FtpTransferError) -> FtpTransferError:
    """The error when the vehicle's copy could not be read back to prove an upload."""
    what = mission_type.word
    if write_error is None:
        first = "the file was written and the vehicle confirmed its close"
    else:
        first = write_error.reason
    return FtpTransferError(
        f"{first}; reading the vehicle's copy back to prove it failed ({read_error.reason}): "
        f"the vehicle's {what} is unknown, upload it again", operation="upload",
        path=read_error.path, vehicle_copy_may_have_changed=True,
        nak=write_error.nak if write_error is not None else None)


def _item_progress(operation: Operation, mission_type: MissionType, total: int | None,
                   progress: ProgressCallback | None) -> Callable[[FtpProgress], None]:
    """File bytes as items, for the same progress bars as the mission protocol's."""

    def report(event: FtpProgress) -> None:
        if progress is None:
            return
        size = total
        if size is None and event.total_bytes is not None:
            size = max(event.total_bytes - HEADER_BYTES, 0) // ITEM_BYTES
        done = max(event.done_bytes - HEADER_BYTES, 0) // ITEM_BYTES
        progress(Progress(operation, mission_type, min(done, size or done), size or done))

    return report
