"""The pure parts of the ArduPilot SITL benchmarks (benchmarks/corner_model.py,
benchmarks/oa_compare.py): how they measure a track and read ArduPilot's scenario files, on
inputs whose answer is known (nothing here starts SITL)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import corner_model as bench
import oa_compare

from rover_nfs.maps.qgc_plan import parse_qgc_plan
from rover_nfs.planning.corner_model import DrivingParams, predict_route

FENCE = """QGC WPL 110
0\t0\t0\t5001\t4.0\t0\t0\t0\t40.0710\t-105.2300\t0\t0
1\t0\t0\t5001\t4.0\t0\t0\t0\t40.0740\t-105.2300\t0\t0
2\t0\t0\t5001\t4.0\t0\t0\t0\t40.0740\t-105.2270\t0\t0
3\t0\t0\t5001\t4.0\t0\t0\t0\t40.0710\t-105.2270\t0\t0
4\t0\t0\t5002\t3.0\t0\t0\t0\t40.0720\t-105.2290\t0\t0
5\t0\t0\t5002\t3.0\t0\t0\t0\t40.0725\t-105.2290\t0\t0
6\t0\t0\t5002\t3.0\t0\t0\t0\t40.0725\t-105.2285\t0\t0
7\t0\t0\t5004\t20.0\t0\t0\t0\t40.0730\t-105.2280\t0\t0
"""
MISSION = """QGC WPL 110
0\t0\t0\t16\t0\t0\t0\t0\t40.0712\t-105.2298\t0\t1
1\t0\t3\t16\t0\t0\t0\t0\t40.0738\t-105.2291\t100\t1
2\t0\t0\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


def test_the_corner_benchmark_measures_the_models_own_track_as_the_model_does() -> None:
    route = bench.zigzag((0.0, 0.0), 0.3, [30.0, 60.0, 90.0, 135.0], 40.0)
    prediction = predict_route(route, DrivingParams(wp_speed_m_s=5.0, wp_radius_m=3.0))
    track = prediction.track_xy()
    measured = bench.measured_corners(route, track)
    assert [round(m, 1) for m, _ in measured] == [round(c.cut_m, 1)
                                                   for c in prediction.corners]
    # The model's track never swings out beyond the next leg.
    assert bench.wide_m(route, track, measured) == pytest.approx([0.0] * 4, abs=1e-6)
    # A track pushed 1 m outside the last corner's next leg is measured 1 m wide there.
    (bx, by), (cx, cy) = route[-2], route[-1]
    length = math.dist(route[-2], route[-1])
    wx, wy = (cx - bx) / length, (cy - by) / length
    left = ((bx - route[-3][0]) * wy - (by - route[-3][1]) * wx) > 0
    side = 1.0 if left else -1.0  # the outside: right of the leg after a left turn
    bulge = (bx + 5 * wx + side * wy, by + 5 * wy - side * wx)
    index = measured[-1][1] + 1
    wide = bench.wide_m(route, [*track[:index], bulge, *track[index:]], measured)
    assert wide[-1] == pytest.approx(1.0, abs=1e-6)


def test_a_polygon_route_goes_round_once_from_ahead() -> None:
    route = bench.polygon((10.0, 0.0), math.pi / 2, 20.0, 16)
    assert len(route) == 18 and route[1] == pytest.approx((10.0, 5.0))
    assert route[-1] == pytest.approx(route[1])
    centre = (-10.0, 5.0)  # to the left of the heading (north)
    assert all(math.dist(p, centre) == pytest.approx(20.0) for p in route[1:])


def test_the_autotest_fence_becomes_a_plan_the_map_reader_takes(tmp_path: Path) -> None:
    (tmp_path / "fence.txt").write_text(FENCE, encoding="utf-8")
    (tmp_path / "mission.txt").write_text(MISSION, encoding="utf-8")
    zones = oa_compare.fence_zones(oa_compare.read_wpl(tmp_path / "fence.txt"))
    assert len(zones.inclusion) == 1 and len(zones.inclusion[0]) == 4
    assert len(zones.exclusion) == 1 and len(zones.exclusion[0]) == 3
    assert zones.circles == [((40.0730, -105.2280), 20.0, False)]
    plan = oa_compare.fence_plan(zones, oa_compare.read_wpl(tmp_path / "mission.txt"))
    map_ = parse_qgc_plan(json.loads(json.dumps(plan)))
    assert len(map_.boundary.exterior.coords) == 5  # the 4 vertices, closed
    assert len(map_.obstacles) == 2
    circles = [o.circle for o in map_.obstacles if o.circle is not None]
    assert len(circles) == 1 and circles[0].radius_m == 20.0
    assert map_.start == pytest.approx((0.0, 0.0))  # the mission's home is the origin
    assert map_.goal is not None and map_.goal[1] > 250.0  # its waypoint, 289 m north


def test_a_fence_polygon_short_of_its_count_is_named_by_line(tmp_path: Path) -> None:
    lines = FENCE.splitlines()
    (tmp_path / "fence.txt").write_text("\n".join(lines[:7] + lines[8:]) + "\n",
                                        encoding="utf-8")
    with pytest.raises(SystemExit, match="line 6: a polygon of 3 vertices"):
        oa_compare.fence_zones(oa_compare.read_wpl(tmp_path / "fence.txt"))
