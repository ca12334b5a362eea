"""A local JSON map that mixes rectangles and polygons is read in one go, not obstacle by
obstacle, and gives exactly what the one-by-one checks give: the same obstacles, ids, points
(bit for bit), errors and route."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from rover_nfs.errors import MapError
from rover_nfs.maps import local_json
from rover_nfs.maps.local_json import dump_local_json, parse_local_json, rectangle_corners
from rover_nfs.maps.model import Map
from rover_nfs.planning.api import plan
from rover_nfs.testing import orchard


def _mixed(rows: int, share: float, seed: int) -> dict[str, Any]:
    """A small orchard as local JSON with ``share`` of its trees written as rectangles of
    every form a file may hold: headings of any sign and size, -0.0 or left out or null,
    integer numbers, ``"polygon": null`` beside them, and some ids left out."""
    data = dump_local_json(orchard(rows, rows, seed=seed))
    rng = np.random.default_rng(seed)
    for k, obs in enumerate(data["obstacles"]):
        if k % 7 == 0:
            del obs["id"]
        if rng.random() >= share:
            continue
        xs, ys = zip(*obs.pop("polygon"), strict=True)
        centre = [(min(xs) + max(xs)) / 2.0, (min(ys) + max(ys)) / 2.0]
        side_m = float(rng.uniform(0.5, 1.8))
        rect: dict[str, Any] = {"center": centre, "size": [side_m, side_m * 0.6]}
        form = k % 6
        if form == 0:
            rect["heading_deg"] = float(rng.uniform(-720.0, 720.0))
        elif form == 1:
            rect["heading_deg"] = -0.0
        elif form == 2:
            rect["heading_deg"] = None
        elif form == 3:
            rect["center"] = [round(c) for c in centre]
            rect["size"] = [1, 2]
            rect["heading_deg"] = int(rng.integers(-360, 360))
        elif form == 4:
            obs["polygon"] = None
            rect["heading_deg"] = 90
        obs["rectangle"] = rect
    return data


def _one_by_one(data: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> Map:
    """The map the one-by-one checks give: the reads that take all obstacles at once refuse."""
    with monkeypatch.context() as patch:
        patch.setattr(local_json, "_plain_rectangle_corners", lambda rects: None)
        patch.setattr(local_json, "make_polygons_or_none", lambda *a, **k: None)
        return parse_local_json(data)


def _at_once(data: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> Map:
    """The map read with no obstacle checked on its own (one that is fails the test)."""
    def refuse(value: object, index: int) -> None:
        raise AssertionError(f"obstacle {index} was read on its own")

    with monkeypatch.context() as patch:
        patch.setattr(local_json, "_parse_obstacle", refuse)
        return parse_local_json(data)


def _shapes(map_: Map) -> list[tuple[str, list[tuple[float, ...]]]]:
    return [(o.id, list(o.polygon.exterior.coords)) for o in map_.obstacles]


@pytest.mark.parametrize(("share", "seed"), [(0.03, 0), (0.5, 1), (1.0, 2)])
def test_a_mixed_map_read_at_once_is_the_map_read_one_by_one(
        share: float, seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    data = _mixed(9, share, seed)
    rectangles = sum(o.get("rectangle") is not None for o in data["obstacles"])
    assert 0 < rectangles <= len(data["obstacles"])
    fast, slow = _at_once(data, monkeypatch), _one_by_one(data, monkeypatch)
    assert _shapes(fast) == _shapes(slow)  # ids, and every point bit for bit
    assert {o.id for o in fast.obstacles} >= {"obstacle-1"}  # ids left out are numbered
    assert plan(fast).points == plan(slow).points


def test_rectangle_corners_at_once_are_those_of_rectangle_corners() -> None:
    rng = np.random.default_rng(5)
    rects: list[dict[str, Any]] = []
    for k in range(500):
        heading = [float(rng.uniform(-1e4, 1e4)), -0.0, 0.0, 90, 1e-300, None][k % 6]
        rects.append({"center": rng.uniform(-3.5e4, 3.5e4, size=2).tolist(),
                      "size": rng.choice([1e-9, 0.3, 7.0, 3e4], size=2).tolist(),
                      "heading_deg": heading})
    corners = local_json._plain_rectangle_corners(rects)
    assert corners is not None
    for rect, got in zip(rects, corners, strict=True):
        (x, y), (length_m, width_m) = rect["center"], rect["size"]
        heading = rect["heading_deg"]
        want = rectangle_corners((x, y), length_m, width_m, 0.0 if heading is None else heading)
        assert [tuple(p) for p in got] == want
        assert all(math.copysign(1.0, a) == math.copysign(1.0, b)  # even the sign of a zero
                   for p, q in zip(got, want, strict=True) for a, b in zip(p, q, strict=True))


@pytest.mark.parametrize(("bad", "field"), [
    ({"center": [0, 0], "size": [0, 1]}, "obstacles[4].rectangle.size[0]"),
    ({"center": [0, True], "size": [1, 1]}, "obstacles[4].rectangle.center[1]"),
    ({"center": [0, 0], "size": [1, 1], "heading_deg": "north"},
     "obstacles[4].rectangle.heading_deg"),
    ({"center": [0, 0], "size": [1, 1], "heading": 3}, "obstacles[4].rectangle.heading"),
    ({"center": [6e4, 0], "size": [1, 1]}, "obstacles[4].rectangle.center"),
    ({"size": [1, 1]}, "obstacles[4].rectangle"),
])
def test_a_bad_rectangle_among_good_ones_is_named_as_one_by_one_names_it(
        bad: dict[str, Any], field: str, monkeypatch: pytest.MonkeyPatch) -> None:
    data = _mixed(4, 0.5, 3)
    data["obstacles"][4] = {"id": "bad", "rectangle": bad}
    with pytest.raises(MapError) as fast:
        parse_local_json(data)
    with pytest.raises(MapError) as slow:
        _one_by_one(data, monkeypatch)
    assert fast.value.field == field
    assert str(fast.value) == str(slow.value)


def test_the_first_bad_obstacle_is_named_whether_polygon_or_rectangle() -> None:
    data = _mixed(4, 0.5, 4)
    data["obstacles"][2] = {"polygon": [[0, 0], [1, 1], [2, 2]]}
    data["obstacles"][6] = {"rectangle": {"center": [0, 0], "size": [-1, 1]}}
    with pytest.raises(MapError, match=r"obstacles\[2\]\.polygon"):
        parse_local_json(data)
    data["obstacles"][2] = {"polygon": [[0, 0], [1, 0], [1, 1]],
                            "rectangle": {"center": [0, 0], "size": [1, 1]}}
    with pytest.raises(MapError, match=r"obstacles\[2\]: .*it has both"):
        parse_local_json(data)


def test_a_rectangle_whose_corners_pass_the_limit_is_read_as_before(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # The centre is within the 50 km a point may lie from (0, 0); its corners are not. The
    # one-by-one checks take it (they test the centre); reading at once must not refuse it.
    data = _mixed(4, 0.5, 6)
    data["obstacles"].append({"id": "far", "rectangle": {"center": [49_999.5, 0], "size": [4, 4]}})
    got = parse_local_json(data)
    assert _shapes(got) == _shapes(_one_by_one(data, monkeypatch))
    assert got.obstacles[-1].polygon.bounds[2] == pytest.approx(50_001.5)
