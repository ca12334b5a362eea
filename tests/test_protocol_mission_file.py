"""ArduPilot's mission files (``@MISSION/*.dat``): the layout checked byte by byte against
pymavlink's own ``MISSION_ITEM_INT`` packing, round trips as properties, and errors that say
where and what."""

from __future__ import annotations

import contextlib
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.mission import Mission, MissionItem, MissionType
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.model import LOCATION_COMMANDS, Frame
from rover_nfs.protocol import (
    MissionFileError,
    decode_mission_file,
    encode_mission_file,
    mission_file_path,
)
from rover_nfs.protocol.mission_file import expected_file_size


def waypoints(n: int) -> Mission:
    return Mission.of([MissionItem.waypoint(-35.3 + i * 1e-5, 149.1 - i * 1e-5, 2.5, hold_s=i)
                       for i in range(n)], home_seq0=n > 0)


def test_paths() -> None:
    assert [mission_file_path(t) for t in MissionType] == [
        "@MISSION/mission.dat", "@MISSION/fence.dat", "@MISSION/rally.dat"]


def test_layout_is_header_then_pymavlinks_mission_item_int_payloads() -> None:
    mission = Mission.of([MissionItem.waypoint(52.1, 5.2, 3.0, hold_s=2.0),
                          MissionItem.change_speed(1.5)], MissionType.MISSION)
    data = encode_mission_file(mission)
    assert struct.unpack_from("<HHHHH", data) == (0x763D, 0, 0, 0, 2)
    assert len(data) == 10 + 2 * 38
    for seq, item in enumerate(mission.items):
        w = item.wire_fields()
        message = mavlink2.MAVLink_mission_item_int_message(
            0, 0, seq, w.frame, w.command, 0, w.autocontinue, w.param1, w.param2, w.param3,
            w.param4, w.x, w.y, w.z, 0)
        packed = message.unpacker.pack(*(getattr(message, name)
                                         for name in message.ordered_fieldnames))
        assert data[10 + seq * 38:48 + seq * 38] == packed
    keep = encode_mission_file(mission, keep_old=True)
    assert struct.unpack_from("<H", keep, 4) == (1,) and keep[10:] == data[10:]
    assert expected_file_size(data[:10]) == len(data) and expected_file_size(data[:9]) is None


def test_fence_and_rally_files_carry_their_type_in_every_item() -> None:
    fence = Mission.of([MissionItem(5001, 0, param1=3, lat_deg=1.0 + i, lon_deg=2.0)
                        for i in range(3)], MissionType.FENCE)
    data = encode_mission_file(fence)
    assert struct.unpack_from("<H", data, 2) == (1,)
    assert {data[10 + 38 * i + 37] for i in range(3)} == {1}
    assert decode_mission_file(data, home_seq0=True) == fence.canonical()  # no home in a fence


finite = st.floats(allow_nan=False, allow_infinity=False, width=32)
# Frame 2 is no coordinate frame: a command with a position is refused in it (MissionItem).
commands_and_frames = st.tuples(st.integers(2, 0xFFFF),
                                st.sampled_from([0, 2, 3, 5, 6, 10, 11])).filter(
    lambda cf: cf[1] != Frame.MISSION or cf[0] not in LOCATION_COMMANDS)
items = commands_and_frames.flatmap(lambda cf: st.builds(
    MissionItem,
    command=st.just(cf[0]),
    frame=st.just(cf[1]),
    param1=finite, param2=finite, param3=finite, param4=st.one_of(finite, st.just(float("nan"))),
    lat_deg=st.floats(-90, 90), lon_deg=st.floats(-180, 180), alt_m=finite,
    autocontinue=st.booleans(),
))


@settings(max_examples=200, deadline=None)
@given(st.lists(items, max_size=30), st.sampled_from(list(MissionType)), st.booleans(),
       st.booleans())
def test_decode_undoes_encode(items_: list[MissionItem], mission_type: MissionType,
                              home: bool, keep_old: bool) -> None:
    home = home and mission_type == MissionType.MISSION and bool(items_)
    mission = Mission.of(items_, mission_type, home_seq0=home)
    data = encode_mission_file(mission, keep_old=keep_old)
    assert len(data) == 10 + 38 * len(items_)
    back = decode_mission_file(data, home_seq0=home)
    assert back.content_hash() == mission.content_hash()
    assert back.home_seq0 == home and back.mission_type == mission_type
    assert encode_mission_file(back, keep_old=keep_old) == data


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_decode_or_raise_a_mission_error(data: bytes) -> None:
    with contextlib.suppress(MissionError):
        decode_mission_file(data, home_seq0=True)


@pytest.mark.parametrize("mutate, words, offset, item", [
    (lambda d: d[:7], "10-byte header", 7, None),
    (lambda d: b"\x1b\x67" + d[2:], "magic 0x671B", 0, None),
    (lambda d: d[:2] + b"\x07\x00" + d[4:], "unknown mission type", 2, None),
    (lambda d: d[:6] + b"\x01\x00" + d[8:], "first index not 0", 6, None),
    (lambda d: d[:-1], "announces 3 items (124 bytes), the file has 123", 123, None),
    (lambda d: d + b"\0", "the file has 125", 124, None),
    (lambda d: d[:48 + 28] + b"\x07\x00" + d[48 + 30:], "seq 7 where item 1 belongs",
     48 + 28, 1),
    (lambda d: d[:86 + 37] + b"\x01", "mission_type 1 in a file of type 0", 86 + 37, 2),
    (lambda d: d[:48] + struct.pack("<f", float("inf")) + d[52:], "infinite", 48, 1),
    (lambda d: d[:48 + 16] + struct.pack("<i", 950_000_000) + d[48 + 20:], "latitude",
     48, 1),
])
def test_errors_say_where_and_what(mutate, words: str, offset: int, item: int | None) -> None:
    data = encode_mission_file(waypoints(3))
    with pytest.raises(MissionFileError) as caught:
        decode_mission_file(mutate(data), home_seq0=True)
    error = caught.value
    assert words in str(error) and error.offset == offset and error.item == item
    where = f"item {item} (byte {offset})" if item is not None else f"byte {offset}"
    assert where in str(error)


def test_home_is_marked_only_for_a_non_empty_flight_plan() -> None:
    data = encode_mission_file(waypoints(3))
    assert decode_mission_file(data, home_seq0=True).home_seq0
    assert not decode_mission_file(data, home_seq0=False).home_seq0
    empty = encode_mission_file(Mission())
    assert decode_mission_file(empty, home_seq0=True) == Mission()
