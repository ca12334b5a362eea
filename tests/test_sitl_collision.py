"""The collision monitor and the run summary."""

from __future__ import annotations

import json
from pathlib import Path

from sitl_fixtures import HOME_LAT_DEG, HOME_LON_DEG, connect, start_rover, waypoint  # noqa: F401

from rover_nfs.geodesy import GeoOrigin
from rover_nfs.maps.model import Map
from sitl.collision import CollisionMonitor


def test_entries_and_exits_are_recorded_once_per_crossing() -> None:
    field_map = Map.create([[(4, -1), (6, -1), (6, 1), (4, 1)]],
                           boundary=[(-1, -5), (20, -5), (20, 5), (-1, 5)])
    monitor = CollisionMonitor(field_map)
    events = []
    for step in range(0, 250):
        events += monitor.update(step * 0.1, step * 0.1, 0.0)
    assert [(e.kind, e.obstacle_id) for e in events] == [
        ("obstacle", "obstacle-1"), ("boundary", None)]
    assert events[0].describe() == "Collision: entered obstacle-1"
    summary = monitor.summary()
    assert summary["collision_count"] == 2 and len(summary["track"]) > 40


def test_driving_through_an_obstacle_is_reported_and_summarised(
        start_rover, tmp_path: Path) -> None:  # noqa: F811
    # An obstacle across the first leg (map origin is home, x east, y north).
    field_map = Map.create([[(-3, 8), (3, 8), (3, 10), (-3, 10)]],
                           origin=GeoOrigin(HOME_LAT_DEG, HOME_LON_DEG, 584.0))
    summary_path = tmp_path / "run.json"
    rover = start_rover(speedup=20.0, field_map=field_map, summary_path=str(summary_path))
    gcs = connect(rover)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    lat_n = HOME_LAT_DEG + 15.0 / 111_320.0
    items = [waypoint(0, HOME_LAT_DEG, HOME_LON_DEG), waypoint(1, lat_n, HOME_LON_DEG)]
    assert gcs.upload(items) == 0
    assert gcs.command(176, 1, 10).result == 0
    assert gcs.command(400, 1).result == 0
    state = rover.wait_for(lambda s: s.mission_complete, 10.0)
    assert [e.obstacle_id for e in state.collisions] == ["obstacle-1"]
    assert gcs.wait_text("Collision: entered obstacle-1")
    rover.stop()
    summary = json.loads(summary_path.read_text())
    assert summary["collision_count"] == 1 and summary["mission_complete"] is True
    assert summary["reached"] == [1] and summary["track"][-1]["y_m"] > 12.0
