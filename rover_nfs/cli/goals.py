"""The goals a command is given: ``--goal X,Y`` and ``--goal-latlon LAT,LON``, each repeatable,
mixed, kept in the order given.

Both options append to one list (``args.goals``) of :class:`GoalArgument`, so that
``--goal 10,0 --goal-latlon -35.36,149.16 --goal 30,5`` is three goals in that order.
:func:`goals_in_metres` places them in the map's local metres (degrees need the map's
origin) and says which option gave each, for the output and for errors.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rover_nfs.cli.arguments import latlon, point_xy
from rover_nfs.errors import InputError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.geojson import great_circle_m
from rover_nfs.maps.local_json import MAX_LOCAL_DISTANCE_M
from rover_nfs.maps.model import Map, Point
from rover_nfs.text import short_number

__all__ = [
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

    @property
    def in_degrees(self) -> bool:
        return self.option.endswith("-latlon")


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


def add_goal_arguments(parser: argparse.ArgumentParser | Any, *, latlon_option: bool = True,
                       goal_help: str = "a goal in the map's metres (default: the map's "
                                        "goal); repeat for several goals, visited in the "
                                        "order given") -> None:
    """``--goal X,Y`` (and ``--goal-latlon LAT,LON``), repeatable, into ``args.goals``."""
    parser.add_argument("--goal", type=point_xy, metavar="X,Y", dest="goals",
                        action=_AppendGoal, default=[], help=goal_help)
    if latlon_option:
        parser.add_argument("--goal-latlon", type=latlon, metavar="LAT,LON", dest="goals",
                            action=_AppendGoal, default=[],
                            help="a goal in degrees (needs a map with a geographic origin); "
                                 "may be repeated and mixed with --goal, in order")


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
    """The options of a route through several goals, beside the goal options: ``--return``,
    ``--skip-unreachable`` and ``--hold``."""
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
    :func:`add_tour_arguments` added (the errors of :func:`goals_in_metres`)."""
    goals = tuple(goals_in_metres(args.goals, map_, map_source=map_source))
    return TourRequest(goals=goals, returns=getattr(args, "return_to_start", False),
                       skip_unreachable=getattr(args, "skip_unreachable", False),
                       hold_s=getattr(args, "hold", 0),
                       leg_speeds_m_s=tuple(None for _ in goals))
