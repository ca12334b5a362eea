"""The run sequencer against an in-memory rover that behaves like ArduPilot, with explicit time.

The fake rover is written here from ArduPilot's documented behaviour (not from sitl/): it boots
in mode 16, accepts arming before its EKF has a position but refuses AUTO until then ("Flight
mode change failed"), reports home only once the EKF has one, and in AUTO drives east along a
line of waypoints 10 m apart at 10 m/s. A finished mission leaves it armed in AUTO reporting
``MISSION_CURRENT`` seq = the last item, state COMPLETE (as AP_Mission does); leaving and
re-entering AUTO restarts a finished mission and resumes a stopped one; setting the current
item outside AUTO moves the index to the next navigation item and leaves the mission stopped.
Messages it sends can be dropped by type, its wheels blocked, its position frozen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.protocol.commands import RoverMode
from rover_nfs.run.progress import MissionRoute
from rover_nfs.run.sequencer import (
    Armed,
    CurrentItemSet,
    MissionComplete,
    MissionStarted,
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
FRAME = LocalFrame(GeoOrigin(-35.3632621, 149.1652374, 584.0))
LEG_M = 10.0
NOT_STARTED, ACTIVE, PAUSED, COMPLETE = 2, 3, 4, 5


def decoded(message, system: int = 1, component: int = 1):
    """``message`` as the ground side receives it: packed by ``system`` and decoded."""
    mav = M.MAVLink(None, srcSystem=system, srcComponent=component)
    data = message.pack(mav)
    return M.MAVLink(None).decode(bytearray(data))


@dataclass
class FakeRover:
    ekf_ready_s: float = 5.0
    waypoints: int = 4
    speed_item: bool = False  # a DO_CHANGE_SPEED at seq 1, waypoints after it
    mode: int = RoverMode.INITIALISING
    armed: bool = False
    ignore_mode_changes: bool = False  # acknowledges, but the heartbeat never changes
    ignore_set_current: bool = False
    refuse_arming: bool = False
    silent_from_s: float | None = None
    wheels_blocked: bool = False
    circling: bool = False  # drives at speed without getting anywhere
    done_mode: int | None = None  # MIS_DONE_BEHAVE: switch to this mode at the mission's end
    auto_does_not_start: bool = False  # enters AUTO, leaves the mission stopped
    drop: set[str] = field(default_factory=set)
    drop_on_last_leg: set[str] = field(default_factory=set)  # lost once the last leg begins
    speed_m_s: float = 10.0
    radius_m: float = 1.0
    x_m: float = 0.0
    now_s: float = 0.0
    mission_state: int = NOT_STARTED
    current: int = 0
    running: bool = False
    do_pending: bool = False
    reached_sent: list = field(default_factory=list)
    outbox: list = field(default_factory=list)
    commands: list = field(default_factory=list)  # (time, command, param1, param2)

    # -- the mission --------------------------------------------------------------------------

    @property
    def first_wp_seq(self) -> int:
        return 2 if self.speed_item else 1

    @property
    def last_seq(self) -> int:
        return self.first_wp_seq + self.waypoints - 1

    def wp_x(self, seq: int) -> float:
        return LEG_M * (seq - self.first_wp_seq + 1)

    def route(self, start_x_m: float = 0.0) -> MissionRoute:
        seqs = tuple(range(self.first_wp_seq, self.last_seq + 1))
        return MissionRoute(FRAME, (start_x_m, 0.0), tuple((self.wp_x(s), 0.0) for s in seqs),
                            seqs)

    def finish_previous_run(self) -> None:
        """As after a run that reached its goal: armed in AUTO, mission complete."""
        self.mode, self.armed, self.running = RoverMode.AUTO, True, False
        self.current, self.mission_state = self.last_seq, COMPLETE
        self.x_m = self.wp_x(self.last_seq)

    # -- messages -----------------------------------------------------------------------------

    def heartbeat(self):
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            M.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           base, self.mode, M.MAV_STATE_STANDBY, 3)

    def mission_current(self):
        return M.MAVLink_mission_current_message(self.current, self.last_seq,
                                                 self.mission_state, 0)

    def position(self, moving: bool):
        lat, lon = FRAME.to_latlon(self.x_m, 0.0)
        vx = int(self.speed_m_s * 100) if moving else 0
        return M.MAVLink_global_position_int_message(
            int(self.now_s * 1000), round(float(lat) * 1e7), round(float(lon) * 1e7),
            584000, 0, vx, 0, 0, 0)

    def text(self, text: str, severity: int = M.MAV_SEVERITY_INFO):
        self.outbox.append(M.MAVLink_statustext_message(severity, text.encode()))

    def ack(self, command: int, result: int):
        self.outbox.append(M.MAVLink_command_ack_message(command, result))

    # -- behaviour ----------------------------------------------------------------------------

    def set_mode(self, mode: int) -> None:
        if mode == self.mode:
            return
        if self.mode == RoverMode.AUTO and self.running:
            self.running, self.mission_state = False, PAUSED
        self.mode = mode
        if mode == RoverMode.AUTO:
            if self.mission_state == COMPLETE or self.current < self.first_wp_seq:
                self.current = self.first_wp_seq  # restart (AP_Mission::start)
                self.do_pending = self.speed_item
            if not self.auto_does_not_start:
                self.running, self.mission_state = True, ACTIVE
                if self.do_pending:  # ArduPilot reports a "do" item reached as it runs it
                    self.outbox.append(M.MAVLink_mission_item_reached_message(1))
                    self.do_pending = False
        self.outbox.append(self.heartbeat())
        self.outbox.append(self.mission_current())

    def set_current(self, seq: int) -> bool:
        if self.ignore_set_current or not 0 <= seq <= self.last_seq:
            return False
        self.do_pending = self.speed_item and seq <= 1
        seq = max(seq, self.first_wp_seq)  # the next navigation item
        self.current = seq
        if not self.running:
            self.mission_state = NOT_STARTED
        self.outbox.append(self.mission_current())
        return True

    def drive(self, dt_s: float) -> bool:
        """Advance the wheels; True when moving."""
        if not (self.mode == RoverMode.AUTO and self.armed and self.running):
            return False
        if self.wheels_blocked:
            return False
        if self.circling:
            return True
        target = self.wp_x(self.current)
        self.x_m = min(target, self.x_m + self.speed_m_s * dt_s)
        if target - self.x_m <= self.radius_m:
            self.outbox.append(M.MAVLink_mission_item_reached_message(self.current))
            self.reached_sent.append(self.current)
            self.text(f"Reached waypoint #{self.current}")
            if self.current == self.last_seq:
                self.running, self.mission_state = False, COMPLETE
                self.x_m = target
                self.text("Mission Complete", M.MAV_SEVERITY_NOTICE)
                self.outbox.append(self.mission_current())
                if self.done_mode is not None:
                    self.mode = self.done_mode
                    self.outbox.append(self.heartbeat())
                return False
            self.current += 1
            self.outbox.append(self.mission_current())
        return True

    def tick(self, now_s: float) -> list:
        """Advance to ``now_s``; what the rover sends (heartbeat and MISSION_CURRENT each second,
        position five times a second once the EKF has one)."""
        previous, self.now_s = self.now_s, now_s
        if self.mode == RoverMode.INITIALISING and now_s >= 1.0:
            self.mode = RoverMode.MANUAL
        moving = self.drive(now_s - previous)
        if int(now_s) != int(previous) or previous == 0.0:
            self.outbox.append(self.heartbeat())
            self.outbox.append(self.mission_current())
        if now_s >= self.ekf_ready_s and int(now_s * 5) != int(previous * 5):
            self.outbox.append(self.position(moving))
        out, self.outbox = self.outbox, []
        if self.silent_from_s is not None and now_s >= self.silent_from_s:
            return []
        dropped = self.drop | (self.drop_on_last_leg if self.current == self.last_seq
                               and self.mission_state in (ACTIVE, COMPLETE) else set())
        return [decoded(m) for m in out if m.get_type() not in dropped]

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
                self.set_mode(mode)
        elif message.command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = self.set_current(int(message.param1))
            self.ack(message.command, M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED)
        elif message.command == M.MAV_CMD_REQUEST_MESSAGE:
            if int(message.param1) == M.MAVLINK_MSG_ID_HOME_POSITION and (
                    self.now_s >= self.ekf_ready_s):
                self.outbox.append(M.MAVLink_home_position_message(
                    -353632610, 1491652300, 584000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
            self.ack(message.command, M.MAV_RESULT_ACCEPTED)
        else:
            self.ack(message.command, M.MAV_RESULT_ACCEPTED)


def drive(seq: RunSequencer, rover: FakeRover, *, until_s: float = 300.0, step_s: float = 0.1,
          on_tick=None, started: bool = False) -> list:
    """Run both sides on one explicit clock (from 0 s, starting ``seq`` unless ``started``);
    returns every event."""
    events = []
    if not started:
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
    assert seq.finished, f"no verdict by {until_s} s: still {seq.phase.value}"
    return events


def make(rover: FakeRover, *, with_route: bool = True, start_x_m: float = 0.0,
         **config) -> RunSequencer:
    config.setdefault("acceptance_radius_m", rover.radius_m)
    if with_route:
        return RunSequencer(target_system=1, target_component=1,
                            route=rover.route(start_x_m), config=RunConfig(**config))
    return RunSequencer(target_system=1, target_component=1, last_seq=rover.last_seq,
                        config=RunConfig(**config))


def ended(events: list):
    return events[-1]


def commands(rover: FakeRover, command: int, param2: float | None = None) -> list[float]:
    return [t for t, c, _p1, p2 in rover.commands
            if c == command and (param2 is None or p2 == param2)]


# -- the first run of the day ----------------------------------------------------------------


def test_waits_for_the_ekf_then_sets_the_first_item_arms_and_completes() -> None:
    rover = FakeRover(ekf_ready_s=6.0)
    seq = make(rover)
    events = drive(seq, rover)
    kinds = [type(e) for e in events]
    assert kinds[:5] == [VehicleReady, CurrentItemSet, Armed, ModeConfirmed, MissionStarted]
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4]
    assert isinstance(ended(events), MissionComplete)
    assert "last waypoint reached" in ended(events).how
    assert seq.phase is Phase.COMPLETE
    arms = commands(rover, M.MAV_CMD_COMPONENT_ARM_DISARM)
    sets = commands(rover, M.MAV_CMD_DO_SET_MISSION_CURRENT)
    modes = commands(rover, M.MAV_CMD_DO_SET_MODE)
    assert arms and min(arms) >= 6.0 and modes and min(modes) >= 6.0
    assert sets and max(sets) <= min(arms)  # the first item is set before arming


def test_events_and_sequencer_read_as_sentences() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=2)
    seq = make(rover)
    events = drive(seq, rover)
    texts = [str(e) for e in events]
    assert texts[0] == "vehicle ready (position and home known)"
    assert "reached waypoint 1/2 (item 1)" in texts
    assert texts[-1].startswith("goal reached after ")
    assert repr(seq).startswith("<RunSequencer COMPLETE vehicle 1/1")
    assert not any("object at 0x" in t for t in texts)


def test_waypoints_are_counted_without_the_speed_item() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=3, speed_item=True)
    seq = make(rover)
    events = drive(seq, rover)
    reached = [e for e in events if isinstance(e, WaypointReached)]
    assert [(e.seq, e.number, e.waypoints) for e in reached] == [
        (1, None, None), (2, 1, 3), (3, 2, 3), (4, 3, 3)]
    assert str(reached[0]) == "item 1 done"  # the speed change, not a waypoint
    assert seq.waypoint_count == 3 and isinstance(ended(events), MissionComplete)
    # Set to item 1 (the speed change), ArduPilot reports its next navigation item, 2.
    set_event = next(e for e in events if isinstance(e, CurrentItemSet))
    assert set_event.seq == 2


def test_auto_refused_while_the_ekf_converges_is_retried() -> None:
    # Home is known at once (the sequencer thinks it is ready) but AUTO is refused until 4 s.
    rover = FakeRover(ekf_ready_s=4.0)
    rover_handle = rover.handle

    def handle(message):
        if message.get_type() == "COMMAND_LONG" and message.command == M.MAV_CMD_REQUEST_MESSAGE:
            rover.outbox.append(M.MAVLink_home_position_message(
                -353632610, 1491652300, 584000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
            return
        rover_handle(message)

    rover.handle = handle  # type: ignore[method-assign]
    events = drive(make(rover, with_route=False), rover)
    assert any(isinstance(e, ModeConfirmed) for e in events)
    modes = commands(rover, M.MAV_CMD_DO_SET_MODE, RoverMode.AUTO)
    assert len(modes) >= 2 and min(modes) < 4.0 <= max(modes)  # refused, then retried
    assert isinstance(ended(events), MissionComplete)


def test_an_accepted_mode_change_is_not_believed_until_the_heartbeat_shows_it() -> None:
    rover = FakeRover(ekf_ready_s=2.0, ignore_mode_changes=True)
    events = drive(make(rover, ready_timeout_s=20.0), rover)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_REJECTED
    assert "did not switch to AUTO" in failed.reason and "MANUAL" in failed.reason
    assert not any(isinstance(e, ModeConfirmed) for e in events)
    assert not rover.armed  # not left armed in a manual mode


# -- a second run on the same vehicle (issue: it never ended) ---------------------------------


def test_second_run_after_a_finished_one_leaves_auto_restarts_and_completes() -> None:
    rover = FakeRover(ekf_ready_s=0.0)
    rover.finish_previous_run()
    rover.x_m = 0.0  # the new mission starts where the rover stands
    events = drive(make(rover), rover)
    assert isinstance(ended(events), MissionComplete), ended(events)
    # HOLD first (leaving the finished mission's AUTO), then the first item, then AUTO.
    holds = commands(rover, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD)
    sets = commands(rover, M.MAV_CMD_DO_SET_MISSION_CURRENT)
    autos = commands(rover, M.MAV_CMD_DO_SET_MODE, RoverMode.AUTO)
    assert holds and sets and autos and max(holds) <= min(sets) <= min(autos)
    assert rover.reached_sent == [1, 2, 3, 4]


def test_second_run_after_an_interrupted_one_starts_from_the_first_item() -> None:
    rover = FakeRover(ekf_ready_s=0.0)
    rover.mode, rover.armed, rover.current, rover.mission_state = (
        RoverMode.HOLD, True, 3, PAUSED)  # stopped (Ctrl-C) on its way to item 3
    events = drive(make(rover), rover)
    assert isinstance(ended(events), MissionComplete)
    assert rover.reached_sent == [1, 2, 3, 4]  # not resumed at item 3
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4]


def test_old_reports_of_a_finished_mission_do_not_end_the_new_one() -> None:
    # The finished mission's "complete" and its last item reached arrive before the new run
    # has set its first item: neither may count.
    rover = FakeRover(ekf_ready_s=0.0)
    rover.finish_previous_run()
    rover.x_m = 0.0
    seq = make(rover)
    seq.start(0.0)
    seq.receive(decoded(M.MAVLink_mission_item_reached_message(rover.last_seq)), 0.0)
    seq.receive(decoded(rover.mission_current()), 0.0)
    events = drive(seq, rover, started=True)
    assert isinstance(ended(events), MissionComplete)
    assert rover.reached_sent == [1, 2, 3, 4]


def test_a_vehicle_that_stays_complete_gets_a_verdict() -> None:
    # It refuses to move its current item: the run says so instead of waiting for ever.
    rover = FakeRover(ekf_ready_s=0.0, ignore_set_current=True)
    rover.finish_previous_run()
    rover.x_m = 0.0
    events = drive(make(rover, command_timeout_s=5.0), rover, until_s=60.0)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_REJECTED
    assert "did not make item 1 its current mission item" in failed.reason
    assert "mission complete" in failed.reason
    assert not commands(rover, M.MAV_CMD_COMPONENT_ARM_DISARM, None) or not any(
        p1 == 1 for _t, c, p1, _p2 in rover.commands if c == M.MAV_CMD_COMPONENT_ARM_DISARM)


def test_in_auto_but_the_mission_never_runs_is_held_with_its_own_code() -> None:
    rover = FakeRover(ekf_ready_s=2.0, auto_does_not_start=True)
    events = drive(make(rover, start_timeout_s=6.0), rover)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "did not start the mission within 6 s" in failed.reason
    assert failed.holding and rover.mode == RoverMode.HOLD


# -- the end of a mission, through loss ------------------------------------------------------


@pytest.mark.parametrize("dropped, how", [
    ({"MISSION_ITEM_REACHED"}, "reported the mission complete"),
    ({"MISSION_ITEM_REACHED", "STATUSTEXT"}, "reported the mission complete"),
    ({"MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT"}, "stopped"),
])
def test_the_end_is_seen_when_the_final_messages_are_lost(dropped, how) -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=5)
    events = drive(make(rover), rover, until_s=60.0)
    assert isinstance(ended(events), MissionComplete)  # all delivered: the plain case
    rover = FakeRover(ekf_ready_s=2.0, waypoints=5, drop_on_last_leg=set(dropped))
    seq = make(rover)
    events = drive(seq, rover, until_s=60.0)
    done = ended(events)
    assert isinstance(done, MissionComplete), done
    assert how in done.how
    # Ready at 2 s, five 1 s legs, then the end is seen within about a second.
    assert done.time_s <= 2.0 + 5 * 1.0 + 2.5


def test_only_the_last_reached_is_lost_on_the_last_leg_the_position_decides() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=3)
    rover_drive = rover.drive

    def drive_dropping_the_end(dt_s):
        moving = rover_drive(dt_s)
        if rover.mission_state == COMPLETE:  # the end's messages never make it
            rover.outbox = [m for m in rover.outbox if m.get_type() not in (
                "MISSION_ITEM_REACHED", "MISSION_CURRENT")]
        return moving

    rover.drive = drive_dropping_the_end  # type: ignore[method-assign]
    rover_mc = rover.mission_current

    def mission_current():  # its stream keeps saying "active, last item"
        message = rover_mc()
        if rover.mission_state == COMPLETE:
            message.mission_state = ACTIVE
        return message

    rover.mission_current = mission_current  # type: ignore[method-assign]
    events = drive(make(rover), rover, until_s=60.0)
    done = ended(events)
    assert isinstance(done, MissionComplete) and "on the last leg" in done.how


def test_a_mission_that_ends_before_the_first_progress_line() -> None:
    # One waypoint within the acceptance radius: it is reached as AUTO begins, and the heartbeat
    # showing AUTO is lost; the run still ends complete at once.
    rover = FakeRover(ekf_ready_s=2.0, waypoints=1, radius_m=12.0)
    events = drive(make(rover), rover, until_s=30.0)
    done = ended(events)
    assert isinstance(done, MissionComplete)
    assert done.driving_s < 1.5
    assert not any(isinstance(e, RunFailed) for e in events)


def test_mission_end_behaviour_switching_to_manual_at_the_goal_is_the_end() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=3, done_mode=RoverMode.MANUAL,
                      drop_on_last_leg={"MISSION_ITEM_REACHED", "MISSION_CURRENT"})
    events = drive(make(rover), rover, until_s=60.0)
    done = ended(events)
    assert isinstance(done, MissionComplete), done


def test_leaving_auto_away_from_the_goal_is_still_a_fault() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def self_hold(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 7.0:
            rover.mode = RoverMode.HOLD

    events = drive(make(rover), rover, on_tick=self_hold)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_FAULT
    assert "left AUTO by itself: now HOLD" in failed.reason and failed.holding


# -- the watchdog -----------------------------------------------------------------------------


def test_a_stalled_rover_is_held_and_the_run_fails_with_its_own_code() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=10)
    blocked_at: list[float] = []

    def block(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 6.0 and not rover.wheels_blocked:
            rover.wheels_blocked = True
            blocked_at.append(now)

    seq = make(rover, stall_timeout_s=8.0)
    events = drive(seq, rover, on_tick=block)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no progress for 8 s" in failed.reason and "speed 0.0 m/s" in failed.reason
    assert failed.holding and rover.mode == RoverMode.HOLD
    noticed_s = failed.time_s - blocked_at[0]
    assert 8.0 <= noticed_s <= 8.0 + 1.5 + 1.0  # the bound, one progress step, HOLD's echo


def test_moving_without_getting_closer_ends_at_the_longer_bound() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=10)

    def circle(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 6.0:
            rover.circling = True

    events = drive(make(rover, stall_timeout_s=5.0, no_progress_timeout_s=20.0), rover,
                   on_tick=circle)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no progress for 20 s although moving at 10.0 m/s" in failed.reason


def test_without_the_route_a_stall_is_seen_in_the_reached_waypoints() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=10)

    def block(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 6.0:
            rover.wheels_blocked = True

    events = drive(make(rover, with_route=False, no_progress_timeout_s=12.0), rover,
                   on_tick=block)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no waypoint reached for 12 s" in failed.reason
    reached = [e.time_s for e in events if isinstance(e, WaypointReached)]
    assert reached and 12.0 <= failed.time_s - max(reached) <= 12.0 + 1.5


def test_slow_but_steady_progress_is_not_a_stall() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=3, speed_m_s=0.15)  # below stall_speed
    events = drive(make(rover, stall_timeout_s=10.0), rover, until_s=400.0)
    assert isinstance(ended(events), MissionComplete)


def test_positions_that_stop_coming_end_the_run() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=20)

    def lose_positions(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 5.0:
            rover.drop.add("GLOBAL_POSITION_INT")
            rover.wheels_blocked = True

    events = drive(make(rover, stall_timeout_s=6.0), rover, on_tick=lose_positions)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no position from the vehicle for 6 s" in failed.reason


# -- where the rover stands -------------------------------------------------------------------


def test_a_vehicle_away_from_the_routes_start_is_refused_before_arming() -> None:
    rover = FakeRover(ekf_ready_s=2.0)
    rover.x_m = -12.0
    events = drive(make(rover, start_tolerance_m=5.0), rover)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_POSITION
    assert "12.0 m from the route's start" in failed.reason
    assert not commands(rover, M.MAV_CMD_COMPONENT_ARM_DISARM)


def test_a_vehicle_within_the_tolerance_of_the_start_runs() -> None:
    rover = FakeRover(ekf_ready_s=2.0)
    rover.x_m = -3.0
    events = drive(make(rover, start_tolerance_m=5.0), rover)
    assert isinstance(ended(events), MissionComplete)


# -- stops, links, faults ---------------------------------------------------------------------


def test_stop_during_the_mission_holds_and_confirms() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=20)

    def interrupt(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 8.0:
            seq.stop("interrupted (Ctrl-C)", now)

    seq = make(rover)
    events = drive(seq, rover, on_tick=interrupt)
    assert isinstance(ended(events), Stopped) and seq.phase is Phase.STOPPED
    assert rover.mode == RoverMode.HOLD
    holds = commands(rover, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD)
    assert holds and min(holds) >= 8.0


def test_lost_link_during_the_mission_sends_hold_and_fails_with_the_link_code() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30, silent_from_s=10.0)
    seq = make(rover, link_timeout_s=3.0, stop_timeout_s=4.0)
    events = drive(seq, rover)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.LINK
    assert "link lost" in failed.reason
    holds = commands(rover, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD)
    assert holds and min(holds) >= 12.0  # after the heartbeat timeout, HOLD is still sent
    assert seq.next_deadline_s() is None


def test_fence_breach_is_reported_and_the_fence_action_left_alone() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def breach(now, seq, rover):
        if seq.phase is Phase.DRIVING and now >= 7.0 and rover.mode == RoverMode.AUTO:
            rover.text("Polygon fence breached", M.MAV_SEVERITY_CRITICAL)
            rover.mode = RoverMode.RTL

    events = drive(make(rover), rover, on_tick=breach)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.FENCE_BREACH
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
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.FENCE_BREACH
    assert "fence breach" in failed.reason and "now in RTL" in failed.reason


def test_error_text_while_driving_holds_the_vehicle() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=30)

    def crash(now, seq, rover):
        if seq.phase is Phase.DRIVING and 7.0 <= now < 7.05:
            rover.text("Crash: Disarming", M.MAV_SEVERITY_EMERGENCY)

    events = drive(make(rover), rover, on_tick=crash)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_FAULT
    assert "Crash: Disarming" in failed.reason and failed.holding


def test_arming_refused_gives_the_prearm_reason() -> None:
    rover = FakeRover(ekf_ready_s=1.5, refuse_arming=True)
    events = drive(make(rover, arm_attempts=3), rover)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_REJECTED
    assert "PreArm: Battery below minimum" in failed.reason
    assert len(commands(rover, M.MAV_CMD_COMPONENT_ARM_DISARM)) == 3


def test_never_ready_names_what_is_missing() -> None:
    rover = FakeRover(ekf_ready_s=1e9)
    events = drive(make(rover, ready_timeout_s=10.0), rover)
    failed = ended(events)
    assert isinstance(failed, RunFailed)
    assert "no home position after 10 s" in failed.reason
    assert not commands(rover, M.MAV_CMD_COMPONENT_ARM_DISARM)


def test_messages_from_another_system_are_ignored() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=6)

    def spoof(now, seq, rover):
        if seq.phase is Phase.DRIVING:
            hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER, 3, 1, RoverMode.HOLD, 4, 3)
            seq.receive(decoded(hb, system=42), now)
            seq.receive(decoded(M.MAVLink_mission_item_reached_message(6), system=42), now)
            seq.receive(decoded(M.MAVLink_mission_current_message(6, 6, COMPLETE, 0),
                                system=42), now)

    events = drive(make(rover), rover, on_tick=spoof)
    assert isinstance(ended(events), MissionComplete)
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4, 5, 6]


def test_every_wait_has_a_deadline_while_the_run_is_on() -> None:
    rover = FakeRover(ekf_ready_s=2.0, waypoints=4)
    seen = []

    def check(now, seq, rover):
        if not seq.finished:
            deadline = seq.next_deadline_s()
            seen.append(seq.phase)
            assert deadline is not None and math.isfinite(deadline)

    drive(make(rover), rover, on_tick=check)
    assert {Phase.SETTING_CURRENT, Phase.DRIVING} <= set(seen)


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="link_timeout_s must be a finite number > 0"):
        RunConfig(link_timeout_s=0)
    with pytest.raises(ValueError, match="stall_timeout_s"):
        RunConfig(stall_timeout_s=float("nan"))
