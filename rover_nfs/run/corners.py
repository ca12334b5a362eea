"""The clearance to plan with, so that the corners ArduPilot Rover cuts keep the clearance.

Rover treats a waypoint as reached once within ``WP_RADIUS`` of it and turns for the next one
(seen on ArduPilot SITL: a corner planned with 2 m clearance driven at 1.2 m). From the point P
where it turns, ``WP_RADIUS`` before the corner C, every straight line toward the next leg
passes within ``|PC| = WP_RADIUS`` of C, and the path it drives lies between that chord and
the two legs, so it is never more than ``WP_RADIUS`` inside the planned legs. Planning with
``clearance + WP_RADIUS`` therefore keeps the clearance asked for on the ground.

That bound holds while the rover can turn within the radius: its turning circle at speed
(``WP_SPEED / ATC_STR_RAT_MAX``) must be no larger than ``WP_RADIUS``; otherwise it swings
wide after a sharp corner, which :func:`corner_allowance` reports as a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CornerAllowance", "corner_allowance"]


@dataclass(frozen=True)
class CornerAllowance:
    """What to add to the clearance, and why."""

    extra_m: float
    wp_radius_m: float
    turn_radius_m: float | None
    warnings: tuple[str, ...]

    def planning_clearance_m(self, clearance_m: float) -> float:
        return clearance_m + self.extra_m


def corner_allowance(
    wp_radius_m: float,
    *,
    speed_m_s: float | None = None,
    turn_rate_deg_s: float | None = None,
) -> CornerAllowance:
    """The allowance for a rover with these parameters (``WP_RADIUS``, ``WP_SPEED``,
    ``ATC_STR_RAT_MAX``)."""
    if not (math.isfinite(wp_radius_m) and wp_radius_m >= 0.0):
        raise ValueError(f"WP_RADIUS must be a finite distance >= 0, got {wp_radius_m!r}")
    warnings: list[str] = []
    turn_radius_m = None
    if speed_m_s and turn_rate_deg_s and turn_rate_deg_s > 0:
        turn_radius_m = speed_m_s / math.radians(turn_rate_deg_s)
        if turn_radius_m > wp_radius_m:
            warnings.append(
                f"the rover turns on a {turn_radius_m:.1f} m circle at {speed_m_s:g} m/s, wider "
                f"than WP_RADIUS {wp_radius_m:g} m: it may swing wide after sharp corners "
                "(raise WP_RADIUS or lower WP_SPEED)"
            )
    return CornerAllowance(
        extra_m=wp_radius_m, wp_radius_m=wp_radius_m, turn_radius_m=turn_radius_m,
        warnings=tuple(warnings),
    )
