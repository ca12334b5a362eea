"""The ground side's MAVFTP client as a sans-I/O machine: write a file, read it, or ask for
its CRC-32, for the link's one loop (:func:`rover_nfs.link.loop.drive`).

No clock, no socket: every time comes in as ``now_s``, every message goes out through
``messages_to_send()``, and what happened comes back from ``events()`` as
:class:`~rover_nfs.protocol.ftp_events.FtpProgress`, then one
:class:`~rover_nfs.protocol.ftp_events.FtpComplete` or
:class:`~rover_nfs.protocol.ftp_events.FtpFailed`. One client does one operation::

    client = FtpClient(FtpConfig(), 1, 1)  # vehicle 1/1; our ids by default
    client.start_write("@MISSION/mission.dat", encode_mission_file(mission), clock())
    drive(connection, client, clock=clock, on_event=...)

Transitions (reply received → action; a reply is ours when it comes from the vehicle, is
addressed to us, carries our session and answers a request of ours that is still pending:
its ``seq`` is the request's + 1, or within a burst's range):

=========  ==========================  ======================================================
phase      reply / timer               action
=========  ==========================  ======================================================
open       ACK CreateFile              adopt its session; send WriteFile × window → data
open       ACK OpenFileRO              adopt its session; send BurstReadFile at 0 → data
open       ACK CalcFileCRC32           complete with the CRC (no session is opened)
open       NAK                         fail, the NAK named (nothing changed)
data       ACK WriteFile               chunk done; send the next; all done → close
data       ACK burst packet            keep its bytes; short packet: end of file known
data       burst_complete / NAK EOF    burst over → ReadFile each gap; end unknown → new
           / silence after packets     burst where the data ends
data       ACK ReadFile                keep its bytes; short read: end of file known
data       NAK EOF to a ReadFile       the file ends at its offset
data       every byte to the end       send TerminateSession → close
data       other NAK                   fail (FileNotFound: the vehicle closed our session)
close      ACK TerminateSession        complete, close confirmed
close      NAK InvalidSession          complete, close not confirmed (the session had gone)
close      other NAK                   write: fail (the file may be committed); read: complete
any        timeout                     resend the same request (same seq); after
                                       ``max_retries`` without any reply: fail (close:
                                       complete, close not confirmed)
any        cancel()                    send TerminateSession if a session may be open, wait
                                       for its reply (or the retries) → failed, cancelled
=========  ==========================  ======================================================

Facts from ArduPilot's ``libraries/GCS_MAVLink/GCS_FTP.cpp`` (``ftp_worker``) this relies on:

- A reply carries the request's ``seq + 1``; the session is the client's number, echoed.
  ArduPilot keeps its *last* reply only: a request with the same sysid, compid, session and
  ``seq`` as the one it answered last gets that reply again (so a lost reply to the last
  request is recovered by resending it); any other repeated request is executed again
  (harmless for WriteFile and ReadFile, which seek to their offset).
- A burst answers with ``seq + 1``, ``seq + 2``, ... (up to 500 packets), the last data
  packet short or flagged ``burst_complete``, then a NAK EOF. After a burst this client
  jumps its next ``seq`` past the burst's range: otherwise a request whose ``seq + 1`` equals
  the burst's last reply would get that reply again instead of being executed.
- Requests wait in a queue of 5 shared by every link (``ARDUPILOT_REQUEST_QUEUE``); what
  does not fit is dropped without a NAK. Hence the window (4 by default).
- TerminateSession of a session that is not the open one is ACKed ("just ack"), so a
  repeated TerminateSession is ACKed whether or not the first one arrived; ArduPilot never
  NAKs it (and ignores what closing the file returned). NAK InvalidSession answers other
  requests while another session holds a file open and was active in the last 3 s; after
  3 s of silence the next request of another session closes the old file first (and closing
  a written ``@MISSION`` file commits it when whole). A request in a session whose file was
  closed that way is answered NAK FileNotFound.
- CreateFile and OpenFileRO are refused with NAK Fail while any file is open in the same
  session; ENOENT and EEXIST come as FileNotFound and FileExists, other errnos as FailErrno
  with the errno in ``data[1]``.
- ArduPilot compares ``request.seq + 1`` with the last reply's seq without wrapping, so a
  resend of seq 65535 would be executed again: this client never uses that seq.

Seen with this client on ArduPilot Rover SITL (V4.7.0-dev) over TCP: a 40-item
``mission.dat`` (1530 bytes) written with 9 requests in 0.08 s and read back in 0.1 s
(OpenFileRO, one burst of 7 packets, TerminateSession; round trips about 20 ms); the
OpenFileRO ACK gives 1048576 bytes; the burst's short last packet has ``burst_complete`` 1 and
the NAK EOF after it (offset = the end) arrives after our TerminateSession, and is ignored;
a TerminateSession resent after its ACK was dropped got the same ACK (same seq); a file whose
header announced one item more than it held was ACKed on close and left the mission as it
was; ``CalcFileCRC32`` equals :func:`~rover_nfs.protocol.ftp_wire.crc32_ardupilot` of the
bytes read back; a missing ``@MISSION`` name is NAK FileNotFound (open and CRC alike).
Dropping 30 % of FTP packets each way, 60-item uploads took 0.7–3.7 s and their read-backs
0.7–3.4 s, each read-back equal to what was sent.
"""

from __future__ import annotations

import errno as errno_codes
import itertools
from dataclasses import dataclass
from enum import Enum

from rover_nfs.protocol.codec import Message
from rover_nfs.protocol.errors import TransferStateError
from rover_nfs.protocol.ftp_config import FtpConfig
from rover_nfs.protocol.ftp_events import (
    FtpComplete,
    FtpEvent,
    FtpFailed,
    FtpOperation,
    FtpProgress,
    FtpStats,
)
from rover_nfs.protocol.ftp_timing import RoundTrip
from rover_nfs.protocol.ftp_wire import (
    MAX_DATA_BYTES,
    FtpPayload,
    NakError,
    Opcode,
    ftp_message,
)
from rover_nfs.protocol.identity import (
    DEFAULT_SOURCE_COMPONENT,
    DEFAULT_SOURCE_SYSTEM,
    addressed_to,
)
from rover_nfs.protocol.mission_file import (
    HEADER_BYTES,
    ITEM_BYTES,
    MISSION_FILE_MAGIC,
    expected_file_size,
)

__all__ = ["FtpClient"]

#: ArduPilot sends at most this many packets for one BurstReadFile (``transfer_size``).
BURST_MAX_PACKETS = 500
#: Paths served by ``AP_Filesystem_Mission``: parsed and committed only when closed whole.
MISSION_PREFIX = "@MISSION/"
#: Our ids unless told otherwise (see :mod:`rover_nfs.protocol.identity`).
DEFAULT_OWN_SYSTEM = DEFAULT_SOURCE_SYSTEM
DEFAULT_OWN_COMPONENT = DEFAULT_SOURCE_COMPONENT
_MISSION_MAGIC = MISSION_FILE_MAGIC.to_bytes(2, "little")

# Each client of this process asks for a session number of its own (1..254).
_session_numbers = itertools.count()


def _new_session() -> int:
    return next(_session_numbers) % 254 + 1


class _Phase(Enum):
    IDLE = "idle"
    OPEN = "open"
    DATA = "data"
    CLOSE = "close"
    CANCEL = "cancel"
    DONE = "done"


@dataclass
class _Request:
    """A request in flight: resent as the same message (same seq) until answered."""

    seq: int
    opcode: Opcode
    message: Message
    offset: int
    size: int
    sent_s: float
    deadline_s: float
    transmissions: int = 1
    retries: int = 0
    replies: int = 0  # burst packets received


class FtpClient:
    """A MAVFTP client for one vehicle and one operation (see the module docstring).

    ``target_system``/``target_component`` are the vehicle's ids (component 0: any component
    of that system); ``source_system``/``source_component`` are ours, used to ignore replies
    addressed to another ground station. ``round_trip``: the round-trip estimate to start
    from and to update (one per link, shared by its clients); ``None``: a fresh one.
    """

    def __init__(
        self,
        config: FtpConfig | None = None,
        target_system: int = 1,
        target_component: int = 1,
        source_system: int = DEFAULT_OWN_SYSTEM,
        source_component: int = DEFAULT_OWN_COMPONENT,
        round_trip: RoundTrip | None = None,
    ) -> None:
        for name, value in (("target_system", target_system),
                            ("target_component", target_component),
                            ("source_system", source_system),
                            ("source_component", source_component)):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 255:
                raise ValueError(f"{name} must be an id in 0..255, got {value!r}")
        if target_system == 0:
            raise ValueError("target_system must be the vehicle's id, not 0 (broadcast)")
        self.config = config if config is not None else FtpConfig()
        self.target_system = target_system
        self.target_component = target_component
        self.source_system = source_system
        self.source_component = source_component
        self._session = self.config.session if self.config.session is not None \
            else _new_session()
        # Start the seq where an earlier client with the same session is unlikely to have
        # stopped (ArduPilot would answer a match with its cached reply).
        self._next_seq = (self._session << 8) & 0xFFFF
        # Shared by the clients of one link, so that what one operation measured the next
        # starts from (its first request would otherwise wait ``initial_timeout_s``).
        self._rtt = round_trip if round_trip is not None else RoundTrip(self.config)
        self._phase = _Phase.IDLE
        self._operation: FtpOperation | None = None
        self._path = ""
        self._path_bytes = b""
        self._outbox: list[Message] = []
        self._events: list[FtpEvent] = []
        self._pending: dict[int, _Request] = {}
        self._messages_sent = 0
        self._retries = 0
        self._ignored = 0
        self._any_reply = False
        self._open_sent = False
        self._open_refused = False
        # write
        self._data = b""
        self._chunks: list[tuple[int, int]] = []  # (offset, length)
        self._next_chunk = 0
        self._chunks_sent: set[int] = set()
        self._acked: set[int] = set()
        self._acked_bytes = 0
        # read
        self._pieces: dict[int, bytes] = {}
        self._eof: int | None = None
        self._size_hint: int | None = None
        self._burst: _Request | None = None
        self._bursts: list[tuple[int, int]] = []  # (seq, start offset) of every burst sent
        self._read_done_bytes = -1
        self._cancelled = False

    # -- state -------------------------------------------------------------------------------

    @property
    def finished(self) -> bool:
        return self._phase is _Phase.DONE

    @property
    def operation(self) -> FtpOperation | None:
        return self._operation

    @property
    def session(self) -> int:
        """The session number in use (the vehicle's, once it has answered an open)."""
        return self._session

    @property
    def retries(self) -> int:
        """Requests sent again after a timeout, so far."""
        return self._retries

    @property
    def messages_sent(self) -> int:
        """Messages sent so far, resends included."""
        return self._messages_sent

    @property
    def rtt_s(self) -> float | None:
        """The smoothed round trip measured so far (``None``: none yet)."""
        return self._rtt.srtt_s

    @property
    def stats(self) -> FtpStats:
        """Counts so far (a snapshot)."""
        return FtpStats(self._messages_sent, self._retries, self._ignored, self._rtt.srtt_s,
                        self._rtt.samples, self._rtt.timeout_s())

    def messages_to_send(self) -> list[Message]:
        """The messages to send now, in order; clears the queue."""
        out, self._outbox[:] = list(self._outbox), []
        return out

    def events(self) -> list[FtpEvent]:
        """What happened since the last call, in order; clears the queue."""
        out, self._events[:] = list(self._events), []
        return out

    def next_deadline_s(self) -> float | None:
        """When :meth:`handle_timer` must next be called (``None``: nothing pending)."""
        if self._phase in (_Phase.IDLE, _Phase.DONE) or not self._pending:
            return None
        return min(request.deadline_s for request in self._pending.values())

    # -- starting ----------------------------------------------------------------------------

    def start_write(self, path: str, data: bytes, now_s: float) -> None:
        """Create (truncate) ``path`` and write ``data`` to it, then end the session."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f"data must be bytes, got {type(data).__name__}")
        self._begin(FtpOperation.WRITE, path)
        self._data = bytes(data)
        if len(self._data) > 0xFFFFFFFF:
            raise ValueError("MAVFTP offsets are 32-bit: the file is too long")
        step = self.config.chunk_bytes
        self._chunks = [(offset, min(step, len(self._data) - offset))
                        for offset in range(0, len(self._data), step)]
        self._open_sent = True
        self._send(Opcode.CREATE_FILE, now_s, data=self._path_bytes)

    def start_read(self, path: str, now_s: float) -> None:
        """Read the whole of ``path`` (OpenFileRO, bursts, gaps re-read), then end the session."""
        self._begin(FtpOperation.READ, path)
        self._open_sent = True
        self._send(Opcode.OPEN_FILE_RO, now_s, data=self._path_bytes)

    def start_crc32(self, path: str, now_s: float) -> None:
        """Ask the vehicle for the CRC-32 of ``path`` (ArduPilot's, see ``crc32_ardupilot``)."""
        self._begin(FtpOperation.CRC32, path)
        self._send(Opcode.CALC_FILE_CRC32, now_s, data=self._path_bytes)

    def _begin(self, operation: FtpOperation, path: str) -> None:
        if self._phase is not _Phase.IDLE:
            raise TransferStateError("this MAVFTP client has been started already: use a "
                                     "new one for each operation")
        if not isinstance(path, str) or not path:
            raise ValueError(f"path must be a non-empty string, got {path!r}")
        encoded = path.encode("utf-8")
        if len(encoded) > MAX_DATA_BYTES or b"\0" in encoded:
            raise ValueError(f"a MAVFTP path is at most {MAX_DATA_BYTES} bytes of UTF-8 "
                             f"without NUL, got {path!r}")
        self._operation, self._path, self._path_bytes = operation, path, encoded
        self._phase = _Phase.OPEN

    # -- feeding -----------------------------------------------------------------------------

    def receive(self, message: Message, now_s: float) -> None:
        """Handle one message from the link (anything not a reply of ours is ignored)."""
        if self._phase in (_Phase.IDLE, _Phase.DONE):
            return
        if message.get_type() != "FILE_TRANSFER_PROTOCOL" or not self._from_vehicle(message):
            return
        try:
            reply = FtpPayload.unpack(message.payload)
        except (TypeError, ValueError):
            self._ignored += 1
            return
        if reply.opcode not in (Opcode.ACK, Opcode.NAK):
            self._ignored += 1
            return
        if reply.req_opcode == Opcode.BURST_READ_FILE:
            self._on_burst_reply(reply, now_s)
            return
        request = self._pending.get((reply.seq - 1) & 0xFFFF)
        opens = (Opcode.CREATE_FILE, Opcode.OPEN_FILE_RO, Opcode.CALC_FILE_CRC32)
        if request is None or request.opcode != reply.req_opcode or (
                request.opcode not in opens and reply.session != self._session):
            self._ignored += 1  # a duplicate, a late reply, another session's
            return
        del self._pending[request.seq]
        self._answered(request, now_s)
        if self._phase is _Phase.CANCEL:
            self._finish_cancelled(confirmed=True)
        elif request.opcode in opens:
            self._on_open_reply(request, reply, now_s)
        elif request.opcode == Opcode.WRITE_FILE:
            self._on_write_reply(request, reply, now_s)
        elif request.opcode == Opcode.READ_FILE:
            self._on_read_reply(request, reply, now_s)
        elif request.opcode == Opcode.TERMINATE_SESSION:
            self._on_close_reply(reply)

    def handle_timer(self, now_s: float) -> None:
        """Resend what has waited too long, end a burst gone silent, or give up."""
        if self._phase in (_Phase.IDLE, _Phase.DONE):
            return
        burst_ended = False
        for request in sorted(self._pending.values(), key=lambda r: r.deadline_s):
            if self.finished:
                return
            if request.deadline_s > now_s or request.seq not in self._pending:
                continue
            if request is self._burst and request.replies > 0:
                # Silence after some packets: the rest of the burst was lost (or it ended
                # with a lost last packet); what is missing is asked for again.
                del self._pending[request.seq]
                self._burst = None
                burst_ended = True
                continue
            request.retries += 1
            if request.retries > self.config.max_retries:
                self._give_up(request, now_s)
                return
            self._retries += 1
            self._transmit(request, now_s)
        if burst_ended and self._phase is _Phase.DATA:
            self._read_next(now_s)

    def cancel(self, now_s: float) -> None:
        """Stop: end the session if one may be open (TerminateSession, waiting for its reply
        or the retries), then finish with :class:`FtpFailed` (``cancelled``)."""
        if self._phase in (_Phase.IDLE, _Phase.DONE, _Phase.CANCEL):
            return
        self._cancelled = True
        if not self._open_sent:
            self._finish_cancelled(confirmed=True)
            return
        if self._phase is _Phase.CLOSE:
            self._phase = _Phase.CANCEL  # the close is on its way: wait for its reply
            return
        self._pending.clear()
        self._burst = None
        self._phase = _Phase.CANCEL
        self._send(Opcode.TERMINATE_SESSION, now_s)

    # -- replies -----------------------------------------------------------------------------

    def _on_open_reply(self, request: _Request, reply: FtpPayload, now_s: float) -> None:
        if reply.opcode == Opcode.NAK:
            self._open_refused = True
            self._fail_nak(request, reply, close=False)
            return
        if request.opcode == Opcode.CALC_FILE_CRC32:
            if len(reply.data) < 4:
                self._fail(f"the vehicle's CRC-32 reply for {self._path!r} carries "
                           f"{len(reply.data)} bytes, not 4")
                return
            self._complete(crc32=int.from_bytes(reply.data[:4], "little"))
            return
        self._session = reply.session
        self._phase = _Phase.DATA
        if request.opcode == Opcode.CREATE_FILE:
            self._fill_writes(now_s)
        else:
            if len(reply.data) >= 4 and not self._path.startswith(MISSION_PREFIX):
                # ArduPilot's @MISSION files report a fixed 1 MiB: not their size.
                self._size_hint = int.from_bytes(reply.data[:4], "little")
            self._start_burst(0, now_s)

    def _on_write_reply(self, request: _Request, reply: FtpPayload, now_s: float) -> None:
        if reply.opcode == Opcode.NAK:
            self._fail_nak(request, reply, close=True)
            return
        if request.offset not in self._acked:
            self._acked.add(request.offset)
            self._acked_bytes += request.size
            self._events.append(FtpProgress(FtpOperation.WRITE, self._acked_bytes,
                                            len(self._data)))
        self._fill_writes(now_s)

    def _on_read_reply(self, request: _Request, reply: FtpPayload, now_s: float) -> None:
        if reply.opcode == Opcode.NAK:
            if reply.nak_error is NakError.EOF:
                self._end_at(request.offset)
            else:
                self._fail_nak(request, reply, close=True)
                return
        else:
            self._keep(request.offset, reply.data)
            if len(reply.data) < request.size:
                self._end_at(request.offset + len(reply.data))
        self._read_next(now_s)

    def _on_burst_reply(self, reply: FtpPayload, now_s: float) -> None:
        found = None
        for seq, start in self._bursts:
            place = (reply.seq - seq) & 0xFFFF
            if 1 <= place <= BURST_MAX_PACKETS:
                found = seq, start, place
        if found is None or reply.session != self._session or self._phase is not _Phase.DATA:
            self._ignored += 1
            return
        seq, start, place = found
        current = self._burst if self._burst is not None and self._burst.seq == seq else None
        if reply.opcode == Opcode.NAK:
            if reply.nak_error is NakError.EOF:
                if place == 1:
                    self._end_at(start)  # nothing at all from where the burst began
            elif current is not None:
                self._fail_nak(current, reply, close=True)
                return
            else:
                self._ignored += 1
                return
        else:
            self._keep(reply.offset, reply.data)
            if len(reply.data) < self.config.burst_bytes:
                self._end_at(reply.offset + len(reply.data))
        if current is not None:
            if current.replies == 0:
                self._answered(current, now_s)
            current.replies += 1
            self._made_progress()
            current.deadline_s = now_s + self._rtt.timeout_s()
            if reply.burst_complete or reply.opcode == Opcode.NAK:
                del self._pending[current.seq]
                self._burst = None
        self._read_next(now_s)

    def _on_close_reply(self, reply: FtpPayload) -> None:
        if reply.opcode == Opcode.ACK:
            self._complete(close_confirmed=True)
        elif reply.nak_error is NakError.INVALID_SESSION or self._operation is FtpOperation.READ:
            # Our session was gone already: closed by an earlier copy of this request, or by
            # the vehicle's timeout. A read has its data whatever the close says.
            self._complete(close_confirmed=False)
        else:
            error = reply.nak_error
            self._fail(f"the vehicle refused to close {self._path!r} after it was written: "
                       f"{self._nak_words(reply)}; it may have refused the file (ArduPilot "
                       "checks and commits a @MISSION file when it is closed)",
                       nak=error, errno=reply.nak_errno)

    # -- writing -----------------------------------------------------------------------------

    def _fill_writes(self, now_s: float) -> None:
        in_flight = sum(1 for r in self._pending.values() if r.opcode == Opcode.WRITE_FILE)
        while in_flight < self.config.window and self._next_chunk < len(self._chunks):
            index = self._next_chunk
            offset, length = self._chunks[index]
            self._next_chunk += 1
            self._chunks_sent.add(index)
            self._send(Opcode.WRITE_FILE, now_s, offset=offset,
                       data=self._data[offset:offset + length])
            in_flight += 1
        if len(self._acked) == len(self._chunks):
            self._close(now_s)

    # -- reading -----------------------------------------------------------------------------

    def _start_burst(self, offset: int, now_s: float) -> None:
        request = self._send(Opcode.BURST_READ_FILE, now_s, offset=offset,
                             size=self.config.burst_bytes, seq_span=1 + BURST_MAX_PACKETS)
        self._burst = request
        self._bursts.append((request.seq, offset))

    def _keep(self, offset: int, data: bytes) -> None:
        if data and len(self._pieces.get(offset, b"")) < len(data):
            self._pieces[offset] = data

    def _end_at(self, offset: int) -> None:
        self._eof = offset if self._eof is None else min(self._eof, offset)

    def _covered(self) -> list[tuple[int, int]]:
        """The byte ranges received, merged, and cut at the end of the file when known."""
        merged: list[tuple[int, int]] = []
        for offset in sorted(self._pieces):
            end = offset + len(self._pieces[offset])
            if self._eof is not None:
                offset, end = min(offset, self._eof), min(end, self._eof)
            if end <= offset:
                continue
            if merged and offset <= merged[-1][1]:
                merged[-1] = (merged[-1][0], max(merged[-1][1], end))
            else:
                merged.append((offset, end))
        return merged

    def _read_next(self, now_s: float) -> None:
        if self._phase is not _Phase.DATA:
            return
        covered = self._covered()
        done = sum(end - start for start, end in covered)
        if done != self._read_done_bytes:
            self._read_done_bytes = done
            self._events.append(FtpProgress(FtpOperation.READ, done, self._total_read()))
        if self._burst is not None:
            return  # requests would wait behind it in the vehicle's queue, and time out
        limit = self._eof if self._eof is not None else (covered[-1][1] if covered else 0)
        gaps, position = [], 0
        for start, end in covered:
            if start > position:
                gaps.append((position, min(start, limit)))
            position = max(position, end)
        if position < limit:
            gaps.append((position, limit))
        if self._eof is not None and not gaps:
            self._close(now_s)  # reads still pending asked past the end: their replies go
            return
        asked = {r.offset for r in self._pending.values() if r.opcode == Opcode.READ_FILE}
        in_flight = len(asked)
        step = self.config.chunk_bytes
        for start, end in gaps:
            for offset in range(start, end, step):
                if in_flight >= self.config.window:
                    return
                if offset not in asked:
                    self._send(Opcode.READ_FILE, now_s, offset=offset,
                               size=min(step, end - offset))
                    in_flight += 1
        if self._eof is None and not self._pending:
            # Everything up to the last byte received is here, and no end seen yet.
            self._start_burst(limit, now_s)

    def _total_read(self) -> int | None:
        if self._eof is not None:
            return self._eof
        if self._path.startswith(MISSION_PREFIX) and 0 in self._pieces:
            return expected_file_size(self._pieces[0])
        return self._size_hint

    def _assembled(self) -> bytes:
        size = self._eof if self._eof is not None else 0
        out = bytearray(size)
        for offset in sorted(self._pieces):
            piece = self._pieces[offset][: max(0, size - offset)]
            out[offset:offset + len(piece)] = piece
        return bytes(out)

    # -- requests ----------------------------------------------------------------------------

    def _send(self, opcode: Opcode, now_s: float, *, offset: int = 0, data: bytes = b"",
              size: int | None = None, seq_span: int = 1) -> _Request:
        if self._next_seq == 0xFFFF:
            # ArduPilot compares ``request.seq + 1 == last reply's seq`` without wrapping:
            # a resend of seq 65535 would be executed again, not answered from its cache.
            self._next_seq = 0
        seq = self._next_seq
        self._next_seq = (seq + seq_span) & 0xFFFF
        size = len(data) if size is None else size
        payload = FtpPayload(seq, self._session, opcode, size, 0, False, offset, data)
        message = ftp_message(payload, self.target_system, self.target_component)
        request = _Request(seq, opcode, message, offset, size, now_s,
                           now_s + self._rtt.timeout_s())
        self._pending[seq] = request
        self._outbox.append(message)
        self._messages_sent += 1
        return request

    def _transmit(self, request: _Request, now_s: float) -> None:
        self._outbox.append(request.message)
        self._messages_sent += 1
        request.transmissions += 1
        request.sent_s = now_s
        request.deadline_s = now_s + self._rtt.timeout_s(request.retries)

    def _answered(self, request: _Request, now_s: float) -> None:
        self._any_reply = True
        if request.transmissions == 1:  # Karn: a resent request's reply is ambiguous
            self._rtt.sample(now_s - request.sent_s)
        self._made_progress()

    def _made_progress(self) -> None:
        for request in self._pending.values():
            request.retries = 0

    def _close(self, now_s: float) -> None:
        self._phase = _Phase.CLOSE
        self._pending.clear()
        self._send(Opcode.TERMINATE_SESSION, now_s)

    def _give_up(self, request: _Request, now_s: float) -> None:
        tries = self.config.max_retries + 1
        if self._phase is _Phase.CANCEL:
            self._finish_cancelled(confirmed=False)
        elif self._phase is _Phase.CLOSE:
            self._complete(close_confirmed=False)
        elif not self._any_reply:
            self._fail(f"no answer from the vehicle to {request.opcode.spec_name} "
                       f"{self._path!r} in {tries} tries: does it serve MAVFTP "
                       "(MAV_PROTOCOL_CAPABILITY_FTP), and is the link up?", close=True,
                       now_s=now_s)
        else:
            where = f" at offset {request.offset}" if request.opcode in (
                Opcode.WRITE_FILE, Opcode.READ_FILE, Opcode.BURST_READ_FILE) else ""
            self._fail(f"the vehicle stopped answering: {request.opcode.spec_name}{where} of "
                       f"{self._path!r} unanswered in {tries} tries", close=True, now_s=now_s)

    # -- ending ------------------------------------------------------------------------------

    def _complete(self, *, crc32: int | None = None, close_confirmed: bool = True) -> None:
        operation = self._operation
        assert operation is not None
        data = self._assembled() if operation is FtpOperation.READ else None
        self._end(FtpComplete(operation, self._path, data, crc32, close_confirmed, self.stats))

    def _fail(self, reason: str, *, nak: NakError | None = None, errno: int | None = None,
              close: bool = False, now_s: float = 0.0) -> None:
        operation = self._operation
        assert operation is not None
        if close and self._open_sent and not self._open_refused:
            # Free the vehicle's session at once (one try: we are giving up). For an
            # unfinished @MISSION upload this makes ArduPilot refuse the file, not commit it.
            self._pending.clear()
            self._send(Opcode.TERMINATE_SESSION, now_s)
        self._end(FtpFailed(operation, self._path, reason, nak, errno,
                            self._copy_may_have_changed(), False, self.stats,
                            vehicle_answered=self._any_reply))

    def _fail_nak(self, request: _Request, reply: FtpPayload, *, close: bool) -> None:
        error = reply.nak_error
        what = request.opcode.spec_name
        if request.opcode in (Opcode.WRITE_FILE, Opcode.READ_FILE, Opcode.BURST_READ_FILE):
            what += f" at offset {request.offset}"
        reason = f"the vehicle refused {what} of {self._path!r}: {self._nak_words(reply)}"
        hint = _hint(request.opcode, error)
        self._fail(reason + (f" ({hint})" if hint else ""), nak=error, errno=reply.nak_errno,
                   close=close, now_s=request.sent_s)

    def _finish_cancelled(self, *, confirmed: bool) -> None:
        operation = self._operation
        assert operation is not None
        closed = "" if not self._open_sent else (
            "; the session was closed" if confirmed
            else "; the vehicle did not confirm the end of the session")
        self._end(FtpFailed(operation, self._path, f"{operation.value} of {self._path!r} "
                            f"cancelled{closed}", None, None, self._copy_may_have_changed(),
                            True, self.stats))

    def _end(self, event: FtpComplete | FtpFailed) -> None:
        self._events.append(event)
        self._pending.clear()
        self._burst = None
        self._phase = _Phase.DONE

    def _copy_may_have_changed(self) -> bool:
        if self._operation is not FtpOperation.WRITE or not self._open_sent or (
                self._open_refused):
            return False
        if not self._path.startswith(MISSION_PREFIX):
            return True  # CreateFile truncates at once (O_TRUNC) if it arrived at all
        return self._mission_file_may_be_whole()

    def _mission_file_may_be_whole(self) -> bool:
        """Could ArduPilot take what it may have received as a whole mission file?

        ``finish_upload`` refuses, changing nothing, a file whose magic is not there or in
        which some 38-byte item is all zeros (never written: the buffer was pre-sized from
        the header). So unless the header's chunk and some byte of every item left us at
        least once, the vehicle's mission cannot have changed.
        """
        data, step = self._data, self.config.chunk_bytes
        if data[:2] != _MISSION_MAGIC or 0 not in self._chunks_sent:
            return False
        count = expected_file_size(data)
        if count is None:
            return False
        items = (count - HEADER_BYTES) // ITEM_BYTES
        for index in range(items):
            start = HEADER_BYTES + index * ITEM_BYTES
            end = min(start + ITEM_BYTES, len(data))
            if end <= start:
                return False  # past what we were given: all zeros on the vehicle
            if not any(chunk in self._chunks_sent
                       for chunk in range(start // step, (end - 1) // step + 1)):
                return False
        return True

    # -- filtering and words -----------------------------------------------------------------

    def _from_vehicle(self, message: Message) -> bool:
        if message.get_srcSystem() != self.target_system:
            return False
        if self.target_component != 0 and message.get_srcComponent() != self.target_component:
            return False
        return addressed_to(message, self.source_system, self.source_component)

    @staticmethod
    def _nak_words(reply: FtpPayload) -> str:
        error = reply.nak_error
        if error is None:
            return "NAK"
        if error is NakError.UNKNOWN:
            return f"NAK with unknown error code {reply.data[0]}"
        words = f"NAK {error.spec_name}"
        number = reply.nak_errno
        if number is not None:
            words += f", errno {number} ({errno_codes.errorcode.get(number, 'unknown')})"
        return words


def _hint(opcode: Opcode, error: NakError | None) -> str:
    """What a NAK means here, from ArduPilot's ``GCS_FTP.cpp``."""
    in_session = opcode in (Opcode.WRITE_FILE, Opcode.READ_FILE, Opcode.BURST_READ_FILE)
    if error is NakError.FILE_NOT_FOUND:
        return ("the vehicle no longer has our file open: it closed the session (ArduPilot "
                "closes an idle one when another session starts 3 s after its last reply)"
                if in_session else "no such file on the vehicle")
    if error is NakError.INVALID_SESSION:
        return ("another MAVFTP session has a file open on the vehicle (another ground "
                "station, or a transfer that did not close; ArduPilot frees it once it has "
                "been idle 3 s)")
    if error is NakError.NO_SESSIONS_AVAILABLE:
        return "the vehicle has no free MAVFTP session"
    if error is NakError.FAIL and opcode in (Opcode.CREATE_FILE, Opcode.OPEN_FILE_RO):
        return ("ArduPilot answers so while a file is open in this session, or for a request "
                "it does not support")
    return ""
