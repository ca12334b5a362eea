"""The one rule for fence zones as a map (``maps.fence_map.fence_to_map``): exclusions are
obstacles, inclusion zones the boundary (several as ArduPilot combines them), return and rally
points notes; and the route the vehicle source takes (a map's fence, as mission items and
back) keeps every zone's shape."""

from __future__ import annotations

import doctest
import time

import numpy as np
import pytest

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import fence_map
from rover_nfs.maps.fence_map import (
    CircleZone,
    FenceZones,
    PolygonZone,
    fence_to_map,
)
from rover_nfs.maps.model import Circle, Map, Obstacle, make_polygon
from rover_nfs.mission.build import map_to_fence
from rover_nfs.mission.fence import (
    Fence,
    FenceCircle,
    FencePolygon,
    FenceReturnPoint,
    Rally,
    RallyPoint,
)

HOME = GeoOrigin(52.0, 5.0, 12.5)
FRAME = LocalFrame(HOME)


def latlon(x: float, y: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x, y)
    return float(lat), float(lon)


def box(x0: float, y0: float, x1: float, y1: float) -> tuple[tuple[float, float], ...]:
    return tuple(latlon(x, y) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))


def test_doctests() -> None:
    assert doctest.testmod(fence_map).failed == 0


def test_a_maps_fence_as_mission_items_and_back_keeps_every_zone() -> None:
    # The route of the vehicle source: map -> fence -> mission items -> fence -> map.
    field = Map.create(
        [Obstacle("shed", make_polygon([(10, 10), (20, 10), (20, 18), (12, 20)], "shed")),
         Obstacle.of_circle("pole", Circle((-30.0, 25.0), 2.0))],
        boundary=[(-80, -60), (80, -60), (80, 60), (-80, 60)], origin=HOME)
    fence = map_to_fence(field, clearance_m=1.5, frame=FRAME)
    decoded = Fence.from_mission(fence.to_mission())
    m = fence_to_map(decoded, origin=HOME, origin_source="the vehicle's home")
    assert m.origin == HOME and m.origin_source == "the vehicle's home"
    assert m.boundary is not None and m.boundary_circle is None
    (inclusion,) = [p for p in decoded.polygons if p.inclusion]
    exclusion = [p for p in decoded.polygons if not p.inclusion]
    assert len(exclusion) == 1 and len(decoded.circles) == 1

    def degrees(polygon) -> list[tuple[float, float]]:
        return [latlon(x, y) for x, y in list(polygon.exterior.coords)[:-1]]

    def same_ring(got: list[tuple[float, float]], want: tuple[tuple[float, float], ...]) -> None:
        assert len(got) == len(want)
        k = min(range(len(got)), key=lambda i: abs(got[i][0] - want[0][0])
                + abs(got[i][1] - want[0][1]))
        turned = got[k:] + got[:k]  # the model starts a ring where it likes
        if abs(turned[1][0] - want[1][0]) + abs(turned[1][1] - want[1][1]) > 1e-6:
            turned = [turned[0], *reversed(turned[1:])]  # and turns it counter-clockwise
        for (lat, lon), (lat0, lon0) in zip(turned, want, strict=True):
            assert (lat, lon) == pytest.approx((lat0, lon0), abs=1e-9)

    same_ring(degrees(m.boundary), inclusion.vertices)
    shed, pole = m.obstacles
    assert shed.id == "exclusion-polygon-1" and shed.circle is None  # items carry no names
    same_ring(degrees(shed.polygon), exclusion[0].vertices)
    assert pole.id == "exclusion-circle-1" and pole.circle is not None
    assert pole.circle.radius_m == decoded.circles[0].radius_m
    assert latlon(*pole.circle.center) == pytest.approx(decoded.circles[0].center, abs=1e-9)


def test_names_and_return_and_rally_points() -> None:
    fence = Fence((FencePolygon(box(-50, -50, 50, 50), inclusion=True),
                   FencePolygon(box(0, 0, 5, 5), inclusion=False, name="shed")),
                  (FenceCircle(latlon(20, 20), 3.0, inclusion=False, name="pole"),),
                  FenceReturnPoint(*latlon(1, 1)))
    rally = Rally((RallyPoint(*latlon(-10, 0)), RallyPoint(*latlon(10, 0))))
    m = fence_to_map(fence, rally=rally)
    assert [o.id for o in m.obstacles] == ["shed", "pole"]
    lat, lon = latlon(-10, 0)
    assert m.notes[0].startswith("the fence's return point (lat 52.0000090")
    assert m.notes[1] == f"rally point 1 (lat {lat:.7f}, lon {lon:.7f}) is no obstacle"
    assert len(m.notes) == 3
    # The origin: the centre of the zones' bounding box.
    assert m.origin is not None
    assert (m.origin.lat_deg, m.origin.lon_deg) == pytest.approx(latlon(0, 0), abs=1e-8)


def test_one_inclusion_circle_stays_the_boundary_circle() -> None:
    m = fence_to_map(FenceZones(circles=(CircleZone(latlon(0, 0), 40.0, inclusion=True),)),
                     origin=HOME)
    assert m.boundary_circle is not None and m.boundary_circle.radius_m == 40.0
    assert m.boundary is not None and m.boundary.area < 40.0 ** 2 * 3.1416


def test_inclusion_union_joins_the_zones_and_its_gaps_are_obstacles() -> None:
    # A frame of four bars: their union is a ring, whose hole no zone covers.
    bars = (box(-50, -50, 50, -40), box(40, -50, 50, 50), box(-50, 40, 50, 50),
            box(-50, -50, -40, 50))
    fence = FenceZones(tuple(PolygonZone(b, inclusion=True) for b in bars))
    m = fence_to_map(fence, origin=HOME, inclusion_union=True)
    assert m.boundary is not None
    assert m.boundary.area == pytest.approx(100 * 100, rel=1e-6)
    (gap,) = m.obstacles
    assert gap.id == "inclusion-gap-1" and gap.polygon.area == pytest.approx(80 * 80, rel=1e-6)
    assert "union of the 4 inclusion zones" in m.notes[0] and "INCLUSION_UNION" in m.notes[0]
    # By default (intersection) the same bars have no ground in common.
    with pytest.raises(MapError, match="have no ground in common"):
        fence_to_map(fence, origin=HOME)


def test_a_union_in_pieces_is_an_error_naming_the_zones() -> None:
    fence = FenceZones((PolygonZone(box(0, 0, 10, 10), True), PolygonZone(box(20, 0, 30, 10),
                                                                           True)))
    with pytest.raises(MapError) as caught:
        fence_to_map(fence, origin=HOME, inclusion_union=True)
    assert caught.value.field == "polygons[0]"
    assert "union of the 2 inclusion zones (polygons[0], polygons[1]) is in 2 pieces" in str(
        caught.value)


def test_no_zones() -> None:
    with pytest.raises(MapError, match="the fence has no zones"):
        fence_to_map(Fence())
    empty = fence_to_map(Fence(), origin=HOME)
    assert empty.obstacles == () and empty.boundary is None and empty.origin == HOME


def test_a_bad_zone_is_named_by_the_source() -> None:
    bow_tie = (latlon(0, 0), latlon(10, 10), latlon(10, 0), latlon(0, 10))
    with pytest.raises(MapError) as caught:
        fence_to_map(FenceZones((PolygonZone(box(0, 0, 1, 1), False),
                                 PolygonZone(bow_tie, False))), origin=HOME)
    assert caught.value.field == "polygons[1]"
    lat, lon = latlon(5, 5)  # where the two edges cross
    assert f"self-intersection at lat {lat:.7f}, lon {lon:.7f}" in caught.value.reason


def test_thousands_of_zones_take_one_pass() -> None:
    corners = [(x + dx, y + dy) for x in range(-500, 500, 10) for y in range(-100, 100, 10)
               for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))]
    lats, lons = FRAME.to_latlon(np.array([c[0] for c in corners], dtype=float),
                                 np.array([c[1] for c in corners], dtype=float))
    points = list(zip(lats.tolist(), lons.tolist(), strict=True))
    zones = tuple(PolygonZone(tuple(points[i:i + 4]), False) for i in range(0, len(points), 4))
    started = time.perf_counter()
    m = fence_to_map(FenceZones(zones), origin=HOME)
    elapsed_s = time.perf_counter() - started
    assert len(m.obstacles) == 2000
    assert m.obstacles[0].polygon.area == pytest.approx(1.0, rel=1e-6)
    assert elapsed_s < 1.0, elapsed_s  # 0.01 s of CPU here; zone by zone, 0.37 s


def test_a_name_given_twice_is_told_apart() -> None:
    fence = FenceZones((PolygonZone(box(0, 0, 5, 5), False, "pole"),),
                       (CircleZone(latlon(20, 20), 1.0, False, "pole"),
                        CircleZone(latlon(30, 20), 1.0, False, "pole")))
    m = fence_to_map(fence, origin=HOME)
    assert [o.id for o in m.obstacles] == ["pole", "pole (2)", "pole (3)"]
    assert m.notes == ("3 zones are named 'pole': read as 'pole', 'pole (2)', ...",)


def test_a_circle_far_out_is_named() -> None:
    fence = FenceZones(circles=(CircleZone(latlon(0, 0), 1.0, False),
                                CircleZone((53.0, 5.0), 1.0, False)))
    with pytest.raises(MapError) as caught:
        fence_to_map(fence, origin=HOME)
    assert caught.value.field == "circles[1]" and "km from the map origin" in caught.value.reason
