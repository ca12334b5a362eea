"""Which transfer a link uses and how it copes with a vehicle that is not ready: the vehicle's
capabilities (``AUTOPILOT_VERSION``), the boot phase in which ArduPilot refuses missions, and
the choice between MAVFTP and the mission protocol; in memory, on a test clock."""

from __future__ import annotations

from collections import deque
from typing import Any

import pytest
from memory_vehicle import MemoryConnection, TestClock, memory_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind
from rover_nfs.link import FtpTransferError, VehicleLink, find_vehicle
from rover_nfs.link.loop import Heartbeat, drive
from rover_nfs.mission import Frame, Mission, MissionItem, first_difference
from rover_nfs.protocol import MissionResult, VehicleRejectedError
from rover_nfs.protocol.exchanges import CapabilityQuery

VEHICLE = (1, 1)


class Replies:
    """A connection that answers each message sent with what ``answer`` returns for it."""

    url = "replies:"

    def __init__(self, clock: TestClock, answer: Any) -> None:
        self.clock = clock
        self.answer = answer
        self.sent: list[Any] = []
        self.inbox: deque[Any] = deque()

    def send(self, message: Any) -> None:
        self.sent.append(message)
        for reply in self.answer(message):
            reply.pack(mavlink2.MAVLink(None, srcSystem=VEHICLE[0], srcComponent=VEHICLE[1]))
            self.inbox.append(reply)

    def receive(self, until_s: float) -> Any | None:
        if self.inbox:
            return self.inbox.popleft()
        self.clock.advance_to(until_s)
        return None


def _version(capabilities: int) -> Any:
    return mavlink2.MAVLink_autopilot_version_message(
        capabilities, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18)


def test_the_capabilities_of_the_simulated_rover_come_from_its_autopilot_version() -> None:
    clock = TestClock()
    connection = MemoryConnection(memory_vehicle(), clock)
    query = CapabilityQuery(VEHICLE, now_s=0.0, timeout_s=3.0, retry_interval_s=1.0)
    drive(connection, query, clock=clock)  # type: ignore[arg-type]
    assert query.error is None and query.result is not None
    assert query.result & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT


def test_a_vehicle_refusing_request_message_is_asked_the_older_way() -> None:
    def answer(message: Any) -> list[Any]:
        if message.get_type() != "COMMAND_LONG":
            return []
        if message.command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            return [mavlink2.MAVLink_command_ack_message(message.command,
                                                         mavlink2.MAV_RESULT_UNSUPPORTED)]
        return [mavlink2.MAVLink_command_ack_message(message.command, 0), _version(0x40)]

    clock = TestClock()
    connection = Replies(clock, answer)
    query = CapabilityQuery(VEHICLE, now_s=0.0, timeout_s=3.0, retry_interval_s=1.0)
    drive(connection, query, clock=clock)  # type: ignore[arg-type]
    assert query.result == 0x40
    commands = [m.command for m in connection.sent if m.get_type() == "COMMAND_LONG"]
    assert commands == [mavlink2.MAV_CMD_REQUEST_MESSAGE,
                        mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES]
    assert clock.now_s == 0.0  # asked again at once, not after the retry interval


@pytest.mark.parametrize("refuse_both", [True, False])
def test_no_capabilities_from_a_vehicle_that_refuses_or_stays_silent(refuse_both: bool) -> None:
    def answer(message: Any) -> list[Any]:
        if refuse_both and message.get_type() == "COMMAND_LONG":
            return [mavlink2.MAVLink_command_ack_message(message.command,
                                                         mavlink2.MAV_RESULT_UNSUPPORTED)]
        return []

    clock = TestClock()
    connection = Replies(clock, answer)
    query = CapabilityQuery(VEHICLE, now_s=0.0, timeout_s=3.0, retry_interval_s=1.0)
    drive(connection, query, clock=clock)  # type: ignore[arg-type]
    assert query.result is None and query.error is not None
    if refuse_both:
        assert "refused" in query.error and clock.now_s == 0.0
    else:
        assert "within 3 s" in query.error and clock.now_s == pytest.approx(3.0)
        requests = [m for m in connection.sent if m.get_type() == "COMMAND_LONG"]
        assert len(requests) == 3  # at 0, 1 and 2 s


# -- the link's choice of transfer, in memory ---------------------------------------------------

def _link(vehicle: Any, clock: TestClock, connection: Any = None,
          notes: list[str] | None = None) -> VehicleLink:
    connection = connection if connection is not None else MemoryConnection(vehicle, clock)
    beat = Heartbeat()
    info = find_vehicle(connection, timeout_s=5.0, clock=clock, heartbeat=beat)
    return VehicleLink(connection, info, clock=clock, heartbeat=beat,
                       notice=None if notes is None else notes.append)


def _mission(n: int) -> Mission:
    items = [MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=-35.3632, lon_deg=149.1652,
                         alt_m=584.0)]
    items += [MissionItem.waypoint(-35.3632 + i * 1e-5, 149.1652 + i * 2e-5, 0.0,
                                   hold_s=float(i % 3)) for i in range(1, n)]
    return Mission(tuple(items), home_seq0=True)


def _stored_matches(vehicle: Any, mission: Mission) -> bool:
    stored = vehicle.missions.items(0)
    return len(stored) == len(mission) and [s.lat_e7 for s in stored[1:]] == [
        round(i.lat_deg * 1e7) for i in mission.items[1:]]


class DropFtp(MemoryConnection):
    """Loses every MAVFTP message, both ways (a vehicle that advertises it and never answers),
    or (``replies_to``) only the vehicle's replies to those opcodes."""

    def __init__(self, vehicle: Any, clock: TestClock, *,
                 replies_to: frozenset[int] | None = None) -> None:
        super().__init__(vehicle, clock)
        self.replies_to = replies_to
        self.dropped = 0

    def send(self, message: Any) -> None:
        if message.get_type() == "FILE_TRANSFER_PROTOCOL" and self.replies_to is None:
            self.dropped += 1
            self.sent.append(message)
            return
        super().send(message)

    def receive(self, until_s: float) -> Any | None:
        while True:
            message = super().receive(until_s)
            if message is None or message.get_type() != "FILE_TRANSFER_PROTOCOL" or (
                    self.replies_to is not None
                    and bytes(message.payload)[5] not in self.replies_to):
                return message
            self.dropped += 1  # (payload byte 5: the opcode the reply answers)


def test_auto_uploads_by_ftp_to_a_vehicle_that_advertises_it(no_system_clock: None) -> None:
    clock = TestClock()
    vehicle = memory_vehicle()
    link = _link(vehicle, clock)
    assert link.ftp_advertised and link.uses_ftp("auto")
    mission = _mission(60)
    report = link.upload(mission)
    assert (report.transfer, report.acknowledged, report.verified) == ("MAVFTP", True, True)
    assert link.last_transfer == "MAVFTP" and _stored_matches(vehicle, mission)
    assert "(MAVFTP)" in report.summary
    back = link.download()
    assert link.last_transfer == "MAVFTP" and first_difference(mission, back) is None


def test_auto_uses_the_mission_protocol_without_ftp_and_ftp_alone_fails_clearly(
        no_system_clock: None) -> None:
    clock = TestClock()
    vehicle = memory_vehicle(ftp=False)
    notes: list[str] = []
    link = _link(vehicle, clock, notes=notes)
    assert not link.ftp_advertised
    mission = _mission(12)
    report = link.upload(mission)
    assert report.transfer == "mission protocol" and report.verified and notes == []
    with pytest.raises(FtpTransferError) as caught:
        link.upload(_mission(5), transfer="ftp")
    assert caught.value.kind is ErrorKind.LINK
    assert not caught.value.vehicle_copy_may_have_changed
    assert "@MISSION/mission.dat" in str(caught.value)
    assert _stored_matches(vehicle, mission)  # the failed attempt changed nothing


def test_auto_falls_back_when_ftp_fails_before_the_copy_could_change(
        no_system_clock: None) -> None:
    clock = TestClock()
    vehicle = memory_vehicle()
    notes: list[str] = []
    connection = DropFtp(vehicle, clock)
    link = _link(vehicle, clock, connection, notes)
    mission = _mission(20)
    started_s = clock.now_s
    report = link.upload(mission)
    assert report.transfer == "mission protocol" and report.verified
    assert _stored_matches(vehicle, mission) and connection.dropped > 0
    assert len(notes) == 1 and notes[0].endswith(
        "the vehicle's mission is unchanged: uploading by the mission protocol instead")
    assert clock.now_s - started_s < 60.0  # MAVFTP's retries are bounded


def test_a_lost_reply_to_the_close_is_settled_by_the_read_back(no_system_clock: None) -> None:
    clock = TestClock()
    vehicle = memory_vehicle()
    terminate_session = 1
    connection = DropFtp(vehicle, clock, replies_to=frozenset({terminate_session}))
    link = _link(vehicle, clock, connection)
    mission = _mission(30)
    report = link.upload(mission, transfer="ftp")
    assert connection.dropped >= 1
    assert (report.transfer, report.acknowledged, report.verified) == ("MAVFTP", False, True)
    assert report.summary.startswith("reply to the close lost; read-back matches")
    assert _stored_matches(vehicle, mission)


# -- a vehicle whose mission storage is not ready yet (ArduPilot's first seconds) ---------------

@pytest.mark.parametrize("transfer", ["mission", "ftp"])
def test_an_upload_right_after_boot_waits_for_the_storage(no_system_clock: None,
                                                         transfer: str) -> None:
    clock = TestClock()
    vehicle = memory_vehicle(storage_ready_s=2.5)
    notes: list[str] = []
    link = _link(vehicle, clock, notes=notes)
    mission = _mission(15)
    report = link.upload(mission, transfer=transfer)
    assert report.verified and _stored_matches(vehicle, mission)
    assert clock.now_s >= 2.5  # not before the storage was ready
    said = ("it said: Only 0 items are supported" if transfer == "mission"
            else "it kept only home of the file")
    assert notes == [f"the vehicle's mission storage is not ready yet ({said}): retrying for "
                     "up to 15 s"]


def test_storage_that_never_gets_ready_fails_clearly_within_the_bound(
        no_system_clock: None) -> None:
    clock = TestClock()
    vehicle = memory_vehicle(storage_ready_s=1e6)
    link = _link(vehicle, clock, notes=[])
    link.storage_wait_s = 5.0
    with pytest.raises(VehicleRejectedError) as caught:
        link.upload(_mission(15), transfer="mission")
    assert caught.value.result is MissionResult.NO_SPACE
    assert str(caught.value).endswith("(the vehicle said: Only 0 items are supported); still so "
                                      "after 5 s")
    assert 5.0 <= clock.now_s <= 8.0


class LoseOne(MemoryConnection):
    """Loses the ``nth`` request of ``opcode`` the ground sends; notes when each went out."""

    def __init__(self, vehicle: Any, clock: TestClock, opcode: int, nth: int) -> None:
        super().__init__(vehicle, clock)
        self.opcode = opcode
        self.nth = nth
        self.sent_at: list[float] = []

    def send(self, message: Any) -> None:
        if message.get_type() == "FILE_TRANSFER_PROTOCOL" and bytes(message.payload)[3] == (
                self.opcode):  # (payload byte 3: the opcode)
            self.sent_at.append(self.clock.now_s)
            if len(self.sent_at) == self.nth:
                self.sent.append(message)
                return
        super().send(message)


def test_what_one_ftp_read_measured_the_next_starts_from(no_system_clock: None) -> None:
    # The second read-back's first request (OpenFileRO) lost: it is sent again after the
    # timeout the first read measured (the floor, 0.2 s, on a link in memory), not after the
    # 1 s a client waits before it has measured anything.
    clock = TestClock()
    vehicle = memory_vehicle()
    open_read_only = 4
    connection = LoseOne(vehicle, clock, open_read_only, nth=2)
    link = _link(vehicle, clock, connection)
    assert link.upload(_mission(20), transfer="ftp").verified
    assert link.upload(_mission(30), transfer="ftp").verified
    assert len(connection.sent_at) == 3
    assert connection.sent_at[2] - connection.sent_at[1] == pytest.approx(0.2)
