"""Map files: format detection, file-level failures as MapError, save/load round trips."""

from __future__ import annotations

import doctest
import json
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps import io as map_io
from rover_nfs.maps.io import FORMATS, MAX_MAP_FILE_BYTES, detect_format, load_map, save_map
from rover_nfs.maps.local_json import parse_local_json
from rover_nfs.maps.model import Map

DATA = Path(__file__).parent / "data" / "maps"


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def load_error(path: Path, **kwargs: Any) -> MapError:
    with pytest.raises(MapError) as info:
        load_map(path, **kwargs)
    assert info.value.source == str(path)
    return info.value


def test_doctests() -> None:
    assert doctest.testmod(map_io).failed == 0


@pytest.mark.parametrize(
    ("name", "obstacles"),
    [("field.json", 3), ("field.geojson", 3), ("field.plan", 2)],
)
def test_sample_files_load(name: str, obstacles: int) -> None:
    m = load_map(DATA / name)
    assert len(m.obstacles) == obstacles
    assert m.origin is not None and m.boundary is not None


def test_path_may_be_a_string() -> None:
    assert load_map(str(DATA / "field.json")) == load_map(DATA / "field.json")


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        ({"fileType": "Plan"}, "qgc-plan"),
        ({"type": "FeatureCollection", "features": []}, "geojson"),
        ({"frame": "local"}, "local-json"),
        ({"frame": "local", "fileType": "Plan"}, "qgc-plan"),
    ],
)
def test_detect_format_from_content(data: object, expected: str) -> None:
    assert detect_format(data, "map.txt") == expected


@pytest.mark.parametrize(
    ("path", "expected"),
    [("a.json", "local-json"), ("a.geojson", "geojson"), ("a.plan", "qgc-plan"),
     ("A.PLAN", "qgc-plan")],
)
def test_detect_format_falls_back_to_the_extension(path: str, expected: str) -> None:
    assert detect_format({"something": "else"}, path) == expected
    assert detect_format([1, 2], path) == expected


def test_detect_format_unknown_lists_the_accepted_formats() -> None:
    with pytest.raises(MapError) as info:
        detect_format({"x": 1}, "map.txt")
    for name in (*FORMATS, ".json", ".geojson", ".plan"):
        assert name in info.value.reason


def test_content_wins_over_the_extension(tmp_path: Path) -> None:
    geojson_in_json = tmp_path / "field.json"
    shutil.copy(DATA / "field.geojson", geojson_in_json)
    assert load_map(geojson_in_json).obstacles[0].id == "pond"


def test_explicit_format(tmp_path: Path) -> None:
    path = shutil.copy(DATA / "field.json", tmp_path / "field.txt")
    assert load_map(path, format="local-json") == load_map(DATA / "field.json")
    err = load_error(Path(path), format="qgc-plan")
    assert "'fileType'" in err.reason


def test_unknown_format_name(tmp_path: Path) -> None:
    err = load_error(DATA / "field.json", format="gpx")
    assert err.value == "gpx" and "local-json" in err.reason


def test_unknown_format_from_content_and_extension(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "map.txt", '{"frame2": "local"}'))
    assert "accepted formats" in err.reason


@pytest.mark.parametrize("suffix", [".json", ".geojson", ".plan", ".kml"])
def test_save_then_load_round_trips(tmp_path: Path, suffix: str) -> None:
    m = load_map(DATA / "field.json")
    path = tmp_path / f"out{suffix}"
    save_map(m, path)
    again = load_map(path)
    assert again.origin == m.origin
    assert m.boundary is not None and again.boundary is not None
    assert again.boundary.symmetric_difference(m.boundary).area < 1e-3
    assert len(again.obstacles) == len(m.obstacles)
    if suffix == ".json":
        assert again == m


def test_save_writes_utf8_and_a_format_given_by_name(tmp_path: Path) -> None:
    m = Map.create([[(0, 0), (1, 0), (1, 1)]], origin=GeoOrigin(52, 5), name="Wiese Süd – 東")
    path = tmp_path / "out.txt"
    save_map(m, path, format="geojson")
    assert "Wiese Süd – 東" in path.read_text(encoding="utf-8")
    assert load_map(path).name == "Wiese Süd – 東"


def test_save_with_unknown_extension(tmp_path: Path) -> None:
    with pytest.raises(MapError) as info:
        save_map(Map(), tmp_path / "out.gpx")
    assert "accepted formats" in info.value.reason and info.value.source is not None


def test_save_without_origin_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "out.geojson"
    with pytest.raises(MapError) as info:
        save_map(Map.create([[(0, 0), (1, 0), (1, 1)]]), path)
    assert info.value.source == str(path) and info.value.field == "origin"
    assert not path.exists()


def test_save_into_a_missing_directory(tmp_path: Path) -> None:
    path = tmp_path / "no" / "such" / "dir.json"
    with pytest.raises(MapError) as info:
        save_map(Map(), path)
    assert info.value.source == str(path)


def test_save_onto_a_directory(tmp_path: Path) -> None:
    path = tmp_path / "a.json"
    path.mkdir()
    with pytest.raises(MapError) as info:
        save_map(Map(), path)
    assert "is a folder, not a map file" in info.value.reason


# --- bad files: one test per case ----------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    err = load_error(tmp_path / "nope.json")
    assert err.reason.startswith("no such file")


def test_directory(tmp_path: Path) -> None:
    path = tmp_path / "maps.json"
    path.mkdir()
    err = load_error(path)
    assert "is a folder, not a map file" in err.reason


def test_permission_denied(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = shutil.copy(DATA / "field.json", tmp_path / "field.json")

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(map_io, "open", refuse, raising=False)
    err = load_error(Path(path))
    assert "permission denied" in err.reason


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root reads files whatever their mode")
def test_permission_denied_by_file_mode(tmp_path: Path) -> None:
    path = Path(shutil.copy(DATA / "field.json", tmp_path / "field.json"))
    path.chmod(0)
    try:
        assert "permission denied" in load_error(path).reason
    finally:
        path.chmod(0o644)


def test_empty_file(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "empty.json", ""))
    assert "empty" in err.reason


def test_whitespace_only_file(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "blank.plan", "  \n\t\n"))
    assert "empty" in err.reason


def test_too_large_file_is_refused_before_reading(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "huge.json"
    with open(path, "wb") as file:
        file.truncate(MAX_MAP_FILE_BYTES + 1)  # sparse: costs no disk space or time

    def must_not_open(*args: object, **kwargs: object) -> None:
        raise AssertionError("a file over the limit must not be opened")

    monkeypatch.setattr(map_io, "open", must_not_open, raising=False)
    err = load_error(path)
    assert str(MAX_MAP_FILE_BYTES + 1) in err.reason and str(MAX_MAP_FILE_BYTES) in err.reason


def test_file_at_the_limit_is_read(tmp_path: Path) -> None:
    text = '{"frame": "local"}'
    path = write(tmp_path / "padded.json", text + " " * (MAX_MAP_FILE_BYTES - len(text)))
    assert path.stat().st_size == MAX_MAP_FILE_BYTES
    assert load_map(path) == Map()


def test_invalid_json_reports_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path / "broken.json", '{\n  "frame": "local",\n  "start": [1, 2,]\n}\n')
    err = load_error(path)
    assert err.line == 3
    assert "column 18" in err.reason and "invalid JSON" in err.reason
    assert "line 3" in str(err)


def test_truncated_json(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "cut.plan", '{"fileType": "Plan",\n "geoFence": {'))
    assert err.line == 2


def test_deeply_nested_json(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "deep.json", "[" * 200_000 + "]" * 200_000))
    assert "invalid JSON" in err.reason


def test_non_utf8_file(tmp_path: Path) -> None:
    path = tmp_path / "latin1.json"
    path.write_bytes('{"frame": "local",\n "name": "Wiese Süd"}'.encode("latin-1"))
    err = load_error(path)
    assert "UTF-8" in err.reason and err.line == 2


def test_utf8_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + b'{"frame": "local", "name": "x"}')
    assert load_map(path).name == "x"


def test_nan_in_file(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "nan.json", '{"frame": "local", "goal": [NaN, 0]}'))
    assert err.field == "goal[0]" and "finite" in err.reason


def test_infinity_in_file(tmp_path: Path) -> None:
    err = load_error(write(tmp_path / "inf.json", '{"frame": "local", "goal": [0, -Infinity]}'))
    assert err.field == "goal[1]"


def test_parser_errors_name_the_file(tmp_path: Path) -> None:
    data = json.loads((DATA / "field.json").read_text(encoding="utf-8"))
    data["obstacles"][1]["rectangle"]["size"][0] = -6
    path = write(tmp_path / "bad.json", json.dumps(data))
    err = load_error(path)
    assert err.field == "obstacles[1].rectangle.size[0]" and err.value == -6
    assert str(err).startswith(f"{path}: obstacles[1].rectangle.size[0]: ")


def test_an_error_already_located_keeps_its_source() -> None:
    with pytest.raises(MapError) as info:
        parse_local_json({"frame": "x"}, source="first.json")
    assert info.value.with_source("second.json").source == "first.json"
