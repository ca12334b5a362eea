"""Mission items and missions: validation, the wire's rounding, the content hash."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rover_nfs.errors import InputError
from rover_nfs.mission import (
    Command,
    Frame,
    Mission,
    MissionError,
    MissionItem,
    MissionType,
    degrees_to_e7,
    e7_to_degrees,
    frames_equivalent,
)
from rover_nfs.mission.model import float32


def test_degrees_round_to_nearest_not_truncate() -> None:
    # int() would give 521234567 and -331234567: off by a whole step.
    assert degrees_to_e7(52.12345678) == 521234568
    assert degrees_to_e7(-33.12345678) == -331234568
    assert e7_to_degrees(521234568) == pytest.approx(52.1234568, abs=1e-12)


@given(st.integers(-900_000_000, 900_000_000))
def test_e7_round_trip_is_exact(value: int) -> None:
    assert degrees_to_e7(e7_to_degrees(value)) == value


def test_wire_fields_apply_float32_and_e7() -> None:
    item = MissionItem.waypoint(52.123456789, -4.987654321, 12.3456789, hold_s=0.1)
    wire = item.wire_fields()
    assert (wire.x, wire.y) == (521234568, -49876543)
    assert wire.param1 == struct.unpack("<f", struct.pack("<f", 0.1))[0] != 0.1
    assert wire.z == float32(12.3456789) and wire.frame == Frame.GLOBAL_RELATIVE_ALT_INT
    assert item.canonical().lat_deg == pytest.approx(52.1234568, abs=1e-12)


def test_non_global_frames_send_x_y_as_plain_integers() -> None:
    jump = MissionItem(command=Command.DO_JUMP, frame=Frame.MISSION, param1=3, param2=2,
                       lat_deg=7.0, lon_deg=-2.0)
    assert (jump.wire_fields().x, jump.wire_fields().y) == (7, -2)
    assert MissionItem.from_wire(jump.wire_fields()) == jump


@pytest.mark.parametrize("fields, name", [
    ({"lat_deg": 91.0}, "lat_deg"),
    ({"lon_deg": -180.5}, "lon_deg"),
    ({"param1": math.inf}, "param1"),
    ({"param2": 1e39}, "param2"),
    ({"alt_m": math.nan}, "alt_m"),
    ({"param3": "1"}, "param3"),
])
def test_invalid_items_name_the_field(fields: dict, name: str) -> None:
    with pytest.raises(MissionError) as info:
        MissionItem(command=16, **fields)
    assert info.value.field == name and isinstance(info.value, InputError)


@pytest.mark.parametrize("command", [-1, 70000, True, 16.0])
def test_invalid_command(command: object) -> None:
    with pytest.raises(MissionError):
        MissionItem(command=command)  # type: ignore[arg-type]


def test_nan_params_are_allowed_and_hash_alike() -> None:
    a = Mission((MissionItem(command=16, param4=math.nan),))
    b = Mission((MissionItem(command=16, param4=-math.nan),))
    assert a.content_hash() == b.content_hash()


def test_content_hash_follows_what_is_uploaded() -> None:
    base = Mission((MissionItem.waypoint(52.0, 5.0), MissionItem.waypoint(52.001, 5.0)))
    same_on_wire = Mission((MissionItem.waypoint(52.00000000004, 5.0),
                            MissionItem.waypoint(52.001, 5.0)))
    assert base.content_hash() == same_on_wire.content_hash()
    assert base.content_hash() == base.canonical().content_hash()
    changed = [
        Mission((MissionItem.waypoint(52.0000001, 5.0), base.items[1])),  # one 1e-7 step
        Mission((base.items[0], MissionItem.waypoint(52.001, 5.0, hold_s=1.0))),
        Mission(base.items[::-1]),
        Mission(base.items[:1]),
        Mission(base.items, MissionType.RALLY),
        Mission((MissionItem.waypoint(52.0, 5.0, frame=Frame.GLOBAL_RELATIVE_ALT),
                 base.items[1])),
    ]
    hashes = {m.content_hash() for m in changed}
    assert len(hashes) == len(changed) and base.content_hash() not in hashes
    assert len(base.content_hash()) == 64


def test_home_helpers() -> None:
    home = MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=52.0, lon_deg=5.0, alt_m=3.0)
    wps = Mission((MissionItem.waypoint(52.1, 5.0),))
    ardupilot = wps.with_home(home)
    assert ardupilot.home_seq0 and ardupilot.items[0] == home and len(ardupilot) == 2
    assert ardupilot.waypoints == wps.items
    assert ardupilot.without_home() == wps
    assert ardupilot.with_home(home) == ardupilot  # replaces, never stacks
    with pytest.raises(MissionError):
        Mission((), home_seq0=True)
    with pytest.raises(MissionError):
        Mission((home,), MissionType.FENCE, home_seq0=True)


def test_frame_equivalence() -> None:
    assert frames_equivalent(6, 3) and frames_equivalent(5, 0) and frames_equivalent(11, 10)
    assert not frames_equivalent(6, 0) and frames_equivalent(2, 2) and not frames_equivalent(2, 3)


def test_items_are_frozen() -> None:
    item = MissionItem.waypoint(52.0, 5.0)
    with pytest.raises(AttributeError):
        item.lat_deg = 1.0  # type: ignore[misc]
