"""Where the rover is along its mission: waypoint numbers, distance left, the progress line.

:class:`MissionRoute` is the mission's waypoints in the map's metres, each with its mission
sequence number, so that what the vehicle reports (its position, the ``MISSION_CURRENT`` item)
becomes "waypoint 3 of 6, 84.2 m left". Pure: it converts with the map's
:class:`~rover_nfs.geodesy.LocalFrame` and reads no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.model import Point as XY
from rover_nfs.mission.model import Command, Mission
from rover_nfs.text import format_number

__all__ = ["MissionRoute", "format_progress"]


@dataclass(frozen=True)
class MissionRoute:
    """The waypoints a mission drives, in local metres, by mission sequence number.

    ``start_xy`` is where the route begins (the planned start); ``waypoints_xy[i]`` is the
    waypoint with sequence number ``waypoint_seqs[i]``; the last one is the goal.
    """

    frame: LocalFrame
    start_xy: XY
    waypoints_xy: tuple[XY, ...]
    waypoint_seqs: tuple[int, ...]
    #: Metres from each waypoint to the goal along the route (0 for the last).
    _after_m: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.waypoints_xy or len(self.waypoints_xy) != len(self.waypoint_seqs):
            raise ValueError("a mission route needs one sequence number per waypoint, and at "
                             "least one waypoint")
        after = [0.0]
        for a, b in zip(reversed(self.waypoints_xy[:-1]), reversed(self.waypoints_xy[1:]),
                        strict=True):
            after.append(after[-1] + math.dist(a, b))
        object.__setattr__(self, "_after_m", tuple(reversed(after)))

    @classmethod
    def from_mission(cls, mission: Mission, frame: LocalFrame, start_xy: XY) -> MissionRoute:
        """The ``NAV_WAYPOINT`` items of ``mission`` (home, at seq 0, is not a waypoint)."""
        seqs: list[int] = []
        points: list[XY] = []
        first = 1 if mission.home_seq0 else 0
        for seq, item in enumerate(mission.items):
            if seq < first or item.command != Command.NAV_WAYPOINT:
                continue
            x, y = frame.to_local(item.lat_deg, item.lon_deg)
            seqs.append(seq)
            points.append((float(x), float(y)))
        return cls(frame, (float(start_xy[0]), float(start_xy[1])), tuple(points), tuple(seqs))

    # -- the mission's numbering --------------------------------------------------------------

    @property
    def goal_xy(self) -> XY:
        return self.waypoints_xy[-1]

    @property
    def first_seq(self) -> int:
        """The mission's first waypoint (items before it, such as a speed change, run first)."""
        return self.waypoint_seqs[0]

    @property
    def last_seq(self) -> int:
        return self.waypoint_seqs[-1]

    @property
    def waypoint_count(self) -> int:
        return len(self.waypoint_seqs)

    @property
    def length_m(self) -> float:
        return math.dist(self.start_xy, self.waypoints_xy[0]) + self._after_m[0]

    def waypoint_number(self, seq: int | None) -> int | None:
        """1 for the first waypoint …; the next waypoint's number for a command item before it
        (``None`` for home or an unknown item)."""
        if seq is None:
            return None
        for number, waypoint_seq in enumerate(self.waypoint_seqs, start=1):
            if seq <= waypoint_seq:
                return number if seq >= 1 or waypoint_seq == seq else None
        return None

    def number_of_waypoint(self, seq: int) -> int | None:
        """The number (1 for the first) of the waypoint with sequence number ``seq``; ``None``
        for an item that is not a waypoint (ArduPilot reports a speed change "reached" too)."""
        try:
            return self.waypoint_seqs.index(seq) + 1
        except ValueError:
            return None

    # -- positions ----------------------------------------------------------------------------

    def to_local(self, lat_deg: float, lon_deg: float) -> XY:
        x, y = self.frame.to_local(lat_deg, lon_deg)
        return (float(x), float(y))

    def distance_to_goal_m(self, position_xy: XY) -> float:
        return math.dist(position_xy, self.goal_xy)

    def distance_left_m(self, position_xy: XY, current_seq: int | None = None) -> float:
        """Metres still to drive: to a waypoint at or after the current one, then along the
        route to the goal, whichever such waypoint makes it least.

        Taking the least over the waypoints ahead keeps the figure honest while the vehicle's
        ``MISSION_CURRENT`` lags behind its turn for the next waypoint (Rover turns once within
        ``WP_RADIUS``), and it never rises when the current item advances (triangle
        inequality), so a fall in it is progress.
        """
        number = self.waypoint_number(current_seq) or 1
        return min(math.dist(position_xy, self.waypoints_xy[i]) + self._after_m[i]
                   for i in range(number - 1, len(self.waypoints_xy)))


def format_progress(*, waypoint: int | None, waypoints: int, left_m: float | None,
                    speed_m_s: float | None, elapsed_s: float, phase: str) -> str:
    """One line: ``wp 3/9  left 84.2 m  1.9 m/s  00:41  driving``."""
    wp = f"wp {waypoint}/{waypoints}" if waypoint is not None else f"wp -/{waypoints}"
    left = f"left {format_number(left_m, '6.1f')} m" if left_m is not None else "left      - m"
    speed = f"{format_number(speed_m_s, '4.1f')} m/s" if speed_m_s is not None else "   - m/s"
    minutes, seconds = divmod(int(max(elapsed_s, 0.0)), 60)
    return f"{wp}  {left}  {speed}  {minutes:02d}:{seconds:02d}  {phase}"
