"""The simulated rover on a serial device: a pseudo-terminal pair standing for a telemetry radio.

``--listen pty`` (``SitlConfig(listen=["pty"])``) opens a pseudo-terminal pair: the simulator
holds the master side and a ground station opens the other, a device such as ``/dev/pts/3``,
as it would open ``/dev/ttyUSB0`` for a USB telemetry radio. The forms:

- ``pty``: paced at ``--baud`` (``FaultConfig.baud``) if given, else not paced;
- ``pty:57600``: paced at 57600 baud like a radio (5760 bytes/s each way), with the link's
  other faults (loss, latency ...) as configured;
- ``pty:57600:/tmp/radio``: also a symbolic link ``/tmp/radio`` to the device, kept pointing
  at it when the device is unplugged and plugged in again (as udev's ``/dev/serial/by-id``
  names): a ground station opening the link finds the device again under the same name.

The simulator keeps its own descriptor of the device open, so that its side never sees a
hang-up while no ground station has the device open (what the rover sends then is dropped once
the terminal's buffer is full, as nobody reads it, and the buffer is flushed when a ground
station opens the device). Like a SiK radio pair, the link inserts the
ground radio's ``RADIO_STATUS`` about once a second (:class:`RadioReports`), its ``txbuf``
the free share of the ground-to-vehicle direction's buffer.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, replace

from sitl.codec import Encoder, mavlink
from sitl.faults import FaultConfig, FaultyChannel
from sitl.transport import new_link_id

__all__ = ["PtyConnection", "PtyPort", "PtySpec", "RadioReports", "parse_pty"]

#: What SiK firmware sends its own messages as.
RADIO_SYSTEM_ID, RADIO_COMPONENT_ID = 51, 68
#: How often a SiK radio reports (its firmware: about once a second).
RADIO_STATUS_INTERVAL_S = 1.0


@dataclass(frozen=True, slots=True)
class PtySpec:
    """A parsed ``pty[:BAUD[:LINK]]``."""

    baud: int | None = None
    link: str | None = None


def parse_pty(text: str) -> PtySpec | None:
    """The pseudo-terminal ``text`` asks for; ``None`` when it is no ``pty`` form. ValueError
    for a bad baud rate."""
    if text != "pty" and not text.startswith("pty:"):
        return None
    _, _, rest = text.partition(":")
    baud_text, _, link = rest.partition(":")
    baud = None
    if baud_text:
        try:
            baud = int(baud_text)
        except ValueError:
            raise ValueError(f"pty baud rate must be a number of bits/s (pty:57600), got "
                             f"{text!r}") from None
        if baud <= 0:
            raise ValueError(f"pty baud rate must be positive, got {text!r}")
    return PtySpec(baud, link or None)


class PtyConnection:
    """The simulator's side of the device, with the interface of
    :class:`sitl.transport.Connection` (never closed by what the ground station does)."""

    datagram = False

    def __init__(self, master_fd: int, slave_fd: int) -> None:
        self.id = new_link_id()
        self._master = master_fd
        self._slave = slave_fd
        self.closed = False
        #: Bytes dropped because nobody read the device.
        self.dropped_bytes = 0

    def fileno(self) -> int:
        return self._master

    #: Never: what the terminal does not take at once is dropped (see :meth:`send`).
    wants_write = False

    def receive(self) -> bytes | None:
        """What the ground station wrote (b"" if nothing)."""
        if self.closed:
            return None
        try:
            return os.read(self._master, 65536)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            return b""  # EIO between a ground station's close and the next open

    def send(self, data: bytes) -> None:
        """Write ``data``; what the terminal does not take is dropped. Its buffer (some 17 KB
        on Linux) is full only when nobody reads the device, and a radio drops what it cannot
        pass on: queued here, it would reach the next ground station to open the device as
        seconds-old telemetry (the kernel's buffer is flushed when a port is opened, ours
        would not be)."""
        if self.closed:
            return
        try:
            written = os.write(self._master, data)
        except OSError:  # full (EAGAIN), or nothing there to take it
            written = 0
        self.dropped_bytes += len(data) - written

    def flush(self) -> None:
        """Nothing waits to be written (see :meth:`send`)."""

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            for fd in (self._master, self._slave):
                with contextlib.suppress(OSError):
                    os.close(fd)


class PtyPort:
    """One pseudo-terminal pair (with its symbolic link, if asked for): a listener with its one
    connection, as :class:`sitl.transport.Listener` is for UDP."""

    def __init__(self, spec: PtySpec, *, link: str | None = None) -> None:
        if os.name != "posix":
            raise OSError("a pty listen address needs a POSIX system (os.openpty)")
        import tty

        self.spec = spec if link is None else replace(spec, link=link)
        master, slave = os.openpty()
        try:
            tty.setraw(slave)  # no echo, no line editing, no signals: bytes pass as they are
            os.set_blocking(master, False)
            self.device = os.ttyname(slave)
            if self.spec.link:
                _point_link(self.spec.link, self.device)
        except OSError:
            os.close(master)
            os.close(slave)
            raise
        self.connection = PtyConnection(master, slave)

    @property
    def name(self) -> str:
        """What a ground station opens: the symbolic link, or the device."""
        return self.spec.link or self.device

    @property
    def url(self) -> str:
        """The ground station's connection string (``/dev/pts/3,57600``)."""
        return f"{self.name},{self.spec.baud}" if self.spec.baud else self.name

    def faults(self, configured: FaultConfig) -> FaultConfig:
        """The link's faults: the configured ones, paced at this device's baud rate."""
        return configured if self.spec.baud is None else replace(configured, baud=self.spec.baud)

    def close(self) -> None:
        """Close the pair: the device disappears, as a radio pulled out. The symbolic link
        goes too (a later pair under the same link name puts it back)."""
        self.connection.close()
        if self.spec.link and os.path.islink(self.spec.link):
            with contextlib.suppress(OSError):
                if os.readlink(self.spec.link) == self.device:
                    os.unlink(self.spec.link)


def _point_link(link: str, device: str) -> None:
    """Make ``link`` a symbolic link to ``device``, replacing what it was in one step."""
    temporary = f"{link}.{os.getpid()}.new"
    with contextlib.suppress(FileNotFoundError):
        os.unlink(temporary)
    os.symlink(device, temporary)
    os.replace(temporary, link)


class RadioReports:
    """The ground radio's ``RADIO_STATUS``, once a second (wall time), for one pty link.

    ``txbuf`` is the free share of the ground-to-vehicle buffer (``inbound``'s backlog against
    its ``buffer_s``); the signal falls with the configured loss (raw SiK units: noise about
    40, a close link about 180); ``rxerrors`` counts packets the link lost on the way in.
    """

    def __init__(self, faults: FaultConfig) -> None:
        self.faults = faults
        self.next_s = 0.0
        self._encoder = Encoder(RADIO_SYSTEM_ID, RADIO_COMPONENT_ID)

    def due(self, wall_s: float) -> bool:
        return wall_s >= self.next_s

    def report(self, inbound: FaultyChannel[object], wall_s: float) -> bytes:
        """The next report's bytes (and the next one scheduled)."""
        self.next_s = wall_s + RADIO_STATUS_INTERVAL_S
        free = 100
        if self.faults.baud is not None and self.faults.buffer_s > 0:
            used = inbound.backlog_s(wall_s) / self.faults.buffer_s
            free = max(0, min(100, round(100 * (1.0 - used))))
        noise, remnoise = 40, 42
        signal = round(140 * (1.0 - self.faults.loss))
        message = mavlink.MAVLink_radio_status_message(
            min(255, noise + signal), min(255, remnoise + signal - 5), free, noise, remnoise,
            inbound.dropped % 65536, 0)
        return self._encoder.encode(message)
