"""Routes planned for driving: the tour the planners give, with its corners placed for the way
ArduPilot Rover drives them (:mod:`rover_nfs.planning.corner_place`), the expected driving time,
and the choice between near-equal routes.

``corners`` says how the corners are allowed for:

- ``"placed"`` (``mission`` and ``run``): the legs at ``clearance + TRACK_MARGIN_M``, each
  corner pushed out as far as the predicted track needs, runs of corners merged; the route
  driven (placed, merged or not, by ``prefer``) is one whose predicted track keeps the
  clearance. Where no placed route does (a narrow gap), the route is planned wide (as
  ``"wide"``) and checked the same way; a route that fails even so is refused
  (:class:`~rover_nfs.errors.NoRouteError`), never handed back.
- ``"wide"``: the legs at ``clearance + MAX(WP_RADIUS, TURN_RADIUS)`` everywhere (what ``run``
  did before corners were placed): the cut can never reach the clearance, at the cost of
  length on every leg.
- ``"none"``: the legs at the clearance, corners as planned (``plan``'s route).

Pure: no I/O, no clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from shapely.geometry import Polygon

from rover_nfs.errors import InputError, NoRouteError
from rover_nfs.maps.model import Map
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.api import Planner
from rover_nfs.planning.corner_model import DrivingParams, RoutePrediction, predict_route
from rover_nfs.planning.corner_place import (
    PREFER_CHOICES,
    TRACK_MARGIN_M,
    Placed,
    TrueShapes,
    choose,
    merge_corners,
    place_corners,
)
from rover_nfs.planning.scene import PreparedMap, prepare
from rover_nfs.planning.tour import Leg, Tour, plan_tour
from rover_nfs.text import short_number

__all__ = [
    "CORNER_CHOICES",
    "DrivingPlan",
    "check_choice",
    "drive_as_planned",
    "plan_to_drive",
    "planning_clearance_m",
]

#: How corners are allowed for (see the module).
CORNER_CHOICES = ("placed", "wide", "none")


def check_choice(value: str, choices: Sequence[str], field: str) -> str:
    if value not in choices:
        raise InputError(f"expected one of {', '.join(choices)}", field=field, value=value)
    return value


def planning_clearance_m(clearance_m: float, corners: str, params: DrivingParams) -> float:
    """The clearance the legs are planned at for ``corners``."""
    if corners == "placed":
        return clearance_m + TRACK_MARGIN_M
    if corners == "wide":
        return clearance_m + params.corner_radius_m
    return clearance_m


@dataclass(frozen=True)
class DrivingPlan:
    """A tour to drive, how its corners were allowed for, and what the model expects."""

    tour: Tour
    prediction: RoutePrediction
    params: DrivingParams
    corners: str  # as asked: placed, wide or none
    #: What was driven: ``placed`` (``, merged``), or ``wide`` (with ``corners="placed"``: the
    #: placed routes did not keep the clearance), or ``none``.
    how: str
    planning_clearance_m: float
    #: The predicted track's closest approach to an obstacle or the boundary (``None``: not
    #: measured, ``corners`` ``wide`` or ``none``).
    closest_m: float | None = None
    pushed: int = 0
    merged: int = 0
    #: Each route considered: (how, length m, time s), the one driven among them.
    candidates: tuple[tuple[str, float, float], ...] = ()
    prefer: str = "time"

    @property
    def time_s(self) -> float:
        return self.prediction.time_s

    def to_json(self) -> dict[str, object]:
        return {"corners": self.corners, "how": self.how, "prefer": self.prefer,
                "planning_clearance_m": self.planning_clearance_m,
                "expected_time_s": self.time_s, "track_length_m": self.prediction.length_m,
                "closest_m": self.closest_m, "pushed": self.pushed, "merged": self.merged,
                "candidates": [{"how": h, "length_m": length, "time_s": t}
                               for h, length, t in self.candidates],
                "driving_params": {name: getattr(self.params, attr)
                                   for name, attr in DrivingParams.NAMES.items()}}

    def describe(self) -> str:
        """``expected driving time 231.4 s (corners placed, merged: 3 pushed, 20 merged)``."""
        text = f"expected driving time {self.time_s:.1f} s (corners {self.how}"
        if self.corners == "placed" and self.how != "wide":
            text += f": {self.pushed} pushed, {self.merged} merged"
        if self.closest_m is not None:
            text += f"; the track keeps {self.closest_m:.2f} m"
        return text + ")"


def _holds(tour: Tour, hold_s: Sequence[int] | int) -> dict[int, float]:
    holds = tour.per_leg([hold_s] * len(tour.goals), 0) if isinstance(hold_s, int) else hold_s
    return {at: float(h) for at, h in zip(tour.goal_indices, holds, strict=True) if h > 0}


def drive_as_planned(tour: Tour, params: DrivingParams, *, corners: str,
                     planning_clearance_m: float, hold_s: Sequence[int] | int = 0,
                     prefer: str = "time") -> DrivingPlan:
    """``tour`` as it was planned (``corners`` ``"wide"`` or ``"none"``), with the driving
    time the model expects."""
    prediction = predict_route(tour.points, params, holds_s=_holds(tour, hold_s))
    return DrivingPlan(tour, prediction, params, corners, corners, planning_clearance_m,
                       prefer=prefer)


def _with_points(tour: Tour, points: Sequence[XY], goal_at: Sequence[int]) -> Tour:
    """``tour`` with its legs cut from ``points`` at ``goal_at``."""
    legs: list[Leg] = []
    begin = 0
    for leg, end in zip(tour.legs, goal_at, strict=True):
        legs.append(Leg(leg.goal_index, replace(leg.route, points=tuple(points[begin:end + 1]))))
        begin = end
    return replace(tour, legs=tuple(legs))


def _placed_candidates(tour: Tour, shapes: TrueShapes, params: DrivingParams,
                       clearance_m: float, holds: dict[int, float]) -> list[Placed]:
    points = tour.points
    goals = tour.goal_indices
    out: list[Placed] = []
    plain = place_corners(points, shapes, params, clearance_m, fixed=goals, holds_s=holds)
    if plain is not None:
        out.append(plain)
    merged, removed, where = merge_corners(points, shapes, clearance_m + TRACK_MARGIN_M,
                                           params.corner_radius_m, fixed=goals)
    if removed:
        moved_holds = {where[at]: h for at, h in holds.items()}
        placed = place_corners(merged, shapes, params, clearance_m,
                               fixed=[where[g] for g in goals], holds_s=moved_holds)
        if placed is not None:
            out.append(replace(placed, merged=removed, how="placed, merged",
                               goal_at=tuple(where[g] for g in goals)))
    return out


def plan_to_drive(
    map_: Map,
    start: Sequence[float] | None,
    goals: Sequence[Sequence[float]] | None,
    *,
    clearance_m: float,
    params: DrivingParams | None = None,
    planner: str | Planner = Planner.NFS,
    corners: str = "placed",
    prefer: str = "time",
    order: str = "given",
    return_to_start: bool = False,
    return_to: Sequence[float] | None = None,
    skip_unreachable: bool = False,
    hold_s: Sequence[int] | int = 0,
    prepared: PreparedMap | None = None,
    keep_out: Sequence[Polygon] = (),
) -> DrivingPlan:
    """Plan the tour from ``start`` through ``goals`` (as :func:`~rover_nfs.planning.
    plan_tour`) for driving with ``params`` (ArduPilot's defaults unless given), its corners
    allowed for as ``corners`` says (see the module), choosing by ``prefer`` (``"time"`` or
    ``"length"``, see :func:`~rover_nfs.planning.corner_place.choose`). ``hold_s``: the hold
    at every goal, or one per leg. ``prepared``: the map already prepared at
    :func:`planning_clearance_m`, to reuse. ``keep_out``: zones the track must stay out of by
    the margin (the exclusion polygons of a fence grown by the clearance, which reach further
    than the clearance at their mitred corners)."""
    params = params or DrivingParams()
    check_choice(corners, CORNER_CHOICES, "corners")
    check_choice(prefer, PREFER_CHOICES, "prefer")
    at = planning_clearance_m(clearance_m, corners, params)

    def tour_at(clearance: float, ready: PreparedMap | None = None) -> Tour:
        ready = ready if ready is not None else prepare(map_, clearance)
        return plan_tour(ready, start, goals, planner=planner, order=order,
                         return_to_start=return_to_start, return_to=return_to,
                         skip_unreachable=skip_unreachable)

    first = tour_at(at, prepared if prepared is not None and prepared.clearance_m == at
                    else None)
    if corners != "placed":
        return drive_as_planned(first, params, corners=corners, planning_clearance_m=at,
                                hold_s=hold_s, prefer=prefer)
    holds = _holds(first, hold_s)
    shapes = TrueShapes(map_, keep_out=keep_out, keep_out_m=clearance_m)
    candidates = _placed_candidates(first, shapes, params, clearance_m, holds)
    wide_at = planning_clearance_m(clearance_m, "wide", params)
    wide: Tour | None = None
    wide_placed: Placed | None = None
    reason = ""
    try:
        wide = tour_at(wide_at)
    except NoRouteError as error:
        reason = str(error)
    if wide is not None:
        wide_holds = _holds(wide, hold_s)
        wide_placed = place_corners(wide.points, shapes, params, clearance_m,
                                    fixed=wide.goal_indices, holds_s=wide_holds)
        # Never longer than the route planned wide: that one is always there to take.
        if wide_placed is not None:
            candidates = [c for c in candidates if c.length_m <= wide_placed.length_m + 1e-6]
            candidates.append(replace(wide_placed, how="wide"))
    if not candidates:
        raise NoRouteError(
            f"no route keeps the clearance of {short_number(clearance_m)} m on the track the "
            "rover drives (its corners cut by the vehicle's WP_RADIUS): placing the corners "
            "did not, and the route planned at the clearance + "
            f"{short_number(params.corner_radius_m)} m "
            + (f"could not be planned ({reason})" if wide is None
               else "came closer too") + "; plan with a smaller clearance or WP_RADIUS")
    chosen = choose(candidates, prefer)
    source = wide if chosen.how == "wide" else first
    assert source is not None
    tour = _with_points(source, chosen.points, chosen.goal_at)
    return DrivingPlan(
        tour, chosen.prediction, params, corners, chosen.how,
        wide_at if chosen.how == "wide" else at, closest_m=chosen.closest_m,
        pushed=chosen.pushed, merged=chosen.merged,
        candidates=tuple((c.how, c.length_m, c.time_s) for c in candidates), prefer=prefer)
