"""The serial port listing: what each port is, the order ``--connect auto`` tries them in, a
device found again under another name, ``rover-nfs ports``, and ``--connect auto`` choosing the
port a vehicle answers on (over real pseudo-terminals, with a listing the test controls)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from serial_fixtures import FakePorts, noisy_pty

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import LinkError
from rover_nfs.link import connect
from rover_nfs.link.serial_ports import (
    PortKind,
    SerialPort,
    classify,
    find_port,
    find_replacement,
    list_ports,
    probe_order,
)
from sitl import SimulatedRover, SitlConfig

SIK = SerialPort("/dev/ttyUSB0", "FT231X USB UART", 0x0403, 0x6015, "D30ABC12", "FTDI")
HOLYBRO_SIK = SerialPort("/dev/ttyUSB1", "CP2102 USB to UART Bridge Controller", 0x10C4, 0xEA60,
                         "0001", "Silicon Labs")
CUBE = SerialPort("/dev/ttyACM0", "CubeOrange", 0x2DAE, 0x1016, "3A0029", "CubePilot")
ARDUPILOT = SerialPort("/dev/ttyACM1", "MatekH743", 0x1209, 0x5741, None, "ArduPilot")
PX4_FMU = SerialPort("/dev/ttyACM2", "PX4 FMU v2.x", 0x26AC, 0x0011, "0", "3D Robotics")
CH340 = SerialPort("/dev/ttyUSB2", "USB Serial", 0x1A86, 0x7523)
BUILT_IN = SerialPort("/dev/ttyS0", "ttyS0")


@pytest.mark.parametrize(("port", "kind"), [
    (SIK, PortKind.RADIO), (HOLYBRO_SIK, PortKind.RADIO),
    (SerialPort("/dev/ttyUSB3", "RFD900x", 0x0403, 0x6001), PortKind.RADIO),
    (CUBE, PortKind.BOARD), (ARDUPILOT, PortKind.BOARD), (PX4_FMU, PortKind.BOARD),
    (CH340, PortKind.ADAPTER),
    (SerialPort("/dev/ttyACM5", "Some Modem", 0x1234, 0x5678), PortKind.USB),
    (BUILT_IN, PortKind.BUILT_IN),
])
def test_ports_are_told_apart_by_usb_ids_and_descriptions(port: SerialPort,
                                                          kind: PortKind) -> None:
    assert classify(port) is kind


def test_auto_tries_radios_then_boards_then_the_rest() -> None:
    order = probe_order([BUILT_IN, CH340, CUBE, HOLYBRO_SIK, ARDUPILOT, SIK])
    assert [p.device for p in order] == ["/dev/ttyUSB0", "/dev/ttyUSB1", "/dev/ttyACM0",
                                         "/dev/ttyACM1", "/dev/ttyUSB2", "/dev/ttyS0"]
    assert SIK.describe() == "/dev/ttyUSB0 (SiK telemetry radio, 0403:6015 FTDI FT231X USB UART)"


def test_a_device_back_under_another_name_is_found_by_serial_number_or_description() -> None:
    back = SerialPort("/dev/ttyUSB4", SIK.description, SIK.vid, SIK.pid, SIK.serial_number)
    twin = SerialPort("/dev/ttyUSB5", SIK.description, SIK.vid, SIK.pid, "OTHER")
    assert find_replacement(SIK, [CH340, twin, back]) == back
    assert find_replacement(SIK, [CH340, twin]) is None  # another radio of the same make
    unnumbered = SerialPort("/dev/ttyACM1", "MatekH743", 0x1209, 0x5741)
    assert find_replacement(ARDUPILOT, [CUBE, unnumbered]) == unnumbered
    # Two identical boards without serial numbers: no guessing which one it is.
    assert find_replacement(ARDUPILOT, [unnumbered, SerialPort("/dev/ttyACM3", "MatekH743",
                                                               0x1209, 0x5741)]) is None
    assert find_replacement(BUILT_IN, [BUILT_IN]) is None  # no USB identity: its name only


def test_a_port_is_found_through_a_symbolic_link(tmp_path: Path) -> None:
    target = tmp_path / "ttyUSB0"
    target.touch()
    by_id = tmp_path / "usb-FTDI_FT231X_USB_UART_D30ABC12-if00-port0"
    by_id.symlink_to(target)
    port = SerialPort(str(target), "FT231X USB UART", 0x0403, 0x6015)
    assert find_port(str(by_id), [CH340, port]) == port
    assert find_port(str(tmp_path / "nothing"), [CH340, port]) is None


def test_the_listing_reads_pyserials_ports() -> None:
    ports = list_ports()  # whatever this machine has: well-formed, in name order
    assert [p.device for p in ports] == sorted(p.device for p in ports)
    assert all(isinstance(p.kind, PortKind) for p in ports)


def test_rover_nfs_ports_lists_each_port_with_what_it_is(monkeypatch, capsys) -> None:
    fake = FakePorts(monkeypatch)
    fake.ports = [BUILT_IN, CUBE, SIK]
    assert main(["ports"]) == ExitCode.OK
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:5] == ["/dev/ttyUSB0", "SiK", "telemetry", "radio", "0403:6015"]
    assert "(serial number D30ABC12)" in lines[0]
    assert lines[1].startswith("/dev/ttyACM0") and "ArduPilot board (USB)" in lines[1]
    assert "2dae:1016" in lines[1] and "CubePilot CubeOrange" in lines[1]
    assert lines[2].startswith("/dev/ttyS0") and "serial port" in lines[2]


def test_rover_nfs_ports_with_nothing_plugged_in_says_so(monkeypatch, capsys) -> None:
    FakePorts(monkeypatch)
    assert main(["ports"]) == ExitCode.LINK_ERROR
    assert "no serial ports found" in capsys.readouterr().out


@pytest.mark.skipif(os.name != "posix", reason="pseudo-terminals are POSIX")
def test_connect_auto_takes_the_port_a_vehicle_answers_on(monkeypatch, capsys) -> None:
    fake = FakePorts(monkeypatch)
    rover = SimulatedRover(SitlConfig(listen=["pty:57600"], speedup=5.0, ekf_delay_s=0.5,
                                      boot_s=0.2))
    with rover, noisy_pty() as noise:
        device = rover.serial_devices[0]
        # The noisy radio is tried first (a radio ranks before a board), then a port that is
        # not there, then the rover's.
        fake.ports = [fake.radio(noise),
                      SerialPort("/dev/ttyACM97", "CubeOrange", 0x2DAE, 0x1016),
                      SerialPort(device, "MatekH743", 0x1209, 0x5741)]
        with connect("auto", timeout_s=2) as link:
            assert link.url == f"{device},57600" and link.vehicle.is_ardupilot
        assert main(["ports", "--probe", "--timeout", "1"]) == ExitCode.OK
    out = capsys.readouterr().out
    assert "no vehicle at 57600 baud: " in out and "may be wrong" in out
    assert "vehicle at 57600 baud: ArduPilot GROUND_ROVER, system 1 component 1" in out


@pytest.mark.skipif(os.name != "posix", reason="pseudo-terminals are POSIX")
def test_connect_auto_without_a_vehicle_lists_what_it_tried(monkeypatch) -> None:
    fake = FakePorts(monkeypatch)
    with noisy_pty() as noise:
        fake.ports = [fake.radio(noise), SerialPort("/dev/ttyACM97", "CubeOrange", 0x2DAE, 1)]
        with pytest.raises(LinkError) as caught:
            connect("auto,115200", timeout_s=1)
    text = str(caught.value)
    assert text.startswith("--connect auto: no vehicle answered on any serial port at 115200 "
                           "baud (2 tried): ")
    assert f"{noise} (SiK telemetry radio, 0403:6015" in text and "may be wrong" in text
    assert "/dev/ttyACM97 (ArduPilot board (USB)" in text and "no such serial device" in text
    fake.ports = []
    with pytest.raises(LinkError, match="no serial ports found"):
        connect("auto", timeout_s=1)
    with pytest.raises(LinkError, match="expected auto or auto,BAUD"):
        connect("auto,fast", timeout_s=1)
