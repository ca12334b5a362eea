"""Opening a pymavlink connection string: :func:`open_connection`, the one way to a link.

With :mod:`~rover_nfs.link.serial_link`, owns every use of ``pymavlink.mavutil`` in the
package. :func:`open_connection` accepts the connection strings ground stations use:

- ``tcp:HOST:PORT``: connect to a TCP server (ArduPilot SITL's 5760, a MAVProxy output);
- ``udp:HOST:PORT`` / ``udpin:HOST:PORT``: listen on a UDP port, answer whoever sends to it;
- ``udpout:HOST:PORT``: send to a UDP port (a vehicle listening there) and read its replies;
- a serial device, optionally with its baud rate: ``/dev/ttyUSB0,57600`` (default 57600,
  the rate of SiK telemetry radios), opened exclusively
  (:class:`~rover_nfs.link.serial_link.SerialConnection`: a device unplugged and back is
  reopened, the radio's ``RADIO_STATUS`` is read and paces our sends).

Whatever the transport, the result is a :class:`~rover_nfs.link.mav_connection.MavConnection`:
MAVLink 2 in ArduPilot's dialect, set on the connection itself, no blocking call without a
deadline, and errors as :class:`~rover_nfs.errors.LinkError` naming the connection string.
"""

from __future__ import annotations

import errno
import select
import socket
from collections.abc import Callable
from typing import Any

from pymavlink import mavutil

from rover_nfs.errors import LinkError
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock
from rover_nfs.link.mav_connection import (
    WRITE_TIMEOUT_S,
    MavConnection,
    PeerClosedError,
    describe_os_error,
)
from rover_nfs.link.serial_link import SERIAL_REOPEN_INTERVAL_S, SerialConnection, open_serial
from rover_nfs.link.signing import SigningKey
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

__all__ = [
    "DEFAULT_SERIAL_BAUD",
    "SERIAL_REOPEN_INTERVAL_S",
    "MavConnection",
    "SerialConnection",
    "open_connection",
]

#: SiK telemetry radios' default air and serial rate.
DEFAULT_SERIAL_BAUD = 57600

_UDP_KINDS = ("udp", "udpin", "udpout")
_FORMS = "tcp:HOST:PORT, udp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT or a serial " \
         "device such as /dev/ttyUSB0,57600"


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
        raise PeerClosedError(errno.ECONNRESET, "the other end closed the TCP connection")

    def handle_disconnect(self) -> None:
        raise PeerClosedError(errno.ECONNRESET, "the TCP connection was reset")

    def write(self, buf: bytes) -> None:
        view = memoryview(bytes(buf))
        deadline_s = self._clock() + WRITE_TIMEOUT_S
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
        return open_serial(url, device, baud, signing_key=signing_key, clock=clock,
                           notice=notice, source=source)
    try:
        raw = _open_raw(url, connect_timeout_s, clock, source)
    except LinkError:
        raise
    except (OSError, ValueError) as error:
        raise LinkError(f"cannot open {url}: {describe_os_error(error)}") from None
    return MavConnection(raw, url, signing_key=signing_key, clock=clock, source=source)
