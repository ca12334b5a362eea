"""The small exchanges with a vehicle as sans-I/O machines for the link's one loop.

Each takes messages and the time and says what to send, like the run sequencer and the mission
transfer (see :mod:`rover_nfs.link.loop` for the protocol), and ends with ``result`` or
``error`` (a sentence; the caller raises). Each keeps only its vehicle's messages (system id).

- :class:`ParamExchange`: ``PARAM_REQUEST_READ`` or ``PARAM_SET`` for some names, repeated
  until a ``PARAM_VALUE`` for each arrives that ``accepts`` (a set is confirmed by the vehicle
  answering with the value it now holds; one already in flight may carry the old value);
- :class:`ModeChange`: ``DO_SET_MODE`` repeated until the heartbeat shows the mode;
- :class:`PositionWait`: the first ``GLOBAL_POSITION_INT`` with a position, noting the GPS fix
  of ``GPS_RAW_INT`` meanwhile, so that a vehicle without a fix is told apart from silence;
- :class:`CapabilityQuery`: ``AUTOPILOT_VERSION`` asked for with ``MAV_CMD_REQUEST_MESSAGE``
  (older firmware: ``MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`` once the first is refused), for
  its ``capabilities`` bits (MAVFTP among them).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.protocol.commands import (
    command_long,
    request_message_command,
    set_message_interval_command,
    set_mode_command,
)
from rover_nfs.protocol.identity import (
    DEFAULT_SOURCE_COMPONENT,
    DEFAULT_SOURCE_SYSTEM,
    addressed_to,
)

__all__ = ["CapabilityQuery", "ModeChange", "ParamExchange", "PositionWait"]

Message = Any
Target = tuple[int, int]


def param_name(message: Message) -> str:
    raw = message.param_id
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).rstrip("\x00")


class _Repeating:
    """What the three share: an outbox, a deadline, a command repeated until the answer."""

    def __init__(self, target: Target, *, now_s: float, timeout_s: float,
                 retry_interval_s: float) -> None:
        self.target = target
        self.timeout_s = timeout_s
        self.retry_interval_s = retry_interval_s
        self.deadline_s = now_s + timeout_s
        self.error: str | None = None
        self._next_send_s = now_s
        self._out: list[Message] = []
        self._done = False

    @property
    def finished(self) -> bool:
        return self._done or self.error is not None

    def messages_to_send(self) -> list[Message]:
        out, self._out = self._out, []
        return out

    def events(self) -> list[object]:
        return []

    def next_deadline_s(self) -> float | None:
        return None if self.finished else min(self._next_send_s, self.deadline_s)

    def cancel(self, now_s: float) -> None:
        if not self.finished:
            self.error = "stopped (Ctrl-C)"

    def handle_timer(self, now_s: float) -> None:
        if self.finished:
            return
        if now_s >= self.deadline_s:
            self.error = self._timeout_reason()
            return
        if now_s >= self._next_send_s:
            self._out += self._requests()
            self._next_send_s = now_s + self.retry_interval_s

    def _from_vehicle(self, message: Message) -> bool:
        return bool(message.get_srcSystem() == self.target[0])

    def _requests(self) -> list[Message]:
        raise NotImplementedError

    def _timeout_reason(self) -> str:
        raise NotImplementedError


class ParamExchange(_Repeating):
    """Requests (``make(name)``) for each of ``names``, until each is answered."""

    def __init__(self, target: Target, names: list[str], make: Callable[[str], Message], *,
                 now_s: float, timeout_s: float, retry_interval_s: float,
                 accepts: Callable[[str, float], bool] | None = None) -> None:
        super().__init__(target, now_s=now_s, timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s)
        self.names = list(dict.fromkeys(names))
        self.make = make
        self.accepts = accepts
        self.result: dict[str, float] = {}
        self.last_heard: dict[str, float] = {}
        self.handle_timer(now_s)

    def receive(self, message: Message, now_s: float) -> None:
        if self.finished or message.get_type() != "PARAM_VALUE" or not self._from_vehicle(
                message):
            return
        name = param_name(message)
        if name not in self.names:
            return
        value = float(message.param_value)
        self.last_heard[name] = value
        if self.accepts is None or self.accepts(name, value):
            self.result[name] = value
        self._done = len(self.result) == len(self.names)

    def _requests(self) -> list[Message]:
        return [self.make(name) for name in self.names if name not in self.result]

    def _timeout_reason(self) -> str:
        missing = ", ".join(n for n in self.names if n not in self.result)
        return f"did not answer for parameter(s) {missing} within {self.timeout_s:g} s"


class ModeChange(_Repeating):
    """Ask for ``mode`` until the vehicle's heartbeat shows it."""

    def __init__(self, target: Target, mode: int, *, now_s: float, timeout_s: float,
                 retry_interval_s: float = 1.0, mode_name: str = "") -> None:
        super().__init__(target, now_s=now_s, timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s)
        self.mode = mode
        self.mode_name = mode_name or str(mode)
        self.handle_timer(now_s)

    def receive(self, message: Message, now_s: float) -> None:
        if (not self.finished and message.get_type() == "HEARTBEAT" and self._from_vehicle(message)
                and message.type != mavlink2.MAV_TYPE_GCS and message.custom_mode == self.mode):
            self._done = True

    def _requests(self) -> list[Message]:
        return [set_mode_command(self.target, self.mode)]

    def _timeout_reason(self) -> str:
        return f"the vehicle did not confirm {self.mode_name} within {self.timeout_s:g} s"


class PositionWait(_Repeating):
    """The vehicle's first position (``result``: lat, lon, fix type, satellites)."""

    def __init__(self, target: Target, *, now_s: float, timeout_s: float,
                 rate_hz: float) -> None:
        # The stream is asked for once: repeating it would only reset the vehicle's schedule.
        super().__init__(target, now_s=now_s, timeout_s=timeout_s, retry_interval_s=math.inf)
        self.rate_hz = rate_hz
        self.result: tuple[float, float, int | None, int | None] | None = None
        self.heard = False
        self.fix_type: int | None = None
        self.satellites: int | None = None
        self.handle_timer(now_s)

    def receive(self, message: Message, now_s: float) -> None:
        if self.finished or not self._from_vehicle(message):
            return
        self.heard = True
        kind = message.get_type()
        if kind == "GPS_RAW_INT":
            self.fix_type, self.satellites = int(message.fix_type), int(
                message.satellites_visible)
        elif kind == "GLOBAL_POSITION_INT" and not (message.lat == 0 and message.lon == 0):
            self.result = (message.lat / 1e7, message.lon / 1e7, self.fix_type, self.satellites)
            self._done = True

    def _requests(self) -> list[Message]:
        return [set_message_interval_command(
            self.target, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, self.rate_hz)]

    def _timeout_reason(self) -> str:
        return f"no position within {self.timeout_s:g} s"


class CapabilityQuery(_Repeating):
    """The vehicle's ``AUTOPILOT_VERSION.capabilities`` (``result``), asked for until it comes.

    A vehicle that refuses ``MAV_CMD_REQUEST_MESSAGE`` (``COMMAND_ACK`` UNSUPPORTED or DENIED)
    is asked with the older ``MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES`` instead; one that
    refuses both ends the query with ``error``, as silence does at ``timeout_s``. ``source``
    is our (system, component): a refusal addressed to another ground station is not ours.
    """

    def __init__(self, target: Target, *, now_s: float, timeout_s: float,
                 retry_interval_s: float,
                 source: Target = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)) -> None:
        super().__init__(target, now_s=now_s, timeout_s=timeout_s,
                         retry_interval_s=retry_interval_s)
        self.source = source
        self.result: int | None = None
        self._command = mavlink2.MAV_CMD_REQUEST_MESSAGE
        self.handle_timer(now_s)

    def receive(self, message: Message, now_s: float) -> None:
        if self.finished or not self._from_vehicle(message):
            return
        kind = message.get_type()
        if kind == "AUTOPILOT_VERSION":
            self.result = int(message.capabilities)
            self._done = True
        elif (kind == "COMMAND_ACK" and message.command == self._command
              and addressed_to(message, *self.source)
              and message.result in (mavlink2.MAV_RESULT_UNSUPPORTED, mavlink2.MAV_RESULT_DENIED)):
            if self._command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
                self._command = mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
                self._next_send_s = now_s  # ask the older way at once
                self.handle_timer(now_s)
            else:
                self.error = "the vehicle refused to report its capabilities"

    def _requests(self) -> list[Message]:
        if self._command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            return [request_message_command(self.target,
                                            mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)]
        return [command_long(self.target, self._command, 0, 1.0)]

    def _timeout_reason(self) -> str:
        return f"the vehicle did not report its capabilities within {self.timeout_s:g} s"
