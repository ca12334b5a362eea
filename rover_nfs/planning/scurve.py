"""ArduPilot's jerk-limited speed profile along one straight leg (``AP_Math/SCurve.cpp``).

A port of the parts of ``SCurve`` that ArduPilot Rover's waypoint navigation uses
(``AR_WPNav::set_desired_location`` calls ``SCurve::calculate_track`` for every leg): the leg
from rest to rest, in 23 segments (``SCurve::add_segments``): a jerk-limited acceleration to the
leg's speed, a constant speed, and the mirror-image deceleration. Each jerk pulse is a raised
cosine of duration ``tj = jerk·π / (2·snap)`` rising to the jerk limit
(``SCurve::calculate_path``, ``SCurve::add_segment_incr_jerk``/``add_segment_decr_jerk``);
positions, speeds and accelerations at a time come from ``SCurve::get_jerk_accel_vel_pos_at_time``.
The formulas are ArduPilot's, term for term (in double rather than single precision), so that
the times at which a corner's blend starts agree with the vehicle's.

Pure: no I/O, no clock; the caller advances each leg's time.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

__all__ = ["SCurveLeg", "Segment"]

# Segment indices, as SCurve.cpp numbers them.
SEG_INIT = 0
SEG_ACCEL_END = 7
SEG_SPEED_CHANGE_END = 14
SEG_CONST = 15
SEG_DECEL_START = 15
SEG_DECEL_END = 22
SEGMENTS = 23

CONSTANT, POSITIVE, NEGATIVE = 0, 1, 2


@dataclass
class Segment:
    end_time_s: float
    kind: int
    jerk_ref: float
    end_accel: float
    end_vel: float
    end_pos: float


def _safe_sqrt(x: float) -> float:
    # AP_Math safe_sqrt: 0 for negative or non-finite arguments.
    return math.sqrt(x) if math.isfinite(x) and x > 0.0 else 0.0


def _powf(base: float, exponent: float) -> float:
    # C's powf: NaN (not a complex number) for a negative base and a fractional exponent.
    if base < 0.0 and not float(exponent).is_integer():
        return math.nan
    return float(base ** exponent)


def calculate_path(sm: float, jm: float, v0: float, am: float, vm: float, length: float,
                   ) -> tuple[float, float, float, float, float]:
    """``SCurve::calculate_path``: ``(Jm, tj, t2, t4, t6)`` for a speed change from ``v0``
    towards ``vm`` within ``length`` (half the leg)."""
    if not (sm > 0 and jm > 0 and am > 0 and vm > 0 and length > 0) or v0 >= vm:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    tj = jm * math.pi / (2 * sm)
    at = min(am, (vm - v0) / (2.0 * tj), (length + 4.0 * v0 * tj) / (4.0 * tj * tj))
    big_l = length
    t2 = t4 = t6 = 0.0

    def t4_solution(am_: float, jm_: float) -> float:
        root = _safe_sqrt(am_ ** 4 / 4.0 + jm_ * jm_ * v0 * v0 + am_ * am_ * jm_ * jm_ * tj * tj
                          / 4.0 + am_ * jm_ * jm_ * big_l * 2.0 - am_ * am_ * jm_ * v0
                          + am_ ** 3 * jm_ * tj / 2.0 - am_ * jm_ * jm_ * v0 * tj)
        base = -jm_ * v0 - am_ * jm_ * tj * 1.5 - am_ * am_ * 1.5
        return max(min(-(v0 - vm + am_ * tj + am_ * am_ / jm_) / am_,
                       max((base + root) / (am_ * jm_), (base - root) / (am_ * jm_))), 0.0)

    if abs(at) < jm * tj:
        if v0 == 0.0:
            tj = min(tj, _powf(big_l * math.pi / (8.0 * sm), 0.25),
                     _powf(vm * math.pi / (4.0 * sm), 1.0 / 3.0),
                     _safe_sqrt(am * math.pi / (2.0 * sm)))
            jm = 2.0 * sm * tj / math.pi
            am = jm * tj
        else:
            am = at
            jm = am / tj
        if vm <= v0 + 2.0 * am * tj or big_l <= 4.0 * v0 * tj + 4.0 * am * tj * tj:
            t2 = t4 = t6 = 0.0
        else:
            t4 = t4_solution(am, jm)
    else:
        if (vm < v0 + am * tj + am * am / jm
                or big_l < (am ** 3 + am * jm * (v0 * 2.0 + am * tj * 2.0)) / (jm * jm)
                + v0 * tj * 2.0 + am * tj * tj):
            # "solution 5": the speed or the length does not allow a constant acceleration.
            j, t, v, el = jm, tj, v0, big_l
            q = j * j * t * t / 9.0 - j * v * 2.0 / 3.0
            r = (-(j * j) * el / 2.0 + j ** 3 * t ** 3 * 8.0 / 27.0
                 - j * t * (j * j * t * t + j * v * 2.0) / 3.0 + j * j * v * t)
            s = _safe_sqrt(r * r - q ** 3)
            cube = _powf(s - r, 1.0 / 3.0)
            cardano = j * t * (-2.0 / 3.0) + q / cube + cube
            root = _safe_sqrt((v * -4.0 + vm * 4.0 + j * t * t) / j)
            am = min(am, max(j * (t + root) * -0.5, j * (t - root) * -0.5), cardano)
            t2 = am / jm - tj
            t6 = t2
        else:
            t2 = am / jm - tj
            t4 = t4_solution(am, jm)
            t6 = t2
    outputs = (jm, tj, t2, t4, t6)
    if not all(math.isfinite(x) and x >= 0.0 for x in outputs):
        return 0.0, tj, 0.0, 0.0, 0.0  # ArduPilot zeroes them too (an internal error there)
    return outputs


class SCurveLeg:
    """One leg's profile (``SCurve``): built by ``calculate_track`` with ArduPilot Rover's
    limits, then advanced in time by the caller."""

    def __init__(self, length_m: float, speed_m_s: float, accel_m_s2: float, jerk_m_s3: float,
                 snap_m_s4: float) -> None:
        self.length_m = length_m
        self.speed_max_m_s = speed_m_s
        self.accel_max_m_s2 = accel_m_s2
        self.time_s = 0.0
        self.segments: list[Segment] = [Segment(0.0, CONSTANT, 0.0, 0.0, 0.0, 0.0)]
        if length_m > 0.0:
            self._add_segments(length_m, snap_m_s4, jerk_m_s3)
        # Made once: a route's prediction asks for them hundreds of thousands of times.
        self.valid = len(self.segments) == SEGMENTS
        self._end_times = [segment.end_time_s for segment in self.segments]
        self.time_end_s = self.segments[SEG_DECEL_END].end_time_s if self.valid else 0.0

    # -- building (SCurve::add_segments and its helpers) --------------------------------------
    def _add(self, end_time: float, kind: int, jerk: float, accel: float, vel: float,
             pos: float) -> None:
        self.segments.append(Segment(end_time, kind, jerk, accel, vel, pos))

    def _const_jerk(self, tj: float, j0: float) -> None:
        p = self.segments[-1]
        if not tj > 0:
            self._add(p.end_time_s, CONSTANT, j0, p.end_accel, p.end_vel, p.end_pos)
            return
        self._add(p.end_time_s + tj, CONSTANT, j0, p.end_accel + j0 * tj,
                  p.end_vel + p.end_accel * tj + 0.5 * j0 * tj * tj,
                  p.end_pos + p.end_vel * tj + 0.5 * p.end_accel * tj * tj + j0 * tj ** 3 / 6.0)

    def _raised_jerk(self, tj: float, jm: float, kind: int) -> None:
        p = self.segments[-1]
        if not tj > 0:
            self._add(p.end_time_s, CONSTANT, 0.0, p.end_accel, p.end_vel, p.end_pos)
            return
        beta = math.pi / tj
        alpha = jm * 0.5
        a_t = alpha * tj
        v_t = alpha * (tj * tj * 0.5 - 2.0 / (beta * beta))
        p_t = alpha * ((-1.0 / (beta * beta)) * tj + tj ** 3 / 6.0)
        if kind == POSITIVE:
            self._add(p.end_time_s + tj, POSITIVE, jm, p.end_accel + a_t,
                      p.end_vel + p.end_accel * tj + v_t,
                      p.end_pos + p.end_vel * tj + 0.5 * p.end_accel * tj * tj + p_t)
            return
        a2 = jm * tj
        v2 = jm * tj * tj
        p2 = alpha * ((-1.0 / (beta * beta)) * 2.0 * tj + (4.0 / 3.0) * tj ** 3)
        self._add(p.end_time_s + tj, NEGATIVE, jm, (p.end_accel - a_t) + a2,
                  (p.end_vel - v_t) + (p.end_accel - a_t) * tj + v2,
                  (p.end_pos - p_t) + (p.end_vel - v_t) * tj
                  + 0.5 * (p.end_accel - a_t) * tj * tj + p2)

    def _jerks(self, tj: float, jm: float, tcj: float) -> None:
        self._raised_jerk(tj, jm, POSITIVE)
        self._const_jerk(tcj, jm)
        self._raised_jerk(tj, jm, NEGATIVE)

    def _add_segments(self, length_m: float, snap: float, jerk: float) -> None:
        jm, tj, t2, t4, t6 = calculate_path(snap, jerk, 0.0, self.accel_max_m_s2,
                                            self.speed_max_m_s, length_m * 0.5)
        self._jerks(tj, jm, t2)
        self._const_jerk(t4, 0.0)
        self._jerks(tj, -jm, t6)
        self.segments[SEG_ACCEL_END].end_accel = 0.0
        for _ in range(7):  # the speed-change segments Rover never uses
            self._const_jerk(0.0, 0.0)
        mid = self.segments[SEG_SPEED_CHANGE_END]
        t15 = max(0.0, (length_m - 2.0 * mid.end_pos) / mid.end_vel) if mid.end_vel > 0 else 0.0
        self._const_jerk(t15, 0.0)
        self._jerks(tj, -jm, t6)
        self._const_jerk(t4, 0.0)
        self._jerks(tj, jm, t2)
        self.segments[SEG_DECEL_END].end_accel = 0.0
        self.segments[SEG_DECEL_END].end_vel = 0.0
        if len(self.segments) != SEGMENTS:
            self.segments = self.segments[:1]

    # -- times (SCurve::time_end, get_time_remaining, time_accel_end, time_decel_start) -------
    @property
    def time_remaining_s(self) -> float:
        return self.time_end_s - self.time_s if self.valid else 0.0

    @property
    def time_accel_end_s(self) -> float:
        return self.segments[SEG_ACCEL_END].end_time_s if self.valid else 0.0

    @property
    def time_decel_start_s(self) -> float:
        return self.segments[SEG_DECEL_START].end_time_s if self.valid else 0.0

    def advance(self, dt_s: float) -> None:
        """``SCurve::advance_time``."""
        self.time_s = min(self.time_s + dt_s, self.time_end_s)

    def finished(self) -> bool:
        """``SCurve::finished``: the time is at the end or the position at the leg's end."""
        return self.time_s >= self.time_end_s or self.state_at(self.time_s)[2] >= self.length_m

    def state_at(self, time_s: float) -> tuple[float, float, float]:
        """(acceleration m/s², speed m/s, distance m along the leg) at ``time_s``
        (``SCurve::get_jerk_accel_vel_pos_at_time``)."""
        if not self.valid:
            return 0.0, 0.0, 0.0
        segs = self.segments
        # The first segment ending after time_s (end times never decrease): SCurve's scan.
        pnt = bisect.bisect_right(self._end_times, time_s)
        if pnt == 0 or pnt == SEGMENTS:
            s = segs[0] if pnt == 0 else segs[-1]
            kind, jm, tj, t0 = CONSTANT, 0.0, 0.0, s.end_time_s
        else:
            s = segs[pnt - 1]
            kind, jm = segs[pnt].kind, segs[pnt].jerk_ref
            tj, t0 = segs[pnt].end_time_s - s.end_time_s, s.end_time_s
        a0, v0, p0 = s.end_accel, s.end_vel, s.end_pos
        t = time_s - t0
        if kind == CONSTANT or not tj > 0:
            at = a0 + jm * t
            vt = v0 + a0 * t + 0.5 * jm * t * t
            pt = p0 + v0 * t + 0.5 * a0 * t * t + jm * t ** 3 / 6.0
            if kind != CONSTANT:
                at, vt, pt = a0, v0, p0
        else:
            alpha = jm * 0.5
            beta = math.pi / tj
            if kind == POSITIVE:
                at = a0 + alpha * t - (alpha / beta) * math.sin(beta * t)
                vt = (v0 + a0 * t + alpha * 0.5 * t * t + (alpha / beta ** 2) * math.cos(beta * t)
                      - alpha / beta ** 2)
                pt = (p0 + v0 * t + 0.5 * a0 * t * t - (alpha / beta ** 2) * t
                      + alpha * t ** 3 / 6.0 + (alpha / beta ** 3) * math.sin(beta * t))
            else:
                a_t = alpha * tj
                v_t = alpha * (tj * tj * 0.5 - 2.0 / beta ** 2)
                p_t = alpha * ((-1.0 / beta ** 2) * tj + tj ** 3 / 6.0)
                u = t + tj
                at = (a0 - a_t) + alpha * u - (alpha / beta) * math.sin(beta * u)
                vt = ((v0 - v_t) + (a0 - a_t) * t + 0.5 * alpha * u * u
                      + (alpha / beta ** 2) * math.cos(beta * u) - alpha / beta ** 2)
                pt = ((p0 - p_t) + (v0 - v_t) * t + 0.5 * (a0 - a_t) * t * t
                      - (alpha / beta ** 2) * u + (alpha / 6.0) * u ** 3
                      + (alpha / beta ** 3) * math.sin(beta * u))
        return at, vt, max(0.0, pt)
