"""The simulated rover's reboot: the upload in progress is forgotten half-written, the boot
sequence runs again, and the stale upload's items get MAV_MISSION_ERROR, as on ArduPilot."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import connect, offset_deg, start_rover, waypoint  # noqa: F401

from sitl import SitlConfig
from sitl.mission_server import MissionServer, Peer
from sitl.vehicle import INITIALISING, Vehicle, VehicleConfig

GCS = Peer(0, 255, 190)


def items(n: int, north_m: float = 0.0) -> list[Any]:
    """``n`` mission items: home, then waypoints 2 m apart (shifted by ``north_m``)."""
    return [waypoint(i, *offset_deg(north_m + 2.0 * i, 1.0)) for i in range(n)]


def feed(vehicle: Vehicle, message: Any, now_s: float) -> list[str]:
    return [o.message.get_type() for o in vehicle.handle(message, GCS, now_s)]


def booted_vehicle() -> Vehicle:
    vehicle = Vehicle(VehicleConfig(boot_s=0.5, ekf_delay_s=1.0, reboot_s=2.0),
                      missions=MissionServer())
    vehicle.update(1.5)
    assert vehicle.ekf_ready
    return vehicle


def test_reboot_mid_upload_keeps_what_was_written_and_errors_the_stale_items() -> None:
    vehicle = booted_vehicle()
    old = items(10, north_m=100.0)
    feed(vehicle, mav.MAVLink_mission_count_message(1, 1, 10, 0), 2.0)
    for item in old:
        feed(vehicle, item, 2.0)
    assert vehicle.missions.count() == 10
    new = items(6)
    feed(vehicle, mav.MAVLink_mission_count_message(1, 1, 6, 0), 3.0)  # truncates to 6
    for item in new[:3]:
        feed(vehicle, item, 3.0)
    assert vehicle.missions.items_received() == 3
    vehicle.reboot(3.1)
    assert vehicle.reboots == 1 and not vehicle.missions.uploading()
    # Stored: the three new items, then what was left of the old mission, cut at 6.
    stored = vehicle.missions.items()
    assert len(stored) == 6
    assert [s.lat_e7 for s in stored[1:3]] == [i.x for i in new[1:3]]
    assert [s.lat_e7 for s in stored[3:]] == [i.x for i in old[3:6]]
    # Down: silent, and what it is sent is lost.
    assert vehicle.rebooting(4.0) and vehicle.update(4.0) == []
    assert feed(vehicle, new[3], 4.0) == []
    assert vehicle.next_deadline_s() == pytest.approx(5.1)
    # Up again: mode 16, the EKF later; the stale upload's next item gets ERROR.
    out = [o.message for o in vehicle.update(5.2)]
    beats = [m for m in out if m.get_type() == "HEARTBEAT"]
    assert beats and beats[0].custom_mode == INITIALISING and not vehicle.ekf_ready
    acks = [o.message for o in vehicle.handle(new[3], GCS, 5.3)
            if o.message.get_type() == "MISSION_ACK"]
    assert [a.type for a in acks] == [mav.MAV_MISSION_ERROR]
    assert vehicle.missions.count() == 6  # the stale item was not stored
    vehicle.update(5.1 + 0.5)
    assert vehicle.mode != INITIALISING and not vehicle.ekf_ready
    vehicle.update(5.1 + 1.0)
    assert vehicle.ekf_ready and vehicle.home_set


def test_reboot_after_items_fires_once_before_answering() -> None:
    vehicle = booted_vehicle()
    vehicle.reboot_after_items = 4
    feed(vehicle, mav.MAVLink_mission_count_message(1, 1, 8, 0), 2.0)
    replies = [feed(vehicle, item, 2.0) for item in items(8)[:4]]
    assert replies[:3] == [["MISSION_REQUEST"]] * 3
    assert replies[3] == []  # it died storing item 3, before requesting item 4
    assert vehicle.reboots == 1 and vehicle.reboot_after_items is None
    assert vehicle.missions.count() == 4


def test_reboot_after_zero_items_leaves_the_truncated_mission() -> None:
    vehicle = booted_vehicle()
    feed(vehicle, mav.MAVLink_mission_count_message(1, 1, 10, 0), 2.0)
    for item in items(10):
        feed(vehicle, item, 2.0)
    vehicle.reboot_after_items = 0
    assert feed(vehicle, mav.MAVLink_mission_count_message(1, 1, 3, 0), 3.0) == []
    assert vehicle.reboots == 1 and vehicle.missions.count() == 3


def test_config_rejects_a_negative_trigger() -> None:
    with pytest.raises(ValueError, match="reboot_after_items"):
        SitlConfig(listen=["tcp:127.0.0.1:0"], reboot_after_items=-1)


def test_rover_reboot_over_tcp_silence_then_boot_and_error_for_stale_items(
        start_rover: Callable[..., Any]) -> None:  # noqa: F811
    rover = start_rover(speedup=10.0, reboot_s=2.0, reboot_after_items=5)
    client = connect(rover)
    rover.wait_for(lambda s: s.ekf_ready, timeout_s=5.0)
    sent = items(12)
    client.send(mav.MAVLink_mission_count_message(1, 1, 12, 0))
    for _ in range(5):
        request = client.recv("MISSION_REQUEST", 2.0)
        assert request is not None
        client.send(sent[request.seq])
    state = rover.wait_for(lambda s: s.reboots == 1, timeout_s=2.0)
    assert not state.uploading and not state.armed and not state.ekf_ready
    assert state.mode_name == "INITIALISING" and len(state.mission_items) == 5
    assert state.connections == 1  # the link stays up: only the autopilot restarted
    # Silent for reboot_s (0.2 s of wall time at speedup 10): no heartbeat at all.
    client.collect(0.05)
    silent = client.collect(0.1)
    assert [m for m in silent if m.get_type() == "HEARTBEAT"] == []
    beat = client.recv("HEARTBEAT", 2.0)
    assert beat is not None and beat.custom_mode == INITIALISING
    client.send(sent[5])  # the stale upload goes on
    ack = client.recv("MISSION_ACK", 2.0)
    assert ack is not None and ack.type == mav.MAV_MISSION_ERROR
    rover.wait_for(lambda s: s.ekf_ready, timeout_s=5.0)
    # A fresh upload works, and the stored mission is the new one.
    assert client.upload(sent) == mav.MAV_MISSION_ACCEPTED
    assert [s.lat_e7 for s in rover.state.mission_items[1:]] == [i.x for i in sent[1:]]


def test_rover_reboot_method_and_schedule(start_rover: Callable[..., Any]) -> None:  # noqa: F811
    rover = start_rover(speedup=10.0, reboot_s=1.0)
    rover.wait_for(lambda s: s.ekf_ready, timeout_s=5.0)
    rover.reboot()
    state = rover.state
    assert state.reboots == 1 and not state.ekf_ready
    started = time.monotonic()
    rover.wait_for(lambda s: s.ekf_ready, timeout_s=5.0)
    # 1 s silent + 0.5 s EKF delay, at speedup 10: at least 0.15 s of wall time.
    assert time.monotonic() - started >= 0.12
    rover.schedule_reboot(2)
    assert rover.vehicle.reboot_after_items == 2
    rover.schedule_reboot(None)
    assert rover.vehicle.reboot_after_items is None
    with pytest.raises(ValueError):
        rover.schedule_reboot(-3)
