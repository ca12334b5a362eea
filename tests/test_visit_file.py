"""``--visit FILE``'s reader: the goals of a mission (QGC WPL as Mission Planner writes it, a
``.plan`` as QGroundControl writes it), a GeoJSON (written by json), a KML (written by fastkml)
and a CSV (written by csv), with the speed each gives, and a clear error for every bad file."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest

from rover_nfs.errors import InputError
from rover_nfs.mission.visit_file import VisitPoint, load_visit, loads_visit

HOME = (-35.363261, 149.165230)
A = (-35.36308, 149.16567)
B = (-35.3627, 149.1660)
C = (-35.36236, 149.16545)


def mission_planner_waypoints(rows: list[tuple[int, int, float, float, float, float]]) -> str:
    """QGC WPL 110 as Mission Planner writes it: tabs, ``%.8f`` params and positions, home at
    line 0 with current=1 in frame 0, the rest in frame 3 (DO items in frame 0 too)."""
    lines = ["QGC WPL 110"]
    for seq, (frame, command, p1, p2, lat, lon) in enumerate(rows):
        current = 1 if seq == 0 else 0
        fields = [str(seq), str(current), str(frame), str(command), f"{p1:.8f}", f"{p2:.8f}",
                  "0.00000000", "0.00000000", f"{lat:.8f}", f"{lon:.8f}", "100.000000", "1"]
        lines.append("\t".join(fields))
    return "\r\n".join(lines) + "\r\n"  # Mission Planner writes Windows line ends


def test_a_mission_planner_file_gives_its_positioned_waypoints_with_their_speeds() -> None:
    text = mission_planner_waypoints([
        (0, 16, 0, 0, *HOME),            # home: the start, not a goal
        (0, 178, 1, 2.5, 0, 0),          # DO_CHANGE_SPEED 2.5 m/s
        (3, 16, 0, 0, *A),
        (3, 19, 5, 0, *B),               # NAV_LOITER_TIME: a place to visit
        (0, 178, 1, -1, 0, 0),           # speed -1: "no change", as Rover ignores it
        (0, 177, 2, 1, 0, 0),            # DO_JUMP: not a place
        (3, 16, 0, 0, 0, 0),             # at 0, 0: "where the vehicle is"
        (0, 178, 1, 4, 0, 0),
        (3, 82, 0, 0, *C),               # NAV_SPLINE_WAYPOINT
        (0, 20, 0, 0, 0, 0),             # RETURN_TO_LAUNCH: no position
    ])
    points = loads_visit(text, source="survey.waypoints")
    assert [p.position for p in points] == [A, B, C]
    assert all(p.in_degrees for p in points)
    assert [p.speed_m_s for p in points] == [2.5, 2.5, 4.0]
    assert [p.where for p in points] == ["mission item 2", "mission item 3", "mission item 8"]
    assert [p.line for p in points] == [4, 5, 10]  # line 1 is the header, line 2 home


def qgc_plan(items: list[dict[str, object]]) -> str:
    """A ``.plan`` as QGroundControl 4 writes it (its keys, four-space indent)."""
    return json.dumps({
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 2, "firmwareType": 3, "globalPlanAltitudeMode": 1, "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [*HOME, 584],
            "vehicleType": 10, "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }, indent=4)


def qgc_item(jump_id: int, command: int, params: list[float | None], frame: int = 3
             ) -> dict[str, object]:
    return {"AMSLAltAboveTerrain": None, "Altitude": params[6], "AltitudeMode": 1,
            "autoContinue": True, "command": command, "doJumpId": jump_id, "frame": frame,
            "params": params, "type": "SimpleItem"}


def test_a_qgroundcontrol_plan_gives_its_waypoints_and_speeds() -> None:
    text = qgc_plan([
        qgc_item(1, 16, [0, 0, 0, None, *A, 0]),
        qgc_item(2, 178, [1, 1.5, -1, 0, 0, 0, 0], frame=2),
        qgc_item(3, 16, [0, 0, 0, None, *B, 0]),
        qgc_item(4, 16, [0, 0, 0, None, *C, 0]),
    ])
    points = loads_visit(text, source="stops.plan")
    assert [p.position for p in points] == [A, B, C]
    assert [p.speed_m_s for p in points] == [None, 1.5, 1.5]
    assert [p.where for p in points] == ["mission.items[0]", "mission.items[2]",
                                         "mission.items[3]"]


def test_geojson_points_are_goals_and_a_maps_start_and_obstacles_are_not() -> None:
    def feature(geometry: dict[str, object], **properties: object) -> dict[str, object]:
        return {"type": "Feature", "properties": properties, "geometry": geometry}

    text = json.dumps({"type": "FeatureCollection", "features": [
        feature({"type": "Point", "coordinates": [HOME[1], HOME[0]]}, role="start"),
        feature({"type": "Polygon", "coordinates": [[[149.1, -35.3], [149.2, -35.3],
                                                     [149.2, -35.4], [149.1, -35.3]]]},
                role="obstacle"),
        feature({"type": "Point", "coordinates": [A[1], A[0]]}, name="pump", speed_m_s=1.2),
        feature({"type": "MultiPoint", "coordinates": [[B[1], B[0]], [C[1], C[0], 3.0]]}),
    ]})
    points = loads_visit(text)
    assert [p.position for p in points] == [A, B, C]
    assert [p.name for p in points] == ["pump", None, None]
    assert [p.speed_m_s for p in points] == [1.2, 1.2, 1.2]  # kept until another is given
    assert points[0].label == "features[2] ('pump')"
    assert points[2].where == "features[3].geometry.coordinates[1]"


def test_kml_placemarks_with_points_are_goals(tmp_path: Path) -> None:
    import pygeoif.geometry as geo
    from fastkml import Document, Folder, Placemark, kml
    from fastkml.data import Data, ExtendedData

    def placemark(name: str, point: tuple[float, float], speed: str | None = None
                  ) -> Placemark:
        extended = None if speed is None else ExtendedData(
            elements=[Data(name="speed_m_s", value=speed)])
        return Placemark(name=name, geometry=geo.Point(point[1], point[0]),
                         extended_data=extended)

    line = Placemark(name="fence line", geometry=geo.LineString([(149.1, -35.3),
                                                                  (149.2, -35.3)]))
    document = kml.KML(features=[Document(name="stops", features=[
        placemark("pump", A, "2"), line,
        Folder(name="far", features=[placemark("tree", B), placemark("gate", C, "0.5")]),
    ])])
    path = tmp_path / "stops.kml"
    path.write_text(document.to_string(prettyprint=True), encoding="utf-8")
    points = load_visit(path)
    assert [p.position for p in points] == [pytest.approx(A), pytest.approx(B),
                                            pytest.approx(C)]
    assert [p.name for p in points] == ["pump", "tree", "gate"]
    assert [p.speed_m_s for p in points] == [2.0, 2.0, 0.5]
    assert [p.where for p in points] == ["Placemark 1", "Placemark 3", "Placemark 4"]
    assert all(p.line is not None and p.line > 1 for p in points)


def write_csv(rows: list[list[object]]) -> str:
    out = io.StringIO()
    csv.writer(out).writerows(rows)
    return out.getvalue()


def test_a_csv_of_lat_lon_with_speeds_and_names() -> None:
    text = write_csv([["name", "lat", "lon", "speed_m_s"], ["pump", *A, 1.5], [],
                      ["tree, old", *B, ""], ["gate", *C, 3]])
    points = loads_visit(text)
    assert points == (
        VisitPoint(A, True, "line 2", 2, name="pump", speed_m_s=1.5),
        VisitPoint(B, True, "line 4", 4, name="tree, old", speed_m_s=1.5),
        VisitPoint(C, True, "line 5", 5, name="gate", speed_m_s=3.0),
    )


def test_a_csv_of_x_y_is_in_the_maps_metres() -> None:
    points = loads_visit(write_csv([[" Y ", "X"], [20, 40], [-5.5, 100]]))
    assert [(p.position, p.in_degrees) for p in points] == [((40.0, 20.0), False),
                                                          ((100.0, -5.5), False)]


BAD_FILES = {
    "empty": (" \n\n", "line 1: the file is empty"),
    "no-goals-mission": (mission_planner_waypoints([(0, 16, 0, 0, *HOME), (0, 20, 0, 0, 0, 0)]),
                         "no goals in it"),
    "no-goals-geojson": (json.dumps({"type": "FeatureCollection", "features": []}),
                         "no goals in it"),
    "header-unknown-column": ("lat,lon,speed\n1,2,3\n", "line 1: not a known column"),
    "header-no-pair": ("name,speed_m_s\na,1\n", "line 1: the header needs lat,lon"),
    "header-both-pairs": ("lat,lon,x,y\n1,2,3,4\n", "the header needs lat,lon"),
    "header-half-pair": ("lat,name\n1,a\n", "the header has no lon column beside lat"),
    "header-twice": ("lat,lon,lat\n1,2,3\n", "a column named twice"),
    "not-a-number": ("x,y\n1,2\n3,abc\n", "line 3: y: expected a number (got 'abc')"),
    "not-finite": ("x,y\nnan,2\n", "line 2: x: expected a finite number (got 'nan')"),
    "row-length": ("x,y\n1,2,3\n", "line 2: expected 2 values"),
    "latitude": ("lat,lon\n95,5\n", "line 2: lat: latitude must be within [-90, 90]"),
    "xy-beyond-limit": ("x,y\n10,20\n60000,0\n", "line 3: x,y: point is 60 km from"),
    "csv-speed": ("x,y,speed_m_s\n1,2,45\n", "line 2: speed_m_s: must be within 0.05..30"),
    "mission-speed": (mission_planner_waypoints([(0, 16, 0, 0, *HOME), (0, 178, 1, 45, 0, 0),
                                                 (3, 16, 0, 0, *A)]),
                      "line 3: mission item 1 param2 (speed): must be within 0.05..30"),
    "mission-local-frame": (mission_planner_waypoints([(0, 16, 0, 0, *HOME),
                                                       (1, 16, 0, 0, 5, 5)]),
                            "line 3: mission item 1: MAV_CMD_NAV_WAYPOINT in frame 1"),
    "mission-bad-line": ("QGC WPL 110\n0\t1\t0\t16\t0\t0\n", "line 2: expected 12"),
    "json": ('{"type": "FeatureCollection",\n "features": [}', "line 2: not valid JSON"),
    "geojson-type": (json.dumps({"type": "Topology"}), "expected a GeoJSON FeatureCollection"),
    "geojson-position": (json.dumps({"type": "Feature", "properties": {}, "geometry": {
        "type": "Point", "coordinates": [-35.36, 149.16]}}), "looks written [lat, lon]"),
    "geojson-speed": (json.dumps({"type": "Feature", "properties": {"speed_m_s": "fast"},
                                  "geometry": {"type": "Point", "coordinates": [5, 52]}}),
                      "properties.speed_m_s: expected a number of m/s (got 'fast')"),
    "kml-xml": ("<kml><Placemark>\n<name>a</name>", "line 2: not valid XML (KML)"),
}


@pytest.mark.parametrize("text, message", BAD_FILES.values(), ids=BAD_FILES.keys())
def test_a_bad_file_is_an_error_naming_the_file_the_place_and_the_value(
        text: str, message: str) -> None:
    with pytest.raises(InputError) as caught:
        loads_visit(text, source="goals.txt")
    assert str(caught.value).startswith("goals.txt: ")
    assert message in str(caught.value)


def test_a_missing_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nowhere\.csv: no such file"):
        load_visit(tmp_path / "nowhere.csv")
