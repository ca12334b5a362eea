"""Bad map input for the property tests: the sample map documents, random JSON values, and
mutations of the samples (as decoded documents and as file bytes), as hypothesis strategies
shared by the map and CLI robustness tests."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from rover_nfs.maps import Map, parse_geojson, parse_local_json, parse_qgc_plan

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = {
    "field.json": ROOT / "tests/data/maps/field.json",
    "field.geojson": ROOT / "tests/data/maps/field.geojson",
    "field.plan": ROOT / "tests/data/maps/field.plan",
    "example-field.json": ROOT / "rover_nfs/examples/field.json",
    "example-paper.json": ROOT / "rover_nfs/examples/paper-two-obstacles.json",
}
PARSERS: dict[str, Callable[..., Map]] = {
    "local": parse_local_json,
    "geojson": parse_geojson,
    "plan": parse_qgc_plan,
}


def parser_for(name: str) -> Callable[..., Map]:
    return {".geojson": parse_geojson, ".plan": parse_qgc_plan}.get(Path(name).suffix,
                                                                     parse_local_json)


DOCUMENTS = {name: json.loads(path.read_text(encoding="utf-8")) for name, path in SAMPLES.items()}

#: Reproducible in CI: examples derived from the test's name, no example database.
ROBUST = settings(derandomize=True, database=None, deadline=None, max_examples=150,
                  suppress_health_check=[HealthCheck.too_slow])


# --- strategies ----------------------------------------------------------------------------

#: Numbers a hand-edited or corrupted file may hold where a coordinate belongs.
nasty_numbers = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0, -0.0, -1, -1e-300, 1e-300, 1e308,
                     -1e308, 10**400, 2**63, 180.0000001, -90.5, 1e6, 5e4]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
)
json_scalars = st.one_of(
    st.none(),
    st.booleans(),
    nasty_numbers,
    st.text(max_size=8),
    st.sampled_from(["1", "0.5", "NaN", "-inf", "", " ", "local", "Plan", "FeatureCollection",
                     "Feature", "Polygon", "Point", "MultiPolygon", "obstacle", "boundary",
                     "start", "goal", "origin"]),
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12,
)


def all_paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every location in a decoded JSON document, the root included."""
    out = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            out.extend(all_paths(item, (*prefix, key)))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out.extend(all_paths(item, (*prefix, i)))
    return out


def get_at(doc: Any, path: tuple[Any, ...]) -> Any:
    for key in path:
        doc = doc[key]
    return doc


MUTATIONS = ("delete", "replace", "wrap", "unwrap", "stringify", "negate", "scale", "duplicate",
             "truncate")


@st.composite
def mutated_documents(draw: st.DrawFn) -> tuple[str, Any]:
    """A valid sample document with one to four random mutations applied."""
    name = draw(st.sampled_from(sorted(DOCUMENTS)))
    doc = copy.deepcopy(DOCUMENTS[name])
    for _ in range(draw(st.integers(1, 4))):
        paths = all_paths(doc)
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(MUTATIONS))
        target = get_at(doc, path)
        if not path:  # the root itself
            if op in ("replace", "wrap"):
                doc = draw(json_values) if op == "replace" else [doc]
            continue
        parent, key = get_at(doc, path[:-1]), path[-1]
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(json_values)
        elif op == "wrap":
            parent[key] = [target]
        elif op == "unwrap" and isinstance(target, list) and target:
            parent[key] = target[0]
        elif op == "stringify":
            parent[key] = json.dumps(target)
        elif op == "negate" and isinstance(target, (int, float)) and not isinstance(target, bool):
            parent[key] = -target
        elif op == "scale" and isinstance(target, (int, float)) and not isinstance(target, bool):
            parent[key] = target * draw(st.sampled_from([0, 1e-9, 1e3, 1e9, 1e300, -1]))
        elif op == "duplicate" and isinstance(target, list) and target:
            target.append(copy.deepcopy(target[-1]))
        elif op == "truncate" and isinstance(target, list):
            del target[draw(st.integers(0, len(target))):]
    return name, doc


@st.composite
def mutated_bytes(draw: st.DrawFn) -> tuple[str, bytes]:
    """A sample file's bytes, truncated, spliced with random bytes, re-encoded or prefixed."""
    name = draw(st.sampled_from(sorted(SAMPLES)))
    raw = SAMPLES[name].read_bytes()
    op = draw(st.sampled_from(["truncate", "insert", "overwrite", "bom", "utf16", "latin1",
                               "random", "nul", "repeat"]))
    if op == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif op == "insert":
        at = draw(st.integers(0, len(raw)))
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=8)) + raw[at:]
    elif op == "overwrite":
        at = draw(st.integers(0, len(raw) - 1))
        chunk = draw(st.binary(min_size=1, max_size=4))
        raw = raw[:at] + chunk + raw[at + len(chunk):]
    elif op == "bom":
        raw = draw(st.sampled_from([b"\xef\xbb\xbf", b"\xef\xbb\xbf\xef\xbb\xbf", b"\xff\xfe",
                                    b"\xfe\xff"])) + raw
    elif op == "utf16":
        raw = raw.decode("utf-8").encode(draw(st.sampled_from(["utf-16", "utf-16-le",
                                                              "utf-32"])))
    elif op == "latin1":
        raw = raw.replace(b'"', '"\u00e9'.encode("latin-1"), 1)
    elif op == "random":
        raw = draw(st.binary(max_size=64))
    elif op == "nul":
        raw = raw.replace(b" ", b"\x00", draw(st.integers(1, 3)))
    else:
        raw = raw * draw(st.integers(2, 3))
    return name, raw
