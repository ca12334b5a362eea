"""How far the rover has left to drive, from its position and the current mission item."""

from __future__ import annotations

import math
from collections.abc import Sequence

from rover_nfs.maps.model import Point as XY

__all__ = ["distance_left_m", "format_progress"]


def distance_left_m(position: XY, points: Sequence[XY], target_index: int) -> float:
    """Metres from ``position`` to ``points[target_index]``, then along the rest of the route."""
    if not points:
        return 0.0
    target_index = min(max(target_index, 0), len(points) - 1)
    total = math.dist(position, points[target_index])
    for a, b in zip(points[target_index:], points[target_index + 1:], strict=False):
        total += math.dist(a, b)
    return total


def format_progress(*, waypoint: int | None, waypoints: int, left_m: float | None,
                    speed_m_s: float | None, elapsed_s: float, phase: str) -> str:
    """One line: ``wp 3/9  left 84.2 m  1.9 m/s  00:41  driving``."""
    wp = f"wp {waypoint}/{waypoints}" if waypoint is not None else f"wp -/{waypoints}"
    left = f"left {left_m:6.1f} m" if left_m is not None else "left      - m"
    speed = f"{speed_m_s:4.1f} m/s" if speed_m_s is not None else "   - m/s"
    minutes, seconds = divmod(int(elapsed_s), 60)
    return f"{wp}  {left}  {speed}  {minutes:02d}:{seconds:02d}  {phase}"
