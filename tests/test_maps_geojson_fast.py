"""GeoJSON read all at once: the same map, bit for bit, as ring by ring, and the same errors."""

from __future__ import annotations

import copy
import dataclasses
from typing import Any

import pytest

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps import geojson
from rover_nfs.maps.geojson import dump_geojson, parse_geojson
from rover_nfs.testing import orchard

ORIGIN = GeoOrigin(-35.363261, 149.165230, 584.0)


def orchard_geojson(rows: int = 6, *, roles: bool = True) -> dict[str, Any]:
    data = dump_geojson(dataclasses.replace(orchard(rows, rows, seed=3), origin=ORIGIN))
    if not roles:  # as geojson.io writes it: names, no roles
        for feature in data["features"]:
            properties = feature["properties"]
            role = properties.pop("role")
            properties["name"] = properties.pop("id", role)
        data["features"] = [f for f in data["features"] if f["properties"]["name"] != "origin"]
    return data


def ring_by_ring(data: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> Any:
    with monkeypatch.context() as patch:
        patch.setattr(geojson, "local_polygons_or_none", lambda *args: None)
        patch.setattr(geojson, "_plain", lambda raw: False)
        return parse_geojson(copy.deepcopy(data))


@pytest.mark.parametrize("roles", [True, False])
def test_all_at_once_is_ring_by_ring_bit_for_bit(roles: bool,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    data = orchard_geojson(roles=roles)
    fast = parse_geojson(copy.deepcopy(data))
    slow = ring_by_ring(data, monkeypatch)
    assert fast == slow
    assert [o.polygon.wkb for o in fast.obstacles] == [o.polygon.wkb for o in slow.obstacles]
    assert fast.notes == slow.notes and fast.origin_source == slow.origin_source


def test_altitudes_are_read_and_dropped_as_one_by_one(monkeypatch: pytest.MonkeyPatch) -> None:
    data = orchard_geojson(3)
    for feature in data["features"]:
        if feature["geometry"]["type"] == "Polygon":
            feature["geometry"]["coordinates"][0] = [
                [*p, 12.5] for p in feature["geometry"]["coordinates"][0]]
    assert parse_geojson(copy.deepcopy(data)) == ring_by_ring(data, monkeypatch)


@pytest.mark.parametrize(("value", "reason"), [
    (True, "expected a number, not a boolean"),
    ("149.1", "expected a number, not a string"),
    (200.0, "longitude must be within [-180, 180] degrees"),
    (float("nan"), "finite"),
])
def test_one_bad_position_among_many_is_named_as_before(value: object, reason: str) -> None:
    data = orchard_geojson()
    feature = data["features"][7]
    feature["geometry"]["coordinates"][0][4][0] = value
    with pytest.raises(MapError) as caught:
        parse_geojson(data)
    assert caught.value.field == "features[7].geometry.coordinates[0][4][0]"
    assert reason in caught.value.reason


def test_a_collinear_ring_among_many_is_refused_by_name() -> None:
    data = orchard_geojson()
    ring = data["features"][5]["geometry"]["coordinates"][0]
    (lon0, lat0), (lon1, lat1) = ring[0][:2], ring[1][:2]
    ring[:] = [[lon0, lat0], [lon1, lat1], [2 * lon1 - lon0, 2 * lat1 - lat0], [lon0, lat0]]
    with pytest.raises(MapError, match="collinear"):
        parse_geojson(data)


def test_a_self_intersecting_ring_among_many_is_refused_in_degrees() -> None:
    data = orchard_geojson()
    ring = data["features"][9]["geometry"]["coordinates"][0]
    ring[1], ring[6] = ring[6], ring[1]  # a bow-tie of the tree
    with pytest.raises(MapError) as caught:
        parse_geojson(data)
    assert caught.value.field is not None and caught.value.field.startswith("features[9]")
    assert "not simple" in caught.value.reason and "lat -35." in caught.value.reason
