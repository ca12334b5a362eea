"""The ground side of a serial link, over real pseudo-terminals: the simulated rover on a pty
paced like a 57600-baud radio, a device that sends noise (a wrong baud rate), one held by
another program, one unplugged and plugged in again (under its name, or another), and the
radio's RADIO_STATUS with the pacing it drives."""

from __future__ import annotations

import contextlib
import errno
import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from serial_fixtures import FakePorts, noisy_pty

from rover_nfs.errors import LinkError
from rover_nfs.link import connect, open_connection
from rover_nfs.link.connection import SERIAL_REOPEN_INTERVAL_S, SerialConnection
from rover_nfs.link.radio import RadioPacing, RadioStatus
from sitl import SimulatedRover, SitlConfig

pytestmark = pytest.mark.skipif(os.name != "posix", reason="pseudo-terminals are POSIX")


@pytest.fixture
def pty_rover(tmp_path: Path) -> Iterator[SimulatedRover]:
    """A simulated rover on a pty at 57600 baud, reached through a symbolic link it keeps."""
    rover = SimulatedRover(SitlConfig(listen=[f"pty:57600:{tmp_path / 'radio'}"], speedup=5.0,
                                      ekf_delay_s=0.5, boot_s=0.2, storage_ready_s=0.0))
    rover.start()
    try:
        yield rover
    finally:
        rover.stop()


@contextlib.contextmanager
def _serial_link(rover: SimulatedRover, notes: list[str]) -> Iterator[SerialConnection]:
    """The vehicle link to ``rover``'s pty, its notices into ``notes``."""
    with connect(rover.endpoints[0], timeout_s=5, notice=notes.append) as link:
        assert isinstance(link.connection, SerialConnection)
        yield link.connection


def _listen(connection: SerialConnection, seconds: float, until=lambda: False) -> list:
    """What arrives within ``seconds`` (or until ``until()``), with the link's clock."""
    got = []
    deadline = connection.clock() + seconds
    while connection.clock() < deadline and not until():
        message = connection.receive(min(deadline, connection.clock() + 0.1))
        if message is not None:
            got.append(message)
    return got


def test_the_rover_on_a_paced_pty_is_found_and_its_radio_reports_are_read(
        pty_rover: SimulatedRover) -> None:
    notes: list[str] = []
    assert pty_rover.endpoints[0].endswith("radio,57600")
    with connect(pty_rover.endpoints[0], timeout_s=5, notice=notes.append) as link:
        connection = link.connection
        assert isinstance(connection, SerialConnection) and connection.baud == 57600
        assert link.vehicle.is_ardupilot
        _listen(connection, 3.0, until=lambda: connection.radio is not None)
        radio = connection.radio
    assert radio is not None and radio.txbuf >= 90 and radio.rssi > radio.noise
    assert [n for n in notes if n.startswith("radio: RSSI")] == [f"radio: {radio.describe()}"]


def test_a_device_sending_noise_says_the_baud_rate_may_be_wrong() -> None:
    with noisy_pty() as device:
        started = time.monotonic()
        with pytest.raises(LinkError) as caught:
            connect(f"{device},57600", timeout_s=5)
        took_s = time.monotonic() - started
    text = str(caught.value)
    assert "not one valid MAVLink packet" in text
    assert "baud rate (57600) may be wrong" in text and "115200" in text and "921600" in text
    assert "text" not in text  # random bytes: no guess that it is a GPS
    assert took_s < 2.0  # told from the bytes, not after the heartbeat's timeout


def test_a_device_sending_text_is_said_to_be_no_mavlink_device() -> None:
    nmea = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"
    with noisy_pty(nmea) as device, pytest.raises(LinkError) as caught:
        connect(f"{device},57600", timeout_s=5)
    assert "it sends text (a GPS or a console?)" in str(caught.value)
    assert "$GPGGA" in str(caught.value)


def test_a_device_held_by_another_program_is_refused_with_who_holds_it(
        pty_rover: SimulatedRover) -> None:
    device = pty_rover.serial_devices[0]
    holder = serial.Serial(device, 57600, timeout=0, exclusive=True)
    try:
        with pytest.raises(LinkError) as caught:
            open_connection(f"{device},57600")
    finally:
        holder.close()
    text = str(caught.value)
    assert "held by another program" in text and f"(pid {os.getpid()})" in text
    open_connection(f"{device},57600").close()  # free again once the other one let go


def test_permission_denied_says_how_to_join_the_dialout_group(monkeypatch) -> None:
    def refuse(self) -> None:
        raise serial.SerialException(errno.EACCES, f"could not open port {self.port}: "
                                                   "[Errno 13] Permission denied")

    monkeypatch.setattr(serial.Serial, "open", refuse)
    with pytest.raises(LinkError) as caught:
        open_connection("/dev/null,57600")  # exists, so it is the permission that fails
    assert "permission denied: add the user to the dialout group: sudo usermod -aG dialout " \
           "$USER, then log in again" in str(caught.value)


def test_no_such_device_points_at_the_port_listing() -> None:
    with pytest.raises(LinkError) as caught:
        open_connection("/dev/ttyUSB97,57600")
    assert "no such serial device '/dev/ttyUSB97'" in str(caught.value)
    assert "rover-nfs ports" in str(caught.value)


def test_unplugged_and_back_under_its_name_the_link_reopens_it(
        pty_rover: SimulatedRover) -> None:
    notes: list[str] = []
    with _serial_link(pty_rover, notes) as connection:
        pty_rover.unplug()
        assert not os.path.exists(pty_rover.serial_devices[0])  # gone, as a pulled radio
        _listen(connection, 1.0, until=lambda: connection.lost)
        assert connection.lost
        connection.send(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))  # dropped
        _listen(connection, 0.6)  # nothing there to reopen
        assert connection.lost and len(connection.outages) == 1
        pty_rover.replug()
        replugged_s = connection.clock()
        _listen(connection, 2.0, until=lambda: not connection.lost)
        outage = connection.outages[0]
        assert outage.back_s is not None
        assert outage.back_s - replugged_s <= SERIAL_REOPEN_INTERVAL_S + 0.2
        heard = _listen(connection, 1.5)
    assert any(m.get_type() == "HEARTBEAT" for m in heard)
    assert any(n.startswith("link lost: ") and "unplugged?" in n for n in notes)
    assert any(n.startswith("link back: ") for n in notes)


def test_unplugged_and_back_under_another_name_it_is_found_by_its_usb_identity(
        pty_rover: SimulatedRover, tmp_path: Path, monkeypatch) -> None:
    # As /dev/ttyUSB0 back as /dev/ttyUSB1: the listing knows the radio by its serial number.
    ports = FakePorts(monkeypatch)
    first = pty_rover.serial_devices[0]
    ports.ports = [ports.radio(first), ports.radio("/dev/ttyS9", serial_number="OTHER")]
    notes: list[str] = []
    with _serial_link(pty_rover, notes) as connection:
        pty_rover.unplug()
        ports.ports = []
        _listen(connection, 1.0, until=lambda: connection.lost)
        renamed = str(tmp_path / "radio-1")
        pty_rover.replug(link=renamed)
        ports.ports = [ports.radio(renamed), ports.radio("/dev/ttyS9", serial_number="OTHER")]
        _listen(connection, 2.0, until=lambda: not connection.lost)
        assert connection.device == renamed and connection.outages[0].device == renamed
        heard = _listen(connection, 1.0)
    assert any(m.get_type() == "HEARTBEAT" for m in heard)
    assert any(f"(back as {renamed})" in n for n in notes)


def test_a_full_radio_buffer_slows_our_sends_as_ardupilot_slows_its_streams(
        pty_rover: SimulatedRover) -> None:
    notes: list[str] = []
    with _serial_link(pty_rover, notes) as connection:
        # Three seconds of traffic at once (5760 bytes/s): the radio's 2 s buffer fills.
        filler = mavlink2.MAVLink_statustext_message(6, b"x" * 50)
        for _ in range(300):
            connection.send(filler)
        _listen(connection, 2.5, until=lambda: connection.pacing.slowed)
        assert connection.pacing.slowed and connection.radio is not None
        assert connection.radio.txbuf < 50
        gap_s = connection.pacing.slowdown_s
        started = time.monotonic()
        connection.send(filler)
        connection.send(filler)
        assert time.monotonic() - started >= gap_s * 0.9
    assert any("transmit buffer is" in n and "sending slower" in n for n in notes)


def _status(txbuf: int) -> RadioStatus:
    return RadioStatus(180, 175, 40, 42, txbuf, 0, 0)


def test_radio_pacing_follows_ardupilots_adaptive_flow_control() -> None:
    pacing = RadioPacing()
    pacing.report(_status(60))
    assert pacing.slowdown_s == 0 and not pacing.slowed
    pacing.report(_status(40))
    assert pacing.slowdown_s == pytest.approx(0.020)
    pacing.report(_status(10))
    assert pacing.slowdown_s == pytest.approx(0.080)
    for _ in range(100):
        pacing.report(_status(0))
    assert pacing.slowdown_s == pytest.approx(2.0, abs=0.061)  # the ceiling
    pacing.report(_status(99))
    assert pacing.slowdown_s == pytest.approx(2.0 - 0.04, abs=0.061)
    for _ in range(200):
        pacing.report(_status(99))
    assert pacing.slowdown_s == 0  # 40 ms steps down to 0.2 s, then 20 ms steps to nothing
    assert "weak signal" in RadioStatus(50, 175, 45, 42, 90, 3, 0).describe()
