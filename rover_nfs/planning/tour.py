"""Several goals, one route: :func:`plan_tour` plans the legs between consecutive goals.

A tour starts at ``start`` and visits ``goals`` (local metres) in the order given, or in
the order of the shortest total length (``order="shortest"``: over the planned lengths of
:func:`~rover_nfs.planning.leg_lengths.leg_lengths`, solved by
:func:`~rover_nfs.planning.order.shortest_order`); with ``return_to_start`` it comes back to
the start. Each leg is planned by :func:`~rover_nfs.planning.plan` on one prepared map, so
every leg keeps the clearance and the whole route is what the legs are, joined at the goals.

A goal that cannot be reached (inside an obstacle, outside the boundary, walled in) is an
error naming it by its number (1 for the first given) and position; with
``skip_unreachable`` it is dropped instead and named in :attr:`Tour.skipped`.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from rover_nfs.errors import InputError, NoRouteError
from rover_nfs.maps.model import Map
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.api import Planner, plan, point_or_map
from rover_nfs.planning.clearance import DEFAULT_CLEARANCE_M
from rover_nfs.planning.route import Route, TourTrace
from rover_nfs.planning.scene import PreparedMap, prepare
from rover_nfs.text import short_number

__all__ = ["ORDERS", "Leg", "Tour", "UnreachableGoal", "goal_name", "plan_tour"]

T = TypeVar("T")

#: The visiting orders :func:`plan_tour` offers.
ORDERS = ("given", "shortest")


@dataclass(frozen=True)
class Leg:
    """One leg of a tour: the route from the previous goal (or the start) to the next one.

    ``goal_index`` is the goal's index in the goals as given (0 for the first); ``None`` for
    the leg back to the start (``return_to_start``).
    """

    goal_index: int | None
    route: Route

    @property
    def length_m(self) -> float:
        return self.route.length_m

    @property
    def goal(self) -> XY:
        return self.route.goal


@dataclass(frozen=True)
class UnreachableGoal:
    """A goal left out with ``skip_unreachable``: its index as given, where it is, and why."""

    goal_index: int
    point: XY
    reason: str

    def describe(self, goal_count: int) -> str:
        return f"goal {self.goal_index + 1} of {goal_count} skipped: {self.reason}"


@dataclass(frozen=True)
class Tour:
    """A route from ``start`` through the goals, leg by leg.

    ``goals`` are the goals as given; ``order`` the indices of those visited, in visiting
    order (without the skipped ones); ``legs`` one per visited goal, and one more back to the
    start with ``returns``.
    """

    start: XY
    goals: tuple[XY, ...]
    order: tuple[int, ...]
    legs: tuple[Leg, ...]
    returns: bool
    planner: str
    clearance_m: float
    skipped: tuple[UnreachableGoal, ...] = ()

    @property
    def length_m(self) -> float:
        return math.fsum(leg.length_m for leg in self.legs)

    @property
    def points(self) -> tuple[XY, ...]:
        """The whole route: the start, then each leg's points after its first."""
        out: list[XY] = [self.start]
        for leg in self.legs:
            out.extend(leg.route.points[1:])
        return tuple(out)

    @property
    def goal_indices(self) -> tuple[int, ...]:
        """The index in :attr:`points` at which each leg ends (its goal), leg by leg."""
        out: list[int] = []
        at = 0
        for leg in self.legs:
            at += len(leg.route.points) - 1
            out.append(at)
        return tuple(out)

    def per_leg(self, by_goal: Sequence[T], back: T) -> list[T]:
        """One value for each leg: ``by_goal[i]`` for the leg to goal ``i`` (as given),
        ``back`` for the way back (a leg's speed or hold, from those of the goals)."""
        return [back if leg.goal_index is None else by_goal[leg.goal_index]
                for leg in self.legs]

    @property
    def warnings(self) -> tuple[str, ...]:
        seen: dict[str, None] = {}
        for leg in self.legs:
            seen.update(dict.fromkeys(leg.route.warnings))
        return tuple(seen)

    @property
    def route(self) -> Route:
        """The whole tour as one :class:`Route` (its ``goal_indices`` say where each goal is;
        its trace holds each leg's)."""
        first = self.legs[0].route
        return Route(points=self.points, planner=self.planner, clearance_m=self.clearance_m,
                     trace=TourTrace(tuple(leg.route.trace for leg in self.legs)),
                     warnings=self.warnings, changes=first.changes,
                     goal_indices=self.goal_indices)

    def to_json(self) -> dict[str, object]:
        return {
            "order": list(self.order),
            "returns": self.returns,
            "length_m": self.length_m,
            "legs": [{"goal": None if leg.goal_index is None else leg.goal_index + 1,
                      "points": [list(p) for p in leg.route.points],
                      "length_m": leg.length_m} for leg in self.legs],
            "skipped": [{"goal": s.goal_index + 1, "point": list(s.point), "reason": s.reason}
                        for s in self.skipped],
        }


def goal_name(index: int, count: int) -> str:
    """``goal 2 of 3`` (``index`` from 0), as errors and warnings name a goal; ``goal`` alone."""
    return f"goal {index + 1} of {count}" if count > 1 else "goal"


def _shortest_visits(prepared: PreparedMap, begin: XY, points: list[XY], indices: list[int],
                     *, returns: bool) -> list[int]:
    """``indices`` (of the goals at ``points``) in the order of the shortest tour from
    ``begin``. Goals no route joins to the start come first, as given: the first leg then
    names (or skips) each one, as the order given would, before any other is planned."""
    # Imported here: the lengths need scipy, which a one-shot plan to one goal should not
    # pay for (a quarter of a second, 30 MB).
    from rover_nfs.planning.leg_lengths import leg_lengths
    from rover_nfs.planning.order import shortest_order

    lengths = leg_lengths(prepared, [begin, *points])
    joined = np.isfinite(lengths[0, 1:])
    cut_off = [i for i, ok in zip(indices, joined.tolist(), strict=True) if not ok]
    rows = [0, *(1 + np.flatnonzero(joined)).tolist()]
    linked = [indices[row - 1] for row in rows[1:]]
    visit = shortest_order(lengths[np.ix_(rows, rows)], returns=returns)
    return cut_off + [linked[k - 1] for k in visit[1:]]


def plan_tour(
    map_: Map | PreparedMap,
    start: Sequence[float] | None = None,
    goals: Sequence[Sequence[float]] | None = None,
    *,
    planner: str | Planner = Planner.NFS,
    clearance_m: float | None = None,
    order: str = "given",
    return_to_start: bool = False,
    return_to: Sequence[float] | None = None,
    skip_unreachable: bool = False,
    fallback: bool = True,
) -> Tour:
    """Plan a route from ``start`` through every goal of ``goals`` (local metres).

    ``start`` defaults to the map's start, ``goals`` to the map's one goal. ``order``:
    ``"given"`` visits them as given; ``"shortest"`` in the order of the shortest total
    length (over the exact planner's lengths, or NFS's on a map too big for them, as
    :func:`~rover_nfs.planning.leg_lengths.leg_lengths` says; every order is considered up to
    :data:`~rover_nfs.planning.order.EXACT_MAX_GOALS` goals), then plans the legs in that
    order as ``"given"`` does.
    With ``return_to_start`` the last leg comes back to the start, or to ``return_to`` when it
    is given (the start of an earlier tour this one resumes; the order then leaves the end
    free). ``planner``, ``clearance_m`` and ``fallback`` are :func:`~rover_nfs.planning.plan`'s.

    Raises
    ------
    NoRouteError
        A goal cannot be reached (it is named by its number and position), unless
        ``skip_unreachable``; or no goal can be.
    InputError
        No goals, an unknown order, or the planner's own refusals.
    """
    chosen = Planner.parse(planner)
    if order not in ORDERS:
        raise InputError(f"unknown order; choose one of {', '.join(map(repr, ORDERS))}",
                         field="order", value=order)
    if isinstance(map_, PreparedMap):
        prepared = map_  # plan() checks clearance_m against it
    else:
        prepared = prepare(map_, DEFAULT_CLEARANCE_M if clearance_m is None else clearance_m)
    begin = point_or_map(start, "start", prepared.map.start)
    if goals is None:
        targets: list[XY] = [point_or_map(None, "goal", prepared.map.goal)]
    else:
        targets = [point_or_map(g, f"goals[{i}]", None) for i, g in enumerate(goals)]
    if not targets:
        raise InputError("a tour needs at least one goal", field="goals", value=0)
    count = len(targets)
    prepared.check_endpoint("start", begin)

    skipped: list[UnreachableGoal] = []
    reachable: list[int] = []
    for i, point in enumerate(targets):
        try:
            prepared.check_endpoint(goal_name(i, count), point)
        except NoRouteError as error:
            if not skip_unreachable:
                raise NoRouteError(error.reason, obstacle_id=error.obstacle_id,
                                   goal_index=i) from None
            skipped.append(UnreachableGoal(i, point, error.reason))
            continue
        reachable.append(i)

    back_to = None if not return_to_start else begin if return_to is None else point_or_map(
        return_to, "return_to", None)
    visiting = list(reachable)
    if order == "shortest" and len(visiting) > 1:
        visiting = _shortest_visits(prepared, begin, [targets[i] for i in visiting], visiting,
                                    returns=back_to == begin)

    legs: list[Leg] = []
    here = begin
    for i in visiting:
        try:
            route = plan(prepared, here, targets[i], planner=chosen, clearance_m=clearance_m,
                         fallback=fallback)
        except NoRouteError as error:
            if not skip_unreachable:
                raise NoRouteError(
                    f"{goal_name(i, count)} at ({short_number(targets[i][0])}, "
                    f"{short_number(targets[i][1])}) cannot be reached: {error.reason}",
                    obstacle_id=error.obstacle_id, goal_index=i) from None
            skipped.append(UnreachableGoal(i, targets[i], f"cannot be reached: {error.reason}"))
            continue
        legs.append(Leg(i, route))
        here = route.goal
    if not legs:
        raise NoRouteError("no goal can be reached: " + "; ".join(
            s.describe(count) for s in skipped))
    if back_to is not None:
        try:
            back = plan(prepared, here, back_to, planner=chosen, clearance_m=clearance_m,
                        fallback=fallback)
        except NoRouteError as error:
            where = "the start" if back_to == begin else (
                f"({short_number(back_to[0])}, {short_number(back_to[1])})")
            raise NoRouteError(f"the way back to {where} cannot be planned: {error.reason}",
                               obstacle_id=error.obstacle_id) from None
        legs.append(Leg(None, back))
    skipped.sort(key=lambda s: s.goal_index)
    return Tour(start=begin, goals=tuple(targets), order=tuple(leg.goal_index for leg in legs
                                                               if leg.goal_index is not None),
                legs=tuple(legs), returns=return_to_start, planner=chosen.value,
                clearance_m=prepared.clearance_m, skipped=tuple(skipped))
