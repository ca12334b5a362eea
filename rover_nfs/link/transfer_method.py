"""How a mission list travels: MAVFTP (ArduPilot's ``@MISSION`` files) or the mission protocol.

``auto`` (the default everywhere) takes MAVFTP when the vehicle is ArduPilot and advertises
``MAV_PROTOCOL_CAPABILITY_FTP`` in its ``AUTOPILOT_VERSION``, else the mission protocol; when
MAVFTP fails before the vehicle's copy could have changed it falls back to the mission protocol
(and says so). ``ftp`` and ``mission`` insist on one.
"""

from __future__ import annotations

import enum

__all__ = ["TransferMethod"]


class TransferMethod(enum.Enum):
    """The ``--transfer`` choice."""

    AUTO = "auto"
    FTP = "ftp"
    MISSION = "mission"

    @classmethod
    def parse(cls, value: TransferMethod | str) -> TransferMethod:
        """``value`` as a method; a clear ``ValueError`` naming the choices otherwise."""
        if isinstance(value, TransferMethod):
            return value
        try:
            return cls(value)
        except ValueError:
            choices = ", ".join(m.value for m in cls)
            raise ValueError(f"transfer must be one of {choices} (got {value!r})") from None


#: What reports call each transfer that really ran.
FTP_WORDS = "MAVFTP"
MISSION_WORDS = "mission protocol"
