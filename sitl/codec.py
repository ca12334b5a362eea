"""The MAVLink codec the simulated rover speaks, and the unit conversions of its wire fields.

Owns the choice of dialect (ArduPilot's, MAVLink 2, chosen explicitly rather than through the
``MAVLINK20`` environment variable), one encoder per vehicle identity and one parser per
connection, and the conversions between degrees and the 1e-7° integers of the wire.
"""

from __future__ import annotations

import math
import struct
from typing import Any, TypeAlias

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = [
    "Decoder",
    "Encoder",
    "MavMessage",
    "deg_to_e7",
    "e7_to_deg",
    "float32",
    "mavlink",
    "text_field",
]

#: A decoded or to-be-encoded MAVLink message of the ArduPilot dialect
#: (``mavlink.MAVLink_message``; pymavlink ships no type information, hence ``Any``).
MavMessage: TypeAlias = Any


def deg_to_e7(value_deg: float) -> int:
    """Degrees to the 1e-7° integer of the wire, rounded (``int()`` would truncate)."""
    return round(value_deg * 1e7)


def e7_to_deg(value_e7: int) -> float:
    """A 1e-7° wire integer to degrees."""
    return value_e7 * 1e-7


def float32(value: float) -> float:
    """``value`` as the autopilot stores it: rounded to an IEEE single (NaN and inf kept)."""
    if math.isnan(value) or math.isinf(value):
        return value
    try:
        result: float = struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)
    return result


def text_field(value: bytes | str) -> str:
    """A fixed-size char field (``param_id``, ``text``) as a string, without trailing NULs."""
    if isinstance(value, bytes):
        value = value.decode("ascii", errors="replace")
    return value.split("\x00", 1)[0]


class Encoder:
    """Packs messages as one MAVLink 2 system/component, keeping one sequence counter.

    ``mav`` is a codec of that system/component to pack with instead of a plain one (a signing
    one from :mod:`sitl.signing`)."""

    def __init__(self, sysid: int, compid: int, *, mav: Any = None) -> None:
        self.sysid = sysid
        self.compid = compid
        self._mav = mav if mav is not None else mavlink.MAVLink(
            None, srcSystem=sysid, srcComponent=compid)

    def encode(self, message: MavMessage) -> bytes:
        """The wire bytes of ``message``; advances the packet sequence number."""
        data: bytes = message.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) % 256
        return data


class Decoder:
    """Turns a byte stream (or datagrams) into messages; one per connection, as it keeps state.

    Bad CRCs and unknown message ids are dropped silently, as an autopilot does; so are
    messages that a signing ``mav`` (from :mod:`sitl.signing`) refuses.
    """

    def __init__(self, mav: Any = None) -> None:
        self._mav = mav if mav is not None else mavlink.MAVLink(None)
        self._mav.robust_parsing = True

    def feed(self, data: bytes) -> list[MavMessage]:
        """All complete, valid messages in ``data`` (plus bytes kept from earlier calls)."""
        messages = self._mav.parse_buffer(data) or []
        return [m for m in messages if not isinstance(m, mavlink.MAVLink_bad_data)]
