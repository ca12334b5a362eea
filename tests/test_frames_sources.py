"""Where a map's frame and ends came from: the model keeps it, readers set it, replacing an end
replaces its source, and none of it changes what a map is."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps import dump_geojson, dump_local_json, load_map, parse_geojson, parse_local_json
from rover_nfs.maps.model import Map

DATA = Path(__file__).parent / "data" / "maps"


@pytest.mark.parametrize(
    ("name", "origin", "start", "goal"),
    [
        ("field.json", '"origin" in the file', '"start" in the file', '"goal" in the file'),
        ("field.geojson", "the centre of the boundary's bounding box, at altitude 0",
         "the start point, features[3]", "the goal point, features[4]"),
        ("field.plan", "mission.plannedHomePosition", "mission.plannedHomePosition",
         "mission.items[0], the mission's waypoint"),
    ],
)
def test_every_reader_says_where_origin_start_and_goal_came_from(name: str, origin: str,
                                                                 start: str, goal: str) -> None:
    m = load_map(DATA / name)
    assert (m.origin_source, m.start_source, m.goal_source) == (origin, start, goal)


def test_replacing_an_end_replaces_its_source_only() -> None:
    m = load_map(DATA / "field.json")
    moved = m.with_endpoints(start=(1.0, 2.0), start_source="--start")
    assert moved.start == (1.0, 2.0) and moved.start_source == "--start"
    assert moved.goal == m.goal and moved.goal_source == '"goal" in the file'
    assert moved.origin_source == m.origin_source
    unsaid = m.with_endpoints(goal=(3.0, 4.0))
    assert unsaid.goal_source is None  # never the file's source for a point from elsewhere


def test_sources_and_notes_do_not_make_maps_differ() -> None:
    plain = Map.create([[(0, 0), (1, 0), (1, 1)]], start=(5, 5), origin=GeoOrigin(52.0, 5.0))
    said = Map.create([[(0, 0), (1, 0), (1, 1)]], start=(5, 5), origin=GeoOrigin(52.0, 5.0),
                      origin_source="x", start_source="y", notes=["z"])
    assert plain == said and said.notes == ("z",)


def test_a_source_without_its_point_is_dropped() -> None:
    m = Map.create(origin_source="nowhere", start_source="nowhere", goal_source="nowhere")
    assert (m.origin_source, m.start_source, m.goal_source) == (None, None, None)


def test_after_a_dump_the_origin_is_the_files_own() -> None:
    """A dump writes the origin explicitly, so read back it is the file's, whatever chose it
    before (here the centre of a GeoJSON boundary)."""
    geo = load_map(DATA / "field.geojson")
    local = parse_local_json(json.loads(json.dumps(dump_local_json(geo))))
    assert local == geo and local.origin_source == '"origin" in the file'
    again = parse_geojson(dump_geojson(geo))
    assert again.origin == geo.origin and again.origin_source == "the origin point, features[0]"
