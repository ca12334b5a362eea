"""``--connect auto``: the serial port on which a vehicle answers.

:func:`open_auto` lists the serial ports (:mod:`rover_nfs.link.serial_ports`), most likely
vehicle link first (telemetry radios, then autopilot boards on USB, other USB serial devices,
built-in ports), opens each at the baud rate given (``auto,115200``; default 57600) and listens
up to :data:`PROBE_S` for a vehicle's heartbeat, as the link's discovery does. The first port
with one is the link; when none has, the error lists every port tried and what it did.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from rover_nfs.errors import LinkError
from rover_nfs.link import serial_ports
from rover_nfs.link.connection import DEFAULT_SERIAL_BAUD, MavConnection, open_connection
from rover_nfs.link.discovery import VehicleDiscovery
from rover_nfs.link.loop import SYSTEM_CLOCK, Clock, drive
from rover_nfs.link.signing import SigningKey
from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

__all__ = ["AUTO", "PROBE_S", "auto_baud", "is_auto", "open_auto", "probe_port"]

AUTO = "auto"
#: How long each port is listened to: a vehicle sends a heartbeat a second, so three chances
#: on a lossy radio.
PROBE_S = 3.0


def is_auto(url: str) -> bool:
    """``url`` asks for the serial port a vehicle answers on (``auto`` or ``auto,BAUD``)."""
    return url == AUTO or url.startswith(f"{AUTO},")


def auto_baud(url: str) -> int:
    """The baud rate of ``auto,BAUD`` (57600 for plain ``auto``)."""
    _, _, text = url.partition(",")
    try:
        baud = int(text) if text else DEFAULT_SERIAL_BAUD
    except ValueError:
        baud = 0
    if baud <= 0:
        raise LinkError(f"bad connection string {url!r}: expected auto or auto,BAUD "
                        "(e.g. auto,115200)")
    return baud


def open_auto(url: str, *, target_system: int | None = None, timeout_s: float = PROBE_S,
              signing_key: SigningKey | None = None, clock: Clock = SYSTEM_CLOCK,
              notice: Callable[[str], None] | None = None,
              ports: Sequence[serial_ports.SerialPort] | None = None,
              source_system: int = DEFAULT_SOURCE_SYSTEM,
              source_component: int = DEFAULT_SOURCE_COMPONENT) -> MavConnection:
    """The connection to the first serial port (of ``ports``; default: this computer's) on
    which a vehicle (``target_system``, if given) sends a heartbeat within
    ``min(timeout_s, PROBE_S)``. Its heartbeat is left to read, so that finding the vehicle
    on it takes no longer. :class:`LinkError` listing what was tried when none answers."""
    baud = auto_baud(url)
    candidates = serial_ports.probe_order(serial_ports.list_ports() if ports is None else ports)
    if not candidates:
        raise LinkError("--connect auto: no serial ports found (is the radio or the board "
                        "plugged in? 'rover-nfs ports' lists the serial ports)")
    wait_s = min(timeout_s, PROBE_S)
    tried = []
    for port in candidates:
        connection, outcome = probe_port(f"{port.device},{baud}", target_system=target_system,
                                         wait_s=wait_s, signing_key=signing_key, clock=clock,
                                         notice=notice, source=(source_system, source_component))
        if connection is not None:
            return connection
        tried.append(f"{port.describe()}: {outcome}")
    raise LinkError(f"--connect auto: no vehicle answered on any serial port at {baud} baud "
                    f"({len(tried)} tried): {'; '.join(tried)}")


def probe_port(url: str, *, target_system: int | None = None, wait_s: float = PROBE_S,
               signing_key: SigningKey | None = None, clock: Clock = SYSTEM_CLOCK,
               notice: Callable[[str], None] | None = None,
               source: tuple[int, int] = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT),
               ) -> tuple[MavConnection | None, str]:
    """Listen on serial ``url`` for up to ``wait_s``: the open connection and who answered
    (``VehicleInfo.describe()``), or ``None`` and what happened instead."""
    try:
        connection = open_connection(url, signing_key=signing_key, clock=clock, notice=notice,
                                     source_system=source[0], source_component=source[1])
    except LinkError as error:
        return None, str(error)
    heartbeats: list[Message] = []
    search = VehicleDiscovery(url, target_system=target_system, timeout_s=wait_s,
                              now_s=clock())
    try:
        interrupted = drive(connection, search, clock=clock,
                            on_message=lambda message, _now_s: heartbeats.append(message)
                            if message.get_type() == "HEARTBEAT" else None)
    except LinkError as error:
        connection.close()
        return None, str(error)
    except BaseException:
        connection.close()
        raise
    if interrupted:  # Ctrl-C while listening: the search is over, and so is the command
        connection.close()
        raise interrupted if isinstance(interrupted, BaseException) else KeyboardInterrupt
    if search.found is None:
        connection.close()
        return None, str(search.error)
    connection.unread(heartbeats[-1])
    return connection, search.found.describe()
