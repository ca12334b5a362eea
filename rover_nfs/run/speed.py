"""What one vehicle can drive, against the speed a mission asks for.

Any mission speed is first within :mod:`rover_nfs.mission.speed`'s range. A given Rover drives
no faster than ``Mode::calc_speed_max`` estimates: ``SPEED_MAX`` when set, else
``CRUISE_SPEED`` scaled up from ``CRUISE_THROTTLE``, never above 30 m/s.
:func:`speed_warning` compares a speed with that, from the parameters in
:data:`SPEED_PARAMS` (read by the caller: this module does no I/O).
"""

from __future__ import annotations

from collections.abc import Mapping

from rover_nfs.mission.speed import MAX_SPEED_M_S
from rover_nfs.text import short_number

__all__ = ["SPEED_PARAMS", "speed_warning", "vehicle_speed_max_m_s"]

#: The parameters :func:`vehicle_speed_max_m_s` works from.
SPEED_PARAMS = ("SPEED_MAX", "CRUISE_SPEED", "CRUISE_THROTTLE")


def vehicle_speed_max_m_s(params: Mapping[str, float | None]) -> float | None:
    """The vehicle's top speed as Rover estimates it (``Mode::calc_speed_max``), from
    ``SPEED_MAX``, ``CRUISE_SPEED`` and ``CRUISE_THROTTLE`` (percent); ``None`` when the
    values it needs are missing.

    >>> vehicle_speed_max_m_s({"SPEED_MAX": 0.0, "CRUISE_SPEED": 2.0, "CRUISE_THROTTLE": 50})
    4.0
    >>> vehicle_speed_max_m_s({"SPEED_MAX": 3.5, "CRUISE_SPEED": 2.0, "CRUISE_THROTTLE": 50})
    3.5
    """
    cruise_speed = params.get("CRUISE_SPEED")
    throttle_pct = params.get("CRUISE_THROTTLE")
    speed_max = params.get("SPEED_MAX")
    if cruise_speed is None or throttle_pct is None:
        return speed_max if speed_max is not None and speed_max > 0 else None
    cruise_throttle = throttle_pct * 0.01
    if cruise_throttle > 1.0 or cruise_throttle < 0.05:  # Rover's own sanity check
        estimate = cruise_speed
    elif speed_max is not None and speed_max > 0:
        estimate = speed_max
    else:
        estimate = cruise_speed / cruise_throttle
    return min(max(estimate, 0.0), MAX_SPEED_M_S)


def speed_warning(speed_m_s: float, params: Mapping[str, float | None]) -> str | None:
    """What to tell the user when ``speed_m_s`` is more than this vehicle can drive (``None``
    when it is not, or when its parameters do not say)."""
    top_m_s = vehicle_speed_max_m_s(params)
    if top_m_s is None or top_m_s <= 0 or speed_m_s <= top_m_s:
        return None
    return (f"the mission's speed {short_number(speed_m_s)} m/s is more than this vehicle can "
            f"drive: Rover estimates its top speed at {short_number(top_m_s)} m/s (SPEED_MAX, "
            "or CRUISE_SPEED at CRUISE_THROTTLE), so it will drive slower than planned; ask "
            "for less, or set SPEED_MAX to what it really drives")
