"""``rover-nfs plan``: plan a route on a map and print it (text or JSON), optionally drawn.

Also what ``plan`` and ``mission`` share about the route's ends and frames: ``--start-latlon``
and ``--goal-latlon``, the map's origin and where it came from, and numbers printed without
``-0.00``.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from rover_nfs.cli.arguments import (
    DEFAULT_CLEARANCE_M,
    add_corner_arguments,
    add_driving_arguments,
    add_planning_arguments,
    driving_params,
    latlon,
    picture_path,
)
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.goals import (
    GoalUsageError,
    PlacedGoal,
    TourRequest,
    add_goal_arguments,
    add_tour_arguments,
    place_point,
    tour_request,
)
from rover_nfs.cli.map_source import (
    MAP_HELP,
    add_vehicle_map_arguments,
    check_map_link,
    load_map_or_vehicle,
)
from rover_nfs.errors import InputError, NoRouteError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.io import cyclic_gc_paused
from rover_nfs.maps.model import Map, Point
from rover_nfs.planning import (
    NfsTrace,
    Planner,
    PreparedMap,
    Route,
    Tour,
    UnreachableGoal,
    plan,
    plan_tour,
    prepare,
)
from rover_nfs.planning.corner_model import DrivingParams
from rover_nfs.planning.driving import DrivingPlan, drive_as_planned, plan_to_drive
from rover_nfs.planning.tour import Leg, goal_name
from rover_nfs.text import format_number, short_number

__all__ = [
    "UsageError",
    "add_latlon_arguments",
    "driving_lines",
    "driving_tour",
    "explain_no_route",
    "frame_lines",
    "leg_lines",
    "map_and_tour",
    "map_with_endpoints",
    "plan_request",
    "print_warnings",
    "register",
    "run",
    "tour_corners",
    "tour_goals",
    "tour_json",
    "usage_error",
]

DESCRIPTION = """\
Plan a route from START to GOAL around the obstacles of MAP.

MAP is a map file (local JSON, GeoJSON or a QGroundControl .plan; the format is recognised
from the content), a built-in example (example:paper, example:field), or vehicle: with
--connect URL, the fence the vehicle holds (downloaded, with its home as the origin and the
start; its zones read as drawn).
Coordinates are local metres, x east and y north of the map's origin; --start-latlon and
--goal-latlon take degrees instead, on a map with a geographic origin. The output says where
the origin, start and goal came from.

Several goals make one route through them, leg by leg: repeat --goal and --goal-latlon (mixed,
visited in the order given), and/or --visit FILE for the goals a file lists (a mission's
waypoints, the points of a GeoJSON or KML, a CSV of lat,lon or x,y). The output lists each leg
(goal k of n, its length and corners) and the total; --return comes back to the start.
"""

EPILOG = """\
planners:
  nfs        Next First Search, each back-chain reaching at most 8 temporary destinations
             back, then pulled taut and re-routed among the obstacles it met (default)
  nfs-paper  Next First Search exactly as the paper describes it
  exact      the true shortest route on the inflated map (visibility graph, A*)

exit codes:
  0 route found, 2 bad arguments, 3 bad map or --visit file (or lat/lon on a map without an
  origin), 4 no route exists (or a goal cannot be reached: --skip-unreachable drops it with a
  warning), 1 internal error

examples:
  rover-nfs plan example:field --clearance 2 --plot route.png
  rover-nfs plan field.json --start 0,0 --goal 120,40 --planner exact --json
  rover-nfs plan field.geojson --goal-latlon -35.3625,149.1658
  rover-nfs plan example:field --goal 40,20 --goal 100,45 --goal 20,100 --return
  rover-nfs plan field.plan --visit field.plan --skip-unreachable --json
  rover-nfs plan vehicle: --connect udp:0.0.0.0:14550 --goal-latlon -35.3625,149.1658
"""

#: Decimals of degrees printed: 1e-7°, about 1 cm, as MAVLink's integer positions.
LATLON_DECIMALS = 7


class UsageError(Exception):
    """An argument mistake found after parsing (two options that exclude each other, a
    position far from the map): the command prints it as argparse would, exit code 2."""


def usage_error(parser: argparse.ArgumentParser, error: UsageError) -> int:
    """Print ``error`` as argparse prints a usage error, and return its exit code."""
    parser.print_usage(sys.stderr)
    print(f"{parser.prog}: error: {error}", file=sys.stderr)
    return ExitCode.USAGE


def _json_number(value: float) -> float:
    return 0.0 if value == 0.0 else value  # -0.0 reads as a sign error in a JSON consumer


def add_latlon_arguments(parser: argparse.ArgumentParser) -> None:
    """``--start-latlon``, instead of ``--start``, and the goals: ``--goal`` and
    ``--goal-latlon``, repeatable and mixed (see :mod:`rover_nfs.cli.goals`)."""
    parser.add_argument("--start-latlon", type=latlon, metavar="LAT,LON",
                        help="start in degrees, instead of --start (needs a map with a "
                             "geographic origin)")
    add_goal_arguments(parser)


def _given_start(args: argparse.Namespace, map_: Map) -> tuple[Point | None, str]:
    """The start the arguments give, in local metres, and which option gave it."""
    if args.start is not None and args.start_latlon is not None:
        raise UsageError("argument --start-latlon: not allowed with argument --start")
    if args.start_latlon is None:
        return args.start, "--start"
    try:
        return place_point("--start-latlon", args.start_latlon, map_,
                           map_source=args.map), "--start-latlon"
    except GoalUsageError as error:
        raise UsageError(str(error)) from None


def map_and_tour(args: argparse.Namespace, map_: Map) -> tuple[Map, TourRequest]:
    """``map_`` with the start the arguments give (``--start``/``--start-latlon``) and, for one
    goal, that goal (``--goal``/``--goal-latlon``/``--visit``), each with its source, its own
    where none is given; and the :class:`TourRequest` of the goal options. With several goals
    the map has no goal of its own: the request's are the goals.

    Raises
    ------
    UsageError
        For an option given with its other form, or a position beyond any map.
    InputError
        For lat/lon on a map without an origin, a ``--visit`` file that cannot be used, and
        for an end neither given nor in the map.
    """
    start, start_source = _given_start(args, map_)
    goal, goal_source = None, None
    try:
        request = tour_request(args, map_, map_source=args.map)
    except GoalUsageError as error:
        raise UsageError(str(error)) from None
    if len(request.goals) == 1:
        goal, goal_source = request.goals[0].xy, request.goals[0].source
    out = map_.with_endpoints(start, goal, start_source=start_source, goal_source=goal_source)
    if len(request.goals) > 1:
        out = dataclasses.replace(out, goal=None, goal_source=None)
    for name, point in (("start", out.start), ("goal", out.goal)):
        if point is None and not (name == "goal" and request.goals):
            also = f" or --{name}-latlon LAT,LON" if map_.origin is not None else ""
            raise InputError(f"the map has no {name}: give one with --{name} X,Y{also}",
                             source=args.map, field=name)
    return out, request


def map_with_endpoints(args: argparse.Namespace, map_: Map) -> Map:
    """The map of :func:`map_and_tour`: ``map_`` with the start and goal the arguments give."""
    return map_and_tour(args, map_)[0]


def tour_goals(map_: Map, request: TourRequest) -> list[PlacedGoal]:
    """The goals as given, with their sources: the request's, or the map's own one."""
    if request.goals:
        return list(request.goals)
    assert map_.goal is not None  # map_and_tour refuses a map without one
    return [PlacedGoal(map_.goal, map_.goal_source or "the map's goal")]


def plan_request(map_: Map, prepared: PreparedMap, request: TourRequest, *,
                 planner: str) -> Tour:
    """The tour ``request`` asks for on ``prepared`` (``map_`` with its ends), its skipped
    goals said on stderr; a goal that cannot be reached is named with its source."""
    goals = tour_goals(map_, request)
    try:
        tour = plan_tour(prepared, map_.start, request.points, planner=planner,
                         order=request.order, return_to_start=request.returns,
                         skip_unreachable=request.skip_unreachable)
    except NoRouteError as error:
        raise _explain_goal(explain_no_route(error, map_), goals) from None
    for skipped in tour.skipped:
        print(f"warning: skipped {_goal_reason(skipped, len(goals))} "
              f"({goals[skipped.goal_index].source})", file=sys.stderr)
    return tour


def driving_tour(args: argparse.Namespace, map_: Map, request: TourRequest, *,
                 params: DrivingParams) -> DrivingPlan:
    """The route ``request`` asks for planned for driving, its corners as ``--corners`` says
    (``placed`` or ``wide``; see :mod:`rover_nfs.planning.driving`), ``--prefer`` choosing;
    its skipped goals said on stderr, and a goal that cannot be reached named with its
    source (as :func:`plan_request`)."""
    goals = tour_goals(map_, request)
    try:
        driving = plan_to_drive(map_, map_.start, request.points, clearance_m=args.clearance,
                                params=params, planner=args.planner, corners=args.corners,
                                prefer=args.prefer, order=request.order,
                                return_to_start=request.returns,
                                skip_unreachable=request.skip_unreachable,
                                hold_s=request.hold_s)
    except NoRouteError as error:
        raise _explain_goal(explain_no_route(error, map_), goals) from None
    for skipped in driving.tour.skipped:
        print(f"warning: skipped {_goal_reason(skipped, len(goals))} "
              f"({goals[skipped.goal_index].source})", file=sys.stderr)
    return driving


def one_leg(route: Route) -> Tour:
    """``route`` (one goal) as a tour of one leg."""
    return Tour(start=route.start, goals=(route.goal,), order=(0,), legs=(Leg(0, route),),
                returns=False, planner=route.planner, clearance_m=route.clearance_m)


def driving_lines(driving: DrivingPlan) -> list[str]:
    """``expected driving time ...`` and the parameters it was worked out with."""
    p = driving.params
    return [driving.describe(),
            f"driving parameters: WP_SPEED {short_number(p.wp_speed_m_s)} m/s, WP_RADIUS "
            f"{short_number(p.wp_radius_m)} m, acceleration {short_number(p.accel_m_s2)} "
            f"m/s², lateral {short_number(p.lat_accel_m_s2, 2)} m/s² (ArduPilot's defaults "
            "unless given)"]


def _goal_reason(skipped: UnreachableGoal, count: int) -> str:
    name = goal_name(skipped.goal_index, count)
    return skipped.reason if skipped.reason.startswith(name) else f"{name}: {skipped.reason}"


def _explain_goal(error: NoRouteError, goals: Sequence[PlacedGoal]) -> NoRouteError:
    """``error`` saying where the goal it names came from (a --visit file's line, an option)."""
    index = error.goal_index
    if index is None or not 0 <= index < len(goals):
        return error
    source = goals[index].source
    if source.startswith("--goal"):
        return error  # its number says which option it is
    return NoRouteError(f"{error.reason} (goal {index + 1} is {source})",
                        obstacle_id=error.obstacle_id, goal_index=index)


def _corners(route: Route) -> int:
    return len(route.points) - 2


def _plural(count: int, word: str) -> str:
    return f"{count:,} {word}{'' if count == 1 else 's'}"


def leg_lines(tour: Tour, goals: Sequence[PlacedGoal]) -> list[str]:
    """One line per leg of ``tour``: which goal (number as given, position, source), its
    length and corners; then the total."""
    lines = []
    count = len(goals)
    for number, leg in enumerate(tour.legs, start=1):
        head = f"leg {number}/{len(tour.legs)}: "
        if leg.goal_index is None:
            head += "back to the start"
        else:
            x, y = leg.goal
            head += (f"{goal_name(leg.goal_index, count)} at {short_number(x)}, "
                     f"{short_number(y)} ({goals[leg.goal_index].source})")
        lines.append(f"{head}, {format_number(leg.length_m)} m, "
                     f"{_plural(_corners(leg.route), 'corner')}{_fallback_note(leg.route)}")
    skipped = f", {len(tour.skipped)} skipped" if tour.skipped else ""
    lines.append(f"total: {_plural(len(tour.order), 'goal')}{skipped}, "
                 f"{_plural(len(tour.legs), 'leg')}, {format_number(tour.length_m)} m")
    return lines


def _fallback_note(route: Route) -> str:
    trace = route.trace
    if isinstance(trace, NfsTrace) and trace.fallback:
        return (f" (NFS gave up: {trace.fallback_reason}; route from the {trace.fallback} "
                "planner)")
    return ""


def tour_corners(tour: Tour) -> int:
    """The corners of the whole tour: its legs', the goals between them not counted."""
    return sum(_corners(leg.route) for leg in tour.legs)


def explain_no_route(error: NoRouteError, map_: Map) -> NoRouteError:
    """``error`` saying where the start or goal it names came from, when the map file chose it
    (the home of a .plan, a GeoJSON point): a point the user never typed needs its source."""
    said = [f"the {name} is {source}" for name, source in (
        ("start", map_.start_source), ("goal", map_.goal_source))
        if source and not source.startswith("--") and name in error.reason]
    if not said:
        return error
    return NoRouteError(f"{error.reason} ({'; '.join(said)})", obstacle_id=error.obstacle_id,
                        goal_index=error.goal_index)


def _latlon_of(map_: Map, points: list[Point]) -> list[tuple[float, float]] | None:
    if map_.origin is None:
        return None
    lats, lons = LocalFrame(map_.origin).to_latlon(np.array([p[0] for p in points]),
                                                   np.array([p[1] for p in points]))
    return [(float(lat), float(lon)) for lat, lon in zip(np.atleast_1d(lats),
                                                         np.atleast_1d(lons), strict=True)]


def _sourced(text: str, source: str | None) -> str:
    return f"{text} ({source})" if source else text


def frame_lines(map_: Map) -> list[str]:
    """The lines that say the map's frame: its origin (with its source), the start and goal in
    local metres and in degrees (with theirs), and the map's notes."""
    lines = []
    o = map_.origin
    if o is None:
        lines.append("origin: none, the map has local metres only (x east, y north)")
    else:
        lines.append(_sourced(
            f"origin: lat {format_number(o.lat_deg, f'.{LATLON_DECIMALS}f')}, lon "
            f"{format_number(o.lon_deg, f'.{LATLON_DECIMALS}f')}, alt "
            f"{format_number(o.alt_m)} m", map_.origin_source))
    ends = [(name, point, source) for name, point, source in (
        ("start", map_.start, map_.start_source), ("goal", map_.goal, map_.goal_source))
        if point is not None]
    degrees = _latlon_of(map_, [point for _, point, _ in ends])
    for i, (name, (x, y), source) in enumerate(ends):
        text = f"{name}: x {format_number(x)}, y {format_number(y)} m"
        if degrees is not None:
            lat, lon = degrees[i]
            text += (f"; lat {format_number(lat, f'.{LATLON_DECIMALS}f')}, lon "
                     f"{format_number(lon, f'.{LATLON_DECIMALS}f')}")
        lines.append(_sourced(text, source))
    lines.extend(f"note: {note}" for note in map_.notes)
    return lines


def _end_json(map_: Map, point: Point, source: str | None) -> dict[str, Any]:
    out: dict[str, Any] = {"x_m": _json_number(point[0]), "y_m": _json_number(point[1])}
    degrees = _latlon_of(map_, [point])
    if degrees is not None:
        out["lat_deg"], out["lon_deg"] = degrees[0]
    out["source"] = source
    return out


def _route_json(map_: Map, route: Route) -> dict[str, Any]:
    """The route as JSON, with the map's origin, the start and (for one goal) the goal."""
    out = route.to_json()
    out["points"] = _json_points(route.points)
    o = map_.origin
    out["origin"] = None if o is None else {
        "lat_deg": o.lat_deg, "lon_deg": o.lon_deg, "alt_m": _json_number(o.alt_m),
        "source": map_.origin_source}
    degrees = _latlon_of(map_, list(route.points))
    out["points_latlon"] = None if degrees is None else [list(p) for p in degrees]
    assert map_.start is not None
    out["start"] = _end_json(map_, route.start, map_.start_source)
    if not route.goal_indices:
        assert map_.goal is not None
        out["goal"] = _end_json(map_, route.goal, map_.goal_source)
    out["notes"] = list(map_.notes)
    return out


def _json_points(points: Sequence[Point]) -> list[list[float]]:
    return [[_json_number(x), _json_number(y)] for x, y in points]


def tour_json(map_: Map, tour: Tour, goals: Sequence[PlacedGoal],
              request: TourRequest) -> dict[str, Any]:
    """The tour as JSON: the whole route (as one goal's, without ``goal``), then ``goals`` as
    given (number from 1, position, source, speed), ``order`` (goal numbers, in visiting
    order), ``returns``, ``hold_s``, ``legs`` (goal number, or ``null`` for the way back;
    points, length) and ``skipped`` (goal number, position, reason, source)."""
    out = _route_json(map_, tour.route)
    speeds = request.speeds_of(range(len(goals)))
    out["goals"] = [{"goal": number, **_end_json(map_, goal.xy, goal.source),
                     "speed_m_s": speed}
                    for number, (goal, speed) in enumerate(zip(goals, speeds, strict=True),
                                                           start=1)]
    out["order"] = [i + 1 for i in tour.order]
    out["returns"] = tour.returns
    out["hold_s"] = request.hold_s
    out["legs"] = [{"goal": None if leg.goal_index is None else leg.goal_index + 1,
                    "points": _json_points(leg.route.points), "length_m": leg.length_m,
                    "corners": _corners(leg.route)} for leg in tour.legs]
    out["skipped"] = [{"goal": s.goal_index + 1, "point": _json_points([s.point])[0],
                       "reason": s.reason, "source": goals[s.goal_index].source}
                      for s in tour.skipped]
    return out


def print_warnings(route: Route, *, verbose: bool) -> None:
    """The route's warnings on stderr: one line per kind, or with ``verbose`` every change."""
    lines = [c.message for c in route.changes] if verbose else list(route.warnings)
    for line in lines:
        print(f"warning: {line}", file=sys.stderr)
    if not verbose and len(route.changes) > len(route.warnings):
        print(f"warning: --verbose lists each of the {len(route.changes):,} changes "
              "(--json has them under \"map_changes\")", file=sys.stderr)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "plan",
        help="plan a route around the obstacles of a map",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_planning_arguments(
        parser, clearance_default_m=DEFAULT_CLEARANCE_M,
        clearance_help="metres every leg keeps from obstacles and the boundary: half the "
                       f"rover's width plus a margin (default: "
                       f"{short_number(DEFAULT_CLEARANCE_M)})", map_help=MAP_HELP)
    add_latlon_arguments(parser)
    add_tour_arguments(parser)
    add_corner_arguments(parser, corners_default="none", choices=("none", "placed", "wide"))
    add_driving_arguments(parser)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of text")
    parser.add_argument("--verbose", action="store_true",
                        help="list every change made to the map (each group of merged "
                             "obstacles), not one line per kind")
    parser.add_argument("--plot", metavar="FILE", type=picture_path,
                        help="draw map and route into FILE (.png, .svg or .pdf; its folder "
                             "must exist)")
    add_vehicle_map_arguments(parser, "plan")
    parser.set_defaults(handler=functools.partial(run, parser=parser))


def run(args: argparse.Namespace, *, parser: argparse.ArgumentParser) -> int:
    # A one-shot plan keeps nearly all it makes (the map, both views, the index) until it
    # ends: the collector's passes over them cost an orchard's plan about 60 ms.
    with cyclic_gc_paused():
        return _run(args, parser=parser)


def _run(args: argparse.Namespace, *, parser: argparse.ArgumentParser) -> int:
    problem = check_map_link(args)
    if problem is not None:
        return usage_error(parser, UsageError(problem))
    map_ = load_map_or_vehicle(args, stdout_is_data=args.json)
    try:
        map_, request = map_and_tour(args, map_)
    except UsageError as error:
        return usage_error(parser, error)
    if args.corners != "none":
        return _run_driving(args, map_, request)
    started = time.perf_counter()
    prepared = prepare(map_, args.clearance)
    # Build the view the planner searches now, so the planning time below is the query alone
    # (the exact planner takes its bound from NFS, so it needs both; NFS needs the exact view
    # only if it gives up).
    _ = prepared.nfs_scene
    if args.planner == Planner.EXACT:
        _ = prepared.exact_scene
    prepare_s = time.perf_counter() - started
    if request.is_tour:
        return _run_tour(args, map_, prepared, request, prepare_s=prepare_s)
    started = time.perf_counter()
    try:
        route = plan(prepared, planner=args.planner)
    except NoRouteError as error:
        raise explain_no_route(error, map_) from None
    elapsed_s = time.perf_counter() - started
    driving = drive_as_planned(one_leg(route), driving_params(args), corners="none",
                               planning_clearance_m=args.clearance)
    return _print_route(args, map_, route, prepared, driving, elapsed_s=elapsed_s,
                        prepare_s=prepare_s)


def _print_route(args: argparse.Namespace, map_: Map, route: Route,
                 prepared: PreparedMap | None, driving: DrivingPlan, *, elapsed_s: float,
                 prepare_s: float) -> int:
    _plot(args, map_, route, prepared)
    if args.json:
        out = _route_json(map_, route)
        out["driving"] = driving.to_json()
        _print_json(out, elapsed_s=elapsed_s, prepare_s=prepare_s)
        return ExitCode.OK
    print_warnings(route, verbose=args.verbose)
    print(
        f"{route.planner}: {_corners(route)} corners, {format_number(route.length_m)} m, "
        f"planned in {elapsed_s * 1e3:.1f} ms (map prepared in {prepare_s * 1e3:.0f} ms), "
        f"clearance {short_number(route.clearance_m)} m{_fallback_note(route)}"
    )
    for line in [*frame_lines(map_), *driving_lines(driving)]:
        print(line)
    _print_points(route)
    if args.plot:
        print(f"picture: {args.plot}")
    return ExitCode.OK


def _run_tour(args: argparse.Namespace, map_: Map, prepared: PreparedMap,
              request: TourRequest, *, prepare_s: float) -> int:
    """``plan`` through several goals (or there and back): each leg, and the whole route."""
    started = time.perf_counter()
    tour = plan_request(map_, prepared, request, planner=args.planner)
    elapsed_s = time.perf_counter() - started
    driving = drive_as_planned(tour, driving_params(args), corners="none",
                               planning_clearance_m=args.clearance, hold_s=request.hold_s)
    return _print_tour(args, map_, prepared, request, driving, elapsed_s=elapsed_s,
                       prepare_s=prepare_s)


def _run_driving(args: argparse.Namespace, map_: Map, request: TourRequest) -> int:
    """``plan --corners placed|wide``: the route (or tour) planned for driving."""
    started = time.perf_counter()
    driving = driving_tour(args, map_, request, params=driving_params(args))
    elapsed_s = time.perf_counter() - started
    tour = driving.tour
    if request.is_tour:
        return _print_tour(args, map_, None, request, driving, elapsed_s=elapsed_s,
                           prepare_s=0.0)
    return _print_route(args, map_, tour.legs[0].route, None, driving, elapsed_s=elapsed_s,
                        prepare_s=0.0)


def _print_tour(args: argparse.Namespace, map_: Map, prepared: PreparedMap | None,
                request: TourRequest, driving: DrivingPlan, *, elapsed_s: float,
                prepare_s: float) -> int:
    goals = tour_goals(map_, request)
    tour = driving.tour
    route = tour.route
    labels = [f"goal {i + 1}" for i in tour.order]
    _plot(args, map_, route, prepared, goal_labels=labels)
    if args.json:
        out = tour_json(map_, tour, goals, request)
        out["driving"] = driving.to_json()
        _print_json(out, elapsed_s=elapsed_s, prepare_s=prepare_s)
        return ExitCode.OK
    print_warnings(route, verbose=args.verbose)
    print(f"{route.planner}: {_plural(len(tour.order), 'goal')}, {tour_corners(tour)} corners, "
          f"{format_number(tour.length_m)} m, planned in {elapsed_s * 1e3:.1f} ms (map "
          f"prepared in {prepare_s * 1e3:.0f} ms), clearance {short_number(route.clearance_m)} m")
    for line in [*frame_lines(map_), *leg_lines(tour, goals), *driving_lines(driving)]:
        print(line)
    _print_points(route, dict(zip(route.goal_indices, [*labels, "back"], strict=False)))
    if args.plot:
        print(f"picture: {args.plot}")
    return ExitCode.OK


def _plot(args: argparse.Namespace, map_: Map, route: Route, prepared: PreparedMap | None,
          goal_labels: Sequence[str] | None = None) -> None:
    if not args.plot:
        return
    from rover_nfs.plotting import plot_route

    try:
        plot_route(map_, route, args.plot, prepared=prepared, goal_labels=goal_labels)
    except OSError as err:
        raise InputError(f"cannot write the picture ({err.strerror or err})",
                         source=args.plot) from None


def _print_json(out: dict[str, Any], *, elapsed_s: float, prepare_s: float) -> None:
    out["time_s"] = elapsed_s
    out["prepare_time_s"] = prepare_s
    # dumps, not dump: dump streams through the pure-Python encoder, and the trace of a
    # route across an orchard (thousands of NFS steps) took it a tenth of a second.
    sys.stdout.write(json.dumps(out, allow_nan=False))
    sys.stdout.write("\n")


def _print_points(route: Route, labels: dict[int, str] | None = None) -> None:
    """Every point of the route, labelled ``start``, by its number, or by ``labels``."""
    last = len(route.points) - 1
    width = max([5, *(len(label) for label in (labels or {}).values())])
    for i, (x, y) in enumerate(route.points):
        label = "start" if i == 0 else (labels or {}).get(i) or (
            "goal" if i == last else f"{i:>5}")
        print(f"  {label:>{width}}  {format_number(x, '10.2f')} {format_number(y, '10.2f')}")
