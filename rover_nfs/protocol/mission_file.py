"""ArduPilot's mission files (``@MISSION/mission.dat``, ``fence.dat``, ``rally.dat``) ⇄
:class:`~rover_nfs.mission.model.Mission`: pure encode and decode, no I/O.

The format is ``libraries/AP_Filesystem/AP_Filesystem_Mission.cpp`` (``struct header`` in its
``.h``), as MAVProxy's ``wp ftp`` / ``wp ftpload`` write and read it:

- a 10-byte header ``<HHHHH``: magic 0x763D, the mission type (``MAV_MISSION_TYPE``), options
  (bit 0 ``NO_CLEAR``: keep the old mission and replace from ``start``), the first index
  (``start``, 0 for a whole upload) and the item count;
- then one ``MISSION_ITEM_INT`` payload per item, 38 bytes, in MAVLink's wire order
  ``<ffffiifHHBBBBBB``: param1–4, x, y, z, seq, command, target_system, target_component,
  frame, current, autocontinue, mission_type (the C struct ArduPilot ``memcpy``\\ s).

What ArduPilot does with them (the same file, checked against its source):

- An upload is parsed when the file is *closed* (``finish_upload``); until then the old
  mission stands. It is refused when shorter than the header, when the magic is wrong, when
  the item count does not match the length, or when any 38-byte item is all zeros (a part
  never written: the buffer is pre-sized from the header's count). Refused that way, nothing
  changes. A refusal *after* that point (an item ArduPilot cannot convert, a ``DO_JUMP`` to
  nowhere) comes after it cleared the mission and stored the items before: the vehicle's
  mission has changed. MAVFTP's ``TerminateSession`` is ACKed either way (``GCS_FTP.cpp``
  ignores what ``close`` returns): only reading back tells.
- The header's mission type is not checked on upload (the file name decides); fence and rally
  files are taken only whole (``NO_CLEAR`` refused).
- ``target_system``/``target_component``/``current`` are ignored on upload; this module writes
  0 for them, as ArduPilot's own read-back has them. Read-back items carry ``seq`` = their
  index and ``mission_type`` = the file's type; item 0 of a flight plan is the current home.
- Reading: ``stat`` reports a fixed 1 MiB for these files (so the ``OpenFileRO`` answer's size
  is not the file's); the read ends at the last item.

Seen on ArduPilot Rover SITL (V4.7.0-dev): a file from :func:`encode_mission_file` is taken
and reads back with the same header and the same items but item 0 (the vehicle's home: all
zeros in x, y and z before it has one); :func:`decode_mission_file` of the read-back then
compares equal with ``first_difference``. An empty mission reads back as the header alone.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

from rover_nfs.errors import InputError
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.model import Mission, MissionItem, MissionType, WireFields

__all__ = [
    "HEADER_BYTES",
    "ITEM_BYTES",
    "MISSION_FILE_MAGIC",
    "MissionFileError",
    "MissionFileHeader",
    "decode_mission_file",
    "encode_mission_file",
    "expected_file_size",
    "mission_file_path",
    "parse_header",
]

MISSION_FILE_MAGIC = 0x763D
_HEADER = struct.Struct("<HHHHH")
_ITEM = struct.Struct("<ffffiifHHBBBBBB")
HEADER_BYTES = _HEADER.size
#: ``MAVLINK_MSG_ID_MISSION_ITEM_INT_LEN`` (MAVLink 2, with the ``mission_type`` extension).
ITEM_BYTES = _ITEM.size
_OPTION_NO_CLEAR = 1 << 0

_PATHS = {
    MissionType.MISSION: "@MISSION/mission.dat",
    MissionType.FENCE: "@MISSION/fence.dat",
    MissionType.RALLY: "@MISSION/rally.dat",
}


class MissionFileError(MissionError):
    """A mission file that cannot be decoded; says where (byte offset, item) and what."""

    def __init__(self, reason: str, *, offset: int, item: int | None = None,
                 value: Any = InputError._NO_VALUE) -> None:
        self.offset = offset
        self.item = item
        where = f"byte {offset}" if item is None else f"item {item} (byte {offset})"
        super().__init__(reason, field=where, value=value)


@dataclass(frozen=True, slots=True)
class MissionFileHeader:
    """The 10-byte header of a mission file."""

    magic: int
    mission_type: int
    options: int
    start: int
    count: int

    @property
    def keep_old(self) -> bool:
        """Option bit 0 (``NO_CLEAR``): the old mission is kept and replaced from ``start``."""
        return bool(self.options & _OPTION_NO_CLEAR)


def mission_file_path(mission_type: MissionType) -> str:
    """The MAVFTP path of ``mission_type``'s file: ``"@MISSION/mission.dat"`` and so on."""
    return _PATHS[MissionType(mission_type)]


def encode_mission_file(mission: Mission, *, keep_old: bool = False) -> bytes:
    """The file ArduPilot takes as an upload of ``mission`` (all its items, from index 0).

    ``keep_old`` sets option bit 0: the old mission is not cleared first (ArduPilot refuses it
    for fences and rally points).

    >>> data = encode_mission_file(Mission.of([MissionItem.waypoint(52.0, 5.0)]))
    >>> len(data), data[:2].hex()
    (48, '3d76')
    """
    if not isinstance(mission, Mission):
        raise TypeError(f"expected a Mission, got {type(mission).__name__}")
    mission_type = int(mission.mission_type)
    options = _OPTION_NO_CLEAR if keep_old else 0
    parts = [_HEADER.pack(MISSION_FILE_MAGIC, mission_type, options, 0, len(mission.items))]
    for seq, item in enumerate(mission.items):
        w = item.wire_fields()
        parts.append(_ITEM.pack(w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z, seq,
                                w.command, 0, 0, w.frame, 0, w.autocontinue, mission_type))
    return b"".join(parts)


def parse_header(data: bytes) -> MissionFileHeader:
    """The header at the start of ``data`` (at least 10 bytes), magic checked."""
    if len(data) < HEADER_BYTES:
        raise MissionFileError(f"a mission file starts with a {HEADER_BYTES}-byte header; "
                               f"only {len(data)} bytes", offset=len(data), value=len(data))
    header = MissionFileHeader(*_HEADER.unpack_from(data))
    if header.magic != MISSION_FILE_MAGIC:
        raise MissionFileError(f"not a mission file: magic 0x{header.magic:04X}, expected "
                               f"0x{MISSION_FILE_MAGIC:04X}", offset=0, value=header.magic)
    return header


def expected_file_size(data: bytes) -> int | None:
    """The whole file's length as its header announces it, once ``data`` holds the header
    (``None``: too short yet, or not a mission file)."""
    try:
        header = parse_header(data)
    except MissionFileError:
        return None
    return HEADER_BYTES + header.count * ITEM_BYTES


def decode_mission_file(data: bytes, *, home_seq0: bool) -> Mission:
    """The mission a mission file holds (as read back from ArduPilot).

    ``home_seq0`` marks item 0 of a non-empty flight plan as home (ArduPilot's flight plans),
    as :meth:`~rover_nfs.protocol.MissionTransfer.start_download` does. Raises
    :class:`MissionFileError` (a :class:`~rover_nfs.mission.errors.MissionError`) naming the
    byte offset, the item and the value: a short or overlong file, a wrong magic, an unknown
    mission type, a partial file (``start`` not 0), an item whose ``seq`` or ``mission_type``
    is not its place's, or whose values no mission item can hold.
    """
    data = bytes(data)
    header = parse_header(data)
    try:
        mission_type = MissionType(header.mission_type)
    except ValueError:
        raise MissionFileError("unknown mission type", offset=2,
                               value=header.mission_type) from None
    if header.start != 0:
        raise MissionFileError("a partial file (first index not 0) is not a whole mission",
                               offset=6, value=header.start)
    expected = HEADER_BYTES + header.count * ITEM_BYTES
    if len(data) != expected:
        raise MissionFileError(
            f"the header announces {header.count} items ({expected} bytes), the file has "
            f"{len(data)} bytes", offset=min(len(data), expected), value=len(data))
    items = []
    for index in range(header.count):
        offset = HEADER_BYTES + index * ITEM_BYTES
        (p1, p2, p3, p4, x, y, z, seq, command, _ts, _tc, frame, _current, autocontinue,
         item_type) = _ITEM.unpack_from(data, offset)
        if seq != index:
            raise MissionFileError(f"seq {seq} where item {index} belongs", offset=offset + 28,
                                   item=index, value=seq)
        if item_type != mission_type:
            raise MissionFileError(f"mission_type {item_type} in a file of type "
                                   f"{int(mission_type)}", offset=offset + 37, item=index,
                                   value=item_type)
        if any(math.isinf(v) for v in (p1, p2, p3, p4, z)):
            raise MissionFileError("an infinite parameter", offset=offset, item=index,
                                   value=(p1, p2, p3, p4, z))
        try:
            items.append(MissionItem.from_wire(WireFields(command, frame, p1, p2, p3, p4, x, y,
                                                          z, autocontinue)))
        except MissionError as error:
            raise MissionFileError(error.reason, offset=offset, item=index,
                                   value=error.value) from error
    home = home_seq0 and mission_type == MissionType.MISSION and bool(items)
    return Mission(tuple(items), mission_type, home_seq0=home)
