"""The four operations of the mission protocol as small state machines (no I/O, no clock).

Each operation is fed only messages already known to come from the vehicle and to concern it
(:class:`~rover_nfs.protocol.transfer.MissionTransfer` filters them), and the time. It sends
through, and reports to, the :class:`Context` it is given, and ends by calling
``context.finish`` exactly once.

Transitions (message received → action):

===================  =======================================  ================================
operation / phase    message                                  action
===================  =======================================  ================================
upload / count sent  REQUEST or REQUEST_INT seq               send ITEM_INT seq; → items
upload / items       REQUEST or REQUEST_INT seq (any again)   send ITEM_INT seq
upload / items       ACK ACCEPTED after the last item sent    complete
upload / any         ACK INVALID_SEQUENCE                     report, carry on
upload / count sent  ACK ERROR, 1st/2nd                       ignore (stale: late upload item)
upload / any         ACK other error                          fail (vehicle rejected)
upload / any         timeout                                  resend COUNT or the last item
download / list      COUNT n                                  request 0 (n = 0: ACK, complete)
download / items     ITEM_INT or ITEM, seq = expected         keep; request next or ACK, done
download / items     item with another seq                    drop (ahead: re-request)
download / any       ACK ERROR, 1st/2nd since the last item   ignore (stale: late upload item)
download / any       ACK error (not INVALID_SEQUENCE)         fail (vehicle rejected)
download / any       timeout                                  resend REQUEST_LIST or request
clear                ACK ACCEPTED / ACK error                 complete / fail
set current          COMMAND_ACK ACCEPTED, MISSION_CURRENT    complete
set current          COMMAND_ACK UNSUPPORTED                  fall back to MISSION_SET_CURRENT
===================  =======================================  ================================

A timeout counts as a retry; any answer from the vehicle about the transfer resets the count,
and ``max_retries + 1`` timeouts in a row end the operation with ``TIMEOUT``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.model import Mission, MissionItem, MissionType
from rover_nfs.protocol import codec
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.config import TransferConfig
from rover_nfs.protocol.events import (
    Event,
    ItemRequested,
    Operation,
    Progress,
    TransferComplete,
    TransferFailed,
    VehicleNack,
)
from rover_nfs.protocol.results import MissionResult

__all__ = ["Clear", "Context", "Download", "MissionOperation", "SetCurrent", "Upload"]

_ITEM_WORDS = {MissionType.MISSION: "", MissionType.FENCE: "fence ",
               MissionType.RALLY: "rally "}

# MAV_RESULT of a COMMAND_ACK, and the MAV_MISSION_RESULT a refusal is reported as.
_MAV_RESULT_ACCEPTED = 0
_MAV_RESULT_UNSUPPORTED = 3
_MAV_RESULT_IN_PROGRESS = 5
#: MAV_MISSION_ERRORs a download (or an upload not yet asked for an item) lets pass as stale
#: answers to an earlier upload's late items before it takes one as a refusal.
_STALE_ERRORS_TOLERATED = 2
_COMMAND_REFUSALS = {1: MissionResult.DENIED, 2: MissionResult.DENIED,
                     3: MissionResult.UNSUPPORTED, 6: MissionResult.OPERATION_CANCELLED}


@dataclass(frozen=True)
class Context:
    """What an operation needs from its transfer: settings, addresses and three callbacks."""

    config: TransferConfig
    target_system: int
    target_component: int
    send: Callable[[Message], None]
    emit: Callable[[Event], None]
    finish: Callable[[TransferComplete | TransferFailed], None]


class MissionOperation:
    """Common timing: one resend deadline, a retry count and a no-progress bound."""

    operation: Operation

    def __init__(self, context: Context, mission_type: MissionType, now_s: float) -> None:
        self.context = context
        self.config = context.config
        self.mission_type = mission_type
        self.retries = 0
        self.resend_at_s: float | None = None
        self.stall_at_s = now_s + self.config.stall_timeout_s

    # -- called by the transfer ------------------------------------------------------------

    def start(self, now_s: float) -> None:
        raise NotImplementedError

    def receive(self, message: Message, now_s: float) -> None:
        raise NotImplementedError

    def cancel(self, now_s: float) -> None:
        """End the operation on our side (subclasses first tell the vehicle when they can)."""
        self._fail(MissionResult.OPERATION_CANCELLED,
                   f"{self.operation.value} of the {self.type_word} cancelled", by_vehicle=False)

    def expected_message(self) -> Message | None:
        """What this operation will send next if the vehicle answers as expected (None: not
        known); sending stays with :meth:`receive` and the timer."""
        return None

    def next_deadline_s(self) -> float | None:
        if self.resend_at_s is None:
            return self.stall_at_s
        return min(self.resend_at_s, self.stall_at_s)

    def handle_timer(self, now_s: float) -> None:
        if now_s >= self.stall_at_s:
            self._fail(MissionResult.TIMEOUT,
                       f"{self.operation.value} of the {self.type_word} made no progress in "
                       f"{self.config.stall_timeout_s:g} s", by_vehicle=False,
                       maybe_completed=self._maybe_completed())
        elif self.resend_at_s is not None and now_s >= self.resend_at_s:
            self.retries += 1
            if self.retries > self.config.max_retries:
                self._fail(MissionResult.TIMEOUT,
                           f"no answer from the vehicle {self._waiting_for()} after "
                           f"{self.config.max_retries} retries", by_vehicle=False,
                           maybe_completed=self._maybe_completed())
            else:
                self._resend(now_s)

    # -- for subclasses --------------------------------------------------------------------

    @property
    def type_word(self) -> str:
        return MissionType(self.mission_type).word

    def _resend(self, now_s: float) -> None:
        raise NotImplementedError

    def _waiting_for(self) -> str:
        raise NotImplementedError

    def _maybe_completed(self) -> bool:
        return False

    def _progress(self, now_s: float) -> None:
        self.retries = 0
        self.stall_at_s = now_s + self.config.stall_timeout_s

    def _send(self, message: Message) -> None:
        self.context.send(message)

    def _addressed(self) -> tuple[int, int]:
        return self.context.target_system, self.context.target_component

    def _fail(self, result: MissionResult, reason: str, *, by_vehicle: bool,
              seq: int | None = None, maybe_completed: bool = False) -> None:
        self.resend_at_s = None
        self.context.finish(TransferFailed(self.operation, self.mission_type, result, reason,
                                           seq, by_vehicle, maybe_completed))

    def _complete(self, *, count: int = 0, mission: Mission | None = None,
                  seq: int | None = None) -> None:
        self.resend_at_s = None
        self.context.finish(TransferComplete(self.operation, self.mission_type, count, mission,
                                             seq))

    def _nack(self, result: MissionResult) -> None:
        self.retries = 0  # an answer all the same: the vehicle is there
        self.context.emit(VehicleNack(self.operation, self.mission_type, result))


class Upload(MissionOperation):
    """``MISSION_COUNT``, then answer each request with ``MISSION_ITEM_INT`` until ``ACCEPTED``."""

    operation = Operation.UPLOAD

    def __init__(self, context: Context, mission: Mission, now_s: float) -> None:
        super().__init__(context, mission.mission_type, now_s)
        self.items = mission.items
        self.total = len(mission.items)
        # Each item's message, built once: by expected_message() while the vehicle is still
        # working out its request when the link asks for it, else when it is first sent.
        self.item_messages: list[Message | None] = [None] * self.total
        self.requested = False
        self.highest_requested = -1
        self.last_sent_seq = -1
        self.last_sent_at_s = -math.inf
        self.final_item_sends = 0
        self.vehicle_ended = False
        self.stale_errors = 0

    def start(self, now_s: float) -> None:
        self._send_count(now_s)

    def expected_message(self) -> Message | None:
        if self.vehicle_ended:
            return None
        seq = self.last_sent_seq + 1 if self.requested else 0
        return self._item_message(seq) if seq < self.total else None

    def _item_message(self, seq: int) -> Message:
        message = self.item_messages[seq]
        if message is None:
            message = codec.item_int(self.items[seq], seq, self.mission_type,
                                     *self._addressed())
            self.item_messages[seq] = message
        return message

    def _send_count(self, now_s: float) -> None:
        self._send(codec.count(self.total, self.mission_type, *self._addressed()))
        self.resend_at_s = now_s + self.config.operation_timeout_s

    def _send_item(self, seq: int, now_s: float) -> None:
        self._send(self._item_message(seq))
        self.last_sent_seq, self.last_sent_at_s = seq, now_s
        if seq == self.total - 1:
            self.final_item_sends += 1
        self.resend_at_s = now_s + self.config.operation_timeout_s

    def receive(self, message: Message, now_s: float) -> None:
        kind = message.get_type()
        if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            self._on_request(int(message.seq), now_s)
        elif kind == "MISSION_ACK":
            self._on_ack(MissionResult.from_wire(message.type), now_s)

    def _on_request(self, seq: int, now_s: float) -> None:
        if not 0 <= seq < self.total:
            return  # nothing we could send; the vehicle will ask again or give up
        self.retries = 0
        self.vehicle_ended = False  # it is receiving after all
        if seq > self.highest_requested:
            self.highest_requested = seq
            self._progress(now_s)
            self.context.emit(Progress(self.operation, self.mission_type, seq, self.total))
        elif seq == self.last_sent_seq and (
                now_s - self.last_sent_at_s < self.config.item_timeout_s):
            # The same request again at once is the link's duplicate, not the vehicle asking
            # again (ArduPilot waits ~1 s for that); our timer resends if the item was lost.
            return
        self.requested = True
        self._send_item(seq, now_s)
        self.context.emit(ItemRequested(self.mission_type, seq, self.total))

    def _on_ack(self, result: MissionResult, now_s: float) -> None:
        if result is MissionResult.ACCEPTED:
            if self.total == 0 or self.final_item_sends > 0:
                self.context.emit(Progress(self.operation, self.mission_type, self.total,
                                           self.total))
                self._complete(count=self.total)
            # An ACCEPTED before the last item went out belongs to an earlier transfer.
            return
        if result is MissionResult.INVALID_SEQUENCE:
            self._nack(result)  # ArduPilot's answer to a duplicate item; the upload goes on
            return
        if result is MissionResult.ERROR and self.final_item_sends > 0:
            # ArduPilot answers ERROR to any item that arrives once its upload has ended, and
            # after our last item that end may be our success, its ACCEPTED late (overtaken)
            # or lost. Resending would only bring more ERRORs: wait one timeout for the
            # ACCEPTED, then report that only a read-back can tell.
            if not self.vehicle_ended:
                self.vehicle_ended = True
                self.resend_at_s = now_s + self.config.operation_timeout_s
            return
        if result is MissionResult.ERROR and not self.requested and (
                self.stale_errors < _STALE_ERRORS_TOLERATED):
            # No item asked for yet, so none of ours was refused, and ArduPilot answers a
            # mission count with a request, DENIED or NO_SPACE: this ERROR answers a late item
            # of the upload before (any item outside an upload gets one). The count's timer
            # resends; the third such ERROR is taken as a refusal.
            self.stale_errors += 1
            return
        item_word = _ITEM_WORDS[self.mission_type]
        if result is MissionResult.OPERATION_CANCELLED:
            self._fail(result, f"the vehicle cancelled the {self.type_word} upload "
                               f"({result.mavlink_name}) after {item_word}item "
                               f"{max(self.highest_requested, 0)}: it stopped receiving our "
                               "items", by_vehicle=True, seq=self.last_sent_seq
                       if self.requested else None)
            return
        if self.requested:
            reason = f"vehicle rejected {item_word}item {self.last_sent_seq}: " \
                     f"{result.mavlink_name}"
            seq: int | None = self.last_sent_seq
        else:
            reason = f"vehicle rejected the {self.type_word} upload of {self.total} items: " \
                     f"{result.mavlink_name}"
            seq = None
        self._fail(result, reason, by_vehicle=True, seq=seq)

    def _resend(self, now_s: float) -> None:
        if self.vehicle_ended:
            self._fail(MissionResult.ERROR,
                       f"the final acknowledgement of the {self.type_word} upload did not "
                       "arrive (the vehicle answers MAV_MISSION_ERROR: its upload has ended, "
                       "perhaps completed): read it back to confirm", by_vehicle=True,
                       seq=self.total - 1, maybe_completed=True)
        elif self.requested:
            self._send_item(self.last_sent_seq, now_s)
        else:
            self._send_count(now_s)

    def _waiting_for(self) -> str:
        if not self.requested:
            return f"to MISSION_COUNT ({self.total} {self.type_word} items)"
        return f"after {_ITEM_WORDS[self.mission_type]}item {self.last_sent_seq} " \
               f"of {self.total}"

    def _maybe_completed(self) -> bool:
        return self.final_item_sends > 0

    def cancel(self, now_s: float) -> None:
        self._send(codec.ack(MissionResult.OPERATION_CANCELLED, self.mission_type,
                             *self._addressed()))
        super().cancel(now_s)


class Download(MissionOperation):
    """``MISSION_REQUEST_LIST``, then one ``MISSION_REQUEST_INT`` per item, then ``MISSION_ACK``."""

    operation = Operation.DOWNLOAD

    def __init__(self, context: Context, mission_type: MissionType, now_s: float, *,
                 home_seq0: bool) -> None:
        super().__init__(context, mission_type, now_s)
        self.home_seq0 = home_seq0
        self.total: int | None = None
        self.items: list[MissionItem] = []
        self.errors_since_item = 0

    def start(self, now_s: float) -> None:
        self._send_list(now_s)

    def _send_list(self, now_s: float) -> None:
        self._send(codec.request_list(self.mission_type, *self._addressed()))
        self.resend_at_s = now_s + self.config.operation_timeout_s

    def _request(self, seq: int, now_s: float) -> None:
        self._send(codec.request_int(seq, self.mission_type, *self._addressed()))
        self.resend_at_s = now_s + self.config.item_timeout_s

    def receive(self, message: Message, now_s: float) -> None:
        kind = message.get_type()
        if kind == "MISSION_COUNT":
            self._on_count(int(message.count), now_s)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(message, now_s)
        elif kind == "MISSION_ACK":
            result = MissionResult.from_wire(message.type)
            if result is MissionResult.ACCEPTED:
                return  # nothing of ours to accept: stale
            if result is MissionResult.INVALID_SEQUENCE:
                self._nack(result)
                return
            if result is MissionResult.ERROR and (
                    self.errors_since_item < _STALE_ERRORS_TOLERATED):
                # ArduPilot answers ERROR to every upload item that arrives when no upload
                # runs, so a late or duplicated item of the upload just before (ours, when
                # this download reads it back) brings an ERROR that is not about us. Its
                # download refuses with ERROR only when it cannot read an item, and then to
                # every request again: fail at the third without an item in between.
                self.errors_since_item += 1
                return
            self._fail(result, f"vehicle refused the {self.type_word} download: "
                               f"{result.mavlink_name}", by_vehicle=True,
                       seq=len(self.items) if self.total else None)

    def _on_count(self, total: int, now_s: float) -> None:
        if self.total is None:
            self.total = total
            self._progress(now_s)
            self.context.emit(Progress(self.operation, self.mission_type, 0, total))
            if total == 0:
                self._finish_download()
            else:
                self._request(0, now_s)
        elif total != self.total:
            self._fail(MissionResult.ERROR, f"the vehicle's {self.type_word} changed during the "
                                            f"download ({self.total} items, now {total})",
                       by_vehicle=True)
        # The same count again answers a repeated MISSION_REQUEST_LIST: nothing to do.

    def _on_item(self, message: Message, now_s: float) -> None:
        if self.total is None:
            return  # no count yet: a stray item from an earlier transfer
        seq, expected = int(message.seq), len(self.items)
        if seq != expected:
            if expected < seq < self.total:
                self._request(expected, now_s)  # the spec: re-request the expected item
            return  # behind: a duplicate of an item we have
        try:
            item = codec.item_from_message(message)
        except MissionError as error:
            self._fail(MissionResult.ERROR, f"vehicle sent an unusable {self.type_word} item "
                                            f"{seq}: {error}", by_vehicle=True, seq=seq)
            return
        self.items.append(item)
        self.errors_since_item = 0
        self._progress(now_s)
        self.context.emit(Progress(self.operation, self.mission_type, len(self.items),
                                   self.total))
        if len(self.items) == self.total:
            self._finish_download()
        else:
            self._request(len(self.items), now_s)

    def _finish_download(self) -> None:
        self._send(codec.ack(MissionResult.ACCEPTED, self.mission_type, *self._addressed()))
        home = self.home_seq0 and self.mission_type == MissionType.MISSION and bool(self.items)
        mission = Mission(tuple(self.items), self.mission_type, home_seq0=home)
        self._complete(count=len(self.items), mission=mission)

    def _resend(self, now_s: float) -> None:
        if self.total is None:
            self._send_list(now_s)
        else:
            self._request(len(self.items), now_s)

    def _waiting_for(self) -> str:
        if self.total is None:
            return f"to MISSION_REQUEST_LIST ({self.type_word})"
        return f"to the request for {_ITEM_WORDS[self.mission_type]}item {len(self.items)} " \
               f"of {self.total}"

    def cancel(self, now_s: float) -> None:
        self._send(codec.ack(MissionResult.OPERATION_CANCELLED, self.mission_type,
                             *self._addressed()))
        super().cancel(now_s)


class Clear(MissionOperation):
    """``MISSION_CLEAR_ALL`` until the vehicle acknowledges."""

    operation = Operation.CLEAR

    def start(self, now_s: float) -> None:
        self._resend(now_s)

    def _resend(self, now_s: float) -> None:
        # Clearing twice is clearing once, so a repeat is always safe.
        self._send(codec.clear_all(self.mission_type, *self._addressed()))
        self.resend_at_s = now_s + self.config.operation_timeout_s

    def receive(self, message: Message, now_s: float) -> None:
        if message.get_type() != "MISSION_ACK":
            return
        result = MissionResult.from_wire(message.type)
        if result is MissionResult.ACCEPTED:
            self._complete()
        elif result is MissionResult.INVALID_SEQUENCE:
            self._nack(result)
        else:
            self._fail(result, f"vehicle refused to clear the {self.type_word}: "
                               f"{result.mavlink_name}", by_vehicle=True)

    def _waiting_for(self) -> str:
        return f"to MISSION_CLEAR_ALL ({self.type_word})"


class SetCurrent(MissionOperation):
    """``MAV_CMD_DO_SET_MISSION_CURRENT`` (or the older ``MISSION_SET_CURRENT``) for ``seq``."""

    operation = Operation.SET_CURRENT

    def __init__(self, context: Context, seq: int, now_s: float) -> None:
        super().__init__(context, MissionType.MISSION, now_s)
        self.seq = seq
        self.confirmation = 0
        self.legacy = False

    def start(self, now_s: float) -> None:
        self._send_command(now_s)

    def _send_command(self, now_s: float) -> None:
        if self.legacy:
            self._send(codec.set_current_legacy(self.seq, *self._addressed()))
        else:
            self._send(codec.set_current_command(self.seq, self.confirmation,
                                                 *self._addressed()))
        self.resend_at_s = now_s + self.config.operation_timeout_s

    def _resend(self, now_s: float) -> None:
        self.confirmation += 1  # the command protocol numbers its repeats
        self._send_command(now_s)

    def receive(self, message: Message, now_s: float) -> None:
        kind = message.get_type()
        if kind == "MISSION_CURRENT":
            if int(message.seq) == self.seq:
                self._complete(seq=self.seq)
            return
        if kind != "COMMAND_ACK" or message.command != codec.MAV_CMD_DO_SET_MISSION_CURRENT:
            return
        result = int(message.result)
        if result == _MAV_RESULT_ACCEPTED:
            self._complete(seq=self.seq)
        elif result == _MAV_RESULT_IN_PROGRESS:
            self.retries = 0
            self.resend_at_s = now_s + self.config.operation_timeout_s
        elif result == _MAV_RESULT_UNSUPPORTED and not self.legacy:
            self.legacy, self.retries = True, 0
            self._send_command(now_s)
        else:
            self._fail(_COMMAND_REFUSALS.get(result, MissionResult.ERROR),
                       f"vehicle refused to make item {self.seq} current: "
                       f"{codec.mav_result_name(result)}", by_vehicle=True, seq=self.seq)

    def _waiting_for(self) -> str:
        return f"to the command making item {self.seq} current"
