"""ArduPilot's ``@MISSION`` directory: the mission, fence and rally points as files, for MAVFTP.

:class:`MissionFiles` is the :class:`~sitl.ftp_server.FtpFileSystem` of the simulated rover,
over its :class:`~sitl.mission_server.MissionServer`. It serves what ArduPilot's
``AP_Filesystem_Mission`` (``libraries/AP_Filesystem/AP_Filesystem_Mission.cpp``) serves;
what is marked "seen" was confirmed on ArduPilot Rover SITL (V4.7.0-dev):

- ``@MISSION/mission.dat``, ``@MISSION/fence.dat``, ``@MISSION/rally.dat`` (a leading ``/``
  is ignored); any other name there is ``ENOENT`` (NAK ``FileNotFound``, seen);
- a file is a header ``<HHHHH``: magic 0x763D, mission type (0, 1, 2), options (0), first
  index (0), item count; then one ``MISSION_ITEM_INT`` payload per item in wire order
  (``<ffffiifHHBBBBBB``, 38 bytes): params 1–4, x, y, z, seq, command, target system and
  component (0), frame, current (0), autocontinue (1 for a mission, 0 for fence and rally
  points, seen), mission type. The items are what the mission protocol reads back (item 0
  of a mission is the vehicle's current home, frame 0), seen byte for byte;
- ``OpenFileRO`` reports 1048576 bytes whatever the file holds (a fixed ``stat`` size, seen);
  reading stops at the real end. The count is taken when the file is opened, the items when
  they are read;
- before the storage is ready (:attr:`MissionServer.storage_ready`, the first second or so
  after boot) ``mission.dat`` holds its header and item 0 only: the other items cannot be
  read yet;
- writing (``CreateFile`` or ``OpenFileWO``) fills a buffer; a first write at offset 0 of a
  header sizes it for the header's count, so a chunk never written stays zero. Nothing is
  stored until the file is closed (``TerminateSession``, or another session taking over after
  the FTP timeout; see :mod:`sitl.ftp_server`). Then the file is refused, leaving everything as
  it was, when it is shorter than a header, its magic is wrong, its length does not hold the
  header's count of items (extra bytes short of an item are ignored), or an item is all zero
  bytes (a chunk never written; seen); the header's mission type is not read, the file's
  name says which it is. Otherwise the items are stored by
  :meth:`MissionServer.store_file_items` (options bit 0: keep the old mission, write from
  the first index; a refused item stops the commit half-way, seen). A refused file is not
  reported: the ``TerminateSession`` ACK is the same (seen), so only reading the mission back
  tells;
- one writer at a time (another open for writing fails without an errno). The mission
  protocol is not kept out: an FTP commit during a mission-protocol upload, or the other
  way round, each write over the other (seen);
- ``ListDirectory`` of ``@MISSION`` is NAK ``FailErrno`` with errno 0, as is removing,
  renaming or creating anything there (ArduPilot's backend lacks them; seen for the listing).

Not modelled: the rest of ArduPilot's file system (the root lists nothing here; other paths
are ``ENOENT``); ``AP_Filesystem_Mission``'s own 30 s idle timeout, which drops an upload
buffer without committing it when another ``@MISSION`` file is opened; running out of memory
for the buffer (a write past the largest file is ``ENOSPC`` here); ``current`` set to 1 on
items whose command id equals the running item's index (an ArduPilot quirk).
"""

from __future__ import annotations

import errno
import struct
from dataclasses import dataclass, field

from sitl.ftp_server import DirEntry, FileSystemError
from sitl.mission_items import FENCE, MISSION, RALLY, ItemIn, StoredItem
from sitl.mission_server import MissionServer

__all__ = [
    "DIRECTORY",
    "FILE_NAMES",
    "HEADER",
    "ITEM",
    "MAGIC",
    "OPTION_KEEP_OLD",
    "REPORTED_SIZE",
    "MissionFiles",
    "pack_item",
]

DIRECTORY = "@MISSION"
#: File name → mission type.
FILE_NAMES = {"mission.dat": MISSION, "fence.dat": FENCE, "rally.dat": RALLY}
MAGIC = 0x763D
#: Options bit 0: do not clear the old mission first (``Options::NO_CLEAR``).
OPTION_KEEP_OLD = 1
HEADER = struct.Struct("<HHHHH")
ITEM = struct.Struct("<ffffiifHHBBBBBB")  # MISSION_ITEM_INT's payload in wire order
#: What ``OpenFileRO`` reports as the size of every file (``stat``: 1 MiB).
REPORTED_SIZE = 1024 * 1024
#: The largest file a writer can fill: a header and 0xFFFF items.
_MAX_FILE_BYTES = HEADER.size + 0xFFFF * ITEM.size


def pack_item(item: StoredItem, seq: int, mission_type: int) -> bytes:
    """One stored item as its 38 bytes in a ``@MISSION`` file."""
    p1, p2, p3, p4 = item.params
    autocontinue = 1 if mission_type == MISSION else 0
    return ITEM.pack(p1, p2, p3, p4, item.lat_e7, item.lon_e7, item.alt_m, seq, item.command,
                     0, 0, item.frame, 0, autocontinue, mission_type)


def _unpack_item(data: bytes, mission_type: int) -> ItemIn:
    (p1, p2, p3, p4, x, y, z, seq, command, _ts, _tc, frame, current, _auto,
     _type) = ITEM.unpack(data)
    return ItemIn(seq=seq, frame=frame, command=command, current=current,
                  params=(p1, p2, p3, p4), x=x, y=y, z=z, mission_type=mission_type)


class _ReadFile:
    """A file opened for reading: the count fixed at open, the items read as they are."""

    def __init__(self, files: MissionFiles, mission_type: int) -> None:
        self._files = files
        self._type = mission_type
        self._count = files.missions.count(mission_type)

    def read(self, offset: int, size: int) -> bytes:
        header = HEADER.pack(MAGIC, self._type, 0, 0, self._count)
        out = bytearray(header[offset:offset + size])
        position = max(offset, HEADER.size)
        items = self._files.readable_items(self._type)
        while len(out) < size:
            index, within = divmod(position - HEADER.size, ITEM.size)
            if index >= len(items):
                break
            chunk = pack_item(items[index], index, self._type)[within:within + size - len(out)]
            out += chunk
            position += len(chunk)
        return bytes(out)

    def write(self, offset: int, data: bytes) -> None:
        raise FileSystemError(errno.EBADF)

    def close(self) -> None:
        return None


@dataclass
class _WriteFile:
    """A file being written: bytes kept until close, then parsed and stored."""

    files: MissionFiles
    mission_type: int
    buffer: bytearray = field(default_factory=bytearray)
    #: Bytes received so far (repeats counted again).
    received_bytes: int = 0

    def read(self, offset: int, size: int) -> bytes:
        raise FileSystemError(errno.EBADF)

    def write(self, offset: int, data: bytes) -> None:
        if offset + len(data) > _MAX_FILE_BYTES:
            raise FileSystemError(errno.ENOSPC)
        if offset == 0 and len(data) >= HEADER.size:
            # The header says how long the file will be: the buffer is made that long now,
            # so a chunk that never arrives stays zero (and is caught on close).
            count = HEADER.unpack_from(data)[4]
            if count < 0xFFFF:
                self._grow(HEADER.size + count * ITEM.size)
        self._grow(offset + len(data))
        self.buffer[offset:offset + len(data)] = data
        self.received_bytes += len(data)

    def _grow(self, size: int) -> None:
        if size > len(self.buffer):
            self.buffer += bytes(size - len(self.buffer))

    def close(self) -> None:
        self.files._writer = None
        if not self.files.commit(self.mission_type, bytes(self.buffer)):
            raise FileSystemError(errno.EINVAL)


class MissionFiles:
    """The ``@MISSION`` files of one vehicle; see the module docstring."""

    def __init__(self, missions: MissionServer) -> None:
        self.missions = missions
        self._writer: _WriteFile | None = None
        #: Closed uploads: (mission type, stored) — for tests and the state snapshot.
        self.commits: list[tuple[int, bool]] = []

    @property
    def writing(self) -> bool:
        """True while a file is open for writing."""
        return self._writer is not None

    def items_received(self, mission_type: int) -> int:
        """Whole items of a ``mission_type`` file received so far by the write in progress
        (0 when none runs): what a reboot trigger counts, as for the mission protocol."""
        writer = self._writer
        if writer is None or writer.mission_type != mission_type:
            return 0
        return max(writer.received_bytes - HEADER.size, 0) // ITEM.size

    def reboot(self) -> None:
        """Forget a file being written (it is lost, not stored)."""
        self._writer = None

    # -- FtpFileSystem ----------------------------------------------------------------------

    def size(self, path: str) -> int:
        self._mission_type(path)
        return REPORTED_SIZE

    def open(self, path: str, *, write: bool) -> _ReadFile | _WriteFile:
        mission_type = self._mission_type(path)
        if not write:
            return _ReadFile(self, mission_type)
        if self._writer is not None:
            raise FileSystemError(0)  # one upload at a time; ArduPilot sets no errno
        self._writer = _WriteFile(self, mission_type)
        return self._writer

    def read_all(self, path: str) -> bytes:
        reader = _ReadFile(self, self._mission_type(path))
        out = bytearray()
        while True:
            chunk = reader.read(len(out), 64)  # as AP_Filesystem::crc32 reads
            if not chunk:
                return bytes(out)
            out += chunk

    def list_dir(self, path: str) -> list[DirEntry]:
        name = path.lstrip("/")
        if name == "":
            return []  # ArduPilot lists @ directories only if they can be listed: not this one
        if name == DIRECTORY:
            raise FileSystemError(0)
        raise FileSystemError(errno.ENOENT)

    def remove(self, path: str) -> None:
        self._unsupported(path)

    def make_dir(self, path: str) -> None:
        self._unsupported(path)

    def rename(self, old_path: str, new_path: str) -> None:
        self._unsupported(old_path)

    # -- the files' contents ----------------------------------------------------------------

    def readable_items(self, mission_type: int) -> tuple[StoredItem, ...]:
        """The items a read returns now: before the storage is ready, a mission's item 0."""
        items = self.missions.items(mission_type)
        if mission_type == MISSION and not self.missions.storage_ready:
            return items[:1]
        return items

    def commit(self, mission_type: int, data: bytes) -> bool:
        """Check and store a closed file's bytes (ArduPilot's ``finish_upload``); True when
        every item was stored."""
        stored = self._commit(mission_type, data)
        self.commits.append((mission_type, stored))
        return stored

    def _commit(self, mission_type: int, data: bytes) -> bool:
        if len(data) < HEADER.size:
            return False
        magic, _type, options, start, count = HEADER.unpack_from(data)
        body = data[HEADER.size:]
        if magic != MAGIC or len(body) // ITEM.size != count:
            return False
        chunks = [body[i * ITEM.size:(i + 1) * ITEM.size] for i in range(count)]
        if any(not any(chunk) for chunk in chunks):
            return False  # a chunk the client never wrote
        items = [_unpack_item(chunk, mission_type) for chunk in chunks]
        return self.missions.store_file_items(
            mission_type, items, start=start, keep_old=bool(options & OPTION_KEEP_OLD))

    @staticmethod
    def _mission_type(path: str) -> int:
        directory, _, name = path.lstrip("/").partition("/")
        if directory != DIRECTORY or name not in FILE_NAMES:
            raise FileSystemError(errno.ENOENT)
        return FILE_NAMES[name]

    @staticmethod
    def _unsupported(path: str) -> None:
        if path.lstrip("/").partition("/")[0] == DIRECTORY:
            raise FileSystemError(0)  # the @MISSION backend has no such operation
        raise FileSystemError(errno.ENOENT)
