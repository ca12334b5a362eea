"""The simulated rover's ``@MISSION`` files without FTP: the layout, reads at any offset, the
storage's boot phase, one writer, and what a close stores."""

from __future__ import annotations

import errno
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl.ftp_server import FileSystemError
from sitl.mission_files import MissionFiles
from sitl.mission_items import StoredItem
from sitl.mission_server import MissionServer

HOME_E7 = (-353632620, 1491652370)


def stored_mission(n: int) -> MissionServer:
    missions = MissionServer()
    missions.set_home(*HOME_E7, 584.0)
    item = StoredItem(mav.MAV_CMD_NAV_WAYPOINT, 3, (0.0, 0.0, 0.0, 0.0), -353600000,
                      1491600000, 2.0)
    missions._items[0] = [item] * n  # as the mission protocol would have stored them
    return missions


def test_layout_header_then_38_byte_items_in_wire_order() -> None:
    files = MissionFiles(stored_mission(2))
    data = files.read_all("@MISSION/mission.dat")
    assert struct.unpack_from("<HHHHH", data) == (0x763D, 0, 0, 0, 2)
    assert len(data) == 10 + 2 * 38
    second = struct.unpack_from("<ffffiifHHBBBBBB", data, 48)
    assert second == (0.0, 0.0, 0.0, 0.0, -353600000, 1491600000, 2.0, 1, 16, 0, 0, 3, 0, 1, 0)
    first = struct.unpack_from("<ffffiifHHBBBBBB", data, 10)
    assert first[4:8] == (*HOME_E7, 584.0, 0)  # item 0 reads as home


@pytest.mark.parametrize("size", [1, 7, 10, 37, 38, 239])
def test_reads_at_any_offset_are_slices_of_the_whole(size: int) -> None:
    files = MissionFiles(stored_mission(5))
    whole = files.read_all("@MISSION/mission.dat")
    reader = files.open("@MISSION/mission.dat", write=False)
    for offset in (0, 3, 9, 10, 11, 47, 48, 199, 200, 500):
        assert reader.read(offset, size) == whole[offset:offset + size]


def test_the_count_is_taken_at_open() -> None:
    missions = stored_mission(3)
    files = MissionFiles(missions)
    reader = files.open("/@MISSION/mission.dat", write=False)
    del missions._items[0][2:]
    data = reader.read(0, 239)
    assert struct.unpack_from("<HHHHH", data)[4] == 3 and len(data) == 10 + 2 * 38


def test_before_the_storage_is_ready_only_item_0_can_be_read() -> None:
    missions = stored_mission(4)
    missions.storage_ready = False
    data = MissionFiles(missions).read_all("@MISSION/mission.dat")
    assert struct.unpack_from("<HHHHH", data)[4] == 4 and len(data) == 10 + 38


def test_names_and_one_writer() -> None:
    files = MissionFiles(stored_mission(1))
    for bad in ("@MISSION/foo.dat", "mission.dat", "@SYS/mission.dat"):
        with pytest.raises(FileSystemError) as raised:
            files.open(bad, write=False)
        assert raised.value.errno == errno.ENOENT
    writer = files.open("@MISSION/fence.dat", write=True)
    with pytest.raises(FileSystemError):
        files.open("@MISSION/mission.dat", write=True)
    files.open("@MISSION/mission.dat", write=False).read(0, 10)  # readers are fine
    with pytest.raises(FileSystemError):
        writer.close()  # an empty file: refused
    assert files.commits == [(1, False)]
    files.open("@MISSION/mission.dat", write=True)  # the writer has gone


def test_a_header_sizes_the_buffer_so_unwritten_bytes_are_zero() -> None:
    missions = stored_mission(3)
    files = MissionFiles(missions)
    whole = files.read_all("@MISSION/mission.dat")
    writer = files.open("@MISSION/mission.dat", write=True)
    writer.write(0, whole[:-1])  # the last byte (mission type 0) never sent: zero anyway
    writer.close()
    assert files.commits == [(0, True)] and missions.count() == 3
    with pytest.raises(FileSystemError) as raised:
        files.open("@MISSION/rally.dat", write=True).write(3_000_000, b"x")
    assert raised.value.errno == errno.ENOSPC
