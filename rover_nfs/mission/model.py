"""Mission items and missions: what is uploaded to a vehicle, as immutable values.

Units: latitudes and longitudes in degrees (WGS84), altitudes in metres. ``param1`` to
``param4`` keep MAVLink's names because their meaning and unit depend on the command (a hold
time in seconds for a waypoint, a speed in m/s for ``DO_CHANGE_SPEED``, a vertex count for a
fence vertex).

A :class:`MissionItem` carries no sequence number: its sequence number is its index in
:attr:`Mission.items`. Keeping the number out of the item means a mission cannot hold two
items claiming the same ``seq`` or a gap, and items can be reused and compared regardless of
where they sit.

The wire format (``MISSION_ITEM_INT``) holds params as float32 and positions of global frames as
degrees × 10⁷ in int32. :meth:`MissionItem.wire_fields` applies exactly that rounding (by
``round``, never ``int()``, which truncates); :meth:`Mission.content_hash` hashes the rounded
values, so two missions that upload the same bytes hash the same.
"""

from __future__ import annotations

import hashlib
import math
import struct
from array import array
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from enum import IntEnum
from typing import NamedTuple

from rover_nfs.mission.errors import MissionError
from rover_nfs.text import short_number

__all__ = [
    "GLOBAL_FRAMES",
    "LOCATION_COMMANDS",
    "Command",
    "Frame",
    "Mission",
    "MissionItem",
    "MissionType",
    "WireFields",
    "command_name",
    "degrees_to_e7",
    "e7_to_degrees",
    "float32",
    "frames_equivalent",
]


class MissionType(IntEnum):
    """``MAV_MISSION_TYPE``: the three separately stored lists of a vehicle."""

    MISSION = 0
    FENCE = 1
    RALLY = 2

    @property
    def word(self) -> str:
        """How messages name the list: ``"mission"``, ``"fence"`` or ``"rally"``."""
        return self.name.lower()


class Frame(IntEnum):
    """The ``MAV_FRAME`` values a mission item may use."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    LOCAL_OFFSET_NED = 7
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


#: Frames whose x/y are latitude/longitude, sent as degrees × 10⁷.
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})

#: The commands ArduPilot keeps a location for (``AP_Mission::stored_in_location``): their x/y
#: are a position whatever the frame says.
LOCATION_COMMANDS = frozenset({
    16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 92, 94,  # NAV_WAYPOINT ... NAV_PAYLOAD_PLACE
    179, 188, 189, 191, 195, 201,  # DO_SET_HOME, DO_RETURN_PATH_START ... DO_SET_ROI
    5000, 5001, 5002, 5003, 5004, 5100,  # fence return point and vertices, circles, rally
})

# A frame and its _INT twin mean the same altitude reference; vehicles read back either
# (ArduPilot returns 3 for an uploaded 6).
_FRAME_CLASS = {0: 0, 5: 0, 3: 3, 6: 3, 10: 10, 11: 10}


def frames_equivalent(a: int, b: int) -> bool:
    """True when frames ``a`` and ``b`` give positions the same meaning (6 ≡ 3, 5 ≡ 0, 11 ≡ 10)."""
    return _FRAME_CLASS.get(a, a) == _FRAME_CLASS.get(b, b)


class Command(IntEnum):
    """The ``MAV_CMD`` values this package builds; items may carry any other command number."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_MISSION_CURRENT = 224
    NAV_FENCE_RETURN_POINT = 5000
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


def command_name(command: int) -> str:
    """``"MAV_CMD_NAV_WAYPOINT"`` for 16; the bare number for a command not named here."""
    try:
        return f"MAV_CMD_{Command(command).name}"
    except ValueError:
        return str(command)


_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_FLOAT32_MAX = 3.4028234663852886e38
_CANONICAL_NAN32 = struct.pack("<I", 0x7FC00000)


def degrees_to_e7(degrees: float) -> int:
    """Degrees to the wire's integer degrees × 10⁷, rounded to nearest.

    >>> degrees_to_e7(52.12345678), degrees_to_e7(-0.00000006)
    (521234568, -1)
    """
    return round(degrees * 1e7)


def e7_to_degrees(value_e7: int) -> float:
    """The wire's integer degrees × 10⁷ back to degrees (exact inverse of :func:`degrees_to_e7`
    on its results)."""
    return value_e7 / 1e7


def float32(value: float) -> float:
    """``value`` as the nearest IEEE float32 (what a MAVLink float field carries)."""
    if math.isnan(value):
        return math.nan
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _float32_bytes(value: float) -> bytes:
    # Every NaN hashes the same: NaN means "no value" in MAVLink params, whatever its payload.
    return _CANONICAL_NAN32 if math.isnan(value) else struct.pack("<f", value)


class WireFields(NamedTuple):
    """The numeric fields of a ``MISSION_ITEM_INT`` as they go on the wire (without seq)."""

    command: int
    frame: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item (a ``MAV_CMD`` with its frame, parameters and position).

    For a global frame ``lat_deg``/``lon_deg`` are the position; for any other frame (e.g.
    ``MAV_FRAME_MISSION`` for DO commands) they carry MAVLink's param5/param6, sent as the
    rounded integer, and ``alt_m`` carries param7. ``autocontinue`` is True unless the vehicle
    should stop after this item.

    >>> wp = MissionItem.waypoint(52.0, 5.0, 0.0, hold_s=3.0)
    >>> wp.command, wp.frame, wp.param1, wp.wire_fields().x
    (16, 6, 3.0, 520000000)
    """

    command: int
    frame: int = Frame.GLOBAL_RELATIVE_ALT_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    autocontinue: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.command, bool) or not isinstance(self.command, int) or not (
            0 <= self.command <= 0xFFFF
        ):
            raise MissionError("command must be an integer in 0..65535", value=self.command)
        if isinstance(self.frame, bool) or not isinstance(self.frame, int) or not (
            0 <= self.frame <= 0xFF
        ):
            raise MissionError("frame must be an integer in 0..255", value=self.frame)
        object.__setattr__(self, "command", int(self.command))
        object.__setattr__(self, "frame", int(self.frame))
        for name in ("param1", "param2", "param3", "param4", "alt_m", "lat_deg", "lon_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise MissionError("must be a number", field=name, value=value)
            value = float(value)
            if math.isinf(value) or (not math.isnan(value) and abs(value) > _FLOAT32_MAX):
                raise MissionError("must be finite (or NaN for 'no value')", field=name,
                                   value=value)
            object.__setattr__(self, name, value)
        if math.isnan(self.alt_m) and self.frame in GLOBAL_FRAMES:
            raise MissionError("altitude of a positional item must be a number", field="alt_m")
        if self.frame in GLOBAL_FRAMES:
            if not -90.0 <= self.lat_deg <= 90.0:  # NaN fails too
                raise MissionError("latitude must be within [-90, 90] degrees",
                                   field="lat_deg", value=self.lat_deg)
            if not -180.0 <= self.lon_deg <= 180.0:
                raise MissionError("longitude must be within [-180, 180] degrees",
                                   field="lon_deg", value=self.lon_deg)
        else:
            for name in ("lat_deg", "lon_deg"):
                value = getattr(self, name)
                if math.isnan(value) or not _INT32_MIN <= round(value) <= _INT32_MAX:
                    raise MissionError("param5/param6 of a non-global frame must fit an int32",
                                       field=name, value=value)
            if (self.frame == Frame.MISSION and self.command in LOCATION_COMMANDS
                    and (self.lat_deg, self.lon_deg) != (0.0, 0.0)):
                # ArduPilot reads this command's x/y as a position in any frame, and frame 2
                # as absolute altitude (AP_Mission::mavlink_int_to_mission_cmd); here frame 2
                # means raw integers, so 52.1 would travel as 52, a point near 0°N 0°E.
                raise MissionError(
                    f"{command_name(self.command)} has a position (lat "
                    f"{short_number(self.lat_deg, 7)}, lon {short_number(self.lon_deg, 7)}) in "
                    "frame 2 (MAV_FRAME_MISSION), which is no coordinate "
                    "frame: write it in frame 3 (relative altitude) or 0 (absolute)",
                    field="frame", value=self.frame)
        object.__setattr__(self, "autocontinue", bool(self.autocontinue))

    # -- constructors for the commands this package builds --------------------------------

    @classmethod
    def waypoint(
        cls,
        lat_deg: float,
        lon_deg: float,
        alt_m: float = 0.0,
        *,
        hold_s: float = 0.0,
        acceptance_radius_m: float = 0.0,
        frame: int = Frame.GLOBAL_RELATIVE_ALT_INT,
    ) -> MissionItem:
        """``MAV_CMD_NAV_WAYPOINT``: param1 hold time (s), param2 acceptance radius (m)."""
        return cls(
            command=Command.NAV_WAYPOINT,
            frame=frame,
            param1=hold_s,
            param2=acceptance_radius_m,
            lat_deg=lat_deg,
            lon_deg=lon_deg,
            alt_m=alt_m,
        )

    @classmethod
    def change_speed(cls, speed_m_s: float) -> MissionItem:
        """``MAV_CMD_DO_CHANGE_SPEED`` to a ground speed of ``speed_m_s``.

        param1 = 1 (ground speed), param2 = the speed; param3 (throttle) is 0, not MAVLink's
        -1 for "no change": ArduPilot treats 0 as "leave the throttle alone" too, and keeps
        the throttle in an unsigned field where -1 would not read back as sent.
        """
        return cls(
            command=Command.DO_CHANGE_SPEED,
            frame=Frame.MISSION,
            param1=1.0,
            param2=speed_m_s,
        )

    # -- wire form -------------------------------------------------------------------------

    @property
    def is_global(self) -> bool:
        """True when the frame makes ``lat_deg``/``lon_deg`` a WGS84 position."""
        return self.frame in GLOBAL_FRAMES

    def wire_fields(self) -> WireFields:
        """The fields as ``MISSION_ITEM_INT`` carries them: float32 params, int32 x/y."""
        if self.is_global:
            x, y = degrees_to_e7(self.lat_deg), degrees_to_e7(self.lon_deg)
        else:
            x, y = round(self.lat_deg), round(self.lon_deg)
        # One C conversion to float32 for the five float fields (the same nearest rounding as
        # float32() on each): this runs for every item of every upload, inside the exchange.
        p1, p2, p3, p4, z = array("f", (self.param1, self.param2, self.param3, self.param4,
                                        self.alt_m))
        return WireFields(self.command, self.frame, p1, p2, p3, p4, x, y, z,
                          int(self.autocontinue))

    @classmethod
    def from_wire(cls, fields: WireFields) -> MissionItem:
        """The item a ``MISSION_ITEM_INT`` carries (inverse of :meth:`wire_fields`)."""
        is_global = fields.frame in GLOBAL_FRAMES
        return cls(
            command=fields.command,
            frame=fields.frame,
            param1=fields.param1,
            param2=fields.param2,
            param3=fields.param3,
            param4=fields.param4,
            lat_deg=e7_to_degrees(fields.x) if is_global else float(fields.x),
            lon_deg=e7_to_degrees(fields.y) if is_global else float(fields.y),
            alt_m=fields.z,
            autocontinue=bool(fields.autocontinue),
        )

    def canonical(self) -> MissionItem:
        """This item after the wire's rounding: what a perfect vehicle would read back."""
        return MissionItem.from_wire(self.wire_fields())

    def canonical_bytes(self, seq: int, mission_type: int) -> bytes:
        """A fixed little-endian encoding of the wire fields, for hashing."""
        w = self.wire_fields()
        return (
            struct.pack("<BHHB", mission_type, seq, w.command, w.frame)
            + b"".join(_float32_bytes(p) for p in (w.param1, w.param2, w.param3, w.param4))
            + struct.pack("<ii", w.x, w.y)
            + _float32_bytes(w.z)
            + struct.pack("<B", w.autocontinue)
        )


_HASH_DOMAIN = b"rover-nfs mission content v1\n"


@dataclass(frozen=True, slots=True)
class Mission:
    """An ordered list of items of one mission type; item ``i`` is sent with ``seq = i``.

    ``home_seq0`` says that ``items[0]`` is a home placeholder, as ArduPilot requires for the
    flight-plan type: it is stored but does not move home, and reading it back returns the
    vehicle's current home. A generic MAVLink vehicle gets the waypoints from seq 0
    (``home_seq0=False``); :meth:`without_home` and :meth:`with_home` convert.
    """

    items: tuple[MissionItem, ...] = ()
    mission_type: MissionType = MissionType.MISSION
    home_seq0: bool = field(default=False)

    def __post_init__(self) -> None:
        items = tuple(self.items)
        for i, item in enumerate(items):
            if not isinstance(item, MissionItem):
                raise MissionError("expected a MissionItem", field=f"items[{i}]", value=item)
        if len(items) > 0xFFFF:
            raise MissionError("a mission holds at most 65535 items (uint16 seq)",
                               value=len(items))
        object.__setattr__(self, "items", items)
        object.__setattr__(self, "mission_type", MissionType(self.mission_type))
        if self.home_seq0 and (self.mission_type != MissionType.MISSION or not items):
            raise MissionError("only a non-empty flight-plan mission can have a home item")

    def __len__(self) -> int:
        return len(self.items)

    @classmethod
    def of(
        cls,
        items: Iterable[MissionItem],
        mission_type: MissionType = MissionType.MISSION,
        *,
        home_seq0: bool = False,
    ) -> Mission:
        """A mission from any iterable of items."""
        return cls(tuple(items), mission_type, home_seq0)

    def content_hash(self) -> str:
        """sha256 (hex) over the mission type, the count and every item after wire rounding.

        Two missions that would put the same bytes in their ``MISSION_ITEM_INT`` messages
        have the same hash; nothing else (such as ``home_seq0``) enters it.
        """
        digest = hashlib.sha256(_HASH_DOMAIN)
        digest.update(struct.pack("<BI", self.mission_type, len(self.items)))
        for seq, item in enumerate(self.items):
            digest.update(item.canonical_bytes(seq, self.mission_type))
        return digest.hexdigest()

    def canonical(self) -> Mission:
        """The mission after the wire's rounding (see :meth:`MissionItem.canonical`)."""
        return replace(self, items=tuple(item.canonical() for item in self.items))

    @property
    def waypoints(self) -> tuple[MissionItem, ...]:
        """The items after the home placeholder (all items when there is none)."""
        return self.items[1:] if self.home_seq0 else self.items

    def without_home(self) -> Mission:
        """The mission for a vehicle that does not reserve seq 0 for home."""
        if not self.home_seq0:
            return self
        return Mission(self.items[1:], self.mission_type, home_seq0=False)

    def with_home(self, home: MissionItem) -> Mission:
        """The mission for ArduPilot: ``home`` placed at seq 0 (replacing any placeholder)."""
        return Mission((home, *self.waypoints), self.mission_type, home_seq0=True)
