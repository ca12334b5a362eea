"""How much fence an ArduPilot vehicle holds, and how much of it a fence needs.

ArduPilot keeps the fence in its own storage area (``libraries/AC_Fence/AC_PolyFence_loader.cpp``)
and refuses a fence that does not fit it in two places:

- ``MissionItemProtocol::handle_mission_count`` (``libraries/GCS_MAVLink/MissionItemProtocol.cpp``)
  answers a ``MISSION_COUNT`` above ``AC_PolyFence_loader::max_items()`` with ``MISSION_ACK``
  ``MAV_MISSION_NO_SPACE`` and the STATUSTEXT "Only 84 items are supported"; ``max_items()``
  is the storage's size over 8 (``sizeof(Vector2l)``, one vertex), whatever the items are;
- ``AC_PolyFence_loader::write_fence``, once every item has arrived, refuses a fence whose
  ``fence_storage_space_required()`` exceeds the storage, with the STATUSTEXT "Fence exceeds
  storage size" and ``MAV_MISSION_ERROR`` (``MissionItemProtocol_Fence::complete``). That size
  is a 4-byte header, then per polygon 1 byte of type, 1 of vertex count and 8 per vertex
  (latitude and longitude as 32-bit integers), per circle 1 + 12 (the radius a 32-bit float),
  and for the return point 1 + 8.

``write_fence`` then writes one more byte after the items: the end-of-storage marker
(``write_eos_to_storage``). Its check does not count it, so a fence of exactly the storage's
size passes and its marker lands past the end; ArduPilot Rover SITL stops answering then. So
:func:`fence_storage_bytes` counts the marker, and a fence fits when that is at most the
storage: one byte less than ArduPilot's own check lets through.

The storage (``libraries/StorageManager/StorageManager.cpp``, the layout of a non-Copter
vehicle) is 672 bytes (160 + 256 + 256) on boards with 16 kB of storage or more, SITL and
Pixhawk-class boards among them: 84 items. Boards with 8 kB have 416 (52 items), smaller ones
160 (20 items). ``BRD_SD_FENCE`` (``AP_BoardConfig``, kB; a reboot applies it) moves the fence
to ``fence.stg`` on the SD card, that many kB (at most 65535 bytes,
``StorageAccess::attach_file``), on boards built with SD card storage.

Pure: arithmetic on values, no I/O.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from rover_nfs.mission.fence import Fence

__all__ = [
    "ARDUPILOT_FENCE_STORAGE_BYTES",
    "BYTES_PER_FENCE_ITEM",
    "CIRCLE_BYTES",
    "SD_FENCE_PARAM",
    "FenceCapacity",
    "ardupilot_space_required",
    "fence_item_count",
    "fence_storage_bytes",
    "polygon_bytes",
]

#: The fence storage of SITL and Pixhawk-class boards (StorageManager's layout: 160 + 256 + 256).
ARDUPILOT_FENCE_STORAGE_BYTES = 672
#: ``max_items()`` is the storage's size over this (``sizeof(Vector2l)``).
BYTES_PER_FENCE_ITEM = 8
#: The parameter that moves the fence to the SD card: its size in kB (0: the board's storage).
SD_FENCE_PARAM = "BRD_SD_FENCE"
#: ``StorageAccess::attach_file`` takes at most this many bytes of a file.
_SD_FENCE_MAX_BYTES = 0xFFFF

_HEADER_BYTES = 4  # the format's magic and three zero bytes
_END_MARKER_BYTES = 1  # END_OF_STORAGE after the last item
#: A circle's bytes: type, latitude, longitude, radius.
CIRCLE_BYTES = 1 + 12
_RETURN_POINT_BYTES = 1 + 8  # type, latitude, longitude


def polygon_bytes(vertex_count: int) -> int:
    """Bytes a polygon of ``vertex_count`` vertices takes: type, count, 8 per vertex."""
    return 2 + 8 * vertex_count


def ardupilot_space_required(fence: Fence) -> int:
    """``AC_PolyFence_loader::fence_storage_space_required()`` of ``fence``: what ArduPilot
    compares with its storage before writing (it refuses more, not equal).

    >>> from rover_nfs.mission.fence import FenceCircle, FencePolygon
    >>> square = FencePolygon(((0.0, 0.0), (0.0, 1e-4), (1e-4, 1e-4), (1e-4, 0.0)),
    ...                       inclusion=True)
    >>> ardupilot_space_required(Fence((square,), (FenceCircle((0.0, 0.0), 5.0, False),)))
    51
    """
    total = _HEADER_BYTES
    total += sum(polygon_bytes(len(p.vertices)) for p in fence.polygons)
    total += CIRCLE_BYTES * len(fence.circles)
    if fence.return_point is not None:
        total += _RETURN_POINT_BYTES
    return total


def fence_storage_bytes(fence: Fence) -> int:
    """Bytes ``fence`` takes in ArduPilot's fence storage, its end-of-storage marker included
    (see the module docstring): it fits when this is at most the storage's size."""
    return ardupilot_space_required(fence) + _END_MARKER_BYTES


def fence_item_count(fence: Fence) -> int:
    """Mission items ``fence`` uploads as (``len(fence.to_mission())``): one per polygon
    vertex, one per circle, one for the return point."""
    return fence.vertex_count + len(fence.circles) + (fence.return_point is not None)


@dataclass(frozen=True)
class FenceCapacity:
    """What a vehicle's fence storage holds: ``items`` (``max_items()``), ``storage_bytes``,
    and ``source``, which says where the figures come from (for messages).

    >>> FenceCapacity.ardupilot_default()
    FenceCapacity(items=84, storage_bytes=672, source="ArduPilot's fence storage")
    >>> FenceCapacity.from_params({"BRD_SD_FENCE": 2.0}).items
    256
    """

    items: int
    storage_bytes: int
    source: str = "ArduPilot's fence storage"

    @classmethod
    def of_storage(cls, storage_bytes: int, source: str) -> FenceCapacity:
        """The capacity of a storage area of ``storage_bytes`` (``max_items()`` from it)."""
        return cls(storage_bytes // BYTES_PER_FENCE_ITEM, storage_bytes, source)

    @classmethod
    def ardupilot_default(cls) -> FenceCapacity:
        """SITL's and a Pixhawk-class board's: 672 bytes, 84 items."""
        return cls.of_storage(ARDUPILOT_FENCE_STORAGE_BYTES, "ArduPilot's fence storage")

    @classmethod
    def from_params(cls, params: Mapping[str, float | None]) -> FenceCapacity:
        """The capacity a vehicle with these parameters has: ``BRD_SD_FENCE`` kB on its SD
        card when that is above 0, else :meth:`ardupilot_default` (a vehicle without the
        parameter, or that did not say, is taken as a Pixhawk-class board).

        ``BRD_SD_FENCE`` takes effect at boot: a value set since is taken as in force.
        """
        kb = params.get(SD_FENCE_PARAM)
        if kb is None or not kb > 0:
            return cls.ardupilot_default()
        storage = min(int(kb) * 1024, _SD_FENCE_MAX_BYTES)
        return cls.of_storage(storage, f"{SD_FENCE_PARAM} {int(kb)} kB on the SD card")

    def describe(self) -> str:
        """``672 bytes, 84 items (ArduPilot's fence storage)``."""
        return f"{self.storage_bytes} bytes, {self.items} items ({self.source})"

    def fits(self, fence: Fence) -> bool:
        """True when ArduPilot stores ``fence`` (both of its checks, and room for the end
        marker)."""
        return (fence_item_count(fence) <= self.items
                and fence_storage_bytes(fence) <= self.storage_bytes)

    def needs(self, fence: Fence) -> str:
        """``needs 700 bytes and 86 items``: what ``fence`` takes, for messages."""
        return (f"needs {fence_storage_bytes(fence)} bytes and {fence_item_count(fence)} "
                "items")
