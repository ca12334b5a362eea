"""The local JSON map format: layout, rectangles, every kind of bad input, round trips."""

from __future__ import annotations

import copy
import doctest
import json
import math
from pathlib import Path
from typing import Any

import pytest

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps import local_json
from rover_nfs.maps.local_json import dump_local_json, parse_local_json, rectangle_corners
from rover_nfs.maps.model import Map

DATA = Path(__file__).parent / "data" / "maps"
SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


def sample() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((DATA / "field.json").read_text(encoding="utf-8"))
    return data


def bad(data: object) -> MapError:
    with pytest.raises(MapError) as info:
        parse_local_json(data, source="field.json")
    assert info.value.source == "field.json"
    return info.value


def test_doctests() -> None:
    assert doctest.testmod(local_json).failed == 0


def test_sample_file_reads_every_key() -> None:
    m = parse_local_json(sample())
    assert m.name == "north paddock"
    assert m.origin == GeoOrigin(-35.363261, 149.16523, 584.09)
    assert m.boundary is not None and m.boundary.area == pytest.approx(120 * 80)
    assert [o.id for o in m.obstacles] == ["crate-1", "shed", "obstacle-3"]
    assert m.obstacle("shed").polygon.area == pytest.approx(24.0)
    assert m.start == (-50.0, 0.0) and m.goal == (50.0, 0.0)


def test_sources_name_the_keys_of_the_file() -> None:
    m = parse_local_json(sample())
    assert m.origin_source == '"origin" in the file'
    assert m.start_source == '"start" in the file' and m.goal_source == '"goal" in the file'
    bare = parse_local_json({"frame": "local"})
    assert bare.origin_source is None and bare.start_source is None and bare.goal_source is None


def test_only_frame_is_required() -> None:
    m = parse_local_json({"frame": "local"})
    assert m == Map()
    assert m.origin is None and m.boundary is None and m.start is None


def test_null_means_absent() -> None:
    m = parse_local_json({"frame": "local", "origin": None, "boundary": None, "obstacles": None,
                          "start": None, "goal": None, "name": None})
    assert m == Map()


def test_origin_altitude_defaults_to_zero() -> None:
    m = parse_local_json({"frame": "local", "origin": {"lat_deg": 52, "lon_deg": 5}})
    assert m.origin == GeoOrigin(52.0, 5.0, 0.0)


def test_default_ids_count_obstacles_from_one() -> None:
    m = parse_local_json({"frame": "local", "obstacles": [
        {"polygon": SQUARE}, {"id": "b", "polygon": [[5, 5], [6, 5], [6, 6]]},
        {"rectangle": {"center": [10, 10], "size": [1, 1]}}]})
    assert [o.id for o in m.obstacles] == ["obstacle-1", "b", "obstacle-3"]


def test_closed_polygon_equals_open_one() -> None:
    closed = parse_local_json({"frame": "local", "obstacles": [{"polygon": [*SQUARE, [0, 0]]}]})
    open_ = parse_local_json({"frame": "local", "obstacles": [{"polygon": SQUARE}]})
    assert closed == open_


def test_rectangle_heading_zero_puts_length_north_south() -> None:
    m = parse_local_json({"frame": "local", "obstacles": [
        {"rectangle": {"center": [10, 20], "size": [4, 2]}}]})
    min_x, min_y, max_x, max_y = m.obstacles[0].polygon.bounds
    assert (max_x - min_x, max_y - min_y) == pytest.approx((2.0, 4.0))
    assert m.obstacles[0].polygon.centroid.coords[0] == pytest.approx((10.0, 20.0))


def test_rectangle_heading_90_puts_length_east_west() -> None:
    m = parse_local_json({"frame": "local", "obstacles": [
        {"rectangle": {"center": [0, 0], "size": [4, 2], "heading_deg": 90}}]})
    min_x, min_y, max_x, max_y = m.obstacles[0].polygon.bounds
    assert (max_x - min_x, max_y - min_y) == pytest.approx((4.0, 2.0))


def test_rectangle_heading_is_clockwise_from_north() -> None:
    # Heading 30°: the length side points north-north-east, i.e. (sin 30°, cos 30°).
    corners = rectangle_corners((0.0, 0.0), 10.0, 1e-3, 30.0)
    tip = max(corners, key=lambda p: p[1])
    assert math.degrees(math.atan2(tip[0], tip[1])) == pytest.approx(30.0, abs=0.01)


@pytest.mark.parametrize("heading_deg", [0.0, 17.0, 90.0, 135.0, 270.0, -45.0, 400.0])
def test_rectangle_corners_are_counter_clockwise_with_the_right_area(heading_deg: float) -> None:
    m = Map.create([rectangle_corners((3.0, -2.0), 5.0, 2.0, heading_deg)])
    assert m.obstacles[0].polygon.area == pytest.approx(10.0)
    assert m.obstacles[0].polygon.exterior.is_ccw


def test_round_trip_gives_an_equal_map() -> None:
    m = parse_local_json(sample())
    again = parse_local_json(json.loads(json.dumps(dump_local_json(m), allow_nan=False)))
    assert again == m
    assert again.name == m.name


def test_dump_writes_rectangles_as_polygons_and_skips_absent_keys() -> None:
    data = dump_local_json(parse_local_json({"frame": "local", "obstacles": [
        {"id": "r", "rectangle": {"center": [0, 0], "size": [2, 2]}}]}))
    assert set(data) == {"frame", "obstacles"}
    assert len(data["obstacles"][0]["polygon"]) == 4


def test_dump_round_trips_a_map_built_in_code() -> None:
    m = Map.create([[(0, 0), (3, 0), (3, 2)]], boundary=[(-9, -9), (9, -9), (9, 9), (-9, 9)],
                   start=(-5, -5), goal=(5, 5), origin=GeoOrigin(10.0, 20.0))
    assert parse_local_json(dump_local_json(m)) == m


def test_errors_carry_no_source_for_in_memory_data() -> None:
    with pytest.raises(MapError) as info:
        parse_local_json({"frame": "local", "start": "here"})
    assert info.value.source is None


# --- bad input: one test per case ----------------------------------------------------------


def test_top_level_not_an_object() -> None:
    err = bad([{"frame": "local"}])
    assert "JSON object" in err.reason and err.value == [{"frame": "local"}]


def test_missing_frame() -> None:
    err = bad({"obstacles": []})
    assert "'frame'" in err.reason


def test_wrong_frame() -> None:
    err = bad({"frame": "wgs84"})
    assert err.field == "frame" and err.value == "wgs84"


def test_unknown_top_level_key_is_named_with_a_suggestion() -> None:
    data = sample()
    data["obstacle"] = data.pop("obstacles")  # the typo must not silently drop obstacles
    err = bad(data)
    assert err.field == "obstacle"
    assert "did you mean 'obstacles'" in err.reason


def test_unknown_obstacle_key() -> None:
    err = bad({"frame": "local", "obstacles": [{"id": "a", "polygon": SQUARE, "height": 2}]})
    assert err.field == "obstacles[0].height"


def test_unknown_rectangle_key() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"rectangle": {"center": [0, 0], "size": [1, 1], "heading": 30}}]})
    assert err.field == "obstacles[0].rectangle.heading"
    assert "heading_deg" in err.reason


def test_unknown_origin_key() -> None:
    err = bad({"frame": "local", "origin": {"lat_deg": 1, "lon_deg": 2, "alt": 3}})
    assert err.field == "origin.alt"


def test_obstacles_not_a_list() -> None:
    err = bad({"frame": "local", "obstacles": {"id": "a", "polygon": SQUARE}})
    assert err.field == "obstacles" and "array" in err.reason


def test_obstacle_not_an_object() -> None:
    err = bad({"frame": "local", "obstacles": [SQUARE]})
    assert err.field == "obstacles[0]" and "object" in err.reason


def test_polygon_not_a_list() -> None:
    err = bad({"frame": "local", "obstacles": [{"polygon": "0,0 1,0 1,1"}]})
    assert err.field == "obstacles[0].polygon"


def test_point_not_a_pair() -> None:
    err = bad({"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 0, 0], [1, 1]]}]})
    assert err.field == "obstacles[0].polygon[1]" and err.value == [1, 0, 0]


def test_rectangle_not_an_object() -> None:
    err = bad({"frame": "local", "obstacles": [{"rectangle": [[0, 0], [1, 1]]}]})
    assert err.field == "obstacles[0].rectangle"


def test_string_as_number() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"rectangle": {"center": [0, 0], "size": ["4", 2]}}]})
    assert err.field == "obstacles[0].rectangle.size[0]" and err.value == "4"
    assert "string" in err.reason


def test_boolean_as_number() -> None:
    err = bad({"frame": "local", "goal": [True, 0]})
    assert err.field == "goal[0]" and err.value is True and "boolean" in err.reason


def test_null_as_number() -> None:
    err = bad({"frame": "local", "obstacles": [{"polygon": [[0, None], [1, 0], [1, 1]]}]})
    assert err.field == "obstacles[0].polygon[0][1]"


def test_nan() -> None:
    err = bad(json.loads('{"frame": "local", "start": [NaN, 0]}'))
    assert err.field == "start[0]" and "finite" in err.reason


def test_infinity() -> None:
    err = bad(json.loads('{"frame": "local", "obstacles": [{"polygon": '
                         '[[0, 0], [1, 0], [1, Infinity]]}]}'))
    assert err.field == "obstacles[0].polygon[2][1]" and "finite" in err.reason


def test_number_too_large_for_a_float() -> None:
    err = bad(json.loads('{"frame": "local", "start": [1' + "0" * 400 + ", 0]}"))
    assert err.field == "start[0]"


def test_heading_not_a_number() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"rectangle": {"center": [0, 0], "size": [1, 1], "heading_deg": "north"}}]})
    assert err.field == "obstacles[0].rectangle.heading_deg"


def test_zero_rectangle_size() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"rectangle": {"center": [0, 0], "size": [3, 0]}}]})
    assert err.field == "obstacles[0].rectangle.size[1]" and err.value == 0


def test_negative_rectangle_size() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"rectangle": {"center": [0, 0], "size": [-3, 1]}}]})
    assert err.field == "obstacles[0].rectangle.size[0]" and err.value == -3


def test_rectangle_without_center() -> None:
    err = bad({"frame": "local", "obstacles": [{"rectangle": {"size": [3, 1]}}]})
    assert err.field == "obstacles[0].rectangle" and "'center'" in err.reason


def test_obstacle_with_polygon_and_rectangle() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"polygon": SQUARE, "rectangle": {"center": [0, 0], "size": [1, 1]}}]})
    assert err.field == "obstacles[0]" and "both" in err.reason


def test_obstacle_with_neither_polygon_nor_rectangle() -> None:
    err = bad({"frame": "local", "obstacles": [{"id": "lonely"}]})
    assert err.field == "obstacles[0]"


def test_latitude_out_of_range() -> None:
    err = bad({"frame": "local", "origin": {"lat_deg": 91.0, "lon_deg": 5.0}})
    assert err.field == "origin.lat_deg" and err.value == 91.0


def test_longitude_out_of_range() -> None:
    err = bad({"frame": "local", "origin": {"lat_deg": 52.0, "lon_deg": -180.5}})
    assert err.field == "origin.lon_deg" and err.value == -180.5


def test_origin_without_longitude() -> None:
    err = bad({"frame": "local", "origin": {"lat_deg": 52.0}})
    assert err.field == "origin" and "'lon_deg'" in err.reason


def test_polygon_with_fewer_than_three_points() -> None:
    err = bad({"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 0]]}]})
    assert err.field == "obstacles[0].polygon" and "3" in err.reason


def test_polygon_with_three_points_but_two_distinct() -> None:
    err = bad({"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 0], [0, 0], [1, 0]]}]})
    assert err.field == "obstacles[0].polygon" and "distinct" in err.reason


def test_self_intersecting_polygon() -> None:
    bowtie = [[0, 0], [2, 2], [2, 0], [0, 2]]
    err = bad({"frame": "local", "obstacles": [{"id": "bow", "polygon": bowtie}]})
    assert err.field == "obstacles[0].polygon" and "not simple" in err.reason


def test_zero_area_polygon() -> None:
    err = bad({"frame": "local", "obstacles": [{"polygon": [[0, 0], [1, 1], [3, 3]]}]})
    assert err.field == "obstacles[0].polygon" and "zero area" in err.reason


def test_self_intersecting_boundary() -> None:
    err = bad({"frame": "local", "boundary": [[0, 0], [9, 9], [9, 0], [0, 9]]})
    assert err.field == "boundary"


def test_duplicate_ids() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"id": "crate", "polygon": SQUARE}, {"id": "crate", "polygon": [[5, 5], [6, 5], [6, 6]]}]})
    assert err.field == "obstacles[1].id" and err.value == "crate"
    assert "obstacles[0]" in err.reason


def test_explicit_id_clashing_with_a_default_id() -> None:
    err = bad({"frame": "local", "obstacles": [
        {"polygon": SQUARE}, {"id": "obstacle-1", "polygon": [[5, 5], [6, 5], [6, 6]]}]})
    assert err.field == "obstacles[1].id"


def test_id_not_a_string() -> None:
    err = bad({"frame": "local", "obstacles": [{"id": 7, "polygon": SQUARE}]})
    assert err.field == "obstacles[0].id" and err.value == 7


def test_empty_id() -> None:
    err = bad({"frame": "local", "obstacles": [{"id": " ", "polygon": SQUARE}]})
    assert err.field == "obstacles[0].id"


def test_start_not_a_point() -> None:
    err = bad({"frame": "local", "start": [1, 2, 3]})
    assert err.field == "start" and err.value == [1, 2, 3]


def test_goal_as_object() -> None:
    err = bad({"frame": "local", "goal": {"x": 1, "y": 2}})
    assert err.field == "goal"


def test_name_not_a_string() -> None:
    err = bad({"frame": "local", "name": 3})
    assert err.field == "name"


def test_input_is_not_modified() -> None:
    data = sample()
    before = copy.deepcopy(data)
    parse_local_json(data)
    assert data == before
