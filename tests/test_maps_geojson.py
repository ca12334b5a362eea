"""The GeoJSON map format: roles, [lon, lat] order, origins, bad input, LocalFrame round trips."""

from __future__ import annotations

import copy
import doctest
import json
import math
from pathlib import Path
from typing import Any

import pytest
import shapely

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import geojson
from rover_nfs.maps.geojson import bounding_box_centre, dump_geojson, parse_geojson
from rover_nfs.maps.model import Map

DATA = Path(__file__).parent / "data" / "maps"
ORIGIN = GeoOrigin(52.0, 5.0, 10.0)
FRAME = LocalFrame(ORIGIN)


def lonlat(x_east_m: float, y_north_m: float) -> list[float]:
    lat, lon = FRAME.to_latlon(x_east_m, y_north_m)
    return [float(lon), float(lat)]


def ring(*points: tuple[float, float]) -> list[list[float]]:
    return [lonlat(x, y) for x, y in points]


SQUARE = ring((0, 0), (10, 0), (10, 10), (0, 10))


def feature(role: str | None, geometry_type: str, coordinates: object, **props: object
            ) -> dict[str, Any]:
    properties: dict[str, object] = dict(props)
    if role is not None:
        properties["role"] = role
    return {"type": "Feature", "properties": properties,
            "geometry": {"type": geometry_type, "coordinates": coordinates}}


def origin_feature() -> dict[str, Any]:
    return feature("origin", "Point", [ORIGIN.lon_deg, ORIGIN.lat_deg, ORIGIN.alt_m])


def collection(*features: dict[str, Any]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": list(features)}


def bad(data: object, **kwargs: Any) -> MapError:
    with pytest.raises(MapError) as info:
        parse_geojson(data, source="field.geojson", **kwargs)
    assert info.value.source == "field.geojson"
    return info.value


def test_doctests() -> None:
    assert doctest.testmod(geojson).failed == 0


def test_sample_file() -> None:
    data = json.loads((DATA / "field.geojson").read_text(encoding="utf-8"))
    m = parse_geojson(data)
    assert m.name == "north paddock"
    assert [o.id for o in m.obstacles] == ["pond", "hedges-1", "hedges-2"]
    assert m.boundary is not None and m.start is not None and m.goal is not None
    assert m.boundary.contains(shapely.Point(m.start))
    # No origin feature: the origin is the centre of the boundary's bounding box.
    assert m.origin is not None
    assert (m.origin.lat_deg, m.origin.lon_deg, m.origin.alt_m) == pytest.approx(
        (-35.36325, 149.16525, 0.0), abs=1e-12)
    assert m.boundary.centroid.distance(shapely.Point(0, 0)) < 0.1


def test_coordinates_are_lon_lat() -> None:
    lon, lat = lonlat(0.0, 100.0)
    m = parse_geojson(collection(origin_feature(), feature("goal", "Point", [lon, lat])))
    assert m.goal == pytest.approx((0.0, 100.0), abs=1e-6)


def test_origin_feature_sets_the_origin_with_altitude() -> None:
    m = parse_geojson(collection(feature("obstacle", "Polygon", [SQUARE]), origin_feature()))
    assert m.origin == ORIGIN
    assert m.origin_source == "the origin point, features[1]"
    assert m.obstacles[0].polygon.bounds == pytest.approx((0, 0, 10, 10), abs=1e-6)


def test_origin_argument_overrides_the_origin_feature() -> None:
    other = GeoOrigin(ORIGIN.lat_deg, ORIGIN.lon_deg + 0.001)
    m = parse_geojson(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE])),
                      origin=other)
    assert m.origin == other and m.origin_source == "given by the caller"
    assert m.obstacles[0].polygon.bounds[0] < -60.0  # 0.001° of longitude east of our corner


def test_default_origin_is_the_boundary_bounding_box_centre() -> None:
    boundary = ring((-100, -50), (300, -50), (300, 150), (-100, 150))
    m = parse_geojson(collection(feature("boundary", "Polygon", [boundary]),
                                 feature("obstacle", "Polygon", [ring((500, 0), (501, 0),
                                                                      (501, 1))])))
    assert m.boundary is not None
    min_x, min_y, max_x, max_y = m.boundary.bounds
    assert (min_x + max_x) / 2 == pytest.approx(0.0, abs=0.01)
    assert (min_y + max_y) / 2 == pytest.approx(0.0, abs=0.01)
    assert m.origin is not None and m.origin.alt_m == 0.0
    assert m.origin_source == "the centre of the boundary's bounding box, at altitude 0"


def test_default_origin_without_boundary_uses_all_obstacles() -> None:
    m = parse_geojson(collection(feature("obstacle", "Polygon", [ring((0, 0), (10, 0), (10, 10))]),
                                 feature("obstacle", "Polygon", [ring((90, 90), (100, 90),
                                                                      (100, 100))])))
    union = shapely.union_all([o.polygon for o in m.obstacles])
    min_x, min_y, max_x, max_y = union.bounds
    assert ((min_x + max_x) / 2, (min_y + max_y) / 2) == pytest.approx((0.0, 0.0), abs=0.01)
    assert m.origin_source == "the centre of the obstacles' bounding box, at altitude 0"


def test_default_origin_of_points_alone_and_the_points_sources() -> None:
    m = parse_geojson(collection(feature("goal", "Point", lonlat(100, 0)),
                                 feature("start", "Point", lonlat(0, 0))))
    assert m.origin_source == "the centre of the start and goal points' bounding box, at " \
                              "altitude 0"
    assert m.start == pytest.approx((-50.0, 0.0), abs=0.01)
    assert m.start_source == "the start point, features[1]"
    assert m.goal_source == "the goal point, features[0]"


def test_bounding_box_centre_across_the_antimeridian() -> None:
    lat, lon = bounding_box_centre([(-16.0, 179.999), (-16.001, -179.999)])
    assert lat == pytest.approx(-16.0005)
    assert abs(lon) == pytest.approx(180.0)
    assert bounding_box_centre([(0.0, 10.0), (2.0, 20.0)]) == (1.0, 15.0)


def test_field_on_the_antimeridian_stays_small() -> None:
    corners = [[179.9995, -16.0], [-179.9995, -16.0], [-179.9995, -15.999], [179.9995, -15.999]]
    m = parse_geojson(collection(feature("boundary", "Polygon", [corners])))
    assert m.boundary is not None and m.boundary.area < 200 * 200


def test_ids_from_properties_feature_id_and_default() -> None:
    m = parse_geojson(collection(
        origin_feature(),
        feature("obstacle", "Polygon", [SQUARE], id="tree"),
        {**feature("obstacle", "Polygon", [ring((20, 0), (30, 0), (30, 10))]), "id": "rock"},
        {**feature("obstacle", "Polygon", [ring((40, 0), (50, 0), (50, 10))]), "id": 17},
        feature("obstacle", "Polygon", [ring((60, 0), (70, 0), (70, 10))]),
    ))
    assert [o.id for o in m.obstacles] == ["tree", "rock", "17", "obstacle-4"]


def test_multipolygon_gives_one_obstacle_per_part() -> None:
    parts = [[SQUARE], [ring((20, 0), (30, 0), (30, 10))], [ring((40, 0), (50, 0), (50, 10))]]
    m = parse_geojson(collection(origin_feature(),
                                 feature("obstacle", "MultiPolygon", parts, id="rocks"),
                                 feature("obstacle", "MultiPolygon", parts[:1])))
    assert [o.id for o in m.obstacles] == ["rocks-1", "rocks-2", "rocks-3", "obstacle-2-1"]


def test_closed_and_open_rings_give_the_same_polygon() -> None:
    closed = parse_geojson(collection(origin_feature(),
                                      feature("obstacle", "Polygon", [[*SQUARE, SQUARE[0]]])))
    open_ = parse_geojson(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE])))
    assert closed == open_


def test_vertex_altitude_is_ignored() -> None:
    with_alt = [[lon, lat, 123.0] for lon, lat in SQUARE]
    a = parse_geojson(collection(origin_feature(), feature("obstacle", "Polygon", [with_alt])))
    b = parse_geojson(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE])))
    assert a == b


def test_foreign_members_and_extra_properties_are_allowed() -> None:
    data = collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE], fill="#f00"))
    data["bbox"] = [4, 51, 6, 53]
    data["features"][1]["title"] = "a shed"
    assert len(parse_geojson(data).obstacles) == 1


def sample_map() -> Map:
    return Map.create(
        [[(0, 0), (2, 0), (2, 1), (0, 1)], [(30.5, 10.25), (41.0, 12.0), (35.0, 25.0)]],
        boundary=[(-120, -80), (150, -80), (150, 90), (-120, 90)],
        start=(-100.123, -50.5),
        goal=(140.0, 80.25),
        origin=ORIGIN,
        name="test field",
    )


def assert_same_within_1_mm(a: Map, b: Map) -> None:
    assert a.origin == b.origin
    assert [o.id for o in a.obstacles] == [o.id for o in b.obstacles]
    for pa, pb in zip(a.obstacles, b.obstacles, strict=True):
        assert pa.polygon.equals_exact(pb.polygon, 1e-3)
    assert a.boundary is not None and b.boundary is not None
    assert a.boundary.equals_exact(b.boundary, 1e-3)
    assert a.start is not None and b.start is not None and a.goal is not None and b.goal is not None
    assert shapely.Point(a.start).distance(shapely.Point(b.start)) < 1e-3
    assert shapely.Point(a.goal).distance(shapely.Point(b.goal)) < 1e-3


def test_round_trip_through_latitude_longitude_is_within_1_mm() -> None:
    m = sample_map()
    text = json.dumps(dump_geojson(m), allow_nan=False)
    again = parse_geojson(json.loads(text))
    assert_same_within_1_mm(m, again)
    assert again.name == "test field"


def test_round_trip_far_from_the_origin_is_within_1_mm() -> None:
    far = Map.create([[(20_000, 30_000), (20_010, 30_000), (20_010, 30_010)]],
                     boundary=[(19_000, 29_000), (21_000, 29_000), (21_000, 31_000),
                               (19_000, 31_000)],
                     start=(19_500, 29_500), goal=(20_500, 30_500),
                     origin=GeoOrigin(-33.9, 18.4, 1200.0))
    assert_same_within_1_mm(far, parse_geojson(dump_geojson(far)))


def test_dump_follows_rfc_7946() -> None:
    data = dump_geojson(sample_map())
    assert data["type"] == "FeatureCollection"
    roles = [f["properties"]["role"] for f in data["features"]]
    assert roles == ["origin", "boundary", "obstacle", "obstacle", "start", "goal"]
    for f in data["features"]:
        if f["geometry"]["type"] == "Polygon":
            exterior = f["geometry"]["coordinates"][0]
            assert exterior[0] == exterior[-1]  # closed
            assert shapely.LinearRing(exterior).is_ccw  # right-hand rule
    assert data["features"][2]["properties"]["id"] == "obstacle-1"


def test_dump_without_origin_is_an_error() -> None:
    with pytest.raises(MapError) as info:
        dump_geojson(Map.create([[(0, 0), (1, 0), (1, 1)]]))
    assert info.value.field == "origin"


# --- bad input: one test per case ----------------------------------------------------------


def test_not_a_feature_collection() -> None:
    err = bad({"type": "Feature", "geometry": None, "features": []})
    assert err.field == "type" and err.value == "Feature"


def test_features_missing() -> None:
    err = bad({"type": "FeatureCollection"})
    assert "'features'" in err.reason


def test_features_not_a_list() -> None:
    err = bad({"type": "FeatureCollection", "features": {}})
    assert err.field == "features"


def test_no_features() -> None:
    err = bad(collection())
    assert err.field == "features"


def test_feature_not_an_object() -> None:
    err = bad(collection(origin_feature(), "obstacle"))  # type: ignore[arg-type]
    assert err.field == "features[1]"


def test_feature_without_geometry() -> None:
    err = bad(collection({"type": "Feature", "properties": {"role": "obstacle"},
                          "geometry": None}))
    assert err.field == "features[0].geometry"


def test_a_polygon_without_role_is_read_by_the_role_rule() -> None:
    # The one polygon contains all (no) others: the boundary, and the notes say so.
    m = parse_geojson(collection(origin_feature(), feature(None, "Polygon", [SQUARE])))
    assert m.boundary is not None and m.obstacles == ()
    assert m.notes == ("1 of 2 features without a role: features[1] (the polygon containing "
                       "all others) is the boundary",)


def test_unknown_role() -> None:
    err = bad(collection(origin_feature(), feature("wall", "Polygon", [SQUARE])))
    assert err.field == "features[1].properties.role" and err.value == "wall"


def test_point_role_on_a_polygon() -> None:
    err = bad(collection(origin_feature(), feature("start", "Polygon", [SQUARE])))
    assert err.value == "start"


def test_polygon_role_on_a_point() -> None:
    err = bad(collection(origin_feature(), feature("obstacle", "Point", lonlat(1, 1))))
    assert err.field == "features[1].properties.role"
    assert "'start'" in err.reason and "'goal'" in err.reason and "'origin'" in err.reason


def test_unsupported_geometry_type() -> None:
    err = bad(collection(origin_feature(), feature("obstacle", "LineString", SQUARE)))
    assert err.field == "features[1].geometry.type" and err.value == "LineString"


def test_polygon_with_a_hole() -> None:
    hole = ring((2, 2), (4, 2), (4, 4))
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE, hole])))
    assert err.field == "features[1].geometry.coordinates"
    assert "holes are not supported" in err.reason


def test_multipolygon_part_with_a_hole() -> None:
    hole = ring((2, 2), (4, 2), (4, 4))
    err = bad(collection(origin_feature(),
                         feature("obstacle", "MultiPolygon", [[SQUARE], [SQUARE, hole]])))
    assert err.field == "features[1].geometry.coordinates[1]"


def test_two_boundaries() -> None:
    err = bad(collection(feature("boundary", "Polygon", [SQUARE]),
                         feature("boundary", "Polygon", [SQUARE])))
    assert err.field == "features[1].properties.role"
    assert "features[0].geometry.coordinates[0]" in err.reason


def test_multipolygon_boundary() -> None:
    err = bad(collection(feature("boundary", "MultiPolygon", [[SQUARE]])))
    assert err.field == "features[0].geometry.type"


def test_two_starts() -> None:
    err = bad(collection(origin_feature(), feature("start", "Point", lonlat(0, 0)),
                         feature("start", "Point", lonlat(1, 0))))
    assert err.field == "features[2].properties.role" and "features[1]" in err.reason


def test_latitude_out_of_range() -> None:
    err = bad(collection(feature("obstacle", "Polygon", [[[5, 52], [5.1, 95], [5.1, 52.1]]])))
    assert err.field == "features[0].geometry.coordinates[0][1][1]" and err.value == 95
    assert "[lon, lat]" in err.reason
    # 95 would be a longitude and 5.1 a latitude: the message names the swap as a possibility.
    assert "[5.1, 95] of the obstacle 'obstacle-1' looks written [lat, lon]" in err.reason


def test_latitude_out_of_range_that_no_swap_mends_names_no_swap() -> None:
    err = bad(collection(feature("goal", "Point", [120.0, 95.0])))
    assert err.field == "features[0].geometry.coordinates[1]"
    assert err.reason == "latitude must be within [-90, 90] degrees (positions are [lon, lat])"


def test_point_written_lat_lon_outside_the_latitude_range() -> None:
    # Canberra written [lat, lon]: its "latitude" 149.17 is impossible.
    err = bad(collection(feature("start", "Point", [-35.3632, 149.1652])))
    assert err.field == "features[0].geometry.coordinates[1]" and err.value == 149.1652
    assert err.reason == (
        "latitude must be within [-90, 90] degrees (positions are [lon, lat]): the position "
        "[-35.3632, 149.1652] of the start point looks written [lat, lon], but GeoJSON is "
        "[lon, lat] (RFC 7946 §3.1.1): swap the two values")


def test_longitude_out_of_range() -> None:
    err = bad(collection(feature("goal", "Point", [185.0, 52.0])))
    assert err.field == "features[0].geometry.coordinates[0]" and err.value == 185.0


def test_nan_coordinate() -> None:
    text = json.dumps(collection(feature("goal", "Point", [5.0, 52.0]))).replace("52.0", "NaN")
    err = bad(json.loads(text))
    assert err.field == "features[0].geometry.coordinates[1]" and "finite" in err.reason


def test_infinite_coordinate() -> None:
    text = json.dumps(collection(feature("goal", "Point", [5.0, 52.0]))).replace("5.0", "Infinity")
    err = bad(json.loads(text))
    assert err.field == "features[0].geometry.coordinates[0]"


def test_string_coordinate() -> None:
    err = bad(collection(feature("goal", "Point", ["5.0", 52.0])))
    assert err.field == "features[0].geometry.coordinates[0]" and "string" in err.reason


def test_boolean_coordinate() -> None:
    err = bad(collection(feature("goal", "Point", [5.0, False])))
    assert err.field == "features[0].geometry.coordinates[1]" and "boolean" in err.reason


def test_position_with_too_many_numbers() -> None:
    err = bad(collection(feature("goal", "Point", [5.0, 52.0, 1.0, 2.0])))
    assert err.field == "features[0].geometry.coordinates"


def test_polygon_with_fewer_than_three_points() -> None:
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE[:2]])))
    assert err.field == "features[1].geometry.coordinates[0]" and "3" in err.reason


def test_self_intersecting_polygon() -> None:
    bowtie = ring((0, 0), (10, 10), (10, 0), (0, 10))
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [bowtie])))
    assert err.field == "features[1].geometry.coordinates[0]" and "not simple" in err.reason


def test_zero_area_polygon() -> None:
    line = [[5.0, 52.0], [5.001, 52.0], [5.002, 52.0]]
    err = bad(collection(feature("obstacle", "Polygon", [line])))
    assert err.field == "features[0].geometry.coordinates[0]" and "zero area" in err.reason


def test_duplicate_ids() -> None:
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE], id="x"),
                         feature("obstacle", "Polygon", [ring((20, 0), (30, 0), (30, 9))], id="x")))
    assert err.field == "features[2]" and err.value == "x" and "features[1]" in err.reason


def test_id_of_wrong_type() -> None:
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [SQUARE], id=["x"])))
    assert err.field == "features[1].properties.id"


def test_swapped_lat_lon_far_from_the_given_origin_is_named() -> None:
    swapped = [[lat, lon] for lon, lat in SQUARE]  # [lat, lon]: 52°E, 5°N, thousands of km away
    err = bad(collection(feature("obstacle", "Polygon", [swapped])), origin=ORIGIN)
    assert err.field == "features[0].geometry.coordinates[0][0]" and err.value == swapped[0]
    assert err.reason.startswith("the obstacle 'obstacle-1' lies 6,767 km from the map origin "
                                 "(given by the caller), and 0.0 km from it with its two values "
                                 "swapped")
    assert err.reason.endswith("GeoJSON is [lon, lat] (RFC 7946 §3.1.1): swap the two values")


# --- features written [lat, lon] among features written [lon, lat] --------------------------
# Near 52°N 5°E both orders are valid positions, 5,000 km apart: the range check cannot tell
# them apart, their distance from the rest of the map can.


def swapped(positions: list[list[float]]) -> list[list[float]]:
    return [[b, a, *rest] for a, b, *rest in positions]


def test_obstacle_written_lat_lon_beside_an_origin_point() -> None:
    err = bad(collection(origin_feature(),
                         feature("obstacle", "Polygon", [ring((20, 0), (30, 0), (30, 9))]),
                         feature("obstacle", "Polygon", [swapped(SQUARE)], id="shed")))
    assert err.field == "features[2].geometry.coordinates[0][0]"
    assert err.value == swapped(SQUARE)[0]
    assert err.reason.startswith("the obstacle 'shed' lies 6,767 km from ")
    assert "km from the origin point (features[0].geometry.coordinates), and 0.0 km from it " \
           "with its two values swapped" in err.reason
    assert err.reason.endswith("GeoJSON is [lon, lat] (RFC 7946 §3.1.1): swap the two values")


def test_goal_written_lat_lon_beside_a_boundary() -> None:
    boundary = ring((-50, -50), (50, -50), (50, 50), (-50, 50))
    err = bad(collection(feature("boundary", "Polygon", [boundary]),
                         feature("goal", "Point", lonlat(20, 20)[::-1])))
    assert err.field == "features[1].geometry.coordinates"
    assert err.reason.startswith("the goal point lies ")
    assert "from the boundary (features[0].geometry.coordinates[0][0])" in err.reason
    assert "swap the two values" in err.reason


def test_origin_point_written_lat_lon_is_the_one_named() -> None:
    # The origin disagrees with all three features, which agree with each other.
    err = bad(collection(feature("origin", "Point", [ORIGIN.lat_deg, ORIGIN.lon_deg]),
                         feature("obstacle", "Polygon", [SQUARE]),
                         feature("start", "Point", lonlat(-20, 0)),
                         feature("goal", "Point", lonlat(40, 0))))
    assert err.field == "features[0].geometry.coordinates"
    assert err.value == [ORIGIN.lat_deg, ORIGIN.lon_deg]
    assert err.reason.startswith("the origin point lies 6,767 km from ")
    assert "km from 3 of the other 3 features (such as the obstacle 'obstacle-1' " \
           "(features[1].geometry.coordinates[0][0])), and among them with its two values " \
           "swapped" in err.reason
    assert "swap the two values" in err.reason


def test_a_minority_written_lat_lon_without_origin_or_boundary() -> None:
    # No reference in the file: the feature nearest the median position stands for the map.
    err = bad(collection(feature("obstacle", "Polygon", [SQUARE], id="a"),
                         feature("obstacle", "Polygon", [swapped(ring((20, 0), (30, 0),
                                                                     (30, 9)))], id="b"),
                         feature("obstacle", "Polygon", [ring((50, 0), (60, 0), (60, 9))],
                                 id="c")))
    assert err.field == "features[1].geometry.coordinates[0][0]"
    assert err.reason.startswith("the obstacle 'b' lies ")


def test_one_vertex_written_lat_lon_is_named_by_the_distance_check() -> None:
    square = [list(p) for p in SQUARE]
    square[2] = square[2][::-1]
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [square])))
    assert err.field == "features[1].geometry.coordinates[0][2]"
    assert "km from the map origin" in err.reason
    assert "with its two values swapped it would lie 0.0 km from it" in err.reason
    assert err.reason.endswith("GeoJSON is [lon, lat] (RFC 7946 §3.1.1): swap the two values")


def test_a_far_feature_that_no_swap_brings_near_gets_the_distance_error() -> None:
    far_east = LocalFrame(GeoOrigin(52.0, 6.0))
    far = [[float(lon), float(lat)] for lat, lon in (far_east.to_latlon(x, y)
                                                      for x, y in ((0, 0), (9, 0), (9, 9)))]
    err = bad(collection(origin_feature(), feature("obstacle", "Polygon", [far])))
    assert "swap" not in err.reason
    assert "km from the map origin" in err.reason and "check the latitude/longitude order" \
        in err.reason


@pytest.mark.parametrize(
    ("lat_deg", "lon_deg"),
    [(52.0, 5.0), (45.0, 45.0), (44.8, 45.2), (0.0, 0.0), (-33.9, 18.4), (-16.0, 179.99),
     (64.1, -21.9), (-75.0, 10.0), (75.0, -170.0), (10.0, -10.0)],
)
def test_maps_written_right_are_never_called_swapped(lat_deg: float, lon_deg: float) -> None:
    """Maps as wide as allowed (points 49 km from the origin, 98 km apart), in places where
    both orders are valid, even on the lat = lon line, where a swap lands close by."""
    origin = GeoOrigin(lat_deg, lon_deg, 3.0)
    edge_m = 49_000.0 / math.sqrt(2.0)
    m = Map.create(
        [[(edge_m - 10, edge_m - 10), (edge_m, edge_m - 10), (edge_m, edge_m)],
         [(-edge_m, -edge_m), (-edge_m + 10, -edge_m), (-edge_m + 10, -edge_m + 10)]],
        boundary=[(-edge_m, -edge_m), (edge_m, -edge_m), (edge_m, edge_m), (-edge_m, edge_m)],
        start=(-edge_m + 20, edge_m - 20), goal=(edge_m - 20, -edge_m + 20), origin=origin)
    data = dump_geojson(m)
    assert_same_within_1_mm(m, parse_geojson(data))
    without_origin = collection(*data["features"][1:])  # origin: the boundary's centre
    assert parse_geojson(without_origin).boundary is not None
    no_boundary = collection(*data["features"][2:])  # origin: the obstacles' centre
    assert len(parse_geojson(no_boundary).obstacles) == 2


def test_sample_file_and_its_mutations_of_order_alone() -> None:
    data = json.loads((DATA / "field.geojson").read_text(encoding="utf-8"))
    parse_geojson(data)  # as written: accepted
    # Every position of the file swapped: each "latitude" is 149°, impossible.
    flipped = copy.deepcopy(data)
    for f in flipped["features"]:
        geometry = f["geometry"]
        if geometry["type"] == "Point":
            geometry["coordinates"] = geometry["coordinates"][::-1]
        elif geometry["type"] == "Polygon":
            geometry["coordinates"] = [swapped(r) for r in geometry["coordinates"]]
        else:
            geometry["coordinates"] = [[swapped(r) for r in part]
                                       for part in geometry["coordinates"]]
    err = bad(flipped)
    assert err.field == "features[0].geometry.coordinates[0][0][1]"
    assert "of the boundary looks written [lat, lon]" in err.reason


def test_two_features_that_are_each_others_mirror_are_not_called_swapped() -> None:
    # At 45.0°N 45.5°E and 45.5°N 45.0°E: 68 km apart, each 34 km from the map's centre (a
    # legal map), and each exactly where the other would be with its values swapped.
    def triangle(lat_deg: float, lon_deg: float) -> list[list[float]]:
        return [[lon_deg, lat_deg], [lon_deg + 0.0001, lat_deg], [lon_deg, lat_deg + 0.0001]]

    m = parse_geojson(collection(feature("obstacle", "Polygon", [triangle(45.0, 45.5)]),
                                 feature("obstacle", "Polygon", [triangle(45.5, 45.0)])))
    assert m.origin is not None
    assert (m.origin.lat_deg, m.origin.lon_deg) == pytest.approx((45.25005, 45.25005))
    assert len(m.obstacles) == 2


def test_circles_are_written_with_their_circle_and_read_back_as_circles() -> None:
    from rover_nfs.maps.model import Circle, Obstacle

    field = Map.create([Obstacle("shed", shapely.box(10, 10, 20, 18)),
                        Obstacle.of_circle("pole", Circle((-30.0, 25.0), 2.5))],
                       boundary_circle=Circle((0.0, 0.0), 90.0), origin=ORIGIN)
    data = dump_geojson(field)
    boundary, shed, pole = data["features"][1:]
    assert boundary["properties"]["circle"]["radius_m"] == 90.0
    assert "circle" not in shed["properties"]
    lon, lat = pole["properties"]["circle"]["center"]
    assert (lat, lon) == pytest.approx(tuple(map(float, FRAME.to_latlon(-30.0, 25.0))),
                                       abs=1e-12)
    again = parse_geojson(json.loads(json.dumps(data)))
    assert again.boundary_circle is not None and again.boundary_circle.radius_m == 90.0
    assert again.boundary_circle.center == pytest.approx((0.0, 0.0), abs=1e-6)
    assert again.boundary is not None and field.boundary is not None
    assert again.boundary.equals_exact(field.boundary, 1e-6)
    assert [o.id for o in again.obstacles] == ["shed", "pole"]
    assert again.obstacles[0].circle is None
    assert again.obstacles[0].polygon.equals_exact(field.obstacles[0].polygon, 1e-6)
    circle = again.obstacles[1].circle
    assert circle is not None and circle.radius_m == 2.5
    assert circle.center == pytest.approx((-30.0, 25.0), abs=1e-6)
    assert again.obstacles[1].polygon.equals_exact(field.obstacles[1].polygon, 1e-6)


def test_a_circle_property_off_its_polygon_is_an_error() -> None:
    from rover_nfs.maps.model import Circle, Obstacle

    data = dump_geojson(Map.create([Obstacle.of_circle("pole", Circle((0.0, 0.0), 2.0))],
                                   origin=ORIGIN))
    lat, lon = FRAME.to_latlon(50.0, 0.0)
    data["features"][1]["properties"]["circle"]["center"] = [float(lon), float(lat)]
    with pytest.raises(MapError) as caught:
        parse_geojson(data)
    assert caught.value.field == "features[1].properties.circle"
    assert "outside the polygon drawn for it" in caught.value.reason
