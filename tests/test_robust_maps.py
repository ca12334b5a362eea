"""Bad map input never crashes: every map parser and ``load_map`` give a map or a MapError.

Property-based (hypothesis) over random JSON values, over mutated valid documents (the sample
files and the built-in examples, with keys deleted, types changed, NaN, infinities, huge and
negative numbers, numbers as strings, extra nesting) and over mutated file bytes (truncated,
not UTF-8, byte-order marks, random bytes). Every error must be a :class:`MapError` that says
where: the file, a line, or a field path that exists in the document.

Regression tests for bugs found this way are named ``test_regression_*``.
"""

from __future__ import annotations

import json
import math
import re
import tempfile
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from map_mutations import (
    DOCUMENTS,
    PARSERS,
    ROBUST,
    json_values,
    mutated_bytes,
    mutated_documents,
    parser_for,
)

import rover_nfs.maps.io as map_io
from rover_nfs import MapError
from rover_nfs.maps import (
    MAX_MAP_FILE_BYTES,
    Map,
    load_map,
    parse_local_json,
    parse_qgc_plan,
)

# --- what an error must say ----------------------------------------------------------------

_FIELD_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def assert_field_exists(doc: Any, field: str) -> None:
    """``field`` (``a.b[2].c``) names a place in ``doc``; only its last step may be missing
    (an id the parser made up, which clashed)."""
    parts = [(m.group(1), m.group(2)) for m in _FIELD_PART.finditer(field)]
    node = doc
    for n, (key, index) in enumerate(parts):
        last = n == len(parts) - 1
        if index is not None:
            assert isinstance(node, list), f"{field}: [{index}] into {type(node).__name__}"
            if int(index) >= len(node) and last:
                return
            assert int(index) < len(node), f"{field}: index {index} out of range"
            node = node[int(index)]
        else:
            assert isinstance(node, dict), f"{field}: .{key} into {type(node).__name__}"
            if key not in node and last:
                return
            assert key in node, f"{field}: no key {key!r}"
            node = node[key]


def check_parse(parser: Callable[..., Map], doc: Any, source: str | None = None) -> Map | None:
    """Parse ``doc``: a Map, or a MapError that says where; anything else fails the test."""
    try:
        result = parser(doc, source=source)
    except MapError as err:
        assert str(err) and err.reason
        if source is not None:
            assert err.source == source and str(err).startswith(source)
        if err.field is not None:
            assert err.field in str(err)
            assert_field_exists(doc, err.field)
        else:
            # Only a problem with the document as a whole has no field.
            assert err.line is not None or not isinstance(doc, dict) or "missing" in err.reason \
                or "no map" in err.reason or "format" in err.reason, str(err)
        return None
    assert isinstance(result, Map)
    for obstacle in result.obstacles:
        assert obstacle.polygon.is_valid and obstacle.polygon.area > 0.0
        assert all(math.isfinite(c) for c in obstacle.polygon.bounds)
    for point in (result.start, result.goal):
        assert point is None or all(math.isfinite(c) for c in point)
    return result


# --- properties over the parsers -----------------------------------------------------------


@pytest.mark.parametrize("name", sorted(DOCUMENTS))
def test_samples_are_valid_so_mutations_start_from_a_map(name: str) -> None:
    assert check_parse(parser_for(name), DOCUMENTS[name]) is not None


@pytest.mark.parametrize("parser", sorted(PARSERS))
@ROBUST
@given(value=json_values)
def test_random_json_gives_a_map_or_a_located_map_error(parser: str, value: Any) -> None:
    check_parse(PARSERS[parser], value, source="random.json")


@ROBUST
@given(sample=mutated_documents())
def test_mutated_documents_give_a_map_or_a_located_map_error(sample: tuple[str, Any]) -> None:
    name, doc = sample
    check_parse(parser_for(name), doc)


@ROBUST
@given(sample=mutated_documents(), parser=st.sampled_from(sorted(PARSERS)))
def test_any_parser_on_any_mutated_document(sample: tuple[str, Any], parser: str) -> None:
    """Documents of one format given to another parser (a wrong --format)."""
    check_parse(PARSERS[parser], sample[1])


# --- properties over load_map (bytes) ------------------------------------------------------

_TMP = tempfile.TemporaryDirectory(prefix="rover-nfs-robust-")


@ROBUST
@given(sample=mutated_bytes())
def test_mutated_files_give_a_map_or_a_map_error_naming_the_file(sample: tuple[str, bytes]
                                                                 ) -> None:
    name, raw = sample
    path = Path(_TMP.name) / name
    path.write_bytes(raw)
    try:
        result = load_map(path)
    except MapError as err:
        assert err.source == str(path) and str(err).startswith(str(path))
        return
    assert isinstance(result, Map)


@ROBUST
@given(sample=mutated_documents())
def test_mutated_documents_as_files(sample: tuple[str, Any]) -> None:
    """Through ``load_map``: the format is detected from the content and the extension."""
    name, doc = sample
    path = Path(_TMP.name) / f"doc-{name}"
    path.write_text(json.dumps(doc), encoding="utf-8")
    try:
        load_map(path)
    except MapError as err:
        assert err.source == str(path)


# --- the 100 MB file -----------------------------------------------------------------------


def test_100_mb_file_is_refused_before_it_is_read(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "huge.geojson"
    with open(path, "wb") as file:
        file.truncate(100 * 2**20)  # sparse: no disk space, no time
    opened: list[object] = []
    real_open = open

    def spy_open(*args: Any, **kwargs: Any) -> Any:
        opened.append(args[0])
        return real_open(*args, **kwargs)

    monkeypatch.setattr(map_io, "open", spy_open, raising=False)
    tracemalloc.start()
    try:
        with pytest.raises(MapError) as err:
            load_map(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    message = str(err.value)
    assert str(path) in message
    assert str(100 * 2**20) in message and str(MAX_MAP_FILE_BYTES) in message
    assert opened == []  # never opened, so never read
    assert peak < 2**20  # well under a megabyte allocated while refusing it


def test_file_that_grows_past_the_limit_after_the_size_check(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The read itself is bounded too: a file that passes the size check (here: a stat that
    lies) is read only up to one byte over the limit."""
    path = tmp_path / "growing.json"
    with open(path, "wb") as file:
        file.truncate(MAX_MAP_FILE_BYTES + 4096)
    real_stat = map_io.os.stat

    class SmallStat:
        def __init__(self, info: Any) -> None:
            self.st_mode, self.st_size = info.st_mode, 10

    monkeypatch.setattr(map_io.os, "stat", lambda p: SmallStat(real_stat(p)))
    with pytest.raises(MapError, match=f"more than the limit of {MAX_MAP_FILE_BYTES} bytes"):
        load_map(path)


# --- regressions ---------------------------------------------------------------------------


def test_regression_integer_with_too_many_digits_is_a_map_error(tmp_path: Path) -> None:
    # json.loads raised a plain ValueError (Python's 4300-digit limit), which left the CLI
    # with an internal error.
    path = tmp_path / "digits.json"
    path.write_text('{"frame": "local",\n "start": [' + "1" * 5000 + ", 0]}")
    with pytest.raises(MapError) as err:
        load_map(path)
    assert err.value.source == str(path) and err.value.line == 2
    assert "too many digits" in err.value.reason


def test_regression_duplicate_json_keys_are_refused(tmp_path: Path) -> None:
    # A second "obstacles" key silently replaced the first, dropping every obstacle.
    path = tmp_path / "twice.json"
    path.write_text('{"frame": "local",\n "obstacles": [{"polygon": [[0, 0], [1, 0], [0, 1]]}],'
                    '\n "obstacles": []}')
    with pytest.raises(MapError) as err:
        load_map(path)
    assert err.value.line == 3 and "'obstacles' appears twice" in str(err.value)


@pytest.mark.parametrize(
    ("doc", "field"),
    [
        ({"frame": "local", "start": [1e300, 0]}, "start"),
        ({"frame": "local", "goal": [0, -50_001]}, "goal"),
        ({"frame": "local", "boundary": [[0, 0], [1e200, 0], [0, 1e200]]}, "boundary[1]"),
        ({"frame": "local", "obstacles": [{"polygon": [[0, 0], [60_000, 0], [0, 1]]}]},
         "obstacles[0].polygon[1]"),
        ({"frame": "local", "obstacles": [{"rectangle": {"center": [1e300, 0], "size": [1, 1]}}]},
         "obstacles[0].rectangle.center"),
        ({"frame": "local", "obstacles": [{"rectangle": {"center": [0, 0], "size": [1e300, 1]}}]},
         "obstacles[0].rectangle.size[0]"),
    ],
)
def test_regression_local_coordinates_far_out_are_refused(doc: dict[str, Any], field: str
                                                          ) -> None:
    # Local maps had no range check: a point at 1e300 m reached the planner, which failed
    # with an internal error (numpy/GEOS overflow) instead of a message about the file.
    with pytest.raises(MapError) as err:
        parse_local_json(doc)
    assert err.value.field == field


def test_regression_local_coordinates_at_the_limit_are_accepted() -> None:
    m = parse_local_json({"frame": "local", "start": [50_000, 0], "goal": [0, -50_000]})
    assert m.start == (50_000.0, 0.0)


def test_regression_qgc_circle_radius_beyond_the_limit() -> None:
    # A circle of radius 1e300 m became a polygon with coordinates of 1e300 m.
    plan = {"fileType": "Plan", "version": 1, "geoFence": {"version": 2, "circles": [
        {"circle": {"center": [-35.36, 149.16], "radius": 1e300}, "inclusion": False}]}}
    with pytest.raises(MapError) as err:
        parse_qgc_plan(plan)
    assert err.value.field == "geoFence.circles[0].circle.radius"
    assert "at most 50000 m" in err.value.reason


def test_regression_nul_byte_in_a_file_name() -> None:
    # os.stat raised ValueError ("embedded null byte") past the OSError handlers.
    with pytest.raises(MapError, match="not a valid file name"):
        load_map("map\x00.json")
