"""``mission --through``: the time to route a user's 500-item mission on a 1,000-obstacle map.

The map is ``rover_nfs.testing.random_field(1000, seed=1)`` (about 560 m square) with a
geographic origin. The mission is a seeded survey-like drive: home at the map's start, then
waypoints each 10 to 40 m from the one before (in free space, by the clearance), with a
DO_CHANGE_SPEED and a DO_SET_SERVO every 50 items, two NAV_LOITER_TURNS and a DO_JUMP back 40
items, twice: 500 items in all. Many of its legs cross obstacles; most do not.

Printed: the map's preparation (inflation and both views), then for each planner the time of
``route_mission_through`` (median of ``--repeat`` runs, the map prepared once), the legs
detoured and waypoints inserted, and the check that the result is clear: routing it again
inserts nothing.

    python benchmarks/through.py             # nfs and exact, 3 runs each
    python benchmarks/through.py --quick     # 100 obstacles, 120 items, 1 run
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import describe

from rover_nfs.errors import NoRouteError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map
from rover_nfs.mission import Mission, MissionItem
from rover_nfs.mission.through import route_mission_through
from rover_nfs.planning import PreparedMap, prepare
from rover_nfs.testing import random_field

CLEARANCE_M = 1.0
ORIGIN = GeoOrigin(-35.363261, 149.16523, 584.0)


def survey(prepared: PreparedMap, frame: LocalFrame, n_items: int, *, seed: int) -> Mission:
    """A seeded mission of ``n_items`` items (see the module docstring)."""
    rng = np.random.default_rng(seed)
    map_ = prepared.map
    assert map_.start is not None
    here = map_.start

    def free_near(point: tuple[float, float], low_m: float, high_m: float
                  ) -> tuple[float, float]:
        for _ in range(1000):
            angle, step = rng.uniform(0, 2 * math.pi), rng.uniform(low_m, high_m)
            candidate = (point[0] + step * math.cos(angle), point[1] + step * math.sin(angle))
            try:
                prepared.check_endpoint("waypoint", candidate)
            except NoRouteError:
                continue
            return candidate
        raise RuntimeError("no free point found")

    def latlon(point: tuple[float, float]) -> tuple[float, float]:
        lat, lon = frame.to_latlon(*point)
        return float(lat), float(lon)

    lat, lon = latlon(here)
    items = [MissionItem(command=16, frame=0, lat_deg=lat, lon_deg=lon, alt_m=ORIGIN.alt_m)]
    loiters = {n_items // 3, 2 * n_items // 3}
    jump_at = n_items - 10
    while len(items) < n_items:
        seq = len(items)
        if seq % 50 == 0:
            items.append(MissionItem.change_speed(1.0 + (seq // 50) % 3 * 0.5))
            items.append(MissionItem(command=183, frame=2, param1=9, param2=1100 + seq))
            continue
        if seq == jump_at:
            items.append(MissionItem(command=177, frame=2, param1=seq - 40, param2=2))
            continue
        if seq in loiters:
            centre = _circle_centre(prepared, free_near, here, radius_m=4.0)
            lat, lon = latlon(centre)
            items.append(MissionItem(command=18, frame=3, param1=2, param3=4.0, lat_deg=lat,
                                     lon_deg=lon))
            here = (centre[0] + 4.0, centre[1])
            continue
        here = free_near(here, 10.0, 40.0)
        lat, lon = latlon(here)
        items.append(MissionItem.waypoint(lat, lon, 0.0, frame=3))
    return Mission(tuple(items[:n_items]), home_seq0=True)


def _circle_centre(prepared: PreparedMap, free_near, near: tuple[float, float], *,
                   radius_m: float) -> tuple[float, float]:
    """A centre near ``near`` whose circle of ``radius_m`` keeps the clearance."""
    scene = prepared.exact_scene
    for _ in range(1000):
        centre = free_near(near, 10.0, 60.0)
        ring = [(centre[0] + radius_m * math.cos(a), centre[1] + radius_m * math.sin(a))
                for a in np.linspace(0, 2 * math.pi, 33)]
        if all(scene.visible(p, q) for p, q in itertools.pairwise(ring)):
            return centre
    raise RuntimeError("no room for a loiter circle")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    n_obstacles, n_items, repeat = (100, 120, 1) if args.quick else (1000, 500, args.repeat)
    print(describe())
    map_: Map = replace(random_field(n_obstacles, seed=1), origin=ORIGIN)
    frame = LocalFrame(ORIGIN)
    started = time.perf_counter()
    prepared = prepare(map_, CLEARANCE_M)
    _ = prepared.exact_scene, prepared.nfs_scene
    prepare_s = time.perf_counter() - started
    mission = survey(prepared, frame, n_items, seed=2)
    print(f"map: {map_.name}, {n_obstacles} obstacles; mission: {len(mission)} items; "
          f"clearance {CLEARANCE_M:g} m; map prepared in {prepare_s * 1e3:.0f} ms")
    for planner in ("nfs", "exact"):
        times = []
        for _ in range(repeat):
            started = time.perf_counter()
            result = route_mission_through(mission, prepared, frame, planner=planner)
            times.append(time.perf_counter() - started)
        inserted = sum(len(i.points) for i in result.insertions)
        again = route_mission_through(result.mission, prepared, frame, planner=planner)
        settled = "clear: routed again, nothing inserted" if not again.insertions else \
            f"NOT CLEAR: routed again, {len(again.insertions)} more legs detoured"
        print(f"  {planner:>5}: {statistics.median(times) * 1e3:7.0f} ms (median of {repeat}); "
              f"{len(result.insertions)} legs detoured, {inserted} waypoints inserted, "
              f"{result.added_m:.1f} m longer; {len(result.mission)} items out; {settled}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
