"""One open MAVLink link with deadlines, whatever carries it: :class:`MavConnection`.

It owns the connection's codec: pymavlink's generated ``ardupilotmega`` dialect in MAVLink 2,
set on the connection itself, so that pymavlink's process-wide choice (the ``MAVLINK20``
environment variable, which ``mavutil`` would also set by itself on the first MAVLink 2 byte
it sees) is neither read nor changed; MAVLink 1 packets from older radios decode too. It has
no blocking call without a deadline: :meth:`MavConnection.receive` waits at most until the
time it is given, and writes are bounded. Socket and serial errors become
:class:`~rover_nfs.errors.LinkError` with a message that names the connection string.
:func:`~rover_nfs.link.connection.open_connection` makes one; a serial device's is a
:class:`~rover_nfs.link.serial_link.SerialConnection`.
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from collections import deque
from typing import Any

from rover_nfs.errors import LinkError
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock
from rover_nfs.link.signing import ReceivedSignatures, SigningKey, new_codec, refresh_timestamp
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

__all__ = ["READ_CHUNK_BYTES", "WRITE_TIMEOUT_S", "MavConnection", "PeerClosedError",
           "describe_os_error"]

READ_CHUNK_BYTES = 4096
#: A write that cannot make progress for this long means the peer stopped reading.
WRITE_TIMEOUT_S = 5.0


class PeerClosedError(ConnectionResetError):
    """The other end closed the stream."""


def describe_os_error(error: BaseException) -> str:
    if isinstance(error, ConnectionRefusedError):
        return "connection refused (is the vehicle or simulator running and listening there?)"
    if isinstance(error, BrokenPipeError | ConnectionResetError) and not isinstance(
            error, PeerClosedError):
        return "the other end closed the connection"
    if isinstance(error, TimeoutError | socket.timeout):
        return "timed out"
    if isinstance(error, socket.gaierror):
        return f"unknown host ({error.strerror or error})"
    if isinstance(error, OSError) and error.strerror:
        return error.strerror[0].lower() + error.strerror[1:]
    return str(error) or type(error).__name__


class MavConnection:
    """One open link: send and receive MAVLink 2 messages (ArduPilot dialect), with deadlines.

    ``url`` is the connection string it was opened with; messages it could not decode (bad
    CRC, partial packets) are dropped. Use :func:`open_connection` to make one.
    With ``signing_key`` it signs what it sends and drops what is signed wrongly;
    :attr:`signatures` counts what arrived signed, unsigned and signed wrongly. ``source`` is
    the (system, component) our messages carry.
    """

    def __init__(self, raw: Any, url: str, *, signing_key: SigningKey | None = None,
                 clock: Clock = SYSTEM_CLOCK,
                 source: tuple[int, int] = (DEFAULT_SOURCE_SYSTEM,
                                            DEFAULT_SOURCE_COMPONENT)) -> None:
        self.url = url
        #: The clock ``receive``'s deadlines are on: the link's one clock.
        self.clock = clock
        #: Our (system, component): the ids every message we send carries.
        self.source = source
        self._raw = raw
        # The codec of this connection alone: MAVLink 2, ArduPilot's dialect. Clearing
        # first_byte stops mavutil from switching the process-wide dialect on its own.
        self._mav = new_codec(raw, source[0], source[1], signing_key)
        self.signatures = ReceivedSignatures(self._mav, key_set=signing_key is not None)
        self._mav.robust_parsing = True
        raw.mav = self._mav
        raw.WIRE_PROTOCOL_VERSION = "2.0"
        raw.first_byte = False
        self._fd: int | None = raw.fd
        self._inbox: deque[Message] = deque()
        #: (message, the packet sequence number it was packed with, its bytes): see prepare().
        self._prepared: tuple[Message, int, bytes] | None = None
        self.closed = False
        self.bytes_sent = 0
        self.bytes_received = 0
        #: Valid MAVLink packets decoded (whatever their signature), for telling a link that
        #: carries MAVLink from one that carries only noise.
        self.packets_received = 0

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The local (host, port) of a socket connection (``None`` for serial or unbound)."""
        port = getattr(self._raw, "port", None)
        if not isinstance(port, socket.socket):
            return None
        with contextlib.suppress(OSError):
            host, number = port.getsockname()[:2]
            return (str(host), int(number)) if number else None
        return None

    def send(self, message: Message) -> None:
        """Pack ``message`` with this connection's ids and sequence number, and write it."""
        self._check_open()
        prepared, self._prepared = self._prepared, None
        try:
            if (prepared is not None and prepared[0] is message
                    and prepared[1] == self._mav.seq):
                self._write_packed(prepared[2])
                return
            before = self._mav.total_bytes_sent
            refresh_timestamp(self._mav, time.time())
            self._mav.send(message)
            self.bytes_sent += self._mav.total_bytes_sent - before
        except OSError as error:
            raise self._error("sending", error) from None

    def prepare(self, message: Message) -> None:
        """Pack ``message`` now, for a :meth:`send` of it that may come next.

        Meant for the message a transfer expects to send next (an upload's next item), while
        the vehicle is still working out its request: packing is then no longer part of the
        round trip. The bytes are used only if ``message`` is the very next one sent (the
        packet sequence number is in them); otherwise it is packed afresh. Signed links always
        pack at send time, as the signature carries the time of sending.
        """
        if self.closed or self.signatures.key_set:
            return
        seq = self._mav.seq
        prepared = self._prepared
        if prepared is None or prepared[0] is not message or prepared[1] != seq:
            self._prepared = (message, seq, bytes(message.pack(self._mav)))

    def receive(self, until_s: float) -> Message | None:
        """The next decoded message, waiting until ``until_s`` (seconds of :attr:`clock`) at
        the latest; ``None`` when nothing arrived by then."""
        self._check_open()
        while True:
            if self._inbox:
                return self._inbox.popleft()
            # Wait first, then read: in the mission protocol's ping-pong the answer is rarely
            # there yet when we ask, and a read that finds nothing costs a system call more.
            if not self._wait_readable(max(until_s - self.clock(), 0.0)):
                return None
            self._read_available()
            if not self._inbox and self.clock() >= until_s:
                return None  # checked after every read, so a flood of noise cannot hold us

    def write_bytes(self, packet: bytes) -> None:
        """Write ``packet`` as it is: a message another station packed (and perhaps signed),
        passed on to the vehicle with its own ids and sequence number; ours are untouched."""
        self._check_open()
        try:
            self._raw.write(packet)
        except OSError as error:
            raise self._error("sending", error) from None

    def fileno(self) -> int | None:
        """The descriptor a caller may wait on for :meth:`receive` (``None``: a serial port
        without one, which is polled)."""
        return self._fd

    def unread(self, message: Message) -> None:
        """Put ``message`` back, to be the next one :meth:`receive` returns."""
        self._inbox.appendleft(message)

    def close(self) -> None:
        """Close the socket or serial port; safe to call more than once."""
        if self.closed:
            return
        self.closed = True
        with contextlib.suppress(OSError):
            self._raw.close()

    # -- internals ---------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self.closed:
            raise LinkError(f"the connection to {self.url} is closed")

    def _error(self, what: str, error: BaseException) -> LinkError:
        self.close()
        return LinkError(f"{what} on {self.url} failed: {describe_os_error(error)}")

    def _write_packed(self, packet: bytes) -> None:
        """Write a packet packed by :meth:`prepare`, counting it as pymavlink's send does."""
        self._raw.write(packet)
        mav = self._mav
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(packet)
        self.bytes_sent += len(packet)

    def _read_available(self) -> None:
        """Read what has arrived into the inbox."""
        try:
            data = self._raw.recv(READ_CHUNK_BYTES)
        except OSError as error:
            raise self._error("receiving", error) from None
        if not data:
            return
        if isinstance(data, str):  # pymavlink's UDP reader returns "" for "nothing"
            data = data.encode("latin-1")
        self._parse(data)

    def _parse(self, data: bytes) -> None:
        """Decode ``data`` into the inbox."""
        self.bytes_received += len(data)
        for message in self._mav.parse_buffer(data) or ():
            if message.get_type() == "BAD_DATA":
                continue
            self.packets_received += 1
            if self.signatures.keep(message):
                self._inbox.append(message)

    def _wait_readable(self, timeout_s: float) -> bool:
        """Wait at most ``timeout_s`` for bytes; False when none came. A serial port without
        a selectable descriptor (Windows) is polled: True after a short sleep."""
        if self._fd is None:
            time.sleep(min(timeout_s, 0.002))
            return True
        try:
            readable, _, _ = select.select([self._fd], [], [], timeout_s)
        except (OSError, ValueError) as error:
            raise self._error("receiving", error) from None
        return bool(readable)
