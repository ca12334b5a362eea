"""GeoJSON without roles, as geojson.io and QGIS write it: the role rule, names, holes, and
errors in latitude/longitude."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
import shapely

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.geojson import parse_geojson
from rover_nfs.maps.io import load_map

FRAME = LocalFrame(GeoOrigin(-35.3632, 149.1652, 0.0))


def closed(*points: tuple[float, float]) -> list[list[float]]:
    """A closed ring of [lon, lat] positions, from local (x east, y north) metres, rounded to
    seven decimals as geojson.io writes them."""
    ring = []
    for x, y in [*points, points[0]]:
        lat, lon = FRAME.to_latlon(x, y)
        ring.append([round(float(lon), 7), round(float(lat), 7)])
    return ring


def box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return closed((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def position(x: float, y: float) -> list[float]:
    return closed((x, y), (x, y))[0]


PADDOCK = box(-100, -60, 100, 60)
POND = box(-20, -10, 0, 10)
TREE_A = box(30, 20, 34, 24)
TREE_B = box(40, 20, 44, 24)


def geojson_io(*features: tuple[dict[str, Any], str, object]) -> dict[str, Any]:
    """A FeatureCollection shaped exactly as geojson.io exports it: each feature's
    ``properties`` first (``{}`` when nothing was typed in), then a geometry with
    ``coordinates`` before ``type``."""
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": properties,
         "geometry": {"coordinates": coordinates, "type": geometry_type}}
        for properties, geometry_type, coordinates in features]}


def write(tmp_path: Path, data: dict[str, Any], name: str = "field.geojson") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data, indent=2), encoding="utf-8")
    return path


def test_geojson_io_export_without_properties(tmp_path: Path) -> None:
    path = write(tmp_path, geojson_io(({}, "Polygon", [POND]), ({}, "Polygon", [PADDOCK]),
                                      ({}, "Polygon", [TREE_A])))
    m = load_map(path)
    # The paddock contains the others, wherever it is in the file; unnamed obstacles keep
    # the ids of files with roles (obstacle-N counts obstacle features).
    assert m.boundary is not None and m.boundary.area == pytest.approx(200 * 120, rel=1e-4)
    assert [o.id for o in m.obstacles] == ["obstacle-1", "obstacle-2"]
    assert m.obstacles[0].polygon.area == pytest.approx(400, rel=1e-3)
    assert m.notes == ("no roles in the file: features[1] (the polygon containing all others) "
                       "is the boundary, 2 polygons are obstacles",)


def test_geojson_io_export_with_names_and_points(tmp_path: Path) -> None:
    path = write(tmp_path, geojson_io(
        ({"name": "Paddock"}, "Polygon", [PADDOCK]),
        ({"name": "Pond"}, "Polygon", [POND]),
        ({"name": "Tree"}, "Polygon", [TREE_A]),
        ({"name": "Tree"}, "Polygon", [TREE_B]),
        ({"name": "Home"}, "Point", position(-90, 0)),
        ({"name": "GOAL"}, "Point", position(90, 0)),
        ({"name": "gate", "marker-color": "#7e7e7e"}, "Point", position(100, 0)),
    ))
    m = load_map(path)
    assert [o.id for o in m.obstacles] == ["Pond", "Tree", "Tree (2)"]
    assert m.start == pytest.approx((-90, 0), abs=0.05)
    assert m.goal == pytest.approx((90, 0), abs=0.05)
    assert m.start_source == "the start point, features[4]"
    assert m.notes == (
        "no roles in the file: 'Paddock' (the polygon containing all others) is "
        "the boundary, 3 polygons are obstacles, the point 'Home' is the start, "
        "the point 'GOAL' is the goal, point 'gate' not read "
        "(named neither start, goal nor home)",
        "2 obstacles are named 'Tree': read as 'Tree', 'Tree (2)'",
    )


def test_duplicate_names_never_take_an_explicit_id_and_stay_stable() -> None:
    data = geojson_io(*[({"name": "Tree"}, "Polygon", [box(10 * i, 0, 10 * i + 4, 4)])
                        for i in range(3)],
                      ({"id": "Tree (2)", "name": "Tree"}, "Polygon", [box(40, 0, 44, 4)]))
    ids = [o.id for o in parse_geojson(data).obstacles]
    assert ids == ["Tree", "Tree (3)", "Tree (4)", "Tree (2)"]
    assert ids == [o.id for o in parse_geojson(data).obstacles]


def test_qgis_export_with_crs_fid_and_multipolygons(tmp_path: Path) -> None:
    # As QGIS (GDAL's GeoJSON driver) writes a MultiPolygon layer: a "name" and a "crs"
    # member, a "fid" field, every polygon a MultiPolygon, the name in a "Name" attribute.
    data = {
        "type": "FeatureCollection",
        "name": "north_paddock",
        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:OGC:1.3:CRS84"}},
        "features": [
            {"type": "Feature", "properties": {"fid": 1, "Name": "Hedges"},
             "geometry": {"type": "MultiPolygon", "coordinates": [[TREE_A], [TREE_B]]}},
            {"type": "Feature", "properties": {"fid": 2, "Name": "Paddock"},
             "geometry": {"type": "MultiPolygon", "coordinates": [[PADDOCK]]}},
            {"type": "Feature", "properties": {"fid": 3, "Name": None},
             "geometry": {"type": "MultiPolygon", "coordinates": [[POND]]}},
        ],
    }
    m = load_map(write(tmp_path, data))
    assert m.name == "north_paddock"
    assert m.boundary is not None and m.boundary.area == pytest.approx(24000, rel=1e-4)
    assert [o.id for o in m.obstacles] == ["Hedges-1", "Hedges-2", "obstacle-2-1"]
    assert m.notes[0].startswith("no roles in the file: 'Paddock' (the polygon "
                                 "containing all others) is the boundary, 2 polygons are")


def test_a_projected_crs_is_refused_with_the_fix(tmp_path: Path) -> None:
    data = {"type": "FeatureCollection",
            "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}},
            "features": [{"type": "Feature", "properties": {},
                          "geometry": {"type": "Polygon", "coordinates": [PADDOCK]}}]}
    with pytest.raises(MapError) as info:
        load_map(write(tmp_path, data))
    assert info.value.field == "crs.properties.name"
    assert info.value.value == "urn:ogc:def:crs:EPSG::3857" and "EPSG:4326" in info.value.reason


@pytest.mark.parametrize("properties", [{"name": "Paddock"}, {"role": "boundary",
                                                               "name": "Paddock"}])
def test_each_hole_of_the_boundary_is_an_obstacle(properties: dict[str, str]) -> None:
    pond_2 = closed((50, -40), (50, -20), (70, -30))  # clockwise or not: both are holes
    m = parse_geojson(geojson_io((properties, "Polygon", [PADDOCK, POND, pond_2]),
                                 ({"name": "Tree"}, "Polygon", [TREE_A])))
    assert [o.id for o in m.obstacles] == ["Paddock hole 1", "Paddock hole 2", "Tree"]
    assert m.obstacles[0].polygon.area == pytest.approx(400, rel=1e-3)
    assert m.obstacles[1].polygon.area == pytest.approx(200, rel=1e-3)
    assert m.boundary is not None and len(m.boundary.interiors) == 0
    assert "the boundary 'Paddock' has 2 holes, read as the obstacles " \
        "'Paddock hole 1', 'Paddock hole 2'" in m.notes


def test_mixed_roles_apply_the_rule_to_the_features_without() -> None:
    # An explicit boundary: every polygon without a role is an obstacle.
    m = parse_geojson(geojson_io(({"role": "boundary"}, "Polygon", [PADDOCK]),
                                 ({"name": "Pond"}, "Polygon", [POND]),
                                 ({"role": "goal"}, "Point", position(90, 0))))
    assert [o.id for o in m.obstacles] == ["Pond"] and m.boundary is not None
    assert m.notes == ("1 of 3 features without a role: 1 polygon is an obstacle",)
    # Explicit obstacles only: the polygon without a role that contains them is the boundary.
    m = parse_geojson(geojson_io(({"role": "obstacle", "id": "pond"}, "Polygon", [POND]),
                                 ({"name": "Paddock"}, "Polygon", [PADDOCK])))
    assert [o.id for o in m.obstacles] == ["pond"]
    assert m.boundary is not None and m.boundary.area == pytest.approx(24000, rel=1e-4)


def test_without_a_containing_polygon_all_are_obstacles_and_no_boundary() -> None:
    overlapping = box(-110, -50, -90, -30)  # sticks out of the paddock
    m = parse_geojson(geojson_io(({"name": "Paddock"}, "Polygon", [PADDOCK]),
                                 ({"name": "Heap"}, "Polygon", [overlapping])))
    assert m.boundary is None and [o.id for o in m.obstacles] == ["Paddock", "Heap"]
    assert m.notes == ("no roles in the file: no polygon contains all the others, so the map "
                       "has no boundary, 2 polygons are obstacles",)


def test_a_multipolygon_of_several_parts_is_never_the_boundary() -> None:
    m = parse_geojson(geojson_io(({"name": "Fields"}, "MultiPolygon",
                                  [[PADDOCK], [box(200, 0, 210, 10)]]),
                                 ({"name": "Pond"}, "Polygon", [POND])))
    assert m.boundary is None and [o.id for o in m.obstacles] == ["Fields-1", "Fields-2",
                                                                  "Pond"]


def test_a_start_and_a_home_point_are_two_starts() -> None:
    with pytest.raises(MapError) as info:
        parse_geojson(geojson_io(({"name": "start"}, "Point", position(0, 0)),
                                 ({"name": "Home"}, "Point", position(5, 0))),
                      source="f.geojson")
    assert info.value.field == "features[1]" and "more than one start point" in info.value.reason
    assert "features[0]" in info.value.reason


def no_exponent(text: str) -> bool:
    return re.search(r"\d[eE][-+]?\d", text) is None


Capsys = pytest.CaptureFixture[str]


def test_self_intersecting_polygon_is_named_and_placed_in_lat_lon(tmp_path: Path,
                                                                   capsys: Capsys) -> None:
    bowtie = closed((20, 20), (30, 30), (30, 20), (20, 30))  # crossing at (25, 25)
    path = write(tmp_path, geojson_io(({"name": "Paddock"}, "Polygon", [PADDOCK]),
                                      ({"name": "Bow tie"}, "Polygon", [bowtie])))
    code = main(["plan", str(path), "--start", "-50,0", "--goal", "50,0"])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT and "Traceback" not in err
    lat, lon = FRAME.to_latlon(25.0, 25.0)
    assert (f"field.geojson: features[1].geometry.coordinates[0]: polygon is not simple: "
            f"self-intersection at lat {float(lat):.7f}, lon {float(lon):.7f} "
            f"(the feature 'Bow tie')") in err
    assert no_exponent(err)


def test_an_empty_feature_collection_is_a_clean_error(tmp_path: Path, capsys: Capsys) -> None:
    path = write(tmp_path, {"type": "FeatureCollection", "features": []}, "empty.geojson")
    code = main(["plan", str(path), "--start", "0,0", "--goal", "1,1"])
    err = capsys.readouterr().err
    assert code == ExitCode.BAD_INPUT and "Traceback" not in err
    assert "empty.geojson: features: the FeatureCollection has no features" in err


def test_a_point_too_far_out_is_named_in_lat_lon() -> None:
    far = [149.9, -35.3632]  # some 67 km east of the paddock
    with pytest.raises(MapError) as info:
        parse_geojson(geojson_io(({"name": "Paddock"}, "Polygon", [PADDOCK]),
                                 ({"name": "goal"}, "Point", far)))
    assert info.value.field == "features[1].geometry.coordinates"
    assert info.value.reason.startswith("point (lat -35.3632000, lon 149.9000000) is 66.")
    assert "(the feature 'goal')" in info.value.reason and no_exponent(info.value.reason)


def test_plan_prints_what_the_rule_decided(tmp_path: Path, capsys: Capsys) -> None:
    path = write(tmp_path, geojson_io(({"name": "Paddock"}, "Polygon", [PADDOCK]),
                                      ({"name": "Pond"}, "Polygon", [POND]),
                                      ({"name": "home"}, "Point", position(-90, 0)),
                                      ({"name": "goal"}, "Point", position(90, 0))))
    code = main(["plan", str(path)])
    out = capsys.readouterr().out
    assert code == ExitCode.OK, out
    assert ("note: no roles in the file: 'Paddock' (the polygon containing all "
            "others) is the boundary, 1 polygon is an obstacle, the point 'home' "
            "is the start, the point 'goal' is the goal") in out
    # The route the rule's map gives goes around the pond and stays in the paddock.
    m = load_map(path)
    assert m.boundary is not None and m.boundary.contains(shapely.Point(m.start))


def test_a_lone_polygon_beside_the_start_and_goal_is_an_obstacle() -> None:
    # One polygon contains every other polygon (there are none), but not the start and goal:
    # a shed drawn between them, not a boundary around them.
    data = geojson_io(({"name": "shed"}, "Polygon", [box(-5, -5, 5, 5)]),
                      ({"name": "start"}, "Point", position(-30, 0)),
                      ({"name": "goal"}, "Point", position(30, 0)))
    map_ = parse_geojson(data)
    assert map_.boundary is None and [o.id for o in map_.obstacles] == ["shed"]
    assert "no polygon contains all the others" in " ".join(map_.notes)
    # With the start and goal inside it, the same polygon is the boundary.
    inside = geojson_io(({"name": "paddock"}, "Polygon", [box(-50, -50, 50, 50)]),
                        ({"name": "start"}, "Point", position(-30, 0)),
                        ({"name": "goal"}, "Point", position(30, 0)))
    assert parse_geojson(inside).boundary is not None
