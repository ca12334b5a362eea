"""The speeds a mission's ``DO_CHANGE_SPEED`` may ask ArduPilot Rover for.

Rover's ``ModeAuto::do_change_speed`` hands the speed to ``AR_WPNav::set_speed_max``, which
ignores anything below ``AR_WPNAV_SPEED_MIN`` (0.05 m/s) without a word; above, it takes the
speed as asked, although no Rover drives faster than ``Mode::calc_speed_max`` allows: its
estimate of the top speed is constrained to 30 m/s (108 km/h), where ``SPEED_MAX``'s range
ends too. ``WP_SPEED`` and ``CRUISE_SPEED`` are documented up to 100 m/s, but that is the
parameters' range, not a speed any Rover reaches. What one vehicle can drive is
:mod:`rover_nfs.run.speed`'s business (it needs the vehicle's parameters).
"""

from __future__ import annotations

import math

from rover_nfs.mission.errors import MissionError
from rover_nfs.text import short_number

__all__ = ["MAX_SPEED_M_S", "MIN_SPEED_M_S", "check_speed_m_s", "speed_range_words"]

#: Below this ``AR_WPNav`` ignores a new speed (``AR_WPNAV_SPEED_MIN``), so the mission's
#: ``DO_CHANGE_SPEED`` would do nothing.
MIN_SPEED_M_S = 0.05
#: The fastest ArduPilot Rover ever assumes it can drive (``Mode::calc_speed_max``).
MAX_SPEED_M_S = 30.0


def speed_range_words() -> str:
    """The accepted range and why, for messages."""
    low, high = short_number(MIN_SPEED_M_S), short_number(MAX_SPEED_M_S)
    return (f"within {low}..{high} m/s, what ArduPilot Rover can be asked to drive (it ignores "
            f"a speed below {low} m/s and drives no faster than {high} m/s)")


def check_speed_m_s(value: object, *, field: str = "speed_m_s") -> float:
    """``value`` as a mission speed in m/s; :class:`MissionError` naming ``field`` otherwise.

    >>> check_speed_m_s(1.5)
    1.5
    >>> check_speed_m_s(200)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    rover_nfs.mission.errors.MissionError: speed_m_s: must be within 0.05..30 m/s, ... (got 200)
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MissionError("must be a finite number of m/s", field=field, value=value)
    if not MIN_SPEED_M_S <= value <= MAX_SPEED_M_S:
        raise MissionError(f"must be {speed_range_words()}", field=field, value=value)
    return float(value)
