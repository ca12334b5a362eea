"""The link's one loop (``rover_nfs.link.loop.drive``) on a test clock: heartbeats, deadlines,
Ctrl-C; and the whole ground side (discovery, transfers, parameters, the run) driven by it
against the simulated rover in memory, with no socket and no sleeping."""

from __future__ import annotations

from collections import deque
from typing import Any

import pytest
from memory_vehicle import MemoryConnection, TestClock, memory_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import VehicleLink, find_vehicle
from rover_nfs.link.loop import Heartbeat, drive
from rover_nfs.mission import Frame, Mission, MissionItem
from rover_nfs.run import FieldRun, RunConfig


class Script:
    """A connection that delivers scripted messages at given times, on a test clock."""

    url = "script:"

    def __init__(self, clock: TestClock, arrivals: list[tuple[float, Any]]) -> None:
        self.clock = clock
        self.arrivals = deque(sorted(arrivals, key=lambda a: a[0]))
        self.sent: list[tuple[float, str]] = []
        self.waits = 0

    def send(self, message: Any) -> None:
        self.sent.append((self.clock.now_s, message.get_type()))

    def receive(self, until_s: float) -> Any | None:
        self.waits += 1
        if self.arrivals and self.arrivals[0][0] <= until_s:
            at_s, message = self.arrivals.popleft()
            self.clock.advance_to(at_s)
            return message
        self.clock.advance_to(until_s)
        return None


class Timer:
    """A machine that pings at 0.5 s intervals and ends at ``end_s`` (or when cancelled)."""

    def __init__(self, end_s: float, *, interrupt_at_s: float | None = None) -> None:
        self.end_s = end_s
        self.next_s = 0.0
        self.out: list[Any] = []
        self.done = False
        self.cancelled_at: float | None = None
        self.received: list[float] = []
        self.interrupt_at_s = interrupt_at_s

    @property
    def finished(self) -> bool:
        return self.done

    def messages_to_send(self) -> list[Any]:
        out, self.out = self.out, []
        return out

    def events(self) -> list[Any]:
        return []

    def receive(self, message: Any, now_s: float) -> None:
        self.received.append(now_s)

    def handle_timer(self, now_s: float) -> None:
        if self.interrupt_at_s is not None and now_s >= self.interrupt_at_s:
            self.interrupt_at_s = None
            raise KeyboardInterrupt
        if now_s >= self.end_s:
            self.done = True
        elif now_s >= self.next_s:
            self.out.append(mavlink2.MAVLink_system_time_message(0, 0))
            self.next_s = now_s + 0.5

    def next_deadline_s(self) -> float | None:
        return min(self.next_s, self.end_s)

    def cancel(self, now_s: float) -> None:
        self.cancelled_at = now_s
        self.out.append(mavlink2.MAVLink_statustext_message(6, b"bye"))
        self.done = True


def test_the_loop_keeps_the_heartbeat_and_the_machines_deadlines_on_the_clock() -> None:
    clock = TestClock()
    timer = Timer(end_s=3.2)
    text = mavlink2.MAVLink_statustext_message(6, b"hello")
    connection = Script(clock, [(1.25, text)])
    interrupted = drive(connection, timer, clock=clock)
    assert not interrupted and timer.finished
    beats = [t for t, kind in connection.sent if kind == "HEARTBEAT"]
    pings = [t for t, kind in connection.sent if kind == "SYSTEM_TIME"]
    assert beats == [0.0, 1.0, 2.0, 3.0]
    assert pings == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    assert timer.received == [1.25]
    assert clock.now_s == pytest.approx(3.2)
    assert connection.waits < 20  # woken at deadlines, not spinning


def test_ctrl_c_cancels_the_machine_and_a_second_one_gives_up() -> None:
    clock = TestClock()
    timer = Timer(end_s=10.0, interrupt_at_s=1.0)
    connection = Script(clock, [])
    interrupt = drive(connection, timer, clock=clock)
    assert isinstance(interrupt, KeyboardInterrupt)
    assert timer.cancelled_at == pytest.approx(1.0)
    assert connection.sent[-1][1] == "STATUSTEXT"  # its last words went out

    class Stubborn(Timer):
        def cancel(self, now_s: float) -> None:
            self.cancelled_at = now_s  # does not finish: a second Ctrl-C must end the loop
            self.interrupt_at_s = now_s

    stubborn = Stubborn(end_s=10.0, interrupt_at_s=1.0)
    other = TestClock()
    with pytest.raises(KeyboardInterrupt):
        drive(Script(other, []), stubborn, clock=other)
    assert stubborn.cancelled_at == pytest.approx(1.0)


def test_one_heartbeat_schedule_is_shared_by_loops_one_after_another() -> None:
    clock = TestClock()
    beat = Heartbeat()
    connection = Script(clock, [])
    drive(connection, Timer(end_s=0.7), clock=clock, heartbeat=beat)
    drive(connection, Timer(end_s=1.6), clock=clock, heartbeat=beat)
    beats = [t for t, kind in connection.sent if kind == "HEARTBEAT"]
    assert beats == pytest.approx([0.0, 1.0])  # not one more at the start of the second loop


def memory_link(clock: TestClock, **vehicle: Any) -> tuple[VehicleLink, Any]:
    rover = memory_vehicle(**vehicle)
    connection = MemoryConnection(rover, clock)
    beat = Heartbeat()
    info = find_vehicle(connection, timeout_s=5.0, clock=clock, heartbeat=beat)  # type: ignore[arg-type]
    return VehicleLink(connection, info, clock=clock, heartbeat=beat), rover  # type: ignore[arg-type]


def test_a_verified_upload_in_memory_on_a_test_clock(no_system_clock: None) -> None:
    clock = TestClock()
    link, rover = memory_link(clock)
    items = [MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=-35.3632, lon_deg=149.1652,
                         alt_m=584.0)]
    items += [MissionItem.waypoint(-35.3632 + i * 1e-5, 149.1652, 0.0) for i in range(1, 40)]
    report = link.upload(Mission(tuple(items), home_seq0=True), verify=True)
    assert report.verified and report.retries == 0
    stored = rover.missions.items(0)
    assert len(stored) == 40
    assert [s.lat_e7 for s in stored[1:]] == [round(i.lat_deg * 1e7) for i in items[1:]]
    # The memory link answers at once: the upload takes no time on the clock it was timed by.
    assert clock.reads > 0 and report.elapsed_s == 0.0


def test_a_whole_field_run_and_a_second_one_in_memory(no_system_clock: None) -> None:
    # Plan from where the rover stands, upload, verify, first item, arm, AUTO, drive, the end;
    # then back to the start on the same vehicle: simulated minutes, and no system clock read.
    map_ = load_example("paper")
    assert map_.origin is not None and map_.start is not None and map_.goal is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    clock = TestClock()
    link, rover = memory_link(clock, home=(float(lat), float(lon), map_.origin.alt_m),
                              params={"WP_RADIUS": 1.0})
    results = []
    with FieldRun(link, map_, clearance_m=1.0, run_config=RunConfig(ready_timeout_s=60)) as run:
        for goal in (map_.goal, map_.start):
            run.plan(goal=goal)
            run.upload()
            results.append(run.start())
    assert [r.outcome for r in results] == ["complete", "complete"], results
    assert clock.now_s > 100.0  # two 110 m drives at 2 m/s, in simulated time
    x, y = rover.unicycle.pose.x_east_m, rover.unicycle.pose.y_north_m
    assert abs(x) < 2.0 and abs(y) < 2.0  # back at the start (home-local)
