"""From plans to uploads: a :class:`Route` becomes a waypoint mission, a :class:`Map` a geofence.

Both take the :class:`~rover_nfs.geodesy.LocalFrame` that ties the local metres of the route
and map to WGS84. The fence is checked against ArduPilot's limits here, so that a fence that
would be refused (or silently ignored by Rover's obstacle avoidance) fails before any upload,
with an error that names the polygon:

- ``AC_PolyFence_loader`` stores a polygon's vertex count in a byte and at most 255 fence items
  (fewer on boards with little storage: 84 on a Pixhawk's classic layout); ArduPilot's
  documentation gives 70 points per polygon;
- Rover's Dijkstra path planner (``OA_TYPE=2``) indexes its nodes with a byte and refuses more
  than 254: every inclusion and exclusion polygon vertex is a node, and every exclusion circle
  adds 6.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.model import Circle, Map
from rover_nfs.mission.errors import FenceError, MissionError
from rover_nfs.mission.fence import Fence, FenceCircle, FencePolygon
from rover_nfs.mission.model import (
    Command,
    Frame,
    Mission,
    MissionItem,
    MissionType,
    degrees_to_e7,
    e7_to_degrees,
)
from rover_nfs.mission.speed import check_speed_m_s
from rover_nfs.planning.route import Route
from rover_nfs.text import short_number

__all__ = [
    "ARDUPILOT_FENCE_ITEMS_MAX",
    "ARDUPILOT_OA_NODES_MAX",
    "ARDUPILOT_POLYGON_POINTS_MAX",
    "MAX_HOLD_S",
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
#: ``AC_PolyFence_loader::max_items()`` is at most 255 (the board's storage may allow fewer).
ARDUPILOT_FENCE_ITEMS_MAX = 255
#: Dijkstra turns each exclusion circle into a hexagon of this many nodes.
_OA_NODES_PER_EXCLUSION_CIRCLE = 6

# Vertices travel as 1e-7 degree integers: rounding moves a vertex by up to ~0.8 cm, which
# could pull an exclusion edge inside the obstacle it must contain. Inflating by a little more
# than that keeps "the fence contains the obstacle" true after rounding (checked below).
_ROUNDING_MARGIN_M = 0.02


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


def _to_fence_vertices(polygon: Polygon, frame: LocalFrame) -> tuple[tuple[float, float], ...]:
    """Clockwise (as QGroundControl writes fences) lat/lon vertices, already on the 1e-7° grid."""
    oriented = shapely.orient_polygons(polygon, exterior_cw=True)
    coords = np.asarray(oriented.exterior.coords)[:-1]
    lats, lons = frame.to_latlon(coords[:, 0], coords[:, 1])
    return tuple(
        (e7_to_degrees(degrees_to_e7(float(lat))), e7_to_degrees(degrees_to_e7(float(lon))))
        for lat, lon in zip(np.atleast_1d(lats), np.atleast_1d(lons), strict=True)
    )


def _back_to_local(vertices: tuple[tuple[float, float], ...], frame: LocalFrame) -> Polygon:
    lats = np.array([v[0] for v in vertices])
    lons = np.array([v[1] for v in vertices])
    xs, ys = frame.to_local(lats, lons)
    return Polygon(np.column_stack([xs, ys]))


def _fence_circle(circle: Circle, frame: LocalFrame, *, inclusion: bool, name: str
                  ) -> FenceCircle:
    """``circle`` as a fence circle, its centre on the 1e-7° grid (the radius travels as a
    float: ArduPilot stores it so)."""
    lat, lon = frame.to_latlon(*circle.center)
    return FenceCircle((e7_to_degrees(degrees_to_e7(float(lat))),
                        e7_to_degrees(degrees_to_e7(float(lon)))),
                       circle.radius_m, inclusion=inclusion, name=name)


def map_to_fence(
    map: Map,
    *,
    clearance_m: float,
    frame: LocalFrame,
    max_points_per_polygon: int = ARDUPILOT_POLYGON_POINTS_MAX,
    max_total_nodes: int = ARDUPILOT_OA_NODES_MAX,
) -> Fence:
    """The map's boundary as an inclusion polygon, each obstacle inflated as an exclusion polygon.

    A circle stays a circle (boundary: an inclusion circle as it is; obstacle: an exclusion
    circle, its radius grown by ``clearance_m``).

    An obstacle's fence is its convex hull grown by ``clearance_m`` with mitred corners
    (``mitre_limit=2``: a corner sharper than 60° is cut, adding one vertex), so it contains
    the obstacle; that stays true after the vertices are rounded to 1e-7° (checked).
    Rover's own avoidance adds ``OA_MARGIN_MAX`` on top of this.

    Raises :class:`FenceError` naming the polygon when one has more than
    ``max_points_per_polygon`` vertices, and naming the largest polygons when the fence has
    more than ``max_total_nodes`` nodes in total.
    """
    clearance = _check_number(clearance_m, "clearance_m")
    polygons: list[tuple[str, FencePolygon]] = []
    circles: list[FenceCircle] = []
    if map.boundary_circle is not None:
        circles.append(_fence_circle(map.boundary_circle, frame, inclusion=True,
                                     name="boundary"))
    elif map.boundary is not None:
        vertices = _to_fence_vertices(map.boundary, frame)
        polygons.append(("boundary", FencePolygon(vertices, inclusion=True, name="boundary")))
    for i, obstacle in enumerate(map.obstacles):
        if obstacle.circle is not None:
            # The true circle grown by the clearance: the planning polygon (the circumscribed
            # polygon grown by the clearance) contains it, so a planned route never breaches.
            grown = Circle(obstacle.circle.center,
                           obstacle.circle.radius_m + clearance + _ROUNDING_MARGIN_M)
            circles.append(_fence_circle(grown, frame, inclusion=False, name=obstacle.id))
            continue
        inflated = obstacle.polygon.convex_hull.buffer(
            clearance + _ROUNDING_MARGIN_M, join_style="mitre", mitre_limit=2.0)
        vertices = _to_fence_vertices(inflated, frame)
        if not _back_to_local(vertices, frame).contains(obstacle.polygon):
            raise FenceError(  # would be a bug in the inflation: never upload such a fence
                "the exclusion polygon does not contain the obstacle after rounding",
                field=f"obstacles[{i}]", value=obstacle.id)
        polygons.append((f"obstacles[{i}]",
                         FencePolygon(vertices, inclusion=False, name=obstacle.id)))

    for field_path, polygon in polygons:
        if len(polygon.vertices) > max_points_per_polygon:
            raise FenceError(
                f"{polygon.label} has {len(polygon.vertices)} vertices; ArduPilot takes at most "
                f"{max_points_per_polygon} per polygon (simplify the outline or use fewer, "
                "larger obstacles)",
                field=field_path, value=len(polygon.vertices))
    fence = Fence(tuple(p for _, p in polygons), tuple(circles))
    nodes = fence.vertex_count + _OA_NODES_PER_EXCLUSION_CIRCLE * sum(
        1 for c in fence.circles if not c.inclusion)
    if nodes > max_total_nodes:
        largest = sorted(polygons, key=lambda fp: -len(fp[1].vertices))[:3]
        detail = ", ".join(f"{p.label}: {len(p.vertices)}" for _, p in largest)
        raise FenceError(
            f"the fence has {nodes} nodes; Rover's Dijkstra avoidance takes at most "
            f"{max_total_nodes} (largest: {detail})",
            field="obstacles", value=nodes)
    if len(fence.to_mission()) > ARDUPILOT_FENCE_ITEMS_MAX:
        raise FenceError(f"the fence needs more than {ARDUPILOT_FENCE_ITEMS_MAX} items",
                         value=len(fence.to_mission()))
    return fence
