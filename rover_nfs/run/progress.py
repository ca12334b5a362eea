"""Where the rover is along its mission: waypoint numbers, goals, distance left, the progress
line.

:class:`MissionRoute` is the mission's waypoints in the map's metres, each with its mission
sequence number, and which of them are goals (a route through several goals: each goal's
waypoint and the hold there), so that what the vehicle reports (its position, the
``MISSION_CURRENT`` item) becomes "goal 2 of 3, waypoint 5 of 11, 84.2 m left". Pure: it
converts with the map's :class:`~rover_nfs.geodesy.LocalFrame` and reads no clock.

A user's own mission routed around the obstacles (``run --through``,
:meth:`MissionRoute.from_through`) drives more than waypoints: its waypoints are every item
driven to a position of its own (inserted ones too, loiters by their centre), its goals the
user's such items, and every item the vehicle waits at has its hold (a waypoint's or
``NAV_LOITER_TIME``'s param1, ``NAV_DELAY``'s, ``NAV_LOITER_UNLIM`` for ever). A ``DO_JUMP``
that is taken makes the distance left unknown (:attr:`MissionRoute.loops`: which lap the rover
drives is the vehicle's count), and one that goes back over the last waypoint
(:attr:`MissionRoute.end_jumps`) means the last waypoint is passed before the end: the end is
then the vehicle's word (or the last waypoint after the last of those jumps was taken).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.model import Point as XY
from rover_nfs.mission.model import Command, Mission
from rover_nfs.text import format_number

if TYPE_CHECKING:
    from rover_nfs.mission.through import ThroughResult

__all__ = ["MissionRoute", "format_progress"]

# MAV_CMD numbers a user's mission may drive (Command names those the package builds).
_LOITER_UNLIM = 17
_LOITER_TURNS = 18
_LOITER_TIME = 19
_NAV_DELAY = 93
_POSITIONED = frozenset({Command.NAV_WAYPOINT, _LOITER_UNLIM, _LOITER_TURNS, _LOITER_TIME})


@dataclass(frozen=True)
class MissionRoute:
    """The waypoints a mission drives, in local metres, by mission sequence number.

    ``start_xy`` is where the route begins (the planned start); ``waypoints_xy[i]`` is the
    waypoint with sequence number ``waypoint_seqs[i]``; the last one is the mission's end.
    ``goal_waypoints`` are the indices (in ``waypoints_xy``) of the goals, in visiting order
    (default: the last waypoint alone), each held ``goal_holds_s`` seconds; a route that comes
    back to its start ends after its last goal.
    """

    frame: LocalFrame
    start_xy: XY
    waypoints_xy: tuple[XY, ...]
    waypoint_seqs: tuple[int, ...]
    goal_waypoints: tuple[int, ...] = ()
    goal_holds_s: tuple[float, ...] = ()
    #: (seq, seconds) of every item the vehicle waits at (``inf``: for ever); default: the
    #: goals' holds.
    item_holds_s: tuple[tuple[int, float], ...] = ()
    #: A ``DO_JUMP`` is taken: the distance left is not known.
    loops: bool = False
    #: The ``DO_JUMP`` items (seq, repeats) that go back over the last waypoint.
    end_jumps: tuple[tuple[int, int], ...] = ()
    #: The mission never ends by itself (a jump for ever, a ``NAV_LOITER_UNLIM``), or does not
    #: end at its last waypoint (an RTL, a circle after it): only the vehicle's word ends it.
    end_by_vehicle_only: bool = False
    #: A mission that jumps for ever, or loiters for ever: the run is the user's to stop.
    for_ever: bool = False
    #: The ``NAV_LOITER_TURNS`` items: circling them is driving, though it gains no distance.
    circle_seqs: tuple[int, ...] = ()
    #: (seq, where it drives to) of the items that drive to no position of their own (RTL:
    #: home).
    item_targets_xy: tuple[tuple[int, XY], ...] = ()
    #: Metres from each waypoint to the goal along the route (0 for the last).
    _after_m: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.waypoints_xy or len(self.waypoints_xy) != len(self.waypoint_seqs):
            raise ValueError("a mission route needs one sequence number per waypoint, and at "
                             "least one waypoint")
        after = [0.0]
        for a, b in zip(reversed(self.waypoints_xy[:-1]), reversed(self.waypoints_xy[1:]),
                        strict=True):
            after.append(after[-1] + math.dist(a, b))
        object.__setattr__(self, "_after_m", tuple(reversed(after)))
        last = len(self.waypoints_xy) - 1
        if not self.goal_waypoints:
            object.__setattr__(self, "goal_waypoints", (last,))
        if not self.goal_holds_s:
            object.__setattr__(self, "goal_holds_s", (0.0,) * len(self.goal_waypoints))
        goals = self.goal_waypoints
        if (len(self.goal_holds_s) != len(goals) or any(not 0 <= g <= last for g in goals)
                or any(a >= b for a, b in itertools.pairwise(goals))):
            raise ValueError("goal_waypoints must be increasing waypoint indices, each with "
                             "one hold")

    @classmethod
    def from_mission(cls, mission: Mission, frame: LocalFrame, start_xy: XY, *,
                     goals_at: Sequence[int] = (), goal_count: int | None = None
                     ) -> MissionRoute:
        """The ``NAV_WAYPOINT`` items of ``mission`` (home, at seq 0, is not a waypoint).

        ``goals_at`` are the route's goal indices (:attr:`~rover_nfs.planning.Route.goals_at`:
        in the route's points, whose first is the start, so waypoint ``i`` is point ``i + 1``);
        only the first ``goal_count`` of them are goals (the rest: the way back to the start).
        Without them the last waypoint is the goal. Each goal's hold is its waypoint's
        (param1).
        """
        seqs: list[int] = []
        points: list[XY] = []
        holds: list[float] = []
        first = 1 if mission.home_seq0 else 0
        for seq, item in enumerate(mission.items):
            if seq < first or item.command != Command.NAV_WAYPOINT:
                continue
            x, y = frame.to_local(item.lat_deg, item.lon_deg)
            seqs.append(seq)
            points.append((float(x), float(y)))
            holds.append(float(item.param1))
        # Without goals given, the last waypoint is the one goal.
        goals = tuple(at - 1 for at in goals_at)[:goal_count] or (
            (len(points) - 1,) if points else ())
        return cls(frame, (float(start_xy[0]), float(start_xy[1])), tuple(points), tuple(seqs),
                   goals, tuple(holds[g] for g in goals))

    @classmethod
    def from_through(cls, result: ThroughResult, mission: Mission, frame: LocalFrame,
                     start_xy: XY) -> MissionRoute:
        """The route of ``mission``: ``result.mission`` as the vehicle holds it (the same
        items, home at seq 0 or not) routed by :func:`~rover_nfs.mission.through.
        route_mission_through`; its goals are the items ``result.positioned_seqs`` names."""
        shift = 0 if mission.home_seq0 == result.mission.home_seq0 else -1
        goal_seqs = {seq + shift for seq in result.positioned_seqs}
        seqs: list[int] = []
        points: list[XY] = []
        holds: list[tuple[int, float]] = []
        jumps: list[tuple[int, int, int]] = []  # seq, target, repeats
        circles: list[int] = []
        targets: list[tuple[int, XY]] = []
        first = 1 if mission.home_seq0 else 0
        home = mission.items[0] if mission.home_seq0 and mission.items else None
        for seq, item in enumerate(mission.items):
            if seq < first:
                continue
            command = item.command
            if command == _LOITER_TURNS:
                circles.append(seq)
            if command == Command.NAV_RETURN_TO_LAUNCH and home is not None and home.is_global:
                hx, hy = frame.to_local(home.lat_deg, home.lon_deg)
                targets.append((seq, (float(hx), float(hy))))
            if command == Command.DO_JUMP:
                repeats = int(item.param2) if math.isfinite(item.param2) else 0
                jumps.append((seq, int(item.param1), repeats))
            elif command == _NAV_DELAY:
                holds.append((seq, max(float(item.param1), 0.0)))
            elif command == _LOITER_UNLIM:
                holds.append((seq, math.inf))
            elif command in (Command.NAV_WAYPOINT, _LOITER_TIME) and item.param1 >= 1:
                holds.append((seq, float(int(item.param1))))  # whole seconds, as Rover
            if command in _POSITIONED and (item.lat_deg, item.lon_deg) != (0.0, 0.0):
                x, y = frame.to_local(item.lat_deg, item.lon_deg)
                seqs.append(seq)
                points.append((float(x), float(y)))
        if not points:
            raise ValueError("the mission drives to no position")
        hold_of = dict(holds)
        goals = tuple(i for i, seq in enumerate(seqs) if seq in goal_seqs) or (len(seqs) - 1,)
        last = seqs[-1]
        # ArduPilot ends the mission at a jump to home (seq 0) or past the end: not taken.
        taken = [(seq, target, n) for seq, target, n in jumps
                 if 1 <= target < len(mission.items) and (n == -1 or n >= 1)]
        end_jumps = tuple((seq, n) for seq, target, n in taken if target <= last < seq)
        for_ever = any(n == -1 for _s, _t, n in taken) or math.inf in hold_of.values()
        nav_after = any(item.command == Command.NAV_RETURN_TO_LAUNCH
                        for item in mission.items[last + 1:])
        return cls(frame, (float(start_xy[0]), float(start_xy[1])), tuple(points), tuple(seqs),
                   goals, tuple(hold_of.get(seqs[g], 0.0) for g in goals),
                   item_holds_s=tuple(holds), loops=bool(taken), end_jumps=end_jumps,
                   end_by_vehicle_only=(for_ever or nav_after
                                        or mission.items[last].command == _LOITER_TURNS),
                   for_ever=for_ever, circle_seqs=tuple(circles),
                   item_targets_xy=tuple(targets))

    @property
    def left_unknown(self) -> str | None:
        """Why the distance left is not known (``None``: it is): a loop whose lap is the
        vehicle's count, or an end that is no waypoint (an RTL, a circle)."""
        if self.loops:
            return "DO_JUMP loop"
        if self.end_by_vehicle_only:
            return "ends off the waypoints"
        return None

    def target_of_seq(self, seq: int | None) -> XY | None:
        """Where item ``seq`` drives to: its waypoint, or home for an RTL (``None``: not
        known, or it drives nowhere)."""
        found = self.xy_of_seq(seq)
        if found is None and seq is not None:
            found = dict(self.item_targets_xy).get(seq)
        return found

    @property
    def holds_by_seq(self) -> dict[int, float]:
        """The seconds the vehicle waits at each item that has a hold (``inf``: for ever)."""
        if self.item_holds_s:
            return dict(self.item_holds_s)
        return {self.waypoint_seqs[g]: h for g, h in zip(self.goal_waypoints,
                                                        self.goal_holds_s, strict=True) if h > 0}

    def xy_of_seq(self, seq: int | None) -> XY | None:
        """Where the waypoint with sequence number ``seq`` is (``None``: no such waypoint)."""
        number = None if seq is None else self.number_of_waypoint(seq)
        return None if number is None else self.waypoints_xy[number - 1]

    # -- the mission's numbering --------------------------------------------------------------

    @property
    def goal_xy(self) -> XY:
        """The mission's end: its last waypoint (the last goal, or the start come back to)."""
        return self.waypoints_xy[-1]

    @property
    def goal_count(self) -> int:
        return len(self.goal_waypoints)

    @property
    def goal_seqs(self) -> tuple[int, ...]:
        """The mission sequence number of each goal's waypoint, in visiting order."""
        return tuple(self.waypoint_seqs[g] for g in self.goal_waypoints)

    def goal_xy_of(self, index: int) -> XY:
        """Where goal ``index`` (0 for the first visited) is."""
        return self.waypoints_xy[self.goal_waypoints[index]]

    def goal_of_seq(self, seq: int) -> int | None:
        """The index (0 for the first visited) of the goal whose waypoint is ``seq``, if any."""
        try:
            return self.goal_seqs.index(seq)
        except ValueError:
            return None

    @property
    def first_seq(self) -> int:
        """The mission's first waypoint (items before it, such as a speed change, run first)."""
        return self.waypoint_seqs[0]

    @property
    def last_seq(self) -> int:
        return self.waypoint_seqs[-1]

    @property
    def waypoint_count(self) -> int:
        return len(self.waypoint_seqs)

    @property
    def length_m(self) -> float:
        return math.dist(self.start_xy, self.waypoints_xy[0]) + self._after_m[0]

    def waypoint_number(self, seq: int | None) -> int | None:
        """1 for the first waypoint …; the next waypoint's number for a command item before it
        (``None`` for home or an unknown item)."""
        if seq is None:
            return None
        for number, waypoint_seq in enumerate(self.waypoint_seqs, start=1):
            if seq <= waypoint_seq:
                return number if seq >= 1 or waypoint_seq == seq else None
        return None

    def number_of_waypoint(self, seq: int) -> int | None:
        """The number (1 for the first) of the waypoint with sequence number ``seq``; ``None``
        for an item that is not a waypoint (ArduPilot reports a speed change "reached" too)."""
        try:
            return self.waypoint_seqs.index(seq) + 1
        except ValueError:
            return None

    # -- positions ----------------------------------------------------------------------------

    def to_local(self, lat_deg: float, lon_deg: float) -> XY:
        x, y = self.frame.to_local(lat_deg, lon_deg)
        return (float(x), float(y))

    def distance_to_goal_m(self, position_xy: XY) -> float:
        return math.dist(position_xy, self.goal_xy)

    def distance_left_m(self, position_xy: XY, current_seq: int | None = None, *,
                        goals_reached: int = 0) -> float:
        """Metres still to drive: to a waypoint at or after the current one, then along the
        route to the end, whichever such waypoint makes it least; with ``goals_reached``
        goals behind, no waypoint past the next goal counts (a route through several goals
        may pass near a later part of itself, or come back to its start).

        Taking the least over the waypoints ahead keeps the figure honest while the vehicle's
        ``MISSION_CURRENT`` lags behind its turn for the next waypoint (Rover turns once within
        ``WP_RADIUS``), and it never rises when the current item advances or a goal is reached
        (triangle inequality; a wider window), so a fall in it is progress.
        """
        number = self.waypoint_number(current_seq) or 1
        last = len(self.waypoints_xy) - 1
        if goals_reached < self.goal_count:
            last = self.goal_waypoints[goals_reached]
        first = min(number - 1, last)
        return min(math.dist(position_xy, self.waypoints_xy[i]) + self._after_m[i]
                   for i in range(first, last + 1))


def format_progress(*, waypoint: int | None, waypoints: int, left_m: float | None,
                    speed_m_s: float | None, elapsed_s: float, phase: str,
                    goal: int | None = None, goals: int = 1,
                    left_unknown: str | None = None) -> str:
    """One line: ``wp 3/9  left 84.2 m  1.9 m/s  00:41  driving``; with several goals
    ``goal 2/3  wp 5/11  left ...`` (``goal``: the one being driven to); ``left_unknown``
    says why no distance left is shown (``left ? (DO_JUMP loop)``)."""
    wp = f"wp {waypoint}/{waypoints}" if waypoint is not None else f"wp -/{waypoints}"
    if goals > 1:
        wp = (f"goal {goal}/{goals}  " if goal is not None else f"goal -/{goals}  ") + wp
    left = f"left {format_number(left_m, '6.1f')} m" if left_m is not None else "left      - m"
    if left_m is None and left_unknown is not None:
        left = f"left ? ({left_unknown})"
    speed = f"{format_number(speed_m_s, '4.1f')} m/s" if speed_m_s is not None else "   - m/s"
    minutes, seconds = divmod(int(max(elapsed_s, 0.0)), 60)
    return f"{wp}  {left}  {speed}  {minutes:02d}:{seconds:02d}  {phase}"
