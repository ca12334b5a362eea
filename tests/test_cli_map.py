"""``rover-nfs map check`` and ``map convert``: what is read, said; what a format loses, said."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rover_nfs.cli.main import main
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps import load_map, save_map
from rover_nfs.maps.model import Circle, Map, Obstacle


def test_check_lists_obstacles_by_name_with_the_frame(capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    assert main(["map", "check", "example:field"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("map example:field: 30 obstacles, a boundary\n")
    assert "  crate-1: polygon of 4 vertices, 132.1 m², at x 89.9, y 67.0 (lat -35.36" in out
    assert "  crate-20: " in out and "  crate-21: " not in out
    assert "... and 10 more (--all lists every one)" in out
    assert 'origin: lat -35.3632610, lon 149.1652300, alt 584.00 m ("origin" in the file)' in out
    assert "planning at clearance 1 m: nothing merged or changed" in out
    assert main(["map", "check", "example:field", "--all"]) == 0
    assert "  crate-30: " in capsys.readouterr().out


def test_check_says_what_planning_merges_and_shows_circles(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    field = Map.create(
        [Obstacle("shed", Map.create([[(0, 0), (4, 0), (4, 4), (0, 4)]]).obstacles[0].polygon),
         Obstacle("tank", Map.create([[(5, 0), (9, 0), (9, 4), (5, 4)]]).obstacles[0].polygon),
         Obstacle.of_circle("pole", Circle((30.0, 0.0), 2.0))],
        boundary_circle=Circle((10.0, 0.0), 60.0), origin=GeoOrigin(52.0, 5.0))
    path = tmp_path / "yard.plan"
    save_map(field, path)
    assert main(["map", "check", str(path), "--clearance", "1"]) == 0
    out = capsys.readouterr().out
    assert f"map {path} (qgc-plan): 3 obstacles (1 circle), a boundary" in out
    assert "boundary: circle, radius 60 m, around x 10.0, y 0.0 (lat 52.0000000" in out
    assert "  exclusion-circle-1: circle, radius 2 m, 12.6 m², at x 30.0, y 0.0" in out
    # 1 m apart: at a clearance of 1 m each side they touch, and are planned as one.
    assert "planning at clearance 1 m: " in out and "merged" in out
    assert main(["map", "check", str(path), "--clearance", "0.2", "--json"]) == 0
    described = json.loads(capsys.readouterr().out)
    assert described["format"] == "qgc-plan" and described["circles"] == 2
    assert described["planning"]["changes"] == []
    assert [o["shape"] for o in described["obstacles"]] == ["polygon", "polygon", "circle"]


def test_check_of_a_boundary_that_leaves_no_room_says_so(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "strip.json"
    save_map(Map.create([], boundary=[(0, 0), (10, 0), (10, 1), (0, 1)]), path)
    assert main(["map", "check", str(path), "--clearance", "2"]) == 0
    assert "planning at clearance 2 m: the boundary leaves no room" in capsys.readouterr().out


def test_convert_reads_back_and_says_what_the_format_does_not_keep(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_geojson, out_plan = tmp_path / "f.geojson", tmp_path / "f.plan"
    assert main(["map", "convert", "example:field", str(out_geojson)]) == 0
    said = capsys.readouterr().out
    assert f"wrote {out_geojson} (geojson): 30 obstacles, a boundary" in said
    assert "read back: the same map" in said
    assert load_map(out_geojson).obstacles[0].id == "crate-1"
    assert main(["map", "convert", str(out_geojson), str(out_plan)]) == 0
    said = capsys.readouterr().out
    assert "does not keep: the goal; the names of 30 obstacles" in said


def test_convert_to_a_geographic_format_needs_an_origin(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    local = tmp_path / "paddock.json"
    save_map(Map.create([[(0, 0), (2, 0), (2, 2)]], start=(-5, 0), goal=(5, 0)), local)
    assert main(["map", "convert", str(local), str(tmp_path / "p.geojson")]) == 3
    err = capsys.readouterr().err
    assert "origin" in err and "Traceback" not in err
    assert main(["map", "convert", str(local), str(tmp_path / "p.geojson"),
                 "--origin", "52.0,5.0"]) == 0
    assert "read back: the same map" in capsys.readouterr().out
    assert load_map(tmp_path / "p.geojson").origin == GeoOrigin(52.0, 5.0)


def test_bad_files_and_formats_are_clean_errors(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.geojson"
    bad.write_text('{"type": "FeatureCollection", "features": [}')
    assert main(["map", "check", str(bad)]) == 3
    err = capsys.readouterr().err
    assert str(bad) in err and "line 1" in err and "Traceback" not in err
    assert main(["map", "convert", "example:field", str(tmp_path / "f.dxf")]) == 3
    assert "cannot tell the map format from the extension" in capsys.readouterr().err
    assert main(["map", "convert", "example:field", str(tmp_path / "f.x"), "--to", "dxf"]) == 2
    assert "invalid choice: 'dxf'" in capsys.readouterr().err


def test_convert_to_a_polyfence_file_reads_back_the_same_map(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fence.waypoints"
    assert main(["map", "convert", "example:field", str(out), "--origin",
                 "-35.363261,149.16523"]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out} (polyfence):" in printed
    # A fence holds no start or goal; the rest (its origin rides in a comment) is kept.
    assert f"note: read back, {out} does not keep: the start; the goal\n" in printed
    assert out.read_text().startswith(
        "QGC WPL 110\n# origin -35.363261 149.16523 0.0\n# boundary\n0\t0\t0\t5001\t")
    assert main(["map", "check", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["format"] == "polyfence"


def test_convert_matches_obstacles_read_back_in_another_order(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A .plan keeps circles apart from polygons: the circle comes back after the shed.
    field = Map.create(
        [Obstacle.of_circle("pole", Circle((30.0, 0.0), 2.0)),
         Obstacle("shed", Map.create([[(0, 0), (4, 0), (4, 4), (0, 4)]]).obstacles[0].polygon)],
        boundary=[(-50, -50), (50, -50), (50, 50), (-50, 50)], origin=GeoOrigin(52.0, 5.0))
    source = tmp_path / "yard.geojson"
    save_map(field, source)
    assert main(["map", "convert", str(source), str(tmp_path / "yard.plan")]) == 0
    said = capsys.readouterr().out
    assert "does not keep: the names of 2 obstacles" in said and "shapes" not in said
