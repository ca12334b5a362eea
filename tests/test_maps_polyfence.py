"""Polyfence files (QGC WPL 110 fence items, and the legacy ``lat lon`` format) as maps: files
written by pymavlink's own fence savers and in MAVProxy's exact layout, read back by them,
round trips, and every error naming the file, the line and the value."""

from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import pytest
from pymavlink import mavutil, mavwp
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.main import main
from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps import polyfence
from rover_nfs.maps.io import load_map, save_map
from rover_nfs.maps.model import Circle, Map, Obstacle, make_polygon
from rover_nfs.maps.polyfence import is_polyfence, parse_polyfence

ORIGIN = GeoOrigin(-35.363261, 149.16523, 0.0)
FRAME = LocalFrame(ORIGIN)


def latlon(x_east_m: float, y_north_m: float) -> tuple[float, float]:
    lat, lon = FRAME.to_latlon(x_east_m, y_north_m)
    return float(lat), float(lon)


def square(cx: float, cy: float, half_m: float) -> list[tuple[float, float]]:
    return [latlon(cx + dx * half_m, cy + dy * half_m)
            for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]


def fence_item(command: int, param1: float, lat_deg: float, lon_deg: float
               ) -> mavlink2.MAVLink_mission_item_message:
    """A fence item as MAVProxy holds one it downloaded (``wp_from_mission_item_int``: a
    MISSION_ITEM in degrees, frame 0 as ArduPilot sends them)."""
    return mavlink2.MAVLink_mission_item_message(
        1, 1, 0, mavutil.mavlink.MAV_FRAME_GLOBAL, command, 0, 0, param1, 0, 0, 0,
        lat_deg, lon_deg, 0, mavutil.mavlink.MAV_MISSION_TYPE_FENCE)


def mavproxy_fence_file(path: Path) -> Path:
    """What MAVProxy's ``fence save`` writes: pymavlink's fence loader's own ``save``."""
    loader = mavwp.MissionItemProtocol_Fence()
    boundary = square(0, 0, 100)
    shed = square(30, 20, 5)[:3]
    for vertex in boundary:
        loader.add(fence_item(5001, len(boundary), *vertex))
    for vertex in shed:
        loader.add(fence_item(5002, len(shed), *vertex))
    loader.add(fence_item(5004, 4.5, *latlon(-40, -30)))
    loader.add(fence_item(5000, 0, *latlon(0, 0)))
    loader.save(str(path))
    return path


@pytest.fixture
def mavlink2_dialect(monkeypatch):
    """pymavlink's fence loader reads files only with the MAVLink 2 dialect selected."""
    monkeypatch.setattr(mavutil, "mavlink", mavlink2)
    monkeypatch.setattr(mavutil, "mavlink20", lambda: True)


def bad(text: str, source: str = "fence.waypoints") -> MapError:
    with pytest.raises(MapError) as caught:
        parse_polyfence(text, source=source)
    assert caught.value.source == source
    return caught.value


def wpl(*rows: str) -> str:
    return "QGC WPL 110\n" + "".join(row + "\n" for row in rows)


def row(index: int, command: int, param1: float, lat_lon: tuple[float, float],
        frame: int = 0) -> str:
    return "\t".join(map(str, (index, 0, frame, command, param1, 0, 0, 0, *lat_lon, 0, 0)))


def test_doctests() -> None:
    import doctest
    assert doctest.testmod(polyfence).failed == 0


def test_mavproxy_fence_save_is_read_as_the_map(tmp_path: Path) -> None:
    path = mavproxy_fence_file(tmp_path / "fence.txt")
    text = path.read_text()
    assert text.startswith("QGC WPL 110\n0\t0\t0\t5001\t4.000000\t")  # MAVProxy's %f layout
    m = load_map(path)
    assert m.boundary is not None
    assert m.boundary.area == pytest.approx(200 * 200, rel=1e-3)  # six decimals: 11 cm
    shed, pole = m.obstacles
    assert shed.id == "exclusion-polygon-1" and shed.circle is None
    assert len(shed.polygon.exterior.coords) == 3 + 1
    assert pole.id == "exclusion-circle-1" and pole.circle is not None
    assert pole.circle.radius_m == 4.5
    assert pole.circle.center == pytest.approx((-40, -30), abs=0.2)
    assert m.origin is not None and m.origin.lat_deg == pytest.approx(ORIGIN.lat_deg, abs=1e-6)
    assert m.origin_source == "the centre of the fence zones' bounding box, at altitude 0"
    assert any(note.startswith("the fence's return point (lat -35.3632610") for note in m.notes)


def local(latlons: list[tuple[float, float]]):
    """The polygon of ``latlons`` in the test's local frame."""
    return make_polygon([tuple(map(float, FRAME.to_local(lat, lon))) for lat, lon in latlons],
                        "test")


def corners(polygon) -> list[tuple[float, float]]:
    return [(x, y) for x, y in list(polygon.exterior.coords)[:-1]]


def test_written_fence_is_read_by_pymavlinks_fence_loader(tmp_path: Path,
                                                          mavlink2_dialect) -> None:
    m = Map.create([Obstacle("shed", local(square(30, 20, 5))),
                    Obstacle.of_circle("pole", Circle((-40.0, -30.0), 4.5))],
                   boundary=local(square(0, 0, 100)), origin=ORIGIN)
    path = tmp_path / "fence.waypoints"
    save_map(m, path)
    loader = mavwp.MissionItemProtocol_Fence()
    loader.load(str(path))  # what MAVProxy's ``fence load`` does before it uploads
    items = [loader.item(i) for i in range(loader.count())]
    assert [w.command for w in items] == [5001] * 4 + [5002] * 4 + [5004]
    assert [w.param1 for w in items] == [4.0] * 8 + [4.5]
    assert {w.frame for w in items} == {0}
    written = [latlon(x, y) for x, y in [*corners(m.boundary), *corners(m.obstacles[0].polygon),
                                         (-40.0, -30.0)]]
    got = [c for w in items for c in (w.x, w.y)]
    assert got == pytest.approx([c for p in written for c in p], abs=1e-9)
    assert [o.id for o in load_map(path).obstacles] == ["shed", "pole"]  # names: comments


@pytest.mark.parametrize("boundary_circle", [False, True])
def test_round_trip_keeps_shapes_names_and_circles(tmp_path: Path, boundary_circle: bool) -> None:
    m = Map.create(
        [Obstacle("shed", local(square(30, 20, 5))),
         Obstacle.of_circle("pole 2", Circle((-40.0, -30.0), 4.5)),
         Obstacle("pond", make_polygon([(-60, 40), (-20, 45), (-30, 70)], "test"))],
        boundary=None if boundary_circle else local(square(0, 0, 100)),
        boundary_circle=Circle((0.0, 0.0), 95.0) if boundary_circle else None,
        origin=ORIGIN)
    path = tmp_path / "fence.waypoints"
    save_map(m, path)
    again = load_map(path)
    # The origin rides in a comment: the map reads back in the same local frame.
    assert again.origin == ORIGIN and again.origin_source == "the origin comment, line 2"
    shift = LocalFrame(again.origin)

    def same(a, b) -> None:  # a in m's frame, b in again's: compared in degrees
        for (xa, ya), (xb, yb) in zip(corners(a), corners(b), strict=True):
            la, lo = FRAME.to_latlon(xa, ya)
            lb, lob = shift.to_latlon(xb, yb)
            assert (float(lb), float(lob)) == pytest.approx((float(la), float(lo)), abs=1e-7)

    # Polygons first, then circles, as the file holds them (ArduPilot's order too).
    assert [o.id for o in again.obstacles] == ["shed", "pond", "pole 2"]
    for after in again.obstacles:
        before = m.obstacle(after.id)
        same(before.polygon, after.polygon)
        assert (before.circle is None) == (after.circle is None)
    pole = again.obstacle("pole 2").circle
    assert pole is not None and pole.radius_m == 4.5
    assert tuple(map(float, shift.to_latlon(*pole.center))) == pytest.approx(
        latlon(-40.0, -30.0), abs=1e-9)
    if boundary_circle:
        assert again.boundary_circle is not None and again.boundary_circle.radius_m == 95.0
    assert m.boundary is not None and again.boundary is not None
    same(m.boundary, again.boundary)


def test_mission_planner_home_row_is_the_origin() -> None:
    home = latlon(5, 5)
    text = wpl(row(0, 16, 0, home, frame=0), *[row(i + 1, 5001, 4, p) for i, p in
                                               enumerate(square(0, 0, 50))])
    m = parse_polyfence(text)
    assert m.origin is not None and (m.origin.lat_deg, m.origin.lon_deg) == home
    assert m.origin_source == "the home row, line 2"
    assert m.boundary is not None and m.boundary.area == pytest.approx(100 * 100, rel=1e-6)


def test_several_inclusion_polygons_are_their_intersection() -> None:
    rows = [row(i, 5001, 4, p) for i, p in enumerate(square(0, 0, 50))]
    rows += [row(4 + i, 5001, 4, p) for i, p in enumerate(square(50, 0, 50))]
    m = parse_polyfence(wpl(*rows))
    assert m.boundary is not None and m.boundary.area == pytest.approx(50 * 100, rel=1e-6)
    assert m.notes == ("the boundary is the intersection of the 2 inclusion zones (line 2 "
                       "(the inclusion polygon of lines 2-5), line 6 (the inclusion polygon "
                       "of lines 6-9)): ArduPilot keeps the vehicle inside all of them",)


def test_legacy_fence_file_as_pymavlink_writes_and_reads_it(tmp_path: Path,
                                                             mavlink2_dialect) -> None:
    old = mavwp.MAVFenceLoader()
    old.add_latlon(*latlon(0, 0))  # the return point
    boundary = square(0, 0, 60)
    for lat, lon in [*boundary, boundary[0]]:  # closed by repeating the first vertex
        old.add_latlon(lat, lon)
    path = tmp_path / "fence.txt"
    old.save(str(path))
    m = load_map(path)
    assert m.boundary is not None and m.boundary.area == pytest.approx(120 * 120, rel=1e-3)
    assert m.notes[0] == ("a legacy fence file: its first point is the return point, the "
                          "others one inclusion polygon")
    # pymavlink turns the same file into the same polygon items.
    new = mavwp.MissionItemProtocol_Fence()
    new.load(str(path))
    items = [new.item(i) for i in range(new.count())]
    assert [w.command for w in items] == [5000] + [5001] * 4
    assert {w.param1 for w in items[1:]} == {4}


@pytest.mark.parametrize(("text", "line", "field", "words"), [
    (wpl("0\t0\t0\t5001\t4\t0\t0\t0\t-35.3\t149.1\t0"), 2, None, "12 tab-separated fields"),
    (wpl(row(0, 5001, 2.5, (-35.3, 149.1))), 2, "param1", "whole number, at least 3"),
    (wpl(row(0, 5002, 4, (-35.3631, 149.1652)), row(1, 5002, 4, (-35.3632, 149.1652)),
         row(2, 5002, 4, (-35.3632, 149.1653)), row(3, 5004, 3, (-35.3632, 149.1653))),
     5, "command", "has 4 vertices (param1) but only 3 rows of them follow"),
    (wpl(row(0, 5002, 4, (-35.3631, 149.1652)), row(1, 5002, 4, (-35.3632, 149.1652))),
     2, "param1", "the file ends after 2"),
    (wpl(row(0, 5004, 0, (-35.3, 149.1))), 2, "param1", "radius (param1)"),
    (wpl(row(0, 5004, 5, (-353632610.0, 149.1))), 2, "x/latitude", "degrees times 1e7"),
    (wpl(row(0, 5004, 5, (-35.3, 149.1), frame=1)), 2, "frame", "global"),
    (wpl(row(0, 16, 0, (-35.3, 149.1)), row(1, 16, 0, (-35.3, 149.1))), 3, "command",
     "a mission, not a map"),
    (wpl(row(0, 5000, 0, (-35.3, 149.1)), row(1, 5000, 0, (-35.3, 149.1))), 3, "command",
     "second fence return point"),
])
def test_bad_rows_name_the_line_field_and_value(text: str, line: int, field: str | None,
                                                words: str) -> None:
    err = bad(text)
    assert (err.line, err.field) == (line, field)
    assert words in err.reason
    assert str(err).startswith(f"fence.waypoints: line {line}")


def test_self_intersecting_zone_names_its_lines_and_the_crossing_in_degrees() -> None:
    bow_tie = [latlon(0, 0), latlon(10, 10), latlon(10, 0), latlon(0, 10)]
    err = bad(wpl(*[row(i, 5002, 4, p) for i, p in enumerate(bow_tie)]))
    assert err.line == 2 and err.field == "the exclusion polygon of lines 2-5"
    assert "self-intersection at lat -35.36321" in err.reason


def test_inclusion_zones_with_nothing_in_common_are_an_error() -> None:
    rows = [row(i, 5001, 4, p) for i, p in enumerate(square(0, 0, 10))]
    rows.append(row(4, 5003, 5, latlon(100, 0)))
    err = bad(wpl(*rows))
    assert err.line == 2 and "have no ground in common" in err.reason
    assert "line 6 (inclusion circle)" in err.reason


def test_a_vertex_far_out_names_its_line() -> None:
    rows = [row(0, 16, 0, latlon(0, 0))]  # a home row: the origin
    rows += [row(i + 1, 5002, 4, p) for i, p in enumerate(square(0, 0, 10))]
    rows[3] = row(3, 5002, 4, (-30.0, 149.16523))
    err = bad(wpl(*rows))
    assert (err.line, err.field) == (5, "x/latitude, y/longitude")
    assert "(lat -30.0000000, lon 149.1652300) is 596.4 km from the map origin" in err.reason


def test_legacy_errors() -> None:
    assert bad("-35.1 149.1\n-35.2 149.1\n").reason.startswith("a legacy fence file needs")
    points = ["-35.0 149.0", "-35.1 149.1", "-35.2 149.1", "-35.2 149.2", "-35.1 149.2"]
    err = bad("\n".join(points) + "\n")
    assert err.line == 5 and "repeat the polygon's first vertex (line 2)" in err.reason
    assert bad("-35.0 149.0\n-35.1 x\n").line == 2


def test_detection_tells_fences_from_missions() -> None:
    assert is_polyfence(wpl(row(0, 5003, 5, (-35.3, 149.1))))
    assert not is_polyfence(wpl(row(0, 16, 0, (-35.3, 149.1)), row(1, 16, 0, (-35.3, 149.1))))
    assert not is_polyfence('{"fileType": "Plan"}')


def test_cli_plans_around_a_fence_file(tmp_path: Path, capsys) -> None:
    path = mavproxy_fence_file(tmp_path / "fence.waypoints")
    start, goal = latlon(20, 20), latlon(40, 20)  # the shed stands between them
    code = main(["plan", str(path), "--start-latlon", f"{start[0]},{start[1]}",
                 "--goal-latlon", f"{goal[0]},{goal[1]}", "--clearance", "1", "--json"])
    assert code == ExitCode.OK
    out = json.loads(capsys.readouterr().out)
    length_m = out["length_m"]
    assert length_m > 20.0 + 0.5  # around the shed, not through it
    assert all(math.isfinite(v) for p in out["points"] for v in p)


def test_cli_bad_fence_file_is_exit_3(tmp_path: Path, capsys) -> None:
    path = tmp_path / "fence.waypoints"
    path.write_text(textwrap.dedent(wpl(row(0, 5001, 2.5, (-35.3, 149.1)))))
    assert main(["plan", str(path), "--goal", "0,0"]) == ExitCode.BAD_INPUT
    err = capsys.readouterr().err
    assert f"{path}: line 2: param1:" in err and "Traceback" not in err


def test_a_home_row_of_zeros_is_no_origin() -> None:
    rows = [row(0, 16, 0, (0.0, 0.0))] + [row(i + 1, 5001, 4, p)
                                           for i, p in enumerate(square(0, 0, 50))]
    m = parse_polyfence(wpl(*rows))
    assert m.origin_source == "the centre of the fence zones' bounding box, at altitude 0"


def test_a_bad_origin_comment_names_its_line() -> None:
    err = bad(wpl("# origin -35.3 east", row(0, 5004, 5, (-35.3, 149.1))))
    assert err.line == 2 and "'# origin LAT LON ALT_M'" in err.reason


def test_mission_planners_layout_a_home_line_then_rows_in_its_alt_frame() -> None:
    # FlightPlanner.savewaypoints: the home line "0 1 0 16 0 0 0 0 lat lon alt 1" (six
    # decimals), then each row numbered from 1 in the alt-mode frame (3: relative), params and
    # positions with eight decimals, autocontinue 1.
    home = latlon(0, 0)
    lines = ["QGC WPL 110",
             f"0\t1\t0\t16\t0\t0\t0\t0\t{home[0]:.6f}\t{home[1]:.6f}\t584.000000\t1"]
    for i, (lat, lon) in enumerate(square(10, 10, 5), start=1):
        lines.append("\t".join([str(i), "0", "3", "5002", f"{4:.8f}", *[f"{0:.8f}"] * 3,
                                f"{lat:.8f}", f"{lon:.8f}", f"{0:.6f}", "1"]))
    m = parse_polyfence("\n".join(lines) + "\n")
    assert m.origin is not None and m.origin.alt_m == 584.0
    assert m.origin_source == "the home row, line 2"
    (shed,) = m.obstacles
    assert shed.polygon.area == pytest.approx(100.0, rel=1e-3)  # eight decimals: 1 mm
    assert shed.polygon.centroid.coords[0] == pytest.approx((10, 10), abs=0.1)  # home: 6


def test_ardupilots_own_autotest_fence_file_is_read() -> None:
    # Tools/autotest/ArduRover_Tests/PolyFenceObjectAvoidanceAuto, in the ArduPilot tree
    # above $ARDUPILOT_SITL_BIN's build/ (opt-in: the tree is not part of this project).
    import os

    binary = os.environ.get("ARDUPILOT_SITL_BIN")
    if not binary:
        pytest.skip("set ARDUPILOT_SITL_BIN to an ArduPilot build to read its autotest fence")
    path = (Path(binary).resolve().parents[3] / "Tools/autotest/ArduRover_Tests"
            / "PolyFenceObjectAvoidanceAuto/rover-path-planning-fence.txt")
    if not path.exists():
        pytest.skip(f"{path} is not there")
    m = load_map(path)
    assert m.boundary is not None and len(m.boundary.exterior.coords) == 19 + 1
    polygon, circle = m.obstacles
    assert (polygon.id, len(polygon.polygon.exterior.coords)) == ("exclusion-polygon-1", 5)
    assert circle.circle is not None and circle.circle.radius_m == 20.0
    assert m.boundary.area == pytest.approx(68_900, rel=0.01)  # 6.89 ha
