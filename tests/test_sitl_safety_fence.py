"""FENCE_ACTION 0..6 on the simulated rover, as ArduPilot Rover's ``fence_check``: each action,
its fallbacks, and the HOLD of a breach too deep to come back from.

The rover drives a mission north then east then north again inside a fence that ends at
30 m north; the breach comes on the last leg, far from home in a straight line but with a
bend behind it, so that RTL (straight home) and SmartRTL (back along the bend) part ways.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav
from sitl_safety_bench import Bench, bench

from sitl.vehicle import AUTO, HOLD, LOITER, RTL, SMART_RTL

ROUTE = [(0.0, 12.0), (15.0, 12.0), (15.0, 50.0)]
FENCE = [(-10.0, -10.0), (30.0, -10.0), (30.0, 30.0), (-10.0, 30.0)]


def breached(action: int, **params: float) -> Bench:
    """A rover that has just breached the fence with ``FENCE_ACTION`` = ``action``."""
    b = bench(params={"FENCE_ENABLE": 1, "FENCE_TYPE": 4, "FENCE_ACTION": action,
                      "WP_RADIUS": 1.0, **params})
    b.run_until(1.0)
    b.upload_fence_polygon(FENCE)
    b.drive_auto(ROUTE)
    b.run_until(120.0, stop=lambda b: bool(b.vehicle.events.fence_breaches))
    assert b.vehicle.events.fence_breaches, "the rover never reached the fence"
    assert b.said("Polygon fence breached")
    b.mark = len(b.track)
    return b


def settle(b: Bench, for_s: float = 60.0) -> None:
    b.run_until(b.now_s + for_s)


def test_action_0_reports_only() -> None:
    b = breached(0)
    settle(b, 15.0)
    assert b.vehicle.mode == AUTO and b.vehicle.armed
    assert b.here[1] > 40.0  # drove on, outside the fence


def test_action_1_drives_straight_home() -> None:
    b = breached(1)
    assert b.vehicle.mode == RTL
    start = b.here
    settle(b)
    assert math.dist(b.here, (0.0, 0.0)) <= 1.0 + 0.3
    assert b.said("Reached destination") and b.vehicle.mode == RTL  # a rover stays in RTL
    track = [(x, y) for _t, x, y in _track(b)]
    # straight: never far from the line from the breach to home (the bend is 15 m off it)
    assert max(_distance_to_segment(p, start, (0.0, 0.0)) for p in track) < 2.0


def test_action_2_holds() -> None:
    b = breached(2)
    assert b.vehicle.mode == HOLD
    settle(b, 10.0)
    assert b.vehicle.unicycle.pose.speed_m_s == 0.0 and 29.0 < b.here[1] < 34.0


def test_action_3_retraces_the_path_driven() -> None:
    b = breached(3)
    assert b.vehicle.mode == SMART_RTL
    settle(b)
    assert math.dist(b.here, (0.0, 0.0)) <= 1.3  # where it armed
    assert b.said("Reached destination")
    back = [(x, y) for _t, x, y in _track(b)]
    # it passed the bend (15, 12) on the way back, which a straight line would miss by 8 m
    assert min(math.dist(p, (15.0, 12.0)) for p in back) < 2.5


def test_action_3_without_a_path_falls_back_to_rtl() -> None:
    # SRTL_POINTS 2: the path is full at its first breadcrumb and SmartRTL gives up
    b = breached(3, SRTL_POINTS=2)
    assert b.said("SmartRTL deactivated: buffer full")
    assert b.vehicle.mode == RTL and b.said("Flight mode change failed")


def test_action_4_without_a_path_holds() -> None:
    b = breached(4, SRTL_POINTS=2)
    assert b.vehicle.mode == HOLD


def test_action_4_with_a_path_retraces_it() -> None:
    b = breached(4)
    assert b.vehicle.mode == SMART_RTL


def test_action_5_disarms() -> None:
    b = breached(5)
    assert not b.vehicle.armed and b.said("Throttle disarmed")
    settle(b, 10.0)
    assert b.vehicle.unicycle.pose.speed_m_s == 0.0


def test_action_6_loiters() -> None:
    b = breached(6)
    assert b.vehicle.mode == LOITER
    settle(b, 10.0)
    stopped = b.here
    settle(b, 10.0)
    assert b.vehicle.unicycle.pose.speed_m_s == 0.0 and b.here == stopped


def test_a_breach_more_than_100_m_deep_holds_whatever_the_action() -> None:
    b = bench(params={"FENCE_ENABLE": 1, "FENCE_TYPE": 2, "FENCE_RADIUS": 20.0,
                      "FENCE_ACTION": 1})
    b.drive_auto([(0.0, 400.0)])
    b.run_until(b.now_s + 1.0)
    pose = b.vehicle.unicycle.pose
    b.vehicle.unicycle.pose = replace(pose, y_north_m=130.0)  # far outside in one step
    b.run_until(b.now_s + 0.2)
    assert b.said("Circle fence breached")
    assert b.vehicle.mode == HOLD


def test_a_disarmed_rover_takes_no_action() -> None:
    b = bench(params={"FENCE_ENABLE": 1, "FENCE_TYPE": 2, "FENCE_RADIUS": 5.0,
                      "FENCE_ACTION": 2})
    b.run_until(3.0)
    b.vehicle.unicycle.pose = replace(b.vehicle.unicycle.pose, y_north_m=10.0)
    b.run_until(4.0)
    assert b.vehicle.mode != HOLD


@pytest.mark.parametrize("action", [1, 3, 4, 6])
def test_return_modes_are_refused_before_the_ekf_has_a_position(action: int) -> None:
    # before home: every return mode is refused and the action ends in HOLD
    b = bench(params={"FENCE_ENABLE": 1, "FENCE_TYPE": 2, "FENCE_RADIUS": 5.0,
                      "FENCE_ACTION": action})
    b.run_until(1.0)
    assert b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mav.MAV_RESULT_ACCEPTED
    b.vehicle.unicycle.pose = replace(b.vehicle.unicycle.pose, y_north_m=10.0)
    b.run_until(1.2)
    assert b.vehicle.mode == HOLD


def _track(b: Bench) -> list[tuple[float, float, float]]:
    """Where the rover was after the breach."""
    return b.track[b.mark:]


def _distance_to_segment(p: tuple[float, float], a: tuple[float, float],
                         c: tuple[float, float]) -> float:
    ax, ay = a
    dx, dy = c[0] - ax, c[1] - ay
    t = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
    return math.dist(p, (ax + t * dx, ay + t * dy))
