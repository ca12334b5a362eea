"""``MAV_MISSION_RESULT``, the outcome of a mission transfer, plus the one local outcome."""

from __future__ import annotations

from enum import IntEnum

__all__ = ["MissionResult"]


class MissionResult(IntEnum):
    """The result a ``MISSION_ACK`` carries, and :attr:`TIMEOUT` for "no answer".

    Values 0–15 are MAVLink's; :attr:`TIMEOUT` is local (it never goes on the wire), placed
    outside the byte the wire uses so it cannot be mistaken for a vehicle's answer.
    """

    ACCEPTED = 0
    ERROR = 1
    UNSUPPORTED_FRAME = 2
    UNSUPPORTED = 3
    NO_SPACE = 4
    INVALID = 5
    INVALID_PARAM1 = 6
    INVALID_PARAM2 = 7
    INVALID_PARAM3 = 8
    INVALID_PARAM4 = 9
    INVALID_PARAM5_X = 10
    INVALID_PARAM6_Y = 11
    INVALID_PARAM7 = 12
    INVALID_SEQUENCE = 13
    DENIED = 14
    OPERATION_CANCELLED = 15
    TIMEOUT = 256

    @property
    def mavlink_name(self) -> str:
        """``"MAV_MISSION_INVALID_PARAM1"``, as the vehicle said it (``"TIMEOUT"``: local)."""
        return "TIMEOUT" if self is MissionResult.TIMEOUT else f"MAV_MISSION_{self.name}"

    @classmethod
    def from_wire(cls, value: int) -> MissionResult:
        """The result of a received ``MISSION_ACK.type`` (an unknown value counts as ERROR)."""
        if 0 <= value <= 15:
            return cls(value)
        return cls.ERROR
