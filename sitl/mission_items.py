"""How the simulated autopilot stores mission, fence and rally items, and reads them back.

An autopilot does not keep the message a ground station sent: it keeps its own compact form
and rebuilds a message from it on download. That round trip is lossy in ways a ground station
has to tolerate, and this module reproduces ArduPilot's (``AP_Mission`` and the fence and rally
item protocols):

- only the fields a command uses are kept; Rover waypoints keep param1 (the delay, a whole
  number of seconds) and read params 2–4 back as 0;
- parameters are single-precision floats; altitude is kept in whole centimetres;
- frames 0/5 (global), 3/6 (relative altitude) and 10/11 (terrain) are accepted and read back
  as 0, 3 and 10; other frames are refused with ``MAV_MISSION_UNSUPPORTED_FRAME``;
- autocontinue always reads back as 1;
- a float ``MISSION_ITEM`` has its latitude/longitude multiplied by 1e7 in single precision and
  truncated, as ArduPilot does, so it loses precision.

Nothing here does I/O; :mod:`sitl.mission_server` uses it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.codec import MavMessage, float32, mavlink

__all__ = [
    "FENCE",
    "MISSION",
    "RALLY",
    "ItemIn",
    "StoredItem",
    "fence_item_from",
    "item_in_from_message",
    "mission_item_from",
    "rally_item_from",
]

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY

_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
_UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
_UNSUPPORTED_FRAME = mavlink.MAV_MISSION_UNSUPPORTED_FRAME
_INVALID_X = mavlink.MAV_MISSION_INVALID_PARAM5_X
_INVALID_Y = mavlink.MAV_MISSION_INVALID_PARAM6_Y
_INVALID_Z = mavlink.MAV_MISSION_INVALID_PARAM7

#: ArduPilot refuses altitudes at or beyond this many metres (LOCATION_ALT_MAX_M).
_ALT_LIMIT_M = 83000.0

_GLOBAL_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_MISSION}
_RELATIVE_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}
_TERRAIN_FRAMES = {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}


@dataclass(frozen=True, slots=True)
class ItemIn:
    """An uploaded item, normalised from ``MISSION_ITEM_INT`` or the float ``MISSION_ITEM``."""

    seq: int
    frame: int
    command: int
    current: int
    params: tuple[float, float, float, float]
    x: int  #: latitude, 1e-7°
    y: int  #: longitude, 1e-7°
    z: float  #: altitude, metres
    mission_type: int
    from_float_message: bool = False
    #: result of the float→int conversion; not ACCEPTED when the coordinates were out of range
    conversion_result: int = _ACCEPTED


@dataclass(frozen=True, slots=True)
class StoredItem:
    """One item as the autopilot keeps it; :meth:`to_item_int_fields` rebuilds the message."""

    command: int
    frame: int  #: the frame it reads back with
    params: tuple[float, float, float, float]  #: as read back
    lat_e7: int
    lon_e7: int
    alt_m: float  #: as read back (from whole centimetres for missions)
    has_location: bool = True

    def to_item_int(
        self, seq: int, mission_type: int, target_system: int, target_component: int
    ) -> MavMessage:
        """The ``MISSION_ITEM_INT`` this item reads back as."""
        p1, p2, p3, p4 = self.params
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, seq, self.frame, self.command, 0, 1,
            p1, p2, p3, p4, self.lat_e7, self.lon_e7, self.alt_m, mission_type,
        )

    def to_item_float(
        self, seq: int, mission_type: int, target_system: int, target_component: int
    ) -> MavMessage:
        """The float ``MISSION_ITEM`` this item reads back as (answer to ``MISSION_REQUEST``)."""
        p1, p2, p3, p4 = self.params
        return mavlink.MAVLink_mission_item_message(
            target_system, target_component, seq, self.frame, self.command, 0, 1,
            p1, p2, p3, p4,
            float32(self.lat_e7 * 1e-7), float32(self.lon_e7 * 1e-7), self.alt_m, mission_type,
        )


def _truncate_f32_times_1e7(value_deg: float) -> int:
    # Reproduces ArduPilot's conversion of a float MISSION_ITEM (``x * 1.0e7f`` assigned to an
    # int32, which truncates). This is the vehicle's lossy behaviour, not our own conversion.
    return math.trunc(float32(float32(value_deg) * float32(1e7)))


def item_in_from_message(message: MavMessage) -> ItemIn:
    """Normalise a received ``MISSION_ITEM_INT`` or ``MISSION_ITEM``."""
    params = (
        float(message.param1), float(message.param2),
        float(message.param3), float(message.param4),
    )
    common = dict(
        seq=int(message.seq), frame=int(message.frame), command=int(message.command),
        current=int(message.current), params=params, z=float(message.z),
        mission_type=int(getattr(message, "mission_type", 0)),
    )
    if message.get_type() == "MISSION_ITEM_INT":
        return ItemIn(x=int(message.x), y=int(message.y), **common)  # type: ignore[arg-type]
    lat_deg, lon_deg = float(message.x), float(message.y)
    result = _ACCEPTED
    if not (math.isfinite(lat_deg) and abs(lat_deg) <= 90.0):
        result = _INVALID_X
    elif not (math.isfinite(lon_deg) and abs(lon_deg) <= 180.0):
        result = _INVALID_Y
    x = _truncate_f32_times_1e7(lat_deg) if result == _ACCEPTED else 0
    y = _truncate_f32_times_1e7(lon_deg) if result == _ACCEPTED else 0
    return ItemIn(
        x=x, y=y, from_float_message=True, conversion_result=result, **common  # type: ignore[arg-type]
    )


@dataclass(frozen=True, slots=True)
class _CommandStorage:
    """What AP_Mission keeps of one command: whether it has a location, which params survive."""

    has_location: bool
    #: indices (0-based) of params kept as single floats
    float_params: tuple[int, ...] = ()
    #: indices of params kept as unsigned 16-bit integers (truncated)
    u16_params: tuple[int, ...] = ()
    #: indices of params kept as signed 16-bit integers (truncated)
    i16_params: tuple[int, ...] = ()


_C = mavlink
#: The commands this simulated Rover stores; anything else is MAV_MISSION_UNSUPPORTED.
_COMMANDS: dict[int, _CommandStorage] = {
    _C.MAV_CMD_NAV_WAYPOINT: _CommandStorage(True, u16_params=(0,)),
    # The loiters pack their params in their own way: _loiter_params.
    _C.MAV_CMD_NAV_LOITER_UNLIM: _CommandStorage(True),
    _C.MAV_CMD_NAV_LOITER_TIME: _CommandStorage(True),
    _C.MAV_CMD_NAV_RETURN_TO_LAUNCH: _CommandStorage(False),
    _C.MAV_CMD_NAV_LAND: _CommandStorage(True, u16_params=(0,)),
    _C.MAV_CMD_NAV_TAKEOFF: _CommandStorage(True, u16_params=(0,)),
    _C.MAV_CMD_NAV_SPLINE_WAYPOINT: _CommandStorage(True, u16_params=(0,)),
    _C.MAV_CMD_NAV_DELAY: _CommandStorage(False, float_params=(0, 1, 2, 3)),
    _C.MAV_CMD_CONDITION_DELAY: _CommandStorage(False, float_params=(0,)),
    _C.MAV_CMD_CONDITION_DISTANCE: _CommandStorage(False, float_params=(0,)),
    _C.MAV_CMD_CONDITION_YAW: _CommandStorage(False, float_params=(0, 1, 2, 3)),
    # DO_JUMP keeps its target (u16) and repeat count (i16, -1 repeats for ever).
    _C.MAV_CMD_DO_JUMP: _CommandStorage(False, u16_params=(0,), i16_params=(1,)),
    _C.MAV_CMD_DO_CHANGE_SPEED: _CommandStorage(False, float_params=(0, 1, 2)),
    _C.MAV_CMD_DO_SET_HOME: _CommandStorage(True, u16_params=(0,)),
    _C.MAV_CMD_DO_SET_SERVO: _CommandStorage(False, u16_params=(0, 1)),
    _C.MAV_CMD_DO_SET_RELAY: _CommandStorage(False, u16_params=(0, 1)),
    _C.MAV_CMD_DO_LAND_START: _CommandStorage(True),
    _C.MAV_CMD_DO_SET_ROI: _CommandStorage(True, u16_params=(0,)),
    _C.MAV_CMD_DO_FENCE_ENABLE: _CommandStorage(False, u16_params=(0,)),
    _C.MAV_CMD_DO_SET_REVERSE: _CommandStorage(False, u16_params=(0,)),
}


def _u16(value: float) -> float:
    if not math.isfinite(value):
        return 0.0
    return float(min(max(math.trunc(value), 0), 0xFFFF))


def _i16(value: float) -> float:
    if not math.isfinite(value):
        return 0.0
    return float(min(max(math.trunc(value), -0x8000), 0x7FFF))


def _check_location(item: ItemIn) -> int:
    if abs(item.x) > 900_000_000:
        return _INVALID_X
    if abs(item.y) > 1_800_000_000:
        return _INVALID_Y
    return _ACCEPTED


def _loiter_params(command: int, sent: tuple[float, float, float, float]) -> list[float]:
    """What AP_Mission keeps of a loiter's params, as it reads them back
    (``mavlink_int_to_mission_cmd`` packs them, ``mission_cmd_to_mavlink_int`` unpacks): a
    LOITER_TIME keeps its seconds (16 bits), only the sign of param3 (its direction: -1 or 1)
    and whether param4 is positive (0 or 1); a LOITER_UNLIM keeps param3's size as 16 bits
    and its sign."""
    p1, _, p3, p4 = (float32(v) for v in sent)
    if command == _C.MAV_CMD_NAV_LOITER_TIME:
        return [_u16(p1), 0.0, -1.0 if p3 < 0 else 1.0, 1.0 if p4 > 0 else 0.0]
    radius = _u16(abs(p3)) if math.isfinite(p3) else 0.0
    return [0.0, 0.0, -radius if p3 < 0 else radius, 0.0]


def mission_item_from(item: ItemIn) -> tuple[int, StoredItem | None]:
    """(MAV_MISSION_RESULT, stored item) for a ``mission_type`` 0 item."""
    storage = _COMMANDS.get(item.command)
    if storage is None:
        return _UNSUPPORTED, None
    params = [0.0, 0.0, 0.0, 0.0]
    for i in storage.float_params:
        params[i] = float32(item.params[i])
    for i in storage.u16_params:
        params[i] = _u16(item.params[i])
    for i in storage.i16_params:
        params[i] = _i16(item.params[i])
    if item.command in (_C.MAV_CMD_NAV_LOITER_TIME, _C.MAV_CMD_NAV_LOITER_UNLIM):
        params = _loiter_params(item.command, item.params)
    if not storage.has_location:
        return _ACCEPTED, StoredItem(
            item.command, mavlink.MAV_FRAME_GLOBAL, tuple(params), 0, 0, 0.0,  # type: ignore[arg-type]
            has_location=False,
        )
    result = _check_location(item)
    if result != _ACCEPTED:
        return result, None
    if math.isnan(item.z) or abs(item.z) >= _ALT_LIMIT_M:
        return _INVALID_Z, None
    if item.frame in _GLOBAL_FRAMES:
        frame = mavlink.MAV_FRAME_GLOBAL
    elif item.frame in _RELATIVE_FRAMES:
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    elif item.frame in _TERRAIN_FRAMES:
        frame = mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT
    else:
        return _UNSUPPORTED_FRAME, None
    # AP_Mission keeps altitude as int32 centimetres (``z * 100.0f`` assigned, so truncated).
    alt_cm = math.trunc(float32(float32(item.z) * 100.0))
    alt_m = float32(alt_cm / 100.0)
    return _ACCEPTED, StoredItem(
        item.command, frame, tuple(params), item.x, item.y, alt_m  # type: ignore[arg-type]
    )


_FENCE_FRAMES = _GLOBAL_FRAMES - {mavlink.MAV_FRAME_MISSION} | _RELATIVE_FRAMES | _TERRAIN_FRAMES
_FENCE_VERTEX_COMMANDS = {
    _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
}
_FENCE_CIRCLE_COMMANDS = {
    _C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    _C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
}


def fence_item_from(item: ItemIn) -> tuple[int, StoredItem | None]:
    """(MAV_MISSION_RESULT, stored item) for a ``mission_type`` 1 (fence) item.

    The fence keeps a type, a location and either a vertex count (an 8-bit integer) or a
    radius (a single float); altitude is not kept and reads back as 0, frame as 0.
    """
    if item.frame not in _FENCE_FRAMES:
        return _UNSUPPORTED_FRAME, None
    if item.command in _FENCE_VERTEX_COMMANDS:
        p1 = float(min(max(math.trunc(item.params[0]) if math.isfinite(item.params[0]) else 0,
                           0), 0xFF))
    elif item.command in _FENCE_CIRCLE_COMMANDS:
        p1 = float32(item.params[0])
    elif item.command == _C.MAV_CMD_NAV_FENCE_RETURN_POINT:
        p1 = 0.0
    else:
        return _UNSUPPORTED, None
    return _ACCEPTED, StoredItem(
        item.command, mavlink.MAV_FRAME_GLOBAL, (p1, 0.0, 0.0, 0.0), item.x, item.y, 0.0
    )


def rally_item_from(item: ItemIn) -> tuple[int, StoredItem | None]:
    """(MAV_MISSION_RESULT, stored item) for a ``mission_type`` 2 (rally) item.

    Rally points must use a relative-altitude frame; the altitude is kept as whole metres
    (a 16-bit integer) and the point reads back with frame 3.
    """
    if item.command != _C.MAV_CMD_NAV_RALLY_POINT:
        return _UNSUPPORTED, None
    if item.frame not in _RELATIVE_FRAMES:
        return _UNSUPPORTED_FRAME, None
    result = _check_location(item)
    if result != _ACCEPTED:
        return result, None
    if not math.isfinite(item.z) or not -32768 <= item.z <= 32767:
        return _INVALID_Z, None
    return _ACCEPTED, StoredItem(
        item.command, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, 0.0),
        item.x, item.y, float(math.trunc(item.z)),
    )
