"""Where the simulated rover returns to: RTL's destination and SmartRTL's breadcrumb path.

RTL (``Rover/mode_rtl.cpp``) drives a straight line to the destination chosen on entering it,
``AP_Rally::calc_best_rally_or_home_location``:

- the nearest stored rally point (mission type 2), unless ``RALLY_LIMIT_KM`` is above 0 and
  every rally point is further than that: then home (``find_nearest_rally_point``);
- with ``RALLY_INCL_HOME`` 1 the rally point only when it is nearer than home; with 0 the
  nearest rally point even when home is nearer;
- home when there is no rally point.

It stops there ("Reached destination", INFO) and stays in RTL (a boat would loiter).

SmartRTL (``Rover/mode_smart_rtl.cpp``, ``libraries/AP_SmartRTL``) retraces the driven path:
arming starts a new path at the rover's position (``AP_Arming_Rover::arm`` calls
``smart_rtl.set_home``), and while armed and not in SmartRTL a point is added whenever the rover
is more than ``SRTL_ACCURACY`` (2 m) from the last one. When ``SRTL_POINTS`` (300) are stored
the path is simplified; if it is still full SmartRTL is off for the rest of the run ("SmartRTL
deactivated: buffer full"). Entering SmartRTL needs an active path (else the failsafe falls back
to RTL or HOLD); the path is simplified (ArduPilot's Ramer-Douglas-Peucker within
``SRTL_ACCURACY``; its loop pruning is not modelled) and driven back point by point to where
the rover armed, then "Reached destination" and a stop. Sans-I/O, in home-local metres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from shapely.geometry import LineString

__all__ = ["Breadcrumbs", "best_rally_or_home"]

XY = tuple[float, float]


def best_rally_or_home(here_xy: XY, home_xy: XY, rally_xy: Sequence[XY], *,
                       limit_km: float, include_home: bool) -> XY:
    """RTL's destination from ``here_xy``, as ``AP_Rally::calc_best_rally_or_home_location``."""
    if not rally_xy:
        return home_xy
    nearest = min(rally_xy, key=lambda p: math.dist(here_xy, p))
    nearest_m = math.dist(here_xy, nearest)
    if limit_km > 0 and nearest_m > limit_km * 1000.0:
        return home_xy
    if not include_home or nearest_m < math.dist(here_xy, home_xy):
        return nearest
    return home_xy


class Breadcrumbs:
    """SmartRTL's recorded path (see the module docstring)."""

    def __init__(self) -> None:
        self.points: list[XY] = []
        self.active = False
        #: Why the path was given up (a STATUSTEXT to send once), if it was.
        self.deactivated_text: str | None = None

    def start(self, here_xy: XY) -> None:
        """Arming: a new path from here."""
        self.points = [here_xy]
        self.active = True
        self.deactivated_text = None

    def clear(self) -> None:
        """A reboot: no path."""
        self.points = []
        self.active = False

    def record(self, here_xy: XY, accuracy_m: float, max_points: int) -> str | None:
        """Add ``here_xy`` if it is more than ``accuracy_m`` from the last point; returns a
        text to send when the path had to be given up."""
        if not self.active or math.dist(self.points[-1], here_xy) <= accuracy_m:
            return None
        self.points.append(here_xy)
        if len(self.points) < max(max_points, 2):
            return None
        self.points = simplified(self.points, accuracy_m)
        if len(self.points) >= max(max_points, 2):
            self.active = False
            self.points = []
            return "SmartRTL deactivated: buffer full"
        return None

    def return_route(self, accuracy_m: float) -> list[XY]:
        """The points to drive, nearest first, ending where the rover armed."""
        return list(reversed(simplified(self.points, accuracy_m)))


def simplified(points: Sequence[XY], accuracy_m: float) -> list[XY]:
    """``points`` simplified within ``accuracy_m`` (Ramer-Douglas-Peucker), ends kept."""
    if len(points) < 3:
        return list(points)
    line = LineString(points).simplify(max(accuracy_m, 0.0), preserve_topology=False)
    return [(float(x), float(y)) for x, y in line.coords]
