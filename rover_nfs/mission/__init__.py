"""Missions, fences and rally points: the values uploaded to a vehicle, and their files.

Layout:

- :mod:`~rover_nfs.mission.model`: ``MissionItem`` and ``Mission`` (wire rounding, content hash).
- :mod:`~rover_nfs.mission.fence`: ``Fence`` (polygons, circles, return point) and ``Rally``,
  and their encoding as mission items.
- :mod:`~rover_nfs.mission.build`: ``route_to_mission`` and ``map_to_fence`` (with ArduPilot's
  fence limits); :mod:`~rover_nfs.mission.fence_capacity`: what a fence needs of ArduPilot's
  fence storage and what a vehicle holds (``FenceCapacity``);
  :mod:`~rover_nfs.mission.fence_fit`: a map's fence simplified within the clearance's slack
  until it fits (``fit_map_fence``).
- :mod:`~rover_nfs.mission.waypoints_file`, :mod:`~rover_nfs.mission.plan_file`,
  :mod:`~rover_nfs.mission.geojson_export`: the file formats, as pure functions on text
  (``loads_*``/``dumps_*``) and dicts (``parse_*``/``dump_*``) plus thin load/save wrappers
  (the only code here that touches files; every ``save_*`` takes the object, then the path);
  :mod:`~rover_nfs.mission.files`: any of them, read by content, written by extension.
- :mod:`~rover_nfs.mission.through`: ``route_mission_through``, a mission the user already has
  routed around a map's obstacles (items kept, waypoints inserted, jumps renumbered).
- :mod:`~rover_nfs.mission.speed`: the speeds a ``DO_CHANGE_SPEED`` may ask Rover for.
- :mod:`~rover_nfs.mission.verify`: sent-versus-read-back comparison with the right tolerances.
"""

from rover_nfs.mission.build import fit_map_fence, map_to_fence, route_to_mission
from rover_nfs.mission.errors import FenceError, MissionError, VerifyError
from rover_nfs.mission.fence import (
    Fence,
    FenceCircle,
    FenceItem,
    FencePolygon,
    FenceReturnPoint,
    Rally,
    RallyPoint,
)
from rover_nfs.mission.fence_capacity import FenceCapacity
from rover_nfs.mission.fence_fit import FittedFence
from rover_nfs.mission.files import load_mission_file, save_mission_file
from rover_nfs.mission.model import (
    Command,
    Frame,
    Mission,
    MissionItem,
    MissionType,
    degrees_to_e7,
    e7_to_degrees,
    frames_equivalent,
)
from rover_nfs.mission.plan_file import (
    Plan,
    dump_plan,
    dumps_plan,
    load_plan,
    loads_plan,
    parse_plan,
    save_plan,
)
from rover_nfs.mission.through import Insertion, ThroughResult, route_mission_through
from rover_nfs.mission.verify import Difference, first_difference, verify
from rover_nfs.mission.waypoints_file import (
    dumps_waypoints,
    load_waypoints,
    loads_waypoints,
    save_waypoints,
)

__all__ = [
    "Command",
    "Difference",
    "Fence",
    "FenceCapacity",
    "FenceCircle",
    "FenceError",
    "FenceItem",
    "FencePolygon",
    "FenceReturnPoint",
    "FittedFence",
    "Frame",
    "Insertion",
    "Mission",
    "MissionError",
    "MissionItem",
    "MissionType",
    "Plan",
    "Rally",
    "RallyPoint",
    "ThroughResult",
    "VerifyError",
    "degrees_to_e7",
    "dump_plan",
    "dumps_plan",
    "dumps_waypoints",
    "e7_to_degrees",
    "first_difference",
    "fit_map_fence",
    "frames_equivalent",
    "load_mission_file",
    "load_plan",
    "load_waypoints",
    "loads_plan",
    "loads_waypoints",
    "map_to_fence",
    "parse_plan",
    "route_mission_through",
    "route_to_mission",
    "save_mission_file",
    "save_plan",
    "save_waypoints",
    "verify",
]
