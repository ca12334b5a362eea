"""The mission transfer machine, message by message, with an explicit clock.

Vehicle messages are packed and decoded by pymavlink's real MAVLink 2 codec, so they carry
the source ids and float32 rounding of the wire.
"""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind
from rover_nfs.mission import Mission, MissionItem, MissionType
from rover_nfs.protocol import (
    ItemRequested,
    MissionResult,
    MissionTransfer,
    Operation,
    Progress,
    TransferCancelledError,
    TransferComplete,
    TransferConfig,
    TransferFailed,
    TransferState,
    TransferStateError,
    TransferTimeoutError,
    VehicleNack,
    VehicleRejectedError,
)
from rover_nfs.protocol import errors as protocol_errors
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

GCS = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)
CONFIG = TransferConfig()


def from_vehicle(message, src_system: int = 1, src_component: int = 1):
    """``message`` as received from the wire, sent by (src_system, src_component)."""
    sender = mavlink2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    return mavlink2.MAVLink(None).decode(bytearray(message.pack(sender)))


def request(seq: int, kind: str = "MISSION_REQUEST_INT", mission_type: int = 0, **ids):
    cls = mavlink2.MAVLink_mission_request_int_message if kind == "MISSION_REQUEST_INT" \
        else mavlink2.MAVLink_mission_request_message
    return from_vehicle(cls(*GCS, seq, mission_type), **ids)


def ack(result: int, mission_type: int = 0, target=GCS, **ids):
    return from_vehicle(mavlink2.MAVLink_mission_ack_message(*target, result, mission_type),
                        **ids)


def mission_of(n: int, mission_type: MissionType = MissionType.MISSION) -> Mission:
    items = [MissionItem.waypoint(52.0 + i * 1e-5, 5.0 + i * 2e-5, 1.5, hold_s=i)
             for i in range(n)]
    return Mission(tuple(items), mission_type)


def started_upload(n: int = 3, mission_type: MissionType = MissionType.MISSION,
                   config: TransferConfig = CONFIG) -> tuple[MissionTransfer, Mission]:
    transfer = MissionTransfer(config, 1, 1)
    mission = mission_of(n, mission_type)
    transfer.start_upload(mission, 0.0)
    return transfer, mission


def types(messages) -> list[str]:
    return [m.get_type() for m in messages]


def terminal(events):
    return [e for e in events if isinstance(e, (TransferComplete, TransferFailed))]


# -- upload -----------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["MISSION_REQUEST", "MISSION_REQUEST_INT"])
def test_upload_answers_both_request_kinds_with_item_int(kind: str) -> None:
    transfer, mission = started_upload(3)
    (count,) = transfer.messages_to_send()
    assert count.get_type() == "MISSION_COUNT" and count.count == 3
    assert (count.target_system, count.target_component) == (1, 1)
    for seq in range(3):
        transfer.receive(request(seq, kind), 0.1 * seq)
        (item,) = transfer.messages_to_send()
        assert item.get_type() == "MISSION_ITEM_INT"
        assert item.seq == seq and item.current == 0 and item.mission_type == 0
        assert item.x == round(mission.items[seq].lat_deg * 1e7)
        assert item.y == round(mission.items[seq].lon_deg * 1e7)
    assert terminal(transfer.events()) == []  # all items sent, but no ACK yet
    assert transfer.state is TransferState.BUSY
    transfer.receive(ack(0), 0.5)
    (done,) = terminal(transfer.events())
    assert done == TransferComplete(Operation.UPLOAD, MissionType.MISSION, count=3)
    assert transfer.state is TransferState.IDLE and transfer.next_deadline_s() is None


def test_upload_reports_requests_and_progress_in_order() -> None:
    transfer, _ = started_upload(2)
    transfer.receive(request(0), 0.1)
    transfer.receive(request(1), 0.2)
    transfer.receive(ack(0), 0.3)
    events = transfer.events()
    assert events[:4] == [
        Progress(Operation.UPLOAD, MissionType.MISSION, 0, 2),
        ItemRequested(MissionType.MISSION, 0, 2),
        Progress(Operation.UPLOAD, MissionType.MISSION, 1, 2),
        ItemRequested(MissionType.MISSION, 1, 2),
    ]
    assert events[4] == Progress(Operation.UPLOAD, MissionType.MISSION, 2, 2)
    assert isinstance(events[5], TransferComplete)


def test_expected_message_is_what_the_next_expected_request_gets() -> None:
    transfer, _ = started_upload(3)
    transfer.messages_to_send()
    for seq in range(3):
        expected = transfer.expected_message()
        assert expected is not None and expected.seq == seq
        transfer.receive(request(seq), 0.1 * (seq + 1))
        (sent,) = transfer.messages_to_send()
        assert sent is expected  # the very object, so a link's packing of it can be used
    assert transfer.expected_message() is None  # only the ACK is to come
    transfer.receive(ack(0), 0.5)
    assert transfer.expected_message() is None
    transfer.start_download(MissionType.MISSION, 1.0)
    assert transfer.expected_message() is None  # a download's next request depends on replies


def test_expected_message_changes_nothing() -> None:
    asked, _ = started_upload(2)
    quiet, _ = started_upload(2)
    for _ in range(5):
        asked.expected_message()
    for transfer in (asked, quiet):
        transfer.receive(request(0), 0.1)
        transfer.handle_timer(5.0)  # the item's resend
    assert types(asked.messages_to_send()) == types(quiet.messages_to_send()) == [
        "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM_INT"]
    assert asked.events() == quiet.events()
    assert asked.next_deadline_s() == quiet.next_deadline_s()


def test_upload_ignores_an_accepted_before_the_last_item_was_sent() -> None:
    transfer, _ = started_upload(3)
    transfer.receive(request(0), 0.1)
    transfer.receive(ack(0), 0.2)  # e.g. a late duplicate of an earlier transfer's ACK
    assert terminal(transfer.events()) == []
    assert transfer.state is TransferState.BUSY


def test_lost_first_request_resends_count_at_the_deadline() -> None:
    transfer, _ = started_upload(3)
    transfer.messages_to_send()
    deadline = transfer.next_deadline_s()
    assert deadline == pytest.approx(CONFIG.operation_timeout_s)
    transfer.handle_timer(deadline - 1e-3)  # early: nothing
    assert transfer.messages_to_send() == []
    transfer.handle_timer(deadline)
    assert types(transfer.messages_to_send()) == ["MISSION_COUNT"]
    assert transfer.next_deadline_s() == pytest.approx(2 * CONFIG.operation_timeout_s)


def test_lost_item_is_resent_at_the_deadline() -> None:
    transfer, _ = started_upload(3)
    transfer.messages_to_send()
    transfer.receive(request(1), 0.0)
    first = transfer.messages_to_send()
    transfer.handle_timer(transfer.next_deadline_s())
    (again,) = transfer.messages_to_send()
    assert again.get_type() == "MISSION_ITEM_INT" and again.seq == first[0].seq == 1


def test_duplicate_request_is_answered_once_but_a_later_rerequest_again() -> None:
    transfer, _ = started_upload(3)
    transfer.messages_to_send()
    transfer.receive(request(0), 1.0)
    transfer.receive(request(0), 1.001)  # the link duplicated it
    assert types(transfer.messages_to_send()) == ["MISSION_ITEM_INT"]
    transfer.receive(request(0), 2.0)  # the vehicle asking again after ~1 s
    assert types(transfer.messages_to_send()) == ["MISSION_ITEM_INT"]


def test_out_of_order_request_is_answered_with_that_item() -> None:
    transfer, _ = started_upload(3)
    transfer.messages_to_send()
    transfer.receive(request(1), 0.1)
    transfer.receive(request(0), 0.2)  # a delayed earlier request
    assert [m.seq for m in transfer.messages_to_send()] == [1, 0]
    transfer.receive(request(7), 0.3)  # beyond the mission: nothing to send
    assert transfer.messages_to_send() == []


def test_vehicle_that_stops_answering_fails_with_timeout_after_the_retries() -> None:
    config = TransferConfig(max_retries=3)
    transfer, _ = started_upload(3, config=config)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.messages_to_send()
    resends = 0
    while transfer.state is TransferState.BUSY:
        transfer.handle_timer(transfer.next_deadline_s())
        resends += len(transfer.messages_to_send())
    assert resends == 3
    (failed,) = terminal(transfer.events())
    assert failed.result is MissionResult.TIMEOUT and not failed.by_vehicle
    assert not failed.maybe_completed  # the last item never went out
    error = failed.error()
    assert isinstance(error, TransferTimeoutError) and isinstance(error, TimeoutError)
    assert error.kind is ErrorKind.LINK and "item 0 of 3" in str(error)


def test_no_success_without_the_final_accepted() -> None:
    transfer, _ = started_upload(2)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.receive(request(1), 0.1)
    while transfer.state is TransferState.BUSY:  # the final ACK never comes
        transfer.handle_timer(transfer.next_deadline_s())
    events = transfer.events()
    assert not any(isinstance(e, TransferComplete) for e in events)
    (failed,) = terminal(events)
    assert failed.result is MissionResult.TIMEOUT and failed.maybe_completed


def test_lost_final_ack_then_error_to_resent_item_is_maybe_completed() -> None:
    transfer, _ = started_upload(2)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.receive(request(1), 0.1)
    transfer.handle_timer(transfer.next_deadline_s())  # the ACK was lost: resend item 1
    assert [m.seq for m in transfer.messages_to_send()][-1] == 1
    transfer.receive(ack(MissionResult.ERROR), 1.7)  # ArduPilot: no upload in progress
    assert terminal(transfer.events()) == []  # a late ACCEPTED may still come
    transfer.handle_timer(transfer.next_deadline_s())
    assert transfer.messages_to_send() == []  # resending would only bring more ERRORs
    (failed,) = terminal(transfer.events())
    assert failed.maybe_completed and failed.result is MissionResult.ERROR
    assert isinstance(failed.error(), TransferTimeoutError)
    assert "read it back" in failed.reason


def test_error_overtaking_a_late_accepted_still_completes() -> None:
    transfer, _ = started_upload(2)
    transfer.receive(request(0), 0.0)
    transfer.receive(request(1), 0.1)
    transfer.receive(request(0), 0.2)  # a stale duplicate request: item 0 sent again
    transfer.receive(ack(MissionResult.ERROR), 0.3)  # the vehicle had already finished
    transfer.receive(ack(MissionResult.ACCEPTED), 0.4)  # ... and its ACCEPTED arrives late
    assert isinstance(terminal(transfer.events())[0], TransferComplete)


def test_error_before_the_last_item_is_a_rejection() -> None:
    transfer, _ = started_upload(3)
    transfer.receive(request(0), 0.0)
    transfer.receive(ack(MissionResult.ERROR), 0.1)
    (failed,) = terminal(transfer.events())
    assert failed.reason == "vehicle rejected item 0: MAV_MISSION_ERROR"
    assert not failed.maybe_completed


def test_invalid_sequence_nack_is_not_terminal() -> None:
    transfer, _ = started_upload(2)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.receive(ack(MissionResult.INVALID_SEQUENCE), 0.1)
    assert transfer.events()[-1] == VehicleNack(Operation.UPLOAD, MissionType.MISSION,
                                                MissionResult.INVALID_SEQUENCE)
    transfer.receive(request(1), 0.2)
    transfer.receive(ack(0), 0.3)
    assert isinstance(terminal(transfer.events())[0], TransferComplete)


def test_rejected_item_names_the_item_and_the_result() -> None:
    transfer, _ = started_upload(20)
    transfer.messages_to_send()
    for seq in range(18):
        transfer.receive(request(seq), seq * 0.01)
    transfer.receive(ack(MissionResult.INVALID_PARAM1), 0.5)
    (failed,) = terminal(transfer.events())
    error = failed.error()
    assert str(error) == "vehicle rejected item 17: MAV_MISSION_INVALID_PARAM1"
    assert isinstance(error, VehicleRejectedError) and error.kind is ErrorKind.VEHICLE_REJECTED
    assert error.result is MissionResult.INVALID_PARAM1 and error.seq == 17
    assert transfer.state is TransferState.FAILED


def test_failed_transfer_refuses_to_start_again_and_ignores_input() -> None:
    transfer, _ = started_upload(1)
    transfer.messages_to_send()
    transfer.receive(ack(MissionResult.NO_SPACE), 0.1)
    (failed,) = terminal(transfer.events())
    assert "upload of 1 items: MAV_MISSION_NO_SPACE" in failed.reason
    for start in (lambda: transfer.start_upload(mission_of(1), 1.0),
                  lambda: transfer.start_download(MissionType.MISSION, 1.0),
                  lambda: transfer.start_clear(MissionType.MISSION, 1.0),
                  lambda: transfer.start_set_current(1, 1.0)):
        with pytest.raises(TransferStateError, match="failed"):
            start()
    transfer.receive(request(0), 1.0)  # a late request: not answered
    transfer.handle_timer(100.0)
    transfer.cancel(100.0)  # nothing running: a no-op, so cleanup code may always call it
    assert transfer.messages_to_send() == [] and transfer.events() == []
    assert transfer.state is TransferState.FAILED and transfer.next_deadline_s() is None


def test_starting_while_busy_is_refused() -> None:
    transfer, _ = started_upload(1)
    with pytest.raises(TransferStateError, match="running"):
        transfer.start_download(MissionType.MISSION, 0.1)


@pytest.mark.parametrize("spoof", [
    {"src_system": 42}, {"src_component": 99},
])
def test_messages_from_other_ids_change_nothing(spoof: dict) -> None:
    transfer, _ = started_upload(1)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.messages_to_send()
    transfer.events()
    deadline = transfer.next_deadline_s()
    transfer.receive(ack(0, **spoof), 0.1)
    transfer.receive(ack(MissionResult.DENIED, **spoof), 0.1)
    transfer.receive(request(0, **spoof), 0.1)
    assert transfer.events() == [] and transfer.messages_to_send() == []
    assert transfer.state is TransferState.BUSY and transfer.next_deadline_s() == deadline


def test_messages_for_another_gcs_or_mission_type_are_ignored() -> None:
    transfer, _ = started_upload(1)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.messages_to_send()
    transfer.events()
    transfer.receive(ack(MissionResult.DENIED, target=(254, 190)), 0.1)  # to another GCS
    transfer.receive(ack(0, mission_type=MissionType.FENCE), 0.1)
    transfer.receive(request(0, mission_type=MissionType.RALLY), 0.1)
    assert transfer.events() == [] and transfer.messages_to_send() == []
    transfer.receive(ack(0, target=(0, 0)), 0.2)  # broadcast target: ours
    assert isinstance(terminal(transfer.events())[0], TransferComplete)


@pytest.mark.parametrize("mission_type", [MissionType.FENCE, MissionType.RALLY])
def test_upload_of_fence_and_rally_types(mission_type: MissionType) -> None:
    transfer, _ = started_upload(2, mission_type)
    (count,) = transfer.messages_to_send()
    assert count.mission_type == mission_type
    transfer.receive(request(0), 0.0)  # a mission-type request: not ours
    assert transfer.messages_to_send() == []
    transfer.receive(request(0, mission_type=mission_type), 0.0)
    transfer.receive(request(1, mission_type=mission_type), 0.1)
    assert [(m.seq, m.mission_type) for m in transfer.messages_to_send()] == [
        (0, mission_type), (1, mission_type)]
    transfer.receive(ack(MissionResult.INVALID_PARAM1, mission_type=mission_type), 0.2)
    (failed,) = terminal(transfer.events())
    word = "fence" if mission_type == MissionType.FENCE else "rally"
    assert failed.reason == f"vehicle rejected {word} item 1: MAV_MISSION_INVALID_PARAM1"


def test_empty_upload_completes_on_accepted() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_upload(Mission(()), 0.0)
    assert transfer.messages_to_send()[0].count == 0
    transfer.receive(ack(0), 0.1)
    assert isinstance(terminal(transfer.events())[0], TransferComplete)


def test_cancel_upload_tells_the_vehicle() -> None:
    transfer, _ = started_upload(3)
    transfer.messages_to_send()
    transfer.receive(request(0), 0.0)
    transfer.messages_to_send()
    transfer.cancel(0.1)
    (cancel,) = transfer.messages_to_send()
    assert cancel.get_type() == "MISSION_ACK"
    assert cancel.type == MissionResult.OPERATION_CANCELLED and cancel.target_system == 1
    (failed,) = terminal(transfer.events())
    assert failed.result is MissionResult.OPERATION_CANCELLED and not failed.by_vehicle
    error = failed.error()
    assert isinstance(error, TransferCancelledError) and error.kind is ErrorKind.INTERRUPTED


def test_vehicle_cancelling_is_a_link_failure() -> None:
    transfer, _ = started_upload(3)
    transfer.receive(request(0), 0.0)
    transfer.receive(ack(MissionResult.OPERATION_CANCELLED), 8.0)
    (failed,) = terminal(transfer.events())
    assert failed.by_vehicle and isinstance(failed.error(), TransferTimeoutError)
    assert "cancelled" in failed.reason


def test_stall_bound_ends_an_upload_that_never_progresses() -> None:
    config = TransferConfig(stall_timeout_s=5.0)
    transfer, _ = started_upload(3, config=config)
    transfer.receive(request(0), 0.0)
    now = 0.0
    while transfer.state is TransferState.BUSY and now < 60:
        now = transfer.next_deadline_s()
        transfer.handle_timer(now)
        if transfer.state is TransferState.BUSY:  # alive, never moving on
            transfer.receive(ack(MissionResult.INVALID_SEQUENCE), now)
    (failed,) = terminal(transfer.events())
    assert failed.result is MissionResult.TIMEOUT and now == pytest.approx(5.0)


# -- download ---------------------------------------------------------------------------------

def item_int(seq: int, lat: float, mission_type: int = 0, frame: int = 3):
    return from_vehicle(mavlink2.MAVLink_mission_item_int_message(
        *GCS, seq, frame, 16, 0, 1, 2.0, 0.0, 0.0, 0.0, round(lat * 1e7), 50000000, 1.25,
        mission_type))


def count_message(n: int, mission_type: int = 0):
    return from_vehicle(mavlink2.MAVLink_mission_count_message(*GCS, n, mission_type))


def test_download_requests_each_item_with_request_int_and_acks() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.MISSION, 0.0, home_seq0=True)
    assert types(transfer.messages_to_send()) == ["MISSION_REQUEST_LIST"]
    transfer.receive(count_message(2), 0.1)
    (req,) = transfer.messages_to_send()
    assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 0
    transfer.receive(item_int(0, 52.1), 0.2)
    assert transfer.messages_to_send()[0].seq == 1
    transfer.receive(item_int(1, 52.1234567), 0.3)
    (final,) = transfer.messages_to_send()
    assert final.get_type() == "MISSION_ACK" and final.type == MissionResult.ACCEPTED
    (done,) = terminal(transfer.events())
    assert done.mission is not None and done.mission.home_seq0 and done.count == 2
    assert done.mission.items[1].lat_deg == pytest.approx(52.1234567, abs=1e-12)
    assert done.mission.items[1].param1 == 2.0 and done.mission.items[1].frame == 3


def test_download_accepts_legacy_mission_item() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.MISSION, 0.0)
    transfer.receive(count_message(1), 0.1)
    transfer.receive(from_vehicle(mavlink2.MAVLink_mission_item_message(
        *GCS, 0, 3, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 52.5, 5.25, 3.0, 0)), 0.2)
    (done,) = terminal(transfer.events())
    assert done.mission.items[0].lat_deg == pytest.approx(52.5) and not done.mission.home_seq0


def test_download_rerequests_a_lost_item_and_drops_duplicates() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.FENCE, 0.0)
    transfer.messages_to_send()
    transfer.handle_timer(transfer.next_deadline_s())  # COUNT lost: ask for the list again
    assert types(transfer.messages_to_send()) == ["MISSION_REQUEST_LIST"]
    transfer.receive(count_message(2, MissionType.FENCE), 1.6)
    transfer.receive(count_message(2, MissionType.FENCE), 1.61)  # answer to the first list
    assert [m.seq for m in transfer.messages_to_send()] == [0]
    deadline = transfer.next_deadline_s()
    assert deadline == pytest.approx(1.6 + CONFIG.item_timeout_s)
    transfer.handle_timer(deadline)  # item 0 lost
    assert [m.seq for m in transfer.messages_to_send()] == [0]
    transfer.receive(item_int(0, 52.0, MissionType.FENCE), 2.0)
    transfer.receive(item_int(0, 52.0, MissionType.FENCE), 2.01)  # duplicate: dropped
    assert [m.seq for m in transfer.messages_to_send()] == [1]
    transfer.receive(item_int(1, 52.0, MissionType.FENCE), 2.1)
    (done,) = terminal(transfer.events())
    assert done.count == 2 and done.mission.mission_type == MissionType.FENCE


def test_download_of_an_empty_list() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.RALLY, 0.0, home_seq0=True)
    transfer.receive(count_message(0, MissionType.RALLY), 0.1)
    assert types(transfer.messages_to_send())[-1] == "MISSION_ACK"
    (done,) = terminal(transfer.events())
    assert done.mission == Mission((), MissionType.RALLY)


def test_download_denied_during_another_upload() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.MISSION, 0.0)
    transfer.receive(ack(MissionResult.DENIED), 0.1)
    (failed,) = terminal(transfer.events())
    assert failed.reason == "vehicle refused the mission download: MAV_MISSION_DENIED"
    assert isinstance(failed.error(), VehicleRejectedError)


def test_download_fails_if_the_count_changes() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.MISSION, 0.0)
    transfer.receive(count_message(3), 0.1)
    transfer.receive(count_message(5), 0.2)
    (failed,) = terminal(transfer.events())
    assert failed.result is MissionResult.ERROR and "changed" in failed.reason


def test_download_cancel_sends_cancelled_ack() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.MISSION, 0.0)
    transfer.receive(count_message(3), 0.1)
    transfer.messages_to_send()
    transfer.cancel(0.2)
    (cancel,) = transfer.messages_to_send()
    assert cancel.get_type() == "MISSION_ACK" and cancel.type == 15


def test_download_of_an_unusable_item_fails() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_download(MissionType.MISSION, 0.0)
    transfer.receive(count_message(1), 0.1)
    transfer.receive(item_int(0, 95.0), 0.2)  # latitude out of range
    (failed,) = terminal(transfer.events())
    assert failed.by_vehicle and failed.seq == 0 and "unusable" in failed.reason


# -- clear and set current --------------------------------------------------------------------

def test_clear_retries_then_completes() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_clear(MissionType.FENCE, 0.0)
    (clear,) = transfer.messages_to_send()
    assert clear.get_type() == "MISSION_CLEAR_ALL" and clear.mission_type == 1
    transfer.handle_timer(transfer.next_deadline_s())
    assert types(transfer.messages_to_send()) == ["MISSION_CLEAR_ALL"]
    transfer.receive(ack(0, mission_type=MissionType.MISSION), 1.6)  # another list: not ours
    assert terminal(transfer.events()) == []
    transfer.receive(ack(0, mission_type=MissionType.FENCE), 1.7)
    assert terminal(transfer.events()) == [
        TransferComplete(Operation.CLEAR, MissionType.FENCE)]


def test_clear_refused() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_clear(MissionType.MISSION, 0.0)
    transfer.receive(ack(MissionResult.ERROR), 0.1)
    (failed,) = terminal(transfer.events())
    assert failed.reason == "vehicle refused to clear the mission: MAV_MISSION_ERROR"


def command_ack(result: int):
    return from_vehicle(mavlink2.MAVLink_command_ack_message(224, result, 0, 0, *GCS))


def test_set_current_with_the_command() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_set_current(4, 0.0)
    (command,) = transfer.messages_to_send()
    assert command.get_type() == "COMMAND_LONG" and command.command == 224
    assert command.param1 == 4.0 and command.confirmation == 0
    transfer.handle_timer(transfer.next_deadline_s())
    assert transfer.messages_to_send()[0].confirmation == 1
    transfer.receive(command_ack(0), 1.6)
    assert terminal(transfer.events()) == [
        TransferComplete(Operation.SET_CURRENT, MissionType.MISSION, seq=4)]


def test_set_current_falls_back_to_mission_set_current() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_set_current(2, 0.0)
    transfer.messages_to_send()
    transfer.receive(command_ack(3), 0.1)  # MAV_RESULT_UNSUPPORTED
    (legacy,) = transfer.messages_to_send()
    assert legacy.get_type() == "MISSION_SET_CURRENT" and legacy.seq == 2
    transfer.receive(from_vehicle(mavlink2.MAVLink_mission_current_message(1)), 0.2)
    assert terminal(transfer.events()) == []
    transfer.receive(from_vehicle(mavlink2.MAVLink_mission_current_message(2)), 0.3)
    assert terminal(transfer.events())[0].seq == 2


def test_set_current_denied() -> None:
    transfer = MissionTransfer(CONFIG, 1, 1)
    transfer.start_set_current(9, 0.0)
    transfer.receive(command_ack(2), 0.1)
    (failed,) = terminal(transfer.events())
    assert failed.result is MissionResult.DENIED
    assert failed.reason == "vehicle refused to make item 9 current: MAV_RESULT_DENIED"


# -- configuration and surface ----------------------------------------------------------------

def test_config_defaults_are_the_mavlink_spec() -> None:
    assert (CONFIG.operation_timeout_s, CONFIG.item_timeout_s, CONFIG.max_retries) == (
        1.5, 0.25, 5)


@pytest.mark.parametrize("bad", [
    {"operation_timeout_s": 0}, {"item_timeout_s": -1.0}, {"max_retries": -1},
    {"stall_timeout_s": math.inf}, {"max_retries": 1.5},
])
def test_config_rejects_bad_values(bad: dict) -> None:
    with pytest.raises(ValueError):
        TransferConfig(**bad)


def test_transfer_errors_carry_kinds_not_exit_codes() -> None:
    assert protocol_errors.TransferTimeoutError.kind is ErrorKind.LINK
    assert protocol_errors.VehicleRejectedError.kind is ErrorKind.VEHICLE_REJECTED
    assert protocol_errors.TransferCancelledError.kind is ErrorKind.INTERRUPTED
    assert protocol_errors.TransferStateError.kind is None  # a caller's bug
    assert not hasattr(protocol_errors.TransferError, "exit_code")


def test_transfer_rejects_bad_ids() -> None:
    with pytest.raises(ValueError):
        MissionTransfer(CONFIG, 0, 1)
    with pytest.raises(ValueError):
        MissionTransfer(CONFIG, 1, 300)


def test_public_surface() -> None:
    import rover_nfs.protocol as protocol

    assert sorted(protocol.__all__) == sorted([
        "Event", "ItemRequested", "MissionResult", "MissionTransfer", "Operation", "Progress",
        "TransferCancelledError", "TransferComplete", "TransferConfig", "TransferError",
        "TransferFailed", "TransferState", "TransferStateError", "TransferTimeoutError",
        "VehicleNack", "VehicleRejectedError",
        # MAVFTP and ArduPilot's @MISSION files
        "FtpClient", "FtpComplete", "FtpConfig", "FtpEvent", "FtpFailed", "FtpOpcode",
        "FtpOperation", "FtpPayload", "FtpProgress", "FtpStats", "MissionFileError", "NakError",
        "crc32_ardupilot", "decode_mission_file", "encode_mission_file", "mission_file_path",
    ])
