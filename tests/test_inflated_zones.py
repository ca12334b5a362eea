"""Obstacles a file holds already grown by the clearance are not grown twice: ``mission --fence
-o x.plan -o x.geojson`` marks its fence (``roverNfsClearance_m`` in the geoFence,
``clearance_m`` on each GeoJSON obstacle), reading it back gives ``Obstacle.inflated_m``, and
planning and every check that measures to an obstacle count it the same way
(``Obstacle.margin_m``). A plain file with the same zones is read as drawn, and plans wider."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from shapely.geometry import LineString

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import MapError, NoRouteError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.io import load_map, save_map
from rover_nfs.maps.model import Circle, Map, Obstacle
from rover_nfs.mission.plan_file import CLEARANCE_KEY, load_plan
from rover_nfs.planning import plan, prepare
from rover_nfs.run.position import VehicleFix, VehiclePositionError, check_vehicle_on_map
from rover_nfs.testing import random_endpoints

CLEARANCE = "1.5"
ORIGIN = GeoOrigin(-35.363262, 149.165237, 584.0)


def plan_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, Any]:
    code = main(["plan", *args, "--clearance", CLEARANCE, "--json"])
    captured = capsys.readouterr()
    assert code == ExitCode.OK, captured.err
    result: dict[str, Any] = json.loads(captured.out)
    return result


@pytest.fixture
def written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    """``mission example:field --fence`` written as .plan and .geojson, at --clearance 1.5."""
    # --sd-fence: the field's 31 zones as drawn, none simplified to fit ArduPilot's 672 bytes.
    assert main(["mission", "example:field", "--clearance", CLEARANCE, "--fence", "--sd-fence",
                 "4", "-o", str(tmp_path / "x.plan"), "-o", str(tmp_path / "x.geojson")]) == (
        ExitCode.OK)
    capsys.readouterr()
    return tmp_path


#: What the fence's zones hold at least: grown by the clearance less 2 cm (so that a route at
#: the clearance passes outside them), less 2 cm more that rounding to 1e-7 degree may take.
HELD_M = 1.46


def test_the_written_fence_is_marked_with_its_clearance(written: Path) -> None:
    data = json.loads((written / "x.plan").read_text(encoding="utf-8"))
    assert data["geoFence"][CLEARANCE_KEY] == pytest.approx(HELD_M)
    fence = load_plan(written / "x.plan").fence
    assert fence is not None and fence.clearance_m == pytest.approx(HELD_M)
    features = json.loads((written / "x.geojson").read_text(encoding="utf-8"))["features"]
    obstacles = [f["properties"] for f in features if f["properties"].get("role") == "obstacle"]
    assert obstacles and all(p["clearance_m"] == pytest.approx(HELD_M) for p in obstacles)
    boundary = [f["properties"] for f in features if f["properties"].get("role") == "boundary"]
    assert len(boundary) == 1 and "clearance_m" not in boundary[0]  # the boundary is not grown
    for name in ("x.plan", "x.geojson"):
        map_ = load_map(written / name)
        assert [o.inflated_m for o in map_.obstacles] == pytest.approx(
            [HELD_M] * len(map_.obstacles)), name
        assert any("already hold 1.46 m of clearance (written so by rover-nfs)" in note
                   for note in map_.notes), name


def test_a_re_read_plans_the_original_route_and_a_plain_file_a_wider_one(
        written: Path, capsys: pytest.CaptureFixture[str]) -> None:
    original = plan_json(capsys, "example:field")
    goal = ",".join(f"{v:.9f}" for v in original["points_latlon"][-1])
    plain = json.loads((written / "x.plan").read_text(encoding="utf-8"))
    del plain["geoFence"][CLEARANCE_KEY]
    (written / "plain.plan").write_text(json.dumps(plain), encoding="utf-8")
    frame = LocalFrame(GeoOrigin(*original["points_latlon"][0], 0.0))
    for name, extra in (("x.plan", []), ("x.geojson", ["--goal-latlon", goal])):
        again = plan_json(capsys, str(written / name), *extra)
        # The same route: the fence's zones are the obstacles' hulls grown by the clearance
        # (and a centimetre of rounding), so within a few centimetres of it everywhere.
        assert again["length_m"] == pytest.approx(original["length_m"], rel=1e-3), name
        assert len(again["points"]) == len(original["points"]), name
        for got, want in zip(again["points_latlon"], original["points_latlon"], strict=True):
            assert math.dist(frame.to_local(*got), frame.to_local(*want)) < 0.1, name
    wider = plan_json(capsys, str(written / "plain.plan"))
    assert wider["length_m"] > original["length_m"] + 3.0  # grown twice: 1.5 m more all round
    assert not any("already hold" in note for note in wider["notes"])


def _shed(inflated_m: float) -> Map:
    """One obstacle, a 10 m square whose polygon holds ``inflated_m`` of clearance, with a
    circle of radius 3 m beside it holding as much."""
    square = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    return Map.create([Obstacle("shed", Map.create([square]).obstacles[0].polygon,
                                inflated_m=inflated_m),
                       Obstacle.of_circle("pole", Circle((30.0, 5.0), 3.0), sides=32,
                                          inflated_m=inflated_m)],
                      boundary=[(-20.0, -20.0), (60.0, -20.0), (60.0, 30.0), (-20.0, 30.0)],
                      start=(-5.0, 5.0), goal=(45.0, 5.0), origin=ORIGIN)


@pytest.mark.parametrize("inflated_m", [0.0, 1.0])
def test_planning_and_the_checks_count_what_the_polygon_holds(inflated_m: float) -> None:
    clearance_m = 1.5
    map_ = _shed(inflated_m)
    margin_m = clearance_m - inflated_m
    route = plan(map_, clearance_m=clearance_m)
    path = LineString(route.points)
    for obstacle in map_.obstacles:
        assert obstacle.margin_m(clearance_m) == pytest.approx(margin_m)
        assert path.distance(obstacle.polygon) >= margin_m - 1e-6
    # The prepared map's endpoint check, and the check of where a vehicle stands: a point
    # 0.8 m from the shed's polygon is clear when the polygon holds 1 m, too close when not.
    prepared = prepare(map_, clearance_m)
    near = (-0.8, 5.0)
    frame = LocalFrame(ORIGIN)
    lat, lon = frame.to_latlon(*near)
    fix = VehicleFix(float(lat), float(lon))
    if inflated_m:
        prepared.check_endpoint("start", near)
        check_vehicle_on_map(map_, fix, clearance_m=clearance_m)
    else:
        with pytest.raises(NoRouteError, match=r"closer than the clearance 1\.5 m"):
            prepared.check_endpoint("start", near)
        with pytest.raises(VehiclePositionError, match="closer than the route's clearance"):
            check_vehicle_on_map(map_, fix, clearance_m=clearance_m)
    # Points the test helpers call free are free by the same measure.
    for start, goal in random_endpoints(map_, 10, seed=3, clearance_m=clearance_m):
        prepared.check_endpoint("start", start)
        prepared.check_endpoint("goal", goal)


def test_too_close_to_a_held_obstacle_says_what_it_holds() -> None:
    prepared = prepare(_shed(1.0), 1.5)
    with pytest.raises(NoRouteError, match=r"less the 1 m its polygon already holds \(0.5 m\)"):
        prepared.check_endpoint("start", (-0.2, 5.0))


def test_a_geojson_map_keeps_circles_and_what_its_obstacles_hold(tmp_path: Path) -> None:
    map_ = _shed(1.0)
    save_map(map_, tmp_path / "m.geojson")
    again = load_map(tmp_path / "m.geojson")
    assert [(o.id, o.inflated_m) for o in again.obstacles] == [("shed", 1.0), ("pole", 1.0)]
    pole = again.obstacle("pole").circle
    assert pole is not None and pole.radius_m == 3.0
    assert math.dist(pole.center, (30.0, 5.0)) < 1e-6
    save_map(again, tmp_path / "m.plan")
    assert [o.inflated_m for o in load_map(tmp_path / "m.plan").obstacles] == [1.0, 1.0]


def test_a_bad_mark_is_named() -> None:
    from rover_nfs.maps.geojson import parse_geojson

    data = {"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {"role": "obstacle", "clearance_m": -1},
        "geometry": {"type": "Polygon", "coordinates": [[[149.0, -35.0], [149.0001, -35.0],
                                                         [149.0001, -35.0001]]]}}]}
    with pytest.raises(MapError, match=r"features\[0\]\.properties\.clearance_m"):
        parse_geojson(data)
    with pytest.raises(MapError, match="inflated_m"):
        Obstacle("x", _shed(0.0).obstacles[0].polygon, inflated_m=math.nan)


def test_a_fence_written_again_from_its_own_file_is_the_same_fence(
        written: Path, capsys: pytest.CaptureFixture[str]) -> None:
    again = written / "again.plan"
    assert main(["mission", str(written / "x.plan"), "--clearance", CLEARANCE, "--fence",
                 "--sd-fence", "4", "-o", str(again)]) == ExitCode.OK
    capsys.readouterr()
    first, second = (load_plan(path).fence for path in (written / "x.plan", again))
    assert first is not None and second is not None
    assert len(first.polygons) == len(second.polygons)
    frame = LocalFrame(ORIGIN)

    def local(vertices: tuple[tuple[float, float], ...]) -> Any:
        from shapely.geometry import Polygon

        return Polygon([frame.to_local(lat, lon) for lat, lon in vertices])

    for a, b in zip(first.polygons, second.polygons, strict=True):
        # Grown by the rounding margin (2 cm) again, not by the clearance (1.5 m).
        assert local(a.vertices).hausdorff_distance(local(b.vertices)) < 0.05, a.name


def test_a_fence_simplified_to_fit_says_the_least_it_holds() -> None:
    from rover_nfs.maps.model import circle_polygon
    from rover_nfs.mission.build import fit_map_fence

    # Three nearly round obstacles of 48 vertices do not fit ArduPilot's 672 bytes: some
    # become circles, which hold at least the clearance less the tolerance (half of it).
    trees = [circle_polygon((x, 0.0), 3.0, sides=48, circumscribe=True) for x in (0, 20, 40)]
    map_ = Map.create(trees, boundary=[(-20, -20), (60, -20), (60, 20), (-20, 20)],
                      origin=ORIGIN)
    fitted = fit_map_fence(map_, clearance_m=2.0, frame=LocalFrame(ORIGIN))
    assert fitted.changes and fitted.fence.circles
    assert fitted.fence.clearance_m == 1.0
    as_drawn = fit_map_fence(Map.create(trees[:1], origin=ORIGIN), clearance_m=2.0,
                             frame=LocalFrame(ORIGIN))
    assert not as_drawn.changes and as_drawn.fence.clearance_m == pytest.approx(1.96)
