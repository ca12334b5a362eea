"""Reading a map and a one-shot ``plan`` pause the cyclic garbage collector, and always leave it
as they found it (on or off), also when the map is bad."""

from __future__ import annotations

import contextlib
import gc
import io
from collections.abc import Iterator
from pathlib import Path

import pytest

from rover_nfs import MapError
from rover_nfs.cli.main import main
from rover_nfs.maps.io import cyclic_gc_paused, load_map, save_map
from rover_nfs.testing import random_field


@contextlib.contextmanager
def collector(enabled: bool) -> Iterator[None]:
    was = gc.isenabled()
    (gc.enable if enabled else gc.disable)()
    try:
        yield
    finally:
        (gc.enable if was else gc.disable)()


@pytest.mark.parametrize("enabled", [True, False])
def test_loading_a_map_leaves_the_collector_as_it_was(tmp_path: Path, enabled: bool) -> None:
    good = tmp_path / "good.json"
    save_map(random_field(5, seed=2), good)
    bad = tmp_path / "bad.json"
    bad.write_text('{"obstacles": [{"id": "a", "polygon": [[0, 0], [1, 1]]}]}', encoding="utf-8")
    with collector(enabled):
        load_map(good)
        assert gc.isenabled() is enabled
        with pytest.raises(MapError):
            load_map(bad)
        assert gc.isenabled() is enabled


def test_the_collector_is_off_inside_the_pause_and_back_on_after_an_error() -> None:
    with collector(True):
        with pytest.raises(RuntimeError), cyclic_gc_paused():
            assert not gc.isenabled()
            raise RuntimeError("inside")
        assert gc.isenabled()


def test_a_one_shot_plan_leaves_the_collector_on() -> None:
    with collector(True), contextlib.redirect_stdout(io.StringIO()):
        assert main(["plan", "example:field", "--json"]) == 0
        assert gc.isenabled()
