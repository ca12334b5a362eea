"""Sent versus read back: tolerances, ArduPilot's documented differences, the first difference."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from rover_nfs.errors import ErrorKind
from rover_nfs.mission import (
    Command,
    Fence,
    FencePolygon,
    Frame,
    Mission,
    MissionItem,
    MissionType,
    Rally,
    RallyPoint,
    VerifyError,
    first_difference,
    verify,
)
from rover_nfs.mission.model import float32
from rover_nfs.mission.verify import differences

HOME = MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=52.0, lon_deg=5.0, alt_m=10.0)
SENT = Mission((
    HOME,
    MissionItem.change_speed(1.7),
    *(MissionItem.waypoint(52.0 + 1.234567e-4 * i, 5.0 + 1e-4 * i, 0.37, hold_s=0.1 * i,
                           acceptance_radius_m=2.0) for i in range(1, 6)),
), home_seq0=True)


def ardupilot_read_back(mission: Mission) -> Mission:
    """What ArduPilot Rover returns for ``mission`` (as documented)."""
    items = []
    for seq, item in enumerate(mission.canonical().items):
        if seq == 0:
            item = MissionItem(command=16, frame=0, lat_deg=51.9, lon_deg=4.9, alt_m=3.0)
        else:
            frame = {6: 3, 5: 0}.get(item.frame, item.frame)
            alt = math.trunc(item.alt_m * 100) / 100
            item = replace(item, frame=frame, alt_m=alt, autocontinue=True)
            if item.command == 16:
                item = replace(item, param2=0.0, param3=0.0, param4=0.0)
        items.append(item)
    return Mission(tuple(items), mission.mission_type)


def test_ardupilot_read_back_verifies() -> None:
    back = ardupilot_read_back(SENT)
    assert first_difference(SENT, back) is None
    verify(SENT, back)
    # ... but not for a generic vehicle, which must return what it was sent:
    assert first_difference(SENT, back, ardupilot=False) is not None
    assert first_difference(SENT, SENT.canonical(), ardupilot=False) is None


def test_first_difference_is_reported_precisely() -> None:
    back = list(ardupilot_read_back(SENT).items)
    back[5] = replace(back[5], lat_deg=back[5].lat_deg + 3e-7)
    back[6] = replace(back[6], param1=9.0)
    difference = first_difference(SENT, Mission(tuple(back)))
    assert (difference.seq, difference.field) == (5, "lat_deg")
    assert str(difference) == (f"item 5 lat_deg: sent {SENT.items[5].lat_deg:.7f}, "
                               f"read back {back[5].lat_deg:.7f}")
    assert [d.field for d in differences(SENT, Mission(tuple(back)))] == ["lat_deg", "param1"]
    with pytest.raises(VerifyError) as info:
        verify(SENT, Mission(tuple(back)))
    assert info.value.kind is ErrorKind.VERIFY_FAILED and "item 5 lat_deg" in str(info.value)


@pytest.mark.parametrize("change, field", [
    (lambda i: replace(i, lon_deg=i.lon_deg - 1e-7), "lon_deg"),
    (lambda i: replace(i, alt_m=i.alt_m + 0.02), "alt_m"),
    (lambda i: replace(i, param1=i.param1 + 1e-3), "param1"),
    (lambda i: replace(i, frame=Frame.GLOBAL_TERRAIN_ALT), "frame"),
    (lambda i: replace(i, command=17), "command"),
])
def test_each_field_is_compared(change, field: str) -> None:
    back = list(ardupilot_read_back(SENT).items)
    back[3] = change(back[3])
    difference = first_difference(SENT, Mission(tuple(back)))
    assert difference is not None and (difference.seq, difference.field) == (3, field)


def test_tolerances_are_the_wire_and_storage_rounding() -> None:
    sent = Mission((HOME, MissionItem.waypoint(52.12345674, 5.0, 1.239, hold_s=0.1)),
                   home_seq0=True)
    back = Mission((HOME, MissionItem.waypoint(52.1234567, 5.0, 1.23, hold_s=float32(0.1))))
    assert first_difference(sent, back) is None  # 1e-7°, float32, truncated centimetre
    assert first_difference(sent, replace(back, items=(HOME, replace(back.items[1],
                                                                     alt_m=1.22)))) is not None


def test_home_is_compared_for_generic_vehicles() -> None:
    sent = replace(SENT, home_seq0=False)
    difference = first_difference(sent, ardupilot_read_back(SENT))
    assert difference is not None and difference.seq == 0


def test_count_mismatch_and_the_lone_home_quirk() -> None:
    back = ardupilot_read_back(SENT)
    difference = first_difference(SENT, Mission(back.items[:-1]))
    assert str(difference).startswith("item count: sent 7, read back 6")
    lone = Mission((HOME,), home_seq0=True)
    assert first_difference(lone, Mission((HOME, HOME))) is None  # home plus a copy


def test_fence_and_rally_read_back() -> None:
    fence = Fence((FencePolygon(((52.0, 5.0), (52.0, 5.001), (52.001, 5.001)), False),))
    sent = fence.to_mission()
    back = Mission(tuple(replace(i, frame=0) for i in sent.canonical().items), MissionType.FENCE)
    assert first_difference(sent, back) is None  # fence items come back with frame 0
    rally = Rally((RallyPoint(52.0, 5.0, 15.4),)).to_mission()
    back = Mission((replace(rally.items[0], alt_m=15.0, frame=3),), MissionType.RALLY)
    assert first_difference(rally, back) is None  # whole metres
    assert first_difference(rally, Mission(back.items, MissionType.FENCE)).field == \
        "mission_type"


def test_ardupilot_do_command_read_back_with_frame_0_verifies() -> None:
    # Regression: ArduPilot (AP_Mission::mission_cmd_to_mavlink_int) sets the frame of a
    # read-back item only for commands that store a location, so a DO_CHANGE_SPEED sent in
    # MAV_FRAME_MISSION reads back with frame 0; that was reported as a difference.
    sent = Mission((HOME, MissionItem.change_speed(1.5), MissionItem.waypoint(52.0, 5.0)),
                   home_seq0=True)
    back = Mission((HOME, replace(MissionItem.change_speed(1.5), frame=Frame.GLOBAL),
                    replace(MissionItem.waypoint(52.0, 5.0), frame=Frame.GLOBAL_RELATIVE_ALT)))
    assert first_difference(sent, back) is None
    # A generic vehicle must return the frame it was sent, and a waypoint keeps its frame.
    assert first_difference(sent, back, ardupilot=False).field == "frame"
    moved = Mission((HOME, back.items[1], replace(back.items[2], frame=Frame.GLOBAL)))
    assert first_difference(sent, moved).field == "frame"


def _loiter(command: int, p1: float, p3: float, p4: float) -> MissionItem:
    return MissionItem(command=command, frame=Frame.GLOBAL_RELATIVE_ALT_INT, param1=p1,
                       param3=p3, param4=p4, lat_deg=52.0, lon_deg=5.0, alt_m=0.0)


# (command, sent p1, p3, p4) -> what AP_Mission::mission_cmd_to_mavlink_int gives back.
LOITERS = [
    ((Command.NAV_LOITER_TIME, 10.0, 0.0, 0.0), (10.0, 1.0, 0.0)),    # 0 reads back as 1
    ((Command.NAV_LOITER_TIME, 10.0, -3.0, 2.0), (10.0, -1.0, 1.0)),  # direction, bool
    ((Command.NAV_LOITER_UNLIM, 0.0, 12.7, 0.0), (0.0, 12.0, 0.0)),   # 16-bit radius
    ((Command.NAV_LOITER_TURNS, 2.5, 300.0, 0.0), (2.0, 300.0, 0.0)),  # tens of metres
    ((Command.NAV_LOITER_TURNS, 0.5, -20.5, 1.0), (0.5, -20.0, 1.0)),  # 256ths of a turn
]


@pytest.mark.parametrize(("sent", "back"), LOITERS)
def test_loiters_read_back_as_ardupilot_packs_them(sent: tuple[int, float, float, float],
                                                   back: tuple[float, float, float]) -> None:
    sent_item = _loiter(*sent)
    back_item = _loiter(sent[0], *back)
    assert first_difference(Mission((sent_item,)), Mission((back_item,))) is None
    # Only as ArduPilot packs them: a generic vehicle must hand back what it was sent, and
    # ArduPilot a value it could not have made from it.
    assert first_difference(Mission((sent_item,)), Mission((back_item,)),
                            ardupilot=False) is not None
    wrong = replace(back_item, param3=back_item.param3 + 1.0)
    assert first_difference(Mission((sent_item,)), Mission((wrong,))) is not None


def test_the_simulated_rover_keeps_a_loiter_time_as_ardupilot_does() -> None:
    from sitl.mission_items import ItemIn, mission_item_from

    for command, p3, p4, kept in ((19, 0.0, 0.0, (10.0, 0.0, 1.0, 0.0)),
                                  (19, -2.0, 3.0, (10.0, 0.0, -1.0, 1.0)),
                                  (17, -7.9, 0.0, (0.0, 0.0, -7.0, 0.0))):
        item = ItemIn(seq=1, frame=3, command=command, current=0, params=(10.0, 5.0, p3, p4),
                      x=520000000, y=50000000, z=0.0, mission_type=0)
        result, stored = mission_item_from(item)
        assert result == 0 and stored is not None
        assert stored.params == kept
