"""Mission lists over the MAVLink mission protocol: one
:class:`~rover_nfs.protocol.MissionTransfer` per operation, run in the link's one loop.

The machine decides everything about the protocol; :class:`MissionProtocol` adds what needs
the link: restarting an upload the vehicle cancelled, waiting while its storage is not ready
(:class:`~rover_nfs.link.storage.StorageWait`), quoting the vehicle's reason for a refusal,
and reading a mission back to confirm an upload whose final acknowledgement was lost.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.link.errors import UploadUnconfirmedError
from rover_nfs.link.report import ProgressCallback, UploadReport
from rover_nfs.link.session import LinkSession
from rover_nfs.link.storage import StorageWait
from rover_nfs.mission.errors import VerifyError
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

__all__ = ["MissionProtocol"]

#: How many of the vehicle's warnings to quote in an error.
_TEXTS_KEPT = 3
#: How long to wait for the vehicle's reason after it refused (radios add ~0.1 s).
_TEXT_GRACE_S = 0.3
#: What ArduPilot says when it refuses a fence it has received whole
#: (``AC_PolyFence_loader::write_fence``); its ``MISSION_ACK`` is then a plain ``ERROR``, the
#: answer an item gets after an upload has ended too.
_FENCE_REFUSALS = ("Fence exceeds storage size", "Fence validation failed")


class MissionProtocol:
    """Upload, download, clear and set the current item by the mission protocol over
    ``session``, with ``config``'s timeouts and retries; an upload the vehicle cancels is
    made ``upload_attempts`` times in all."""

    def __init__(self, session: LinkSession, config: TransferConfig, *,
                 upload_attempts: int) -> None:
        self.session = session
        self.config = config
        self.upload_attempts = upload_attempts

    def upload(self, mission: Mission, *, verify: bool, progress: ProgressCallback | None,
               storage: StorageWait) -> UploadReport:
        """Upload ``mission``; success needs the vehicle's final ``ACCEPTED``; with
        ``verify`` the mission is then read back and must match; if that ``ACCEPTED`` is lost
        the mission is read back even without ``verify``, and the upload counts as done only
        if the read-back matches."""
        session = self.session
        started_s = session.clock()
        sent: Counter[str] = Counter()
        restarts = 0
        acknowledged = True
        while True:
            try:
                self._run(lambda t, now_s: t.start_upload(mission, now_s), progress, sent)
            except TransferTimeoutError as error:
                refused = _fence_refused(mission, error)
                if refused is not None:
                    raise refused from None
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
                if _storage_refused(error):
                    if storage.again(_said(error)):
                        continue
                    error.reason = f"{error.reason}; still so after {storage.wait_s:g} s"
                raise
            break
        verified = False
        if verify or not acknowledged:
            self._confirm(mission, acknowledged, progress)
            verified = True
        retries = (sent["MISSION_COUNT"] - 1) + max(sent["MISSION_ITEM_INT"] - len(mission), 0)
        return UploadReport(mission.mission_type, len(mission), session.clock() - started_s,
                            mission.content_hash(), acknowledged, verified, retries, restarts)

    def download(self, mission_type: MissionType, *,
                 progress: ProgressCallback | None = None) -> Mission:
        """The vehicle's list of ``mission_type``; for ArduPilot flight plans seq 0 is home."""
        home_seq0 = self.session.vehicle.is_ardupilot
        done = self._run(lambda t, now_s: t.start_download(mission_type, now_s,
                                                           home_seq0=home_seq0), progress)
        assert done.mission is not None  # a completed download always carries its mission
        return done.mission

    def clear(self, mission_type: MissionType) -> None:
        """Delete the vehicle's list of ``mission_type``."""
        self._run(lambda t, now_s: t.start_clear(mission_type, now_s))

    def set_current(self, seq: int) -> None:
        """Make flight-plan item ``seq`` the vehicle's current one."""
        self._run(lambda t, now_s: t.start_set_current(seq, now_s))

    # -- internals ---------------------------------------------------------------------------

    def _confirm(self, mission: Mission, acknowledged: bool,
                 progress: ProgressCallback | None) -> None:
        """Read ``mission``'s list back; raise unless it matches what was sent."""
        try:
            read_back = self.download(mission.mission_type, progress=progress)
        except TransferError as error:
            if acknowledged:
                raise
            raise TransferTimeoutError(
                f"the final acknowledgement of the {mission.mission_type.word} upload "
                f"was lost, and reading it back to confirm failed: {error}",
                result=error.result, operation="upload", mission_type=int(mission.mission_type),
                maybe_completed=True) from error
        difference = first_difference(mission, read_back,
                                      ardupilot=self.session.vehicle.is_ardupilot)
        if difference is not None:
            raise VerifyError(difference) if acknowledged else UploadUnconfirmedError(difference)

    def _run(self, start: Callable[[MissionTransfer, float], None],
             progress: ProgressCallback | None = None,
             sent: Counter[str] | None = None) -> TransferComplete:
        """Run one operation to its end in the link's loop."""
        session = self.session
        transfer = MissionTransfer(self.config, *session.target, *session.source)
        operation = _OneOperation(transfer, sent if sent is not None else Counter())
        texts: list[str] = []
        start(transfer, session.clock())

        def on_event(event: object) -> None:
            if isinstance(event, Progress) and progress is not None:
                progress(event)

        def on_message(message: Message, _now_s: float) -> None:
            self._note_text(message, texts)

        # An interrupt is raised once the vehicle has been told (the cancel went out).
        session.run(operation, on_event=on_event, on_message=on_message)
        outcome = operation.outcome
        if isinstance(outcome, TransferFailed):
            if outcome.by_vehicle and not texts:
                # ArduPilot sends its MISSION_ACK first, then the STATUSTEXT saying why.
                session.listen(_TEXT_GRACE_S, done=lambda: bool(texts), on_message=on_message)
            raise self._hinting(_quoting(outcome.error(), texts))
        assert isinstance(outcome, TransferComplete)
        return outcome

    def _hinting(self, error: TransferError) -> TransferError:
        """Add why the vehicle may not hear us, when signatures tell (one side signs)."""
        hint = self.session.connection.signatures.failure_hint()
        if hint is not None and isinstance(error, TransferTimeoutError):
            error.reason = f"{error.reason} ({hint})"
        return error

    def _note_text(self, message: Message, texts: list[str]) -> None:
        """Keep the vehicle's warnings: they often say why it refused ("Only 655 items are
        supported")."""
        if (message.get_type() == "STATUSTEXT"
                and message.get_srcSystem() == self.session.vehicle.system_id
                and message.severity <= mavlink2.MAV_SEVERITY_WARNING):
            texts.append(str(message.text))
            del texts[:-_TEXTS_KEPT]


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


def _fence_refused(mission: Mission, error: TransferError) -> VehicleRejectedError | None:
    """The vehicle's refusal of a fence it received whole, when it said so; ``None`` when it
    did not (the ``ERROR`` may then be a late answer, and a read-back tells)."""
    said = [t for t in error.vehicle_texts if t.startswith(_FENCE_REFUSALS)]
    if mission.mission_type is not MissionType.FENCE or not said:
        return None
    why = (": it needs more bytes than the vehicle's fence storage holds (BRD_SD_FENCE gives "
           "it more on an SD card)" if said[0].startswith(_FENCE_REFUSALS[0]) else "")
    rejected = VehicleRejectedError(
        f"vehicle rejected the fence of {len(mission)} items once received (the vehicle "
        f"said: {said[0]}){why}", result=MissionResult.ERROR, operation="upload",
        mission_type=int(mission.mission_type))
    rejected.vehicle_texts = error.vehicle_texts
    return rejected


def _storage_refused(error: TransferError) -> bool:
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
