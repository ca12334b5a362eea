"""The simulated rover's mission-protocol timers run on the link's (wall) clock, not on its
sped-up simulated clock: a ground station pacing an upload in real time is not cut off by a
rover running ten times fast. Sans-I/O with two explicit clocks; over a real socket; and the
ground side's own link through a lossy or slow radio against the vehicle in memory, on a test
clock that is the link's time while the vehicle's runs ten times as fast (as the socket
runtime runs a sped-up rover), so that the ground side's real-time timeouts play out in
milliseconds and each seed's losses are the same on every run."""

from __future__ import annotations

import itertools
import time
from typing import Any

import pytest
from memory_vehicle import LossyMemoryConnection, TestClock, ground_link, memory_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import HOME_LAT_DEG, HOME_LON_DEG, connect, start_rover  # noqa: F401

from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.mission import Frame, Mission, MissionItem, MissionType, map_to_fence
from sitl import FaultConfig, SitlConfig
from sitl.mission_items import FENCE, MISSION
from sitl.mission_server import Peer
from sitl.vehicle import Vehicle, VehicleConfig

GCS = Peer(link=1, sysid=255, compid=190)
SPEEDUP = 10.0


def booted(speedup: float) -> tuple[Vehicle, float]:
    """A vehicle past boot and EKF; returns it and the simulated time."""
    vehicle = Vehicle(VehicleConfig(boot_s=0.2, ekf_delay_s=0.5, storage_ready_s=0.0))
    vehicle.update(1.0, wall_s=1.0 / speedup)
    assert vehicle.ekf_ready
    return vehicle, 1.0


def kinds_and_acks(out: list[Any]) -> tuple[list[str], list[int]]:
    messages = [o.message for o in out]
    return ([m.get_type() for m in messages],
            [m.type for m in messages if m.get_type() == "MISSION_ACK"])


def test_upload_not_cancelled_after_8_simulated_seconds_that_are_0_8_wall_seconds() -> None:
    # The bug: the timers ran on simulated time, so at speed-up 10 the rover cancelled an
    # upload after 0.8 s of the ground station's time, and re-requested every 0.1 s.
    vehicle, now_s = booted(SPEEDUP)
    start_wall_s = now_s / SPEEDUP
    out = vehicle.handle(mav.MAVLink_mission_count_message(1, 1, 3, 1), GCS, now_s,
                         wall_s=start_wall_s)
    assert [o.message.get_type() for o in out] == ["MISSION_REQUEST"]
    seen: list[str] = []
    while now_s < 1.0 + 9.5:  # 9.5 simulated seconds, 0.95 s of wall time
        now_s = round(now_s + 0.05, 9)
        seen += [o.message.get_type() for o in vehicle.update(now_s, wall_s=now_s / SPEEDUP)]
    assert "MISSION_ACK" not in seen and "MISSION_REQUEST" not in seen
    assert vehicle.missions.uploading(1)
    # The item comes 0.95 s (wall) after the count: accepted, the next one requested.
    item = mav.MAVLink_mission_item_int_message(
        1, 1, 0, 0, mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 0, 1, 3, 0, 0, 0,
        round(HOME_LAT_DEG * 1e7), round(HOME_LON_DEG * 1e7), 0, 1)
    kinds, acks = kinds_and_acks(vehicle.handle(item, GCS, now_s, wall_s=now_s / SPEEDUP))
    assert kinds == ["MISSION_REQUEST"] and acks == []


def test_rerequest_and_cancel_come_after_1_and_8_wall_seconds() -> None:
    vehicle, now_s = booted(SPEEDUP)
    wall_s = now_s / SPEEDUP
    vehicle.handle(mav.MAVLink_mission_count_message(1, 1, 3, 0), GCS, now_s, wall_s=wall_s)
    requests_at: list[float] = []
    cancelled_at: float | None = None
    texts: list[str] = []
    while cancelled_at is None and now_s < 200.0:
        now_s = round(now_s + 0.1, 9)
        wall = now_s / SPEEDUP
        for o in vehicle.update(now_s, wall_s=wall):
            kind = o.message.get_type()
            if kind == "MISSION_REQUEST":
                requests_at.append(wall - wall_s)
            elif kind == "MISSION_ACK":
                assert o.message.type == mav.MAV_MISSION_OPERATION_CANCELLED
                cancelled_at = wall - wall_s
            elif kind == "STATUSTEXT":
                texts.append(o.message.text)
    assert cancelled_at == pytest.approx(8.0, abs=0.02)
    assert "Mission upload timeout" in texts
    assert len(requests_at) == 7 and requests_at[0] == pytest.approx(1.0, abs=0.02)
    gaps_s = [b - a for a, b in itertools.pairwise(requests_at)]
    assert gaps_s == pytest.approx([1.0] * 6, abs=0.02)


def test_the_protocol_deadline_is_on_the_wall_clock_and_not_in_the_simulated_one() -> None:
    vehicle, now_s = booted(SPEEDUP)
    sim_before = vehicle.next_deadline_s()
    vehicle.handle(mav.MAVLink_mission_count_message(1, 1, 3, 0), GCS, now_s, wall_s=100.0)
    assert vehicle.next_protocol_deadline_s() == pytest.approx(101.0, abs=0.01)
    assert vehicle.next_deadline_s() == sim_before  # the transfer does not wake physics


def test_protocol_clock_must_be_wall_or_simulated() -> None:
    with pytest.raises(ValueError, match="protocol_clock must be one of wall, simulated"):
        SitlConfig(listen=["tcp:127.0.0.1:0"], protocol_clock="sim")


def test_a_silent_upload_at_speedup_20_waits_in_wall_time_over_tcp(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    gcs = connect(rover)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    gcs.send(mav.MAVLink_mission_count_message(1, 1, 2, 0))
    started = time.monotonic()
    first = gcs.recv("MISSION_REQUEST", 2.0)
    assert first is not None and first.seq == 0
    got = gcs.collect(1.6)  # 32 simulated seconds: on simulated time it would have given up
    requests = [m for m in got if m.get_type() == "MISSION_REQUEST"]
    assert [m.get_type() for m in got if m.get_type() == "MISSION_ACK"] == []
    assert 1 <= len(requests) <= 2 and {m.seq for m in requests} == {0}
    assert rover.state.uploading and time.monotonic() - started >= 1.5
    # ... and the upload still completes.
    home = mav.MAVLink_mission_item_int_message(
        1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, round(HOME_LAT_DEG * 1e7),
        round(HOME_LON_DEG * 1e7), 584.0, 0)
    gcs.send(home)
    request = gcs.recv("MISSION_REQUEST", 2.0, lambda m: m.seq == 1)
    assert request is not None
    gcs.send(mav.MAVLink_mission_item_int_message(
        1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, round(HOME_LAT_DEG * 1e7) + 900,
        round(HOME_LON_DEG * 1e7), 0.0, 0))
    ack = gcs.recv("MISSION_ACK", 2.0)
    assert ack is not None and ack.type == mav.MAV_MISSION_ACCEPTED


def small_fence_and_mission() -> tuple[Mission, Mission]:
    field = load_example("paper")
    assert field.origin is not None
    fence = map_to_fence(field, clearance_m=2.0, frame=LocalFrame(field.origin))
    home = MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=HOME_LAT_DEG,
                       lon_deg=HOME_LON_DEG, alt_m=584.0)
    items = [home, MissionItem.change_speed(1.5),
             *(MissionItem.waypoint(HOME_LAT_DEG + 2e-5 * i, HOME_LON_DEG, 0.0)
               for i in (1, 2))]
    return fence.to_mission(), Mission(tuple(items), home_seq0=True)


def lossy_link(faults: FaultConfig) -> tuple[LossyMemoryConnection, Any]:
    """A booted-fast vehicle (as ``start_rover`` starts one) at speed-up 10 behind a radio with
    ``faults``, in memory, and the ground side's link to it as ``rover_nfs.link.connect``
    makes one."""
    vehicle = memory_vehicle(ekf_delay_s=0.5, boot_s=0.2)
    connection = LossyMemoryConnection(vehicle, TestClock(), up=faults, speedup=SPEEDUP)
    return connection, ground_link(connection, timeout_s=10.0)


# "auto": as `rover-nfs upload` runs it (MAVFTP, the mission protocol if that fails);
# "mission": the mission protocol, with seeds whose losses had the rover cancel the fence upload
# on simulated-time timers ("Fence upload timeout" or MAV_MISSION_OPERATION_CANCELLED).
@pytest.mark.parametrize("transfer, seed", [("auto", 1), ("auto", 4), ("mission", 8),
                                            ("mission", 21)])
def test_fence_and_mission_upload_at_speedup_10_through_30_percent_loss(
        transfer: str, seed: int) -> None:
    # The ground side's default, real-time timeouts (1.5 s per operation). On simulated-time
    # timers the rover cancelled such fence uploads after 0.8 s of wall time without an item
    # ("Fence upload timeout", then MAV_MISSION_ERROR).
    connection, link = lossy_link(FaultConfig(loss=0.3, seed=seed))
    fence, mission = small_fence_and_mission()
    with link:
        fence_report = link.upload(fence, transfer=transfer)
        mission_report = link.upload(mission, transfer=transfer)
    assert fence_report.mission_type is MissionType.FENCE and fence_report.verified
    assert mission_report.verified and mission_report.item_count == len(mission)
    assert fence_report.retries + mission_report.retries > 0  # the link did lose packets
    vehicle = connection.vehicle
    assert [s.command for s in vehicle.missions.items(FENCE)] == [i.command for i in fence.items]
    assert [s.lat_e7 for s in vehicle.missions.items(MISSION)[2:]] == [
        round(i.lat_deg * 1e7) for i in mission.items[2:]]
    assert not any("upload timeout" in text for _t, text in vehicle.events.statustexts)


@pytest.mark.parametrize("transfer", ["auto", "mission"])
def test_upload_over_a_radio_with_0_9_s_round_trip_at_speedup_10(transfer: str) -> None:
    # Every item arrives 0.9 s of wall time after its request: 9 simulated seconds at speed-up
    # 10. On simulated-time timers every such upload was cancelled after item 0 ("Mission
    # upload timeout"); on wall-time timers it is an ordinary slow link. By MAVFTP (as
    # `rover-nfs upload` chooses) and by the mission protocol.
    connection, link = lossy_link(FaultConfig(latency_ms=450))
    _fence, mission = small_fence_and_mission()
    with link:
        started_s = connection.clock.now_s
        report = link.upload(mission, transfer=transfer)
        took_s = connection.clock.now_s - started_s
    assert report.verified and report.acknowledged
    assert took_s > 0.9 * 2  # at least two round trips (write and read back): it was that slow
    vehicle = connection.vehicle
    assert len(vehicle.missions.items(MISSION)) == len(mission)
    assert not any("upload timeout" in text for _t, text in vehicle.events.statustexts)
