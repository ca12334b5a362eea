"""The simulated rover over real loopback sockets, with a client written only with pymavlink's
codec: TCP and UDP, reconnects, two clients at once, uploads, a second GCS, AUTO, stop()."""

from __future__ import annotations

import os
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import connect, offset_deg, start_rover, waypoint  # noqa: F401

import sitl
from sitl import FaultConfig, ManualClock, SimulatedRover, SitlConfig


def square_items() -> list[object]:
    points = [(0.0, 0.0), (15.0, 0.0), (15.0, 15.0), (0.0, 15.0)]
    return [waypoint(seq, *offset_deg(n, e)) for seq, (n, e) in enumerate(points)]


def test_public_surface() -> None:
    assert set(sitl.__all__) == {
        "FaultConfig", "ManualClock", "RealClock", "RoverState", "SimClock",
        "SimulatedRover", "SitlConfig", "StoredItem",
    }


def test_port_zero_reports_real_port_and_heartbeats_over_tcp(start_rover) -> None:  # noqa: F811
    rover = start_rover()
    url = rover.endpoints[0]
    assert url.startswith("tcp:127.0.0.1:") and not url.endswith(":0")
    client = connect(rover)
    heartbeat = client.recv("HEARTBEAT", 3.0)
    assert heartbeat is not None
    assert heartbeat.type == mav.MAV_TYPE_GROUND_ROVER
    assert heartbeat.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert heartbeat.get_srcSystem() == 1 and heartbeat.get_srcComponent() == 1
    assert client.recv("GLOBAL_POSITION_INT", 3.0) is not None
    assert client.recv("SYS_STATUS", 3.0) is not None
    assert client.recv("GPS_RAW_INT", 3.0) is not None


def test_udpin_learns_the_peer_from_its_first_packet(start_rover) -> None:  # noqa: F811
    rover = start_rover(listen=["udpin:127.0.0.1:0"])
    client = connect(rover)
    assert client.recv("HEARTBEAT", 3.0) is not None
    assert client.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
    items = client.download()
    assert items is not None and len(items) == 4


def test_udpout_sends_to_a_listening_ground_station(start_rover) -> None:  # noqa: F811
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(3.0)
        port = gcs.getsockname()[1]
        start_rover(listen=[f"udpout:127.0.0.1:{port}"])
        parser = mav.MAVLink(None)
        deadline = time.monotonic() + 3.0
        got = []
        while not got and time.monotonic() < deadline:
            data, _ = gcs.recvfrom(65535)
            got = [m for m in parser.parse_buffer(data) or [] if m.get_type() == "HEARTBEAT"]
        assert got
    finally:
        gcs.close()


def test_tcp_client_can_disconnect_and_reconnect(start_rover) -> None:  # noqa: F811
    rover = start_rover()
    first = connect(rover)
    assert first.recv("HEARTBEAT", 3.0) is not None
    first.close()
    second = connect(rover)
    assert second.recv("HEARTBEAT", 3.0) is not None
    assert second.upload(square_items()) == mav.MAV_MISSION_ACCEPTED


def test_two_endpoints_serve_a_monitor_and_a_gcs_at_once(start_rover) -> None:  # noqa: F811
    rover = start_rover(listen=["tcp:127.0.0.1:0", "udpin:127.0.0.1:0"])
    gcs = connect(rover, 0)
    monitor = connect(rover, 1, sysid=250)
    assert gcs.recv("HEARTBEAT", 3.0) is not None
    assert monitor.recv("HEARTBEAT", 3.0) is not None
    assert gcs.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
    # broadcast text reaches the monitor too; protocol replies only the uploader
    monitor.collect(0.3)
    assert not any(m.get_type() == "MISSION_REQUEST" for m in monitor.received)


def test_second_gcs_is_denied_during_upload_over_sockets(start_rover) -> None:  # noqa: F811
    rover = start_rover()
    gcs = connect(rover)
    other = connect(rover, sysid=254)
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 4, 0))
    assert gcs.recv("MISSION_REQUEST", 3.0) is not None
    other.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    ack = other.recv("MISSION_ACK", 3.0)
    assert ack is not None and ack.type == mav.MAV_MISSION_DENIED
    other.send(mav.MAVLink_mission_request_list_message(1, 1, 0))
    ack = other.recv("MISSION_ACK", 3.0)
    assert ack is not None and ack.type == mav.MAV_MISSION_DENIED


def test_upload_timeout_is_reported_on_the_wire(start_rover) -> None:  # noqa: F811
    # The protocol's timers on simulated time, as ArduPilot SITL under --speedup: at speed-up
    # 8 the re-requests come every 0.125 s of wall time, far enough apart that a busy machine
    # (tests run in parallel) does not make the rover's loop skip one.
    rover = start_rover(speedup=8.0, protocol_clock="simulated")
    gcs = connect(rover)
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 3, 0))
    ack = gcs.recv("MISSION_ACK", 5.0)
    assert ack is not None and ack.type == mav.MAV_MISSION_OPERATION_CANCELLED
    requests = [m for m in gcs.received if m.get_type() == "MISSION_REQUEST"]
    assert len(requests) >= 5 and {m.seq for m in requests} == {0}
    assert "Mission upload timeout" in gcs.texts()


def test_auto_mission_over_the_wire(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=100.0)  # the drive is the same, only sooner over
    gcs = connect(rover)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    assert gcs.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
    ack = gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, 10)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    assert gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == 10) is not None
    ack = gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    reached = []
    deadline = time.monotonic() + 10.0
    while len(reached) < 3 and time.monotonic() < deadline:
        message = gcs.recv("MISSION_ITEM_REACHED", 0.5)
        if message is not None:
            reached.append(message.seq)
    assert reached == [1, 2, 3]
    assert gcs.wait_text("Mission Complete")
    state = rover.state
    assert state.mission_complete and state.mode_name == "AUTO" and len(state.track) > 10


def test_auto_refused_before_ekf_over_the_wire(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=1.0, ekf_delay_s=30.0)
    gcs = connect(rover)
    rover.wait_for(lambda s: s.mode_name == "MANUAL", 3.0)  # booted, EKF not ready
    assert gcs.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
    ack = gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, 10)
    assert ack is not None and ack.result == mav.MAV_RESULT_FAILED
    assert gcs.wait_text("Flight mode change failed")
    ack = gcs.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED


def test_upload_through_a_lossy_link(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=5.0, faults=FaultConfig(loss=0.2, dup=0.05, reorder=0.05,
                                                         latency_ms=5, seed=3))
    gcs = connect(rover)
    items = square_items()
    for _attempt in range(5):
        if gcs.upload(items, timeout_s=8.0) == mav.MAV_MISSION_ACCEPTED:
            break
    stored = rover.state.mission_items
    assert len(stored) == 4 and stored[3].lat_e7 == items[3].x


def test_stop_is_idempotent_and_closes_every_socket() -> None:
    rover = SimulatedRover(SitlConfig(listen=["tcp:127.0.0.1:0", "udpin:127.0.0.1:0"],
                                      speedup=10.0))
    with rover:
        port = int(rover.endpoints[0].rsplit(":", 1)[1])
        client = socket.create_connection(("127.0.0.1", port), timeout=2.0)
        client.close()
    rover.stop()
    assert rover._thread is not None and not rover._thread.is_alive()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1.0).close()


def test_manual_clock_drives_simulated_time() -> None:
    clock = ManualClock()
    with SimulatedRover(SitlConfig(listen=["tcp:127.0.0.1:0"], clock=clock,
                                   ekf_delay_s=3.0)) as rover:
        time.sleep(0.05)
        assert rover.state.mode_name == "INITIALISING" and not rover.state.ekf_ready
        clock.advance(3.5)
        state = rover.wait_for(lambda s: s.ekf_ready, 3.0)
        assert state.mode_name == "MANUAL" and state.time_s == pytest.approx(3.5)


def test_serves_when_descriptors_exceed_the_select_limit(start_rover) -> None:  # noqa: F811
    # The loop waits with select(2) for its microsecond timeouts; descriptors at or above
    # FD_SETSIZE (1024) make it switch to the platform's selector instead of failing.
    import resource

    soft, _hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < 1200:
        pytest.skip(f"needs at least 1200 open files allowed, the limit is {soft}")
    filler: list[int] = []
    try:
        while not filler or filler[-1] < 1030:
            filler.append(os.open(os.devnull, os.O_RDONLY))
        rover = start_rover(listen=["tcp:127.0.0.1:0", "udpin:127.0.0.1:0"])
        tcp, udp = connect(rover, 0), connect(rover, 1)
        assert tcp.sock.fileno() > 1024 and udp.sock.fileno() > 1024
        assert tcp.upload(square_items()) == mav.MAV_MISSION_ACCEPTED
        assert udp.recv("HEARTBEAT", 3.0) is not None
        assert len(rover.state.mission_items) == 4
    finally:
        for fd in filler:
            os.close(fd)
