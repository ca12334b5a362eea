"""Opening a pymavlink connection string, and moving MAVLink 2 messages over it with deadlines.

Owns every use of ``pymavlink.mavutil`` in the package. :func:`open_connection` accepts the
connection strings ground stations use:

- ``tcp:HOST:PORT``: connect to a TCP server (ArduPilot SITL's 5760, a MAVProxy output);
- ``udp:HOST:PORT`` / ``udpin:HOST:PORT``: listen on a UDP port, answer whoever sends to it;
- ``udpout:HOST:PORT``: send to a UDP port (a vehicle listening there) and read its replies;
- a serial device, optionally with its baud rate: ``/dev/ttyUSB0,57600`` (default 57600,
  the rate of SiK telemetry radios), opened exclusively (:class:`SerialConnection`: a device
  unplugged and back is reopened, the radio's ``RADIO_STATUS`` is read and paces our sends).

Whatever the transport, the codec is pymavlink's generated ``ardupilotmega`` dialect in
MAVLink 2, set on the connection itself: pymavlink's process-wide choice (the ``MAVLINK20``
environment variable, which ``mavutil`` would also set by itself on the first MAVLink 2 byte it
sees) is neither read nor changed. Messages are decoded by that codec; MAVLink 1 packets from
older radios decode too.

:class:`MavConnection` has no blocking call without a deadline: :meth:`MavConnection.receive`
waits at most until the time it is given, and writes are bounded. Socket and serial errors
become :class:`~rover_nfs.errors.LinkError` with a message that names the connection string.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import math
import os
import select
import socket
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link import serial_ports
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock
from rover_nfs.link.radio import RADIO_SYSTEM_ID, RadioPacing, RadioStatus
from rover_nfs.link.signing import ReceivedSignatures, SigningKey, new_codec, refresh_timestamp
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

__all__ = [
    "DEFAULT_SERIAL_BAUD",
    "MavConnection",
    "SerialConnection",
    "open_connection",
]

#: SiK telemetry radios' default air and serial rate.
DEFAULT_SERIAL_BAUD = 57600

_UDP_KINDS = ("udp", "udpin", "udpout")
_READ_CHUNK_BYTES = 4096
#: A write that cannot make progress for this long means the peer stopped reading.
_WRITE_TIMEOUT_S = 5.0
_FORMS = "tcp:HOST:PORT, udp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT or a serial " \
         "device such as /dev/ttyUSB0,57600"


class _PeerClosedError(ConnectionResetError):
    """The other end closed the stream."""


class _TcpLink(mavutil.mavtcp):
    """pymavlink's TCP link with a connect deadline, raising where pymavlink prints.

    pymavlink connects without a timeout (an unreachable host blocks for minutes), prints
    and sleeps between attempts, prints and carries on at EOF, and writes with ``send``, which
    may write part of a message on a non-blocking socket.
    """

    def __init__(self, address: str, *, connect_timeout_s: float, clock: Clock,
                 source: tuple[int, int]) -> None:
        self._connect_timeout_s = connect_timeout_s
        self._clock = clock
        super().__init__(address, autoreconnect=False, source_system=source[0],
                         source_component=source[1], retries=0)

    def do_connect(self) -> None:
        self.port = socket.create_connection(self.destination_addr,
                                             timeout=self._connect_timeout_s)
        self.port.setblocking(False)
        mavutil.set_close_on_exec(self.port.fileno())
        self.port.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def handle_eof(self) -> None:
        raise _PeerClosedError(errno.ECONNRESET, "the other end closed the TCP connection")

    def handle_disconnect(self) -> None:
        raise _PeerClosedError(errno.ECONNRESET, "the TCP connection was reset")

    def write(self, buf: bytes) -> None:
        view = memoryview(bytes(buf))
        deadline_s = self._clock() + _WRITE_TIMEOUT_S
        while view:
            try:
                sent = self.port.send(view)
            except (BlockingIOError, InterruptedError):
                remaining_s = deadline_s - self._clock()
                if remaining_s <= 0:
                    raise TimeoutError(errno.ETIMEDOUT, "the other end stopped reading") from None
                select.select([], [self.port], [], remaining_s)
                continue
            view = view[sent:]


def _describe_os_error(error: BaseException) -> str:
    if isinstance(error, ConnectionRefusedError):
        return "connection refused (is the vehicle or simulator running and listening there?)"
    if isinstance(error, BrokenPipeError | ConnectionResetError) and not isinstance(
            error, _PeerClosedError):
        return "the other end closed the connection"
    if isinstance(error, TimeoutError | socket.timeout):
        return "timed out"
    if isinstance(error, socket.gaierror):
        return f"unknown host ({error.strerror or error})"
    if isinstance(error, OSError) and error.strerror:
        return error.strerror[0].lower() + error.strerror[1:]
    return str(error) or type(error).__name__


def _parse_host_port(url: str, rest: str) -> tuple[str, int]:
    host, sep, port_text = rest.rpartition(":")
    if not sep or not host:
        raise LinkError(f"bad connection string {url!r}: expected {_FORMS}")
    try:
        port = int(port_text)
    except ValueError:
        raise LinkError(f"bad connection string {url!r}: the port must be a number") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"bad connection string {url!r}: the port must be within 0..65535")
    return host, port


def _open_raw(url: str, connect_timeout_s: float, clock: Clock, source: tuple[int, int]) -> Any:
    kind, sep, rest = url.partition(":")
    if sep and kind == "tcp":
        host, port = _parse_host_port(url, rest)
        return _TcpLink(f"{host}:{port}", connect_timeout_s=connect_timeout_s, clock=clock,
                        source=source)
    host, port = _parse_host_port(url, rest)
    # udp: means "listen", as in MAVProxy and ArduPilot's documentation.
    return mavutil.mavlink_connection(
        f"{'udpout' if kind == 'udpout' else 'udpin'}:{host}:{port}",
        source_system=source[0], source_component=source[1])


def _serial_device(url: str) -> tuple[str, int] | None:
    """``(device, baud)`` of a serial connection string; ``None`` for a socket's."""
    kind, sep, _rest = url.partition(":")
    if sep and kind in ("tcp", *_UDP_KINDS):
        return None
    if ":" in url or not url:
        raise LinkError(f"bad connection string {url!r}: expected {_FORMS}")
    device, _, baud_text = url.partition(",")
    try:
        baud = int(baud_text) if baud_text else DEFAULT_SERIAL_BAUD
    except ValueError:
        raise LinkError(f"bad connection string {url!r}: the baud rate must be a number "
                        "(e.g. /dev/ttyUSB0,57600)") from None
    if baud <= 0:
        raise LinkError(f"bad connection string {url!r}: the baud rate must be positive")
    return device, baud


def open_connection(url: str, *, connect_timeout_s: float = 10.0,
                    signing_key: SigningKey | None = None,
                    clock: Clock = SYSTEM_CLOCK,
                    source_system: int = DEFAULT_SOURCE_SYSTEM,
                    source_component: int = DEFAULT_SOURCE_COMPONENT,
                    notice: Callable[[str], None] | None = None) -> MavConnection:
    """Open ``url`` (see the module docstring for the forms); :class:`LinkError` if it fails.

    A TCP connect waits at most ``connect_timeout_s``. UDP needs no handshake, so a UDP
    connection opens even when nothing is there: finding the vehicle tells. With
    ``signing_key`` the connection signs what it sends (see :mod:`rover_nfs.link.signing`).
    ``clock`` is the clock its waits are measured on (a real link's is the system's).
    ``source_system``/``source_component`` are the ids our messages carry (see
    :mod:`rover_nfs.protocol.identity`). ``notice`` is told, in a sentence, what a serial link
    does by itself (lost, reopened, pacing for the radio; see :class:`SerialConnection`).
    """
    source = (source_system, source_component)
    serial_device = _serial_device(url)
    if serial_device is not None:
        device, baud = serial_device
        return SerialConnection(_SerialPort.open(url, device, baud), url,
                                signing_key=signing_key, clock=clock, notice=notice,
                                source=source)
    try:
        raw = _open_raw(url, connect_timeout_s, clock, source)
    except LinkError:
        raise
    except (OSError, ValueError) as error:
        raise LinkError(f"cannot open {url}: {_describe_os_error(error)}") from None
    return MavConnection(raw, url, signing_key=signing_key, clock=clock, source=source)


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
        return LinkError(f"{what} on {self.url} failed: {_describe_os_error(error)}")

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
            data = self._raw.recv(_READ_CHUNK_BYTES)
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


# -- serial links ------------------------------------------------------------------------------

#: How often a serial device that went away is looked for again (well within any link timeout).
SERIAL_REOPEN_INTERVAL_S = 0.25
#: Bytes without one valid MAVLink packet among them: the link does not carry MAVLink at this
#: rate (a MAVLink 2 packet is at most 280 bytes, and a vehicle sends several a second).
NOISE_BYTES = 1024
#: The rates telemetry links run at: SiK radios' default, a flight controller's USB port (any
#: rate works there) and ArduPilot's SERIALn_BAUD choices for fast links.
COMMON_BAUDS = (57600, 115200, 921600)
_DIALOUT_HINT = ("add the user to the dialout group: sudo usermod -aG dialout $USER, then log "
                 "in again")
_BUSY_ERRNOS = frozenset({errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK})


class _SerialPort:
    """A pyserial port opened exclusively, which may go away (unplugged) and be opened again.

    Reads and writes never raise: a failure closes the port and keeps why in :attr:`lost`;
    while it is closed reads return nothing and writes are dropped, as a radio that is not
    there drops them. :class:`SerialConnection` notices, and looks for the device again.
    """

    def __init__(self, device: str, baud: int, port: Any) -> None:
        self.device = device
        self.baud = baud
        self.port: Any = port
        #: Why the port was lost (``None`` while it is open).
        self.lost: str | None = None
        self.dropped_bytes = 0

    @classmethod
    def open(cls, url: str, device: str, baud: int) -> _SerialPort:
        return cls(device, baud, _open_serial(url, device, baud))

    @property
    def fd(self) -> int | None:
        """The open port's descriptor (``None`` when closed, or on Windows: polled)."""
        if self.port is None:
            return None
        try:
            return int(self.port.fileno())
        except (AttributeError, OSError, ValueError):
            return None

    def recv(self, size: int) -> bytes:
        if self.port is None:
            return b""
        try:
            return bytes(self.port.read(size))
        except OSError as error:  # pyserial's SerialException is one: "device disconnected"
            self._lose(error)
            return b""

    def write(self, buf: bytes) -> None:
        if self.port is None:
            self.dropped_bytes += len(buf)
            return
        try:
            self.port.write(bytes(buf))
        except OSError as error:  # EIO once unplugged; a write timeout: it no longer drains
            self.dropped_bytes += len(buf)
            self._lose(error)

    def reopen(self, url: str, device: str) -> LinkError | None:
        """Open ``device`` (the same one back, or its new name); the error if it fails."""
        try:
            self.port = _open_serial(url, device, self.baud)
        except LinkError as error:
            return error
        self.device, self.lost = device, None
        return None

    def _lose(self, error: BaseException) -> None:
        gone = getattr(error, "errno", None) in (errno.EIO, errno.ENXIO, errno.ENODEV) or \
            "disconnected" in str(error)  # pyserial: data reported, none there
        self.lost = "it disconnected" if gone else _describe_os_error(error)
        self.close()

    def close(self) -> None:
        port, self.port = self.port, None
        if port is not None:
            with contextlib.suppress(OSError):
                port.close()


def _open_serial(url: str, device: str, baud: int) -> Any:
    """A pyserial port on ``device``: raw, non-blocking reads, bounded writes, and exclusive
    (an advisory lock, as pyserial takes it: a second program using the same radio would
    split its packets between the two); :class:`LinkError` saying what to do if it fails."""
    import serial

    port = serial.Serial(None, baud, timeout=0, write_timeout=_WRITE_TIMEOUT_S,
                         exclusive=True, dsrdtr=False, rtscts=False, xonxoff=False)
    port.port = device
    try:
        port.open()
    except ValueError as error:  # a rate the driver refuses
        raise LinkError(f"cannot open {url}: {error}") from None
    except OSError as error:
        raise _serial_open_error(url, device, error) from None
    with contextlib.suppress(OSError, ValueError):
        mavutil.set_close_on_exec(port.fileno())
    return port


def _serial_open_error(url: str, device: str, error: OSError) -> LinkError:
    number = error.errno
    if number == errno.ENOENT or not os.path.exists(device):
        return LinkError(f"cannot open {url}: no such serial device {device!r} (is it plugged "
                         "in? 'rover-nfs ports' lists the serial ports)")
    if number in (errno.EACCES, errno.EPERM):
        return LinkError(f"cannot open {url}: permission denied: {_DIALOUT_HINT}")
    if number in _BUSY_ERRNOS:
        holders = serial_ports.holders(device)
        held = f" ({', '.join(holders)})" if holders else ""
        return LinkError(f"cannot open {url}: the device is held by another program{held}: "
                         "close it (another ground station, a serial console, ModemManager) "
                         "or connect through its output")
    reason = error.strerror or str(error)
    return LinkError(f"cannot open {url}: {reason}")


@dataclass
class Outage:
    """A serial device gone and (``back_s`` set) back, in seconds of the connection's clock."""

    lost_s: float
    reason: str
    back_s: float | None = None
    device: str | None = None
    """The name it came back under."""


class SerialConnection(MavConnection):
    """A serial link (a telemetry radio, or an autopilot on USB), with what radios do:

    - **Gone and back.** When the device goes away (unplugged: reads fail, or the port reports
      data and has none) the link says so to ``notice`` and looks for it every
      :data:`SERIAL_REOPEN_INTERVAL_S` under its own name, and, for a USB device, under
      another with the same USB identity (:func:`~rover_nfs.link.serial_ports.find_replacement`:
      ``/dev/ttyUSB0`` back as ``/dev/ttyUSB1``); meanwhile :meth:`receive` waits and what is
      sent is dropped. The loops above see a silent vehicle, as for a radio out of range: the
      run's link timeout decides. :attr:`outages` keeps each outage's times.
    - **Not MAVLink.** :data:`NOISE_BYTES` bytes since it was opened without one valid MAVLink
      packet: :class:`LinkError`, the baud rate may be wrong.
    - **The radio's reports.** ``RADIO_STATUS`` from the ground station's SiK radio is kept in
      :attr:`radio` (said to ``notice`` once) and paces what we send
      (:class:`~rover_nfs.link.radio.RadioPacing`).

    :attr:`failsafe_note` (for the caller to set, e.g. from the vehicle's ``FS_GCS_ENABLE`` and
    ``FS_ACTION``) is added to the notice of a lost link: what the vehicle does meanwhile.
    """

    def __init__(self, raw: _SerialPort, url: str, *, signing_key: SigningKey | None = None,
                 clock: Clock = SYSTEM_CLOCK,
                 notice: Callable[[str], None] | None = None,
                 source: tuple[int, int] = (DEFAULT_SOURCE_SYSTEM,
                                            DEFAULT_SOURCE_COMPONENT)) -> None:
        super().__init__(raw, url, signing_key=signing_key, clock=clock, source=source)
        self._port = raw
        #: Called with a sentence when the link does something by itself; None: quiet.
        self.notice = notice
        #: The last ``RADIO_STATUS`` of our radio (``None`` until one arrives).
        self.radio: RadioStatus | None = None
        self.pacing = RadioPacing()
        self.outages: list[Outage] = []
        self.failsafe_note: str | None = None
        self._identity = _listed(raw.device)
        self._next_look_s = -math.inf
        self._last_send_s = -math.inf
        self._opened_at = (0, 0)  # (bytes, packets) received when last opened
        self._first_bytes = bytearray()

    @property
    def device(self) -> str:
        """The device open now (another name than the url's after a replacement)."""
        return self._port.device

    @property
    def baud(self) -> int:
        return self._port.baud

    @property
    def lost(self) -> bool:
        """True while the device is gone."""
        return self._port.port is None and not self.closed

    def send(self, message: Message) -> None:
        """As :meth:`MavConnection.send`, keeping the radio's pace; dropped while lost."""
        self._check_open()
        if self._port.port is not None and self.pacing.slowed:
            wait_s = self._last_send_s + self.pacing.slowdown_s - self.clock()
            if wait_s > 0:
                time.sleep(wait_s)  # a real device: its clock is the system's
        super().send(message)
        self._last_send_s = self.clock()
        self._check_lost()

    def _read_available(self) -> None:
        port = self._port
        if port.port is None:
            return
        data = port.recv(_READ_CHUNK_BYTES)
        if self._check_lost() or not data:
            return
        if self.packets_received == self._opened_at[1] and len(self._first_bytes) < 256:
            self._first_bytes += data[:256 - len(self._first_bytes)]
        before = len(self._inbox)
        self._parse(data)
        for message in itertools.islice(self._inbox, before, None):
            if (message.get_type() == "RADIO_STATUS"
                    and message.get_srcSystem() == RADIO_SYSTEM_ID):
                self._radio_status(RadioStatus.from_message(message))
        self._check_noise()

    def _wait_readable(self, timeout_s: float) -> bool:
        until_s = self.clock() + timeout_s
        while self._port.port is None:
            now_s = self.clock()
            if now_s >= self._next_look_s:
                self._look_again(now_s)
                continue
            if now_s >= until_s:
                return False
            time.sleep(min(until_s, self._next_look_s) - now_s)
        fd = self._port.fd
        if fd is None:  # Windows: no descriptor to wait on
            time.sleep(min(max(until_s - self.clock(), 0.0), 0.002))
            return True
        try:
            readable, _, _ = select.select([fd], [], [], max(until_s - self.clock(), 0.0))
        except (OSError, ValueError) as error:
            self._port._lose(error)
            self._check_lost()
            return False
        return bool(readable)

    # -- gone and back -------------------------------------------------------------------------

    def _check_lost(self) -> bool:
        """Notice that the port was lost just now; True while it is gone."""
        if self._port.port is not None or self.closed:
            return False
        if not self.outages or self.outages[-1].back_s is not None:
            now_s = self.clock()
            reason = self._port.lost or "closed"
            self.outages.append(Outage(now_s, reason))
            self._next_look_s = now_s + SERIAL_REOPEN_INTERVAL_S
            meanwhile = f"; meanwhile: {self.failsafe_note}" if self.failsafe_note else ""
            self._tell(f"link lost: {self.device}: {reason} (unplugged?); looking for it "
                       f"every {SERIAL_REOPEN_INTERVAL_S:g} s{meanwhile}")
        return True

    def _look_again(self, now_s: float) -> None:
        self._next_look_s = now_s + SERIAL_REOPEN_INTERVAL_S
        device = previous = self._port.device
        if not os.path.exists(device):
            replacement = self._replacement()
            if replacement is None:
                return
            device = replacement
        if self._port.reopen(self.url, device) is not None:
            return  # there, but not usable yet (a driver still setting it up): look again
        outage = self.outages[-1]
        outage.back_s, outage.device = self.clock(), device
        self._opened_at = (self.bytes_received, self.packets_received)
        self._first_bytes.clear()
        self._parse_reset()
        renamed = f" (back as {device})" if device != previous else ""
        self._tell(f"link back: {device} reopened after {outage.back_s - outage.lost_s:.1f} s"
                   f"{renamed}")

    def _replacement(self) -> str | None:
        """The device's new name, if it is a USB device listed under another one now."""
        if self._identity is None:
            return None
        with contextlib.suppress(OSError, ImportError):
            found = serial_ports.find_replacement(self._identity, serial_ports.list_ports())
            if found is not None:
                return found.device
        return None

    def _parse_reset(self) -> None:
        """Forget a packet cut in half by the outage."""
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink2.HEADER_LEN_V1 + 2

    # -- noise and the radio -------------------------------------------------------------------

    def _check_noise(self) -> None:
        heard_bytes = self.bytes_received - self._opened_at[0]
        if self.packets_received > self._opened_at[1] or heard_bytes < NOISE_BYTES:
            return
        sample = bytes(self._first_bytes)
        self.close()
        raise LinkError(_noise_text(self.url, heard_bytes, self.baud, sample))

    def _radio_status(self, status: RadioStatus) -> None:
        first = self.radio is None
        slowed = self.pacing.slowed
        self.radio = status
        self.pacing.report(status)
        if first:
            self._tell(f"radio: {status.describe()}")
        if self.pacing.slowed and not slowed:
            self._tell(f"the radio's transmit buffer is {status.txbuf}% free: sending slower")
        elif slowed and not self.pacing.slowed:
            self._tell("the radio's transmit buffer has room again: sending at full speed")

    def _tell(self, sentence: str) -> None:
        if self.notice is not None:
            self.notice(sentence)


def _listed(device: str) -> serial_ports.SerialPort | None:
    """``device`` as the port listing knows it (its USB identity), if it does."""
    with contextlib.suppress(OSError, ImportError):
        return serial_ports.find_port(device, serial_ports.list_ports())
    return None


def _noise_text(url: str, heard_bytes: int, baud: int, sample: bytes) -> str:
    others = ", ".join(str(b) for b in COMMON_BAUDS if b != baud)
    text = (f"{heard_bytes} bytes arrived on {url} and not one valid MAVLink packet: the baud "
            f"rate ({baud}) may be wrong: SiK radios run at 57600 by default, a flight "
            f"controller's USB port at 115200; try {others}")
    printable = sum(32 <= b < 127 or b in (9, 10, 13) for b in sample)
    if sample and printable >= 0.9 * len(sample):
        text += ("; or it is not a MAVLink device: it sends text (a GPS or a console?): "
                 f"{sample[:40].decode('ascii', 'replace')!r}")
    return text
