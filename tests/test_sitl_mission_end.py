"""The end of a mission, and starting one again, as ArduPilot Rover does it (V4.7.0-dev:
``Rover/mode_auto.cpp`` ``exit_mission``, ``AP_Mission.cpp`` ``start``/``resume``/
``set_current_cmd``, ``GCS_Common.cpp`` ``mission_state``/``handle_mission_set_current``).
The simulated vehicle in memory with explicit time."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.mission_server import Peer
from sitl.vehicle import ACRO, AUTO, HOLD, MANUAL, Vehicle, VehicleConfig

GCS = Peer(link=1, sysid=255, compid=190)
HOME = (-35.363262, 149.165237)
NOT_STARTED, ACTIVE, COMPLETE = (mav.MISSION_STATE_NOT_STARTED, mav.MISSION_STATE_ACTIVE,
                                 mav.MISSION_STATE_COMPLETE)
SPEED = mav.MAV_CMD_DO_CHANGE_SPEED


def offset_e7(north_m: float, east_m: float) -> tuple[int, int]:
    lat = HOME[0] + north_m / 111_320.0
    lon = HOME[1] + east_m / (111_320.0 * math.cos(math.radians(HOME[0])))
    return round(lat * 1e7), round(lon * 1e7)


class Drive:
    """A booted vehicle and its clock: feed messages, let time pass, keep what it said."""

    def __init__(self, **params: float) -> None:
        self.vehicle = Vehicle(VehicleConfig(home_lat_deg=HOME[0], home_lon_deg=HOME[1],
                                             home_heading_deg=0.0, boot_s=0.5,
                                             ekf_delay_s=1.0))
        for name, value in params.items():
            self.vehicle.params.set(name, value)
        self.now_s = 0.0
        self.said: list[Any] = []
        self.run(1.5)
        assert self.vehicle.ekf_ready

    def run(self, seconds: float) -> list[Any]:
        out: list[Any] = []
        until_s = self.now_s + seconds
        while self.now_s < until_s:
            self.now_s = round(self.now_s + 0.05, 9)
            out += [o.message for o in self.vehicle.update(self.now_s)]
        self.said += out
        return out

    def run_until(self, done: Any, limit_s: float = 120.0) -> list[Any]:
        out: list[Any] = []
        until_s = self.now_s + limit_s
        while not done() and self.now_s < until_s:
            out += self.run(0.05)
        assert done(), f"not done after {limit_s} s"
        return out

    def send(self, message: Any) -> list[Any]:
        out = [o.message for o in self.vehicle.handle(message, GCS, self.now_s)]
        self.said += out
        return out

    def command(self, cmd: int, *params: float) -> tuple[int, list[Any]]:
        p = list(params) + [0.0] * (7 - len(params))
        out = self.send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        ack = [m for m in out if m.get_type() == "COMMAND_ACK"]
        assert len(ack) == 1 and ack[0].command == cmd
        return ack[0].result, out

    def mode(self, mode: int) -> tuple[int, list[Any]]:
        return self.command(mav.MAV_CMD_DO_SET_MODE, 1, mode)

    def load(self, items: list[tuple[int, float, float] | tuple[int, float]]) -> None:
        """Upload home plus ``items``: (16, north_m, east_m) waypoints, (178, speed_m_s)."""
        n = len(items) + 1
        self.send(mav.MAVLink_mission_count_message(1, 1, n, 0))
        out: list[Any] = []
        for seq, entry in enumerate([(16, 0.0, 0.0), *items]):
            if entry[0] == SPEED:
                message = mav.MAVLink_mission_item_int_message(
                    1, 1, seq, 2, SPEED, 0, 1, 1, entry[1], -1, 0, 0, 0, 0.0, 0)
            else:
                lat, lon = offset_e7(entry[1], entry[2])  # type: ignore[misc]
                message = mav.MAVLink_mission_item_int_message(
                    1, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, lat, lon, 0.0, 0)
            out = self.send(message)
        assert out[-1].type == mav.MAV_MISSION_ACCEPTED

    def start(self) -> None:
        assert self.mode(AUTO)[0] == mav.MAV_RESULT_ACCEPTED
        assert self.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == mav.MAV_RESULT_ACCEPTED

    def complete(self) -> None:
        self.run_until(lambda: self.vehicle.executor.complete)

    def park(self) -> tuple[float, float]:
        """Complete the mission and wait until the rover has braked to a stop; where it is."""
        self.complete()
        self.run_until(lambda: self.vehicle.unicycle.pose.speed_m_s < 1e-9, limit_s=10.0)
        return self.xy

    @property
    def xy(self) -> tuple[float, float]:
        pose = self.vehicle.unicycle.pose
        return pose.x_east_m, pose.y_north_m


def currents(messages: list[Any]) -> list[tuple[int, int, int]]:
    """(seq, total, mission_state) of each MISSION_CURRENT."""
    return [(m.seq, m.total, m.mission_state) for m in messages
            if m.get_type() == "MISSION_CURRENT"]


def texts(messages: list[Any]) -> list[str]:
    return [m.text for m in messages if m.get_type() == "STATUSTEXT"]


SQUARE = [(16, 15.0, 0.0), (16, 15.0, 15.0), (16, 0.0, 15.0)]


def test_after_completion_mission_current_reports_the_last_item_not_0() -> None:
    # The bug: after "Mission Complete" MISSION_CURRENT said seq 0.
    drive = Drive()
    drive.load(SQUARE)
    drive.start()
    drive.complete()
    assert texts(drive.said)[-1] == "Mission Complete"
    later = drive.run(3.0)
    assert currents(later) and set(currents(later)) == {(3, 3, COMPLETE)}  # total: 4 - 1
    _result, out = drive.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_MISSION_CURRENT)
    assert currents(out) == [(3, 3, COMPLETE)]
    # MIS_DONE_BEHAVE=0: stopped, armed, still in AUTO.
    assert drive.vehicle.mode == AUTO and drive.vehicle.armed
    assert drive.vehicle.unicycle.pose.speed_m_s == pytest.approx(0.0)


def test_last_item_a_do_command_reports_the_last_navigation_item() -> None:
    drive = Drive()
    drive.load([(16, 10.0, 0.0), (SPEED, 1.0)])
    drive.start()
    drive.complete()
    assert set(currents(drive.run(2.0))) == {(1, 2, COMPLETE)}


def test_a_new_mission_uploaded_while_complete_does_not_start_and_auto_is_a_no_op() -> None:
    drive = Drive()
    drive.load(SQUARE)
    drive.start()
    parked = drive.park()
    drive.load([(16, 30.0, 30.0), (16, 40.0, 30.0)])
    result, out = drive.mode(AUTO)  # "switching to AUTO": it is in AUTO already
    assert result == mav.MAV_RESULT_ACCEPTED
    assert [m for m in out if m.get_type() == "HEARTBEAT"] == []  # no mode change happened
    later = drive.run(5.0)
    assert drive.xy == pytest.approx(parked)
    assert not any(t.startswith("Mission: ") for t in texts(later))
    # Still the old mission's last item, complete; the total is the new mission's.
    assert set(currents(later)) == {(3, 2, COMPLETE)}
    result, _ = drive.command(mav.MAV_CMD_MISSION_START)  # Rover: a switch to AUTO, no more
    assert result == mav.MAV_RESULT_ACCEPTED
    drive.run(2.0)
    assert drive.xy == pytest.approx(parked) and drive.vehicle.executor.complete


def test_set_current_while_complete_moves_to_the_navigation_item_and_stays_stopped() -> None:
    drive = Drive()
    drive.load([(SPEED, 1.0), (16, 12.0, 0.0), (16, 12.0, 12.0)])
    drive.start()
    parked = drive.park()
    result, out = drive.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 1)
    assert result == mav.MAV_RESULT_ACCEPTED
    # Item 1 is DO_CHANGE_SPEED: ArduPilot reports its current navigation item, 2.
    assert currents(out) == [(2, 3, NOT_STARTED)]
    later = drive.run(3.0)
    assert set(currents(later)) == {(2, 3, NOT_STARTED)}
    assert drive.vehicle.mode == AUTO and drive.xy == pytest.approx(parked)
    assert not drive.vehicle.executor.running
    # Leaving AUTO and entering it again runs from the item set: the speed change first.
    drive.mode(HOLD)
    drive.mode(AUTO)
    started = drive.run(0.5)
    assert [t for t in texts(started) if t.startswith("Mission: ")] == [
        "Mission: 1 ChangeSpeed", "Mission: 2 WP"]
    assert currents(started)[-1] == (2, 3, ACTIVE)
    # The speed change is reported reached as it runs, as ArduPilot Rover SITL does.
    assert [int(m.seq) for m in started if m.get_type() == "MISSION_ITEM_REACHED"] == [1]


def test_mission_set_current_message_is_echoed_then_the_navigation_item_reported() -> None:
    drive = Drive()
    drive.load([(SPEED, 1.0), (16, 12.0, 0.0)])
    out = drive.send(mav.MAVLink_mission_set_current_message(1, 1, 1))
    # GCS_MAVLINK::handle_mission_set_current answers with exactly the seq asked for ...
    assert currents(out) == [(1, 2, NOT_STARTED)]
    # ... and the stream then reports the current navigation item.
    assert currents(drive.run(0.1)) == [(2, 2, NOT_STARTED)]
    assert drive.send(mav.MAVLink_mission_set_current_message(1, 1, 7)) == []  # no such item


def test_set_current_refusals_as_ardupilot() -> None:
    drive = Drive()
    drive.load([(16, 12.0, 0.0), (SPEED, 1.0)])
    result, _ = drive.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 3)
    assert result == mav.MAV_RESULT_DENIED  # not an item of the mission
    result, _ = drive.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 2)
    assert result == mav.MAV_RESULT_FAILED  # an item, but no navigation item from it on


def test_leaving_and_entering_auto_after_completion_restarts_from_item_1() -> None:
    drive = Drive()
    drive.load(SQUARE)
    drive.start()
    drive.complete()
    drive.mode(HOLD)
    assert set(currents(drive.run(1.0))) == {(3, 3, COMPLETE)}  # HOLD leaves it complete
    drive.mode(AUTO)
    started = drive.run(0.5)
    assert "Mission: 1 WP" in texts(started) and currents(started)[-1] == (1, 3, ACTIVE)
    drive.said.clear()
    drive.complete()
    reached = [m.seq for m in drive.said if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 3]


def interrupted_on_the_second_leg(**params: float) -> Drive:
    drive = Drive(**params)
    drive.load(SQUARE)
    drive.start()
    drive.run_until(lambda: drive.vehicle.executor.current_index == 2)
    drive.run(2.0)  # part of the way along the second leg
    assert drive.mode(HOLD)[0] == mav.MAV_RESULT_ACCEPTED
    return drive


def test_an_interrupted_run_resumes_at_the_stored_item() -> None:
    drive = interrupted_on_the_second_leg()
    # Stopped: ArduPilot maps a stopped mission to NOT_STARTED (it never reports PAUSED).
    assert set(currents(drive.run(1.0))) == {(2, 3, NOT_STARTED)}
    drive.mode(AUTO)
    resumed = drive.run(0.5)
    assert [t for t in texts(resumed) if t.startswith("Mission: ")] == ["Mission: 2 WP"]
    drive.complete()
    assert [m.seq for m in drive.said if m.get_type() == "MISSION_ITEM_REACHED"] == [1, 2, 3]


def test_an_interrupted_run_resumes_at_the_item_set_current_meanwhile() -> None:
    drive = interrupted_on_the_second_leg()
    result, out = drive.command(mav.MAV_CMD_DO_SET_MISSION_CURRENT, 3)
    assert result == mav.MAV_RESULT_ACCEPTED and currents(out) == [(3, 3, NOT_STARTED)]
    drive.mode(AUTO)
    resumed = drive.run(0.5)
    assert [t for t in texts(resumed) if t.startswith("Mission: ")] == ["Mission: 3 WP"]
    drive.complete()
    assert [m.seq for m in drive.said if m.get_type() == "MISSION_ITEM_REACHED"] == [1, 3]


def test_mis_restart_1_restarts_an_interrupted_run_from_item_1() -> None:
    drive = interrupted_on_the_second_leg(MIS_RESTART=1)
    drive.mode(AUTO)
    resumed = drive.run(0.5)
    assert [t for t in texts(resumed) if t.startswith("Mission: ")] == ["Mission: 1 WP"]


@pytest.mark.parametrize(("behave", "mode"), [(0, AUTO), (1, AUTO), (2, ACRO), (3, MANUAL)])
def test_mis_done_behave_picks_the_mode_after_the_mission(behave: int, mode: int) -> None:
    drive = Drive(MIS_DONE_BEHAVE=behave)
    drive.load([(16, 10.0, 0.0)])
    drive.start()
    out = drive.run_until(lambda: drive.vehicle.executor.complete)
    out += drive.run(3.0)
    assert drive.vehicle.mode == mode and drive.vehicle.armed
    assert drive.vehicle.unicycle.pose.speed_m_s == pytest.approx(0.0, abs=1e-6)
    kinds = [(m.get_type(), getattr(m, "text", None), getattr(m, "custom_mode", None))
             for m in out]
    complete_at = kinds.index(("STATUSTEXT", "Mission Complete", None))
    beats = [i for i, (kind, _text, custom) in enumerate(kinds)
             if kind == "HEARTBEAT" and custom == mode]
    assert beats
    if mode != AUTO:
        assert beats[0] > complete_at  # the switch comes with the end of the mission
        # The mission stays complete outside AUTO; entering AUTO again restarts it.
        assert set(currents(drive.run(1.0))) == {(1, 1, COMPLETE)}
        drive.mode(AUTO)
        assert "Mission: 1 WP" in texts(drive.run(0.5))
