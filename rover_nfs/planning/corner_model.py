"""How ArduPilot Rover drives a route in AUTO: the track through each corner, the cut, the speed
and the driving time, from the vehicle's own waypoint navigation (V4.7.0-dev).

What ArduPilot does (the sources this follows; paths in the ArduPilot tree):

- ``Rover/mode_auto.cpp`` ``ModeAuto::do_nav_wp``: a waypoint with a hold (param1 > 0) or the
  last navigation item is driven to a stop (``set_desired_location(dest)``); any other is given
  the next waypoint too (``set_desired_location(dest, next)``), so that the corner is blended.
- ``libraries/AR_WPNav/AR_WPNav.cpp`` ``AR_WPNav::init``: the speed is ``WP_SPEED`` (default
  2 m/s, at least 0.05), the acceleration ``min(WP_ACCEL, min(ATC_ACCEL_MAX, ATC_DECEL_MAX))``
  (``WP_ACCEL`` 0: the ATC value; ``ATC_ACCEL_MAX`` default 1 m/s², ``ATC_DECEL_MAX`` 0: the
  same; both 0: 20 m/s²), the jerk ``WP_JERK`` (0: numerically the acceleration), the lateral
  acceleration ``ATC_TURN_MAX_G`` (default 0.6, at least 0.1) × 9.80665
  (``AR_AttitudeControl::get_turn_lat_accel_max``), the snap 15 m/s⁴ (``AR_WPNAV_SNAP_MAX``).
  ``AR_WPNav::set_desired_location``: every leg is an S-curve from rest to rest
  (``SCurve::calculate_track``, see :mod:`rover_nfs.planning.scurve`); with a next waypoint the
  next leg's S-curve is computed too and the waypoint is "fast", unless a pivot turn would
  start there (``AR_PivotTurn::would_activate``: skid steering and a turn of more than
  ``WP_PIVOT_ANGLE``, default 60°). ``AR_WPNav::advance_wp_target_along_track``: each 20 ms
  (Rover's 50 Hz loop) the target moves along ``_scurve_this_leg.advance_target_along_track(
  prev, next, wp_radius, lat_accel_max, fast_waypoint, dt)`` with ``wp_radius =
  MAX(WP_RADIUS, TURN_RADIUS)`` (``WP_RADIUS`` default 2 m; ``TURN_RADIUS`` default 0.9 m, 0 on
  a skid-steering rover: ``Rover::one_second_loop`` calls ``AR_WPNav::set_turn_params``).
- ``libraries/AP_Math/SCurve.cpp`` ``SCurve::advance_target_along_track``: the target is the sum
  of the previous leg's remainder, this leg and, once started, the next leg, each on its own
  line: the legs' speed profiles overlap in time. The next leg starts at the first step at
  which this leg is decelerating, its remaining time τ is at most the next leg's acceleration
  time, and the point half-way through the overlap (τ/2 after now on both legs) is within
  ``wp_radius`` of the corner, slower than ``WP_SPEED`` and accelerating less than the lateral
  limit. By symmetry (each leg's deceleration mirrors its acceleration) that mid-point is the
  track's closest point to the corner: at distance ``cut = 2·d(τ/2)·sin(θ/2)`` from it, with
  speed ``2·v(τ/2)·cos(θ/2)``, where θ is the turn and d, v the distance and speed a leg
  covers from rest in that time. For long legs the time bound gives ``cut = 2·d(T/2)·sin(θ/2)``
  (T the time to reach ``WP_SPEED``), and the radius caps it just below ``wp_radius``; the speed
  bound never binds (at τ = T it is ``WP_SPEED·cos(θ/2)``). The leg is done (the mission moves
  on) once the next leg's elapsed time reaches this leg's remaining time.
- ``AR_WPNav.cpp``: a waypoint that is not fast is reached when the target has arrived and the
  vehicle is within ``WP_RADIUS`` or past the finish line; a pivot turn then turns in place at
  up to ``WP_PIVOT_RATE`` (default 60°/s) and waits ``WP_PIVOT_DELAY`` (default 0 s)
  (``AR_PivotTurn``), and the next leg starts from rest.
- ``libraries/APM_Control/AR_PosControl.cpp`` ``AR_PosControl::update``: the vehicle follows the
  target with the target's velocity and acceleration fed forward plus ``PSC_POS_P`` (0.2) on
  the position error; its desired speed is not let fall below ``min(|target velocity|,
  sqrt(0.5·lateral limit·TURN_RADIUS))`` (1.63 m/s with the defaults) unless stopping, so in a
  sharp corner it keeps speed while its heading catches up and drives wider than the target.
  ``AR_WPNav::advance_wp_target_along_track`` slows the S-curve's clock when the vehicle falls
  behind (``_track_scalar_dt``).

What is modelled: the target's track and timing, exactly as above (the legs' S-curves, the
moment each blend starts, holds, pivot turns as a stop and a turn in place, the stop at the
last waypoint), taken as the track the rover drives. What is not: the vehicle's lag behind the
target and its steering limits, the S-curve clock slowing when the vehicle lags, the vehicle's
initial turn from its heading onto the first leg, ``DO_CHANGE_SPEED``, object avoidance,
reversing, the speed nudge, and the time to accelerate a pivot turn. Measured on ArduPilot
SITL (``benchmarks/corner_model.py``, rover.parm: WP_SPEED 5, WP_RADIUS 3): times within 1%,
cuts within 0.2 m up to 90°; at 135° the vehicle cuts less than the target (1.9 m against
3.0 m at 5 m/s) and swings up to 0.95 m outside the next leg, which this model does not
predict.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import ClassVar

from rover_nfs.planning.scurve import SCurveLeg

__all__ = [
    "CornerBlend",
    "CornerPrediction",
    "DrivingParams",
    "RoutePrediction",
    "TrackSample",
    "corner_blend",
    "corner_cut",
    "predict_route",
]

GRAVITY_M_S2 = 9.80665  # GRAVITY_MSS in AP_Math/definitions.h
SNAP_M_S4 = 15.0  # AR_WPNAV_SNAP_MAX
SPEED_MIN_M_S = 0.05  # AR_WPNAV_SPEED_MIN
ACCEL_NO_LIMIT_M_S2 = 20.0  # AR_WPNAV_ACCEL_MAX: ATC_ACCEL_MAX 0 means no limit
LOOP_DT_S = 0.02  # Rover's scheduler runs at 50 Hz (SCHED_LOOP_RATE)


@dataclass(frozen=True)
class DrivingParams:
    """The vehicle parameters that shape how Rover drives a route, with ArduPilot's defaults."""

    wp_speed_m_s: float = 2.0  # WP_SPEED
    wp_radius_m: float = 2.0  # WP_RADIUS
    wp_accel_m_s2: float = 0.0  # WP_ACCEL (0: the ATC limit)
    wp_jerk_m_s3: float = 0.0  # WP_JERK (0: numerically the acceleration)
    atc_accel_max_m_s2: float = 1.0  # ATC_ACCEL_MAX
    atc_decel_max_m_s2: float = 0.0  # ATC_DECEL_MAX (0: ATC_ACCEL_MAX)
    turn_max_g: float = 0.6  # ATC_TURN_MAX_G
    turn_radius_m: float = 0.9  # TURN_RADIUS
    pivot_angle_deg: float = 60.0  # WP_PIVOT_ANGLE
    pivot_rate_deg_s: float = 60.0  # WP_PIVOT_RATE
    pivot_delay_s: float = 0.0  # WP_PIVOT_DELAY
    #: A skid-steering rover (SERVO functions throttle left/right) pivots and has no turn radius.
    skid_steering: bool = False

    #: ArduPilot's parameter name for each field (skid_steering is not one parameter).
    NAMES: ClassVar[dict[str, str]] = {
        "WP_SPEED": "wp_speed_m_s", "WP_RADIUS": "wp_radius_m", "WP_ACCEL": "wp_accel_m_s2",
        "WP_JERK": "wp_jerk_m_s3", "ATC_ACCEL_MAX": "atc_accel_max_m_s2",
        "ATC_DECEL_MAX": "atc_decel_max_m_s2", "ATC_TURN_MAX_G": "turn_max_g",
        "TURN_RADIUS": "turn_radius_m", "WP_PIVOT_ANGLE": "pivot_angle_deg",
        "WP_PIVOT_RATE": "pivot_rate_deg_s", "WP_PIVOT_DELAY": "pivot_delay_s",
    }

    @classmethod
    def from_params(cls, params: Mapping[str, float], *, skid_steering: bool = False,
                    ) -> DrivingParams:
        """From a vehicle's parameters by ArduPilot name (others ignored, missing ones at
        their defaults), e.g. those of Tools/autotest/default_params/rover.parm."""
        values: dict[str, float] = {}
        for name, attr in cls.NAMES.items():
            if name in params:
                value = float(params[name])
                if not math.isfinite(value):
                    raise ValueError(f"{name}: must be a finite number, got {params[name]!r}")
                values[attr] = value
        return cls(skid_steering=skid_steering, **values)

    # The limits AR_WPNav::init derives from the parameters.
    @property
    def speed_m_s(self) -> float:
        return max(SPEED_MIN_M_S, self.wp_speed_m_s)

    @property
    def accel_m_s2(self) -> float:
        decel = self.atc_decel_max_m_s2 if self.atc_decel_max_m_s2 > 0 else self.atc_accel_max_m_s2
        atc = min(self.atc_accel_max_m_s2, decel)
        if not atc > 0:
            atc = ACCEL_NO_LIMIT_M_S2
        return min(self.wp_accel_m_s2, atc) if self.wp_accel_m_s2 > 0 else atc

    @property
    def jerk_m_s3(self) -> float:
        return self.wp_jerk_m_s3 if self.wp_jerk_m_s3 > 0 else self.accel_m_s2

    @property
    def lat_accel_m_s2(self) -> float:
        return max(self.turn_max_g, 0.1) * GRAVITY_M_S2

    @property
    def corner_radius_m(self) -> float:
        """``MAX(WP_RADIUS, turn radius)``: how far from a corner its blend may pass."""
        return max(self.wp_radius_m, 0.0 if self.skid_steering else self.turn_radius_m)

    def pivots(self, turn_deg: float) -> bool:
        """``AR_PivotTurn::would_activate``: a turn in place instead of a blend."""
        return (self.skid_steering and self.pivot_angle_deg > 5
                and abs(turn_deg) > self.pivot_angle_deg)

    def leg(self, length_m: float) -> SCurveLeg:
        return SCurveLeg(length_m, self.speed_m_s, self.accel_m_s2, self.jerk_m_s3, SNAP_M_S4)


@dataclass(frozen=True)
class TrackSample:
    time_s: float
    x_m: float
    y_m: float
    speed_m_s: float


@dataclass(frozen=True)
class CornerPrediction:
    """One interior waypoint of the route."""

    index: int  # the waypoint's index in the route
    turn_deg: float  # heading change, signed (positive: to the left, counter-clockwise)
    cut_m: float  # the track's closest distance to the waypoint
    speed_m_s: float  # the speed there
    time_s: float  # when the track is closest to it, from the start
    blend_start_m: float  # how far before the waypoint the next leg started (0: a stop)
    stops: bool  # driven to a stop (a hold, a pivot turn)


@dataclass(frozen=True)
class RoutePrediction:
    track: tuple[TrackSample, ...]
    corners: tuple[CornerPrediction, ...]
    time_s: float  # from the start at rest to the stop at the last waypoint
    length_m: float  # of the track

    def track_xy(self) -> list[tuple[float, float]]:
        return [(s.x_m, s.y_m) for s in self.track]


@dataclass
class _Leg:
    start: tuple[float, float]
    unit: tuple[float, float]
    curve: SCurveLeg
    fast: bool = False  # blends into the next leg
    blend_start_m: float = 0.0
    stop_s: float = 0.0  # hold and pivot time at its end
    first_sample: int = 0  # the first track sample while this is the current leg


def _turn_deg(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
    """``AR_WPNav::get_corner_angle``: the heading change at b, in (-180, 180]."""
    h1 = math.atan2(b[1] - a[1], b[0] - a[0])
    h2 = math.atan2(c[1] - b[1], c[0] - b[0])
    d = math.degrees(h2 - h1)
    return (d + 180.0) % 360.0 - 180.0 if d != 180.0 else 180.0


def _next_leg_starts(this: _Leg, nxt: _Leg, params: DrivingParams) -> bool:
    """The test of ``SCurve::advance_target_along_track`` for starting the next leg now."""
    c, n = this.curve, nxt.curve
    if (n.time_s != 0.0 or c.time_s < c.time_decel_start_s
            or c.time_remaining_s > n.time_accel_end_s):
        return False
    half = c.time_remaining_s * 0.5
    a1, v1, p1 = c.state_at(c.time_s + half)
    a2, v2, p2 = n.state_at(half)
    (ux, uy), (wx, wy) = this.unit, nxt.unit
    back = c.length_m - p1
    pos = math.hypot(-back * ux + p2 * wx, -back * uy + p2 * wy)
    vel = math.hypot(v1 * ux + v2 * wx, v1 * uy + v2 * wy)
    acc = math.hypot(a1 * ux + a2 * wx, a1 * uy + a2 * wy)
    speed_min = min(c.speed_max_m_s, n.speed_max_m_s)
    return pos < params.corner_radius_m and vel < speed_min and acc < params.lat_accel_m_s2


def predict_route(waypoints: Sequence[tuple[float, float]], params: DrivingParams | None = None,
                  *, holds_s: Mapping[int, float] | None = None, dt_s: float = LOOP_DT_S,
                  ) -> RoutePrediction:
    """The track, the corners and the time of a route driven in AUTO from rest at
    ``waypoints[0]`` through the others to a stop at the last (local metres, x east, y north or
    any right-handed frame). ``holds_s``: a hold in seconds at a waypoint, by index (Rover
    stops there). Waypoints on top of the one before are skipped, as zero-length legs are."""
    params = params or DrivingParams()
    holds = dict(holds_s or {})
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
    points: list[tuple[float, float]] = []
    indices: list[int] = []
    for i, p in enumerate(waypoints):
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            raise ValueError(f"waypoint {i}: not a finite point: {p!r}")
        if not points or math.dist(points[-1], p) > 1e-6:
            points.append((float(p[0]), float(p[1])))
            indices.append(i)
    if len(points) < 2:
        start = points[0] if points else (0.0, 0.0)
        return RoutePrediction((TrackSample(0.0, *start, 0.0),), (), 0.0, 0.0)
    legs: list[_Leg] = []
    for k in range(len(points) - 1):
        a, b = points[k], points[k + 1]
        length = math.dist(a, b)
        legs.append(_Leg(a, ((b[0] - a[0]) / length, (b[1] - a[1]) / length), params.leg(length)))
    turns: list[float] = []
    for k in range(1, len(points) - 1):
        turn = _turn_deg(points[k - 1], points[k], points[k + 1])
        turns.append(turn)
        hold = max(0.0, holds.get(indices[k], 0.0))
        pivot = params.pivots(turn)
        legs[k - 1].fast = hold <= 0 and not pivot
        legs[k - 1].stop_s = hold + (
            abs(turn) / params.pivot_rate_deg_s + params.pivot_delay_s
            if pivot and params.pivot_rate_deg_s > 0 else 0.0)
    legs[-1].stop_s = max(0.0, holds.get(indices[-1], 0.0))

    samples: list[TrackSample] = [TrackSample(0.0, *points[0], 0.0)]
    t = 0.0
    prev: _Leg | None = None
    k = 0
    while k < len(legs):
        this = legs[k]
        nxt = legs[k + 1] if this.fast else None
        prev_xy = (0.0, 0.0)
        t += dt_s
        x, y = this.start
        vx = vy = 0.0
        if prev is not None and prev.curve.time_remaining_s > 0:
            prev.curve.advance(dt_s)
            _, v, dist_m = prev.curve.state_at(prev.curve.time_s)
            back = dist_m - prev.curve.length_m
            prev_xy = (back * prev.unit[0], back * prev.unit[1])
            vx, vy = v * prev.unit[0], v * prev.unit[1]
        this.curve.advance(dt_s)
        _, v, dist_m = this.curve.state_at(this.curve.time_s)
        x += prev_xy[0] + dist_m * this.unit[0]
        y += prev_xy[1] + dist_m * this.unit[1]
        vx += v * this.unit[0]
        vy += v * this.unit[1]
        finished = this.curve.finished()
        if nxt is not None:
            started = nxt.curve.time_s > 0.0
            if not started and _next_leg_starts(this, nxt, params):
                this.blend_start_m = this.curve.length_m - this.curve.state_at(this.curve.time_s)[2]
                started = True
            if started:
                nxt.curve.advance(dt_s)
                _, v, dist_m = nxt.curve.state_at(nxt.curve.time_s)
                x += dist_m * nxt.unit[0]
                y += dist_m * nxt.unit[1]
                vx += v * nxt.unit[0]
                vy += v * nxt.unit[1]
                if nxt.curve.time_s >= this.curve.time_remaining_s:
                    finished = True
        samples.append(TrackSample(t, x, y, math.hypot(vx, vy)))
        if finished:
            if nxt is None:
                # A stop (the target at the waypoint): the hold or the pivot, then from rest.
                if this.stop_s > 0:
                    t += this.stop_s
                    samples.append(TrackSample(t, x, y, 0.0))
                prev = None
            else:
                prev = this
            k += 1
            if k < len(legs):
                legs[k].first_sample = len(samples)
    ends = [leg.first_sample for leg in legs[2:]] + [len(samples)]
    corners = tuple(_corner(points[k + 1], indices[k + 1], turns[k], legs[k],
                            samples[legs[k].first_sample:ends[k]])
                    for k in range(len(turns)))
    length = sum(math.dist((a.x_m, a.y_m), (b.x_m, b.y_m)) for a, b in pairwise(samples))
    return RoutePrediction(tuple(samples), corners, t, length)


def _corner(point: tuple[float, float], index: int, turn_deg: float, leg: _Leg,
            samples: Sequence[TrackSample]) -> CornerPrediction:
    best = min(samples, key=lambda s: math.dist((s.x_m, s.y_m), point))
    return CornerPrediction(index=index, turn_deg=turn_deg,
                            cut_m=math.dist((best.x_m, best.y_m), point),
                            speed_m_s=best.speed_m_s, time_s=best.time_s,
                            blend_start_m=leg.blend_start_m, stops=not leg.fast)


def corner_cut(turn_deg: float, params: DrivingParams | None = None, *,
               leg_m: float | None = None) -> CornerPrediction:
    """The cut and speed at one corner of ``turn_deg`` between two legs of ``leg_m`` each
    (default: long enough to reach ``WP_SPEED`` on both)."""
    params = params or DrivingParams()
    if leg_m is None:
        leg_m = 2.0 * params.speed_m_s * (params.speed_m_s / params.accel_m_s2
                                          + params.accel_m_s2 / params.jerk_m_s3 + 1.0)
    h = math.radians(turn_deg)
    route = [(-leg_m, 0.0), (0.0, 0.0), (leg_m * math.cos(h), leg_m * math.sin(h))]
    return predict_route(route, params).corners[0]


@dataclass(frozen=True)
class CornerBlend:
    """The curve through one corner between legs long enough to reach ``WP_SPEED`` (closed
    form, no stepping along the route): the next leg starts ``overlap_s`` before this one
    ends, and for ``σ`` in ``[0, overlap_s]`` the track is ``C − d(overlap_s − σ)·u₁ + d(σ)·u₂``
    (C the corner, u₁ and u₂ the legs' directions, d the distance a leg covers from rest in a
    time: a decelerating leg's remaining distance mirrors it)."""

    turn_deg: float
    overlap_s: float  # τ
    cut_m: float  # 2·d(τ/2)·sin(θ/2): the curve's closest distance to the corner
    speed_m_s: float  # 2·v(τ/2)·cos(θ/2), there
    start_m: float  # d(τ): the curve leaves the leg this far before the corner, and joins
    #: the next leg as far after it
    curve: tuple[tuple[float, float], ...]  # the curve, the corner at (0, 0), u₁ = +x


def corner_blend(turn_deg: float, params: DrivingParams | None = None,
                 *, step_s: float = LOOP_DT_S) -> CornerBlend:
    """The blend :func:`predict_route` drives through a corner of ``turn_deg`` between long
    legs, found as ``SCurve::advance_target_along_track`` finds it: the first loop step, as
    the remaining time τ falls from the next leg's acceleration time, at which the curve's
    mid-point is within ``MAX(WP_RADIUS, TURN_RADIUS)``, slower than ``WP_SPEED`` and
    accelerating less than the lateral limit. A pivot turn gives τ = 0 (a stop at the
    corner)."""
    params = params or DrivingParams()
    speed = params.speed_m_s
    # A leg long enough for a full acceleration and deceleration: its profile from rest.
    leg = params.leg(4.0 * speed * (speed / params.accel_m_s2
                                    + params.accel_m_s2 / params.jerk_m_s3 + 1.0))
    t_accel = leg.time_accel_end_s
    h = math.radians(turn_deg)
    u1, u2 = (1.0, 0.0), (math.cos(h), math.sin(h))
    half = abs(math.sin(h / 2.0))
    tau = 0.0
    if not params.pivots(turn_deg):
        tau = t_accel
        while tau > 0.0:
            a, v, d = leg.state_at(tau / 2.0)
            if (2.0 * d * half < params.corner_radius_m and 2.0 * v * math.cos(h / 2.0) < speed
                    and 2.0 * a * half < params.lat_accel_m_s2):
                break
            tau -= step_s
        tau = max(tau, 0.0)
    _, v_mid, d_mid = leg.state_at(tau / 2.0)
    samples = max(2, math.ceil(tau / step_s) + 1)
    curve = []
    for k in range(samples):
        sigma = tau * k / (samples - 1)
        back, ahead = leg.state_at(tau - sigma)[2], leg.state_at(sigma)[2]
        curve.append((-back * u1[0] + ahead * u2[0], -back * u1[1] + ahead * u2[1]))
    return CornerBlend(turn_deg=turn_deg, overlap_s=tau, cut_m=2.0 * d_mid * half,
                       speed_m_s=2.0 * v_mid * abs(math.cos(h / 2.0)),
                       start_m=leg.state_at(tau)[2], curve=tuple(curve))
