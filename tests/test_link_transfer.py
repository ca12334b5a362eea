"""The link against the simulated rover over loopback sockets: upload, verify, download, clear
and fence uploads of 1, 100 and 700 items; a 20 %-loss link; a lost final ACK; a spoofer."""

from __future__ import annotations

import socket
from typing import Any

import pytest
from link_fixtures import (  # noqa: F401
    drop_first_accepted_ack,
    flight_plan,
    scaled_config,
    scaled_ftp_config,
    udp_proxy,
)
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_fixtures import HOME_LAT_DEG, HOME_LON_DEG, start_rover  # noqa: F401

import rover_nfs.link
from rover_nfs.errors import ErrorKind
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import UploadReport, connect
from rover_nfs.mission import (
    Fence,
    FenceCapacity,
    MissionType,
    first_difference,
    map_to_fence,
)
from rover_nfs.protocol import MissionResult, VehicleRejectedError
from sitl import FaultConfig

SPEEDUP = 20.0


def test_public_surface() -> None:
    assert set(rover_nfs.link.__all__) == {
        "DEFAULT_RETRIES", "DEFAULT_STORAGE_WAIT_S", "DEFAULT_UPLOAD_ATTEMPTS",
        "FtpTransferError", "MavConnection", "ProgressCallback", "TransferMethod",
        "UploadReport", "UploadUnconfirmedError", "VehicleInfo", "VehicleLink", "connect",
        "find_vehicle", "link_config", "open_connection",
    }


@pytest.mark.parametrize("n_items", [1, 100])
def test_upload_verify_download_clear(start_rover, n_items: int) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP)
    mission = flight_plan(n_items)
    seen: list[tuple[int, int]] = []
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        assert link.vehicle.is_ardupilot and link.vehicle.system_id == 1
        report = link.upload(mission, progress=lambda p: seen.append((p.done, p.total)))
        assert isinstance(report, UploadReport)
        assert (report.item_count, report.acknowledged, report.verified) == (n_items, True, True)
        assert report.content_hash == mission.content_hash()
        assert report.summary.endswith("read-back matches: upload verified")
        stored = rover.state.mission_items
        # A lone home reads back as home plus a copy (ArduPilot's quirk, reproduced by sitl).
        assert len(stored) == (2 if n_items == 1 else n_items)
        assert seen[-1] == (len(stored), len(stored))  # the read-back's progress comes last
        assert stored[-1].lat_e7 == round(mission.items[-1].lat_deg * 1e7)
        back = link.download()
        assert back.home_seq0 and first_difference(mission, back) is None
        link.clear()
        assert len(link.download()) == 0 and rover.state.mission_items == ()


def test_700_items_exceed_the_default_capacity_with_a_clear_error(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP)
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        link.upload(flight_plan(10))
        with pytest.raises(VehicleRejectedError) as caught:
            link.upload(flight_plan(700), transfer="mission")
        assert caught.value.result is MissionResult.NO_SPACE
        assert caught.value.kind is ErrorKind.VEHICLE_REJECTED
        assert str(caught.value) == (
            "vehicle rejected the mission upload of 700 items: MAV_MISSION_NO_SPACE (the "
            "vehicle said: Only 655 items are supported)")
        assert len(link.download()) == 10  # refused before anything was replaced


def test_700_items_upload_once_the_capacity_is_raised(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, mission_capacity_items=800)
    mission = flight_plan(700)
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        report = link.upload(mission)
        assert report.verified and report.item_count == 700
        assert len(rover.state.mission_items) == 700
        assert first_difference(mission, link.download()) is None


def test_fence_upload_verifies_and_clears(start_rover) -> None:  # noqa: F811
    # 30 crates need 1059 bytes of fence: more than ArduPilot's 672, so on the SD card.
    rover = start_rover(speedup=SPEEDUP, params={"BRD_SD_FENCE": 2})
    field = load_example("field")
    assert field.origin is not None
    fence = map_to_fence(field, clearance_m=2.0, frame=LocalFrame(field.origin),
                         capacity=FenceCapacity.from_params({"BRD_SD_FENCE": 2}))
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        link.upload(flight_plan(5))
        report = link.upload(fence.to_mission())
        assert report.mission_type is MissionType.FENCE and report.verified
        assert len(rover.state.fence_items) == len(fence.to_mission())
        back = Fence.from_mission(link.download(MissionType.FENCE))
        assert [len(p.vertices) for p in back.polygons] == [
            len(p.vertices) for p in fence.polygons]
        link.clear(MissionType.FENCE)
        assert rover.state.fence_items == ()
        assert len(rover.state.mission_items) == 5  # the mission is a separate list


def test_set_current(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP)
    with connect(rover.endpoints[0], timeout_s=5.0) as link:
        link.upload(flight_plan(6))
        link.set_current(3)
    assert rover.state.mission_current == 3


def test_100_items_through_20_percent_loss_both_ways_upload_and_verify(start_rover) -> None:  # noqa: F811
    # The link's timeouts (the mission protocol's and MAVFTP's) are scaled to the rover's
    # speed-up: so are the rover's own.
    rover = start_rover(speedup=SPEEDUP, faults=FaultConfig(loss=0.2, seed=7),
                        protocol_clock="simulated")
    mission = flight_plan(100)
    with connect(rover.endpoints[0], timeout_s=5.0, config=scaled_config(SPEEDUP),
                 ftp_config=scaled_ftp_config(SPEEDUP)) as link:
        report = link.upload(mission)
    assert report.verified and report.retries > 0
    stored = rover.state.mission_items
    assert len(stored) == 100
    assert [s.lat_e7 for s in stored[1:]] == [round(i.lat_deg * 1e7) for i in mission.items[1:]]


def test_lost_final_ack_is_settled_by_the_read_back_even_without_verify(
        start_rover, udp_proxy) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, listen=["udpin:127.0.0.1:0"])
    proxy = udp_proxy(rover.endpoints[0], drop_first_accepted_ack())
    mission = flight_plan(20)
    with connect(proxy.url, timeout_s=5.0, config=scaled_config(SPEEDUP)) as link:
        report = link.upload(mission, verify=False, transfer="mission")
    assert [m.get_type() for m in proxy.dropped] == ["MISSION_ACK"]
    assert (report.acknowledged, report.verified) == (False, True)
    assert report.summary.startswith("final ACK lost; read-back matches: upload verified")


def test_spoofed_messages_from_another_system_change_nothing(start_rover) -> None:  # noqa: F811
    rover = start_rover(speedup=SPEEDUP, listen=["udpin:127.0.0.1:0"])
    url = rover.endpoints[0].replace("udpin:", "udpout:")
    spoofer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    spoof = mav.MAVLink(None, srcSystem=42, srcComponent=1)
    mission = flight_plan(40)
    try:
        with connect(url, timeout_s=5.0) as link:
            target = link.connection.local_address
            assert target is not None

            def inject(progress: Any) -> None:
                if progress.operation.value == "upload" and progress.done in (5, 20):
                    for message in (
                        mav.MAVLink_mission_ack_message(*link.source, 0, 0),  # "ACCEPTED"
                        mav.MAVLink_mission_ack_message(*link.source, 4, 0),  # "NO_SPACE"
                        mav.MAVLink_mission_request_message(*link.source, 39, 0),
                        mav.MAVLink_heartbeat_message(10, 3, 0, 0, 4, 3),
                    ):
                        spoofer.sendto(message.pack(spoof), target)

            heard: list[Any] = []
            receive = link.connection.receive

            def recording_receive(until_s: float) -> Any:
                message = receive(until_s)
                if message is not None and message.get_srcSystem() == 42:
                    heard.append(message.get_type())
                return message

            link.connection.receive = recording_receive  # type: ignore[method-assign]
            report = link.upload(mission, progress=inject, transfer="mission")
            assert len(heard) == 8  # all arrived, and were ignored
            assert report.acknowledged and report.verified and report.retries == 0
            assert first_difference(mission, link.download()) is None
    finally:
        spoofer.close()
    assert len(rover.state.mission_items) == 40
