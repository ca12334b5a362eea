"""The simulated rover's MAVFTP server: in memory with requests packed here from the MAVLink FTP
specification (no sitl or rover_nfs protocol code builds them), and over a real socket with
pymavlink's own MAVFTP client as a third party."""

from __future__ import annotations

import io
import logging
import re
import struct
import zlib
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav
from pymavlink.mavftp import MAVFTP, MAVFTPSettings
from sitl_fixtures import MavClient, connect, offset_deg, start_rover, waypoint  # noqa: F401

from sitl import FaultConfig
from sitl.cli import build_parser, config_from_args
from sitl.codec import text_field
from sitl.crc import crc32
from sitl.ftp_server import FtpServer, FtpServerConfig
from sitl.mission_files import MissionFiles
from sitl.mission_server import MissionServer, MissionServerConfig, Peer
from sitl.server import SitlConfig
from sitl.vehicle import Vehicle, VehicleConfig

# -- the wire, from the specification ---------------------------------------------------------

TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE = 1, 2, 3, 4, 5, 6, 7, 8
OPEN_WO, TRUNCATE, CRC32, BURST, ACK, NAK = 11, 12, 14, 15, 128, 129
FAIL, FAIL_ERRNO, INVALID_SIZE, INVALID_SESSION, EOF, NOT_FOUND = 1, 2, 3, 4, 6, 10
HEADER = "<HBBBBBBI"
GCS = Peer(link=7, sysid=255, compid=190)
MISSION_DAT = b"@MISSION/mission.dat"
FENCE_DAT = b"@MISSION/fence.dat"
HOME_E7 = (-353632620, 1491652370)


def request(seq: int, opcode: int, data: bytes = b"", *, session: int = 0, offset: int = 0,
            size: int | None = None, target: tuple[int, int] = (1, 1)) -> Any:
    """A FILE_TRANSFER_PROTOCOL request: the 12-byte header, then the data, 251 bytes."""
    header = struct.pack(HEADER, seq, session, opcode, len(data) if size is None else size,
                         0, 0, 0, offset)
    payload = (header + data).ljust(251, b"\0")
    return mav.MAVLink_file_transfer_protocol_message(0, target[0], target[1], list(payload))


def decode(outgoing: Any) -> dict[str, Any]:
    message = outgoing.message
    assert message.get_type() == "FILE_TRANSFER_PROTOCOL"
    payload = bytes(message.payload)
    seq, session, opcode, size, req, burst, _pad, offset = struct.unpack_from(HEADER, payload)
    return {"seq": seq, "session": session, "op": opcode, "size": size, "req": req,
            "burst": burst, "offset": offset, "data": payload[12:12 + size],
            "to": (message.target_system, message.target_component), "link": outgoing.link}


class Client:
    """Sends requests to a server in memory, one seq after another; no clock, no sleeping."""

    def __init__(self, server: FtpServer | Vehicle, session: int = 0) -> None:
        self.server = server
        self.seq = 0
        self.session = session
        self.now_s = 100.0

    def send(self, opcode: int, data: bytes = b"", **kwargs: Any) -> list[dict[str, Any]]:
        kwargs.setdefault("session", self.session)
        message = request(self.seq, opcode, data, **kwargs)
        self.seq += 1
        return self.raw(message)

    def raw(self, message: Any) -> list[dict[str, Any]]:
        out = self.server.handle(message, GCS, self.now_s)
        return [decode(o) for o in out if o.message.get_type() == "FILE_TRANSFER_PROTOCOL"]

    def one(self, opcode: int, data: bytes = b"", **kwargs: Any) -> dict[str, Any]:
        replies = self.send(opcode, data, **kwargs)
        assert len(replies) == 1, replies
        return replies[0]

    def read_file(self, path: bytes = MISSION_DAT, chunk: int = 239) -> bytes:
        assert self.one(OPEN_RO, path)["op"] == ACK
        data = b""
        while True:
            reply = self.one(READ, offset=len(data), size=chunk)
            if reply["op"] == NAK:
                assert reply["data"] == bytes([EOF])
                break
            assert reply["offset"] == len(data)
            data += reply["data"]
        assert self.one(TERMINATE)["op"] == ACK
        return data

    def write_file(self, content: bytes, path: bytes = MISSION_DAT, chunk: int = 80,
                   terminate: bool = True, skip: tuple[int, ...] = ()) -> dict[str, Any] | None:
        assert self.one(CREATE, path)["op"] == ACK
        for offset in range(0, len(content), chunk):
            if offset in skip:
                continue
            reply = self.one(WRITE, content[offset:offset + chunk], offset=offset)
            assert (reply["op"], reply["offset"]) == (ACK, offset)
        return self.one(TERMINATE) if terminate else None


# -- mission files, built here -----------------------------------------------------------------

ITEM = "<ffffiifHHBBBBBB"


def item_bytes(seq: int, north_m: float, east_m: float = 0.0, *, alt_m: float = 2.0,
               frame: int = 3, command: int = 16, params: tuple[float, ...] = (0, 0, 0, 0),
               mission_type: int = 0) -> bytes:
    lat, lon = offset_deg(north_m, east_m)
    return struct.pack(ITEM, *params, round(lat * 1e7), round(lon * 1e7), alt_m, seq, command,
                       0, 0, frame, 0, 1, mission_type)


def mission_file(items: list[bytes], *, mission_type: int = 0, options: int = 0,
                 start: int = 0, count: int | None = None, magic: int = 0x763D) -> bytes:
    header = struct.pack("<HHHHH", magic, mission_type, options, start,
                         len(items) if count is None else count)
    return header + b"".join(items)


def mission(n: int, north0_m: float = 0.0) -> list[bytes]:
    """Home and ``n - 1`` waypoints."""
    return [item_bytes(0, 0.0, alt_m=584.0, frame=0)] + [
        item_bytes(i, north0_m + 5.0 * i) for i in range(1, n)]


def square_fence(vertices: int = 4, declared: int = 4) -> list[bytes]:
    corners = [(0.0, 0.0), (50.0, 0.0), (50.0, 50.0), (0.0, 50.0)][:vertices]
    return [item_bytes(i, n, e, alt_m=0.0, frame=0, command=5001, params=(declared, 0, 0, 0),
                       mission_type=1) for i, (n, e) in enumerate(corners)]


def norths(missions: MissionServer) -> list[int]:
    """The stored mission's latitudes, e7, after home."""
    return [item.lat_e7 for item in missions.items(0)[1:]]


def lat_e7(north_m: float) -> int:
    return round(offset_deg(north_m, 0.0)[0] * 1e7)


def upload_by_protocol(missions: MissionServer, n: int, now_s: float = 0.0) -> None:
    """A mission of ``n`` items through the mission protocol, answering each request."""
    items = [waypoint(0, *offset_deg(0.0, 0.0), frame=0)] + [
        waypoint(i, *offset_deg(5.0 * i, 0.0), alt_m=2.0) for i in range(1, n)]
    out = missions.handle(mav.MAVLink_mission_count_message(1, 1, n, 0), GCS, now_s)
    for _ in range(n):
        requests = [o.message for o in out if o.message.get_type() == "MISSION_REQUEST"]
        out = missions.handle(items[requests[0].seq], GCS, now_s)
    assert [o.message.type for o in out if o.message.get_type() == "MISSION_ACK"] == [0]


@pytest.fixture
def missions() -> MissionServer:
    server = MissionServer()
    server.set_home(*HOME_E7, 584.0)
    return server


@pytest.fixture
def client(missions: MissionServer) -> Client:
    return Client(FtpServer(MissionFiles(missions)))


# -- reading ------------------------------------------------------------------------------------

def test_mission_dat_is_the_header_and_the_items_the_protocol_reads_back(
        missions: MissionServer, client: Client) -> None:
    upload_by_protocol(missions, 3)
    assert client.one(RESET)["op"] == ACK
    opened = client.one(OPEN_RO, MISSION_DAT)
    assert (opened["op"], opened["req"], opened["seq"]) == (ACK, OPEN_RO, 2)
    assert struct.unpack("<I", opened["data"]) == (1024 * 1024,)  # ArduPilot's fixed stat size
    client.one(TERMINATE)
    data = client.read_file(chunk=50)
    assert len(data) == 10 + 3 * 38
    assert struct.unpack_from("<HHHHH", data) == (0x763D, 0, 0, 0, 3)
    items = [struct.unpack_from(ITEM, data, 10 + 38 * i) for i in range(3)]
    # params 1-4, x, y, z, seq, command, target system and component, frame, current,
    # autocontinue, mission type: item 0 is home (frame 0, absolute altitude)
    assert items[0][4:] == (*HOME_E7, 584.0, 0, 16, 0, 0, 0, 0, 1, 0)
    for seq in (1, 2):
        assert items[seq][4] == lat_e7(5.0 * seq) and items[seq][6] == 2.0
        assert items[seq][7:] == (seq, 16, 0, 0, 3, 0, 1, 0)


def test_fence_and_rally_files_have_no_autocontinue(missions: MissionServer,
                                                    client: Client) -> None:
    assert client.write_file(mission_file(square_fence(), mission_type=1), FENCE_DAT)["op"] == ACK
    data = client.read_file(FENCE_DAT)
    assert struct.unpack_from("<HHHHH", data) == (0x763D, 1, 0, 0, 4)
    first = struct.unpack_from(ITEM, data, 10)
    assert first[0] == 4.0 and first[8] == 5001 and first[12:] == (0, 0, 1)
    assert client.read_file(b"/@MISSION/rally.dat") == struct.pack("<HHHHH", 0x763D, 2, 0, 0, 0)


def test_crc32_is_ardupilots_from_zero_never_inverted(missions: MissionServer,
                                                      client: Client) -> None:
    upload_by_protocol(missions, 4)
    data = client.read_file()
    reply = client.one(CRC32, MISSION_DAT)
    assert reply["op"] == ACK and reply["size"] == 4
    # Independently: zlib's CRC-32 inverts its start value and its result; undo both.
    assert struct.unpack("<I", reply["data"]) == (zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF,)
    assert struct.unpack("<I", reply["data"]) != (zlib.crc32(data),)


def test_crc32_of_files_served_by_ardupilot_rover_sitl() -> None:
    # Bytes and CRCs ArduPilot Rover SITL V4.7.0-dev served: an empty mission's file, and a
    # three-item mission's.
    assert crc32(bytes.fromhex("3d760000000000000000")) == 0x1EB4B3D7
    three_items = bytes.fromhex(
        "3d7600000000000003000000000000000000000000000000000094feebea12cfe8585c8f423e0000"
        "1000000000000100000000000000000000000000000000000001ecea88d1e8580000a04001001000"
        "00000300010000004040000000000000000000000000e804ecea70d5e85800000000020010000000"
        "03000100")
    assert len(three_items) == 124
    assert crc32(three_items) == 0x66F69E38


def test_burst_read_with_a_gap_filled_by_read_file(missions: MissionServer,
                                                   client: Client) -> None:
    upload_by_protocol(missions, 8)  # 10 + 8 * 38 = 314 bytes
    whole = client.read_file()
    client.one(OPEN_RO, MISSION_DAT)
    burst = client.send(BURST, offset=0, size=100)
    assert [(r["op"], r["offset"], r["size"], r["burst"]) for r in burst] == [
        (ACK, 0, 100, 0), (ACK, 100, 100, 0), (ACK, 200, 100, 0), (ACK, 300, 14, 1),
        (NAK, 314, 1, 1)]  # a short packet completes the burst; then EOF at the end
    assert burst[-1]["data"] == bytes([EOF])
    assert [r["seq"] for r in burst] == [client.seq + k for k in range(5)]
    got = {r["offset"]: r["data"] for r in burst[:-1] if r["offset"] != 100}  # one lost
    client.seq += 5  # past the burst's replies (the next seq would be taken as a repeat)
    gap = client.one(READ, offset=100, size=100)
    assert gap["offset"] == 100
    got[100] = gap["data"]
    assert b"".join(got[k] for k in sorted(got)) == whole


def test_burst_of_whole_packets_ends_with_eof_at_the_last_offset(missions: MissionServer,
                                                                 client: Client) -> None:
    upload_by_protocol(missions, 3)  # 124 bytes: two packets of 62
    client.one(OPEN_RO, MISSION_DAT)
    burst = client.send(BURST, size=62)
    assert [(r["op"], r["offset"], r["burst"]) for r in burst] == [
        (ACK, 0, 0), (ACK, 62, 0), (NAK, 62, 0)]  # as ArduPilot Rover SITL sent them


def test_burst_is_paced_on_a_radio_and_the_queue_holds_five(missions: MissionServer) -> None:
    upload_by_protocol(missions, 20)
    server = FtpServer(MissionFiles(missions), FtpServerConfig(link_bytes_per_s=5760.0))
    client = Client(server)
    client.one(OPEN_RO, MISSION_DAT)
    first = client.send(BURST)
    assert len(first) == 1 and first[0]["burst"] == 0
    # 3000 ms × 266 bytes / 5760 bytes/s, in whole ms: bursts take a third of the link.
    assert server.next_deadline_s() == pytest.approx(client.now_s + 0.138)
    queued = [client.send(0) for _ in range(7)]  # the worker is busy: these wait, or drop
    assert queued == [[]] * 7 and server.dropped == 2
    replies: list[dict[str, Any]] = []
    while (deadline := server.next_deadline_s()) is not None:
        client.now_s = deadline
        replies += [decode(o) for o in server.update(deadline)]
    data = [r for r in replies if r["req"] == BURST]
    assert sum(r["size"] for r in data if r["op"] == ACK) + first[0]["size"] == 10 + 20 * 38
    others = [r for r in replies if r["req"] == 0]
    assert [r["seq"] for r in others] == [client.seq - 7 + k + 1 for k in range(5)]


# -- NAKs, sessions, repeats --------------------------------------------------------------------

def test_naks(client: Client) -> None:
    def error(opcode: int, data: bytes = b"", **kwargs: Any) -> bytes:
        reply = client.one(opcode, data, **kwargs)
        assert reply["op"] == NAK and reply["req"] == opcode
        return reply["data"]

    assert error(OPEN_RO, b"@MISSION/foo.dat") == bytes([NOT_FOUND])
    assert error(OPEN_RO, b"/etc/passwd") == bytes([NOT_FOUND])
    assert error(READ, size=10) == bytes([NOT_FOUND])  # nothing open
    assert error(WRITE, b"x") == bytes([NOT_FOUND])
    assert error(BURST) == bytes([NOT_FOUND])
    assert error(TRUNCATE, MISSION_DAT) == bytes([FAIL])  # ArduPilot: unsupported
    assert error(99) == bytes([FAIL])  # unknown opcodes too: not UnknownCommand
    assert error(LIST, b"@MISSION") == bytes([FAIL_ERRNO, 0])
    assert error(REMOVE, MISSION_DAT) == bytes([FAIL_ERRNO, 0])
    assert error(OPEN_RO, MISSION_DAT, size=5) == bytes([INVALID_SIZE])  # name ≠ size
    assert error(OPEN_RO, b"", size=0) == bytes([INVALID_SIZE])
    assert error(READ, size=240) == bytes([INVALID_SIZE])
    assert client.one(0)["op"] == ACK  # opcode 0: nothing, acknowledged
    assert client.send(ACK) == [] and client.send(NAK) == []  # eaten
    assert client.one(OPEN_RO, MISSION_DAT + b"\0")["op"] == ACK  # a NUL counted is fine
    assert error(OPEN_RO, MISSION_DAT) == bytes([FAIL])  # one file open at a time
    assert error(OPEN_WO, MISSION_DAT) == bytes([FAIL])
    assert error(WRITE, b"x") == bytes([FAIL])  # open for reading
    assert error(READ, size=10, session=3) == bytes([INVALID_SESSION])
    assert client.one(TERMINATE, session=3)["op"] == ACK  # another session: nothing to close
    assert client.one(READ, size=10)["op"] == ACK  # still open
    assert error(READ, offset=10_000, size=10) == bytes([EOF])
    assert error(READ, size=0) == bytes([EOF])


def test_a_repeated_seq_gets_the_last_reply_again_unexecuted(missions: MissionServer,
                                                             client: Client) -> None:
    upload_by_protocol(missions, 3)
    client.one(OPEN_RO, MISSION_DAT)
    first = client.raw(request(40, READ, offset=0, size=239))
    upload_by_protocol(missions, 5)  # the file changes
    again = client.raw(request(40, READ, offset=0, size=239))
    assert again == first  # the stored reply, not a new read
    assert client.raw(request(40, CRC32, MISSION_DAT)) == first  # whatever the opcode
    new = client.raw(request(41, READ, offset=0, size=239))
    assert new[0]["seq"] == 42 and new[0]["data"] != first[0]["data"]
    # another ground station's same seq is not a repeat
    out = client.server.handle(request(41, 0), Peer(7, 254, 190), 100.0)
    assert decode(out[0])["op"] == ACK and decode(out[0])["to"] == (254, 190)


def test_after_a_burst_the_next_seq_is_answered_with_the_burst_end(missions: MissionServer,
                                                                   client: Client) -> None:
    upload_by_protocol(missions, 3)
    client.one(OPEN_RO, MISSION_DAT)
    burst = client.raw(request(10, BURST))
    assert [r["seq"] for r in burst] == [11, 12]
    # seq 11 + 1 is the last reply's seq: ArduPilot takes it for a repeat (seen on SITL)
    assert client.raw(request(11, TERMINATE)) == burst[-1:]
    assert client.raw(request(12, TERMINATE))[0]["req"] == TERMINATE


def test_session_timeout_commits_a_whole_file_when_another_session_comes(
        missions: MissionServer, client: Client) -> None:
    upload_by_protocol(missions, 3)
    client.write_file(mission_file(mission(4, 100.0)), terminate=False)
    client.now_s += 1.0
    assert client.one(OPEN_RO, MISSION_DAT, session=1)["data"] == bytes([INVALID_SESSION])
    assert norths(missions) == [lat_e7(5.0), lat_e7(10.0)]  # nothing stored yet
    client.now_s += 2.9  # 2.9 s after the last reply (the NAK counts as activity)
    assert client.one(OPEN_RO, MISSION_DAT, session=1)["op"] == NAK
    client.now_s += 3.0
    opened = client.one(OPEN_RO, MISSION_DAT, session=1)
    assert opened["op"] == ACK and opened["session"] == 1
    assert norths(missions) == [lat_e7(105.0), lat_e7(110.0), lat_e7(115.0)]


def test_session_timeout_drops_a_half_written_file(missions: MissionServer,
                                                   client: Client) -> None:
    upload_by_protocol(missions, 3)
    client.write_file(mission_file(mission(4, 100.0)), terminate=False, skip=(80,))
    client.now_s += 3.5
    assert client.one(CREATE, MISSION_DAT, session=2)["op"] == ACK
    assert norths(missions) == [lat_e7(5.0), lat_e7(10.0)]
    client.session = 2
    assert client.one(TERMINATE)["op"] == ACK  # an empty file: refused, still ACKed
    assert norths(missions) == [lat_e7(5.0), lat_e7(10.0)]


# -- writing ------------------------------------------------------------------------------------

def test_a_file_is_stored_when_the_session_is_terminated(missions: MissionServer,
                                                         client: Client) -> None:
    upload_by_protocol(missions, 6)
    assert client.one(CREATE, MISSION_DAT)["op"] == ACK
    content = mission_file(mission(3, 200.0))
    client.one(WRITE, content[:60])
    client.one(WRITE, content[60:], offset=60)
    assert missions.count() == 6  # the old mission stands until the file is closed
    assert client.one(TERMINATE)["op"] == ACK
    assert norths(missions) == [lat_e7(205.0), lat_e7(210.0)]
    assert missions.items(0)[0].lat_e7 == HOME_E7[0]  # item 0 reads as home


def test_keep_old_option_rewrites_a_range(missions: MissionServer, client: Client) -> None:
    upload_by_protocol(missions, 4)
    one = [item_bytes(0, 300.0)]
    client.write_file(mission_file(one, options=1, start=2))
    assert norths(missions) == [lat_e7(5.0), lat_e7(300.0), lat_e7(15.0)]
    client.write_file(mission_file(one, options=1, start=4))  # at the end: appended
    assert norths(missions)[-1] == lat_e7(300.0) and missions.count() == 5
    client.write_file(mission_file(one, options=1, start=9))  # past the end: refused
    assert missions.count() == 5
    client.write_file(mission_file(one, options=0, start=2))  # cleared, then refused
    assert missions.count() == 0


def test_one_item_file_reads_back_as_home_and_a_copy(missions: MissionServer,
                                                     client: Client) -> None:
    client.write_file(mission_file(mission(1)))
    stored = missions.items(0)
    assert len(stored) == 2 and stored[1].alt_m == 584.0  # as ArduPilot Rover SITL


@pytest.mark.parametrize("content", [
    mission_file(mission(3), magic=0x1234),
    mission_file(mission(3), count=4),
    mission_file(mission(3), count=2),
    mission_file(mission(3))[:8],
], ids=["bad magic", "count above items", "count below items", "no header"])
def test_bad_files_leave_the_old_mission_and_are_still_acked(
        missions: MissionServer, client: Client, content: bytes) -> None:
    upload_by_protocol(missions, 4)
    before = missions.items(0)
    assert client.write_file(content)["op"] == ACK  # ArduPilot does not say (seen)
    assert missions.items(0) == before


def test_an_unwritten_chunk_leaves_the_old_mission(missions: MissionServer,
                                                   client: Client) -> None:
    upload_by_protocol(missions, 4)
    before = missions.items(0)
    client.write_file(mission_file(mission(5)), skip=(80,))
    assert missions.items(0) == before


def test_a_bad_item_stops_the_commit_half_way_as_ardupilot(missions: MissionServer,
                                                           client: Client) -> None:
    upload_by_protocol(missions, 6)
    items = mission(4, 400.0)
    items[2] = item_bytes(2, 410.0, frame=99)  # a frame ArduPilot refuses
    client.write_file(mission_file(items))
    assert norths(missions) == [lat_e7(405.0)]  # cleared, then stored up to the bad one
    jump = [*mission(2), item_bytes(2, 0.0, command=177, params=(3, 1, 0, 0))]
    client.write_file(mission_file(jump))  # DO_JUMP to 3 in a file of 3 items
    assert missions.count() == 2


def test_too_many_items_stop_at_the_capacity() -> None:
    missions = MissionServer(MissionServerConfig(mission_capacity_items=5))
    Client(FtpServer(MissionFiles(missions))).write_file(mission_file(mission(7)))
    assert missions.count() == 5  # stored up to the storage's end, the rest refused


def test_fences_upload_whole_only(missions: MissionServer, client: Client) -> None:
    client.write_file(mission_file(square_fence(), mission_type=1), FENCE_DAT)
    assert missions.count(1) == 4
    before = missions.items(1)
    client.write_file(mission_file(square_fence()[:2], mission_type=1, options=1), FENCE_DAT)
    assert missions.items(1) == before  # keep-old refused: fences go whole
    client.write_file(mission_file(square_fence(3, declared=4), mission_type=1), FENCE_DAT)
    assert missions.items(1) == before  # a polygon short of its vertex count
    bad = square_fence()
    bad[3] = item_bytes(3, 0.0, 50.0, frame=0, command=16, mission_type=1)
    client.write_file(mission_file(bad, mission_type=1), FENCE_DAT)
    assert missions.items(1) == before  # a command a fence cannot hold
    client.write_file(mission_file([], mission_type=1), FENCE_DAT)
    assert missions.count(1) == 0


def test_one_writer_at_a_time_but_the_mission_protocol_is_not_kept_out(
        missions: MissionServer, client: Client) -> None:
    assert client.one(CREATE, MISSION_DAT)["op"] == ACK
    assert client.one(CREATE, FENCE_DAT)["data"] == bytes([FAIL])
    assert client.one(CREATE, FENCE_DAT, session=1)["data"] == bytes([INVALID_SESSION])
    content = mission_file(mission(3, 500.0))
    client.one(WRITE, content)
    upload_by_protocol(missions, 5)  # ArduPilot lets both write (seen)
    client.one(TERMINATE)
    assert norths(missions) == [lat_e7(505.0), lat_e7(510.0)]  # the last to finish wins


# -- on the vehicle ----------------------------------------------------------------------------

def vehicle(**kwargs: Any) -> Vehicle:
    v = Vehicle(VehicleConfig(boot_s=0.0, ekf_delay_s=0.0, **kwargs))
    v.update(0.0)
    return v


def capabilities(v: Vehicle) -> int:
    out = v.handle(mav.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0),
                   GCS, 1.0)
    return next(o.message.capabilities for o in out
                if o.message.get_type() == "AUTOPILOT_VERSION")


def test_vehicle_serves_ftp_and_says_so() -> None:
    v = vehicle()
    assert capabilities(v) & mav.MAV_PROTOCOL_CAPABILITY_FTP
    client = Client(v)
    client.now_s = 1.0
    assert client.one(0)["to"] == (255, 190)
    assert client.one(0, target=(1, 2))["op"] == ACK  # no route to 2: the autopilot answers
    assert client.one(0, target=(0, 0))["op"] == ACK
    assert client.send(0, target=(2, 1)) == []  # another system's
    assert client.one(0)["link"] == GCS.link


def test_vehicle_without_ftp_ignores_it_and_does_not_advertise_it() -> None:
    v = vehicle(ftp=False)
    assert not capabilities(v) & mav.MAV_PROTOCOL_CAPABILITY_FTP
    assert v.ftp is None and Client(v).send(OPEN_RO, MISSION_DAT) == []


def test_reboot_forgets_the_file_being_written() -> None:
    v = vehicle()
    client = Client(v)
    client.now_s = 1.0
    client.write_file(mission_file(mission(3)), terminate=False)
    v.reboot(1.0)
    v.update(1.0 + v.config.reboot_s)
    client.now_s = 1.0 + v.config.reboot_s
    assert client.one(TERMINATE)["op"] == ACK
    assert v.missions.count() == 0  # lost, not stored
    assert client.one(CREATE, MISSION_DAT)["op"] == ACK  # and no file is open any more


def test_storage_boot_phase_after_each_boot() -> None:
    v = Vehicle(VehicleConfig(boot_s=0.0, ekf_delay_s=0.0, storage_ready_s=1.0))
    client = Client(v)

    def count_result(now_s: float) -> tuple[list[int], list[str]]:
        out = v.handle(mav.MAVLink_mission_count_message(1, 1, 3, 0), GCS, now_s)
        acks = [o.message.type for o in out if o.message.get_type() == "MISSION_ACK"]
        texts = [text_field(o.message.text) for o in out
                 if o.message.get_type() == "STATUSTEXT"]
        return acks, texts

    for boot_s in (0.0, 10.0 + v.config.reboot_s):
        v.update(boot_s)
        assert count_result(boot_s + 0.5) == ([mav.MAV_MISSION_NO_SPACE],
                                              ["Only 0 items are supported"])
        client.now_s = boot_s + 0.6
        assert client.write_file(mission_file(mission(3)))["op"] == ACK
        assert v.missions.count() == 1  # ArduPilot kept home alone (seen)
        v.update(boot_s + 1.0)
        acks, _texts = count_result(boot_s + 1.0)
        assert acks == []  # accepted: the first item is requested
        v.missions.reboot()  # forget that upload
        client.now_s = boot_s + 1.1
        client.write_file(mission_file(mission(3)))
        assert v.missions.count() == 3
        if boot_s == 0.0:
            v.reboot(10.0)


def test_config_and_command_line() -> None:
    # By default the rover's storage has no room for its first 1.5 s, as ArduPilot's.
    assert SitlConfig().ftp and SitlConfig().storage_ready_s == 1.5
    with pytest.raises(ValueError, match="storage_ready_s"):
        SitlConfig(storage_ready_s=-1.0)
    args = build_parser().parse_args(["--no-ftp", "--storage-ready-delay", "0"])
    config = config_from_args(args)
    assert not config.ftp and config.storage_ready_s == 0.0
    defaults = config_from_args(build_parser().parse_args([]))
    assert defaults.ftp and defaults.storage_ready_s == 1.5
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--storage-ready-delay", "-1"])


def test_help_describes_ftp(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--no-ftp" in text and "@MISSION/mission.dat" in text
    assert "--storage-ready-delay SECONDS" in text and "Only 0 items are supported" in text


# -- over a socket, with pymavlink's MAVFTP ------------------------------------------------------

def ground_station(url: str) -> Any:
    connection = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    assert connection.wait_heartbeat(timeout=5) is not None
    return connection


def test_pymavlink_mavftp_reads_and_writes_mission_dat(
        start_rover: Any, caplog: pytest.LogCaptureFixture) -> None:  # noqa: F811
    rover = start_rover(speedup=20.0)
    rover.wait_for(lambda s: s.ekf_ready, 5.0)
    gcs = connect(rover)
    points = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)]
    assert gcs.upload([waypoint(i, *offset_deg(*p)) for i, p in enumerate(points)]) == 0
    connection = ground_station(rover.endpoints[0])
    try:
        # pymavlink ends a listing or a CRC when the link has been quiet this long.
        settings = MAVFTPSettings([
            ("debug", int, 0), ("pkt_loss_tx", int, 0), ("pkt_loss_rx", int, 0),
            ("max_backlog", int, 5), ("burst_read_size", int, 80), ("write_size", int, 80),
            ("write_qsize", int, 5), ("idle_detection_time", float, 0.4),
            ("read_retry_time", float, 0.3), ("retry_time", float, 0.2)])
        ftp = MAVFTP(connection, 1, 1, settings)
        assert ftp.cmd_list(["@MISSION"]).return_code == FAIL_ERRNO  # as ArduPilot's
        data = ftp.read("@MISSION/mission.dat", 1 << 20)
        assert data is not None and len(data) == 10 + 4 * 38
        assert struct.unpack_from("<HHHHH", data) == (0x763D, 0, 0, 0, 4)
        lats = [struct.unpack_from(ITEM, data, 10 + 38 * i)[4] for i in range(4)]
        assert lats == [item.lat_e7 for item in rover.state.mission_items]
        with caplog.at_level(logging.INFO):
            assert ftp.cmd_crc(["@MISSION/mission.dat"]).return_code == 0
        logged = re.search(r"crc: \S+ 0x([0-9a-f]{8})", caplog.text)
        assert logged is not None
        assert int(logged.group(1), 16) == zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF
        content = mission_file(mission(3, 30.0))
        assert ftp.cmd_put(["mission.dat", "@MISSION/mission.dat"],
                           fh=io.BytesIO(content)).return_code == 0
        assert ftp.process_ftp_reply("put", timeout=10).return_code == 0
        state = rover.wait_for(lambda s: len(s.mission_items) == 3, 5.0)
        assert [i.lat_e7 for i in state.mission_items[1:]] == [lat_e7(35.0), lat_e7(40.0)]
    finally:
        connection.close()


def test_ftp_goes_through_the_fault_injecting_link(start_rover: Any) -> None:  # noqa: F811
    rover = start_rover(faults=FaultConfig(drop_types=frozenset({"FILE_TRANSFER_PROTOCOL"})))
    gcs: MavClient = connect(rover)
    gcs.send(request(0, RESET))
    assert gcs.recv("FILE_TRANSFER_PROTOCOL", 0.5) is None
    assert rover.dropped_by_type["FILE_TRANSFER_PROTOCOL"] == 1
    rover.set_drop_types(frozenset())
    gcs.send(request(1, RESET))
    reply = gcs.recv("FILE_TRANSFER_PROTOCOL", 3.0)
    assert reply is not None and struct.unpack_from(HEADER, bytes(reply.payload))[2] == ACK


def test_a_reboot_trigger_fires_while_a_mission_file_is_written() -> None:
    # schedule_reboot counts the items of a mission.dat received over MAVFTP as it counts
    # those of a mission-protocol upload: the soak reboots either kind of upload mid-transfer.
    v = vehicle()
    v.reboot_after_items = 3
    client = Client(v)
    client.now_s = 1.0
    content = mission_file(mission(8))
    assert client.one(CREATE, MISSION_DAT)["op"] == ACK
    assert client.one(WRITE, content[:10 + 2 * 38], offset=0)["op"] == ACK  # 2 items: alive
    assert not v.rebooting(1.0)
    assert client.send(WRITE, content[86:86 + 38], offset=86) == []  # the 3rd: it dies
    assert v.rebooting(1.0) and v.reboot_after_items is None
    v.update(1.0 + v.config.reboot_s)
    assert v.missions.count() == 0  # the file was lost with it
