"""Regression: a read-back failed with "vehicle refused the mission download:
MAV_MISSION_ERROR" when a late duplicate of the upload's last item reached the vehicle after
the upload had ended (ArduPilot answers ERROR to any item outside an upload) and that ERROR
arrived during the read-back; and an upload failed with "vehicle rejected the mission upload
of N items: MAV_MISSION_ERROR" when such an ERROR, for a late item of the upload before,
arrived just after its MISSION_COUNT. Both found by ``benchmarks/transfer_soak.py`` (30 and
50 % loss). A persistent ERROR still fails, at the third without progress."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind
from rover_nfs.mission import Mission, MissionItem
from rover_nfs.protocol import (
    MissionResult,
    MissionTransfer,
    TransferComplete,
    TransferConfig,
    TransferFailed,
)
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

GCS = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)


def from_vehicle(message):  # type: ignore[no-untyped-def]
    sender = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return mavlink2.MAVLink(None).decode(bytearray(message.pack(sender)))


def error_ack():  # type: ignore[no-untyped-def]
    return from_vehicle(mavlink2.MAVLink_mission_ack_message(*GCS, MissionResult.ERROR, 0))


def item(seq: int):  # type: ignore[no-untyped-def]
    return from_vehicle(mavlink2.MAVLink_mission_item_int_message(
        *GCS, seq, 3, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 520000000 + seq, 50000000, 1.0, 0))


def test_stale_error_ack_during_read_back_does_not_fail_the_download() -> None:
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    transfer.start_download(0, 0.0)  # type: ignore[arg-type]
    transfer.receive(error_ack(), 0.05)  # before the count: stale
    transfer.receive(from_vehicle(mavlink2.MAVLink_mission_count_message(*GCS, 3, 0)), 0.1)
    transfer.receive(item(0), 0.2)
    transfer.receive(error_ack(), 0.21)  # stale, twice in a row
    transfer.receive(error_ack(), 0.22)
    transfer.receive(item(1), 0.3)
    transfer.receive(error_ack(), 0.31)
    transfer.receive(item(2), 0.4)
    events = [e for e in transfer.events() if isinstance(e, TransferComplete | TransferFailed)]
    assert len(events) == 1 and isinstance(events[0], TransferComplete)
    assert events[0].count == 3


def test_persistent_error_ack_still_fails_the_download() -> None:
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    transfer.start_download(0, 0.0)  # type: ignore[arg-type]
    transfer.receive(from_vehicle(mavlink2.MAVLink_mission_count_message(*GCS, 3, 0)), 0.1)
    for i in range(3):  # the vehicle cannot read item 0: ERROR to each request
        transfer.receive(error_ack(), 0.2 + i * 0.3)
    (failed,) = [e for e in transfer.events() if isinstance(e, TransferFailed)]
    assert failed.reason == "vehicle refused the mission download: MAV_MISSION_ERROR"
    assert failed.error().kind is ErrorKind.VEHICLE_REJECTED


def test_stale_error_ack_before_the_first_request_does_not_fail_the_upload() -> None:
    """The same at the start of an upload: the vehicle's ERROR for a late item of the upload
    before arrives after our MISSION_COUNT went out (seen at 50 % loss)."""
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    mission = Mission((MissionItem.waypoint(52.0, 5.0), MissionItem.waypoint(52.1, 5.0)))
    transfer.start_upload(mission, 0.0)
    transfer.receive(error_ack(), 0.05)
    transfer.receive(error_ack(), 0.06)
    assert [e for e in transfer.events() if isinstance(e, TransferFailed)] == []
    transfer.receive(request(0), 0.1)
    transfer.receive(request(1), 0.2)
    transfer.receive(from_vehicle(mavlink2.MAVLink_mission_ack_message(*GCS, 0, 0)), 0.3)
    assert isinstance(transfer.events()[-1], TransferComplete)


def test_persistent_error_ack_to_the_count_still_fails_the_upload() -> None:
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    transfer.start_upload(Mission((MissionItem.waypoint(52.0, 5.0),)), 0.0)
    for i in range(3):
        transfer.receive(error_ack(), 0.1 * (i + 1))
    (failed,) = [e for e in transfer.events() if isinstance(e, TransferFailed)]
    assert failed.reason == "vehicle rejected the mission upload of 1 items: MAV_MISSION_ERROR"


def request(seq: int):  # type: ignore[no-untyped-def]
    return from_vehicle(mavlink2.MAVLink_mission_request_int_message(*GCS, seq, 0))
