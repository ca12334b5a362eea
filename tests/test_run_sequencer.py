"""The run sequencer against an in-memory rover that behaves like ArduPilot, with explicit time.

The fake rover is written here from ArduPilot's documented behaviour (not from sitl/): it boots
in mode 16, accepts arming before its EKF has a position but refuses AUTO until then ("Flight
mode change failed"), reports home only once the EKF has one, and drives one waypoint a second
in AUTO.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.run.commands import RoverMode
from rover_nfs.run.sequencer import (
    Armed,
    MissionComplete,
    ModeConfirmed,
    Phase,
    RunConfig,
    RunFailed,
    RunSequencer,
    Stopped,
    VehicleReady,
    WaypointReached,
)

M = mavlink2


def decoded(message, system: int = 1, component: int = 1):
    """``message`` as the ground side receives it: packed by ``system`` and decoded."""
    mav = M.MAVLink(None, srcSystem=system, srcComponent=component)
    data = message.pack(mav)
    return M.MAVLink(None).decode(bytearray(data))


@dataclass
class FakeRover:
    ekf_ready_s: float = 5.0
    waypoints: int = 4
    mode: int = RoverMode.INITIALISING
    armed: bool = False
    ignore_mode_changes: bool = False  # acknowledges, but the heartbeat never changes
    refuse_arming: bool = False
    silent_from_s: float | None = None
    now_s: float = 0.0
    reached: int = 0
    next_reach_s: float | None = None
    outbox: list = field(default_factory=list)
    commands: list = field(default_factory=list)  # (time, command, param1, param2)

    def heartbeat(self):
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           base, self.mode, M.MAV_STATE_STANDBY, 3)

    def text(self, text: str, severity: int = M.MAV_SEVERITY_INFO):
        self.outbox.append(M.MAVLink_statustext_message(severity, text.encode()))

    def ack(self, command: int, result: int):
        self.outbox.append(M.MAVLink_command_ack_message(command, result))

    def tick(self, now_s: float) -> list:
        """Advance to ``now_s``; what the rover sends (a heartbeat at each whole second)."""
        previous, self.now_s = self.now_s, now_s
        if self.mode == RoverMode.INITIALISING and now_s >= 1.0:
            self.mode = RoverMode.MANUAL
        if int(now_s) != int(previous) or previous == 0.0:
            self.outbox.append(self.heartbeat())
        if self.mode == RoverMode.AUTO and self.armed and self.next_reach_s is not None:
            while now_s >= self.next_reach_s and self.reached < self.waypoints:
                self.reached += 1
                self.outbox.append(M.MAVLink_mission_item_reached_message(self.reached))
                self.next_reach_s += 1.0
        out, self.outbox = self.outbox, []
        if self.silent_from_s is not None and now_s >= self.silent_from_s:
            return []
        return [decoded(m) for m in out]

    def handle(self, message) -> None:
        if message.get_type() != "COMMAND_LONG":
            return
        self.commands.append((self.now_s, message.command, message.param1, message.param2))
        if message.command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if self.refuse_arming:
                self.text("PreArm: Battery below minimum", M.MAV_SEVERITY_CRITICAL)
                self.ack(message.command, M.MAV_RESULT_FAILED)
                return
            self.armed = message.param1 == 1
            self.ack(message.command, M.MAV_RESULT_ACCEPTED)
        elif message.command == M.MAV_CMD_DO_SET_MODE:
            mode = int(message.param2)
            if mode == RoverMode.AUTO and self.now_s < self.ekf_ready_s:
                self.text("Flight mode change failed", M.MAV_SEVERITY_WARNING)
                self.ack(message.command, M.MAV_RESULT_FAILED)
                return
            self.ack(message.command, M.MAV_RESULT_ACCEPTED)
            if not self.ignore_mode_changes:
                self.mode = mode
                if mode == RoverMode.AUTO:
                    self.next_reach_s = self.now_s + 1.0
        elif message.command == M.MAV_CMD_REQUEST_MESSAGE:
            if int(message.param1) == M.MAVLINK_MSG_ID_HOME_POSITION and (
                    self.now_s >= self.ekf_ready_s):
                self.outbox.append(M.MAVLink_home_position_message(
                    -353632610, 1491652300, 584000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
            self.ack(message.command, M.MAV_RESULT_ACCEPTED)
        else:
            self.ack(message.command, M.MAV_RESULT_ACCEPTED)


def drive(seq: RunSequencer, rover: FakeRover, *, until_s: float = 120.0, step_s: float = 0.1,
          on_tick=None) -> list:
    """Run both sides on one explicit clock; returns every event."""
    events = []
    seq.start(0.0)
    now = 0.0
    while now < until_s and not seq.finished:
        for message in seq.messages_to_send():
            rover.handle(message)
        for message in rover.tick(now):
            seq.receive(message, now)
        seq.handle_timer(now)
        for message in seq.messages_to_send():
            rover.handle(message)
        events += seq.events()
        if on_tick is not None:
            on_tick(now, seq, rover)
        now = round(now + step_s, 6)
    return events


def make(rover: FakeRover, **config) -> RunSequencer:
    return RunSequencer(target_system=1, target_component=1, last_seq=rover.waypoints,
                        config=RunConfig(**config))


def test_waits_for_the_ekf_before_arming_and_auto_then_completes() -> None:
    rover = FakeRover(ekf_ready_s=6.0)
    seq = make(rover)
    events = drive(seq, rover)
    kinds = [type(e) for e in events]
    assert kinds[:3] == [VehicleReady, Armed, ModeConfirmed]
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4]
    assert isinstance(events[-1], MissionComplete)
    assert seq.phase is Phase.COMPLETE
    arms = [t for t, c, *_ in rover.commands if c == M.MAV_CMD_COMPONENT_ARM_DISARM]
    modes = [t for t, c, *_ in rover.commands if c == M.MAV_CMD_DO_SET_MODE]
    assert arms and min(arms) >= 6.0 and modes and min(modes) >= 6.0


def test_auto_refused_while_the_ekf_converges_is_retried() -> None:
    # Home is known at once (the sequencer thinks it is ready) but AUTO is refused until 4 s.
    rover = FakeRover(ekf_ready_s=4.0)
    rover_home_early = rover.handle

    def handle(message):
        if message.get_type() == "COMMAND_LONG" and message.command == M.MAV_CMD_REQUEST_MESSAGE:
            rover.outbox.append(M.MAVLink_home_position_message(
                -353632610, 1491652300, 584000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
            return
        rover_home_early(message)

    rover.handle = handle  # type: ignore[method-assign]
    seq = make(rover)
    events = drive(seq, rover)
    assert any(isinstance(e, ModeConfirmed) for e in events)
    modes = [t for t, c, _p1, p2 in rover.commands if c == M.MAV_CMD_DO_SET_MODE]
    assert len(modes) >= 2 and min(modes) < 4.0 <= max(modes)  # refused, then retried
    assert isinstance(events[-1], MissionComplete)


def test_an_accepted_mode_change_is_not_believed_until_the_heartbeat_shows_it() -> None:
    rover = FakeRover(ekf_ready_s=2.0, ignore_mode_changes=True)
    seq = make(rover, ready_timeout_s=20.0)
    events = drive(seq, rover)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 6
    assert "did not switch to AUTO" in failed.reason and "MANUAL" in failed.reason
    assert not any(isinstance(e, ModeConfirmed) for e in events)
    assert not rover.armed  # not left armed in a manual mode


def test_stop_during_the_mission_holds_and_confirms() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=20)

    def interrupt(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 8.0:
            seq.stop("interrupted (Ctrl-C)", now)

    seq = make(rover)
    events = drive(seq, rover, on_tick=interrupt)
    assert isinstance(events[-1], Stopped) and seq.phase is Phase.STOPPED
    assert rover.mode == RoverMode.HOLD
    holds = [t for t, c, _p1, p2 in rover.commands if c == M.MAV_CMD_DO_SET_MODE and p2 == 4]
    assert holds and min(holds) >= 8.0


def test_lost_link_during_the_mission_sends_hold_and_fails_with_the_link_code() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30, silent_from_s=10.0)
    seq = make(rover, link_timeout_s=3.0, stop_timeout_s=4.0)
    events = drive(seq, rover)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 5
    assert "link lost" in failed.reason
    holds = [t for t, c, _p1, p2 in rover.commands if c == M.MAV_CMD_DO_SET_MODE and p2 == 4]
    assert holds and min(holds) >= 12.0  # after the heartbeat timeout, HOLD is still sent
    assert seq.next_deadline_s() is None


def test_vehicle_switching_to_hold_by_itself_is_a_vehicle_fault() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def self_hold(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 7.0:
            rover.mode = RoverMode.HOLD

    events = drive(make(rover), rover, on_tick=self_hold)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 8
    assert "left AUTO by itself: now HOLD" in failed.reason and failed.holding


def test_fence_breach_is_reported_and_the_fence_action_left_alone() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def breach(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 7.0 and rover.mode == RoverMode.AUTO:
            rover.text("Polygon fence breached", M.MAV_SEVERITY_CRITICAL)
            rover.mode = RoverMode.RTL

    events = drive(make(rover), rover, on_tick=breach)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 9
    assert "fence breach: Polygon fence breached" in failed.reason
    assert not [c for t, c, _p1, p2 in rover.commands if t >= 7.0 and p2 == RoverMode.HOLD]


def test_fence_breach_shown_by_the_heartbeat_before_its_text_is_still_a_breach() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def breach(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 7.0 and rover.mode == RoverMode.AUTO:
            rover.mode = RoverMode.RTL  # the next heartbeat shows it
        if rover.mode == RoverMode.RTL and 8.5 <= now < 8.55:  # after the 8 s heartbeat
            rover.text("Polygon fence breached", M.MAV_SEVERITY_CRITICAL)

    events = drive(make(rover), rover, on_tick=breach)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 9
    assert "fence breach" in failed.reason and "now in RTL" in failed.reason


def test_error_text_while_driving_holds_the_vehicle() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def crash(now, seq, rover):
        if seq.phase is Phase.DRIVING and 7.0 <= now < 7.05:
            rover.text("Crash: Disarming", M.MAV_SEVERITY_EMERGENCY)

    events = drive(make(rover), rover, on_tick=crash)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 8
    assert "Crash: Disarming" in failed.reason and failed.holding


def test_arming_refused_gives_the_prearm_reason() -> None:
    rover = FakeRover(ekf_ready_s=1.5, refuse_arming=True)
    events = drive(make(rover, arm_attempts=3), rover)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.exit_code == 6
    assert "PreArm: Battery below minimum" in failed.reason
    arms = [c for _t, c, *_ in rover.commands if c == M.MAV_CMD_COMPONENT_ARM_DISARM]
    assert len(arms) == 3


def test_never_ready_names_what_is_missing() -> None:
    rover = FakeRover(ekf_ready_s=1e9)
    events = drive(make(rover, ready_timeout_s=10.0), rover)
    failed = events[-1]
    assert isinstance(failed, RunFailed)
    assert "no home position after 10 s" in failed.reason
    assert not [c for _t, c, *_ in rover.commands if c == M.MAV_CMD_COMPONENT_ARM_DISARM]


def test_messages_from_another_system_are_ignored() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=6)

    def spoof(now, seq, rover):
        if seq.phase is Phase.DRIVING:
            hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER, 3, 1, RoverMode.HOLD, 4, 3)
            seq.receive(decoded(hb, system=42), now)
            seq.receive(decoded(M.MAVLink_mission_item_reached_message(6), system=42), now)

    events = drive(make(rover), rover, on_tick=spoof)
    assert isinstance(events[-1], MissionComplete)
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4, 5, 6]


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="link_timeout_s must be > 0"):
        RunConfig(link_timeout_s=0)
