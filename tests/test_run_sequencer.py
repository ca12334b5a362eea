"""The run sequencer against the simulated rover (``sitl.Vehicle``) in memory, with explicit
time.

The vehicle is the project's one vehicle model, written apart from the ground side: it boots
in mode 16, accepts arming before its EKF has a position but refuses AUTO until then ("Flight
mode change failed"), reports home only once the EKF has one, and in AUTO drives its mission
with real kinematics (2 m/s, 1 m/s² by default). A finished mission leaves it armed in AUTO
reporting ``MISSION_CURRENT`` seq = the last item, state COMPLETE (as AP_Mission does); leaving
and re-entering AUTO restarts a finished mission and resumes a stopped one; setting the current
item outside AUTO moves the index to the next navigation item and leaves the mission stopped.

Each test uploads a mission built with ``rover_nfs.mission`` (waypoints 10 m apart, north from
where the rover stands, in a :class:`LocalFrame` around its home) through the ground's
:class:`MissionTransfer`, and runs the sequencer through the link's one loop
(``rover_nfs.link.loop.drive``) over a :class:`DroppingMemoryConnection`: messages cross as
bytes, the test clock moves to the vehicle's next deadline, simulated minutes take wall
milliseconds. Misbehaviour comes from sitl's named knobs (``Vehicle.faults``,
``wheels_blocked``, parameters) or from the link (message types lost, silence).

Timings changed from the earlier in-test model (10 m/s, instant acceleration): legs take about
5 s at 2 m/s, so bounds are stated relative to what the vehicle did (when it reached its goal,
when its wheels were blocked) rather than to absolute times.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pytest
from memory_vehicle import DroppingMemoryConnection, TestClock, memory_vehicle
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from shapely.geometry import box

from rover_nfs.errors import ErrorKind
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.link.loop import drive
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.mission import Frame, Mission, MissionItem
from rover_nfs.protocol import MissionTransfer, TransferComplete, TransferConfig, TransferFailed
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
from sitl.autopilot_faults import PREARM_FAULT_TEXT
from sitl.collision import CollisionMonitor
from sitl.vehicle import Vehicle

M = mavlink2
LEG_M = 10.0
COMPLETE = 5
WP_RADIUS_M = 1.0


def decoded(message: Any, system: int = 1, component: int = 1) -> Any:
    """``message`` as the ground side receives it: packed by ``system`` and decoded."""
    mav = M.MAVLink(None, srcSystem=system, srcComponent=component)
    data = message.pack(mav)
    return M.MAVLink(None).decode(bytearray(data))


# -- the bench: the simulated rover, its link, the test clock ----------------------------------


@dataclass
class Bench:
    """A simulated rover in memory, the ground's link to it, and the clock both run on."""

    vehicle: Vehicle
    link: DroppingMemoryConnection
    clock: TestClock
    frame: LocalFrame  # around the vehicle's home

    @property
    def now_s(self) -> float:
        return self.clock.now_s

    def here_xy(self) -> tuple[float, float]:
        """Where the rover stands, in the frame's metres (from its latitude and longitude)."""
        x, y = self.frame.to_local(*self.vehicle.position_deg())
        return float(x), float(y)

    def reached_since(self, index: int) -> list[int]:
        """The items the vehicle reported reached, from its ``index``-th report on."""
        return self.vehicle.events.reached[index:]


def bench(*, ekf_delay_s: float = 2.0, **params: float) -> Bench:
    """A rover booting at 0 s, its EKF ready after ``ekf_delay_s``, ``WP_RADIUS`` 1 m unless
    ``params`` say otherwise."""
    vehicle = memory_vehicle(ekf_delay_s=ekf_delay_s,
                             params={"WP_RADIUS": WP_RADIUS_M, **params})
    clock = TestClock()
    c = vehicle.config
    frame = LocalFrame(GeoOrigin(c.home_lat_deg, c.home_lon_deg, c.home_alt_m))
    return Bench(vehicle, DroppingMemoryConnection(vehicle, clock), clock, frame)


def plan(b: Bench, waypoints: int = 4, *, start_xy: tuple[float, float] | None = None,
         speed_m_s: float | None = None) -> tuple[Mission, MissionRoute]:
    """A mission of ``waypoints`` waypoints ``LEG_M`` apart, north from ``start_xy`` (where the
    rover stands unless given), after a speed change at item 1 if ``speed_m_s``; and its
    route."""
    start = start_xy if start_xy is not None else b.here_xy()
    lat, lon = b.frame.to_latlon(0.0, 0.0)
    items = [MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=float(lat), lon_deg=float(lon),
                         alt_m=b.vehicle.config.home_alt_m)]
    if speed_m_s is not None:
        items.append(MissionItem.change_speed(speed_m_s))
    for k in range(1, waypoints + 1):
        wlat, wlon = b.frame.to_latlon(start[0], start[1] + k * LEG_M)
        items.append(MissionItem.waypoint(float(wlat), float(wlon), 0.0))
    mission = Mission(tuple(items), home_seq0=True)
    return mission, MissionRoute.from_mission(mission, b.frame, start)


def upload(b: Bench, mission: Mission) -> None:
    """Store ``mission`` in the rover through the ground's mission protocol client."""
    transfer = MissionTransfer(TransferConfig(), 1, 1)
    transfer.start_upload(mission, b.now_s)
    while True:
        for message in transfer.messages_to_send():
            b.link.send(message)
        for event in transfer.events():
            if isinstance(event, TransferFailed):
                raise AssertionError(event.reason)
            if isinstance(event, TransferComplete):
                return
        deadline_s = transfer.next_deadline_s()
        message = b.link.receive(deadline_s if deadline_s is not None else b.now_s + 1.0)
        if message is not None:
            transfer.receive(message, b.now_s)
        transfer.handle_timer(b.now_s)


def sequencer(b: Bench, route: MissionRoute, *, with_route: bool = True,
              **config: Any) -> RunSequencer:
    config.setdefault("acceptance_radius_m", b.vehicle.params.get("WP_RADIUS"))
    if with_route:
        return RunSequencer(target_system=1, target_component=1, route=route,
                            config=RunConfig(**config))
    return RunSequencer(target_system=1, target_component=1, last_seq=route.last_seq,
                        config=RunConfig(**config))


def setup(b: Bench, waypoints: int = 4, *, with_route: bool = True,
          start_xy: tuple[float, float] | None = None, **config: Any) -> RunSequencer:
    """Plan ``waypoints`` from where the rover stands, upload them, and a sequencer for them."""
    mission, route = plan(b, waypoints, start_xy=start_xy)
    upload(b, mission)
    return sequencer(b, route, with_route=with_route, **config)


Hook = Callable[[float, RunSequencer, Bench], None]


def run(seq: RunSequencer, b: Bench, *, for_s: float = 300.0, on_tick: Hook | None = None,
        started: bool = False) -> list[Any]:
    """Run the sequencer through the link's loop (starting it now unless ``started``) until
    its verdict, at most ``for_s`` of simulated time; returns every event."""
    events: list[Any] = []
    if not started:
        seq.start(b.now_s)
    until_s = b.now_s + for_s

    def tick(now_s: float) -> None:
        if on_tick is not None and not seq.finished:
            on_tick(now_s, seq, b)
        assert now_s <= until_s, f"no verdict by {until_s} s: still {seq.phase.value}"

    drive(b.link, seq, clock=b.clock, on_event=events.append, on_tick=tick)
    # A hook that hands the sequencer a message may end the run after the loop's last flush.
    for message in seq.messages_to_send():
        b.link.send(message)
    return events + seq.events()


def ended(events: list[Any]) -> Any:
    return events[-1]


def commands(b: Bench, command: int, param2: float | None = None, *,
             since_s: float = 0.0) -> list[float]:
    """When the ground sent ``command`` (with ``param2``, if given), from ``since_s`` on."""
    return [t for t, c, _p1, p2 in b.link.commands
            if c == command and t >= since_s and (param2 is None or p2 == param2)]


def finish_a_run(b: Bench) -> None:
    """As after a run that reached its goal: armed in AUTO, the mission complete."""
    events = run(setup(b), b)
    assert isinstance(ended(events), MissionComplete)
    assert b.vehicle.mode == RoverMode.AUTO and b.vehicle.armed and b.vehicle.executor.complete


def on_last_leg(b: Bench) -> bool:
    """The vehicle drives (or has finished) its mission's last leg."""
    v = b.vehicle
    count = v.missions.count()
    return v.executor.current_index == count - 1 and (v.executor.running or v.executor.complete)


def mission_complete_s(b: Bench) -> float:
    """When the vehicle said "Mission Complete" (the latest time)."""
    return max(t for t, text in b.vehicle.events.statustexts if text == "Mission Complete")


# -- the first run of the day ----------------------------------------------------------------


def test_waits_for_the_ekf_then_sets_the_first_item_arms_and_completes() -> None:
    b = bench(ekf_delay_s=6.0)
    seq = setup(b)
    events = run(seq, b)
    kinds = [type(e) for e in events]
    assert kinds[:5] == [VehicleReady, CurrentItemSet, Armed, ModeConfirmed, MissionStarted]
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4]
    assert isinstance(ended(events), MissionComplete)
    assert "last waypoint reached" in ended(events).how
    assert seq.phase is Phase.COMPLETE
    arms = commands(b, M.MAV_CMD_COMPONENT_ARM_DISARM)
    sets = commands(b, M.MAV_CMD_DO_SET_MISSION_CURRENT)
    modes = commands(b, M.MAV_CMD_DO_SET_MODE)
    assert arms and min(arms) >= 6.0 and modes and min(modes) >= 6.0
    assert sets and max(sets) <= min(arms)  # the first item is set before arming
    x, y = b.here_xy()
    assert math.hypot(x, y - 4 * LEG_M) <= WP_RADIUS_M + 0.5  # it did drive to the goal


def test_events_and_sequencer_read_as_sentences() -> None:
    b = bench()
    seq = setup(b, 2)
    events = run(seq, b)
    texts = [str(e) for e in events]
    assert texts[0] == "vehicle ready (position and home known)"
    assert "reached waypoint 1/2 (item 1)" in texts
    assert texts[-1].startswith("goal reached after ")
    assert repr(seq).startswith("<RunSequencer COMPLETE vehicle 1/1")
    assert not any("object at 0x" in t for t in texts)


def test_waypoints_are_counted_without_the_speed_item() -> None:
    b = bench()
    mission, route = plan(b, 3, speed_m_s=3.0)
    upload(b, mission)
    seq = sequencer(b, route)
    # ArduPilot reports a "do" item reached as it runs it (ModeAuto's verify_command_callback),
    # and so does sitl: the speed change is item 1 done, not a waypoint.
    events = run(seq, b)
    reached = [e for e in events if isinstance(e, WaypointReached)]
    assert [(e.seq, e.number, e.waypoints) for e in reached] == [
        (1, None, None), (2, 1, 3), (3, 2, 3), (4, 3, 3)]
    assert str(reached[0]) == "item 1 done"  # the speed change, not a waypoint
    assert seq.waypoint_count == 3 and isinstance(ended(events), MissionComplete)
    # Set to item 1 (the speed change), ArduPilot reports its next navigation item, 2.
    set_event = next(e for e in events if isinstance(e, CurrentItemSet))
    assert set_event.seq == 2
    assert "speed: 3.0 m/s" in [text for _t, text in b.vehicle.events.statustexts]


def test_auto_refused_while_the_ekf_converges_is_retried() -> None:
    # Home is known (the sequencer thinks it is ready) but AUTO is refused until 6 s, as while
    # the EKF's position is not good enough to navigate (sitl's refuse_auto knob).
    b = bench()
    b.vehicle.faults.refuse_auto = True

    def converge(now: float, seq: RunSequencer, b: Bench) -> None:
        if now >= 6.0:
            b.vehicle.faults.refuse_auto = False

    events = run(setup(b, with_route=False), b, on_tick=converge)
    assert any(isinstance(e, ModeConfirmed) for e in events)
    modes = commands(b, M.MAV_CMD_DO_SET_MODE, RoverMode.AUTO)
    assert len(modes) >= 2 and min(modes) < 6.0 <= max(modes)  # refused, then retried
    assert isinstance(ended(events), MissionComplete)


def test_an_accepted_mode_change_is_not_believed_until_the_heartbeat_shows_it() -> None:
    b = bench()
    b.vehicle.faults.ignore_mode_changes = True
    events = run(setup(b, ready_timeout_s=20.0), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_REJECTED
    assert "did not switch to AUTO" in failed.reason and "MANUAL" in failed.reason
    assert not any(isinstance(e, ModeConfirmed) for e in events)
    assert not b.vehicle.armed  # not left armed in a manual mode


# -- a second run on the same vehicle (issue: it never ended) ---------------------------------


def test_second_run_after_a_finished_one_leaves_auto_restarts_and_completes() -> None:
    b = bench(ekf_delay_s=0.0)
    finish_a_run(b)
    second_s, reported = b.now_s, len(b.vehicle.events.reached)
    seq = setup(b)  # the new mission starts where the rover stands: at the old goal
    events = run(seq, b)
    assert isinstance(ended(events), MissionComplete), ended(events)
    # HOLD first (leaving the finished mission's AUTO), then the first item, then AUTO.
    holds = commands(b, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD, since_s=second_s)
    sets = commands(b, M.MAV_CMD_DO_SET_MISSION_CURRENT, since_s=second_s)
    autos = commands(b, M.MAV_CMD_DO_SET_MODE, RoverMode.AUTO, since_s=second_s)
    assert holds and sets and autos and max(holds) <= min(sets) <= min(autos)
    assert b.reached_since(reported) == [1, 2, 3, 4]
    assert seq.route is not None and seq.route.goal_xy[1] > 7 * LEG_M  # past the old goal
    assert math.dist(b.here_xy(), seq.route.goal_xy) <= WP_RADIUS_M + 0.5  # and driven there


def test_second_run_after_an_interrupted_one_starts_from_the_first_item() -> None:
    b = bench(ekf_delay_s=0.0)

    def interrupt_on_the_way_to_item_3(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and b.vehicle.executor.current_index == 3:
            seq.stop("interrupted (Ctrl-C)", now)

    assert isinstance(ended(run(setup(b), b, on_tick=interrupt_on_the_way_to_item_3)), Stopped)
    v = b.vehicle
    assert v.mode == RoverMode.HOLD and v.armed and v.executor.current_index == 3
    reported = len(v.events.reached)
    events = run(setup(b), b)
    assert isinstance(ended(events), MissionComplete)
    assert b.reached_since(reported) == [1, 2, 3, 4]  # not resumed at item 3
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4]


def test_old_reports_of_a_finished_mission_do_not_end_the_new_one() -> None:
    # The finished mission's "complete" and its last item reached arrive before the new run
    # has set its first item: neither may count.
    b = bench(ekf_delay_s=0.0)
    finish_a_run(b)
    reported = len(b.vehicle.events.reached)
    seq = setup(b)
    seq.start(b.now_s)
    v = b.vehicle
    seq.receive(decoded(M.MAVLink_mission_item_reached_message(seq.last_seq)), b.now_s)
    old_complete = v.executor.current_message(v.missions.count())
    assert old_complete.mission_state == COMPLETE
    seq.receive(decoded(old_complete), b.now_s)
    events = run(seq, b, started=True)
    assert isinstance(ended(events), MissionComplete)
    assert b.reached_since(reported) == [1, 2, 3, 4]


def test_a_vehicle_that_stays_complete_gets_a_verdict() -> None:
    # It refuses to move its current item: the run says so instead of waiting for ever.
    b = bench(ekf_delay_s=0.0)
    finish_a_run(b)
    b.vehicle.faults.ignore_set_current = True
    second_s = b.now_s
    events = run(setup(b, command_timeout_s=5.0), b, for_s=60.0)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_REJECTED
    assert "did not make item 1 its current mission item" in failed.reason
    assert "mission complete" in failed.reason
    assert not [t for t, c, p1, _p2 in b.link.commands
                if c == M.MAV_CMD_COMPONENT_ARM_DISARM and p1 == 1 and t >= second_s]


def test_in_auto_but_the_mission_never_runs_is_held_with_its_own_code() -> None:
    b = bench()
    b.vehicle.faults.mission_stays_stopped_in_auto = True
    events = run(setup(b, start_timeout_s=6.0), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "did not start the mission within 6 s" in failed.reason
    assert failed.holding and b.vehicle.mode == RoverMode.HOLD
    assert b.here_xy() == pytest.approx((0.0, 0.0), abs=0.05)  # it never moved


# -- the end of a mission, through loss ------------------------------------------------------


def lose_on_last_leg(b: Bench, types: set[str]) -> None:
    """The link loses the vehicle's messages of ``types`` once it drives its last leg."""
    b.link.lose = lambda message: message.get_type() in types and on_last_leg(b)


@pytest.mark.parametrize("dropped, how", [
    ({"MISSION_ITEM_REACHED"}, "reported the mission complete"),
    ({"MISSION_ITEM_REACHED", "STATUSTEXT"}, "reported the mission complete"),
    ({"MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT"}, "stopped"),
])
def test_the_end_is_seen_when_the_final_messages_are_lost(dropped: set[str], how: str) -> None:
    b = bench()
    events = run(setup(b, 5), b, for_s=60.0)
    assert isinstance(ended(events), MissionComplete)  # all delivered: the plain case
    assert "last waypoint reached" in ended(events).how
    b = bench()
    lose_on_last_leg(b, dropped)
    events = run(setup(b, 5), b, for_s=60.0)
    done = ended(events)
    assert isinstance(done, MissionComplete), done
    assert how in done.how
    # Seen soon after the vehicle's own end: at once from its report, or once it has braked
    # to a stop (about 1.5 s from WP_RADIUS at sitl's 1 m/s²) and a retry interval has passed
    # (with the old 10 m/s model: within 2.5 s of five 1 s legs).
    assert 0.0 <= done.time_s - mission_complete_s(b) <= 3.0


def test_only_the_last_reached_is_lost_on_the_last_leg_the_position_decides() -> None:
    # The end's messages never make it; the last MISSION_CURRENT the ground has says "active,
    # the last item" (the one sent as the last leg began), so the position decides.
    b = bench()
    v = b.vehicle
    b.link.lose = lambda message: message.get_type() in (
        "MISSION_ITEM_REACHED", "MISSION_CURRENT") and v.executor.complete
    events = run(setup(b, 3), b, for_s=60.0)
    done = ended(events)
    assert isinstance(done, MissionComplete) and "on the last leg" in done.how


def test_a_mission_that_ends_before_the_first_progress_line() -> None:
    # One waypoint within the acceptance radius: it is reached as AUTO begins; the run still
    # ends complete at once.
    b = bench(WP_RADIUS=12.0)
    events = run(setup(b, 1), b, for_s=30.0)
    done = ended(events)
    assert isinstance(done, MissionComplete)
    assert done.driving_s < 1.5
    assert not any(isinstance(e, RunFailed) for e in events)


def test_mission_end_behaviour_switching_to_manual_at_the_goal_is_the_end() -> None:
    b = bench(MIS_DONE_BEHAVE=3)  # MANUAL at the end
    lose_on_last_leg(b, {"MISSION_ITEM_REACHED", "MISSION_CURRENT"})
    events = run(setup(b, 3), b, for_s=60.0)
    done = ended(events)
    assert isinstance(done, MissionComplete), done
    assert "switched to MANUAL at the goal" in done.how
    assert b.vehicle.mode == RoverMode.MANUAL


def test_leaving_auto_away_from_the_goal_is_still_a_fault() -> None:
    b = bench()

    def self_hold(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and now >= 7.0 and b.vehicle.mode == RoverMode.AUTO:
            b.vehicle.set_mode(RoverMode.HOLD, now)  # its next heartbeat shows it

    events = run(setup(b, 30), b, on_tick=self_hold)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_FAULT
    assert "left AUTO by itself: now HOLD" in failed.reason and failed.holding


# -- the watchdog -----------------------------------------------------------------------------


def block_wheels_at(at_s: float, blocked_at: list[float]) -> Hook:
    """A hook that blocks the rover's wheels once it drives at ``at_s``, noting when."""
    def block(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and now >= at_s and not b.vehicle.wheels_blocked:
            b.vehicle.wheels_blocked = True
            blocked_at.append(now)
    return block


def test_a_stalled_rover_is_held_and_the_run_fails_with_its_own_code() -> None:
    b = bench()
    blocked_at: list[float] = []
    events = run(setup(b, 10, stall_timeout_s=8.0), b, on_tick=block_wheels_at(6.0, blocked_at))
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no progress for 8 s" in failed.reason and "speed 0.0 m/s" in failed.reason
    assert failed.holding and b.vehicle.mode == RoverMode.HOLD
    noticed_s = failed.time_s - blocked_at[0]
    # The bound counts from the last progress (1 m less to go): at 2 m/s that came up to
    # 0.5 s and a position interval before the block; sitl shows HOLD at once.
    assert 8.0 - 0.5 - 0.25 <= noticed_s <= 8.0 + 0.5


def test_moving_without_getting_closer_ends_at_the_longer_bound() -> None:
    b = bench()

    def circle(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and now >= 6.0:
            b.vehicle.faults.circling = True

    events = run(setup(b, 10, stall_timeout_s=5.0, no_progress_timeout_s=20.0), b,
                 on_tick=circle)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    # sitl circles at its WP_SPEED, 2 m/s (the old model: 10 m/s).
    assert "no progress for 20 s although moving at 2.0 m/s" in failed.reason


def test_without_the_route_a_stall_is_seen_in_the_reached_waypoints() -> None:
    b = bench()
    events = run(setup(b, 10, with_route=False, no_progress_timeout_s=12.0), b,
                 on_tick=block_wheels_at(9.0, []))
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no waypoint reached for 12 s" in failed.reason
    reached = [e.time_s for e in events if isinstance(e, WaypointReached)]
    assert reached and 12.0 <= failed.time_s - max(reached) <= 12.0 + 1.5


def test_slow_but_steady_progress_is_not_a_stall() -> None:
    b = bench(WP_SPEED=0.15)  # below stall_speed
    events = run(setup(b, 3, stall_timeout_s=10.0), b, for_s=400.0)
    assert isinstance(ended(events), MissionComplete)
    # It did drive that slowly (to within WP_RADIUS of the goal).
    assert ended(events).driving_s > (3 * LEG_M - WP_RADIUS_M) / 0.15


def test_positions_that_stop_coming_end_the_run() -> None:
    b = bench()

    def lose_positions(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and now >= 5.0:
            b.link.drop_types.add("GLOBAL_POSITION_INT")
            b.vehicle.wheels_blocked = True

    events = run(setup(b, 20, stall_timeout_s=6.0), b, on_tick=lose_positions)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS
    assert "no position from the vehicle for 6 s" in failed.reason


# -- where the rover stands -------------------------------------------------------------------


def test_a_vehicle_away_from_the_routes_start_is_refused_before_arming() -> None:
    b = bench()
    events = run(setup(b, start_xy=(0.0, 12.0), start_tolerance_m=5.0), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_POSITION
    assert "12.0 m from the route's start" in failed.reason
    assert not commands(b, M.MAV_CMD_COMPONENT_ARM_DISARM)


def test_a_vehicle_within_the_tolerance_of_the_start_runs() -> None:
    b = bench()
    events = run(setup(b, start_xy=(0.0, 3.0), start_tolerance_m=5.0), b)
    assert isinstance(ended(events), MissionComplete)


# -- stops, links, faults ---------------------------------------------------------------------


def test_stop_during_the_mission_holds_and_confirms() -> None:
    b = bench()

    def interrupt(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and now >= 8.0:
            seq.stop("interrupted (Ctrl-C)", now)

    seq = setup(b, 20)
    events = run(seq, b, on_tick=interrupt)
    assert isinstance(ended(events), Stopped) and seq.phase is Phase.STOPPED
    assert b.vehicle.mode == RoverMode.HOLD
    holds = commands(b, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD)
    assert holds and min(holds) >= 8.0


def test_lost_link_during_the_mission_sends_hold_and_fails_with_the_link_code() -> None:
    b = bench()
    b.link.silent_from_s = 10.0
    seq = setup(b, 30, link_timeout_s=3.0, stop_timeout_s=4.0)
    events = run(seq, b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.LINK
    assert "link lost" in failed.reason
    holds = commands(b, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD)
    assert holds and min(holds) >= 12.0 - 1e-6  # after the heartbeat timeout, HOLD is sent
    assert b.vehicle.mode == RoverMode.HOLD  # and heard, though the ground never knew
    assert seq.next_deadline_s() is None


def fenced_bench() -> Bench:
    """A rover with a circular fence of 15 m around home, whose breach means RTL."""
    return bench(FENCE_ENABLE=1, FENCE_TYPE=2, FENCE_RADIUS=15.0, FENCE_ACTION=1)


def test_fence_breach_is_reported_and_the_fence_action_left_alone() -> None:
    b = fenced_bench()
    events = run(setup(b, 30), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.FENCE_BREACH
    assert "fence breach: Circle fence breached" in failed.reason
    breach_s = b.vehicle.events.fence_breaches[0][0]
    assert b.vehicle.mode == RoverMode.RTL  # its own action, not overridden by a HOLD
    assert not commands(b, M.MAV_CMD_DO_SET_MODE, RoverMode.HOLD, since_s=breach_s)


def test_fence_breach_shown_by_the_heartbeat_before_its_text_is_still_a_breach() -> None:
    # The breach's text is held back 0.5 s on the way (the heartbeat showing RTL arrives
    # first), then delivered.
    b = fenced_bench()
    held: list[tuple[float, Any]] = []

    def hold_back(message: Any) -> bool:
        if message.get_type() == "STATUSTEXT" and b"fence" in bytes(message.text, "ascii"):
            held.append((b.now_s, message))
            return True
        return False

    def deliver_late(now: float, seq: RunSequencer, b: Bench) -> None:
        if held and now >= held[0][0] + 0.5:
            seq.receive(held.pop()[1], now)

    b.link.lose = hold_back
    events = run(setup(b, 30), b, on_tick=deliver_late)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.FENCE_BREACH
    assert "fence breach" in failed.reason and "now in RTL" in failed.reason


def test_error_text_while_driving_holds_the_vehicle() -> None:
    b = bench()
    rock = Obstacle("rock", box(-2.0, 24.0, 2.0, 26.0))
    b.vehicle.collision = CollisionMonitor(Map(obstacles=(rock,)))
    events = run(setup(b, 30), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_FAULT
    assert "Collision: entered rock" in failed.reason and failed.holding


def test_arming_refused_gives_the_prearm_reason() -> None:
    b = bench(ekf_delay_s=1.5)
    b.vehicle.faults.refuse_arming = True
    events = run(setup(b, arm_attempts=3), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_REJECTED
    assert f"PreArm: {PREARM_FAULT_TEXT}" in failed.reason
    # a battery below minimum does not clear by itself: no second attempt
    assert len(commands(b, M.MAV_CMD_COMPONENT_ARM_DISARM)) == 1
    assert not b.vehicle.armed


def test_never_ready_names_what_is_missing() -> None:
    b = bench(ekf_delay_s=1e9)
    events = run(setup(b, ready_timeout_s=10.0), b)
    failed = ended(events)
    assert isinstance(failed, RunFailed)
    assert "no home position after 10 s" in failed.reason
    assert not commands(b, M.MAV_CMD_COMPONENT_ARM_DISARM)


def test_messages_from_another_system_are_ignored() -> None:
    b = bench()

    def spoof(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING:
            hb = M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER, 3, 1, RoverMode.HOLD, 4, 3)
            seq.receive(decoded(hb, system=42), now)
            seq.receive(decoded(M.MAVLink_mission_item_reached_message(6), system=42), now)
            seq.receive(decoded(M.MAVLink_mission_current_message(6, 6, COMPLETE, 0),
                                system=42), now)

    events = run(setup(b, 6), b, on_tick=spoof)
    assert isinstance(ended(events), MissionComplete)
    assert [e.seq for e in events if isinstance(e, WaypointReached)] == [1, 2, 3, 4, 5, 6]


def test_every_wait_has_a_deadline_while_the_run_is_on() -> None:
    b = bench()
    seen = []

    def check(now: float, seq: RunSequencer, b: Bench) -> None:
        deadline = seq.next_deadline_s()
        seen.append(seq.phase)
        assert deadline is not None and math.isfinite(deadline)

    run(setup(b), b, on_tick=check)
    assert {Phase.SETTING_CURRENT, Phase.DRIVING} <= set(seen)


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="link_timeout_s: must be a finite number > 0"):
        RunConfig(link_timeout_s=0)
    with pytest.raises(ValueError, match="stall_timeout_s"):
        RunConfig(stall_timeout_s=float("nan"))


def _text_while_driving(text: bytes) -> tuple[list[Any], list[float]]:
    b = bench()
    sent: list[float] = []

    def news(now: float, seq: RunSequencer, b: Bench) -> None:
        if seq.phase is Phase.DRIVING and not sent:
            message = M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, text)
            seq.receive(decoded(message), now)
            sent.append(now)

    return run(setup(b, 30), b, on_tick=news), sent


def test_news_the_vehicle_sends_at_critical_severity_is_no_fault() -> None:
    """ArduPilot SITL said "EKF failsafe cleared" (CRITICAL, Rover/ekf_check.cpp) mid-mission
    soon after boot, and the run stopped for it as a fault: it is the end of one."""
    events, sent = _text_while_driving(b"EKF failsafe cleared")
    assert sent and isinstance(ended(events), MissionComplete)


def test_a_fault_the_vehicle_reports_at_critical_severity_still_stops_the_run() -> None:
    events, sent = _text_while_driving(b"EKF failsafe")
    failed = ended(events)
    assert sent and isinstance(failed, RunFailed) and failed.kind is ErrorKind.VEHICLE_FAULT
    assert "EKF failsafe" in failed.reason and failed.holding
