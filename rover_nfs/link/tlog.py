"""A telemetry log of a link: every MAVLink message both ways, as a ``.tlog`` file.

The format is the one pymavlink's ``mavlogfile`` reads and MAVProxy, Mission Planner and
MAVExplorer write and replay: for each message, the wall-clock time it was sent or received as
8 bytes, big-endian, in microseconds since the Unix epoch, then the packet's bytes as they
travel (``msg.get_msgbuf()``: header, payload, CRC, and the signature of a signed packet).

:class:`TlogConnection` stands where the link's connection stood: the same ``send`` and
``receive(until_s)`` (what :func:`~rover_nfs.link.loop.drive` needs), everything else passed
to the connection it wraps. The log never ends a run: a write that fails (a full disk, a
removed card) stops the log, keeps the error in :attr:`TlogConnection.error`, and the link goes
on as before.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from typing import Any, BinaryIO

from rover_nfs.protocol.codec import Message

__all__ = ["TlogConnection", "WallClock", "tlog_record"]

#: Seconds since the Unix epoch (``time.time``); tests hand in a fixed one.
WallClock = Callable[[], float]

_TIMESTAMP = struct.Struct(">Q")


def tlog_record(message: Message, unix_time_s: float) -> bytes:
    """One message as a ``.tlog`` holds it: its time, then its packet."""
    return _TIMESTAMP.pack(round(unix_time_s * 1e6)) + bytes(message.get_msgbuf())


class TlogConnection:
    """``connection`` with every message it sends or receives appended to ``log``.

    ``log`` is a binary file opened for writing; each message goes out in one write, so a file
    opened unbuffered (``buffering=0``) loses nothing when the process is killed. ``on_message``
    (optional) sees each message logged, with ``"sent"`` or ``"received"``.
    """

    def __init__(self, connection: Any, log: BinaryIO, *,
                 wall_clock: WallClock = time.time,
                 on_message: Callable[[Message, str], None] | None = None) -> None:
        self.connection = connection
        self.log = log
        self.wall_clock = wall_clock
        self.on_message = on_message
        #: Messages written to the log.
        self.messages_logged = 0
        #: Why the log stopped (``None``: it is still written).
        self.error: str | None = None

    def send(self, message: Message) -> None:
        self.connection.send(message)  # packs it: its bytes are what went on the wire
        self._log(message, "sent")

    def receive(self, until_s: float) -> Message | None:
        message = self.connection.receive(until_s)
        if message is not None:
            self._log(message, "received")
        return message

    def close_log(self) -> None:
        """Stop logging and close the file (the connection stays open)."""
        if self.log.closed:
            return
        try:
            self.log.close()
        except OSError as error:
            self._failed(error)

    def close(self) -> None:
        """Close the connection, then the log."""
        try:
            self.connection.close()
        finally:
            self.close_log()

    def __getattr__(self, name: str) -> Any:
        # url, clock, signatures, prepare, local_address, ...: the wrapped connection's own.
        return getattr(self.connection, name)

    def _log(self, message: Message, direction: str) -> None:
        if self.error is None and not self.log.closed:
            try:
                self.log.write(tlog_record(message, self.wall_clock()))
                self.messages_logged += 1
            except (OSError, ValueError) as error:
                self._failed(error)
        if self.on_message is not None:
            self.on_message(message, direction)

    def _failed(self, error: BaseException) -> None:
        if self.error is None:
            self.error = f"the telemetry log stopped after {self.messages_logged} messages: " \
                         f"{getattr(error, 'strerror', None) or error}"
