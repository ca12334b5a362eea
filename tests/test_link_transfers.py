"""Which transfer a link uses and how it copes with a vehicle that is not ready: the vehicle's
capabilities (``AUTOPILOT_VERSION``), the boot phase in which ArduPilot refuses missions, and
the choice between MAVFTP and the mission protocol; in memory, on a test clock."""

from __future__ import annotations

from collections import deque
from typing import Any

import pytest
from memory_vehicle import MemoryConnection, TestClock, memory_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.link.loop import drive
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
