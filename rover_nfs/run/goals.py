"""The goals of a run through several of them: which are reached, when, and the hold at each.

:class:`GoalTracker` follows the goals of a :class:`~rover_nfs.run.progress.MissionRoute` in
visiting order. A goal counts as reached at the first of the vehicle's signals for it, each
of which a lossy radio may lose alone: ArduPilot Rover's "Reached waypoint #N" (sent when it
arrives, ``ModeAuto::verify_nav_wp``), ``MISSION_ITEM_REACHED`` for its item (sent when the
item is done: after the hold, if it has one), the position within the acceptance radius
(``WP_RADIUS``) of the next goal, or ``MISSION_CURRENT`` past its item. Each goal is reported
once (:class:`GoalReached`); a report for a later goal also settles the ones before it (the
vehicle drives its mission in order).

A goal with a hold (its waypoint's param1) is waited at: from the time it was reached (or
from the vehicle's "Reached waypoint #N. Loiter for S seconds", which starts its hold timer)
until the vehicle reports the item done, moves on to a later item, or the hold plus
``margin_s`` has passed. Meanwhile the run's stall and no-progress timers stand still
(:meth:`GoalTracker.holding`); after it they count from its end (:attr:`released_s`), so a
rover that does not move on after its hold is a stall again.

The same holds any item the vehicle waits at (:attr:`~rover_nfs.run.progress.MissionRoute.
holds_by_seq`: a user's mission run ``--through`` has loiters, delays and waypoints with a
hold that are no goal, and a ``DO_JUMP`` loop comes back to its goals): a hold begins on the
vehicle's "Reached waypoint #N. Loiter for S seconds" for its item, on ``MISSION_CURRENT``
moving to a ``NAV_DELAY`` (it waits where it is), or on the position within the acceptance
radius of the current item, and ends when that item is reported done or ``MISSION_CURRENT``
moves on (a hold for ever, ``NAV_LOITER_UNLIM``, has no bound). A goal visited again (a loop)
is reported once, at its first visit.

Pure: fed the vehicle's reports and the time; no I/O, no clock.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from rover_nfs.run.progress import MissionRoute

__all__ = ["GoalReached", "GoalTracker"]

XY = tuple[float, float]

#: ArduPilot Rover's words on arriving at a waypoint (``ModeAuto::verify_nav_wp``).
_REACHED_TEXT = re.compile(r"^Reached waypoint #(\d+)(?:\. Loiter for (\d+) seconds)?")


@dataclass(frozen=True)
class GoalReached:
    """Goal ``number`` of ``goals`` (in visiting order, 1 for the first) was reached at
    ``time_s``, first shown by ``how``; where the rover was then (``None``: no position yet)."""

    number: int
    goals: int
    seq: int
    time_s: float
    how: str
    position_xy: XY | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    #: Metres from the goal when it was reached (``None``: no position).
    distance_m: float | None = None
    #: The hold at the goal, in seconds (its waypoint's param1).
    hold_s: float = 0.0

    def __str__(self) -> str:
        away = f", {self.distance_m:.1f} m from it" if self.distance_m is not None else ""
        return (f"goal {self.number}/{self.goals} reached (item {self.seq}{away}: {self.how})"
                f"{self.hold_words}")

    @property
    def hold_words(self) -> str:
        """``; holding 5 s`` (``; holding until stopped`` for ever; empty: no hold)."""
        if self.hold_s <= 0:
            return ""
        return f"; holding {self.hold_s:g} s" if math.isfinite(self.hold_s) else (
            "; holding until stopped")


@dataclass
class _Hold:
    """The hold under way at one item (a goal's, or another the vehicle waits at)."""

    goal: int | None  # the goal (0 for the first), if the item is one
    since_s: float
    hold_s: float
    until_s: float  # the bound: the hold plus the margin
    seq: int = -1


class GoalTracker:
    """Which goals of ``route`` are reached (see the module docstring)."""

    def __init__(self, route: MissionRoute, *, acceptance_radius_m: float,
                 margin_s: float) -> None:
        self.route = route
        self.acceptance_radius_m = acceptance_radius_m
        self.margin_s = margin_s
        self.reached: list[GoalReached] = []
        #: When the last hold ended (by the vehicle's word, or its bound): the stall timers
        #: count from here at the earliest.
        self.released_s = -math.inf
        self._hold: _Hold | None = None
        self._here: tuple[XY, float, float] | None = None  # local, lat, lon
        self._events: list[GoalReached] = []
        self._holds_by_seq = route.holds_by_seq
        #: The item ``MISSION_CURRENT`` last showed, and whether its hold was seen begun.
        self._current: int | None = None
        self._current_held = False

    # -- what the run asks -----------------------------------------------------------------------

    @property
    def count(self) -> int:
        return self.route.goal_count

    @property
    def reached_count(self) -> int:
        return len(self.reached)

    @property
    def next_number(self) -> int | None:
        """The goal being driven to (1 for the first; ``None`` once all are reached)."""
        return self.reached_count + 1 if self.reached_count < self.count else None

    @property
    def hold(self) -> tuple[int, float] | None:
        """The goal (1 for the first) being held at, and its hold (s), if any (see
        :attr:`held_item` for a hold at an item that is no goal)."""
        hold = self._hold
        return None if hold is None or hold.goal is None else (hold.goal + 1, hold.hold_s)

    @property
    def held_item(self) -> tuple[int, float] | None:
        """The item (seq) being held at and its hold (s; ``inf``: for ever), goal or not."""
        return None if self._hold is None else (self._hold.seq, self._hold.hold_s)

    def holding(self, now_s: float) -> bool:
        """True while the rover waits out a goal's hold (bounded); ends it past its bound."""
        hold = self._hold
        if hold is not None and now_s >= hold.until_s:
            self._release(hold.until_s)
        return self._hold is not None

    def holding_at_end(self, now_s: float) -> bool:
        """True while the rover waits out the hold of the goal that ends the mission: its end
        is the hold's end (the vehicle reports the item done then)."""
        return self.holding(now_s) and self._hold is not None and (
            self._hold.seq == self.route.last_seq)

    @property
    def hold_deadline_s(self) -> float | None:
        return None if self._hold is None else self._hold.until_s

    def only_end_left(self) -> bool:
        """True once every goal before the mission's end is reached: then (and only then) the
        rover at the end's position is at its end (a route back to its start is there at
        its beginning too)."""
        end = len(self.route.waypoints_xy) - 1
        before_end = [g for g in self.route.goal_waypoints if g != end]
        return self.reached_count >= len(before_end)

    def events(self) -> list[GoalReached]:
        out, self._events = self._events, []
        return out

    # -- what the vehicle reports ------------------------------------------------------------

    def on_text(self, text: str, now_s: float) -> None:
        """A status text: "Reached waypoint #N" (with "Loiter for S seconds": the hold began)."""
        match = _REACHED_TEXT.match(text)
        if match is None:
            return
        seq = int(match.group(1))
        goal = self.route.goal_of_seq(seq)
        if goal is not None:
            self._reach_up_to(goal, now_s, f"the vehicle said \"{text}\"")
        if match.group(2) is None or seq not in self._holds_by_seq:
            return
        # The vehicle's hold timer starts now (at this visit of the item): the bound follows.
        hold = self._hold
        if hold is None or hold.seq != seq:
            self._begin_hold(seq, now_s)
        else:
            hold.since_s = now_s
            hold.until_s = now_s + hold.hold_s + self.margin_s
        self._current_held = seq == self._current

    def on_item_reached(self, seq: int, now_s: float) -> None:
        """``MISSION_ITEM_REACHED``: a goal's item is done (its hold, if any, is over)."""
        if self._hold is not None and self._hold.seq == seq:
            self._release(now_s)  # the item is done: its hold is over
        goal = self.route.goal_of_seq(seq)
        if goal is not None:
            self._reach_up_to(goal, now_s, "the vehicle reported its waypoint reached")
            self._end_hold_of(goal, now_s)
            return
        # A later item done: every goal before it is behind.
        self._passed(seq, now_s, f"the vehicle reported item {seq}, after it, reached")

    def on_current(self, seq: int, now_s: float) -> None:
        """``MISSION_CURRENT`` (of this run's mission, running): items before ``seq`` are done
        (in the lap it drives), a hold at another item is over, and a ``NAV_DELAY`` begins."""
        self._passed(seq - 1, now_s, f"the vehicle went on to item {seq}")
        if seq != self._current:
            self._current, self._current_held = seq, False
            if self._hold is not None and self._hold.seq != seq:
                self._release(now_s)
            if seq in self._holds_by_seq and self.route.xy_of_seq(seq) is None:
                self._begin_hold(seq, now_s)  # a NAV_DELAY: it waits where it is
                self._current_held = True

    def on_position(self, here_xy: XY, lat_deg: float, lon_deg: float, now_s: float) -> None:
        """A position of this run's driving: the next goal is reached within the radius."""
        self._here = (here_xy, lat_deg, lon_deg)
        current = self._current
        if current is not None and not self._current_held and current in self._holds_by_seq:
            # At the item it waits at (its words of the hold lost, or a later visit of it).
            at = self.route.xy_of_seq(current)
            if at is not None and math.dist(here_xy, at) <= self.acceptance_radius_m:
                self._current_held = True
                if self._hold is None or self._hold.seq != current:
                    self._begin_hold(current, now_s)
        goal = self.reached_count
        if goal >= self.count:
            return
        away = math.dist(here_xy, self.route.goal_xy_of(goal))
        if away <= self.acceptance_radius_m:
            self._reach_up_to(goal, now_s, f"within the acceptance radius "
                                           f"{self.acceptance_radius_m:g} m")

    def on_mission_end(self, now_s: float, how: str) -> None:
        """The vehicle's mission ended: every goal was passed."""
        if self.count:
            self._reach_up_to(self.count - 1, now_s, how)
        if self._hold is not None:
            self._release(now_s)

    # -- inside ----------------------------------------------------------------------------------

    def _passed(self, seq: int, now_s: float, how: str) -> None:
        behind = [i for i, goal_seq in enumerate(self.route.goal_seqs) if goal_seq <= seq]
        if not behind:
            return
        self._reach_up_to(behind[-1], now_s, how)
        self._end_hold_of(behind[-1], now_s)

    def _reach_up_to(self, goal: int, now_s: float, how: str) -> None:
        """Goal ``goal`` (0 for the first) is reached, and so is every one before it."""
        while self.reached_count <= goal:
            index = self.reached_count
            said = how if index == goal else f"passed on the way to goal {goal + 1}"
            self._reach(index, now_s, said)

    def _reach(self, goal: int, now_s: float, how: str) -> None:
        route = self.route
        goal_xy = route.goal_xy_of(goal)
        where, lat, lon = self._here if self._here is not None else (None, None, None)
        hold_s = route.goal_holds_s[goal]
        event = GoalReached(goal + 1, self.count, route.goal_seqs[goal], now_s, how, where,
                            lat, lon, None if where is None else math.dist(where, goal_xy),
                            hold_s)
        self.reached.append(event)
        self._events.append(event)
        if self._hold is not None and self._hold.seq != route.goal_seqs[goal]:
            self._release(now_s)  # an earlier item's hold is over: the rover went on
        if hold_s > 0 and self._hold is None:
            self._begin_hold(route.goal_seqs[goal], now_s)

    def _begin_hold(self, seq: int, now_s: float) -> None:
        hold_s = self._holds_by_seq.get(seq, 0.0)
        self._hold = _Hold(self.route.goal_of_seq(seq), now_s, hold_s,
                           now_s + hold_s + self.margin_s, seq)

    def _end_hold_of(self, goal: int, now_s: float) -> None:
        hold = self._hold
        if hold is not None and hold.goal is not None and hold.goal <= goal:
            self._release(now_s)

    def _release(self, at_s: float) -> None:
        self._hold = None
        self.released_s = max(self.released_s, at_s)
