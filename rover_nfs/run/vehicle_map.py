"""The map a vehicle holds: its fence and rally points, downloaded on the link, with its home
as the origin (``vehicle:`` as a command's MAP).

:func:`read_vehicle_map` downloads the fence (mission type 1) and the rally points (type 2)
with the link's verified transfers (MAVFTP's ``fence.dat``/``rally.dat`` where the vehicle
offers it, else the mission protocol: :meth:`~rover_nfs.link.VehicleLink.download`), asks for
home (``HOME_POSITION``) and reads ``FENCE_OPTIONS``, whose bit 1 (``INCLUSION_UNION``) lets
the vehicle stand in any one of its inclusion zones instead of in all of them.
:func:`fence_map` turns what was read into a :class:`~rover_nfs.maps.model.Map`, and is pure:

- by the one rule of fences (:func:`~rover_nfs.maps.fence_map.fence_to_map`): the inclusion
  zones are the boundary (several: their intersection, or with ``INCLUSION_UNION`` their
  union), each exclusion polygon an obstacle ``exclusion-polygon-N`` and each exclusion circle
  an obstacle ``exclusion-circle-N`` that keeps its circle;
- home is the origin and the start (a vehicle that reports no home: the centre of the fence's
  bounding box is the origin, and the map has no start);
- the zones are read as drawn: a fence on a vehicle carries no word of any clearance already
  in it, so a route keeps the whole clearance from each zone. A fence rover-nfs uploaded
  (each obstacle grown by the clearance) is then kept away from by the clearance again: the
  route is further from the real obstacle than asked, never closer;
- rally points and the fence's return point are places to go, not zones: they are no part of
  the map (its notes give them; ``run`` checks RTL's straight lines to them).

The map's notes say where it came from (``the fence on tcp:..., 3 zones, downloaded ...``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from datetime import UTC, datetime

from rover_nfs.errors import MapError
from rover_nfs.geodesy import GeoOrigin
from rover_nfs.link import TransferMethod, VehicleLink
from rover_nfs.maps.fence_map import fence_to_map
from rover_nfs.maps.model import Map
from rover_nfs.mission.fence import Fence, Rally
from rover_nfs.mission.model import MissionType
from rover_nfs.protocol.errors import VehicleRejectedError
from rover_nfs.run.params import read_params_if_present
from rover_nfs.run.vehicle_safety import HomeWait

__all__ = ["FENCE_OPTION_INCLUSION_UNION", "VEHICLE_MAP", "VehicleMap", "fence_map",
           "is_vehicle_map", "read_home_position", "read_vehicle_map"]

#: The MAP that names the vehicle's own fence.
VEHICLE_MAP = "vehicle:"
#: ``FENCE_OPTIONS`` bit 1 (AC_Fence ``INCLUSION_UNION``): inside any inclusion zone is inside.
FENCE_OPTION_INCLUSION_UNION = 1 << 1

LatLonAlt = tuple[float, float, float]


def is_vehicle_map(text: str) -> bool:
    """Whether a MAP argument names the vehicle's own fence (``vehicle:``, any case)."""
    return text.strip().lower() == VEHICLE_MAP


@dataclass(frozen=True)
class VehicleMap:
    """What :func:`read_vehicle_map` read, and the map made of it."""

    map: Map
    fence: Fence
    rally: Rally
    home: LatLonAlt | None
    inclusion_union: bool


def _zones_words(fence: Fence) -> str:
    count = len(fence.polygons) + len(fence.circles)
    return f"{count} zone{'s' if count != 1 else ''}"


def fence_map(fence: Fence, *, rally: Rally | None = None, home: LatLonAlt | None = None,
              inclusion_union: bool = False, where: str = "the vehicle",
              downloaded: str | None = None) -> Map:
    """The map of a vehicle's ``fence`` (see the module docstring), by the one rule of fences
    (:func:`~rover_nfs.maps.fence_map.fence_to_map`), with ``home`` (lat_deg, lon_deg, AMSL
    alt_m) as its origin and start. ``where`` names the vehicle's connection and ``downloaded``
    when (and how) the fence was read, for the map's notes.

    Raises
    ------
    MapError
        For a fence without zones (no map in it, with what to do), and as
        :func:`~rover_nfs.maps.fence_map.fence_to_map` (inclusion zones that make no one
        boundary, a self-intersecting polygon).
    """
    if not fence.polygons and not fence.circles:
        raise MapError(
            f"{where} holds no fence (no inclusion or exclusion zone), so there is no map on it: "
            "upload one first (rover-nfs upload MISSION --connect URL --fence-map MAP, or draw "
            "it in QGroundControl or Mission Planner and write it to the vehicle), or give a "
            "map file as MAP", source=VEHICLE_MAP)
    try:
        read = fence_to_map(fence, origin=None if home is None else GeoOrigin(*home),
                            rally=rally, inclusion_union=inclusion_union,
                            origin_source="the vehicle's home (HOME_POSITION)")
    except MapError as error:
        raise error.with_source(VEHICLE_MAP) from None
    notes = [f"the map is the fence on {where}, {_zones_words(fence)}"
             + (f", downloaded {downloaded}" if downloaded else ""),
             "its zones are read as drawn (a fence says nothing of a clearance already in it): "
             "the route keeps the whole clearance from each"]
    if home is None:
        notes.append("the vehicle reported no home: the origin is the centre of its fence, and "
                     "the map has no start")
    # Home is the origin, so the start is local (0, 0) exactly.
    located = read.with_endpoints((0.0, 0.0), start_source="the vehicle's home") if (
        home is not None) else read
    return dataclasses.replace(located, name=f"the fence on {where}",
                               notes=(*notes, *read.notes))


def read_home_position(link: VehicleLink, *, timeout_s: float = 3.0) -> LatLonAlt | None:
    """The vehicle's home (lat_deg, lon_deg, AMSL alt_m) from ``HOME_POSITION``, asked for;
    ``None`` when it reports none within ``timeout_s``."""
    wait = HomeWait((link.vehicle.system_id, link.vehicle.component_id), now_s=link.clock(),
                    timeout_s=timeout_s)
    link.run(wait)
    return None if wait.result is None else (*wait.result, wait.alt_m or 0.0)


def read_vehicle_map(link: VehicleLink, *,
                     transfer: TransferMethod | str = TransferMethod.AUTO,
                     home_timeout_s: float = 3.0) -> VehicleMap:
    """The map the vehicle on ``link`` holds (see the module docstring), read now.

    Raises
    ------
    MapError
        As :func:`fence_map` (a vehicle without a fence above all).
    LinkError, TransferError
        When the vehicle cannot be read: a lost link, a vehicle that refuses to give its fence
        (built without fences).
    """
    # Asked with a parameter every fence has: a vehicle silent about FENCE_OPTIONS alone could
    # be one that lacks it (older firmware) or one that answers nothing.
    options = read_params_if_present(link, ["FENCE_ENABLE", "FENCE_OPTIONS"])["FENCE_OPTIONS"]
    fence = Fence.from_mission(link.download(MissionType.FENCE, transfer=transfer))
    how = link.last_transfer
    try:
        rally = Rally.from_mission(link.download(MissionType.RALLY, transfer=transfer))
    except VehicleRejectedError:
        rally = Rally()  # a vehicle built without rally points: none to count
    downloaded = f"{datetime.now(UTC):%Y-%m-%d %H:%M:%S} UTC by {how}"
    home = read_home_position(link, timeout_s=home_timeout_s)
    union = options is not None and bool(int(options) & FENCE_OPTION_INCLUSION_UNION)
    map_ = fence_map(fence, rally=rally, home=home, inclusion_union=union, where=link.url,
                     downloaded=downloaded)
    return VehicleMap(map_, fence, rally, home, union)
