"""Fences that fit the vehicle: the bytes and items a fence needs of ArduPilot's fence storage
(against hand-computed fences), the capacity a vehicle's parameters give, and the simplifier,
step by step: each zone still holds its obstacle, and a route planned on the map enters none."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import LineString, Point, Polygon

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.mission import (
    Fence,
    FenceCapacity,
    FenceCircle,
    FenceError,
    FencePolygon,
    FenceReturnPoint,
    fit_map_fence,
    map_to_fence,
)
from rover_nfs.mission.fence_capacity import (
    ardupilot_space_required,
    fence_item_count,
    fence_storage_bytes,
)
from rover_nfs.mission.fence_fit import FittedFence, back_to_local
from rover_nfs.planning import plan

ORIGIN = GeoOrigin(52.0, 5.0, 0.0)
FRAME = LocalFrame(ORIGIN)
CLEARANCE_M = 2.0
TOLERANCE_M = CLEARANCE_M / 2  # map_to_fence's default: half the clearance


def ngon(cx: float, cy: float, r: float, n: int) -> list[tuple[float, float]]:
    return [(cx + r * math.cos(2 * math.pi * k / n), cy + r * math.sin(2 * math.pi * k / n))
            for k in range(n)]


def orchard() -> Map:
    """Four trees drawn as 10-gons, a 30-vertex oval pond, a 36-vertex round boundary."""
    trees = [Obstacle(f"tree-{i}", Polygon(ngon(20 + 15 * i, 30, 1.0, 10))) for i in range(4)]
    oval = [(50 + 15 * math.cos(2 * math.pi * k / 30), 70 + 5 * math.sin(2 * math.pi * k / 30))
            for k in range(30)]
    pond = Obstacle("pond", Polygon(oval))
    return Map.create(boundary=ngon(50, 50, 48, 36), obstacles=[*trees, pond],
                      start=(10, 50), goal=(90, 50), origin=ORIGIN)


def square(lat: float, lon: float, side_deg: float = 1e-4) -> tuple[tuple[float, float], ...]:
    return ((lat, lon), (lat, lon + side_deg), (lat + side_deg, lon + side_deg),
            (lat + side_deg, lon))


def test_bytes_and_items_as_ardupilot_counts_them() -> None:
    # 4 header + (1 type + 1 count + 4 * 8) + (1 + 12) + (1 + 8) = 60, and the end marker.
    fence = Fence((FencePolygon(square(52.0, 5.0), inclusion=True),),
                  (FenceCircle((52.0, 5.0), 5.0, inclusion=False),),
                  FenceReturnPoint(52.0, 5.0))
    assert ardupilot_space_required(fence) == 60
    assert fence_storage_bytes(fence) == 61
    assert fence_item_count(fence) == 6 == len(fence.to_mission())
    # Two triangles and two circles: 4 + 2 * (2 + 24) + 2 * 13 = 82.
    triangles = tuple(FencePolygon(square(52.0 + k * 1e-3, 5.0)[:3], inclusion=False)
                      for k in range(2))
    circles = tuple(FenceCircle((52.0, 5.0 + k * 1e-3), 3.0, inclusion=False) for k in range(2))
    assert ardupilot_space_required(Fence(triangles, circles)) == 82
    assert ardupilot_space_required(Fence()) == 4


def polygons_of(sizes: list[int]) -> Fence:
    return Fence(tuple(
        FencePolygon(tuple((52.0 + 1e-3 * k + 1e-5 * math.sin(2 * math.pi * i / n),
                            5.0 + 1e-5 * math.cos(2 * math.pi * i / n)) for i in range(n)),
                     inclusion=False) for k, n in enumerate(sizes)))


def test_ardupilot_default_capacity_84_items_in_672_bytes() -> None:
    default = FenceCapacity.ardupilot_default()
    assert (default.items, default.storage_bytes) == (84, 672)
    # 84 items pass the count (85 would get NO_SPACE), but as polygons need more bytes.
    eighty_four = polygons_of([21] * 4)
    assert fence_item_count(eighty_four) == 84 <= default.items
    assert fence_storage_bytes(eighty_four) == 4 + 4 * (2 + 168) + 1 == 685
    assert not default.fits(eighty_four)
    assert fence_item_count(polygons_of([17] * 5)) == 85 > default.items
    # The largest fence it holds: ArduPilot's count 671, one byte left for the end marker.
    largest = Fence(polygons_of([27, 27, 27]).polygons, (FenceCircle((52.1, 5.0), 5.0, False),))
    assert (ardupilot_space_required(largest), fence_storage_bytes(largest)) == (671, 672)
    assert default.fits(largest)
    one_more = Fence(polygons_of([16, 16, 16, 16, 15]).polygons,
                     tuple(FenceCircle((52.1, 5.0 + k * 1e-3), 5.0, False) for k in range(2)))
    assert ardupilot_space_required(one_more) == 672 and not default.fits(one_more)


def test_capacity_from_the_vehicles_parameters() -> None:
    assert FenceCapacity.from_params({}) == FenceCapacity.ardupilot_default()
    assert FenceCapacity.from_params({"BRD_SD_FENCE": None}) == FenceCapacity.ardupilot_default()
    assert FenceCapacity.from_params({"BRD_SD_FENCE": 0.0}) == FenceCapacity.ardupilot_default()
    one = FenceCapacity.from_params({"BRD_SD_FENCE": 1.0})
    assert (one.items, one.storage_bytes) == (128, 1024)
    assert one.fits(polygons_of([21] * 4))  # the 84 items above fit 1 kB of SD card
    most = FenceCapacity.from_params({"BRD_SD_FENCE": 64.0})
    assert (most.items, most.storage_bytes) == (8191, 65535)  # attach_file's 16-bit size
    assert one.describe() == "1024 bytes, 128 items (BRD_SD_FENCE 1 kB on the SD card)"


def local_zones(fence: Fence) -> tuple[dict[str, Polygon], Polygon | None]:
    """The exclusion zones by name and the inclusion zone as the vehicle holds them, in local
    metres (circles as their circumscribed 64-gons, which contain them)."""
    exclusions: dict[str, Polygon] = {}
    inclusion = None
    for polygon in fence.polygons:
        shape = back_to_local(polygon.vertices, FRAME)
        if polygon.inclusion:
            inclusion = shape
        else:
            exclusions[str(polygon.name)] = shape
    for circle in fence.circles:
        x, y = (float(v) for v in FRAME.to_local(*circle.center))
        grown = circle.radius_m / math.cos(math.pi / 64)
        exclusions[str(circle.name)] = Point(x, y).buffer(grown, quad_segs=16)
    return exclusions, inclusion


def assert_route_enters_no_zone(map_: Map, fitted: FittedFence) -> None:
    exclusions, inclusion = local_zones(fitted.fence)
    for planner in ("exact", "nfs"):
        route = LineString(plan(map_, planner=planner, clearance_m=CLEARANCE_M).points)
        for zone in exclusions.values():
            assert not route.intersects(zone.buffer(-1e-6)), planner
        assert inclusion is not None and inclusion.buffer(1e-6).contains(route), planner


def assert_zones_hold_the_obstacles(map_: Map, fitted: FittedFence) -> None:
    """Every zone holds its obstacle; a redrawn one lies within the obstacle grown by the
    clearance (1 cm for the circumscribed polygon of a circle)."""
    exclusions, inclusion = local_zones(fitted.fence)
    redrawn = {c.label for c in fitted.changes}
    for obstacle in map_.obstacles:
        zone = exclusions[obstacle.id]
        assert zone.contains(obstacle.polygon), obstacle.id
        if f"exclusion zone {obstacle.id!r}" in redrawn:
            assert zone.within(obstacle.polygon.buffer(CLEARANCE_M + 0.01, quad_segs=32))
    assert inclusion is not None and map_.boundary is not None
    assert map_.boundary.buffer(0.01).contains(inclusion)


def test_a_fence_that_fits_is_drawn_as_it_is() -> None:
    map_ = orchard()
    roomy = FenceCapacity.from_params({"BRD_SD_FENCE": 1.0})
    fitted = fit_map_fence(map_, clearance_m=CLEARANCE_M, frame=FRAME, capacity=roomy)
    assert fitted.changes == () and fitted.notes == []
    assert fitted.fence == map_to_fence(map_, clearance_m=CLEARANCE_M, frame=FRAME,
                                        capacity=roomy)
    assert (fitted.drawn_bytes, fitted.drawn_items) == (865, 106)
    assert not FenceCapacity.ardupilot_default().fits(fitted.fence)


def test_step_1_nearly_round_obstacles_become_circles() -> None:
    map_ = orchard()
    fitted = fit_map_fence(map_, clearance_m=CLEARANCE_M, frame=FRAME,
                           capacity=FenceCapacity.of_storage(600, "a 600-byte board"))
    assert [c.text() for c in fitted.changes] == [
        f"exclusion zone 'tree-{i}': 10 vertices → a circle" for i in range(4)]
    assert fitted.notes[0] == (
        "the fence was simplified to fit the vehicle's 600 bytes, 75 items (a 600-byte board): "
        "it needs 589 bytes and 70 items (865 bytes and 106 items as first drawn); each zone "
        "still holds its obstacle and stays within the clearance of the route")
    circles = {c.name: c for c in fitted.fence.circles}
    for tree in map_.obstacles[:4]:
        circle = circles[tree.id]
        x, y = (float(v) for v in FRAME.to_local(*circle.center))
        corners = list(tree.polygon.exterior.coords)
        farthest = max(math.dist((x, y), c) for c in corners)
        # It holds the tree, keeping at least clearance - tolerance from it ...
        assert circle.radius_m >= farthest + CLEARANCE_M - TOLERANCE_M
        # ... and lies within the tree grown by the clearance, which the route keeps out of.
        edge = tree.polygon.exterior.distance(Point(x, y))
        assert circle.radius_m <= edge + CLEARANCE_M
    assert_zones_hold_the_obstacles(map_, fitted)
    assert_route_enters_no_zone(map_, fitted)


def test_step_2_exclusion_polygons_lose_vertices() -> None:
    map_ = orchard()
    drawn = map_to_fence(map_, clearance_m=CLEARANCE_M, frame=FRAME,
                         capacity=FenceCapacity.from_params({"BRD_SD_FENCE": 1}))
    pond_drawn = next(p for p in drawn.polygons if p.name == "pond")
    fitted = fit_map_fence(map_, clearance_m=CLEARANCE_M, frame=FRAME,
                           capacity=FenceCapacity.of_storage(500, "a 500-byte board"))
    assert_zones_hold_the_obstacles(map_, fitted)
    texts = [c.text() for c in fitted.changes]
    assert len(texts) == 5 and texts[-1] == (
        f"exclusion zone 'pond': {len(pond_drawn.vertices)} vertices → 8 vertices")
    pond = next(p for p in fitted.fence.polygons if p.name == "pond")
    assert len(pond.vertices) < len(pond_drawn.vertices)
    held = back_to_local(pond.vertices, FRAME)
    obstacle = map_.obstacles[4].polygon
    assert held.contains(obstacle)
    assert held.contains(obstacle.buffer(CLEARANCE_M - TOLERANCE_M))  # tolerance given up, no more
    assert held.within(obstacle.buffer(CLEARANCE_M, quad_segs=32))
    assert_route_enters_no_zone(map_, fitted)


def test_step_3_the_boundary_loses_vertices_but_never_lets_the_rover_out() -> None:
    map_ = orchard()
    fitted = fit_map_fence(map_, clearance_m=CLEARANCE_M, frame=FRAME,
                           capacity=FenceCapacity.of_storage(400, "a 400-byte board"))
    assert fitted.changes[-1].label == "the boundary"
    assert fitted.changes[-1].before == 36 > fitted.changes[-1].after
    _, inclusion = local_zones(fitted.fence)
    assert map_.boundary is not None and inclusion is not None
    assert map_.boundary.buffer(0.01).contains(inclusion)  # inside the map's (rounding: 1 cm)
    assert inclusion.contains(map_.boundary.buffer(-CLEARANCE_M, join_style="mitre"))
    assert FenceCapacity.of_storage(400, "").fits(fitted.fence)
    assert_zones_hold_the_obstacles(map_, fitted)
    assert_route_enters_no_zone(map_, fitted)


def test_a_fence_that_cannot_fit_names_what_it_needs_and_the_fixes() -> None:
    with pytest.raises(FenceError) as caught:
        map_to_fence(orchard(), clearance_m=CLEARANCE_M, frame=FRAME,
                     capacity=FenceCapacity.of_storage(160, "a small board"),
                     without_fence="leave out --fence")
    text = str(caught.value)
    assert text.startswith("fence: the fence does not fit the vehicle: it needs ")
    assert "even simplified within the clearance's slack (865 bytes and 106 items as drawn)" in text
    assert "the vehicle holds 160 bytes, 20 items (a small board)" in text
    assert "largest zones: the boundary " in text and "exclusion zone 'pond'" in text
    assert "set BRD_SD_FENCE" in text and text.endswith("or leave out --fence (got 269)")
    assert caught.value.field == "fence"


def test_no_slack_without_clearance_is_said_so() -> None:
    with pytest.raises(FenceError, match="cannot be simplified within the clearance"):
        map_to_fence(orchard(), clearance_m=0.0, frame=FRAME)
