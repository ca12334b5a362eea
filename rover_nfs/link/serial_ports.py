"""The serial ports of this computer, what each one is, and which one a returning device is.

:func:`list_ports` reads pyserial's port listing (``serial.tools.list_ports``); the rest is pure:
:func:`classify` tells a SiK telemetry radio, an ArduPilot board on USB, a plain USB serial
adapter and a built-in port apart from the USB vendor and product ids and the descriptions,
:func:`probe_order` puts the likely vehicle links first (for ``--connect auto``), and
:func:`find_replacement` finds a device that came back under another name (``/dev/ttyUSB0``
unplugged, back as ``/dev/ttyUSB1``) by its USB identity: serial number, else vendor, product
and description when only one port matches.

The ids and names are those pymavlink's ``mavutil.auto_detect_serial`` and MAVProxy's
``preferred_ports`` look for (``*FTDI*``, ``*3D*``, ``*Ardu*``, ``*PX4*``, ``*FMU*``,
``*CubePilot*``, ``*Hex_*``, ``*Holybro_*``, ``*mRo*`` …) plus the USB ids those devices carry:
ArduPilot's own 1209:5740/5741, CubePilot's 2dae, 3D Robotics' 26ac, and the FTDI (0403:6015,
0403:6001) and Silicon Labs CP210x (10c4:ea60) bridges of SiK radios.
"""

from __future__ import annotations

import enum
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

__all__ = [
    "PortKind",
    "SerialPort",
    "classify",
    "find_port",
    "find_replacement",
    "list_ports",
    "probe_order",
]


class PortKind(enum.Enum):
    """What a serial port most likely is, most likely vehicle link first."""

    RADIO = "SiK telemetry radio"
    BOARD = "ArduPilot board (USB)"
    ADAPTER = "USB serial adapter"
    USB = "USB serial device"
    BUILT_IN = "serial port"


#: USB vendor ids of autopilot boards: ArduPilot's pid.codes vendor (with products 5740 and
#: 5741 below), CubePilot/Hex, 3D Robotics (PX4 FMU boards; its radios use FTDI bridges),
#: Holybro.
_BOARD_VENDORS = frozenset({0x2DAE, 0x26AC, 0x3162})
_BOARD_IDS = frozenset({(0x1209, 0x5740), (0x1209, 0x5741)})
_BOARD_WORDS = ("ardupilot", "cubepilot", "px4", "fmu", "pixhawk", "holybro", "mro", "hex_",
                "cube")
#: The USB bridges SiK radios carry (3DR/Holybro radio v2 and RFD900: FTDI FT231X or FT232R;
#: Holybro SiK v3: CP210x), and the words their descriptions use.
_RADIO_IDS = frozenset({(0x0403, 0x6015), (0x0403, 0x6001), (0x10C4, 0xEA60)})
_RADIO_WORDS = ("sik", "3dr", "rfd", "radio", "telemetry")
#: Other common USB serial bridges (CH340, Prolific PL2303, FTDI FT2232/FT4232).
_ADAPTER_IDS = frozenset({(0x1A86, 0x7523), (0x067B, 0x2303), (0x0403, 0x6010),
                          (0x0403, 0x6011)})
_ADAPTER_WORDS = ("ftdi", "cp210", "uart", "usb-serial", "usb serial", "ch340")


@dataclass(frozen=True, slots=True)
class SerialPort:
    """One serial port as pyserial lists it (USB fields ``None`` for a built-in port)."""

    device: str
    description: str = ""
    vid: int | None = None
    pid: int | None = None
    serial_number: str | None = None
    manufacturer: str | None = None
    product: str | None = None

    @property
    def usb_id(self) -> str | None:
        """``"0403:6015"``, or ``None`` for a port without USB ids."""
        if self.vid is None or self.pid is None:
            return None
        return f"{self.vid:04x}:{self.pid:04x}"

    @property
    def kind(self) -> PortKind:
        return classify(self)

    def describe(self) -> str:
        """``/dev/ttyUSB0 (SiK telemetry radio, 0403:6015 FTDI FT231X USB UART)``."""
        words = [self.kind.value]
        if self.usb_id is not None:
            words.append(self.usb_id)
        label = " ".join(dict.fromkeys(w for w in (self.manufacturer, self.description or
                                                  self.product) if w and w != "n/a"))
        return f"{self.device} ({', '.join(words)}{' ' + label if label else ''})"


def classify(port: SerialPort) -> PortKind:
    """What ``port`` most likely is, from its USB ids and descriptions."""
    text = " ".join(w for w in (port.description, port.manufacturer, port.product) if w).lower()
    ids = (port.vid, port.pid)
    if ids in _BOARD_IDS or port.vid in _BOARD_VENDORS or any(w in text for w in _BOARD_WORDS):
        return PortKind.BOARD
    if any(w in text for w in _RADIO_WORDS) or ids in _RADIO_IDS:
        return PortKind.RADIO
    if ids in _ADAPTER_IDS or any(w in text for w in _ADAPTER_WORDS):
        return PortKind.ADAPTER
    return PortKind.USB if port.vid is not None else PortKind.BUILT_IN


def probe_order(ports: Iterable[SerialPort]) -> list[SerialPort]:
    """``ports`` most likely vehicle link first: radios, boards, adapters, other USB devices,
    built-in ports; by device name within a kind."""
    rank = {kind: i for i, kind in enumerate(PortKind)}
    return sorted(ports, key=lambda p: (rank[p.kind], p.device))


def list_ports() -> list[SerialPort]:
    """This computer's serial ports (pyserial's listing), by device name."""
    from serial.tools import list_ports as pyserial_ports

    found = []
    for info in pyserial_ports.comports():
        found.append(SerialPort(
            device=str(info.device), description=_text(info.description) or "",
            vid=info.vid, pid=info.pid, serial_number=_text(info.serial_number),
            manufacturer=_text(info.manufacturer), product=_text(info.product)))
    return sorted(found, key=lambda p: p.device)


def _text(value: object) -> str | None:
    return None if value in (None, "", "n/a") else str(value)


def find_port(device: str, ports: Sequence[SerialPort]) -> SerialPort | None:
    """The listed port that is ``device`` (also through a symbolic link such as
    ``/dev/serial/by-id/...``), or ``None``."""
    real = os.path.realpath(device)
    for port in ports:
        if port.device == device or os.path.realpath(port.device) == real:
            return port
    return None


def find_replacement(gone: SerialPort, ports: Sequence[SerialPort]) -> SerialPort | None:
    """The port that is ``gone`` back under another name: the one with its USB serial number,
    or, when it has none, the only one with its vendor, product and description. ``None``
    when there is no such port, or more than one could be it (two identical radios)."""
    if gone.vid is None:
        return None  # a built-in port or a pseudo-terminal: only its own name will do
    same_usb = [p for p in ports if (p.vid, p.pid) == (gone.vid, gone.pid)]
    if gone.serial_number is not None:
        matches = [p for p in same_usb if p.serial_number == gone.serial_number]
    else:
        matches = [p for p in same_usb if p.description == gone.description]
    return matches[0] if len(matches) == 1 else None


def holders(device: str) -> list[str]:
    """The programs that have ``device`` open, as ``"mavproxy.py (pid 1234)"`` (Linux: read
    from ``/proc``; elsewhere, or without the right to look, an empty list)."""
    real = os.path.realpath(device)
    found = []
    try:
        pids = [name for name in os.listdir("/proc") if name.isdigit()]
    except OSError:
        return []
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            if not any(os.readlink(f"/proc/{pid}/fd/{fd}") == real for fd in fds):
                continue
            with open(f"/proc/{pid}/comm", encoding="utf-8") as comm:
                found.append(f"{comm.read().strip()} (pid {pid})")
        except OSError:
            continue  # gone meanwhile, or not ours to read
    return found
