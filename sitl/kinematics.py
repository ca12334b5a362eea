"""Rover motion: a unicycle with speed, acceleration and turn-rate limits, and a leg follower.

Units: metres, seconds, degrees. Positions are local east/north metres around home; headings
are compass degrees (0 north, 90 east). :class:`Unicycle` integrates one pose; the
:func:`follow_leg` steering law turns a leg (origin → destination) into a desired heading and
speed the way Rover's waypoint controller does: aim at a point a little ahead on the line,
slow for large heading errors and before a final stop. Nothing here knows about MAVLink.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

__all__ = ["LegCommand", "MotionLimits", "Pose", "Unicycle", "along_path_m", "bearing_deg",
           "circling", "follow_leg", "follow_path"]


@dataclass(frozen=True, slots=True)
class Pose:
    """Where the rover is and how it moves."""

    x_east_m: float = 0.0
    y_north_m: float = 0.0
    heading_deg: float = 0.0
    speed_m_s: float = 0.0


@dataclass(frozen=True, slots=True)
class MotionLimits:
    """Physical limits, from ``WP_SPEED``, ``ATC_ACCEL_MAX`` and ``ATC_STR_RAT_MAX``."""

    speed_max_m_s: float = 2.0
    accel_max_m_s2: float = 1.0
    turn_rate_max_deg_s: float = 120.0


@dataclass(frozen=True, slots=True)
class LegCommand:
    """What the controller asks of the vehicle for one step."""

    heading_deg: float
    speed_m_s: float


def _wrap_180(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


def bearing_deg(from_xy: tuple[float, float], to_xy: tuple[float, float]) -> float:
    """Compass bearing from one local point to another."""
    return math.degrees(math.atan2(to_xy[0] - from_xy[0], to_xy[1] - from_xy[1])) % 360.0


class Unicycle:
    """A rover that accelerates, turns at a limited rate and moves along its heading."""

    def __init__(self, pose: Pose, limits: MotionLimits) -> None:
        self.pose = pose
        self.limits = limits

    def step(self, dt_s: float, command: LegCommand) -> Pose:
        """Advance by ``dt_s`` towards ``command``; returns (and keeps) the new pose."""
        p, lim = self.pose, self.limits
        target_speed = min(max(command.speed_m_s, 0.0), lim.speed_max_m_s)
        dv = target_speed - p.speed_m_s
        max_dv = lim.accel_max_m_s2 * dt_s
        speed = p.speed_m_s + max(-max_dv, min(max_dv, dv))
        error = _wrap_180(command.heading_deg - p.heading_deg)
        max_turn = lim.turn_rate_max_deg_s * dt_s
        heading = (p.heading_deg + max(-max_turn, min(max_turn, error))) % 360.0
        # Move along the mean heading of the step: second-order accurate on arcs.
        mean = math.radians(p.heading_deg + _wrap_180(heading - p.heading_deg) / 2.0)
        distance = (p.speed_m_s + speed) / 2.0 * dt_s
        self.pose = Pose(
            p.x_east_m + distance * math.sin(mean),
            p.y_north_m + distance * math.cos(mean),
            heading,
            speed,
        )
        return self.pose


def follow_leg(
    pose: Pose,
    origin_xy: tuple[float, float],
    destination_xy: tuple[float, float],
    *,
    speed_m_s: float,
    accel_max_m_s2: float,
    lookahead_m: float,
    stop_at_destination: bool,
) -> LegCommand:
    """Heading and speed to follow the line origin → destination.

    Aims at the point ``lookahead_m`` beyond the rover's projection on the line (never beyond
    the destination), slows with the cosine of the heading error so it turns before it runs
    on, and, when it must stop at the destination, keeps to the speed it can brake from (and
    near it may stop to turn).
    """
    ox, oy = origin_xy
    dx, dy = destination_xy[0] - ox, destination_xy[1] - oy
    leg_m = math.hypot(dx, dy)
    here = (pose.x_east_m, pose.y_north_m)
    if leg_m < 1e-6:
        aim = destination_xy
    else:
        ux, uy = dx / leg_m, dy / leg_m
        along_m = (here[0] - ox) * ux + (here[1] - oy) * uy
        ahead_m = min(max(along_m, 0.0) + lookahead_m, leg_m)
        aim = (ox + ux * ahead_m, oy + uy * ahead_m)
    remaining_m = math.hypot(destination_xy[0] - here[0], destination_xy[1] - here[1])
    if math.hypot(aim[0] - here[0], aim[1] - here[1]) < 1e-6:
        return LegCommand(pose.heading_deg, 0.0)
    heading = bearing_deg(here, aim)
    error_rad = math.radians(_wrap_180(heading - pose.heading_deg))
    # Under way it keeps a tenth of its speed whatever the heading error, so it never stalls
    # on a line; in the last lookahead before a stop it may slow to nothing and turn on the
    # spot, or a rover that arrives off the line at speed circles its destination for ever.
    floor = 0.0 if stop_at_destination and remaining_m < lookahead_m else 0.1
    speed = speed_m_s * max(math.cos(error_rad), floor)
    if stop_at_destination:
        speed = min(speed, math.sqrt(2.0 * accel_max_m_s2 * remaining_m))
    return LegCommand(heading, speed)


def along_path_m(path: tuple[tuple[float, float], ...], here: tuple[float, float],
                 ) -> tuple[float, float]:
    """The distance along ``path`` (a polyline) of its point nearest ``here``, and the path's
    length."""
    best_m, best_along, along = math.inf, 0.0, 0.0
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        dx, dy = bx - ax, by - ay
        seg = math.hypot(dx, dy)
        t = 0.0 if seg == 0.0 else max(0.0, min(seg, ((here[0] - ax) * dx + (here[1] - ay) * dy)
                                                / seg))
        px, py = (ax + dx * t / seg, ay + dy * t / seg) if seg else (ax, ay)
        gap = math.hypot(here[0] - px, here[1] - py)
        if gap <= best_m:
            best_m, best_along = gap, along + t
        along += seg
    return best_along, along


def _point_at(path: tuple[tuple[float, float], ...], at_m: float) -> tuple[float, float]:
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        seg = math.hypot(bx - ax, by - ay)
        if at_m <= seg and seg > 0.0:
            return (ax + (bx - ax) * at_m / seg, ay + (by - ay) * at_m / seg)
        at_m -= seg
    return path[-1]


def follow_path(
    pose: Pose,
    path: tuple[tuple[float, float], ...],
    *,
    speed_m_s: float,
    accel_max_m_s2: float,
    lookahead_m: float,
    stop_at_m: float | None,
) -> LegCommand:
    """Heading and speed to follow the polyline ``path`` (a corner's blend, the leg, the next
    corner's): aims ``lookahead_m`` along it beyond the rover's nearest point, slows with the
    cosine of the heading error, and with ``stop_at_m`` brakes to stop that far along it."""
    here = (pose.x_east_m, pose.y_north_m)
    along, length = along_path_m(path, here)
    aim = _point_at(path, min(along + lookahead_m, length))
    if math.hypot(aim[0] - here[0], aim[1] - here[1]) < 1e-6:
        return LegCommand(pose.heading_deg, 0.0)
    heading = bearing_deg(here, aim)
    error_rad = math.radians(_wrap_180(heading - pose.heading_deg))
    speed = speed_m_s * max(math.cos(error_rad), 0.1)
    if stop_at_m is not None:
        speed = min(speed, math.sqrt(2.0 * accel_max_m_s2 * max(stop_at_m - along, 0.0)))
    return LegCommand(heading, speed)


def circling(pose: Pose, speed_m_s: float) -> LegCommand:
    """A hard turn at ``speed_m_s``: a heading a quarter turn to the right, so the rover turns
    at its turn-rate limit and drives a small circle (``AutopilotFaults.circling``)."""
    return LegCommand((pose.heading_deg + 90.0) % 360.0, speed_m_s)
