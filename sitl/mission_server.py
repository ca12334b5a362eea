"""The vehicle side of the MAVLink mission protocol, for mission, fence and rally items.

A sans-I/O state machine in the manner of h11: it contains no networking code at all and never
reads a clock. Feed it each decoded message with the :class:`Peer` it came from and the current
time (:meth:`MissionServer.handle`), call :meth:`MissionServer.update` with the time whenever
:meth:`MissionServer.next_deadline_s` has passed, and send the :class:`Outgoing` messages both
return.

Its timers are wall-clock time: the runtime hands it the link's time, not the vehicle's sped-up
simulated time (:mod:`sitl.server`). The protocol is a conversation with a ground station whose
own timeouts are in real seconds, over a radio whose delays are too; a real ArduPilot waits its
1 s and 8 s of real time. (ArduPilot *SITL* under ``--speedup N`` waits them on its simulated
clock, N times faster; ``SitlConfig(protocol_clock="simulated")`` does that.) All it assumes of
the times it is given is that they do not go back.

It reproduces ArduPilot's ``MissionItemProtocol`` (see ``shared/docs/MAVLINK.md``):

- upload: ``MISSION_COUNT`` → the vehicle requests each item with ``MISSION_REQUEST`` (or
  ``MISSION_REQUEST_INT`` with ``request_int=True``) → ``MISSION_ACK``;
- it re-requests the awaited item after ``rerequest_s`` (1 s) without a request sent, and
  cancels after ``upload_timeout_s`` (8 s) without an item, with ``OPERATION_CANCELLED`` and a
  STATUSTEXT "Mission upload timeout";
- missions and rally points are not uploaded atomically: ``MISSION_COUNT`` truncates the stored
  list at once and each item replaces the stored one as it arrives, so an aborted upload leaves
  old and new items mixed. The fence is staged and replaced on completion, as ArduPilot does;
- an item out of sequence gets ``INVALID_SEQUENCE`` and the upload goes on; an item from a
  ground station other than the uploader gets ``DENIED``; an item the vehicle cannot store
  (unsupported frame or command, bad coordinates) ends the upload with that result;
- while an upload runs, a second ground station's ``MISSION_COUNT``, and every download or
  partial write, gets ``DENIED``; the uploader itself may restart with a new count;
- a count above capacity gets ``NO_SPACE`` and STATUSTEXT "Only 655 items are supported";
  a fence's capacity is its storage's bytes over 8 (``AC_PolyFence_loader::max_items()``: 84
  items in 672 bytes), and a fence received whole that needs more bytes than the storage
  holds gets ``ERROR`` and STATUSTEXT "Fence exceeds storage size" (``write_fence``);
  before the storage is ready (:attr:`MissionServer.storage_ready`, the vehicle's boot
  phase) the capacity is 0: "Only 0 items are supported";
- :meth:`MissionServer.store_file_items` stores the items of a ``@MISSION`` file written
  over MAVFTP (:mod:`sitl.mission_files`), with ArduPilot's rules for that path;
- a reboot (:meth:`MissionServer.reboot`) forgets the upload in progress and keeps what it
  had written; the stale upload's items that still arrive get ``MAV_MISSION_ERROR``, the
  answer to any item outside an upload;
- mission item 0 is home: it is stored but reads back as the vehicle's current home (frame 0);
- ``MISSION_WRITE_PARTIAL_LIST`` rewrites a range; ``MISSION_CLEAR_ALL`` clears (refused with
  ``ERROR`` while the mission is running); a float ``MISSION_ITEM`` is accepted with the
  STATUSTEXT "got MISSION_ITEM; GCS should send MISSION_ITEM_INT".
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import ClassVar

from sitl.codec import MavMessage, mavlink
from sitl.mission_items import (
    FENCE,
    MISSION,
    RALLY,
    ItemIn,
    StoredItem,
    fence_item_from,
    item_in_from_message,
    mission_item_from,
    rally_item_from,
)

__all__ = [
    "FENCE",
    "MISSION",
    "RALLY",
    "MissionServer",
    "MissionServerConfig",
    "Outgoing",
    "Peer",
    "StoredItem",
    "fence_space_required",
]

_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
_ERROR = mavlink.MAV_MISSION_ERROR
_UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
_NO_SPACE = mavlink.MAV_MISSION_NO_SPACE
_INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE
_DENIED = mavlink.MAV_MISSION_DENIED
_CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED

_WARNING = mavlink.MAV_SEVERITY_WARNING
#: ``AC_PolyFence_loader::max_items()`` is the storage's size over ``sizeof(Vector2l)``.
_BYTES_PER_FENCE_ITEM = 8
_INFO = mavlink.MAV_SEVERITY_INFO


@dataclass(frozen=True, slots=True)
class Peer:
    """Where a message came from: the runtime's link id and the sender's MAVLink identity."""

    link: int
    sysid: int
    compid: int


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A message to send, on one link or (``link is None``) on every link."""

    message: MavMessage
    link: int | None


@dataclass(frozen=True)
class MissionServerConfig:
    """Settings of the mission server; defaults are ArduPilot Rover SITL's."""

    sysid: int = 1
    """Our MAVLink system id; messages targeted at another system are ignored."""
    compid: int = 1
    """Our component id (``MAV_COMP_ID_AUTOPILOT1``); target component 0 (all) is accepted too."""
    mission_capacity_items: int = 655
    """Most mission items (home included) the vehicle stores; past it, NO_SPACE."""
    fence_storage_bytes: int = 672
    """Bytes of fence storage (ArduPilot's ``StorageFence`` area on SITL and Pixhawk-class
    boards); the vehicle sets :attr:`MissionServer.fence_storage_bytes` from ``BRD_SD_FENCE``.
    At most a count of an eighth of it (84 items) is taken, and a fence that needs more bytes
    is refused once received (see :func:`fence_space_required`)."""
    rally_capacity_items: int = 20
    """Most rally points."""
    request_int: bool = False
    """Request items with MISSION_REQUEST_INT (as PX4 and MAVSDK vehicles do) instead of
    ArduPilot's deprecated MISSION_REQUEST."""
    rerequest_s: float = 1.0
    """Re-send the request for the awaited item after this long without one sent (seconds of
    the clock it is handed: wall time in the runtime)."""
    upload_timeout_s: float = 8.0
    """Cancel an upload after this long without an item (same clock)."""


_NAMES = {MISSION: "Mission", FENCE: "Fence", RALLY: "Rally"}


@dataclass
class _Upload:
    """An upload (or partial write) in progress for one mission type."""

    peer: Peer
    request_i: int
    request_last: int
    last_receive_s: float
    last_request_s: float
    count: int
    count_before: int
    float_warning_sent: bool = False
    first_i: int = 0  # the first seq requested (a partial write starts past 0)
    staged: list[StoredItem | None] = field(default_factory=list)  # fence only


def _statustext(severity: int, text: str) -> MavMessage:
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii")[:50])


class MissionServer:
    """The mission protocol of one simulated vehicle, for mission types 0, 1 and 2."""

    def __init__(
        self,
        config: MissionServerConfig | None = None,
        *,
        guided_handler: Callable[[StoredItem], bool] | None = None,
    ) -> None:
        self.config = config or MissionServerConfig()
        self._items: dict[int, list[StoredItem]] = {MISSION: [], FENCE: [], RALLY: []}
        self._uploads: dict[int, _Upload | None] = {MISSION: None, FENCE: None, RALLY: None}
        self._float_request_warned: dict[int, bool] = {MISSION: False, FENCE: False, RALLY: False}
        self._home = StoredItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                                (0.0, 0.0, 0.0, 0.0), 0, 0, 0.0)
        #: Takes a GUIDED destination (an item sent with current = 2); the vehicle that owns
        #: the server sets it when the server was made without one.
        self.guided_handler = guided_handler
        #: Set by the vehicle while a mission runs (AUTO): clearing is refused then.
        self.mission_running = False
        #: Incremented whenever stored items of any type change.
        self.revision = 0
        #: False in the first moments after boot, before ArduPilot's ``AP_Mission::init`` has
        #: sized the mission storage: the mission then holds no items (capacity 0), so a
        #: ``MISSION_COUNT`` above 0 gets NO_SPACE and "Only 0 items are supported", and a
        #: mission file written over MAVFTP keeps only home (:meth:`store_file_items`).
        #: The vehicle sets it (``VehicleConfig.storage_ready_s``).
        self.storage_ready = True
        #: The fence storage's size in bytes (ArduPilot: 672, or ``BRD_SD_FENCE`` kB on the
        #: SD card, taken at boot); the vehicle sets it.
        self.fence_storage_bytes = self.config.fence_storage_bytes

    # -- state the vehicle reads and sets -------------------------------------------------

    def set_home(self, lat_e7: int, lon_e7: int, alt_m: float) -> None:
        """The vehicle's home, which mission item 0 reads back as (absolute altitude, frame 0)."""
        self._home = StoredItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                                (0.0, 0.0, 0.0, 0.0), lat_e7, lon_e7, alt_m)

    def items(self, mission_type: int = MISSION) -> tuple[StoredItem, ...]:
        """The stored items as they read back; for missions, index 0 is the current home."""
        stored = self._items[mission_type]
        if mission_type == MISSION and stored:
            return (self._home, *stored[1:])
        return tuple(stored)

    def count(self, mission_type: int = MISSION) -> int:
        """How many items a download would report."""
        return len(self._items[mission_type])

    def uploading(self, mission_type: int = MISSION) -> bool:
        """True while an upload of this type is in progress."""
        return self._uploads[mission_type] is not None

    def items_received(self, mission_type: int = MISSION) -> int:
        """How many items the upload in progress has stored so far (0 when none runs)."""
        upload = self._uploads[mission_type]
        if upload is None:
            return 0
        return upload.request_i - upload.first_i

    def store_file_items(self, mission_type: int, items: Sequence[ItemIn], *, start: int = 0,
                         keep_old: bool = False) -> bool:
        """Store the items of a ``@MISSION`` file as ArduPilot does when the file is closed
        (``AP_Filesystem_Mission::finish_upload_*``); True when all were stored.

        - a mission is cleared first unless ``keep_old`` (but not while it runs: ArduPilot's
          clear is refused then, silently, and the items overwrite the running mission); then
          item ``i`` goes to index ``start + i``: appended at the end, replacing an item
          before it (index 0, home, is never replaced), refused past the end. A ``DO_JUMP``
          to 0 or to an index not below the file's item count is refused. A refused item
          stops there, leaving what was stored before it: the old mission cleared and the
          new one cut short (seen on ArduPilot Rover SITL);
        - a fence is replaced whole or not at all (``keep_old`` is refused), after the
          checks an uploaded fence gets;
        - rally points are cleared and appended (``keep_old`` is refused); a refused point
          stops there.

        ``start`` is used by missions only, as ArduPilot does. A mission upload over the
        mission protocol that is in progress is left running: ArduPilot does not keep the two
        apart (seen).
        """
        if mission_type == MISSION:
            return self._store_file_mission(items, start, keep_old)
        if keep_old:
            return False  # only whole fences and rally sets (ArduPilot's rule)
        if mission_type == FENCE:
            return self._store_file_fence(items)
        if mission_type == RALLY:
            return self._store_file_rally(items)
        return False

    def _store_file_mission(self, items: Sequence[ItemIn], start: int, keep_old: bool) -> bool:
        stored = self._items[MISSION]
        capacity = self._capacity(MISSION)
        if not keep_old and not self.mission_running and stored:
            stored.clear()
            self._changed()
        for i, item in enumerate(items):
            result, converted = mission_item_from(item)
            if result != _ACCEPTED or converted is None:
                return False
            if converted.command == mavlink.MAV_CMD_DO_JUMP:
                target = int(converted.params[0])
                if target == 0 or target >= len(items):
                    return False
            index = start + i
            if index == len(stored):
                if not stored:
                    # AP_Mission::add_cmd writes home first; the count says so even when the
                    # storage refuses the write (capacity 0 before the storage is ready).
                    stored.append(self._home)
                    self._changed()
                    index = 1
                if index >= capacity:
                    return False
                stored.append(converted)
            elif index < len(stored):
                if index == 0:
                    continue  # home stays home (AP_Mission::replace_cmd says yes, does nothing)
                if index >= capacity:
                    return False
                stored[index] = converted
            else:
                return False
            self._changed()
        return True

    def _store_file_fence(self, items: Sequence[ItemIn]) -> bool:
        staged: list[StoredItem | None] = []
        for item in items:
            result, converted = fence_item_from(item)
            if result != _ACCEPTED or converted is None:
                return False
            staged.append(converted)
        if (len(staged) > self._capacity(FENCE) or not _fence_is_valid(staged)
                or fence_space_required(staged) > self.fence_storage_bytes):
            return False
        self._items[FENCE] = [s for s in staged if s is not None]
        self._changed()
        return True

    def _store_file_rally(self, items: Sequence[ItemIn]) -> bool:
        stored = self._items[RALLY]
        if stored:
            stored.clear()
            self._changed()
        for item in items:
            result, converted = rally_item_from(item)
            if result != _ACCEPTED or converted is None or len(stored) >= self._capacity(RALLY):
                return False
            stored.append(converted)
            self._changed()
        return True

    def reboot(self) -> None:
        """Forget every transfer in progress, as a rebooted ArduPilot does.

        The stored items stay exactly as written so far: ArduPilot writes each item to
        storage as it arrives (and the count at ``MISSION_COUNT``), so a reboot mid-upload
        leaves the mission truncated, or old and new items mixed. The fence was only staged
        and is lost. Items of the stale upload that still arrive afterwards get
        ``MAV_MISSION_ERROR``, as any item outside a receive does
        (``GCS_MAVLINK::handle_mission_item``: ``if (!prot->receiving)`` → ERROR).
        """
        for mission_type in self._uploads:
            self._uploads[mission_type] = None
            self._float_request_warned[mission_type] = False
        self.mission_running = False

    # -- input ----------------------------------------------------------------------------

    def handle(self, message: MavMessage, peer: Peer, now_s: float) -> list[Outgoing]:
        """Process one received mission-protocol message; returns what to send.

        Messages of other kinds, and messages targeted at another system or component,
        are ignored (an empty list).
        """
        kind = message.get_type()
        handler = self._HANDLERS.get(kind)
        if handler is None or not self._targets_us(message):
            return []
        mission_type = int(getattr(message, "mission_type", MISSION))
        if kind == "MISSION_CLEAR_ALL" and mission_type == mavlink.MAV_MISSION_TYPE_ALL:
            out: list[Outgoing] = []
            for each in (MISSION, FENCE, RALLY):
                out += self._clear(each, peer, now_s)
            return out
        if mission_type not in self._items:
            return [self._ack(peer, _UNSUPPORTED, mission_type)]
        return handler(self, message, mission_type, peer, now_s)

    def update(self, now_s: float) -> list[Outgoing]:
        """Retries and timeouts due at ``now_s``."""
        out: list[Outgoing] = []
        for mission_type, upload in self._uploads.items():
            if upload is None:
                continue
            if now_s - upload.last_receive_s > self.config.upload_timeout_s:
                self._uploads[mission_type] = None
                out.append(Outgoing(
                    _statustext(_WARNING, f"{_NAMES[mission_type]} upload timeout"),
                    upload.peer.link,
                ))
                out.append(self._ack(upload.peer, _CANCELLED, mission_type))
            elif now_s - upload.last_request_s > self.config.rerequest_s:
                out.append(self._request(upload, mission_type, now_s))
        return out

    def next_deadline_s(self) -> float | None:
        """When :meth:`update` next has something to do (``None``: nothing pending)."""
        deadlines = []
        for upload in self._uploads.values():
            if upload is not None:
                deadlines.append(upload.last_request_s + self.config.rerequest_s)
                deadlines.append(upload.last_receive_s + self.config.upload_timeout_s)
        # A small margin: the comparisons in update() are strict, as ArduPilot's are.
        return min(deadlines) + 1e-3 if deadlines else None

    # -- helpers --------------------------------------------------------------------------

    def _targets_us(self, message: MavMessage) -> bool:
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)
        return target_system in (0, self.config.sysid) and target_component in (
            0, self.config.compid,
        )

    def _ack(self, peer: Peer, result: int, mission_type: int) -> Outgoing:
        return Outgoing(
            mavlink.MAVLink_mission_ack_message(peer.sysid, peer.compid, result, mission_type),
            peer.link,
        )

    def _capacity(self, mission_type: int) -> int:
        if mission_type == MISSION and not self.storage_ready:
            return 0
        return {
            MISSION: self.config.mission_capacity_items,
            FENCE: self.fence_storage_bytes // _BYTES_PER_FENCE_ITEM,
            RALLY: self.config.rally_capacity_items,
        }[mission_type]

    def _request(self, upload: _Upload, mission_type: int, now_s: float) -> Outgoing:
        upload.last_request_s = now_s
        peer = upload.peer
        if self.config.request_int:
            message = mavlink.MAVLink_mission_request_int_message(
                peer.sysid, peer.compid, upload.request_i, mission_type)
        else:
            message = mavlink.MAVLink_mission_request_message(
                peer.sysid, peer.compid, upload.request_i, mission_type)
        return Outgoing(message, peer.link)

    def _denied_if_other_uploader(
        self, mission_type: int, peer: Peer
    ) -> list[Outgoing] | None:
        """DENIED when another ground station is uploading; cancels the peer's own upload."""
        upload = self._uploads[mission_type]
        if upload is None:
            return None
        if (upload.peer.sysid, upload.peer.compid) != (peer.sysid, peer.compid):
            return [self._ack(peer, _DENIED, mission_type)]
        self._uploads[mission_type] = None
        return None

    def _changed(self) -> None:
        self.revision += 1

    # -- message handlers -----------------------------------------------------------------

    def _on_count(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        denied = self._denied_if_other_uploader(mission_type, peer)
        if denied is not None:
            return denied
        count = int(message.count)
        capacity = self._capacity(mission_type)
        if count > capacity:
            return [
                self._ack(peer, _NO_SPACE, mission_type),
                Outgoing(_statustext(_WARNING, f"Only {capacity} items are supported"), None),
            ]
        stored = self._items[mission_type]
        count_before = len(stored)
        upload = _Upload(peer, 0, count - 1, now_s, now_s, count, count_before)
        if mission_type == FENCE:
            # The fence is staged and written on completion; the stored fence stays until then.
            upload.staged = [None] * count
        elif len(stored) > count:
            # Not atomic: the stored list is cut to the new length at once.
            del stored[count:]
            self._changed()
        if count == 0:
            self._uploads[mission_type] = upload
            return self._complete(mission_type, upload)
        self._uploads[mission_type] = upload
        return [self._request(upload, mission_type, now_s)]

    def _on_write_partial(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        if self._uploads[mission_type] is not None:
            return [self._ack(peer, _DENIED, mission_type)]
        start, end = int(message.start_index), int(message.end_index)
        count = len(self._items[mission_type])
        if start > count or end > count or end < start:
            return [
                Outgoing(_statustext(_WARNING, "Flight plan update rejected"), None),
                self._ack(peer, _ERROR, mission_type),
            ]
        upload = _Upload(peer, start, end, now_s, now_s, count, count, first_i=start)
        if mission_type == FENCE:
            upload.staged = list(self._items[FENCE])
        self._uploads[mission_type] = upload
        return [self._request(upload, mission_type, now_s)]

    def _on_item(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        item = item_in_from_message(message)
        out: list[Outgoing] = []
        if item.conversion_result != _ACCEPTED:
            return [self._ack(peer, item.conversion_result, mission_type)]
        if mission_type == MISSION and item.current in (2, 3):
            return self._on_guided_item(item, peer)
        upload = self._uploads[mission_type]
        if item.from_float_message and (upload is None or not upload.float_warning_sent):
            if upload is not None:
                upload.float_warning_sent = True
            out.append(Outgoing(
                _statustext(_WARNING, "got MISSION_ITEM; GCS should send MISSION_ITEM_INT"), None
            ))
        if upload is None:
            return [*out, self._ack(peer, _ERROR, mission_type)]
        if item.seq != upload.request_i:
            # Not terminal: a duplicate or early item is refused and the upload goes on.
            return [*out, self._ack(peer, _INVALID_SEQUENCE, mission_type)]
        if (peer.sysid, peer.compid) != (upload.peer.sysid, upload.peer.compid):
            return [*out, self._ack(peer, _DENIED, mission_type)]
        result = self._store(mission_type, upload, item)
        if result != _ACCEPTED:
            self._uploads[mission_type] = None
            return [*out, self._ack(peer, result, mission_type)]
        upload.last_receive_s = now_s
        upload.request_i += 1
        if upload.request_i > upload.request_last:
            return out + self._complete(mission_type, upload)
        return [*out, self._request(upload, mission_type, now_s)]

    def _on_guided_item(self, item: ItemIn, peer: Peer) -> list[Outgoing]:
        # current=2 is a guided-mode goto, current=3 an altitude change: not part of a mission.
        result, stored = mission_item_from(item)
        if result == _ACCEPTED and stored is not None and item.current == 2:
            accepted = self.guided_handler is not None and self.guided_handler(stored)
            result = _ACCEPTED if accepted else _ERROR
        return [self._ack(peer, result, MISSION)]

    def _store(self, mission_type: int, upload: _Upload, item: ItemIn) -> int:
        if mission_type == MISSION:
            result, stored = mission_item_from(item)
            if result == _ACCEPTED and stored is not None and stored.command == (
                mavlink.MAV_CMD_DO_JUMP
            ):
                target = int(stored.params[0])
                items_now = len(self._items[MISSION])
                if target == 0 or (target >= items_now and target > upload.request_last):
                    result = _ERROR
        elif mission_type == FENCE:
            result, stored = fence_item_from(item)
        else:
            result, stored = rally_item_from(item)
        if result != _ACCEPTED or stored is None:
            return result
        if mission_type == FENCE:
            if item.seq >= len(upload.staged):
                return _INVALID_SEQUENCE
            upload.staged[item.seq] = stored
            return _ACCEPTED
        items = self._items[mission_type]
        if mission_type == RALLY and item.seq >= self._capacity(RALLY):
            return _ERROR
        if item.seq < len(items):
            items[item.seq] = stored
        elif item.seq == len(items):
            items.append(stored)
        else:
            return _ERROR
        self._changed()
        return _ACCEPTED

    def _complete(self, mission_type: int, upload: _Upload) -> list[Outgoing]:
        self._uploads[mission_type] = None
        peer = upload.peer
        out: list[Outgoing] = []
        if mission_type == FENCE:
            staged = upload.staged
            if any(s is None for s in staged) or not _fence_is_valid(staged):
                return [self._ack(peer, _ERROR, FENCE)]
            if fence_space_required(staged) > self.fence_storage_bytes:
                return [self._ack(peer, _ERROR, FENCE),
                        Outgoing(_statustext(_WARNING, "Fence exceeds storage size"), None)]
            self._items[FENCE] = [s for s in staged if s is not None]
            self._changed()
        elif mission_type == MISSION:
            stored = self._items[MISSION]
            if upload.count == 1 and upload.count_before == 0 and len(stored) == 1:
                # Observed on ArduPilot Rover SITL (MAVLINK.md): count=1 into an empty
                # mission reads back as two items, home and a copy of it.
                stored.append(stored[0])
                self._changed()
            out.append(Outgoing(_statustext(_INFO, "Flight plan received"), peer.link))
        else:
            out.append(Outgoing(_statustext(_INFO, "Rally points received"), peer.link))
        out.append(self._ack(peer, _ACCEPTED, mission_type))
        return out

    def _on_request_list(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        if self._uploads[mission_type] is not None:
            return [self._ack(peer, _DENIED, mission_type)]
        count = len(self._items[mission_type])
        return [Outgoing(
            mavlink.MAVLink_mission_count_message(peer.sysid, peer.compid, count, mission_type),
            peer.link,
        )]

    def _on_request(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        if self._uploads[mission_type] is not None:
            return [self._ack(peer, _DENIED, mission_type)]
        seq = int(message.seq)
        stored = self._items[mission_type]
        if mission_type == MISSION and seq == 0:
            item: StoredItem = self._home  # always readable, even from an empty mission
        elif seq < len(stored):
            item = stored[seq]
        else:
            # Tell the ground station the real size, then refuse.
            return [
                Outgoing(mavlink.MAVLink_mission_count_message(
                    peer.sysid, peer.compid, len(stored), mission_type), peer.link),
                self._ack(peer, _INVALID_SEQUENCE, mission_type),
            ]
        out: list[Outgoing] = []
        if message.get_type() == "MISSION_REQUEST_INT":
            reply = item.to_item_int(seq, mission_type, peer.sysid, peer.compid)
        else:
            reply = item.to_item_float(seq, mission_type, peer.sysid, peer.compid)
            if not self._float_request_warned[mission_type]:
                self._float_request_warned[mission_type] = True
                out.append(Outgoing(
                    _statustext(_WARNING, "got MISSION_REQUEST; use MISSION_REQUEST_INT!"), None
                ))
        out.append(Outgoing(reply, peer.link))
        return out

    def _on_clear_all(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        return self._clear(mission_type, peer, now_s)

    def _clear(self, mission_type: int, peer: Peer, now_s: float) -> list[Outgoing]:
        denied = self._denied_if_other_uploader(mission_type, peer)
        if denied is not None:
            return denied
        if mission_type == MISSION and self.mission_running:
            return [self._ack(peer, _ERROR, mission_type)]
        if self._items[mission_type]:
            self._items[mission_type] = []
            self._changed()
        return [self._ack(peer, _ACCEPTED, mission_type)]

    def _on_ignored(
        self, message: MavMessage, mission_type: int, peer: Peer, now_s: float
    ) -> list[Outgoing]:
        # The ground station's ACK ending a download needs no answer; partial-list
        # downloads are not supported by ArduPilot and get none either.
        return []

    _HANDLERS: ClassVar[dict[str, Callable[[MissionServer, MavMessage, int, Peer, float],
                                           list[Outgoing]]]] = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_CLEAR_ALL": _on_clear_all,
        "MISSION_WRITE_PARTIAL_LIST": _on_write_partial,
        "MISSION_ACK": _on_ignored,
        "MISSION_REQUEST_PARTIAL_LIST": _on_ignored,
    }


def _fence_is_valid(items: list[StoredItem | None]) -> bool:
    """Polygon vertices come in runs of ``param1`` (at least 3) consecutive items."""
    i = 0
    vertex_commands = (
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    )
    while i < len(items):
        item = items[i]
        if item is None:
            return False
        if item.command in vertex_commands:
            n = int(item.params[0])
            run = items[i:i + n]
            if n < 3 or len(run) < n or any(
                r is None or r.command != item.command or int(r.params[0]) != n for r in run
            ):
                return False
            i += n
        else:
            i += 1
    return True


def fence_space_required(items: Sequence[StoredItem | None]) -> int:
    """``AC_PolyFence_loader::fence_storage_space_required()`` of a valid staged fence: a
    4-byte header, per polygon 1 byte of type, 1 of count and 8 per vertex, per circle 13, for
    the return point 9. (ArduPilot then writes a 1-byte end marker its check does not count: a
    fence of exactly the storage's size passes, and ArduPilot SITL stops answering; not
    modelled.)"""
    total = 4
    i = 0
    while i < len(items):
        item = items[i]
        assert item is not None
        if item.command in (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                            mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = int(item.params[0])
            total += 2 + 8 * n
            i += n
            continue
        total += 13 if item.command in (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                                        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION) else 9
        i += 1
    return total
