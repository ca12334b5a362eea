"""The goals a command is given: ``--goal X,Y`` and ``--goal-latlon LAT,LON``, each repeatable,
mixed, kept in the order given, then those of ``--visit FILE``.

Both options append to one list (``args.goals``) of :class:`GoalArgument`, so that
``--goal 10,0 --goal-latlon -35.36,149.16 --goal 30,5`` is three goals in that order.
:func:`goals_in_metres` places them in the map's local metres (degrees need the map's
origin) and says which option gave each, for the output and for errors. The goals of each
``--visit`` file (read by :mod:`rover_nfs.mission.visit_file`) come after them, in file order,
with the speed the file gives for each; :func:`tour_request` gathers all of it.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rover_nfs.cli.arguments import latlon, point_xy
from rover_nfs.errors import InputError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.geojson import great_circle_m
from rover_nfs.maps.local_json import MAX_LOCAL_DISTANCE_M
from rover_nfs.maps.model import Map, Point
from rover_nfs.mission.visit_file import VisitPoint, load_visit
from rover_nfs.text import short_number

__all__ = [
    "ORDER_CHOICES",
    "GoalArgument",
    "GoalUsageError",
    "PlacedGoal",
    "TourRequest",
    "add_goal_arguments",
    "add_tour_arguments",
    "goals_in_metres",
    "hold_seconds",
    "place_point",
    "tour_request",
]

#: Decimals of degrees printed: 1e-7°, about 1 cm, as MAVLink's integer positions.
_LATLON_DECIMALS = 7


@dataclass(frozen=True)
class GoalArgument:
    """One goal as given: its option (``--goal`` or ``--goal-latlon``) and its two numbers
    (metres east, north; or degrees lat, lon)."""

    option: str
    value: tuple[float, float]


@dataclass(frozen=True)
class PlacedGoal:
    """A goal in the map's local metres, and where it came from (``--goal 3``: the third
    goal option given)."""

    xy: Point
    source: str


class GoalUsageError(Exception):
    """A point that cannot be used as given (far beyond any map): a usage error, exit code 2."""


class _AppendGoal(argparse.Action):
    """Append this option's goal to ``namespace.goals``, whichever of the two options."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        goals = list(getattr(namespace, self.dest, None) or [])
        goals.append(GoalArgument(self.option_strings[0], values))
        setattr(namespace, self.dest, goals)


def add_goal_arguments(parser: argparse.ArgumentParser | Any) -> None:
    """``--goal X,Y`` and ``--goal-latlon LAT,LON``, repeatable, into ``args.goals``."""
    parser.add_argument("--goal", type=point_xy, metavar="X,Y", dest="goals",
                        action=_AppendGoal, default=[],
                        help="a goal in the map's metres (default: the map's goal); repeat "
                             "for several goals, visited in the order given")
    parser.add_argument("--goal-latlon", type=latlon, metavar="LAT,LON", dest="goals",
                        action=_AppendGoal, default=[],
                        help="a goal in degrees (needs a map with a geographic origin); may "
                             "be repeated and mixed with --goal, in order")


def goals_in_metres(goals: Sequence[GoalArgument], map_: Map, *,
                    map_source: str | None) -> list[PlacedGoal]:
    """Each goal in the map's local metres, with the option that gave it (``--goal``, or
    ``--goal (2nd)`` when there are several).

    Raises
    ------
    InputError
        A goal in degrees on a map without a geographic origin (exit code 3).
    GoalUsageError
        A goal in degrees farther from the map's origin than any map reaches.
    """
    several = len(goals) > 1
    return [PlacedGoal(place_point(goal.option, goal.value, map_, map_source=map_source),
                       f"{goal.option} {_ordinal(number)}" if several else goal.option)
            for number, goal in enumerate(goals, start=1)]


def place_point(option: str, value: tuple[float, float], map_: Map, *,
                map_source: str | None) -> Point:
    """A point an option gave, in the map's local metres: as it is for metres, converted for
    degrees (an option whose name ends in ``-latlon``). The errors of
    :func:`goals_in_metres`."""
    if not option.endswith("-latlon"):
        return value
    name = option.removesuffix("-latlon")
    if map_.origin is None:
        raise InputError(
            f"the map has no geographic origin, so {option} cannot be placed in its local "
            f"metres: give {name} X,Y instead, or add an origin to the map",
            source=map_source, field="origin")
    lat_deg, lon_deg = value
    # Measured on the sphere: the tangent plane folds back beyond a quarter of the globe.
    away_m = float(great_circle_m(map_.origin.lat_deg, map_.origin.lon_deg, [lat_deg],
                                  [lon_deg])[0])
    if away_m > MAX_LOCAL_DISTANCE_M:
        raise GoalUsageError(
            f"argument {option}: {short_number(lat_deg, _LATLON_DECIMALS)},"
            f"{short_number(lon_deg, _LATLON_DECIMALS)} is {away_m / 1000.0:,.1f} km from "
            f"the map's origin (limit {short_number(MAX_LOCAL_DISTANCE_M / 1000.0)} km); "
            "LAT comes first")
    x, y = LocalFrame(map_.origin).to_local(lat_deg, lon_deg)
    return (float(x), float(y))


def _ordinal(number: int) -> str:
    """``(1st)``, ``(2nd)``, ``(11th)``, ``(23rd)``: which of the goal options given."""
    suffix = "th" if 10 <= number % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(
        number % 10, "th")
    return f"({number}{suffix})"


#: The visiting orders ``--order`` offers (``shortest`` is planned by
#: :func:`~rover_nfs.planning.plan_tour`, which names what it offers).
ORDER_CHOICES = ("given", "shortest")


@dataclass(frozen=True)
class TourRequest:
    """What the goal options ask for: the goals in metres (empty: the map's own goal), the
    visiting order, whether to come back to the start, whether to drop unreachable goals, the
    hold at each goal, and a speed per goal as given (``None`` where none is given)."""

    goals: tuple[PlacedGoal, ...]
    order: str = "given"
    returns: bool = False
    skip_unreachable: bool = False
    hold_s: int = 0
    leg_speeds_m_s: tuple[float | None, ...] = ()

    @property
    def points(self) -> list[Point] | None:
        """The goals for :func:`~rover_nfs.planning.plan_tour` (``None``: the map's goal)."""
        return [goal.xy for goal in self.goals] or None

    @property
    def is_tour(self) -> bool:
        """Whether the route is more than one leg: several goals, or the way back too."""
        return len(self.goals) > 1 or self.returns

    def speeds_of(self, goal_indices: Sequence[int | None]) -> list[float | None]:
        """The speed of each leg, for legs ending at ``goal_indices`` (goals as given, in
        visiting order; ``None`` for the way back, which keeps the speed before it)."""
        return [None if i is None or i >= len(self.leg_speeds_m_s) else self.leg_speeds_m_s[i]
                for i in goal_indices]


def hold_seconds(text: str) -> int:
    """``--hold``: whole seconds to stop at each goal (Rover keeps a waypoint's hold so)."""
    from rover_nfs.mission.build import MAX_HOLD_S

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected whole seconds, e.g. 10 (got {text!r}): Rover keeps a waypoint's hold "
            "in whole seconds") from None
    if not 0 <= value <= MAX_HOLD_S:
        raise argparse.ArgumentTypeError(f"must be 0..{MAX_HOLD_S} seconds (got {text!r})")
    return value


def add_tour_arguments(parser: argparse.ArgumentParser | Any) -> None:
    """The options of a route through several goals, beside the goal options: ``--visit``,
    ``--order``, ``--return``, ``--skip-unreachable`` and ``--hold``."""
    parser.add_argument("--visit", action="append", default=[], metavar="FILE",
                        help="visit the goals FILE lists, after any --goal: the waypoints of a "
                             "mission (.waypoints, .txt, .plan), the points of a GeoJSON or "
                             "KML, or a CSV with a header lat,lon or x,y (and optionally "
                             "speed_m_s, name); a speed the file gives is its leg's; may be "
                             "repeated")
    parser.add_argument("--order", choices=ORDER_CHOICES, default="given",
                        help="visit the goals in the order given (default), or in the order "
                             "of the shortest route")
    parser.add_argument("--return", dest="return_to_start", action="store_true",
                        help="come back to the start after the last goal")
    parser.add_argument("--skip-unreachable", action="store_true",
                        help="drop a goal that cannot be reached (inside an obstacle, outside "
                             "the boundary, walled in) with a warning, instead of refusing")
    parser.add_argument("--hold", type=hold_seconds, default=0, metavar="S",
                        help="stop at each goal for S whole seconds (the goal waypoint's "
                             "hold, which ArduPilot Rover waits out in AUTO; default: 0)")


def tour_request(args: argparse.Namespace, map_: Map, *,
                 map_source: str | None) -> TourRequest:
    """The :class:`TourRequest` of the options :func:`add_goal_arguments` and
    :func:`add_tour_arguments` added: the goal options' goals, then each ``--visit`` file's.

    Raises
    ------
    InputError
        The errors of :func:`goals_in_metres`; a ``--visit`` file that cannot be read, or
        whose points cannot be placed on the map (degrees without an origin, too far away):
        named by file, line or feature, and value (exit code 3).
    GoalUsageError
        A goal option's point in degrees beyond any map.
    """
    goals = goals_in_metres(args.goals, map_, map_source=map_source)
    speeds: list[float | None] = [None] * len(goals)
    for path in getattr(args, "visit", None) or []:
        for point, placed in _visit_goals(path, map_, map_source=map_source):
            goals.append(placed)
            speeds.append(point.speed_m_s)
    return TourRequest(goals=tuple(goals), order=getattr(args, "order", "given"),
                       returns=getattr(args, "return_to_start", False),
                       skip_unreachable=getattr(args, "skip_unreachable", False),
                       hold_s=getattr(args, "hold", 0), leg_speeds_m_s=tuple(speeds))


def _field(point: VisitPoint) -> str | None:
    """Where a file's point is, beside its line (``mission item 3``; nothing for a CSV row,
    which its line names)."""
    return None if point.where == f"line {point.line}" else point.where


def _visit_goals(path: str, map_: Map, *, map_source: str | None
                 ) -> list[tuple[VisitPoint, PlacedGoal]]:
    """The goals of one ``--visit`` file, in the map's metres, each with its file point."""
    points = load_visit(path)
    degrees = [i for i, p in enumerate(points) if p.in_degrees]
    xy: list[Point] = [p.position for p in points]
    if degrees:
        if map_.origin is None:
            first = points[degrees[0]]
            raise InputError(
                "a goal in degrees (lat/lon), and the map has no geographic origin to place "
                "it in its local metres: give the goals as x,y, or add an origin to the map "
                f"({map_source or 'the map'})", source=path, line=first.line,
                field=_field(first), value=first.position)
        origin = map_.origin
        lats = np.array([points[i].position[0] for i in degrees])
        lons = np.array([points[i].position[1] for i in degrees])
        # Measured on the sphere: the tangent plane folds back beyond a quarter of the globe.
        away_m = great_circle_m(origin.lat_deg, origin.lon_deg, lats, lons)
        for i, distance_m in zip(degrees, away_m, strict=True):
            if distance_m > MAX_LOCAL_DISTANCE_M:
                point = points[i]
                raise InputError(
                    f"the goal is {distance_m / 1000.0:,.1f} km from the map's origin (limit "
                    f"{short_number(MAX_LOCAL_DISTANCE_M / 1000.0)} km): is it on this map, "
                    "and is latitude first?", source=path, line=point.line,
                    field=_field(point), value=point.position)
        xs, ys = LocalFrame(origin).to_local(lats, lons)
        for i, x, y in zip(degrees, np.atleast_1d(xs), np.atleast_1d(ys), strict=True):
            xy[i] = (float(x), float(y))
    return [(p, PlacedGoal(at, f"--visit {path} {p.label}"))
            for p, at in zip(points, xy, strict=True)]
