"""Helpers for tests over real pseudo-terminals: a device that sends only noise (a radio at the
wrong baud rate), and a fake port listing for USB identities a pseudo-terminal does not have."""

from __future__ import annotations

import contextlib
import os
import random
import threading
from collections.abc import Iterator

import pytest

from rover_nfs.link import serial_ports
from rover_nfs.link.serial_ports import SerialPort


@contextlib.contextmanager
def noisy_pty(chunk: bytes | None = None, *, rate_bytes_s: float = 5760.0,
              seed: int = 1) -> Iterator[str]:
    """A pseudo-terminal whose other end sends ``chunk`` again and again (default: random
    bytes without a MAVLink start marker), about ``rate_bytes_s``: what a ground station reads
    from a radio set to another baud rate. Yields the device's name."""
    import tty  # POSIX only, as pseudo-terminals are

    master, slave = os.openpty()
    tty.setraw(slave)
    rng = random.Random(seed)
    stop = threading.Event()

    def pour() -> None:
        while not stop.is_set():
            data = chunk if chunk is not None else bytes(
                b for b in rng.randbytes(64) if b not in (0xFD, 0xFE))
            with contextlib.suppress(OSError):
                os.write(master, data)
            stop.wait(len(data) / rate_bytes_s)

    thread = threading.Thread(target=pour, daemon=True)
    thread.start()
    try:
        yield os.ttyname(slave)
    finally:
        stop.set()
        thread.join(timeout=2)
        os.close(master)
        os.close(slave)


class FakePorts:
    """Stands in for :func:`serial_ports.list_ports` (a pseudo-terminal has no USB identity):
    ``ports`` is what it lists, changed by the test as devices come and go."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.ports: list[SerialPort] = []
        monkeypatch.setattr(serial_ports, "list_ports", lambda: list(self.ports))

    def radio(self, device: str, *, serial_number: str = "D30ABC12") -> SerialPort:
        """A SiK radio (FTDI FT231X bridge) on ``device``."""
        return SerialPort(device, "FT231X USB UART", 0x0403, 0x6015, serial_number, "FTDI",
                          "FT231X USB UART")
