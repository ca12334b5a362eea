"""The MAVFTP payload (``FILE_TRANSFER_PROTOCOL.payload``), its opcodes and NAK errors, and
ArduPilot's CRC-32: pure values and pack/unpack, no state.

Layout of the 251 payload bytes (little-endian; MAVLink FTP spec, and ArduPilot's
``GCS_MAVLINK::handle_file_transfer_protocol`` / ``send_ftp_reply`` in
``libraries/GCS_MAVLink/GCS_FTP.cpp``):

======  ===============  =====================================================================
bytes   field            meaning
======  ===============  =====================================================================
0–1     seq_number u16   request: ours, one more per new request; reply: the request's + 1
2       session u8       the open file's session (ArduPilot takes the client's number)
3       opcode u8        :class:`Opcode` (a request, or ACK 128 / NAK 129)
4       size u8          bytes of ``data`` used
5       req_opcode u8    in a reply: the opcode it answers
6       burst_complete   in a burst reply: the last packet of the burst
7       padding          0
8–11    offset u32       file offset of a read or write
12–250  data (239)       path, file data, or a NAK's error code (and errno)
======  ===============  =====================================================================

The opcode values are pymavlink's (``pymavlink.mavftp_op``), which match the spec and
``GCS_MAVLINK::FTP_OP``; the NAK codes are ``GCS_MAVLINK::FTP_ERROR``. A NAK carries its
:class:`NakError` in ``data[0]``; ArduPilot adds the errno in ``data[1]`` for ``FailErrno``
(``size`` 2), except that it reports ENOENT as ``FileNotFound`` and EEXIST as ``FileExists``.

:func:`crc32_ardupilot` is ``crc_crc32`` of ``libraries/AP_Math/crc.cpp`` as
``AP_Filesystem::crc32`` (the ``CalcFileCRC32`` answer) runs it: the reflected polynomial
0xEDB88320 table, started at 0 and *not* inverted before or after, so it differs from
``zlib.crc32`` of the same bytes.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from pymavlink import mavftp_op
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

__all__ = [
    "HEADER_BYTES",
    "MAX_DATA_BYTES",
    "PAYLOAD_BYTES",
    "FtpOpcode",
    "FtpPayload",
    "NakError",
    "Opcode",
    "crc32_ardupilot",
    "ftp_message",
]

#: ``FILE_TRANSFER_PROTOCOL.payload`` is 251 bytes: a 12-byte header and 239 bytes of data.
PAYLOAD_BYTES = 251
HEADER_BYTES = 12
MAX_DATA_BYTES = PAYLOAD_BYTES - HEADER_BYTES
_HEADER = struct.Struct("<HBBBBBBI")
assert _HEADER.size == HEADER_BYTES

Message = Any


class Opcode(IntEnum):
    """MAVFTP opcodes (values from ``pymavlink.mavftp_op``)."""

    NONE = mavftp_op.OP_None
    TERMINATE_SESSION = mavftp_op.OP_TerminateSession
    RESET_SESSIONS = mavftp_op.OP_ResetSessions
    LIST_DIRECTORY = mavftp_op.OP_ListDirectory
    OPEN_FILE_RO = mavftp_op.OP_OpenFileRO
    READ_FILE = mavftp_op.OP_ReadFile
    CREATE_FILE = mavftp_op.OP_CreateFile
    WRITE_FILE = mavftp_op.OP_WriteFile
    REMOVE_FILE = mavftp_op.OP_RemoveFile
    CREATE_DIRECTORY = mavftp_op.OP_CreateDirectory
    REMOVE_DIRECTORY = mavftp_op.OP_RemoveDirectory
    OPEN_FILE_WO = mavftp_op.OP_OpenFileWO
    TRUNCATE_FILE = mavftp_op.OP_TruncateFile
    RENAME = mavftp_op.OP_Rename
    CALC_FILE_CRC32 = mavftp_op.OP_CalcFileCRC32
    BURST_READ_FILE = mavftp_op.OP_BurstReadFile
    ACK = mavftp_op.OP_Ack
    NAK = mavftp_op.OP_Nack

    @property
    def spec_name(self) -> str:
        """The spec's name: ``"OpenFileRO"``, ``"BurstReadFile"``, ``"ACK"``."""
        return _OPCODE_NAMES.get(self, self.name)


#: The name the package exports it under.
FtpOpcode = Opcode

_OPCODE_NAMES = {
    Opcode.NONE: "None", Opcode.TERMINATE_SESSION: "TerminateSession",
    Opcode.RESET_SESSIONS: "ResetSessions", Opcode.LIST_DIRECTORY: "ListDirectory",
    Opcode.OPEN_FILE_RO: "OpenFileRO", Opcode.READ_FILE: "ReadFile",
    Opcode.CREATE_FILE: "CreateFile", Opcode.WRITE_FILE: "WriteFile",
    Opcode.REMOVE_FILE: "RemoveFile", Opcode.CREATE_DIRECTORY: "CreateDirectory",
    Opcode.REMOVE_DIRECTORY: "RemoveDirectory", Opcode.OPEN_FILE_WO: "OpenFileWO",
    Opcode.TRUNCATE_FILE: "TruncateFile", Opcode.RENAME: "Rename",
    Opcode.CALC_FILE_CRC32: "CalcFileCRC32", Opcode.BURST_READ_FILE: "BurstReadFile",
    Opcode.ACK: "ACK", Opcode.NAK: "NAK",
}


class NakError(IntEnum):
    """The error a NAK carries in ``data[0]`` (``GCS_MAVLINK::FTP_ERROR``, the spec's codes)."""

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
    #: Not on the wire: a NAK whose code is none of the above (its number is in the reason).
    UNKNOWN = 256

    @property
    def spec_name(self) -> str:
        """The spec's name: ``"FileNotFound"``, ``"FailErrno"``, ``"EOF"``."""
        return _NAK_NAMES[self]

    @classmethod
    def from_wire(cls, value: int) -> NakError:
        return cls(value) if 0 <= value <= 10 else cls.UNKNOWN


_NAK_NAMES = {
    NakError.NONE: "None", NakError.FAIL: "Fail", NakError.FAIL_ERRNO: "FailErrno",
    NakError.INVALID_DATA_SIZE: "InvalidDataSize", NakError.INVALID_SESSION: "InvalidSession",
    NakError.NO_SESSIONS_AVAILABLE: "NoSessionsAvailable", NakError.EOF: "EOF",
    NakError.UNKNOWN_COMMAND: "UnknownCommand", NakError.FILE_EXISTS: "FileExists",
    NakError.FILE_PROTECTED: "FileProtected", NakError.FILE_NOT_FOUND: "FileNotFound",
    NakError.UNKNOWN: "(unknown code)",
}


@dataclass(frozen=True, slots=True)
class FtpPayload:
    """One MAVFTP payload, request or reply. ``data`` holds only the ``size`` bytes used."""

    seq: int
    session: int
    opcode: int
    size: int = 0
    req_opcode: int = 0
    burst_complete: bool = False
    offset: int = 0
    data: bytes = b""

    def pack(self) -> bytes:
        """The 251 payload bytes (data zero-padded; ``size`` as given)."""
        if len(self.data) > MAX_DATA_BYTES:
            raise ValueError(f"MAVFTP data holds at most {MAX_DATA_BYTES} bytes, "
                             f"got {len(self.data)}")
        header = _HEADER.pack(self.seq & 0xFFFF, self.session & 0xFF, self.opcode & 0xFF,
                              self.size & 0xFF, self.req_opcode & 0xFF,
                              1 if self.burst_complete else 0, 0, self.offset & 0xFFFFFFFF)
        return header + self.data + bytes(MAX_DATA_BYTES - len(self.data))

    @classmethod
    def unpack(cls, payload: bytes | Sequence[int]) -> FtpPayload:
        """The payload of a received message (pymavlink gives a list of 251 ints). A short
        payload (MAVLink 2 trims trailing zeros, pymavlink pads them back) is zero-padded."""
        raw = bytes(payload)
        if len(raw) < PAYLOAD_BYTES:
            raw += bytes(PAYLOAD_BYTES - len(raw))
        seq, session, opcode, size, req_opcode, burst, _pad, offset = _HEADER.unpack_from(raw)
        data = raw[HEADER_BYTES:HEADER_BYTES + min(size, MAX_DATA_BYTES)]
        return cls(seq, session, opcode, size, req_opcode, bool(burst), offset, data)

    @property
    def nak_error(self) -> NakError | None:
        """The error of a NAK (``None`` for anything else)."""
        if self.opcode != Opcode.NAK:
            return None
        return NakError.from_wire(self.data[0]) if self.data else NakError.NONE

    @property
    def nak_errno(self) -> int | None:
        """The errno of a ``FailErrno`` NAK that carries one (``size`` 2)."""
        if self.nak_error is NakError.FAIL_ERRNO and len(self.data) >= 2:
            return self.data[1]
        return None


def ftp_message(payload: FtpPayload, target_system: int, target_component: int) -> Message:
    """``FILE_TRANSFER_PROTOCOL`` carrying ``payload`` (target_network 0: no network routing)."""
    return mavlink2.MAVLink_file_transfer_protocol_message(
        0, target_system, target_component, list(payload.pack()))


def crc32_ardupilot(data: bytes, crc: int = 0) -> int:
    """ArduPilot's ``crc_crc32(crc, data)``: table CRC-32 (0xEDB88320), no inversion.

    zlib inverts the running value on entry and on exit, so its CRC with both inversions
    undone is ArduPilot's (``crc`` chains calls, as ``AP_Filesystem::crc32`` does per 64 bytes).

    >>> hex(crc32_ardupilot(b"123456789"))
    '0x2dfd2d88'
    >>> crc32_ardupilot(b"6789", crc32_ardupilot(b"12345")) == crc32_ardupilot(b"123456789")
    True
    """
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF
