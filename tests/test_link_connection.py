"""Opening connection strings, finding the vehicle by its heartbeat, and the link's errors:
a vehicle that is not there, one that hangs up, bad strings; MAVLink 2 without process state."""

from __future__ import annotations

import contextlib
import os
import socket
import time
from collections.abc import Callable, Iterator

import pytest
from link_fixtures import closed_tcp_port
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import start_rover  # noqa: F401

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import error_exit_code
from rover_nfs.errors import ErrorKind, LinkError
from rover_nfs.link import VehicleInfo, VehicleLink, connect, find_vehicle, open_connection
from rover_nfs.link.connection import MavConnection
from rover_nfs.link.discovery import gcs_heartbeat
from rover_nfs.link.errors import UploadUnconfirmedError
from rover_nfs.mission import Difference, Mission, MissionError, MissionItem
from rover_nfs.protocol import codec


@pytest.fixture
def silent_udp_port() -> Iterator[int]:
    """A bound UDP port on 127.0.0.1 that never answers."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    try:
        yield sock.getsockname()[1]
    finally:
        sock.close()


def send_heartbeat(port: int, sysid: int, compid: int, mav_type: int, autopilot: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        encoder = mav.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        message = mav.MAVLink_heartbeat_message(mav_type, autopilot, 0, 0, 4, 3)
        sock.sendto(message.pack(encoder), ("127.0.0.1", port))


def test_refused_tcp_connection_is_a_link_error_naming_the_url() -> None:
    url = f"tcp:127.0.0.1:{closed_tcp_port()}"
    started = time.monotonic()
    with pytest.raises(LinkError) as caught:
        connect(url, timeout_s=2.0)
    assert time.monotonic() - started < 1.0
    assert str(caught.value).startswith(f"cannot open {url}: connection refused")
    assert error_exit_code(caught.value) == ExitCode.LINK_ERROR == 5


def test_silent_udp_peer_times_out_saying_nothing_was_heard(silent_udp_port: int) -> None:
    url = f"udpout:127.0.0.1:{silent_udp_port}"
    started = time.monotonic()
    with pytest.raises(LinkError) as caught:
        connect(url, timeout_s=0.3)
    assert 0.29 <= time.monotonic() - started < 1.0
    assert str(caught.value).startswith(f"no vehicle heartbeat on {url} within 0.3 s; heard "
                                        "nothing at all")


def test_ground_stations_are_not_taken_for_the_vehicle() -> None:
    connection = open_connection("udpin:127.0.0.1:0")
    try:
        address = connection.local_address
        assert address is not None
        send_heartbeat(address[1], 42, 190, mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID)
        with pytest.raises(LinkError) as caught:
            find_vehicle(connection, timeout_s=0.3)
        assert "heard heartbeats from system 42 component 190 (TYPE_GCS)" in str(caught.value)
        send_heartbeat(address[1], 42, 1, mav.MAV_TYPE_GROUND_ROVER,
                       mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
        with pytest.raises(LinkError) as caught:
            find_vehicle(connection, target_system=7, timeout_s=0.3)
        assert "no heartbeat from system 7" in str(caught.value)
        assert "system 42 component 1 (vehicle, GROUND_ROVER) (is the target system 42?)" in \
            str(caught.value)
        send_heartbeat(address[1], 42, 1, mav.MAV_TYPE_GROUND_ROVER, mav.MAV_AUTOPILOT_PX4)
        vehicle = find_vehicle(connection, timeout_s=1.0)
        assert vehicle == VehicleInfo(42, 1, mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_GROUND_ROVER)
        assert not vehicle.is_ardupilot
        assert vehicle.describe() == "PX4 GROUND_ROVER, system 42 component 1"
    finally:
        connection.close()


@pytest.mark.parametrize(("url", "message"), [
    ("carrier-pigeon:1:2", "bad connection string 'carrier-pigeon:1:2': expected tcp:"),
    ("tcp:127.0.0.1", "bad connection string 'tcp:127.0.0.1': expected tcp:"),
    ("udpout:127.0.0.1:port", "the port must be a number"),
    ("tcp:127.0.0.1:70000", "the port must be within 0..65535"),
    ("/dev/no-such-radio,57600", "cannot open /dev/no-such-radio,57600: no such serial device"),
    ("/dev/ttyUSB0,fast", "the baud rate must be a number"),
])
def test_bad_connection_strings_say_what_is_wrong(url: str, message: str) -> None:
    with pytest.raises(LinkError, match=None) as caught:
        open_connection(url)
    assert message in str(caught.value)


def test_vehicle_hanging_up_mid_session_is_a_link_error(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        rover.stop()
        with pytest.raises(LinkError) as caught:
            for _ in range(3):  # the first read after the close may still find telemetry
                link.download()
        text = str(caught.value)  # whether sending or receiving noticed first
        assert text.startswith(("sending on ", "receiving on ")), text
        assert f" on {rover.endpoints[0]} failed: the other end closed the" in text


def test_mavlink2_is_chosen_without_process_wide_state(start_rover, monkeypatch) -> None:  # noqa: F811
    monkeypatch.delenv("MAVLINK20", raising=False)
    dialect_before = mavutil.mavlink
    rover = start_rover(speedup=20.0)
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        link.download()
    assert "MAVLINK20" not in os.environ and mavutil.mavlink is dialect_before


def test_mission_numbering_must_fit_the_autopilot(silent_udp_port: int) -> None:
    home = MissionItem(command=16, frame=0, lat_deg=52.0, lon_deg=5.0)
    with_home = Mission((home, MissionItem.waypoint(52.001, 5.0)), home_seq0=True)
    connection = open_connection(f"udpout:127.0.0.1:{silent_udp_port}")
    ardupilot = VehicleLink(connection, VehicleInfo(1, 1, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 10))
    generic = VehicleLink(connection, VehicleInfo(1, 1, mav.MAV_AUTOPILOT_GENERIC, 10))
    with ardupilot, generic:
        assert ardupilot.mission_for_vehicle(with_home) is with_home
        assert generic.mission_for_vehicle(with_home).items == with_home.items[1:]
        with pytest.raises(MissionError, match="first item would be lost"):
            ardupilot.upload(with_home.without_home())
        with pytest.raises(MissionError, match="keeps no home at seq 0"):
            generic.upload(with_home)


def test_unconfirmed_upload_error_says_the_upload_did_not_complete() -> None:
    error = UploadUnconfirmedError(Difference(4, "lat_deg", 52.0, 51.0))
    assert error.kind is ErrorKind.VERIFY_FAILED
    assert str(error) == ("final ACK lost; read-back differs from what was sent: item 4 "
                          "lat_deg: sent 52.0000000, read back 51.0000000; the upload did not "
                          "complete")


def packets_sent(actions: Callable[[MavConnection], None]) -> list[bytes]:
    """The datagrams a connection puts on the wire while ``actions`` runs."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        connection = open_connection(f"udpout:127.0.0.1:{sink.getsockname()[1]}")
        try:
            actions(connection)
            sent = connection.bytes_sent
        finally:
            connection.close()
        packets = []
        sink.settimeout(2.0)  # until all that was sent has arrived: waiting for nothing more
        with contextlib.suppress(TimeoutError):
            while sum(map(len, packets)) < sent:
                packets.append(sink.recv(4096))
        sink.settimeout(0.05)  # then a moment for anything beyond it
        with contextlib.suppress(TimeoutError):
            while True:
                packets.append(sink.recv(4096))
        assert sum(map(len, packets)) == sent
        return packets


def test_a_prepared_message_goes_out_as_if_packed_when_sent() -> None:
    item = codec.item_int(MissionItem.waypoint(52.0, 5.0, 1.5), 3, 0, 1, 1)
    other = codec.item_int(MissionItem.waypoint(52.1, 5.1, 1.5), 4, 0, 1, 1)
    heartbeat = gcs_heartbeat()

    def plain(connection: MavConnection) -> None:
        for message in (item, heartbeat, item, other, item):
            connection.send(message)

    def prepared(connection: MavConnection) -> None:
        connection.prepare(item)
        connection.prepare(item)  # again: nothing changes
        connection.send(item)  # the packed bytes
        connection.prepare(item)
        connection.send(heartbeat)  # something else first: the packing is stale
        connection.send(item)
        connection.prepare(item)
        connection.send(other)  # another message than the one prepared
        connection.prepare(item)
        connection.send(item)

    expected = packets_sent(plain)
    assert len(expected) == 5
    assert packets_sent(prepared) == expected
    decoder = mav.MAVLink(None)
    assert [decoder.decode(bytearray(p)).get_seq() for p in expected] == [0, 1, 2, 3, 4]


def test_a_connection_waits_on_the_clock_it_is_given() -> None:
    # The link's one clock: a deadline handed to receive() is read on it, not on the system's
    # (whose reading, the time since boot, is far past 0.3 s: it would not wait at all).
    connection = open_connection("udpin:127.0.0.1:0", clock=lambda: 0.0)
    try:
        started = time.monotonic()
        assert connection.receive(until_s=0.3) is None
        assert 0.25 <= time.monotonic() - started < 2.0
    finally:
        connection.close()
