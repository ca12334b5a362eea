"""The model of how ArduPilot Rover drives a route (planning/corner_model.py, planning/scurve.py)
on cases checked by hand from ArduPilot's SCurve and AR_WPNav."""

from __future__ import annotations

import math
from itertools import pairwise

import pytest

from rover_nfs.planning.corner_model import (
    LOOP_DT_S,
    SNAP_M_S4,
    DrivingParams,
    corner_blend,
    corner_cut,
    predict_route,
)

ROVER_PARM = DrivingParams.from_params({"WP_SPEED": 5, "WP_RADIUS": 3, "CRUISE_SPEED": 5})


def test_parameters_by_their_ardupilot_names_with_ardupilots_defaults() -> None:
    assert ROVER_PARM.wp_speed_m_s == 5.0 and ROVER_PARM.wp_radius_m == 3.0
    assert ROVER_PARM.accel_m_s2 == 1.0  # WP_ACCEL 0: ATC_ACCEL_MAX, default 1
    assert ROVER_PARM.jerk_m_s3 == 1.0  # WP_JERK 0: the acceleration's number
    assert ROVER_PARM.lat_accel_m_s2 == pytest.approx(0.6 * 9.80665)
    limited = DrivingParams.from_params({"WP_ACCEL": 3, "ATC_ACCEL_MAX": 2, "ATC_DECEL_MAX": 1.5})
    assert limited.accel_m_s2 == 1.5
    assert DrivingParams.from_params({"ATC_ACCEL_MAX": 0}).accel_m_s2 == 20.0
    assert DrivingParams(turn_radius_m=4.0).corner_radius_m == 4.0  # MAX(WP_RADIUS, turn)
    assert DrivingParams(turn_radius_m=4.0, skid_steering=True).corner_radius_m == 2.0
    with pytest.raises(ValueError, match="WP_SPEED"):
        DrivingParams.from_params({"WP_SPEED": math.nan})


def test_a_straight_line_is_driven_on_the_line_with_no_corner() -> None:
    route = [(0.0, 0.0), (30.0, 40.0), (60.0, 80.0)]
    prediction = predict_route(route, ROVER_PARM)
    assert all(abs(0.8 * s.x_m - 0.6 * s.y_m) < 1e-9 for s in prediction.track)
    assert prediction.corners[0].cut_m < 0.1  # passes through the waypoint
    assert prediction.corners[0].speed_m_s == pytest.approx(5.0, abs=0.01)  # at full speed
    assert prediction.length_m == pytest.approx(100.0, abs=1e-6)
    end = prediction.track[-1]
    assert (end.x_m, end.y_m) == pytest.approx((60.0, 80.0)) and end.speed_m_s == 0.0


@pytest.mark.parametrize("speed", [2.0, 5.0])
def test_a_straight_leg_takes_the_closed_form_time(speed: float) -> None:
    # SCurve: a jerk pulse rises over 2·tj + t2 = A/J + tj, the speed is reached after
    # T = V/A + A/J + tj, the profile is symmetric, so the leg takes L/V + T.
    params = DrivingParams(wp_speed_m_s=speed, atc_accel_max_m_s2=1.5, wp_jerk_m_s3=2.0)
    a, j = 1.5, 2.0
    tj = j * math.pi / (2 * SNAP_M_S4)
    length = 120.0
    prediction = predict_route([(0.0, 0.0), (length, 0.0)], params)
    assert prediction.time_s == pytest.approx(length / speed + speed / a + a / j + tj,
                                              abs=LOOP_DT_S)


def test_a_right_angle_is_cut_as_the_scurve_blend_gives() -> None:
    # Long legs: the next leg starts τ = T (the time to reach WP_SPEED) before this one ends,
    # unless the mid-point 2·d(T/2)·sin 45° would be farther than WP_RADIUS from the corner.
    # At 2 m/s (A = J = 1): d(T/2) = 0.54 m, so the cut is 0.77 m at 1.41 m/s; at 5 m/s,
    # d(T/2) = 3.2 m would give 4.5 m, so the blend waits until just inside WP_RADIUS 3.
    slow = corner_cut(90.0, DrivingParams(wp_speed_m_s=2.0, wp_radius_m=3.0))
    assert slow.cut_m == pytest.approx(0.767, abs=0.01)
    assert slow.speed_m_s == pytest.approx(2.0 * math.cos(math.radians(45)), abs=0.01)
    fast = corner_cut(90.0, ROVER_PARM)
    assert 2.9 < fast.cut_m <= 3.05
    assert fast.speed_m_s == pytest.approx(2.89, abs=0.05)
    assert not fast.stops and fast.blend_start_m > fast.cut_m


def test_the_cut_grows_with_the_turn_and_the_speed_and_the_speed_through_falls() -> None:
    turns = [5.0, 30.0, 60.0, 90.0, 135.0, 160.0]
    for speed in (1.0, 2.0, 5.0):
        params = DrivingParams(wp_speed_m_s=speed, wp_radius_m=3.0)
        corners = [corner_cut(t, params) for t in turns]
        cuts = [c.cut_m for c in corners]
        speeds = [c.speed_m_s for c in corners]
        assert all(b >= a - 0.05 for a, b in pairwise(cuts)), (speed, cuts)
        assert all(b < a for a, b in pairwise(speeds)), (speed, speeds)
        assert max(cuts) <= 3.1  # within WP_RADIUS, to a loop step
    for turn in (30.0, 90.0, 135.0):
        cuts = [corner_cut(turn, DrivingParams(wp_speed_m_s=v, wp_radius_m=3.0)).cut_m
                for v in (1.0, 3.0, 5.0)]
        assert all(b >= a - 0.05 for a, b in pairwise(cuts)), (turn, cuts)


def test_a_turn_is_mirrored_left_and_right() -> None:
    left, right = corner_cut(60.0, ROVER_PARM), corner_cut(-60.0, ROVER_PARM)
    assert left.turn_deg == pytest.approx(60.0) and right.turn_deg == pytest.approx(-60.0)
    assert left.cut_m == pytest.approx(right.cut_m) and left.time_s == pytest.approx(right.time_s)


def test_a_hold_and_a_pivot_stop_at_the_waypoint() -> None:
    route = [(0.0, 0.0), (30.0, 0.0), (30.0, 30.0)]
    blended = predict_route(route, ROVER_PARM)
    held = predict_route(route, ROVER_PARM, holds_s={1: 4.0})
    assert held.corners[0].stops and held.corners[0].cut_m < 0.01
    assert held.corners[0].speed_m_s == pytest.approx(0.0, abs=0.01)
    # Two legs from rest to rest, plus the hold: slower than the blend by more than the hold.
    assert held.time_s > blended.time_s + 4.0
    skid = DrivingParams(wp_speed_m_s=5.0, wp_radius_m=3.0, skid_steering=True)
    pivot = predict_route(route, skid)
    assert pivot.corners[0].stops
    # 90° at WP_PIVOT_RATE 60°/s: 1.5 s turning in place after the stop.
    stopped = predict_route(route, ROVER_PARM, holds_s={1: 1.5})
    assert pivot.time_s == pytest.approx(stopped.time_s)
    shallow = predict_route([(0.0, 0.0), (30.0, 0.0), (60.0, 10.0)], skid)
    assert not shallow.corners[0].stops  # below WP_PIVOT_ANGLE: blended


def test_short_legs_of_a_drawn_circle_are_crawled() -> None:
    # A 64-gon of radius 20 m: 1.96 m legs, too short for WP_SPEED 5; the rover crawls
    # below 1 m/s all the way (driven on ArduPilot SITL: 0.9–1.0 m/s, benchmarks/corner_model.py).
    ring = [(20.0 * math.cos(2 * math.pi * k / 64), 20.0 * math.sin(2 * math.pi * k / 64))
            for k in range(65)]
    prediction = predict_route(ring, ROVER_PARM)
    assert max(s.speed_m_s for s in prediction.track) < 1.1
    assert all(c.cut_m < 0.05 for c in prediction.corners)
    assert prediction.time_s > 120.0


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match="waypoint 1"):
        predict_route([(0.0, 0.0), (math.inf, 0.0)])
    assert predict_route([(1.0, 2.0)]).time_s == 0.0
    assert predict_route([(0.0, 0.0), (0.0, 0.0), (10.0, 0.0)]).corners == ()


@pytest.mark.parametrize("speed", [2.0, 5.0])
def test_the_closed_form_blend_is_the_blend_driven_along_the_route(speed: float) -> None:
    params = DrivingParams(wp_speed_m_s=speed, wp_radius_m=3.0)
    for turn in (20.0, 60.0, -90.0, 135.0):
        blend = corner_blend(turn, params)
        driven = corner_cut(turn, params)
        # The route's next leg starts one loop step on: at most WP_SPEED·dt deeper.
        assert blend.cut_m <= driven.cut_m <= blend.cut_m + speed * LOOP_DT_S
        assert blend.speed_m_s == pytest.approx(driven.speed_m_s, abs=0.05)
        assert blend.start_m == pytest.approx(driven.blend_start_m, abs=speed * LOOP_DT_S)
        # The curve leaves the first leg and joins the second start_m from the corner.
        h = math.radians(turn)
        assert blend.curve[0] == pytest.approx((-blend.start_m, 0.0), abs=1e-9)
        assert blend.curve[-1] == pytest.approx(
            (blend.start_m * math.cos(h), blend.start_m * math.sin(h)), abs=1e-9)
        assert min(math.hypot(*p) for p in blend.curve) == pytest.approx(blend.cut_m, abs=0.01)
    assert corner_blend(90.0, DrivingParams(skid_steering=True)).cut_m == 0.0  # a pivot
