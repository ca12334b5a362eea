"""The mission transfer machine: one vehicle, one operation at a time, fed messages and time.

It contains no networking code and reads no clock. The caller (a link loop) feeds it each
received message with ``receive(message, now_s)``, calls ``handle_timer(now_s)`` once
``next_deadline_s()`` has passed, and after every call sends what ``messages_to_send()``
returns and handles what ``events()`` returns. A loop can be this short::

    transfer = MissionTransfer(TransferConfig(), target_system=1, target_component=1)
    transfer.start_upload(mission, clock())
    while True:
        for message in transfer.messages_to_send():
            mav.send(message)
        for event in transfer.events():
            if isinstance(event, TransferComplete):
                return event
            if isinstance(event, TransferFailed):
                raise event.error()
        deadline = transfer.next_deadline_s()
        message = connection.recv_match(blocking=True, timeout=max(0.0, deadline - clock()))
        if message is not None:
            transfer.receive(message, clock())
        transfer.handle_timer(clock())

What it accepts: only messages from ``target_system`` (and ``target_component``, unless that
is 0), addressed to our own ids or to everyone, and of the running operation's mission type;
anything else (another vehicle, a spoofed system id, another GCS's transfer, telemetry) is
ignored. After a failure the transfer refuses to start another operation (in the manner of
h11's connection, it raises :class:`TransferStateError`): the vehicle's state is unknown, so
start a new transfer. Messages and timers fed to it after the failure are ignored and it sends
nothing more, so a loop need not check its state between ``receive`` and ``handle_timer``.
"""

from __future__ import annotations

from enum import Enum

from rover_nfs.mission.model import Mission, MissionType
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.config import TransferConfig
from rover_nfs.protocol.errors import TransferStateError
from rover_nfs.protocol.events import Event, Operation, TransferComplete, TransferFailed
from rover_nfs.protocol.identity import (
    DEFAULT_SOURCE_COMPONENT,
    DEFAULT_SOURCE_SYSTEM,
    addressed_to,
)
from rover_nfs.protocol.operations import (
    Clear,
    Context,
    Download,
    MissionOperation,
    SetCurrent,
    Upload,
)

__all__ = ["MissionTransfer", "TransferState"]

#: The message types a transfer ever looks at.
_RELEVANT = frozenset({
    "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_COUNT",
    "MISSION_ITEM_INT", "MISSION_ITEM", "COMMAND_ACK", "MISSION_CURRENT",
})

#: Our ids unless told otherwise (see :mod:`rover_nfs.protocol.identity`).
DEFAULT_OWN_SYSTEM = DEFAULT_SOURCE_SYSTEM
DEFAULT_OWN_COMPONENT = DEFAULT_SOURCE_COMPONENT


class TransferState(Enum):
    """IDLE: ready to start an operation; BUSY: one is running; FAILED: refuses all calls."""

    IDLE = "idle"
    BUSY = "busy"
    FAILED = "failed"


class MissionTransfer:
    """Mission protocol client for one vehicle (sans-I/O, in the manner of aioquic).

    ``target_system``/``target_component`` are the vehicle's ids (component 0: any component of
    that system); ``own_system``/``own_component`` are ours, used to ignore messages addressed
    to another ground station.
    """

    def __init__(
        self,
        config: TransferConfig | None = None,
        target_system: int = 1,
        target_component: int = 1,
        own_system: int = DEFAULT_OWN_SYSTEM,
        own_component: int = DEFAULT_OWN_COMPONENT,
    ) -> None:
        for name, value in (("target_system", target_system), ("target_component",
                            target_component), ("own_system", own_system),
                            ("own_component", own_component)):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 255:
                raise ValueError(f"{name} must be an id in 0..255, got {value!r}")
        if target_system == 0:
            raise ValueError("target_system must be the vehicle's id, not 0 (broadcast)")
        self.config = config if config is not None else TransferConfig()
        self.target_system = target_system
        self.target_component = target_component
        self.own_system = own_system
        self.own_component = own_component
        self._state = TransferState.IDLE
        self._operation: MissionOperation | None = None
        self._outbox: list[Message] = []
        self._events: list[Event] = []
        self._context = Context(self.config, target_system, target_component,
                                self._outbox.append, self._events.append, self._finish)

    # -- state -------------------------------------------------------------------------------

    @property
    def state(self) -> TransferState:
        return self._state

    @property
    def operation(self) -> Operation | None:
        """The running operation, or ``None``."""
        return self._operation.operation if self._operation is not None else None

    def next_deadline_s(self) -> float | None:
        """When :meth:`handle_timer` must next be called (``None``: nothing is running)."""
        return self._operation.next_deadline_s() if self._operation is not None else None

    def expected_message(self) -> Message | None:
        """The message this transfer expects to send next, if the vehicle answers as it should
        (during an upload: the next item), or ``None``. Nothing is sent and the protocol's state
        does not change (the message is built and kept for its send): a link may prepare
        (pack) it while it waits, so that its answer goes out sooner."""
        return self._operation.expected_message() if self._operation is not None else None

    def messages_to_send(self) -> list[Message]:
        """The messages to send now, in order (pymavlink message objects); clears the queue."""
        out, self._outbox[:] = list(self._outbox), []
        return out

    def events(self) -> list[Event]:
        """What happened since the last call, in order; clears the queue."""
        out, self._events[:] = list(self._events), []
        return out

    # -- starting operations -----------------------------------------------------------------

    def start_upload(self, mission: Mission, now_s: float) -> None:
        """Upload ``mission`` (its items in order; its ``mission_type`` says which list)."""
        if not isinstance(mission, Mission):
            raise TypeError(f"expected a Mission, got {type(mission).__name__}")
        self._start(Upload(self._context, mission, now_s), now_s)

    def start_download(self, mission_type: MissionType, now_s: float, *,
                       home_seq0: bool = False) -> None:
        """Read the vehicle's list of ``mission_type``; ``home_seq0`` marks the result's seq 0
        as home (ArduPilot's flight plans)."""
        self._start(Download(self._context, MissionType(mission_type), now_s,
                             home_seq0=home_seq0), now_s)

    def start_clear(self, mission_type: MissionType, now_s: float) -> None:
        """Delete the vehicle's list of ``mission_type``."""
        self._start(Clear(self._context, MissionType(mission_type), now_s), now_s)

    def start_set_current(self, seq: int, now_s: float) -> None:
        """Make flight-plan item ``seq`` the current one."""
        if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq <= 0xFFFF:
            raise ValueError(f"seq must be an item index in 0..65535, got {seq!r}")
        self._start(SetCurrent(self._context, seq, now_s), now_s)

    def _start(self, operation: MissionOperation, now_s: float) -> None:
        if self._state is TransferState.FAILED:
            raise TransferStateError("this transfer has failed and the vehicle's state is "
                                     "unknown: start a new transfer")
        if self._state is TransferState.BUSY:
            raise TransferStateError(
                f"a {self.operation.value if self.operation else ''} is running; wait for it "
                "or cancel it first")
        self._operation = operation
        self._state = TransferState.BUSY
        operation.start(now_s)

    # -- feeding -----------------------------------------------------------------------------

    def receive(self, message: Message, now_s: float) -> None:
        """Handle one message received from the link (anything not for us is ignored)."""
        if self._operation is not None and self._concerns_us(message, self._operation):
            self._operation.receive(message, now_s)

    def handle_timer(self, now_s: float) -> None:
        """Resend or give up if a deadline has passed (calling it early does nothing)."""
        if self._operation is not None:
            self._operation.handle_timer(now_s)

    def cancel(self, now_s: float) -> None:
        """Cancel the running operation: the vehicle is told (``MISSION_ACK
        OPERATION_CANCELLED``) during an upload or download, and a ``TransferFailed`` with
        that result follows. Does nothing when no operation is running."""
        if self._operation is not None:
            self._operation.cancel(now_s)

    # -- internals ---------------------------------------------------------------------------

    def _concerns_us(self, message: Message, operation: MissionOperation) -> bool:
        kind = message.get_type()
        if kind not in _RELEVANT:
            return False
        if message.get_srcSystem() != self.target_system:
            return False
        if self.target_component != 0 and message.get_srcComponent() != self.target_component:
            return False
        if not addressed_to(message, self.own_system, self.own_component):
            return False
        mission_type = getattr(message, "mission_type", None)
        return mission_type is None or mission_type == operation.mission_type

    def _finish(self, event: TransferComplete | TransferFailed) -> None:
        self._events.append(event)
        self._operation = None
        self._state = (TransferState.IDLE if isinstance(event, TransferComplete)
                       else TransferState.FAILED)
