"""The MAVFTP client machine: its wire layout, then whole operations against a scripted server
written here from ArduPilot's ``GCS_FTP.cpp`` (the reply cache, sessions, bursts and their
NAK EOF, its 3 s session timeout, mission files committed on close) over a seeded lossy,
duplicating, reordering link, on an explicit clock; messages cross as MAVLink 2 bytes.
"""

from __future__ import annotations

import heapq
import random
import struct
from dataclasses import dataclass, field

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.mission import Mission, MissionItem
from rover_nfs.protocol import (
    FtpClient,
    FtpComplete,
    FtpConfig,
    FtpFailed,
    FtpOpcode,
    FtpOperation,
    FtpPayload,
    FtpProgress,
    NakError,
    TransferStateError,
    crc32_ardupilot,
    encode_mission_file,
)
from rover_nfs.protocol.ftp_timing import RoundTrip
from rover_nfs.protocol.ftp_wire import ftp_message
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

GCS = (DEFAULT_SOURCE_SYSTEM, DEFAULT_SOURCE_COMPONENT)
VEHICLE = (1, 1)
MISSION_PATH = "@MISSION/mission.dat"


def mission_bytes(n: int) -> bytes:
    items = [MissionItem.waypoint(-35.36 + i * 1e-5, 149.16 + i * 2e-5, 1.0) for i in range(n)]
    return encode_mission_file(Mission.of(items, home_seq0=True))


# -- the wire --------------------------------------------------------------------------------


def reference_crc32(data: bytes, crc: int = 0) -> int:
    """``crc_crc32`` of ArduPilot's AP_Math/crc.cpp, bit by bit (its table is this)."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


def test_crc32_is_ardupilots_not_zlibs() -> None:
    import zlib
    data = bytes(range(256)) * 3
    assert crc32_ardupilot(data) == reference_crc32(data)
    assert crc32_ardupilot(data) != zlib.crc32(data)
    assert crc32_ardupilot(b"") == 0
    # AP_Filesystem::crc32 chains 64-byte reads: the same value
    crc = 0
    for i in range(0, len(data), 64):
        crc = crc32_ardupilot(data[i:i + 64], crc)
    assert crc == reference_crc32(data)


def test_payload_layout_is_the_specs() -> None:
    payload = FtpPayload(0x1234, 7, FtpOpcode.WRITE_FILE, 3, FtpOpcode.NONE, True, 0x0A0B0C0D,
                         b"abc")
    raw = payload.pack()
    assert len(raw) == 251
    assert raw[:12] == bytes([0x34, 0x12, 7, 7, 3, 0, 1, 0, 0x0D, 0x0C, 0x0B, 0x0A])
    assert raw[12:15] == b"abc" and raw[15:] == bytes(236)
    assert FtpPayload.unpack(list(raw)) == payload
    assert FtpPayload.unpack(raw[:20]) == payload  # trailing zeros trimmed by MAVLink 2
    nak = FtpPayload.unpack(FtpPayload(1, 0, FtpOpcode.NAK, 2, 0, data=bytes([2, 13])).pack())
    assert nak.nak_error is NakError.FAIL_ERRNO and nak.nak_errno == 13
    assert FtpPayload(1, 0, FtpOpcode.NAK, 1, 0, data=b"\x63").nak_error is NakError.UNKNOWN
    assert [int(op) for op in (FtpOpcode.CALC_FILE_CRC32, FtpOpcode.BURST_READ_FILE,
                               FtpOpcode.ACK, FtpOpcode.NAK)] == [14, 15, 128, 129]
    assert NakError.FILE_NOT_FOUND.spec_name == "FileNotFound" and NakError.EOF == 6
    with pytest.raises(ValueError):
        FtpPayload(0, 0, 0, 0, data=bytes(240)).pack()


def test_round_trip_timeouts_follow_rfc6298_within_bounds() -> None:
    rtt = RoundTrip(FtpConfig(initial_timeout_s=1.0, min_timeout_s=0.2, max_timeout_s=4.0,
                              resends_before_backoff=0))
    assert rtt.timeout_s() == 1.0 and rtt.timeout_s(1) == 2.0 and rtt.timeout_s(5) == 4.0
    rtt.sample(0.1)
    assert rtt.srtt_s == pytest.approx(0.1) and rtt.timeout_s() == pytest.approx(0.3)
    for _ in range(50):
        rtt.sample(0.01)
    assert rtt.timeout_s() == 0.2  # the floor
    assert rtt.timeout_s(3) == pytest.approx(1.6)
    # By default the first resends wait the measured timeout (a radio's random loss is best
    # answered at once); after three, each waits twice as long.
    rtt = RoundTrip(FtpConfig(initial_timeout_s=1.0, min_timeout_s=0.2, max_timeout_s=4.0))
    assert [rtt.timeout_s(n) for n in range(7)] == [1.0, 1.0, 1.0, 1.0, 2.0, 4.0, 4.0]


def test_config_is_checked() -> None:
    for bad in (dict(window=0), dict(chunk_bytes=240), dict(min_timeout_s=5.0),
                dict(max_retries=-1), dict(session=256), dict(initial_timeout_s=float("nan"))):
        with pytest.raises(ValueError):
            FtpConfig(**bad)  # type: ignore[arg-type]


# -- a server written from ArduPilot's GCS_FTP.cpp -------------------------------------------


SESSION_TIMEOUT_S = 3.0  # FTP_SESSION_TIMEOUT


@dataclass
class ScriptedServer:
    """ArduPilot's ``ftp_worker``, in short: one open file, one cached last reply."""

    files: dict[str, bytes] = field(default_factory=dict)
    #: ``@MISSION`` paths: parsed (here: the magic and length checked) when closed.
    nak_bad_close: bool = False  # ArduPilot ACKs a close whatever; a stricter server may not
    refuse_create: tuple[NakError, int] | None = None
    silent: bool = False
    fd: dict | None = None
    session: int = -1
    last: tuple[int, int, FtpPayload] | None = None  # (sysid, compid, reply)
    last_send_s: float = -1e9
    requests: list[FtpPayload] = field(default_factory=list)

    def handle(self, request: FtpPayload, sysid: int, compid: int, now_s: float
               ) -> list[FtpPayload]:
        self.requests.append(request)
        if self.silent:
            return []
        if self.last is not None and self.last[:2] == (sysid, compid) and (
                request.session == self.last[2].session
                and (request.seq + 1) & 0xFFFF == self.last[2].seq):
            return self._push([self.last[2]], sysid, compid, now_s)
        replies = self._dispatch(request, now_s)
        return self._push(replies, sysid, compid, now_s)

    def _push(self, replies: list[FtpPayload], sysid: int, compid: int, now_s: float
              ) -> list[FtpPayload]:
        if replies:
            self.last = (sysid, compid, replies[-1])
            self.last_send_s = now_s
        return replies

    def _reply(self, request: FtpPayload, opcode: int = FtpOpcode.ACK, *, data: bytes = b"",
               offset: int = 0, seq_step: int = 1, burst_complete: bool = False) -> FtpPayload:
        return FtpPayload((request.seq + seq_step) & 0xFFFF, request.session, opcode,
                          len(data), request.opcode, burst_complete, offset, data)

    def _nak(self, request: FtpPayload, error: NakError, errno: int | None = None,
             seq_step: int = 1, offset: int = 0) -> FtpPayload:
        data = bytes([error]) if errno is None else bytes([error, errno])
        return self._reply(request, FtpOpcode.NAK, data=data, seq_step=seq_step,
                           offset=offset)

    def _close(self) -> bool:
        fd, self.fd, self.session = self.fd, None, -1
        if fd is None or fd["mode"] != "w":
            return True
        data = bytes(fd["buffer"])
        items = (len(data) - 10) // 38
        if fd["path"].startswith("@MISSION/") and (
                data[:2] != b"\x3d\x76" or len(data) < 10
                or items != struct.unpack_from("<H", data, 8)[0]
                or any(not any(data[10 + 38 * i:48 + 38 * i]) for i in range(items))):
            return False  # AP_Filesystem_Mission::finish_upload's checks
        self.files[fd["path"]] = data
        return True

    def _dispatch(self, request: FtpPayload, now_s: float) -> list[FtpPayload]:
        op = request.opcode
        idle = now_s - self.last_send_s >= SESSION_TIMEOUT_S
        if request.session != self.session and op in (FtpOpcode.TERMINATE_SESSION,
                                                       FtpOpcode.RESET_SESSIONS):
            return [self._reply(request)]
        if self.fd is not None and request.session != self.session:
            if not idle:
                return [self._nak(request, NakError.INVALID_SESSION)]
            self._close()  # the old session timed out: closed (and committed when whole)
        path = request.data.decode("latin-1")
        if op in (FtpOpcode.TERMINATE_SESSION, FtpOpcode.RESET_SESSIONS):
            ok = self._close()
            if not ok and self.nak_bad_close:
                return [self._nak(request, NakError.FAIL_ERRNO, 22)]
            return [self._reply(request)]
        if op == FtpOpcode.CREATE_FILE:
            if self.fd is not None:
                return [self._nak(request, NakError.FAIL)]
            if self.refuse_create is not None:
                return [self._nak(request, *self.refuse_create)]
            self.fd = {"path": path, "mode": "w", "buffer": bytearray()}
            self.session = request.session
            if not path.startswith("@MISSION/"):
                self.files[path] = b""  # O_TRUNC
            return [self._reply(request)]
        if op == FtpOpcode.OPEN_FILE_RO:
            if self.fd is not None and idle:
                self._close()
            if self.fd is not None:
                return [self._nak(request, NakError.FAIL)]
            if path not in self.files:
                return [self._nak(request, NakError.FILE_NOT_FOUND)]
            self.fd = {"path": path, "mode": "r"}
            self.session = request.session
            size = 1 << 20 if path.startswith("@MISSION/") else len(self.files[path])
            return [self._reply(request, data=struct.pack("<I", size))]
        if op == FtpOpcode.CALC_FILE_CRC32:
            if path not in self.files:
                return [self._nak(request, NakError.FILE_NOT_FOUND)]
            return [self._reply(request, data=struct.pack("<I",
                                                          crc32_ardupilot(self.files[path])))]
        if op == FtpOpcode.WRITE_FILE:
            if self.fd is None:
                return [self._nak(request, NakError.FILE_NOT_FOUND)]
            buffer = self.fd["buffer"]
            end = request.offset + len(request.data)
            if len(buffer) < end:
                buffer.extend(bytes(end - len(buffer)))
            buffer[request.offset:end] = request.data
            return [self._reply(request, offset=request.offset)]
        if op in (FtpOpcode.READ_FILE, FtpOpcode.BURST_READ_FILE):
            if self.fd is None:
                return [self._nak(request, NakError.FILE_NOT_FOUND)]
            content = self.files[self.fd["path"]]
            size = request.size or 239
            if op == FtpOpcode.READ_FILE:
                chunk = content[request.offset:request.offset + min(size, 239)]
                if not chunk:
                    return [self._nak(request, NakError.EOF)]
                return [self._reply(request, data=chunk, offset=request.offset)]
            replies = []
            for i in range(500):
                offset = request.offset + i * size
                chunk = content[offset:offset + size]
                if not chunk:
                    replies.append(self._nak(request, NakError.EOF, seq_step=1 + i,
                                             offset=replies[-1].offset + (
                                                 replies[-1].size if replies[-1].size < size
                                                 else 0) if replies else request.offset))
                    break
                replies.append(self._reply(request, data=chunk, offset=offset, seq_step=1 + i,
                                           burst_complete=len(chunk) < size or i == 499))
            return replies
        return [self._nak(request, NakError.FAIL)]


@dataclass
class Link:
    """Both directions of a lossy link, with the client and the scripted server at its ends."""

    client: FtpClient
    server: ScriptedServer
    loss: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    latency_s: float = 0.005
    seed: int = 0
    drop: object = None  # drop(direction, payload) -> bool: a scripted loss
    now_s: float = 0.0
    events: list = field(default_factory=list)
    sent: list[FtpPayload] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)
        self._queue: list = []
        self._count = 0
        self._ground = mavlink2.MAVLink(None, srcSystem=GCS[0], srcComponent=GCS[1])
        self._vehicle = mavlink2.MAVLink(None, srcSystem=VEHICLE[0], srcComponent=VEHICLE[1])
        self._parser = mavlink2.MAVLink(None)

    def _push(self, direction: str, data: bytes) -> None:
        if self._rng.random() < self.loss:
            return
        for _ in range(2 if self._rng.random() < self.dup else 1):
            at = self.now_s + self.latency_s + (0.06 if self._rng.random() < self.reorder
                                                else 0.0)
            self._count += 1
            heapq.heappush(self._queue, (at, self._count, direction, data))

    def _flush(self) -> None:
        for message in self.client.messages_to_send():
            payload = FtpPayload.unpack(message.payload)
            self.sent.append(payload)
            if self.drop is not None and self.drop("up", payload):
                continue
            self._push("up", message.pack(self._ground))
        self.events += self.client.events()

    def run(self, limit_s: float = 600.0) -> FtpComplete | FtpFailed:
        self._flush()
        while not self.client.finished or self._queue:  # then the last words arrive
            deadline = self.client.next_deadline_s()
            due = self._queue[0][0] if self._queue else None
            candidates = [t for t in (deadline, due) if t is not None]
            assert candidates, "nothing will ever happen"
            self.now_s = max(self.now_s, min(candidates))
            assert self.now_s < limit_s, "the client never finished"
            while self._queue and self._queue[0][0] <= self.now_s:
                _, _, direction, data = heapq.heappop(self._queue)
                message = self._parser.decode(bytearray(data))
                if direction == "up":
                    request = FtpPayload.unpack(message.payload)
                    for reply in self.server.handle(request, message.get_srcSystem(),
                                                    message.get_srcComponent(), self.now_s):
                        if self.drop is not None and self.drop("down", reply):
                            continue
                        out = ftp_message(reply, message.get_srcSystem(),
                                          message.get_srcComponent())
                        self._push("down", out.pack(self._vehicle))
                else:
                    self.client.receive(message, self.now_s)
                    self._flush()
            self.client.handle_timer(self.now_s)
            self._flush()
        final = self.events[-1]
        assert isinstance(final, (FtpComplete, FtpFailed))
        assert sum(isinstance(e, (FtpComplete, FtpFailed)) for e in self.events) == 1
        return final


def client(**config) -> FtpClient:
    return FtpClient(FtpConfig(**config), VEHICLE[0], VEHICLE[1], *GCS)


def write(server: ScriptedServer, path: str, data: bytes, **link) -> tuple[Link, object]:
    c = client(**link.pop("config", {}))
    c.start_write(path, data, 0.0)
    run = Link(c, server, **link)
    return run, run.run()


def read(server: ScriptedServer, path: str, **link) -> tuple[Link, object]:
    c = client(**link.pop("config", {}))
    c.start_read(path, 0.0)
    run = Link(c, server, **link)
    return run, run.run()


def crc(server: ScriptedServer, path: str, **link) -> tuple[Link, object]:
    c = client(**link.pop("config", {}))
    c.start_crc32(path, 0.0)
    run = Link(c, server, **link)
    return run, run.run()


# -- whole operations ------------------------------------------------------------------------


def test_write_read_and_crc_on_a_perfect_link() -> None:
    server = ScriptedServer()
    data = mission_bytes(60)  # 2290 bytes: 10 chunks
    run, done = write(server, MISSION_PATH, data)
    assert isinstance(done, FtpComplete) and done.close_confirmed and done.data is None
    assert server.files[MISSION_PATH] == data
    ops = [FtpOpcode(p.opcode) for p in run.sent]
    assert ops == [FtpOpcode.CREATE_FILE] + [FtpOpcode.WRITE_FILE] * 10 + [
        FtpOpcode.TERMINATE_SESSION]
    progress = [e for e in run.events if isinstance(e, FtpProgress)]
    assert progress[-1] == FtpProgress(FtpOperation.WRITE, len(data), len(data))
    assert done.stats is not None and done.stats.retries == 0 and done.stats.rtt_samples == 12
    assert done.stats.rtt_s == pytest.approx(0.01)

    run, done = read(server, MISSION_PATH)
    assert isinstance(done, FtpComplete) and done.data == data and done.close_confirmed
    ops = [FtpOpcode(p.opcode) for p in run.sent]
    # OpenFileRO, one burst (its short last packet ends it), TerminateSession
    assert ops == [FtpOpcode.OPEN_FILE_RO, FtpOpcode.BURST_READ_FILE,
                   FtpOpcode.TERMINATE_SESSION]
    totals = {e.total_bytes for e in run.events if isinstance(e, FtpProgress)}
    assert totals == {len(data)}  # from the mission file's header, not ArduPilot's 1 MiB

    _, done = crc(server, MISSION_PATH)
    assert isinstance(done, FtpComplete) and done.crc32 == crc32_ardupilot(data)


def test_the_window_bounds_writes_in_flight() -> None:
    c = client(window=3)
    c.start_write("/a.bin", bytes(range(200)) * 10, 0.0)
    (create,) = c.messages_to_send()
    request = FtpPayload.unpack(create.payload)
    reply = FtpPayload(request.seq + 1, request.session, FtpOpcode.ACK, 0, request.opcode)
    c.receive(from_vehicle(reply), 0.01)
    writes = [FtpPayload.unpack(m.payload) for m in c.messages_to_send()]
    assert [w.offset for w in writes] == [0, 239, 478]
    assert len({w.seq for w in writes}) == 3
    assert c.next_deadline_s() == pytest.approx(0.01 + 0.2)  # srtt 0.01 → the floor


def from_vehicle(payload: FtpPayload, src: tuple[int, int] = VEHICLE,
                 target: tuple[int, int] = GCS):
    sender = mavlink2.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    message = ftp_message(payload, *target)
    return mavlink2.MAVLink(None).decode(bytearray(message.pack(sender)))


def test_replies_not_for_us_are_ignored() -> None:
    c = client()
    c.start_crc32("/x", 0.0)
    (message,) = c.messages_to_send()
    request = FtpPayload.unpack(message.payload)
    good = FtpPayload(request.seq + 1, request.session, FtpOpcode.ACK, 4,
                      FtpOpcode.CALC_FILE_CRC32, data=b"\x01\x02\x03\x04")
    for wrong in (from_vehicle(good, src=(2, 1)), from_vehicle(good, src=(1, 2)),
                  from_vehicle(good, target=(254, 190)), from_vehicle(good, target=(255, 1)),
                  from_vehicle(FtpPayload(request.seq + 2, *(good.session, good.opcode, 4,
                                                              good.req_opcode), data=good.data)),
                  from_vehicle(FtpPayload(request.seq + 1, good.session, FtpOpcode.ACK, 4,
                                          FtpOpcode.READ_FILE, data=good.data)),
                  from_vehicle(request)):  # a request, not a reply
        c.receive(wrong, 0.1)
        assert not c.finished and c.events() == []
    assert c.stats.replies_ignored == 3  # the wrong seq, the wrong opcode, the request
    c.receive(from_vehicle(good), 0.2)
    (done,) = c.events()
    assert isinstance(done, FtpComplete) and done.crc32 == 0x04030201


@pytest.mark.parametrize("seed", range(8))
def test_write_and_read_through_loss_duplication_and_reordering(seed: int) -> None:
    server = ScriptedServer()
    data = mission_bytes(120)  # 4570 bytes: 20 chunks, a burst of 20 packets
    lossy = dict(loss=0.3, dup=0.1, reorder=0.2, seed=seed)
    _, done = write(server, MISSION_PATH, data, **lossy)
    assert isinstance(done, FtpComplete), done
    assert server.files[MISSION_PATH] == data
    assert server.fd is None or not done.close_confirmed
    _, done = read(server, MISSION_PATH, **dict(lossy, seed=seed + 100))
    assert isinstance(done, FtpComplete), done
    assert done.data == data
    _, done = crc(server, MISSION_PATH, **dict(lossy, seed=seed + 200))
    assert isinstance(done, FtpComplete) and done.crc32 == crc32_ardupilot(data)


@pytest.mark.parametrize("seed", range(4))
def test_half_the_packets_lost_each_way(seed: int) -> None:
    server = ScriptedServer()
    data = bytes(random.Random(seed).randbytes(3000))
    lossy = dict(loss=0.5, dup=0.2, reorder=0.3, seed=seed, config=dict(max_retries=20))
    _, done = write(server, "/logs/blob.bin", data, **lossy)
    assert isinstance(done, FtpComplete), done
    assert server.files["/logs/blob.bin"] == data
    _, done = read(server, "/logs/blob.bin", **dict(lossy, seed=seed + 50))
    assert isinstance(done, FtpComplete) and done.data == data


def test_a_burst_whose_end_is_lost_is_completed_by_reads() -> None:
    server = ScriptedServer(files={"/f": bytes(range(256)) * 4})  # 1024 bytes: 5 packets
    lost = {(FtpOpcode.BURST_READ_FILE, 478), (FtpOpcode.BURST_READ_FILE, 956)}

    def drop(direction: str, payload: FtpPayload) -> bool:
        key = (payload.req_opcode, payload.offset)
        if direction == "down" and key in lost:
            lost.discard(key)
            return True
        return direction == "down" and payload.opcode == FtpOpcode.NAK  # the EOF, every time

    run, done = read(server, "/f", drop=drop)
    assert isinstance(done, FtpComplete) and done.data == server.files["/f"]
    reads = [(FtpOpcode(p.opcode), p.offset) for p in run.sent
             if p.opcode in (FtpOpcode.READ_FILE, FtpOpcode.BURST_READ_FILE)]
    # The gap at 478 by ReadFile; the end (956 lost, the EOF lost) by a new burst at 956.
    assert reads == [(FtpOpcode.BURST_READ_FILE, 0), (FtpOpcode.READ_FILE, 478),
                     (FtpOpcode.BURST_READ_FILE, 956)]


def test_a_file_of_whole_packets_and_an_empty_file() -> None:
    server = ScriptedServer(files={"/whole": bytes(239 * 3), "/empty": b""})
    _, done = read(server, "/whole")
    assert isinstance(done, FtpComplete) and done.data == bytes(239 * 3)
    run, done = read(server, "/empty")
    assert isinstance(done, FtpComplete) and done.data == b""
    assert [FtpOpcode(p.opcode) for p in run.sent][-1] == FtpOpcode.TERMINATE_SESSION


def test_a_lost_close_reply_is_asked_again_and_ardupilot_acks_it_again() -> None:
    server = ScriptedServer()
    dropped = []

    def drop(direction: str, payload: FtpPayload) -> bool:
        if direction == "down" and payload.req_opcode == FtpOpcode.TERMINATE_SESSION and (
                not dropped):
            dropped.append(payload)
            return True
        return False

    data = mission_bytes(5)
    run, done = write(server, MISSION_PATH, data, drop=drop)
    assert dropped and isinstance(done, FtpComplete) and done.close_confirmed
    closes = [p for p in run.sent if p.opcode == FtpOpcode.TERMINATE_SESSION]
    assert len(closes) == 2 and closes[0] == closes[1]  # the same request, the same seq
    assert server.files[MISSION_PATH] == data


def test_a_close_never_answered_completes_unconfirmed() -> None:
    server = ScriptedServer()

    def drop(direction: str, payload: FtpPayload) -> bool:
        return direction == "down" and payload.req_opcode == FtpOpcode.TERMINATE_SESSION

    run, done = write(server, MISSION_PATH, mission_bytes(3), drop=drop,
                      config=dict(max_retries=2))
    assert isinstance(done, FtpComplete) and not done.close_confirmed
    assert sum(p.opcode == FtpOpcode.TERMINATE_SESSION for p in run.sent) == 3


def test_a_close_answered_invalid_session_means_the_session_had_gone() -> None:
    c = client()
    c.start_read("/f", 0.0)
    open_request = FtpPayload.unpack(c.messages_to_send()[0].payload)
    c.receive(from_vehicle(FtpPayload(open_request.seq + 1, 9, FtpOpcode.ACK, 4,
                                      FtpOpcode.OPEN_FILE_RO, data=b"\x02\0\0\0")), 0.1)
    burst = FtpPayload.unpack(c.messages_to_send()[0].payload)
    assert burst.session == 9  # the vehicle's session from now on
    c.receive(from_vehicle(FtpPayload(burst.seq + 1, 9, FtpOpcode.ACK, 2,
                                      FtpOpcode.BURST_READ_FILE, True, 0, b"hi")), 0.2)
    close = FtpPayload.unpack(c.messages_to_send()[0].payload)
    assert close.opcode == FtpOpcode.TERMINATE_SESSION and close.seq == (
        burst.seq + 501) & 0xFFFF  # past every reply the burst may still send
    c.receive(from_vehicle(FtpPayload(close.seq + 1, 9, FtpOpcode.NAK, 1,
                                      FtpOpcode.TERMINATE_SESSION, data=b"\x04")), 0.3)
    done = c.events()[-1]
    assert isinstance(done, FtpComplete) and done.data == b"hi" and not done.close_confirmed


def test_file_not_found_names_the_nak_and_changes_nothing() -> None:
    _, done = read(ScriptedServer(), "@MISSION/nothing.dat")
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.FILE_NOT_FOUND
    assert "FileNotFound" in done.reason and "no such file" in done.reason
    assert not done.vehicle_copy_may_have_changed and done.errno is None


def test_a_refused_create_gives_the_errno_and_changes_nothing() -> None:
    server = ScriptedServer(refuse_create=(NakError.FAIL_ERRNO, 13))
    _, done = write(server, "/ro/file", b"data")
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.FAIL_ERRNO
    assert done.errno == 13 and "errno 13 (EACCES)" in done.reason
    assert not done.vehicle_copy_may_have_changed


def test_no_sessions_available() -> None:
    c = client()
    c.start_write(MISSION_PATH, mission_bytes(2), 0.0)
    request = FtpPayload.unpack(c.messages_to_send()[0].payload)
    c.receive(from_vehicle(FtpPayload(request.seq + 1, request.session, FtpOpcode.NAK, 1,
                                      FtpOpcode.CREATE_FILE, data=b"\x05")), 0.1)
    (done,) = c.events()
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.NO_SESSIONS_AVAILABLE
    assert "no free MAVFTP session" in done.reason
    assert c.messages_to_send() == []  # nothing was opened: nothing to close


def test_a_bad_mission_file_refused_on_close() -> None:
    server = ScriptedServer(nak_bad_close=True)
    bad = bytearray(mission_bytes(4))
    struct.pack_into("<H", bad, 8, 5)  # the header announces 5 items, 4 follow
    _, done = write(server, MISSION_PATH, bytes(bad))
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.FAIL_ERRNO
    assert done.errno == 22 and "close" in done.reason
    assert MISSION_PATH not in server.files
    # A header announcing more items than follow is refused by ArduPilot before it touches
    # the mission (an item of zeros), so the client can say nothing changed.
    assert not done.vehicle_copy_may_have_changed
    _, done = write(ScriptedServer(nak_bad_close=True), MISSION_PATH,
                    mission_bytes(4)[:-38] + bytes(38))  # an item of zeros, every byte sent
    assert isinstance(done, FtpFailed) and done.vehicle_copy_may_have_changed


def test_a_vehicle_without_ftp_times_out_without_changing_anything() -> None:
    server = ScriptedServer(silent=True)
    run, done = write(server, MISSION_PATH, mission_bytes(10), config=dict(max_retries=3))
    assert isinstance(done, FtpFailed) and done.nak_error is None
    assert "no answer" in done.reason and "MAVFTP" in done.reason
    assert not done.vehicle_copy_may_have_changed
    creates = [p for p in run.sent if p.opcode == FtpOpcode.CREATE_FILE]
    assert len(creates) == 4 and len({p.seq for p in creates}) == 1
    # 1 s each (the initial timeout: the first three resends do not wait longer), then the end
    assert run.now_s == pytest.approx(4.0, abs=0.01)
    # An ordinary file is truncated by a CreateFile that may have arrived:
    _, done = write(ScriptedServer(silent=True), "/a.txt", b"x", config=dict(max_retries=0))
    assert isinstance(done, FtpFailed) and done.vehicle_copy_may_have_changed


def test_a_mission_write_that_stops_halfway_cannot_have_changed_the_mission() -> None:
    server = ScriptedServer()
    data = mission_bytes(60)
    sent_writes = []

    def drop(direction: str, payload: FtpPayload) -> bool:
        if direction == "up" and payload.opcode == FtpOpcode.WRITE_FILE:
            sent_writes.append(payload.offset)
            return payload.offset >= 239 * 5  # the vehicle hears the first five only
        return False

    _, done = write(server, MISSION_PATH, data, drop=drop, config=dict(max_retries=2))
    assert isinstance(done, FtpFailed) and "stopped answering" in done.reason
    assert not done.vehicle_copy_may_have_changed
    assert server.fd is None and MISSION_PATH not in server.files  # closed, refused


def test_a_session_the_vehicle_closed_by_its_timeout() -> None:
    server = ScriptedServer()
    data = mission_bytes(30)
    c = client()
    c.start_write(MISSION_PATH, data, 0.0)
    run = Link(c, server)
    stolen = []

    def drop(direction: str, payload: FtpPayload) -> bool:
        if direction == "up" and payload.opcode == FtpOpcode.WRITE_FILE and (
                payload.offset == 478 and not stolen):
            # another ground station's session 3 s later closes ours first
            server.handle(FtpPayload(0, 200, FtpOpcode.OPEN_FILE_RO, 3, data=b"/x"), 9, 9,
                          run.now_s + 3.5)
            stolen.append(True)
        return False

    run.drop = drop
    done = run.run()
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.FILE_NOT_FOUND
    assert "closed the session" in done.reason
    assert not done.vehicle_copy_may_have_changed  # half a file: refused when closed
    assert MISSION_PATH not in server.files


def test_another_session_holding_the_file() -> None:
    server = ScriptedServer(files={"/f": b"abc"})
    server.handle(FtpPayload(0, 200, FtpOpcode.OPEN_FILE_RO, 2, data=b"/f"), 9, 9, 0.0)
    _, done = read(server, "/f")
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.INVALID_SESSION
    assert "another MAVFTP session" in done.reason


def test_cancel_closes_the_session_and_reports_it() -> None:
    server = ScriptedServer()
    data = mission_bytes(60)
    c = client()
    c.start_write(MISSION_PATH, data, 0.0)
    run = Link(c, server)

    def drop(direction: str, payload: FtpPayload) -> bool:
        if direction == "up" and payload.opcode == FtpOpcode.WRITE_FILE and (
                payload.offset == 239 * 3):
            c.cancel(run.now_s)
        return False

    run.drop = drop
    done = run.run()
    assert isinstance(done, FtpFailed) and done.cancelled and "cancelled" in done.reason
    assert "session was closed" in done.reason
    assert not done.vehicle_copy_may_have_changed
    assert run.sent[-1].opcode == FtpOpcode.TERMINATE_SESSION
    assert server.fd is None and MISSION_PATH not in server.files
    # cancelling a CRC (no session) ends at once
    c = client()
    c.start_crc32("/f", 0.0)
    c.cancel(0.1)
    assert c.finished and isinstance(c.events()[-1], FtpFailed)


def test_one_operation_per_client_and_paths_checked() -> None:
    c = client()
    c.start_crc32("/f", 0.0)
    with pytest.raises(TransferStateError):
        c.start_read("/f", 0.0)
    for bad in ("", "x" * 240, "a\0b"):
        with pytest.raises(ValueError):
            client().start_read(bad, 0.0)
    with pytest.raises(TypeError):
        client().start_write("/f", "text", 0.0)  # type: ignore[arg-type]


def test_round_trips_are_measured_from_unambiguous_replies() -> None:
    server = ScriptedServer()
    _, done = write(server, "/f", bytes(2000), latency_s=0.05)
    assert isinstance(done, FtpComplete) and done.stats is not None
    assert done.stats.rtt_s == pytest.approx(0.1, abs=1e-6)
    assert done.stats.timeout_s == pytest.approx(0.2)  # srtt + 4·rttvar → 0.1 + small, floor 0.2


# -- against the simulated rover's own MAVFTP server, through sitl's fault model --------------


@pytest.fixture
def rover():
    """The simulated rover in memory, its storage ready (past its first second)."""
    pytest.importorskip("sitl.ftp_server")
    from memory_vehicle import TestClock, memory_vehicle
    clock = TestClock(0.0)
    vehicle = memory_vehicle()
    vehicle.update(5.0)
    clock.advance_to(5.0)
    return vehicle, clock


def drive_client(vehicle, clock, start, *, faults=None, signing_key=None, **config):
    """Run one client over the in-memory link with ``drive``; its final event and the link."""
    from memory_vehicle import LossyMemoryConnection, MemoryConnection

    from rover_nfs.link.loop import drive
    from sitl.faults import FaultConfig
    if faults is None and signing_key is None:
        connection = MemoryConnection(vehicle, clock)
    else:
        connection = LossyMemoryConnection(vehicle, clock, up=faults or FaultConfig(),
                                           signing_key=signing_key)
    c = FtpClient(FtpConfig(**config), 1, 1, *GCS)
    start(c, clock.now_s)
    events: list = []
    drive(connection, c, clock=clock, on_event=events.append)
    assert c.finished and isinstance(events[-1], (FtpComplete, FtpFailed))
    return events[-1], connection


def rover_mission(n: int) -> Mission:
    home = MissionItem.waypoint(-35.363262, 149.165237, 0.0)
    return Mission.of([home] + [MissionItem.waypoint(-35.363262 + i * 2e-5, 149.165237 + (
        i % 3) * 2e-5, 0.0, hold_s=i % 4) for i in range(1, n)], home_seq0=True)


def upload_and_read_back(vehicle, clock, mission: Mission, **link):
    from rover_nfs.mission import first_difference
    from rover_nfs.protocol import decode_mission_file
    wrote, _ = drive_client(vehicle, clock, lambda c, t: c.start_write(
        MISSION_PATH, encode_mission_file(mission), t), **link)
    back, _ = drive_client(vehicle, clock, lambda c, t: c.start_read(MISSION_PATH, t), **link)
    assert isinstance(back, FtpComplete), back
    read_back = decode_mission_file(back.data, home_seq0=True)
    return wrote, back, first_difference(mission, read_back)


def test_sitl_upload_read_back_and_crc(rover) -> None:
    vehicle, clock = rover
    mission = rover_mission(40)
    wrote, back, difference = upload_and_read_back(vehicle, clock, mission)
    assert isinstance(wrote, FtpComplete) and wrote.close_confirmed
    assert difference is None
    done, _ = drive_client(vehicle, clock, lambda c, t: c.start_crc32(MISSION_PATH, t))
    assert isinstance(done, FtpComplete) and done.crc32 == crc32_ardupilot(back.data)


@pytest.mark.parametrize("loss, seed", [(0.2, 1), (0.3, 2), (0.4, 3), (0.5, 4)])
def test_sitl_through_loss_duplication_and_reordering(rover, loss: float, seed: int) -> None:
    from sitl.faults import FaultConfig
    vehicle, clock = rover
    faults = FaultConfig(loss=loss, dup=0.1, reorder=0.2, latency_ms=20, seed=seed)
    mission = rover_mission(60 + seed)
    wrote, back, difference = upload_and_read_back(vehicle, clock, mission, faults=faults,
                                                   max_retries=20)
    assert isinstance(wrote, FtpComplete), wrote
    assert difference is None
    # 20 ms each way, 60 ms more for a packet held back
    assert back.stats is not None and 0.039 <= back.stats.rtt_s <= 0.16


def test_sitl_signed_and_lossy(rover) -> None:
    from sitl.faults import FaultConfig
    vehicle, clock = rover
    faults = FaultConfig(loss=0.2, dup=0.2, reorder=0.2, latency_ms=10, seed=9)
    mission = rover_mission(30)
    wrote, _, difference = upload_and_read_back(vehicle, clock, mission, faults=faults,
                                                signing_key=bytes(range(32)))
    assert isinstance(wrote, FtpComplete) and difference is None


def test_sitl_signed_with_another_key_is_a_vehicle_that_never_answers(rover) -> None:
    from memory_vehicle import LossyMemoryConnection

    from rover_nfs.link.loop import drive
    from sitl.faults import FaultConfig
    vehicle, clock = rover
    connection = LossyMemoryConnection(vehicle, clock, up=FaultConfig(),
                                       signing_key=bytes(range(32)))
    connection._ground.signing.secret_key = bytes(32 * [7])  # we sign with another key
    c = FtpClient(FtpConfig(max_retries=2), 1, 1, *GCS)
    c.start_write(MISSION_PATH, encode_mission_file(rover_mission(5)), clock.now_s)
    events: list = []
    drive(connection, c, clock=clock, on_event=events.append)
    assert isinstance(events[-1], FtpFailed) and "no answer" in events[-1].reason
    assert not events[-1].vehicle_copy_may_have_changed
    assert connection.signing is not None and connection.signing.rejected >= 3


def test_sitl_a_lost_close_reply(rover) -> None:
    vehicle, clock = rover
    from memory_vehicle import MemoryConnection

    from rover_nfs.link.loop import drive
    connection = MemoryConnection(vehicle, clock)
    deliver = connection._deliver
    dropped: list = []

    def lose_first_close_reply(outgoing):
        kept = []
        for item in outgoing:
            message = item.message
            if message.get_type() == "FILE_TRANSFER_PROTOCOL" and not dropped and (
                    FtpPayload.unpack(message.payload).req_opcode
                    == FtpOpcode.TERMINATE_SESSION):
                dropped.append(message)
                continue
            kept.append(item)
        deliver(kept)

    connection._deliver = lose_first_close_reply  # type: ignore[method-assign]
    mission = rover_mission(12)
    c = FtpClient(FtpConfig(), 1, 1, *GCS)
    c.start_write(MISSION_PATH, encode_mission_file(mission), clock.now_s)
    events: list = []
    drive(connection, c, clock=clock, on_event=events.append)
    assert dropped and isinstance(events[-1], FtpComplete) and events[-1].close_confirmed
    closes = [m for m in connection.sent if m.get_type() == "FILE_TRANSFER_PROTOCOL"
              and FtpPayload.unpack(m.payload).opcode == FtpOpcode.TERMINATE_SESSION]
    assert len(closes) == 2
    _, _, difference = upload_and_read_back(vehicle, clock, mission)
    assert difference is None


def test_sitl_file_not_found_and_a_refused_file(rover) -> None:
    vehicle, clock = rover
    done, _ = drive_client(vehicle, clock, lambda c, t: c.start_read("@MISSION/x.dat", t))
    assert isinstance(done, FtpFailed) and done.nak_error is NakError.FILE_NOT_FOUND
    assert not done.vehicle_copy_may_have_changed
    first = rover_mission(8)
    upload_and_read_back(vehicle, clock, first)
    bad = bytearray(encode_mission_file(rover_mission(8)))
    struct.pack_into("<H", bad, 8, 9)  # announces 9 items, holds 8: refused on close
    done, _ = drive_client(vehicle, clock, lambda c, t: c.start_write(MISSION_PATH,
                                                                      bytes(bad), t))
    # ArduPilot (and the simulated rover) ACK the close of a file they refused:
    assert isinstance(done, FtpComplete) and done.close_confirmed
    from rover_nfs.mission import first_difference
    from rover_nfs.protocol import decode_mission_file
    back, _ = drive_client(vehicle, clock, lambda c, t: c.start_read(MISSION_PATH, t))
    assert first_difference(first, decode_mission_file(back.data, home_seq0=True)) is None


def test_sitl_a_vehicle_without_ftp(rover) -> None:
    pytest.importorskip("sitl.ftp_server")
    from memory_vehicle import TestClock, memory_vehicle
    vehicle, clock = memory_vehicle(ftp=False), TestClock(0.0)
    done, _ = drive_client(vehicle, clock, lambda c, t: c.start_write(
        MISSION_PATH, encode_mission_file(rover_mission(5)), t), max_retries=3)
    assert isinstance(done, FtpFailed) and done.nak_error is None and "no answer" in done.reason
    assert not done.vehicle_copy_may_have_changed
    assert clock.now_s == pytest.approx(4.0, abs=0.3)  # 1 s each: the initial timeout


def test_sitl_cancel_mid_write_leaves_the_mission(rover) -> None:
    from memory_vehicle import MemoryConnection

    from rover_nfs.link.loop import drive
    vehicle, clock = rover
    first = rover_mission(6)
    upload_and_read_back(vehicle, clock, first)
    connection = MemoryConnection(vehicle, clock)
    c = FtpClient(FtpConfig(), 1, 1, *GCS)
    c.start_write(MISSION_PATH, encode_mission_file(rover_mission(80)), clock.now_s)
    events: list = []

    def on_event(event) -> None:
        events.append(event)
        if isinstance(event, FtpProgress) and event.done_bytes >= 239 * 3 and not c.finished:
            c.cancel(clock.now_s)

    drive(connection, c, clock=clock, on_event=on_event)
    done = events[-1]
    assert isinstance(done, FtpFailed) and done.cancelled and "session was closed" in done.reason
    assert not done.vehicle_copy_may_have_changed
    from rover_nfs.mission import first_difference
    from rover_nfs.protocol import decode_mission_file
    back, _ = drive_client(vehicle, clock, lambda c, t: c.start_read(MISSION_PATH, t))
    assert first_difference(first, decode_mission_file(back.data, home_seq0=True)) is None


def test_seq_65535_is_never_used() -> None:
    server = ScriptedServer()
    c = client()
    c._next_seq = 0xFFFD  # near the wrap (a long session)
    data = bytes(239 * 5)
    c.start_write("/f", data, 0.0)
    run = Link(c, server)
    done = run.run()
    assert isinstance(done, FtpComplete) and server.files["/f"] == data
    seqs = [p.seq for p in run.sent]
    assert 0xFFFF not in seqs and seqs[:3] == [0xFFFD, 0xFFFE, 0]
