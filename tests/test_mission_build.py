"""Route → mission and map → fence, including ArduPilot's fence limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map
from rover_nfs.mission import (
    Command,
    Fence,
    FenceCircle,
    FenceError,
    FencePolygon,
    FenceReturnPoint,
    Frame,
    MissionError,
    MissionType,
    Rally,
    RallyPoint,
    map_to_fence,
    route_to_mission,
)
from rover_nfs.mission.build import fence_growth_m, fit_map_fence
from rover_nfs.mission.fence_capacity import FenceCapacity
from rover_nfs.mission.fence_fit import back_to_local
from rover_nfs.planning.route import ExactTrace, Route

FRAME = LocalFrame(GeoOrigin(52.0, 5.0, 12.5))


def route(*points: tuple[float, float]) -> Route:
    return Route(tuple(points), "exact", 2.0, ExactTrace())


def test_route_becomes_home_plus_one_waypoint_per_point_after_the_start() -> None:
    r = route((0.0, 0.0), (30.0, 0.0), (30.0, 40.0))
    mission = route_to_mission(r, FRAME, alt_m=1.0, hold_s=2.0, acceptance_radius_m=1.5)
    assert mission.home_seq0 and mission.mission_type == MissionType.MISSION
    home, *wps = mission.items
    assert (home.command, home.frame, home.alt_m) == (16, Frame.GLOBAL, 12.5)
    assert (home.lat_deg, home.lon_deg) == pytest.approx((52.0, 5.0), abs=1e-12)
    assert [w.command for w in wps] == [16, 16]
    assert all(w.frame == Frame.GLOBAL_RELATIVE_ALT_INT and w.alt_m == 1.0 for w in wps)
    assert all(w.param1 == 2.0 and w.param2 == 1.5 for w in wps)
    for w, (x, y) in zip(wps, r.points[1:], strict=True):
        back = FRAME.to_local(w.lat_deg, w.lon_deg)
        assert math.dist((float(back[0]), float(back[1])), (x, y)) < 1e-6


def test_generic_vehicle_gets_waypoints_from_seq_0_and_speed_comes_first() -> None:
    mission = route_to_mission(route((0, 0), (5, 5)), FRAME, home_seq0=False, speed_m_s=1.2)
    assert not mission.home_seq0
    assert [i.command for i in mission.items] == [Command.DO_CHANGE_SPEED, 16]
    speed = mission.items[0]
    assert (speed.param1, speed.param2, speed.frame) == (1.0, 1.2, Frame.MISSION)


@pytest.mark.parametrize("options, field", [
    ({"speed_m_s": 0.0}, "speed_m_s"),
    ({"hold_s": -1.0}, "hold_s"),
    ({"alt_m": math.nan}, "alt_m"),
    ({"acceptance_radius_m": -0.1}, "acceptance_radius_m"),
])
def test_route_options_are_checked(options: dict, field: str) -> None:
    with pytest.raises(MissionError) as info:
        route_to_mission(route((0, 0), (5, 5)), FRAME, **options)
    assert info.value.field == field


def test_route_needs_two_points() -> None:
    with pytest.raises(MissionError):
        route_to_mission(route((0, 0)), FRAME)


def local_polygon(polygon: FencePolygon) -> Polygon:
    return back_to_local(polygon.vertices, FRAME)


FIELD = Map.create(
    [[(10, 10), (20, 10), (20, 14), (10, 14)], [(40, 0), (46, 0), (43, 9)],
     [(60, 60), (70, 60), (65, 62), (70, 70), (60, 70)]],  # the last is not convex
    boundary=[(-50, -50), (120, -50), (120, 120), (-50, 120)],
)


@pytest.mark.parametrize("clearance_m", [0.0, 0.5, 3.0])
def test_fence_is_boundary_plus_inflated_obstacles_that_contain_them(clearance_m) -> None:
    fence = map_to_fence(FIELD, clearance_m=clearance_m, frame=FRAME)
    boundary, *exclusions = fence.polygons
    assert boundary.inclusion and boundary.name == "boundary" and len(boundary.vertices) == 4
    assert [p.name for p in exclusions] == ["obstacle-1", "obstacle-2", "obstacle-3"]
    for polygon, obstacle in zip(exclusions, FIELD.obstacles, strict=True):
        assert not polygon.inclusion
        fence_local = local_polygon(polygon)
        assert fence_local.contains(obstacle.polygon)  # after the 1e-7° rounding
        growth_m = fence_growth_m(clearance_m)
        assert fence_local.contains(obstacle.polygon.buffer(growth_m - 0.012))
        # ... and a route planned at the clearance (outside the obstacle grown with mitred
        # corners, as the planners grow it) passes outside it
        assert obstacle.polygon.buffer(max(clearance_m, 0.04) - 0.005, join_style="mitre",
                                       mitre_limit=2.0).contains(fence_local)
        # the mitre keeps it tight: a cut corner lies about mitre_limit × clearance out
        assert fence_local.hausdorff_distance(obstacle.polygon) <= 2.1 * growth_m + 0.012
        assert fence_local.exterior.is_ccw is False  # clockwise, as QGroundControl writes


def test_sharp_corner_is_cut_by_the_mitre_limit() -> None:
    spike = Map.create([[(0, 0), (10, 0), (0, 1)]])  # a ~6° corner at (10, 0)
    (polygon,) = map_to_fence(spike, clearance_m=2.0, frame=FRAME).polygons
    assert len(polygon.vertices) > 3  # cut corners add vertices


def circle_map(n_vertices: int, count: int = 1) -> Map:
    obstacles = []
    for k in range(count):
        angles = np.linspace(0, 2 * math.pi, n_vertices, endpoint=False)
        obstacles.append([(100 * k + 10 * math.cos(a), 10 * math.sin(a)) for a in angles])
    return Map.create(obstacles)


def test_too_many_points_in_one_polygon_names_it() -> None:
    with pytest.raises(FenceError) as info:
        map_to_fence(circle_map(80), clearance_m=1.0, frame=FRAME)
    assert info.value.field == "obstacles[0]" and "obstacle-1" in str(info.value)
    assert "at most 70 per polygon" in str(info.value)
    fence = map_to_fence(circle_map(80), clearance_m=1.0, frame=FRAME,
                         max_points_per_polygon=100)
    assert len(fence.polygons[0].vertices) == 80


def test_too_many_nodes_in_total() -> None:
    # Storage for all of them (BRD_SD_FENCE), so that none is simplified into a circle.
    roomy = FenceCapacity.from_params({"BRD_SD_FENCE": 4})
    with pytest.raises(FenceError, match="nodes") as info:
        map_to_fence(circle_map(60, count=5), clearance_m=1.0, frame=FRAME, capacity=roomy)
    assert "254" in str(info.value) and "obstacle-" in str(info.value)
    assert len(map_to_fence(circle_map(60, count=4), clearance_m=1.0, frame=FRAME,
                            capacity=roomy).polygons) == 4


def test_negative_clearance_is_refused() -> None:
    with pytest.raises(MissionError):
        map_to_fence(FIELD, clearance_m=-1.0, frame=FRAME)


def test_fence_items_round_trip() -> None:
    fence = Fence(
        (FencePolygon(((52.0, 5.0), (52.0, 5.001), (52.001, 5.001)), inclusion=False),
         FencePolygon(((51.9, 4.9), (51.9, 5.1), (52.1, 5.1), (52.1, 4.9)), inclusion=True)),
        (FenceCircle((52.0005, 5.0005), 7.5, inclusion=False),),
        FenceReturnPoint(52.0002, 5.0002, 10.0),
    )
    mission = fence.to_mission()
    assert mission.mission_type == MissionType.FENCE and len(mission) == 9
    commands = [i.command for i in mission.items]
    assert commands == [5001] * 4 + [5002] * 3 + [5004, 5000]  # inclusions first
    assert [i.param1 for i in mission.items[:7]] == [4.0] * 4 + [3.0] * 3
    back = Fence.from_mission(mission.canonical())
    assert [p.inclusion for p in back.polygons] == [True, False]
    assert back.circles[0].radius_m == 7.5 and back.return_point is not None


def test_fence_decoding_errors_name_the_item() -> None:
    mission = Fence((FencePolygon(((52.0, 5.0), (52.0, 5.1), (52.1, 5.1)), True),)).to_mission()
    from rover_nfs.mission import Mission
    broken = Mission(mission.items[:2], MissionType.FENCE)
    with pytest.raises(FenceError) as info:
        Fence.from_mission(broken)
    assert info.value.field == "items[0]"


def test_rally_round_trip() -> None:
    rally = Rally((RallyPoint(52.0, 5.0, 15.0), RallyPoint(52.01, 5.01, 20.0)))
    mission = rally.to_mission()
    assert mission.mission_type == MissionType.RALLY
    assert [i.command for i in mission.items] == [Command.NAV_RALLY_POINT] * 2
    assert Rally.from_mission(mission) == rally


def test_circles_of_the_map_are_fence_circles_an_obstacle_one_grown_by_the_clearance() -> None:
    from rover_nfs.maps.model import Circle, Obstacle
    field = Map.create([Obstacle.of_circle("pole", Circle((20.0, 5.0), 3.0))],
                       boundary_circle=Circle((0.0, 0.0), 80.0))
    fence = map_to_fence(field, clearance_m=1.5, frame=FRAME)
    assert fence.polygons == ()
    inclusion, pole = fence.circles
    assert inclusion.inclusion and inclusion.radius_m == 80.0
    assert not pole.inclusion and pole.name == "pole"
    assert pole.radius_m == pytest.approx(3.0 + 1.5 - 0.02)
    x, y = FRAME.to_local(*pole.center)
    assert math.dist((float(x), float(y)), (20.0, 5.0)) < 0.01
    # The planning polygon (circumscribed, grown by the clearance) holds the fence circle
    # with a centimetre to spare: a route planned around it never breaches.
    grown = field.obstacles[0].polygon.buffer(1.5 - 0.01, join_style="mitre")
    assert grown.contains(Polygon(np.column_stack([
        20.0 + pole.radius_m * np.cos(np.linspace(0, 2 * math.pi, 90)),
        5.0 + pole.radius_m * np.sin(np.linspace(0, 2 * math.pi, 90))])))


@pytest.mark.parametrize("clearance_m", [0.5, 1.0, 2.0])
def test_a_route_planned_at_the_clearance_never_enters_the_maps_fence(clearance_m) -> None:
    """``mission --fence`` plans at the clearance and uploads the zones: the route keeps out
    of every one (a zone grown by the full clearance and the rounding margin was entered by
    2 cm along its edges, and a hull covered bays a route drives into)."""
    from shapely.geometry import LineString

    from rover_nfs import plan
    from rover_nfs.examples import load_example
    from rover_nfs.mission.fence_capacity import FenceCapacity
    from rover_nfs.testing import random_endpoints, random_field

    bays = Map.create([[(0, 0), (30, 0), (30, 30), (20, 30), (20, 8), (10, 8), (10, 30),
                        (0, 30)]], boundary=[(-40, -40), (70, -40), (70, 70), (-40, 70)])
    roomy = FenceCapacity(items=10_000, storage_bytes=1 << 20)
    cases = [(load_example("paper"), None), (load_example("field"), None),
             (bays, [((15, 25), (15, -20))])] + [
        (random_field(12, seed=seed), None) for seed in range(3)]
    for field, pairs in cases:
        frame = FRAME if field.origin is None else LocalFrame(field.origin)
        fence = fit_map_fence(field, clearance_m=clearance_m, frame=frame,
                              capacity=roomy).fence
        zones = [back_to_local(p.vertices, frame) for p in fence.polygons if not p.inclusion]
        for start, goal in pairs or random_endpoints(field, 3, seed=1, clearance_m=clearance_m):
            for planner in ("nfs", "exact"):
                route = LineString(plan(field, start, goal, planner=planner,
                                        clearance_m=clearance_m).points)
                entered = [z for z in zones if route.intersection(z).length > 1e-9]
                assert not entered, (field.name, planner, start, goal)
