"""What the simulated rover's parts share to speak of it: ArduPilot Rover's mode numbers
(``custom_mode``) and their names, and the ``STATUSTEXT`` every part says things with."""

from __future__ import annotations

from sitl.codec import MavMessage, mavlink

__all__ = ["ACRO", "AUTO", "GUIDED", "HOLD", "INITIALISING", "LOITER", "MANUAL", "MODE_NAMES",
           "RTL", "SMART_RTL", "statustext"]

#: Rover mode numbers (``custom_mode``).
MANUAL, ACRO, HOLD, AUTO, RTL, GUIDED, INITIALISING = 0, 1, 4, 10, 11, 15, 16
LOITER, SMART_RTL = 5, 12

MODE_NAMES = {MANUAL: "MANUAL", ACRO: "ACRO", HOLD: "HOLD", LOITER: "LOITER", AUTO: "AUTO",
              RTL: "RTL", SMART_RTL: "SMART_RTL", GUIDED: "GUIDED",
              INITIALISING: "INITIALISING"}


def statustext(text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> MavMessage:
    """A ``STATUSTEXT`` saying ``text``, cut to the field's 50 characters as ArduPilot does."""
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii")[:50])
