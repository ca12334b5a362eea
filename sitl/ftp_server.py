"""The vehicle side of MAVFTP (``FILE_TRANSFER_PROTOCOL``), as ArduPilot serves it.

A sans-I/O state machine like :mod:`sitl.mission_server`: no sockets, no clock. Feed it each
``FILE_TRANSFER_PROTOCOL`` message with its :class:`Peer` and the time
(:meth:`FtpServer.handle`), call :meth:`FtpServer.update` once :meth:`FtpServer.next_deadline_s`
has passed, and send the :class:`Outgoing` messages both return. The files are somebody else's:
an :class:`FtpFileSystem` (the simulated rover's is :class:`sitl.mission_files.MissionFiles`).
Its times are the mission protocol's (the link's wall clock in the runtime, see
:mod:`sitl.server`).

Written from the MAVLink FTP specification and ArduPilot's ``GCS_MAVLINK::ftp_worker``
(``libraries/GCS_MAVLink/GCS_FTP.cpp``); the facts below were read there and, where marked
"seen", confirmed against ArduPilot Rover SITL (V4.7.0-dev) with hand-built requests:

- the payload: a 12-byte header ``<HBBBBBBI`` (seq_number, session, opcode, size, req_opcode,
  burst_complete, padding, offset) and 239 bytes of data. A reply carries the request's seq
  plus one, its session, and its opcode in ``req_opcode``; ACK 128, NAK 129 with the error in
  ``data[0]`` (``FailErrno`` adds the errno in ``data[1]``; errno ENOENT is sent as
  ``FileNotFound``, EEXIST as ``FileExists``);
- one open file for the whole vehicle, whatever the link: ArduPilot does not allocate
  sessions, it takes the client's number. A second open gets NAK ``Fail`` (seen), a request
  on another session while a file is open gets NAK ``InvalidSession`` (seen), but
  ``TerminateSession``/``ResetSessions`` of another session are simply ACKed (seen);
- repeats: a request whose seq is one less than the last reply's, from the same system,
  component and session, gets that last reply again, whatever its opcode (seen). After a
  burst the last reply's seq is past the request's by the burst's length, so the next request
  of a client counting by one is answered with the burst's last packet (seen). ArduPilot
  compares without wrapping, so seq 65535 is never a repeat;
- no session timer runs: an open file idle for ``session_timeout_s`` (``FTP_SESSION_TIMEOUT``,
  3 s since the last reply sent, any reply) is closed only when a request for another session
  arrives, or an ``OpenFileRO`` on any session. Closing a file being written commits it (a
  complete mission file written but never terminated became the vehicle's mission once another
  session opened a file after 4 s: seen); a reboot forgets it without committing;
- a queue of ``queue_length`` (5) requests between the link and the FTP worker; the rest are
  dropped without an answer (12 requests sent in one go: 5 answered, seen). Here the worker
  is busy only during a paced burst, so only then does the queue fill;
- ``BurstReadFile`` sends up to ``burst_packets`` (500) ACKs of ``size`` bytes (239 when 0)
  with consecutive seqs; ``burst_complete`` is set on a short packet (the end of the file) or
  the last one; reaching the end is then a NAK ``EOF`` at the end's offset (seen). On links
  without flow control ArduPilot pauses after each packet so that a burst takes at most a
  third of the link (``3000 * packet bytes / bytes per second`` ms):
  ``FtpServerConfig.link_bytes_per_s`` does that; ``None`` (the default, a TCP link) does not;
- ``ReadFile`` of 0 bytes, or at or past the end, is NAK ``EOF`` (seen); ``ReadFile``,
  ``WriteFile`` and ``BurstReadFile`` without an open file are NAK ``FileNotFound`` (seen),
  in the wrong mode NAK ``Fail``;
- ``TruncateFile`` and unknown opcodes are NAK ``Fail`` (seen; not ``UnknownCommand``);
  opcode 0 is ACKed (seen); ACK and NAK sent to the vehicle are eaten without a reply;
- a path must be exactly ``size`` bytes, or ``size - 1`` and NUL-terminated, else NAK
  ``InvalidDataSize``; a ``size`` over 239 is NAK ``InvalidDataSize``;
- the ACK of ``TerminateSession`` does not say whether closing succeeded: ArduPilot ignores
  the result, so a mission file it refused is ACKed like one it took (seen);
- replies go back on the request's link to its system and component
  (``target_network`` 0). Which messages reach the server is the vehicle's business
  (:mod:`sitl.vehicle`).

Not modelled: the ``@PARAM`` and ``@SYS`` files and a real file system (see
:mod:`sitl.mission_files`); the transmit-buffer wait before each reply (``send_ftp_reply``);
bytes left over past ``size`` in a reply's data (always zero here); the STATUSTEXT
"Unsupported FTP" ArduPilot sends at severity DEBUG.
"""

from __future__ import annotations

import contextlib
import errno as errno_codes
import struct
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import ClassVar, Protocol

from sitl.codec import MavMessage, mavlink
from sitl.crc import crc32
from sitl.mission_server import Outgoing, Peer

__all__ = [
    "DATA_BYTES",
    "PAYLOAD_BYTES",
    "DirEntry",
    "FileSystemError",
    "FtpFile",
    "FtpFileSystem",
    "FtpServer",
    "FtpServerConfig",
    "NakError",
    "Opcode",
]

#: Bytes of a ``FILE_TRANSFER_PROTOCOL`` payload, and of its data after the 12-byte header.
PAYLOAD_BYTES = 251
DATA_BYTES = 239
_HEADER = struct.Struct("<HBBBBBBI")

#: What ArduPilot counts as a FILE_TRANSFER_PROTOCOL packet's length when pacing a burst: the
#: message (254 bytes) plus MAVLink 2's 12 bytes of framing, less the data not asked for.
_PACKET_BYTES = 266


class Opcode(IntEnum):
    """MAVFTP opcodes (the MAVLink FTP specification)."""

    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class NakError(IntEnum):
    """The error codes of a NAK (``data[0]``)."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


class FileSystemError(Exception):
    """A file operation failed with ``errno`` (0: it failed without saying why)."""

    def __init__(self, errno: int = 0) -> None:
        super().__init__(errno)
        self.errno = errno


@dataclass(frozen=True, slots=True)
class DirEntry:
    """One entry of a directory listing."""

    name: str
    size: int | None  #: bytes of a file; ``None``: a directory


class FtpFile(Protocol):
    """An open file; every method may raise :class:`FileSystemError`."""

    def read(self, offset: int, size: int) -> bytes:
        """Up to ``size`` bytes from ``offset`` (fewer at the end, none past it)."""
        ...

    def write(self, offset: int, data: bytes) -> None:
        """Write ``data`` at ``offset``."""
        ...

    def close(self) -> None:
        """Close (a written file is committed now); raises if the commit is refused."""
        ...


class FtpFileSystem(Protocol):
    """What the server serves; every method may raise :class:`FileSystemError`."""

    def size(self, path: str) -> int:
        """The size ``OpenFileRO`` reports (``stat``)."""
        ...

    def open(self, path: str, *, write: bool) -> FtpFile:
        """Open for reading, or for writing (the file starts empty)."""
        ...

    def read_all(self, path: str) -> bytes:
        """The whole file (for ``CalcFileCRC32``)."""
        ...

    def list_dir(self, path: str) -> list[DirEntry]:
        """The entries of a directory."""
        ...

    def remove(self, path: str) -> None:
        """Remove a file or an empty directory."""
        ...

    def make_dir(self, path: str) -> None:
        """Create a directory."""
        ...

    def rename(self, old_path: str, new_path: str) -> None:
        """Rename a file."""
        ...

    def reboot(self) -> None:
        """Forget every open file (one being written is lost, not committed)."""
        ...


@dataclass(frozen=True)
class FtpServerConfig:
    """Settings of the FTP server; the defaults are ArduPilot's."""

    queue_length: int = 5
    """Requests waiting for the worker; more are dropped (``ObjectBuffer<pending_ftp>(5)``)."""
    session_timeout_s: float = 3.0
    """An open file idle this long may be closed by another session (``FTP_SESSION_TIMEOUT``)."""
    burst_packets: int = 500
    """Packets of one ``BurstReadFile`` at most (``transfer_size``)."""
    link_bytes_per_s: float | None = None
    """The link's rate when it has no flow control (a radio at 57600 baud: 5760), to pace
    bursts at a third of it; ``None``: no pause between burst packets."""


@dataclass(frozen=True, slots=True)
class _Request:
    seq: int
    session: int
    opcode: int
    size: int
    offset: int
    data: bytes  # always DATA_BYTES long
    peer: Peer

    def path(self) -> str:
        # ArduPilot forces the last data byte to NUL, then reads up to the first NUL.
        text = self.data[:DATA_BYTES - 1].split(b"\0", 1)[0]
        return text.decode("utf-8", errors="replace")


@dataclass
class _Reply:
    seq: int
    session: int
    req_opcode: int
    peer: Peer
    opcode: int = Opcode.NONE
    size: int = 0
    burst_complete: bool = False
    offset: int = 0
    data: bytearray = field(default_factory=lambda: bytearray(DATA_BYTES))

    def ack(self, data: bytes = b"") -> None:
        self.opcode = Opcode.ACK
        self.size = len(data)
        self.data[:] = bytes(DATA_BYTES)
        self.data[:len(data)] = data

    def nak(self, error: NakError, errno: int = 0) -> None:
        self.opcode = Opcode.NAK
        if error == NakError.FAIL_ERRNO and errno == errno_codes.ENOENT:
            error = NakError.FILE_NOT_FOUND
        elif error == NakError.FAIL_ERRNO and errno == errno_codes.EEXIST:
            error = NakError.FILE_EXISTS
        self.data[0] = error
        self.size = 1
        if error == NakError.FAIL_ERRNO:
            self.data[1] = errno & 0xFF
            self.size = 2

    def message(self) -> MavMessage:
        header = _HEADER.pack(self.seq, self.session, self.opcode, self.size,
                              self.req_opcode, int(self.burst_complete), 0, self.offset)
        payload = list(header + bytes(self.data))
        return mavlink.MAVLink_file_transfer_protocol_message(
            0, self.peer.sysid, self.peer.compid, payload)


@dataclass
class _Burst:
    """A ``BurstReadFile`` in progress: the worker is busy until it ends."""

    reply: _Reply
    request_offset: int
    position: int
    max_read: int
    index: int = 0
    next_s: float = 0.0


@dataclass
class _OpenFile:
    file: FtpFile
    write: bool


class FtpServer:
    """MAVFTP for one vehicle (one open file at a time); see the module docstring."""

    def __init__(self, files: FtpFileSystem, config: FtpServerConfig | None = None) -> None:
        self.config = config or FtpServerConfig()
        self.files = files
        self._queue: deque[_Request] = deque()
        self._open: _OpenFile | None = None
        # ArduPilot's static state starts at session 0; closing sets it to -1 (no session).
        self._session = 0
        self._last_reply: _Reply | None = None
        self._last_send_s: float | None = None  # None: no reply since boot, or terminated
        self._burst: _Burst | None = None
        #: Requests dropped because the queue was full.
        self.dropped = 0

    # -- state ----------------------------------------------------------------------------

    @property
    def file_open(self) -> bool:
        """True while a file is open (for reading or writing)."""
        return self._open is not None

    def reboot(self) -> None:
        """Forget everything, as a rebooted autopilot: the open file (a file being written
        is lost, not committed), the queue, the last reply and a burst in progress."""
        self._queue.clear()
        self._open = None
        self.files.reboot()
        self._session = 0
        self._last_reply = None
        self._last_send_s = None
        self._burst = None

    # -- input ----------------------------------------------------------------------------

    def handle(self, message: MavMessage, peer: Peer, now_s: float) -> list[Outgoing]:
        """Queue one ``FILE_TRANSFER_PROTOCOL`` request and work; returns what to send."""
        if message.get_type() != "FILE_TRANSFER_PROTOCOL":
            return []
        if len(self._queue) >= self.config.queue_length:
            self.dropped += 1  # ArduPilot treats it as lost rather than NAK it
            return []
        self._queue.append(_parse(message, peer))
        return self._work(now_s)

    def update(self, now_s: float) -> list[Outgoing]:
        """A paced burst's next packets, and the requests queued behind it."""
        return self._work(now_s)

    def next_deadline_s(self) -> float | None:
        """When the paced burst in progress sends its next packet (``None``: none)."""
        return self._burst.next_s if self._burst is not None else None

    # -- the worker -----------------------------------------------------------------------

    def _work(self, now_s: float) -> list[Outgoing]:
        out: list[Outgoing] = []
        while True:
            if self._burst is not None:
                if now_s < self._burst.next_s:
                    return out
                out += self._burst_step(now_s)
                continue
            if not self._queue:
                return out
            out += self._serve(self._queue.popleft(), now_s)

    def _send(self, reply: _Reply, now_s: float) -> Outgoing:
        self._last_send_s = now_s
        if reply.req_opcode == Opcode.TERMINATE_SESSION:
            self._last_send_s = None  # ArduPilot zeroes its "last send" on a terminate
        return Outgoing(reply.message(), reply.peer.link)

    def _idle(self, now_s: float, *, strictly: bool = False) -> bool:
        if self._last_send_s is None:
            return True
        idle_s = now_s - self._last_send_s
        limit_s = self.config.session_timeout_s
        return idle_s > limit_s if strictly else idle_s >= limit_s

    def _close(self) -> None:
        opened, self._open = self._open, None
        self._session = -1
        if opened is not None:
            # ArduPilot ignores what close says: the client is never told of a refused file.
            with contextlib.suppress(FileSystemError):
                opened.file.close()

    def _serve(self, request: _Request, now_s: float) -> list[Outgoing]:
        last = self._last_reply
        if last is not None and (
                (request.peer.sysid, request.peer.compid, request.session)
                == (last.peer.sysid, last.peer.compid, last.session)
                and request.seq + 1 == last.seq):
            return [self._send(last, now_s)]  # a repeat: the last reply again, as it was
        reply = _Reply((request.seq + 1) & 0xFFFF, request.session, request.opcode,
                       request.peer)
        # The reply being built is "the last reply" from now on, even if it is never sent.
        self._last_reply = reply
        if request.size > DATA_BYTES:
            reply.nak(NakError.INVALID_DATA_SIZE)
            return [self._send(reply, now_s)]
        other_session = request.session != self._session
        if other_session and request.opcode in (Opcode.TERMINATE_SESSION,
                                                Opcode.RESET_SESSIONS):
            reply.ack()  # terminating a session that is not open: nothing to do
        elif self._open is not None and other_session and not self._idle(now_s):
            reply.nak(NakError.INVALID_SESSION)
        else:
            if self._open is not None and other_session:
                self._close()  # the open file's client has gone quiet: a new one takes over
            handler = self._HANDLERS.get(request.opcode, FtpServer._unsupported)
            if handler(self, request, reply, now_s) is _NO_REPLY:
                return []
        return [self._send(reply, now_s)]

    # -- opcodes --------------------------------------------------------------------------

    def _none(self, request: _Request, reply: _Reply, now_s: float) -> object:
        reply.ack()
        return None

    def _terminate(self, request: _Request, reply: _Reply, now_s: float) -> object:
        self._close()
        reply.ack()
        return None

    def _eaten(self, request: _Request, reply: _Reply, now_s: float) -> object:
        return _NO_REPLY  # an ACK or NAK sent to the vehicle: nothing to answer

    def _unsupported(self, request: _Request, reply: _Reply, now_s: float) -> object:
        reply.nak(NakError.FAIL)
        return None

    def _open_read(self, request: _Request, reply: _Reply, now_s: float) -> object:
        if self._open is not None and self._idle(now_s, strictly=True):
            self._close()  # its client timed out waiting for the open's ACK
        if self._open is not None:
            reply.nak(NakError.FAIL)
            return None
        if not _name_fits(request):
            reply.nak(NakError.INVALID_DATA_SIZE)
            return None
        try:
            size = self.files.size(request.path())
            opened = self.files.open(request.path(), write=False)
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        self._open = _OpenFile(opened, write=False)
        self._session = request.session
        reply.ack(struct.pack("<I", size & 0xFFFFFFFF))
        return None

    def _open_write(self, request: _Request, reply: _Reply, now_s: float) -> object:
        if self._open is not None:
            reply.nak(NakError.FAIL)  # no idle check here, unlike OpenFileRO
            return None
        if not _name_fits(request):
            reply.nak(NakError.INVALID_DATA_SIZE)
            return None
        try:
            opened = self.files.open(request.path(), write=True)
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        self._open = _OpenFile(opened, write=True)
        self._session = request.session
        reply.ack()
        return None

    def _open_file(self, reply: _Reply, *, write: bool) -> _OpenFile | None:
        """The open file, if it is open the way a request needs; else NAK ``reply`` as
        ArduPilot does (nothing open: FileNotFound; open the other way: Fail)."""
        if self._open is None:
            reply.nak(NakError.FILE_NOT_FOUND)
            return None
        if self._open.write != write:
            reply.nak(NakError.FAIL)
            return None
        return self._open

    def _read(self, request: _Request, reply: _Reply, now_s: float) -> object:
        opened = self._open_file(reply, write=False)
        if opened is None:
            return None
        try:
            data = opened.file.read(request.offset, min(DATA_BYTES, request.size))
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        if not data:
            reply.nak(NakError.EOF)
            return None
        reply.ack(data)
        reply.offset = request.offset
        return None

    def _write(self, request: _Request, reply: _Reply, now_s: float) -> object:
        opened = self._open_file(reply, write=True)
        if opened is None:
            return None
        try:
            opened.file.write(request.offset, request.data[:request.size])
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        reply.ack()
        reply.offset = request.offset
        return None

    def _burst_read(self, request: _Request, reply: _Reply, now_s: float) -> object:
        if self._open_file(reply, write=False) is None:
            return None
        max_read = request.size or DATA_BYTES
        self._burst = _Burst(reply, request.offset, request.offset, max_read, next_s=now_s)
        return _NO_REPLY  # the burst sends its own packets (_burst_step)

    def _burst_step(self, now_s: float) -> list[Outgoing]:
        burst = self._burst
        assert burst is not None and self._open is not None
        reply = burst.reply
        try:
            data = self._open.file.read(burst.position, min(DATA_BYTES, burst.max_read))
        except FileSystemError as error:
            self._burst = None
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return [self._send(reply, now_s)]
        if not data:
            self._burst = None
            reply.data[:] = bytes(DATA_BYTES)
            reply.nak(NakError.EOF)  # at the offset of the end (the short packet moved it)
            return [self._send(reply, now_s)]
        last = burst.index == self.config.burst_packets - 1
        reply.ack(data)
        reply.offset = burst.request_offset + burst.index * burst.max_read
        reply.burst_complete = len(data) < burst.max_read or last
        out = [self._send(reply, now_s)]
        burst.position += len(data)
        if len(data) < burst.max_read:
            reply.offset += len(data)
        reply.seq = (reply.seq + 1) & 0xFFFF  # the next packet's; what a repeat is compared with
        burst.index += 1
        burst.next_s = now_s + self._burst_pause_s(burst.max_read)
        if last:
            self._burst = None  # the whole burst sent; the next request starts a new one
        return out

    def _burst_pause_s(self, max_read: int) -> float:
        rate = self.config.link_bytes_per_s
        if rate is None or rate <= 0:
            return 0.0
        packet_bytes = _PACKET_BYTES - (DATA_BYTES - max_read)
        return int(3000 * packet_bytes / rate) / 1000.0  # whole milliseconds, as ArduPilot

    def _crc(self, request: _Request, reply: _Reply, now_s: float) -> object:
        if not _name_fits(request):
            reply.nak(NakError.INVALID_DATA_SIZE)
            return None
        try:
            data = self.files.read_all(request.path())
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        reply.ack(struct.pack("<I", crc32(data)))
        return None

    def _list(self, request: _Request, reply: _Reply, now_s: float) -> object:
        reply.offset = request.offset
        if not _name_fits(request):
            reply.nak(NakError.INVALID_DATA_SIZE)
            return None
        path = request.path()
        if len(path) > 1 and path.endswith("/"):
            path = path[:-1]
        try:
            entries = self.files.list_dir(path)
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        packed = bytearray()
        for entry in entries[request.offset:]:  # the offset counts entries, not bytes
            text = (f"D{entry.name}" if entry.size is None
                    else f"F{entry.name}\t{entry.size}").encode("utf-8") + b"\0"
            if len(packed) + len(text) > DATA_BYTES:
                break
            packed += text
        if not packed:
            reply.nak(NakError.EOF)
            return None
        reply.ack(bytes(packed))
        return None

    def _path_op(self, request: _Request, reply: _Reply, now_s: float) -> object:
        if not _name_fits(request):
            reply.nak(NakError.INVALID_DATA_SIZE)
            return None
        try:
            if request.opcode == Opcode.CREATE_DIRECTORY:
                self.files.make_dir(request.path())
            else:
                self.files.remove(request.path())
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        reply.ack()
        return None

    def _rename(self, request: _Request, reply: _Reply, now_s: float) -> object:
        first, _, rest = request.data[:request.size].partition(b"\0")
        second = rest.split(b"\0", 1)[0]
        if not first or not second or len(first) + len(second) + 1 not in (
                request.size, request.size - 1):
            reply.nak(NakError.INVALID_DATA_SIZE)
            return None
        try:
            self.files.rename(first.decode("utf-8", errors="replace"),
                              second.decode("utf-8", errors="replace"))
        except FileSystemError as error:
            reply.nak(NakError.FAIL_ERRNO, error.errno)
            return None
        reply.ack()
        return None

    _HANDLERS: ClassVar[dict[int, Callable[[FtpServer, _Request, _Reply, float], object]]] = {
        Opcode.NONE: _none,
        Opcode.TERMINATE_SESSION: _terminate,
        Opcode.RESET_SESSIONS: _terminate,
        Opcode.LIST_DIRECTORY: _list,
        Opcode.OPEN_FILE_RO: _open_read,
        Opcode.READ_FILE: _read,
        Opcode.CREATE_FILE: _open_write,
        Opcode.OPEN_FILE_WO: _open_write,
        Opcode.WRITE_FILE: _write,
        Opcode.REMOVE_FILE: _path_op,
        Opcode.REMOVE_DIRECTORY: _path_op,
        Opcode.CREATE_DIRECTORY: _path_op,
        Opcode.RENAME: _rename,
        Opcode.CALC_FILE_CRC32: _crc,
        Opcode.BURST_READ_FILE: _burst_read,
        Opcode.ACK: _eaten,
        Opcode.NAK: _eaten,
    }


#: Returned by an opcode handler that sends nothing itself (eaten, or a burst).
_NO_REPLY = object()


def _parse(message: MavMessage, peer: Peer) -> _Request:
    payload = bytes(message.payload)[:PAYLOAD_BYTES].ljust(PAYLOAD_BYTES, b"\0")
    seq, session, opcode, size, _req, _burst, _pad, offset = _HEADER.unpack_from(payload)
    return _Request(seq, session, opcode, size, offset, payload[_HEADER.size:], peer)


def _name_fits(request: _Request) -> bool:
    """A path of exactly ``size`` bytes, or ``size - 1`` and NUL-terminated (ArduPilot's
    ``ftp_check_name_len``)."""
    if request.size == 0:
        return False
    name_bytes = len(request.data.split(b"\0", 1)[0])
    if name_bytes == request.size:
        return True
    return request.size - name_bytes == 1 and request.data[DATA_BYTES - 1] == 0
