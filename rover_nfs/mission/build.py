"""From plans to uploads: a :class:`Route` becomes a waypoint mission, a :class:`Map` a geofence.

Both take the :class:`~rover_nfs.geodesy.LocalFrame` that ties the local metres of the route
and map to WGS84. The fence is checked against ArduPilot's limits here, so that a fence that
would be refused (or silently ignored by Rover's obstacle avoidance) fails before any upload,
with an error that names the polygon:

- ``AC_PolyFence_loader`` stores the fence in a storage area of its own: 672 bytes, 84 items on
  SITL and Pixhawk-class boards (:mod:`rover_nfs.mission.fence_capacity`); a fence that does
  not fit is simplified within the clearance's slack (:mod:`rover_nfs.mission.fence_fit`).
  ArduPilot's documentation gives 70 points per polygon;
- Rover's Dijkstra path planner (``OA_TYPE=2``) indexes its nodes with a byte and refuses more
  than 254: every inclusion and exclusion polygon vertex is a node, and every exclusion circle
  adds 6.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TypedDict, Unpack

import numpy as np

from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.model import Circle, Map
from rover_nfs.mission.errors import FenceError, MissionError
from rover_nfs.mission.fence import Fence, FencePolygon
from rover_nfs.mission.fence_capacity import FenceCapacity
from rover_nfs.mission.fence_fit import (
    ROUNDING_MARGIN_M,
    FittedFence,
    Zone,
    back_to_local,
    fence_circle,
    fit_zones,
    to_fence_vertices,
)
from rover_nfs.mission.model import (
    Command,
    Frame,
    Mission,
    MissionItem,
    MissionType,
)
from rover_nfs.mission.speed import check_speed_m_s
from rover_nfs.planning.route import Route
from rover_nfs.text import short_number

__all__ = [
    "ARDUPILOT_OA_NODES_MAX",
    "ARDUPILOT_POLYGON_POINTS_MAX",
    "MAX_HOLD_S",
    "FenceOptions",
    "fence_growth_m",
    "fit_map_fence",
    "map_to_fence",
    "route_to_mission",
]

#: The longest hold a Rover waypoint keeps, in seconds (``AP_Mission`` stores param1 in 16
#: bits; ``ModeAuto::do_nav_wp`` reads it as a signed 16-bit number, so a negative one is 0).
MAX_HOLD_S = 32767

#: ArduPilot's documented maximum of points in one fence polygon.
ARDUPILOT_POLYGON_POINTS_MAX = 70
#: Rover's Dijkstra planner refuses 255 or more fence nodes (its node index is a byte).
ARDUPILOT_OA_NODES_MAX = 254
#: Dijkstra turns each exclusion circle into a hexagon of this many nodes.
_OA_NODES_PER_EXCLUSION_CIRCLE = 6

def _check_number(value: float, name: str, *, minimum: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MissionError("must be a finite number", field=name, value=value)
    if value < minimum:
        raise MissionError(f"must be at least {short_number(minimum)}", field=name, value=value)
    return float(value)


def route_to_mission(
    route: Route,
    frame: LocalFrame,
    *,
    home_seq0: bool = True,
    alt_m: float = 0.0,
    speed_m_s: float | None = None,
    hold_s: float = 0.0,
    acceptance_radius_m: float | None = None,
    goal_hold_s: float | Sequence[float] = 0.0,
    leg_speeds_m_s: Sequence[float | None] | None = None,
) -> Mission:
    """One ``MAV_CMD_NAV_WAYPOINT`` per route point after the start.

    With ``home_seq0`` (ArduPilot, told by the heartbeat's autopilot field) seq 0 is a home
    placeholder at the route's start, frame ``MAV_FRAME_GLOBAL`` at the origin's altitude; a
    generic MAVLink vehicle (``home_seq0=False``) gets the waypoints from seq 0.
    ``speed_m_s`` adds a ``DO_CHANGE_SPEED`` before the first waypoint. Waypoints use
    ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` at ``alt_m`` above home (ArduPilot reads them back as
    frame 3, the same reference; ``.waypoints`` and ``.plan`` files store them as 3), hold
    ``hold_s`` seconds (param1) and carry ``acceptance_radius_m`` in param2 when given
    (ArduPilot Rover ignores it and uses ``WP_RADIUS``).

    A route through several goals (``route.goals_at``) can stop at each: ``goal_hold_s`` is
    the hold (param1) of each goal's waypoint, a whole number of seconds as Rover keeps it
    (``ModeAuto::do_nav_wp``: a waypoint with a hold is always stopped at, and
    ``verify_nav_wp`` waits that long once it is reached). ``leg_speeds_m_s`` gives one speed
    per leg (``None``: keep the one before, and for the first leg ``speed_m_s``): a
    ``DO_CHANGE_SPEED`` before the leg's first waypoint, where the speed changes.

    >>> from rover_nfs.geodesy import GeoOrigin
    >>> from rover_nfs.planning.route import ExactTrace
    >>> r = Route(((0.0, 0.0), (10.0, 0.0), (10.0, 10.0)), "exact", 1.0, ExactTrace())
    >>> m = route_to_mission(r, LocalFrame(GeoOrigin(52.0, 5.0)), speed_m_s=2.0)
    >>> [item.command for item in m.items]
    [16, 178, 16, 16]
    """
    points = route.points
    if len(points) < 2:
        raise MissionError("a route needs a start and at least one more point",
                           field="route.points", value=len(points))
    alt_m = _check_number(alt_m, "alt_m", minimum=-1e6)
    hold_s = _check_number(hold_s, "hold_s")
    goals_at = route.goals_at
    holds = ([goal_hold_s] * len(goals_at) if isinstance(goal_hold_s, (int, float))
             else list(goal_hold_s))
    if len(holds) != len(goals_at):
        raise MissionError(f"needs one hold per leg, {len(goals_at)}", field="goal_hold_s",
                           value=len(holds))
    for hold in holds:
        _check_number(hold, "goal_hold_s")
        if hold != int(hold) or hold > MAX_HOLD_S:
            raise MissionError(f"must be a whole number of seconds, at most {MAX_HOLD_S} "
                               "(Rover keeps a waypoint's hold so)", field="goal_hold_s",
                               value=hold)
    goal_holds = dict(zip(goals_at, holds, strict=True))
    speeds: list[float | None] = [None] * len(goals_at)
    if leg_speeds_m_s is not None:
        if len(leg_speeds_m_s) != len(goals_at):
            raise MissionError(f"needs one speed (or None) per leg, {len(goals_at)}",
                               field="leg_speeds_m_s", value=len(leg_speeds_m_s))
        speeds = [None if v is None else check_speed_m_s(v) for v in leg_speeds_m_s]
    radius_m = 0.0 if acceptance_radius_m is None else _check_number(
        acceptance_radius_m, "acceptance_radius_m")
    xs = np.array([p[0] for p in points], dtype=float)
    ys = np.array([p[1] for p in points], dtype=float)
    lats, lons = frame.to_latlon(xs, ys)
    lats, lons = np.atleast_1d(lats), np.atleast_1d(lons)

    items: list[MissionItem] = []
    if home_seq0:
        items.append(MissionItem(
            command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, lat_deg=float(lats[0]),
            lon_deg=float(lons[0]), alt_m=frame.origin.alt_m,
        ))
    current = None if speed_m_s is None else check_speed_m_s(speed_m_s)
    if speeds[0] is not None:
        current = speeds[0]  # the first leg's own speed replaces the mission's
    if current is not None:
        items.append(MissionItem.change_speed(current))
    # The index in points of each leg's first waypoint: the one after the goal before it.
    leg_starts = {1: 0} | {at + 1: leg for leg, at in enumerate(goals_at[:-1], start=1)}
    for i, (lat, lon) in enumerate(zip(lats[1:], lons[1:], strict=True), start=1):
        leg = leg_starts.get(i)
        if leg is not None and speeds[leg] is not None and speeds[leg] != current:
            current = speeds[leg]
            assert current is not None
            items.append(MissionItem.change_speed(current))
        hold = goal_holds.get(i) or hold_s
        items.append(MissionItem.waypoint(
            float(lat), float(lon), alt_m, hold_s=hold, acceptance_radius_m=radius_m))
    return Mission(tuple(items), MissionType.MISSION, home_seq0=home_seq0)


class FenceOptions(TypedDict, total=False):
    """The options of :func:`fit_map_fence` after the map, clearance and frame."""

    max_points_per_polygon: int
    max_total_nodes: int
    capacity: FenceCapacity | None
    tolerance_m: float | None
    without_fence: str


def fence_growth_m(clearance_m: float) -> float:
    """How far an obstacle's fence zone reaches out from it: the clearance less twice what
    rounding a vertex to 1e-7° moves it (:data:`ROUNDING_MARGIN_M`), so the zone still holds
    the obstacle after rounding and a route planned at the clearance passes outside it by
    about a centimetre at least. Below 4 cm of clearance there is no such room: the zone is
    grown by the rounding margin alone, and a route may touch it (``run`` plans with
    WP_RADIUS on top, so its routes never do).

    >>> fence_growth_m(1.0), fence_growth_m(0.0)
    (0.98, 0.02)
    """
    return max(clearance_m - ROUNDING_MARGIN_M, ROUNDING_MARGIN_M)


def map_to_fence(map: Map, *, clearance_m: float, frame: LocalFrame,
                 **options: Unpack[FenceOptions]) -> Fence:
    """The map's geofence for the vehicle: :func:`fit_map_fence`'s fence."""
    return fit_map_fence(map, clearance_m=clearance_m, frame=frame, **options).fence


def fit_map_fence(
    map: Map,
    *,
    clearance_m: float,
    frame: LocalFrame,
    max_points_per_polygon: int = ARDUPILOT_POLYGON_POINTS_MAX,
    max_total_nodes: int = ARDUPILOT_OA_NODES_MAX,
    capacity: FenceCapacity | None = None,
    tolerance_m: float | None = None,
    without_fence: str = "leave the fence out",
) -> FittedFence:
    """The map's boundary as an inclusion polygon, each obstacle inflated as an exclusion
    polygon, made to fit ``capacity`` (default: ArduPilot's 672 bytes, 84 items).

    A circle stays a circle (boundary: an inclusion circle as it is; obstacle: an exclusion
    circle, its radius grown by ``clearance_m``). An obstacle whose polygon already holds some
    clearance (:attr:`~rover_nfs.maps.model.Obstacle.inflated_m`, a fence read back) is grown
    only by the rest (:meth:`~rover_nfs.maps.model.Obstacle.margin_m`), as the planner grows
    it: a fence written again from its own file is the same fence (its 2 cm rounding margin
    aside), not one grown twice; such a zone is not simplified to fit. The fence says how
    much clearance its exclusion zones hold at least (:attr:`Fence.clearance_m
    <rover_nfs.mission.fence.Fence.clearance_m>`: ``clearance_m``, less the tolerance when a
    zone was simplified), for the files that hold it.

    An obstacle whose polygon already holds some clearance
    (:attr:`~rover_nfs.maps.model.Obstacle.inflated_m`, a fence read back) is grown only by
    the rest (:meth:`~rover_nfs.maps.model.Obstacle.margin_m`), as the planner grows it: a
    fence written again from its own file is the same fence (a rounding margin aside), not
    one grown twice; such a zone is not simplified to fit. The fence says how much
    clearance its exclusion zones hold at least (:attr:`Fence.clearance_m
    <rover_nfs.mission.fence.Fence.clearance_m>`), for the files that hold it.

    An obstacle's zone lies between the obstacle and where a route planned at
    ``clearance_m`` may pass, so that such a route never breaches it: the obstacle grown by
    :func:`fence_growth_m` (the clearance less 2 cm, for the rounding of vertices to 1e-7°)
    with mitred corners (``mitre_limit=2``: a corner sharper than 60° is cut, adding one
    vertex): its convex hull when the obstacle is convex, its own outline when not (the hull
    would cover bays a route may drive into). That it contains the obstacle after rounding
    is checked. Rover's own avoidance adds ``OA_MARGIN_MAX`` on top of this.

    A fence that does not fit ``capacity`` is simplified within the clearance's slack
    (:func:`~rover_nfs.mission.fence_fit.fit_zones`: nearly round obstacles as circles, then
    fewer vertices), giving up at most ``tolerance_m`` of the clearance (default: half of
    it); the result's ``notes`` say what changed.

    Raises :class:`FenceError` naming the polygon when one has more than
    ``max_points_per_polygon`` vertices, naming the largest polygons when the fence has
    more than ``max_total_nodes`` nodes in total, and naming what it needs and the vehicle
    holds when even simplified it does not fit (``without_fence`` is the last fix it offers).
    """
    clearance = _check_number(clearance_m, "clearance_m")
    tolerance = clearance / 2 if tolerance_m is None else _check_number(tolerance_m,
                                                                        "tolerance_m")
    zones: list[Zone] = []
    if map.boundary_circle is not None:
        zones.append(Zone("boundary", fence_circle(map.boundary_circle, frame, inclusion=True,
                                                   name="boundary")))
    elif map.boundary is not None:
        vertices = to_fence_vertices(map.boundary, frame)
        zones.append(Zone("boundary", FencePolygon(vertices, inclusion=True, name="boundary"),
                          map.boundary))
    growth_m = fence_growth_m(clearance)
    for i, obstacle in enumerate(map.obstacles):
        if obstacle.circle is not None:
            # The true circle grown a little less than the clearance: the planning polygon
            # (the circumscribed polygon grown by the clearance) holds it with room to spare,
            # so a planned route never breaches.
            grown = Circle(obstacle.circle.center, obstacle.circle.radius_m + (
                fence_growth_m(obstacle.margin_m(clearance)) if obstacle.inflated_m
                else growth_m))
            zones.append(Zone(f"obstacles[{i}]", fence_circle(grown, frame, inclusion=False,
                                                              name=obstacle.id)))
            continue
        outline = obstacle.polygon.convex_hull if obstacle.is_convex else obstacle.polygon
        inflated = outline.buffer(
            fence_growth_m(obstacle.margin_m(clearance)) if obstacle.inflated_m else growth_m,
            join_style="mitre", mitre_limit=2.0)
        vertices = to_fence_vertices(inflated, frame)
        if not back_to_local(vertices, frame).contains(obstacle.polygon):
            raise FenceError(  # would be a bug in the inflation: never upload such a fence
                "the exclusion polygon does not contain the obstacle after rounding",
                field=f"obstacles[{i}]", value=obstacle.id)
        # A polygon that already holds some clearance is not the obstacle the simplifier
        # would redraw around (it grows its shape by the whole clearance): left as drawn.
        zones.append(Zone(f"obstacles[{i}]",
                          FencePolygon(vertices, inclusion=False, name=obstacle.id),
                          None if obstacle.inflated_m else obstacle.polygon))
    fitted = fit_zones(zones, clearance_m=clearance, tolerance_m=min(tolerance, clearance),
                       frame=frame, capacity=capacity or FenceCapacity.ardupilot_default(),
                       without_fence=without_fence)
    _check_dijkstra_limits(fitted.fence, zones, max_points_per_polygon=max_points_per_polygon,
                           max_total_nodes=max_total_nodes)
    # What each exclusion zone holds around its obstacle at least, rounding counted (a zone
    # redrawn to fit lies outside the obstacle grown by the clearance less the tolerance):
    # the files that hold the fence say so, and read back it is not grown again.
    held_m = growth_m - ROUNDING_MARGIN_M
    if fitted.changes:
        held_m = min(held_m, clearance - min(tolerance, clearance))
    return dataclasses.replace(fitted, fence=dataclasses.replace(
        fitted.fence, clearance_m=max(held_m, 0.0)))


def _check_dijkstra_limits(fence: Fence, zones: Sequence[Zone], *, max_points_per_polygon: int,
                           max_total_nodes: int) -> None:
    """ArduPilot's points per polygon, and the nodes Rover's Dijkstra avoidance takes."""
    fields = {id(z.item): z.field for z in zones}
    for polygon in fence.polygons:
        if len(polygon.vertices) > max_points_per_polygon:
            raise FenceError(
                f"{polygon.label} has {len(polygon.vertices)} vertices; ArduPilot takes at most "
                f"{max_points_per_polygon} per polygon (simplify the outline or use fewer, "
                "larger obstacles)",
                field=fields.get(id(polygon), "obstacles"), value=len(polygon.vertices))
    nodes = fence.vertex_count + _OA_NODES_PER_EXCLUSION_CIRCLE * sum(
        1 for c in fence.circles if not c.inclusion)
    if nodes > max_total_nodes:
        largest = sorted(fence.polygons, key=lambda p: -len(p.vertices))[:3]
        detail = ", ".join(f"{p.label}: {len(p.vertices)}" for p in largest)
        raise FenceError(
            f"the fence has {nodes} nodes; Rover's Dijkstra avoidance takes at most "
            f"{max_total_nodes} (largest: {detail})",
            field="obstacles", value=nodes)
