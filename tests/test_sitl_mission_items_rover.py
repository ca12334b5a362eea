"""The simulated rover runs the items of a route through goals (and a user's own missions) as
ArduPilot Rover does (``Rover/mode_auto.cpp``, ``AP_Mission.cpp``, checked against Rover SITL):
a waypoint with a hold is stopped at, reached once the rover stands there, held whole seconds,
reported reached when the hold is over; a loiter is always stopped at; a delay stops the rover
for more than its time; ``DO_JUMP`` says each jump, starts its count again once used up (an
inner loop runs in full on each outer turn), and ends the mission on a target that is no item;
``DO_CHANGE_SPEED`` below ``AR_WPNAV_SPEED_MIN`` is ignored.

The executor is driven directly, on explicit time, with the rover's own kinematics: positions
are local metres (``lat_e7`` north, ``lon_e7`` east, in millimetres).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sitl.codec import mavlink
from sitl.kinematics import LegCommand, MotionLimits, Pose, Unicycle
from sitl.mission_items import StoredItem
from sitl.navigation import MissionExecutor, NavContext

C = mavlink
DT_S = 0.02  # Rover's 50 Hz


def item(command: int, *params: float, at: tuple[float, float] = (0.0, 0.0)) -> StoredItem:
    p = (*params, 0.0, 0.0, 0.0, 0.0)[:4]
    return StoredItem(command, 3, (p[0], p[1], p[2], p[3]), int(at[1] * 1000),
                      int(at[0] * 1000), 0.0)


def waypoint(x: float, y: float, hold_s: float = 0.0) -> StoredItem:
    return item(C.MAV_CMD_NAV_WAYPOINT, hold_s, at=(x, y))


HOME = item(C.MAV_CMD_NAV_WAYPOINT)


@dataclass
class Drive:
    """What the vehicle said and reported, with the time and where it stood."""

    texts: list[tuple[float, str, Pose]] = field(default_factory=list)
    reached: list[tuple[float, int]] = field(default_factory=list)
    speeds: list[float] = field(default_factory=list)
    complete_s: float | None = None

    def said(self, words: str) -> tuple[float, Pose]:
        return next((t, pose) for t, text, pose in self.texts if text == words)

    def reached_s(self, seq: int) -> float:
        return next(t for t, s in self.reached if s == seq)


def drive(items: list[StoredItem], *, for_s: float = 120.0, wp_radius_m: float = 2.0) -> Drive:
    ctx = NavContext(wp_radius_m=wp_radius_m, speed_m_s=2.0, accel_max_m_s2=1.0,
                     home_xy=(0.0, 0.0), to_local=lambda lat, lon: (lon / 1000, lat / 1000))
    rover = Unicycle(Pose(heading_deg=90.0), MotionLimits())
    executor = MissionExecutor()
    out = Drive()

    def note(messages: list[Any], now_s: float) -> None:
        for message in messages:
            kind = message.get_type()
            if kind == "STATUSTEXT":
                out.texts.append((now_s, message.text, rover.pose))
                if message.text == "Mission Complete":
                    out.complete_s = now_s
            elif kind == "MISSION_ITEM_REACHED":
                out.reached.append((now_s, int(message.seq)))

    now_s = 0.0
    note(executor.start(items, now_s, rover.pose, ctx), now_s)
    while now_s < for_s and out.complete_s is None:
        command, messages = executor.update(items, now_s, rover.pose, ctx)
        note(messages, now_s)
        out.speeds.append(executor.speed_override_m_s or ctx.speed_m_s)
        rover.step(DT_S, command or LegCommand(rover.pose.heading_deg, 0.0))
        now_s = round(now_s + DT_S, 9)
    return out


def test_a_waypoint_with_a_hold_is_stood_at_for_whole_seconds_then_reported() -> None:
    run = drive([HOME, waypoint(20.0, 0.0, hold_s=2.7), waypoint(40.0, 0.0)])
    arrived_s, pose = run.said("Reached waypoint #1. Loiter for 2 seconds")
    assert pose.speed_m_s <= 0.3 and abs(pose.x_east_m - 20.0) <= 2.0
    held_s = run.reached_s(1) - arrived_s
    assert 2.0 <= held_s <= 2.0 + 2 * DT_S  # whole seconds, as Rover keeps a hold
    assert [seq for _t, seq in run.reached] == [1, 2]


def test_a_negative_hold_is_none_and_a_plain_waypoint_is_passed_at_speed() -> None:
    run = drive([HOME, waypoint(20.0, 0.0, hold_s=-5.0), waypoint(40.0, 0.0)])
    _t, pose = run.said("Reached waypoint #1")
    assert pose.speed_m_s > 1.0  # turned for the next one within WP_RADIUS, not stopped
    assert not any("Loiter" in text for _t, text, _p in run.texts)


def test_a_loiter_is_always_stopped_at_and_says_when_it_is_over() -> None:
    run = drive([HOME, item(C.MAV_CMD_NAV_LOITER_TIME, 0.0, at=(0.0, 20.0)),
                 waypoint(40.0, 0.0)])
    _t, pose = run.said("Reached waypoint #1")
    assert pose.speed_m_s <= 0.3
    assert run.said("Finished active loiter")[0] >= _t


def test_a_delay_stops_the_rover_for_more_than_its_time() -> None:
    run = drive([HOME, waypoint(10.0, 0.0), item(C.MAV_CMD_NAV_DELAY, 1.5),
                 waypoint(20.0, 0.0)])
    started_s, _pose = run.said("Delaying 1 sec")
    assert run.reached_s(2) - started_s > 1.5
    assert run.said("Mission: 2 Delay")[0] == started_s


def test_a_jump_says_each_turn_and_an_inner_loop_runs_in_full_on_each_outer_turn() -> None:
    # 1 WP, 2 WP, 3 jump to 2 once, 4 jump to 1 once, 5 WP: 1 2 2 | 1 2 2 | 5.
    run = drive([HOME, waypoint(10.0, 0.0), waypoint(20.0, 0.0),
                 item(C.MAV_CMD_DO_JUMP, 2, 1), item(C.MAV_CMD_DO_JUMP, 1, 1),
                 waypoint(30.0, 0.0)], for_s=300.0)
    assert [seq for _t, seq in run.reached] == [1, 2, 2, 1, 2, 2, 5]
    jumps = [text for _t, text, _p in run.texts if "Jump" in text]
    assert jumps == ["Mission: 3 Jump 1/1", "Mission: 4 Jump 1/1", "Mission: 3 Jump 1/1"]
    assert run.complete_s is not None


def test_a_jump_to_no_item_ends_the_mission() -> None:
    run = drive([HOME, waypoint(10.0, 0.0), item(C.MAV_CMD_DO_JUMP, 9, 3), waypoint(20.0, 0.0)])
    assert [seq for _t, seq in run.reached] == [1]
    assert run.complete_s is not None


def test_a_speed_below_rovers_minimum_is_ignored() -> None:
    slow = drive([HOME, item(C.MAV_CMD_DO_CHANGE_SPEED, 1, 0.01), waypoint(10.0, 0.0)])
    assert 1 in [seq for _t, seq in slow.reached]  # done, reported, and ignored
    assert not any(text.startswith("speed:") for _t, text, _p in slow.texts)
    assert set(slow.speeds) == {2.0}
    fast = drive([HOME, item(C.MAV_CMD_DO_CHANGE_SPEED, 1, 1.5), waypoint(10.0, 0.0)])
    assert ("speed: 1.5 m/s" in [text for _t, text, _p in fast.texts]
            and 1.5 in fast.speeds)
