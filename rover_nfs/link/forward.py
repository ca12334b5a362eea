"""Forwards: the vehicle's messages passed on to other ground stations as they arrived, and
theirs passed on to the vehicle, over our one link (as MAVProxy's ``--out``).

:func:`open_forwards` opens each forward URL:

- ``udpout:HOST:PORT``: send to a ground station listening there (QGroundControl and Mission
  Planner listen on UDP 14550); its replies come back to our socket;
- ``udp:HOST:PORT`` / ``udpin:HOST:PORT``: listen there and answer whoever sent last;
- ``tcpin:HOST:PORT``: serve there; every station that connects is a forward of its own;
- ``tcp:HOST:PORT``: connect to a station serving there.

:class:`ForwardingConnection` wraps the vehicle's connection with the same ``send`` and
``receive(until_s)`` (what the link's one loop drives). ``receive`` waits on the vehicle's
link and every forward's socket at once, passes each message from the vehicle on to every
forward as the bytes that came (signature and all) before returning it, and writes what a
forward sends to the vehicle as it is. What a forward sends is never decoded here, so our
machines see only the vehicle's messages; the vehicle's answers to the other station come to
us as well, addressed to it, and every machine ignores what is not addressed to our ids (see
:mod:`rover_nfs.protocol.identity`: the other station must not share our system *and*
component). Our own messages go to the vehicle only, and forwards do not hear each other.

A forward never holds up the run: its sockets never block. A TCP station that closes or
fails is dropped with a warning, so is one that stops reading (``BACKLOG_BYTES`` queued); a
UDP station not listening (yet) is said once and sent to on, as UDP has no connection to lose.
Only opening can stop things: a forward that cannot be opened is a :class:`LinkError` before
anything moves.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from rover_nfs.errors import LinkError
from rover_nfs.link.loop import Clock
from rover_nfs.link.mav_connection import describe_os_error

__all__ = [
    "BACKLOG_BYTES",
    "FORWARD_FORMS",
    "Forward",
    "ForwardSpec",
    "ForwardingConnection",
    "open_forwards",
    "parse_forward",
]

Message = Any

FORWARD_FORMS = ("udpout:HOST:PORT, udp:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT or "
                 "tcp:HOST:PORT")
#: Bytes queued for a TCP station that does not read before it is dropped: about a minute of
#: a rover's telemetry (~4 kB/s), far more than a station that reads ever lets pile up.
BACKLOG_BYTES = 256 * 1024
#: How often the forwards are looked at while the vehicle's link cannot be waited on with them
#: (a serial port without a descriptor, an in-memory link): seconds of the link's clock.
POLL_S = 0.02
_READ_BYTES = 65536
#: Datagrams or chunks read from one socket per look, so that a flood cannot hold the loop.
_READS_PER_LOOK = 64
_LISTENING = ("udp", "udpin", "tcpin")


@dataclass(frozen=True)
class ForwardSpec:
    """A parsed forward URL: ``kind`` (``udpout``, ``udpin``, ``tcpin`` or ``tcp``; ``udp`` is
    ``udpin``), ``host`` and ``port`` (0 for a free port, where it listens)."""

    url: str
    kind: str
    host: str
    port: int


def parse_forward(url: str) -> ForwardSpec:
    """``url`` as a :class:`ForwardSpec`; :class:`LinkError` naming it when it is none."""
    kind, sep, rest = url.partition(":")
    host, colon, port_text = rest.rpartition(":")
    if not sep or kind not in ("udpout", "udp", "udpin", "tcpin", "tcp") or not colon \
            or not host:
        raise LinkError(f"bad forward {url!r}: expected {FORWARD_FORMS}")
    try:
        port = int(port_text)
    except ValueError:
        raise LinkError(f"bad forward {url!r}: the port must be a number") from None
    lowest = 0 if kind in _LISTENING else 1  # port 0 is "any free port" only where we listen
    if not lowest <= port <= 65535:
        raise LinkError(f"bad forward {url!r}: the port must be within {lowest}..65535")
    return ForwardSpec(url, "udpin" if kind == "udp" else kind, host, port)


class Forward:
    """One forward: its sockets, what the vehicle sent to pass on, what its station sent.

    ``dropped`` is the reason once it is of no more use (the station closed, failed or stopped
    reading); ``notes`` are sentences for the user, taken by :class:`ForwardingConnection`.
    """

    def __init__(self, url: str) -> None:
        self.url = url
        self.dropped: str | None = None
        self.notes: list[str] = []

    @property
    def local_address(self) -> tuple[str, int]:
        """Where our socket is bound (a listening forward's port, when 0 was asked for)."""
        host, port = self._socket().getsockname()[:2]
        return (str(host), int(port))

    def fds(self) -> list[int]:
        """The descriptors to wait on for :meth:`collect`."""
        return [self._socket().fileno()]

    def deliver(self, packet: bytes) -> None:
        """Pass one of the vehicle's packets on, never waiting."""
        raise NotImplementedError

    def collect(self, readable: set[int]) -> list[bytes]:
        """What the station sent, read from those of :meth:`fds` in ``readable``."""
        raise NotImplementedError

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._socket().close()

    def _socket(self) -> socket.socket:
        raise NotImplementedError


class _UdpForward(Forward):
    """``udpout`` (connected to the station's address) or ``udpin`` (answers the last sender)."""

    def __init__(self, spec: ForwardSpec) -> None:
        super().__init__(spec.url)
        family = _family(spec.host)
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            if spec.kind == "udpout":
                # Connected: the kernel then reports a station that is not listening.
                self.sock.connect((spec.host, spec.port))
            else:
                self.sock.bind((spec.host, spec.port))
            self.sock.setblocking(False)
        except OSError:
            self.sock.close()
            raise
        self.connected = spec.kind == "udpout"
        self.peer: Any = None
        self._refused_said = False

    def _socket(self) -> socket.socket:
        return self.sock

    def deliver(self, packet: bytes) -> None:
        try:
            if self.connected:
                self.sock.send(packet)
            elif self.peer is not None:
                self.sock.sendto(packet, self.peer)
        except BlockingIOError:
            pass  # a full socket buffer loses a datagram, as the radio would
        except ConnectionRefusedError:
            self._refused()
        except OSError as error:
            self.dropped = describe_os_error(error)

    def collect(self, readable: set[int]) -> list[bytes]:
        if self.sock.fileno() not in readable:
            return []
        packets: list[bytes] = []
        for _ in range(_READS_PER_LOOK):
            try:
                data, sender = self.sock.recvfrom(_READ_BYTES)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                self._refused()
                continue
            except OSError as error:
                self.dropped = describe_os_error(error)
                break
            self._refused_said = False  # it is there again: a later absence is said again
            if not self.connected:
                self.peer = sender
            packets.append(data)
        return packets

    def _refused(self) -> None:
        if not self._refused_said:
            self._refused_said = True
            self.notes.append(f"note: forward {self.url}: nothing listens there (yet); "
                              "still sending")


class _TcpStream:
    """One TCP station: what is queued for it, written as fast as it reads."""

    def __init__(self, sock: socket.socket, name: str) -> None:
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock = sock
        self.name = name
        self.pending = bytearray()
        self.gone: str | None = None

    def deliver(self, packet: bytes) -> None:
        self.pending += packet
        try:
            while self.pending:
                sent = self.sock.send(self.pending)
                del self.pending[:sent]
        except BlockingIOError:
            if len(self.pending) > BACKLOG_BYTES:
                self.gone = f"it stopped reading ({len(self.pending) // 1024} kB queued)"
        except OSError as error:
            self.gone = describe_os_error(error)

    def read(self) -> bytes:
        chunks = []
        for _ in range(_READS_PER_LOOK):
            try:
                data = self.sock.recv(_READ_BYTES)
            except BlockingIOError:
                break
            except OSError as error:
                self.gone = describe_os_error(error)
                break
            if not data:
                self.gone = "the station closed the connection"
                break
            chunks.append(data)
        return b"".join(chunks)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


class _TcpClientForward(Forward):
    """``tcp:``: one station we connected to; dropped when it goes."""

    def __init__(self, spec: ForwardSpec, connect_timeout_s: float) -> None:
        super().__init__(spec.url)
        sock = socket.create_connection((spec.host, spec.port), timeout=connect_timeout_s)
        self.stream = _TcpStream(sock, spec.url)

    def _socket(self) -> socket.socket:
        return self.stream.sock

    def deliver(self, packet: bytes) -> None:
        self.stream.deliver(packet)
        self.dropped = self.stream.gone

    def collect(self, readable: set[int]) -> list[bytes]:
        if self.stream.sock.fileno() not in readable:
            return []
        data = self.stream.read()
        self.dropped = self.stream.gone
        return [data] if data else []


class _TcpServerForward(Forward):
    """``tcpin:``: serves stations; each one that connects gets the vehicle's messages until
    it goes (said), while the server goes on listening."""

    def __init__(self, spec: ForwardSpec) -> None:
        super().__init__(spec.url)
        self.server = socket.create_server((spec.host, spec.port), family=_family(spec.host))
        self.server.setblocking(False)
        self.streams: list[_TcpStream] = []

    def _socket(self) -> socket.socket:
        return self.server

    def fds(self) -> list[int]:
        return [self.server.fileno(), *(s.sock.fileno() for s in self.streams)]

    def deliver(self, packet: bytes) -> None:
        for stream in self.streams:
            stream.deliver(packet)
        self._forget_gone()

    def collect(self, readable: set[int]) -> list[bytes]:
        if self.server.fileno() in readable:
            self._accept()
        out = [stream.read() for stream in self.streams if stream.sock.fileno() in readable]
        self._forget_gone()
        return [data for data in out if data]

    def close(self) -> None:
        for stream in self.streams:
            stream.close()
        super().close()

    def _accept(self) -> None:
        for _ in range(_READS_PER_LOOK):
            try:
                sock, address = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as error:  # e.g. out of descriptors: the next one may do
                self.notes.append(f"warning: forward {self.url}: could not accept a station: "
                                  f"{describe_os_error(error)}")
                return
            name = f"{address[0]}:{address[1]}"
            self.streams.append(_TcpStream(sock, name))
            self.notes.append(f"note: forward {self.url}: station {name} connected")

    def _forget_gone(self) -> None:
        for stream in [s for s in self.streams if s.gone is not None]:
            self.notes.append(f"warning: forward {self.url}: station {stream.name} dropped: "
                              f"{stream.gone}")
            stream.close()
            self.streams.remove(stream)


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def open_forwards(urls: Iterable[str], *, connect_timeout_s: float = 10.0) -> list[Forward]:
    """Open every forward of ``urls`` (see the module docstring); :class:`LinkError` naming
    the first that cannot be opened, with none left open."""
    opened: list[Forward] = []
    try:
        for url in urls:
            spec = parse_forward(url)
            try:
                if spec.kind == "tcp":
                    opened.append(_TcpClientForward(spec, connect_timeout_s))
                elif spec.kind == "tcpin":
                    opened.append(_TcpServerForward(spec))
                else:
                    opened.append(_UdpForward(spec))
            except OSError as error:
                raise LinkError(f"cannot open forward {url}: "
                                f"{describe_os_error(error)}") from None
    except BaseException:
        for forward in opened:
            forward.close()
        raise
    return opened


class _Link(Protocol):
    """What :class:`ForwardingConnection` needs of the vehicle's connection
    (:class:`~rover_nfs.link.connection.MavConnection`)."""

    url: str
    clock: Clock

    def send(self, message: Message) -> None: ...

    def receive(self, until_s: float) -> Message | None: ...

    def write_bytes(self, packet: bytes) -> None: ...

    def fileno(self) -> int | None: ...

    def close(self) -> None: ...


class ForwardingConnection:
    """The vehicle's ``connection`` with ``forwards`` (see the module docstring); ``say`` is
    told, in a sentence that starts with "warning:" or "note:", when a forward or one of its
    stations is dropped, cannot be reached or connects. Closing it closes the connection and
    the forwards."""

    def __init__(self, connection: _Link, forwards: Sequence[Forward], *,
                 say: Callable[[str], None] | None = None) -> None:
        self.connection = connection
        self.forwards = list(forwards)
        self.say = say
        self.url = connection.url
        self.clock = connection.clock

    @property
    def signatures(self) -> Any:
        return getattr(self.connection, "signatures", None)

    @property
    def source(self) -> tuple[int, int] | None:
        return getattr(self.connection, "source", None)

    @property
    def local_address(self) -> tuple[str, int] | None:
        return getattr(self.connection, "local_address", None)

    def send(self, message: Message) -> None:
        self.connection.send(message)

    def prepare(self, message: Message) -> None:
        prepare = getattr(self.connection, "prepare", None)
        if prepare is not None:
            prepare(message)

    def receive(self, until_s: float) -> Message | None:
        """The vehicle's next message by ``until_s`` (seconds of :attr:`clock`), as the
        connection's ``receive``; meanwhile the forwards' stations are served."""
        while True:
            fds = [fd for forward in self.forwards for fd in forward.fds()]
            self._to_vehicle(_readable(fds, 0.0))  # the stations' messages first, never waiting
            message = self.connection.receive(-math.inf)  # what has come, without waiting
            if message is not None:
                return self._passed_on(message)
            now_s = self.clock()
            if now_s >= until_s:
                return None
            link_fd = self.connection.fileno()
            if link_fd is None:  # the link waits by itself, a short while at a time
                message = self.connection.receive(min(until_s, now_s + POLL_S))
                if message is not None:
                    return self._passed_on(message)
            else:  # wait for the vehicle or a station, whichever comes first
                _readable([link_fd, *fds], until_s - now_s)

    def close(self) -> None:
        """Close the vehicle's connection and every forward (idempotent)."""
        for forward in self.forwards:
            forward.close()
        self.forwards = []
        self.connection.close()

    # -- internals ---------------------------------------------------------------------------

    def _passed_on(self, message: Message) -> Message:
        packet = bytes(message.get_msgbuf())
        for forward in self.forwards:
            forward.deliver(packet)
        self._tidy()
        return message

    def _to_vehicle(self, readable: set[int]) -> None:
        if not readable:
            return
        for forward in self.forwards:
            for packet in forward.collect(readable):
                self.connection.write_bytes(packet)
        self._tidy()

    def _tidy(self) -> None:
        """Say what the forwards have to say, and drop those of no more use."""
        for forward in list(self.forwards):
            notes, forward.notes = forward.notes, []
            for note in notes:
                self._say(note)
            if forward.dropped is not None:
                self._say(f"warning: forward {forward.url} dropped: {forward.dropped}; "
                          "carrying on without it")
                forward.close()
                self.forwards.remove(forward)

    def _say(self, sentence: str) -> None:
        if self.say is not None:
            self.say(sentence)


def _readable(fds: list[int], timeout_s: float) -> set[int]:
    if not fds:
        return set()
    try:
        readable, _, _ = select.select(fds, [], [], max(timeout_s, 0.0))
    except InterruptedError:
        return set()
    return set(readable)
