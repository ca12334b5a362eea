"""Obstacles a file holds already grown by a clearance: how rover-nfs marks them, and how the
readers give them their :attr:`~rover_nfs.maps.model.Obstacle.inflated_m`.

rover-nfs writes obstacles grown by the clearance wherever it writes a fence (``mission
--fence``: the ``.plan``'s geofence, the GeoJSON export's fence features). Such a file says
so, and reading it back as a map gives each grown obstacle ``inflated_m``, so that planning
grows it only by what is left of a clearance (:meth:`Obstacle.margin_m
<rover_nfs.maps.model.Obstacle.margin_m>`), not twice:

- a ``.plan``: ``"roverNfsClearance_m": 1.5`` in its ``geoFence`` (:data:`PLAN_KEY`), for all
  of its exclusion zones (QGroundControl ignores a geoFence key it does not know);
- GeoJSON: ``"clearance_m": 1.5`` in the properties of each grown feature
  (:data:`GEOJSON_PROPERTY`).

A file without the mark is read as drawn. A fence read from a vehicle has no mark either (the
vehicle keeps none), so a fence rover-nfs uploaded is kept away from by the clearance again:
further from the real obstacle than asked, never closer.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from rover_nfs.errors import MapError
from rover_nfs.maps.model import Map
from rover_nfs.text import short_number

__all__ = ["GEOJSON_PROPERTY", "PLAN_KEY", "held_note", "read_mark", "with_plan_mark"]

#: The ``.plan`` geoFence key: metres of clearance every exclusion zone already holds.
PLAN_KEY = "roverNfsClearance_m"
#: The GeoJSON property: metres of clearance the feature's polygon (or circle) already holds.
GEOJSON_PROPERTY = "clearance_m"


def read_mark(container: Mapping[str, object], key: str, path: str) -> float | None:
    """The metres ``container[key]`` says (``None``: no mark), checked: a number >= 0."""
    if key not in container:
        return None
    value = container[key]
    if (not isinstance(value, (int, float)) or isinstance(value, bool)
            or not math.isfinite(value) or value < 0):
        raise MapError("expected the metres of clearance already held, a number >= 0",
                       field=f"{path}.{key}" if path else key, value=value)
    return float(value)


def held_note(clearance_m: float, count: int, of: int) -> str:
    """The map's note for obstacles read with ``inflated_m``."""
    which = "obstacles" if count == of else f"{count} of {of} obstacles"
    return (f"{which} already hold {short_number(clearance_m)} m of clearance (written so by "
            "rover-nfs): planning grows them only by what a clearance asks beyond that")


def with_plan_mark(map_: Map, geofence: object) -> Map:
    """``map_`` read from a ``.plan`` whose decoded ``geoFence`` is ``geofence``: with its
    obstacles' ``inflated_m`` set when the fence carries :data:`PLAN_KEY`."""
    if not isinstance(geofence, dict):
        return map_
    held_m = read_mark(geofence, PLAN_KEY, "geoFence")
    if held_m is None or not map_.obstacles:
        return map_
    obstacles = tuple(dataclasses.replace(o, inflated_m=held_m) for o in map_.obstacles)
    return dataclasses.replace(map_, obstacles=obstacles, notes=(
        *map_.notes, held_note(held_m, len(obstacles), len(obstacles))))
