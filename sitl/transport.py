"""Sockets the simulated rover listens on, in pymavlink's address syntax.

- ``tcp:HOST:PORT``: a TCP server; ground stations may connect, disconnect and reconnect,
  several at once, as with ArduPilot SITL's port 5760.
- ``udp:HOST:PORT`` or ``udpin:HOST:PORT``: bind and answer whoever sent the latest datagram
  (the peer is learned from the first packet).
- ``udpout:HOST:PORT``: send to a fixed address (e.g. a ground station listening on 14550) and
  read its replies on the same socket.

Port 0 binds a free port; :attr:`Listener.address` reports the real one. All sockets are
non-blocking and meant for a selector loop (:mod:`sitl.server`). A serial device (``pty``)
is :mod:`sitl.pty_link`'s.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import socket
from dataclasses import dataclass

__all__ = ["Connection", "EndpointSpec", "Listener", "new_link_id", "parse_endpoint"]

_KINDS = ("tcp", "udp", "udpin", "udpout")
_MAX_PENDING_BYTES = 4 * 1024 * 1024
_link_ids = itertools.count(1)


def new_link_id() -> int:
    """A link id no other link of this process has (sockets and pseudo-terminals alike)."""
    return next(_link_ids)


@dataclass(frozen=True, slots=True)
class EndpointSpec:
    """A parsed ``--listen`` address."""

    kind: str  #: "tcp", "udpin" or "udpout" ("udp" is read as "udpin")
    host: str
    port: int

    def url(self, port: int | None = None) -> str:
        """The address in pymavlink syntax, optionally with another port."""
        return f"{self.kind}:{self.host}:{self.port if port is None else port}"


def parse_endpoint(text: str) -> EndpointSpec:
    """Parse ``KIND:HOST:PORT``; ValueError names the accepted kinds."""
    parts = text.split(":")
    if len(parts) != 3 or parts[0] not in _KINDS:
        raise ValueError(
            f"listen address must be KIND:HOST:PORT with KIND one of {', '.join(_KINDS)}; "
            f"got {text!r}"
        )
    kind, host, port_text = parts
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"port must be an integer in {text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"port must be within 0..65535 in {text!r}")
    return EndpointSpec("udpin" if kind == "udp" else kind, host, port)


class Connection:
    """One peer we exchange packets with: an accepted TCP stream or a UDP endpoint."""

    def __init__(self, sock: socket.socket, spec: EndpointSpec, peer: tuple[str, int] | None,
                 *, datagram: bool) -> None:
        self.id = new_link_id()
        self.sock = sock
        self.spec = spec
        self.peer = peer
        self.datagram = datagram
        self.closed = False
        self._pending = bytearray()

    def fileno(self) -> int:
        return self.sock.fileno()

    @property
    def wants_write(self) -> bool:
        """True when bytes wait for the socket to become writable (TCP only)."""
        return bool(self._pending)

    def receive(self) -> bytes | None:
        """Whatever has arrived (b"" if nothing); ``None`` when the peer closed the stream."""
        try:
            if self.datagram:
                data, address = self.sock.recvfrom(65535)
                if self.spec.kind == "udpin":
                    self.peer = address  # answer whoever spoke last
                return data
            data = self.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except ConnectionError:
            return None if not self.datagram else b""
        if not data and not self.datagram:
            return None
        return data

    def send(self, data: bytes) -> None:
        """Send (or queue, for a stream that is not writable now)."""
        if self.closed:
            return
        if self.datagram:
            if self.peer is None:
                return  # udpin: no peer known yet
            with contextlib.suppress(OSError):  # a datagram link loses packets; fine
                self.sock.sendto(data, self.peer)
            return
        self._pending += data
        self.flush()

    def flush(self) -> None:
        """Write queued stream bytes as far as the socket takes them."""
        while self._pending and not self.closed:
            try:
                sent = self.sock.send(self._pending)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.close()
                return
            del self._pending[:sent]
        if len(self._pending) > _MAX_PENDING_BYTES:
            self.close()  # a peer that stopped reading

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            with contextlib.suppress(OSError):
                self.sock.close()


class Listener:
    """A bound endpoint: a TCP server socket, or a UDP socket with its single connection."""

    def __init__(self, spec: EndpointSpec) -> None:
        self.spec = spec
        self.connection: Connection | None = None
        if spec.kind == "tcp":
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((spec.host, spec.port))
            sock.listen(8)
            sock.setblocking(False)
            self.sock = sock
            self.address = sock.getsockname()[:2]
        else:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setblocking(False)
            if spec.kind == "udpin":
                sock.bind((spec.host, spec.port))
                peer = None
            else:
                sock.bind(("0.0.0.0" if spec.host not in ("127.0.0.1", "localhost")
                           else "127.0.0.1", 0))
                peer = (spec.host, spec.port)
            self.sock = sock
            self.address = sock.getsockname()[:2] if spec.kind == "udpin" else (
                spec.host, spec.port)
            self.connection = Connection(sock, spec, peer, datagram=True)

    @property
    def url(self) -> str:
        """Where a client connects (for udpout: where we send)."""
        return self.spec.url(int(self.address[1]))

    def fileno(self) -> int:
        return self.sock.fileno()

    def accept(self) -> Connection | None:
        """A newly connected TCP client, or None."""
        try:
            sock, address = self.sock.accept()
        except (BlockingIOError, InterruptedError):
            return None
        except OSError as error:
            if error.errno in (errno.EMFILE, errno.ENFILE):
                return None
            raise
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return Connection(sock, self.spec, address[:2], datagram=False)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()
