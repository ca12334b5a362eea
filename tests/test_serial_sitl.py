"""The simulated rover on a serial device: ``--listen pty[:BAUD[:LINK]]`` makes a
pseudo-terminal, says where to connect, paces it like a radio, inserts the ground radio's
RADIO_STATUS, and unplugs and replugs it (with its symbolic link) on request."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest
import serial
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl import SimulatedRover, SitlConfig
from sitl.cli import build_parser, main, run
from sitl.pty_link import PtySpec, parse_pty

pytestmark = pytest.mark.skipif(os.name != "posix", reason="pseudo-terminals are POSIX")


def test_pty_listen_forms() -> None:
    assert parse_pty("pty") == PtySpec()
    assert parse_pty("pty:57600") == PtySpec(57600)
    assert parse_pty("pty:115200:/tmp/radio") == PtySpec(115200, "/tmp/radio")
    assert parse_pty("pty::/tmp/radio") == PtySpec(None, "/tmp/radio")
    assert parse_pty("tcp:127.0.0.1:5760") is None
    with pytest.raises(ValueError, match="pty baud rate must be a number"):
        parse_pty("pty:fast")
    with pytest.raises(ValueError, match="must be positive"):
        SitlConfig(listen=["pty:0"])


def test_a_bad_pty_option_is_a_usage_error(capsys) -> None:
    assert main(["--listen", "pty:fast"]) == 2
    assert "pty baud rate must be a number of bits/s" in capsys.readouterr().err


def test_python_m_sitl_says_which_device_to_connect_to(tmp_path: Path, capsys) -> None:
    link = tmp_path / "radio"
    args = build_parser().parse_args(["--listen", f"pty:57600:{link}", "--listen", "pty",
                                      "--baud", "115200"])
    stop = threading.Event()
    threading.Timer(0.5, stop.set).start()
    assert run(args, stop_event=stop) == 0
    err = capsys.readouterr().err
    assert (f"sitl: serving MAVLink on the serial device {link}, paced at 57600 baud: "
            f"connect with --connect {link},57600") in err
    assert ", paced at 115200 baud: connect with --connect /dev/" in err  # --baud paces it
    assert not link.exists()  # the symbolic link goes with the device


def _read_for(port: serial.Serial, seconds: float) -> bytes:
    data = bytearray()
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        data += port.read(4096)
        time.sleep(0.01)
    return bytes(data)


def test_the_pty_is_paced_at_its_baud_rate_and_carries_the_radios_reports() -> None:
    # At 40x the rover's telemetry is several times what 9600 baud (960 bytes/s) carries.
    config = SitlConfig(listen=["pty:9600"], speedup=40.0, ekf_delay_s=0.5, boot_s=0.2)
    with SimulatedRover(config) as rover:
        port = serial.Serial(rover.serial_devices[0], 9600, timeout=0)
        try:
            _read_for(port, 0.5)  # what queued before we looked
            data = _read_for(port, 2.0)
        finally:
            port.close()
    rate_bytes_s = len(data) / 2.0
    # The radio's own reports (20 bytes a second) come on top of the paced 960 bytes/s.
    assert 0.8 * 960 <= rate_bytes_s <= 960 + 60, rate_bytes_s
    codec = mavlink2.MAVLink(None)
    codec.robust_parsing = True
    messages = [m for m in codec.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]
    radio = [m for m in messages if m.get_type() == "RADIO_STATUS"]
    assert 1 <= len(radio) <= 3
    assert (radio[0].get_srcSystem(), radio[0].get_srcComponent()) == (51, 68)  # SiK's ids
    assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 for m in messages)


def test_unplug_takes_the_device_away_and_replug_brings_it_back(tmp_path: Path) -> None:
    link = tmp_path / "ttyUSB0"
    with SimulatedRover(SitlConfig(listen=[f"pty:57600:{link}"], speedup=5.0)) as rover:
        device = os.path.realpath(link)
        assert device.startswith("/dev/") and rover.serial_devices == [str(link)]
        port = serial.Serial(str(link), 57600, timeout=0)
        rover.unplug()
        assert not link.exists() and not os.path.exists(device)
        with pytest.raises(serial.SerialException):
            for _ in range(5):  # the ground side's reads fail: the device disconnected
                port.read(100)
                time.sleep(0.05)
        port.close()
        assert rover.replug() == f"{link},57600" and link.is_symlink()
        renamed = tmp_path / "ttyUSB1"
        assert rover.replug(link=str(renamed)) == f"{renamed},57600"
        assert rover.serial_devices == [str(renamed)] and not link.exists()
        with serial.Serial(str(renamed), 57600, timeout=0) as again:
            assert b"\xfd" in _read_for(again, 1.0)  # MAVLink 2 from the rover again
        with pytest.raises(ValueError, match="no serial device 1"):
            rover.unplug(1)
