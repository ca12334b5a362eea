"""The run sequencer over several goals, against the simulated rover in memory on explicit time
(the bench of ``test_run_sequencer``): an event per goal, at the first of the vehicle's signals
for it and once; a hold at a goal longer than the stall timeout is no stall, and a rover that
stays after its hold is one again; a route back to its start does not end where it begins.

The missions: waypoints ``LEG_M`` apart, north from where the rover stands; the goals are some
of them, each with a hold (param1) as ``route_to_mission`` writes it.
"""

from __future__ import annotations

from typing import Any

from memory_vehicle import TestClock
from test_run_sequencer import LEG_M, WP_RADIUS_M, Bench, bench, run, upload

from rover_nfs.errors import ErrorKind
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.mission import Frame, Mission, MissionItem
from rover_nfs.run.goals import GoalReached, GoalTracker
from rover_nfs.run.progress import MissionRoute
from rover_nfs.run.sequencer import MissionComplete, RunConfig, RunFailed, RunSequencer

Offsets = list[tuple[float, float]]


def tour(b: Bench, offsets: Offsets, goals: tuple[int, ...], *, hold_s: float = 0.0,
         goal_count: int | None = None, **config: Any) -> RunSequencer:
    """Upload waypoints at ``offsets`` (metres from where the rover stands), those at indices
    ``goals`` being goals held ``hold_s`` s (only the first ``goal_count``: the rest end a
    way back), and a sequencer for them."""
    here = b.here_xy()
    lat, lon = b.frame.to_latlon(0.0, 0.0)
    items = [MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=float(lat), lon_deg=float(lon),
                         alt_m=b.vehicle.config.home_alt_m)]
    for i, (dx, dy) in enumerate(offsets):
        wlat, wlon = b.frame.to_latlon(here[0] + dx, here[1] + dy)
        items.append(MissionItem.waypoint(float(wlat), float(wlon), 0.0,
                                          hold_s=hold_s if i in goals else 0.0))
    mission = Mission(tuple(items), home_seq0=True)
    upload(b, mission)
    route = MissionRoute.from_mission(mission, b.frame, here,
                                      goals_at=tuple(g + 1 for g in goals),
                                      goal_count=goal_count)
    config.setdefault("acceptance_radius_m", WP_RADIUS_M)
    return RunSequencer(target_system=1, target_component=1, route=route,
                        config=RunConfig(**config))


NORTH = [(0.0, LEG_M * k) for k in range(1, 7)]


def goal_events(events: list[Any]) -> list[GoalReached]:
    return [e for e in events if isinstance(e, GoalReached)]


def test_each_goal_is_reported_once_in_order_at_its_first_signal() -> None:
    b = bench()
    seq = tour(b, NORTH, (1, 3, 5))
    events = run(seq, b)
    assert isinstance(events[-1], MissionComplete), events[-1]
    goals = goal_events(events)
    assert [(g.number, g.goals, g.seq) for g in goals] == [(1, 3, 2), (2, 3, 4), (3, 3, 6)]
    assert [g.time_s for g in goals] == sorted(g.time_s for g in goals)
    for g in goals:
        # Where the rover was: at the goal, within the acceptance radius (and a step).
        assert g.distance_m is not None and g.distance_m <= WP_RADIUS_M + 0.5
        assert g.position_xy is not None and g.lat_deg is not None
    # The event came before (or with) the waypoint's own report, never after it.
    reached = {e.seq: e.time_s for e in events if type(e).__name__ == "WaypointReached"}
    assert all(g.time_s <= reached[g.seq] for g in goals)
    assert seq.goals_reached == goals and seq.goal_number is None


def lose_around_goal_1(b: Bench, also: Any) -> None:
    """The positions within 5 m of goal 1 (20 m north) are lost, and what ``also(message)``
    says."""
    start_y = b.here_xy()[1]

    def lose(message: Any) -> bool:
        if message.get_type() == "GLOBAL_POSITION_INT":
            y = b.frame.to_local(message.lat / 1e7, message.lon / 1e7)[1] - start_y
            return 2 * LEG_M - 5.0 < y < 2 * LEG_M + 5.0
        return bool(also(message))

    b.link.lose = lose


def test_a_later_goals_report_settles_the_ones_before_it() -> None:
    # Goal 1's position is never seen near it, its texts and reports are lost: the vehicle's
    # word for goal 2 settles goal 1 as passed.
    b = bench()
    seq = tour(b, NORTH[:4], (1, 3))

    def reports(message: Any) -> bool:
        kind = message.get_type()
        # Goal 1's item (2), the next (3), and the current item 4 (past 3) are lost.
        return kind == "STATUSTEXT" or (
            kind in ("MISSION_ITEM_REACHED", "MISSION_CURRENT") and (
                2 <= message.seq <= 3 or (kind == "MISSION_CURRENT" and message.seq == 4)))

    lose_around_goal_1(b, reports)
    events = run(seq, b)
    goals = goal_events(events)
    assert [g.number for g in goals] == [1, 2]
    assert goals[0].time_s == goals[1].time_s
    assert goals[0].how == "passed on the way to goal 2"


def test_the_current_item_past_a_goal_settles_it_when_all_else_is_lost() -> None:
    # Goal 1's texts, its item's report and the positions near it are lost: the vehicle's
    # MISSION_CURRENT going on to item 3 says it was passed.
    b = bench()
    seq = tour(b, NORTH[:4], (1, 3))
    lose_around_goal_1(b, lambda m: m.get_type() in ("STATUSTEXT", "MISSION_ITEM_REACHED"))
    events = run(seq, b)
    first, second = goal_events(events)
    assert first.how == "the vehicle went on to item 3"
    assert first.time_s < second.time_s - LEG_M / 2.0  # seen on the way, not at the end


def test_a_hold_longer_than_the_stall_timeout_is_no_stall() -> None:
    b = bench()
    seq = tour(b, NORTH[:4], (1, 3), hold_s=20.0, stall_timeout_s=5.0,
               no_progress_timeout_s=12.0)
    events = run(seq, b)
    assert isinstance(events[-1], MissionComplete), events[-1]
    first, last = goal_events(events)
    assert first.hold_s == 20.0
    # The rover stood at goal 1 for its 20 s, and the run waited out the last goal's hold.
    assert last.time_s - first.time_s >= 20.0 + 2 * LEG_M / 2.0
    assert events[-1].time_s - last.time_s >= 20.0
    texts = [text for _t, text in b.vehicle.events.statustexts]
    assert "Reached waypoint #2. Loiter for 20 seconds" in texts


def test_a_rover_that_stays_after_its_hold_is_a_stall() -> None:
    b = bench()
    seq = tour(b, NORTH[:4], (1, 3), hold_s=10.0, stall_timeout_s=5.0)
    reached: list[float] = []

    def block(now_s: float, s: RunSequencer, bench_: Bench) -> None:
        if s.goals_reached and not reached:
            reached.append(now_s)
            bench_.vehicle.wheels_blocked = True  # it will not move on after its hold

    events = run(seq, b, on_tick=block)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS, failed
    # Not while it held (10 s), but once the hold was over and it stayed (5 s more).
    assert failed.time_s >= reached[0] + 10.0 + 5.0 - 1.5
    assert failed.time_s <= reached[0] + 10.0 + 5.0 + 3.0
    assert [g.number for g in goal_events(events)] == [1]


def test_a_hold_the_vehicle_never_reports_ended_is_bounded() -> None:
    # Its texts, reports and current item lost: the hold counts for the hold plus the margin,
    # then a rover that has not moved on is a stall again.
    b = bench()
    seq = tour(b, NORTH[:4], (1, 3), hold_s=10.0, stall_timeout_s=5.0, hold_margin_s=4.0)
    reached: list[float] = []

    def block(now_s: float, s: RunSequencer, bench_: Bench) -> None:
        if s.goals_reached and not reached:
            reached.append(now_s)
            bench_.vehicle.wheels_blocked = True
            bench_.link.drop_types = {"MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT"}

    events = run(seq, b, on_tick=block)
    failed = events[-1]
    assert isinstance(failed, RunFailed) and failed.kind is ErrorKind.NO_PROGRESS, failed
    assert reached[0] + 10.0 + 4.0 + 5.0 - 1.5 <= failed.time_s <= reached[0] + 22.0


def test_a_route_back_to_its_start_does_not_end_where_it_begins() -> None:
    b = bench()
    there_and_back = [(0.0, LEG_M), (0.0, 2 * LEG_M), (0.0, LEG_M), (0.0, 0.0)]
    start = b.here_xy()
    # One goal, 20 m north; the way back ends where the rover stands now (as FieldRun builds
    # a route with --return: the way back's end is no goal).
    seq = tour(b, there_and_back, (1, 3), goal_count=1)

    def slow_to_start(now_s: float, s: RunSequencer, bench_: Bench) -> None:
        # A rover that stands a few seconds in AUTO before it moves: standing at its end.
        since_s = s.driving_since_s
        bench_.vehicle.wheels_blocked = since_s is not None and now_s < since_s + 3.0

    events = run(seq, b, on_tick=slow_to_start)
    assert isinstance(events[-1], MissionComplete), events[-1]
    (goal,) = goal_events(events)
    assert goal.number == 1 and events[-1].time_s > goal.time_s + 2 * LEG_M / 2.0
    assert b.vehicle.events.reached[-1] == 4  # it drove there and back
    x, y = b.here_xy()
    assert abs(x - start[0]) + abs(y - start[1]) <= 2 * WP_RADIUS_M + 1.0


def test_the_distance_left_does_not_take_a_short_cut_past_the_next_goal() -> None:
    frame = LocalFrame(GeoOrigin(-35.0, 149.0, 0.0))
    route = MissionRoute(frame, (0.0, 0.0), ((0.0, 10.0), (0.0, 20.0), (0.0, 10.0), (0.0, 0.0)),
                         (1, 2, 3, 4), (1,), (0.0,))
    # At the start, the end (the start again) is 0 m away, but goal 1 is not reached yet.
    assert route.distance_left_m((0.0, 0.0), 1) == 40.0
    assert route.distance_left_m((0.0, 20.0), 2, goals_reached=1) == 20.0


def test_the_tracker_reads_ardupilots_words_and_restarts_the_hold_with_them() -> None:
    frame = LocalFrame(GeoOrigin(-35.0, 149.0, 0.0))
    route = MissionRoute(frame, (0.0, 0.0), ((0.0, 10.0), (0.0, 20.0)), (1, 3), (0, 1),
                         (5.0, 5.0))
    tracker = GoalTracker(route, acceptance_radius_m=2.0, margin_s=3.0)
    clock = TestClock()
    tracker.on_position((0.0, 8.5), -35.0, 149.0, clock())  # 1.5 m away: reached
    (event,) = tracker.events()
    assert (event.number, event.how) == (1, "within the acceptance radius 2 m")
    assert tracker.holding(1.0) and tracker.hold == (1, 5.0)
    tracker.on_text("Reached waypoint #1. Loiter for 5 seconds", 2.0)  # its timer starts here
    assert tracker.events() == []  # once per goal
    assert tracker.holding(9.9) and not tracker.holding(10.0)  # 2 + 5 + 3
    assert tracker.released_s == 10.0
    tracker.on_text("Reached waypoint #3", 30.0)
    (second,) = tracker.events()
    assert second.number == 2 and second.how == "the vehicle said \"Reached waypoint #3\""
    tracker.on_item_reached(3, 35.0)  # the hold's end, as the vehicle reports it
    assert not tracker.holding(35.0) and tracker.released_s == 35.0
