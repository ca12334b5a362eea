"""Compare a mission as sent with the one read back from the vehicle, field by field.

A vehicle does not hand back the bytes it was sent, so raw messages are never compared. What
counts as the same value:

- positions: the same 1e-7° integer (what the wire carries);
- params: the same float32 (NaN equals NaN);
- frames: a frame and its ``_INT`` twin are the same reference (6 ≡ 3, 5 ≡ 0, 11 ≡ 10);
- altitude: the same float32, within what the vehicle stores.

With ``ardupilot=True`` (the default) ArduPilot's documented read-back differences are
accepted too: seq 0 of a flight plan is the vehicle's current home, whatever was uploaded
there; altitudes are kept in whole centimetres (rally points: whole metres; fence items: not
at all); autocontinue always reads back 1; parameters it does not store read back 0 (params
2–4 of a Rover waypoint, param4 of ``DO_CHANGE_SPEED``, the unused params of fence and rally
items); the loiters' params read back as ArduPilot packs them (a ``NAV_LOITER_TIME``'s
param3 as its direction, -1 or 1); an item of a command it stores no location for
(``DO_CHANGE_SPEED``, whatever frame it was sent in: Mission Planner and ArduPilot's own
autotest missions send it in frame 3) reads back with frame 0; and a single uploaded item
(home alone) reads back as home plus a copy.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

from rover_nfs.mission.errors import VerifyError
from rover_nfs.mission.model import (
    LOCATION_COMMANDS,
    Command,
    Frame,
    Mission,
    MissionItem,
    MissionType,
    degrees_to_e7,
    float32,
    frames_equivalent,
)

__all__ = ["Difference", "differences", "first_difference", "verify"]

# Params ArduPilot does not keep for a command: they read back as 0.
_ARDUPILOT_UNSTORED_PARAMS: dict[int, frozenset[int]] = {
    Command.NAV_WAYPOINT: frozenset({2, 3, 4}),
    Command.DO_CHANGE_SPEED: frozenset({4}),
    Command.NAV_FENCE_RETURN_POINT: frozenset({1, 2, 3, 4}),
    Command.NAV_FENCE_POLYGON_VERTEX_INCLUSION: frozenset({2, 3, 4}),
    Command.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: frozenset({2, 3, 4}),
    Command.NAV_FENCE_CIRCLE_INCLUSION: frozenset({2, 3, 4}),
    Command.NAV_FENCE_CIRCLE_EXCLUSION: frozenset({2, 3, 4}),
    Command.NAV_RALLY_POINT: frozenset({1, 2, 3, 4}),
}


def _u16(value: float) -> float:
    """A float as ArduPilot keeps it in an unsigned 16-bit field (truncated, clamped)."""
    return float(min(max(math.trunc(value), 0), 0xFFFF)) if math.isfinite(value) else 0.0


def _ardupilot_loiter_params(item: MissionItem) -> tuple[float, float, float, float] | None:
    """The params ArduPilot reads back for a loiter, which it packs into its own fields
    (``AP_Mission::mavlink_int_to_mission_cmd``, unpacked by ``mission_cmd_to_mavlink_int``);
    ``None`` for any other command.

    - ``NAV_LOITER_TIME``: the seconds (16 bits), param3 only as a direction (-1 or 1),
      param4 as 0 or 1;
    - ``NAV_LOITER_UNLIM``: param3's size (16 bits) with its sign;
    - ``NAV_LOITER_TURNS``: the turns in a byte (below 1: in 256ths), the radius in a byte
      (above 255 m: in tens of metres) with its sign, param4 as 0 or 1.
    """
    p1, p3, p4 = float32(item.param1), float32(item.param3), float32(item.param4)
    if item.command == Command.NAV_LOITER_TIME:
        return (_u16(p1), 0.0, -1.0 if p3 < 0 else 1.0, 1.0 if p4 > 0 else 0.0)
    if item.command == Command.NAV_LOITER_UNLIM:
        radius = _u16(abs(p3))
        return (0.0, 0.0, -radius if p3 < 0 else radius, 0.0)
    if item.command == Command.NAV_LOITER_TURNS:
        fraction = 0 < p1 < 1
        turns = min(255.0, _u16(p1 * 256.0 if fraction else p1))
        size = abs(p3) if math.isfinite(p3) else 0.0
        radius = min(255.0, math.trunc(size * 0.1)) * 10.0 if size > 255 else float(
            math.trunc(size))
        return (turns / 256.0 if fraction else turns, 0.0, -radius if p3 < 0 else radius,
                1.0 if p4 > 0 else 0.0)
    return None


# ArduPilot stores mission altitudes as int32 centimetres (truncated) and rally altitudes as
# int16 metres; a float32 of the altitude adds its own rounding on top.
_ARDUPILOT_ALT_STEP_M = {MissionType.MISSION: 0.01, MissionType.RALLY: 1.0}


@dataclass(frozen=True)
class Difference:
    """One field that differs: ``seq`` is the item (``None`` for the mission as a whole)."""

    seq: int | None
    field: str
    sent: object
    read_back: object

    def __str__(self) -> str:
        where = self.field if self.seq is None else f"item {self.seq} {self.field}"
        return f"{where}: sent {_show(self.field, self.sent)}, " \
               f"read back {_show(self.field, self.read_back)}"


def _show(field: str, value: object) -> str:
    if isinstance(value, float):
        if field in ("lat_deg", "lon_deg"):
            return f"{value:.7f}"
        if field == "alt_m":
            return f"{value:.2f}"
        return f"{value:.9g}"
    if field == "frame" and isinstance(value, int):
        try:
            return f"{value} ({Frame(value).name})"
        except ValueError:
            return str(value)
    return str(value)


def _same_param(a: float, b: float) -> bool:
    fa, fb = float32(a), float32(b)
    return (math.isnan(fa) and math.isnan(fb)) or fa == fb


def _item_differences(
    seq: int, sent: MissionItem, back: MissionItem, mission_type: MissionType, ardupilot: bool,
) -> Iterator[Difference]:
    if sent.command != back.command:
        yield Difference(seq, "command", sent.command, back.command)
        return  # the other fields mean something else now
    # ArduPilot sets a read-back item's frame only for commands it stores a location for; the
    # others (DO_CHANGE_SPEED, sent in MAV_FRAME_MISSION or in 3) read back with frame 0.
    if not frames_equivalent(sent.frame, back.frame) and not (
            ardupilot and back.frame == Frame.GLOBAL and (
                not sent.is_global or sent.command not in LOCATION_COMMANDS)):
        yield Difference(seq, "frame", sent.frame, back.frame)
    unstored = _ARDUPILOT_UNSTORED_PARAMS.get(sent.command, frozenset()) if ardupilot \
        else frozenset()
    packed = _ardupilot_loiter_params(sent) if ardupilot else None
    for n in (1, 2, 3, 4):
        a, b = getattr(sent, f"param{n}"), getattr(back, f"param{n}")
        if _same_param(a, b) or (n in unstored and b == 0.0) or (
                packed is not None and _same_param(packed[n - 1], b)):
            continue
        yield Difference(seq, f"param{n}", a, b)
    if sent.is_global:
        for name in ("lat_deg", "lon_deg"):
            a, b = getattr(sent, name), getattr(back, name)
            if degrees_to_e7(a) != degrees_to_e7(b):
                yield Difference(seq, name, a, b)
    else:
        for name in ("lat_deg", "lon_deg"):
            a, b = getattr(sent, name), getattr(back, name)
            if round(a) != round(b):
                yield Difference(seq, name, a, b)
    if not _same_alt(sent, back, mission_type, ardupilot):
        yield Difference(seq, "alt_m", sent.alt_m, back.alt_m)
    if sent.autocontinue != back.autocontinue and not ardupilot:
        yield Difference(seq, "autocontinue", int(sent.autocontinue), int(back.autocontinue))


def _same_alt(sent: MissionItem, back: MissionItem, mission_type: MissionType,
              ardupilot: bool) -> bool:
    a, b = float32(sent.alt_m), float32(back.alt_m)
    if (math.isnan(a) and math.isnan(b)) or a == b:
        return True
    if not ardupilot:
        return False
    if mission_type == MissionType.FENCE:
        return True  # ArduPilot keeps no altitude for fence items
    step_m = _ARDUPILOT_ALT_STEP_M[mission_type]
    tolerance_m = step_m + 1e-6 * max(abs(a), 1.0)  # stored step plus float32 rounding
    return abs(a - b) < tolerance_m


def differences(sent: Mission, read_back: Mission, *, ardupilot: bool = True
                ) -> Iterator[Difference]:
    """Every difference, item by item in seq order (see the module docstring for tolerances)."""
    if sent.mission_type != read_back.mission_type:
        yield Difference(None, "mission_type", sent.mission_type.name,
                         read_back.mission_type.name)
        return
    skip_home = ardupilot and sent.home_seq0
    back_items = read_back.items
    if skip_home and len(sent.items) == 1 and len(back_items) == 2:
        back_items = back_items[:1]  # ArduPilot: a lone home reads back as home plus a copy
    if len(sent.items) != len(back_items):
        yield Difference(None, "item count", len(sent.items), len(back_items))
    for seq, (a, b) in enumerate(zip(sent.items, back_items, strict=False)):
        if skip_home and seq == 0:
            continue
        yield from _item_differences(seq, a, b, sent.mission_type, ardupilot)


def first_difference(sent: Mission, read_back: Mission, *, ardupilot: bool = True
                     ) -> Difference | None:
    """The first difference, or ``None`` when the read-back matches what was sent.

    >>> from rover_nfs.mission.model import MissionItem
    >>> a = Mission((MissionItem.waypoint(52.1234567, 5.0),))
    >>> b = Mission((MissionItem.waypoint(52.123457, 5.0),))
    >>> print(first_difference(a, b))
    item 0 lat_deg: sent 52.1234567, read back 52.1234570
    """
    return next(differences(sent, read_back, ardupilot=ardupilot), None)


def verify(sent: Mission, read_back: Mission, *, ardupilot: bool = True) -> None:
    """Raise :class:`VerifyError` (exit code 7) naming the first difference, if any."""
    difference = first_difference(sent, read_back, ardupilot=ardupilot)
    if difference is not None:
        raise VerifyError(difference)
