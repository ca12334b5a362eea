"""A serial link (a telemetry radio, or an autopilot on USB): :class:`SerialConnection`.

A :class:`~rover_nfs.link.mav_connection.MavConnection` over a pyserial port opened
exclusively, with what radios do: a device unplugged and back is reopened (under another name
too, for a USB device with the same identity), bytes that never make a MAVLink packet say
the baud rate may be wrong, and the radio's ``RADIO_STATUS`` is read and paces our sends.
:func:`~rover_nfs.link.connection.open_connection` opens one for a device's connection string.
"""

from __future__ import annotations

import contextlib
import errno
import itertools
import math
import os
import select
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import LinkError
from rover_nfs.link import serial_ports
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock
from rover_nfs.link.mav_connection import (
    READ_CHUNK_BYTES,
    WRITE_TIMEOUT_S,
    MavConnection,
    describe_os_error,
)
from rover_nfs.link.radio import RADIO_SYSTEM_ID, RadioPacing, RadioStatus
from rover_nfs.link.signing import SigningKey
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

__all__ = ["COMMON_BAUDS", "NOISE_BYTES", "SERIAL_REOPEN_INTERVAL_S", "Outage",
           "SerialConnection", "open_serial"]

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
        self.lost = "it disconnected" if gone else describe_os_error(error)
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

    port = serial.Serial(None, baud, timeout=0, write_timeout=WRITE_TIMEOUT_S,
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
        data = port.recv(READ_CHUNK_BYTES)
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


def open_serial(url: str, device: str, baud: int, *, signing_key: SigningKey | None = None,
                clock: Clock = SYSTEM_CLOCK, notice: Callable[[str], None] | None = None,
                source: tuple[int, int] = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)
                ) -> SerialConnection:
    """Open ``device`` at ``baud`` (``url``: the connection string, for messages);
    :class:`LinkError` saying what to do if it fails."""
    return SerialConnection(_SerialPort.open(url, device, baud), url, signing_key=signing_key,
                            clock=clock, notice=notice, source=source)
