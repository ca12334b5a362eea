"""Missions, fences and rally points: the values uploaded to a vehicle, and their files.

Layout:

- :mod:`~rover_nfs.mission.model`: ``MissionItem`` and ``Mission`` (wire rounding, content hash).
- :mod:`~rover_nfs.mission.fence`: ``Fence`` (polygons, circles, return point) and ``Rally``,
  and their encoding as mission items.
- :mod:`~rover_nfs.mission.build`: ``route_to_mission`` and ``map_to_fence`` (with ArduPilot's
  fence limits).
- :mod:`~rover_nfs.mission.waypoints_file`, :mod:`~rover_nfs.mission.plan_file`,
  :mod:`~rover_nfs.mission.geojson_export`: the file formats, as pure functions on text and
  dicts plus thin load/save wrappers (the only code here that touches files).
- :mod:`~rover_nfs.mission.verify`: sent-versus-read-back comparison with the right tolerances.
"""

from rover_nfs.mission.build import map_to_fence, route_to_mission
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
from rover_nfs.mission.plan_file import Plan, dumps_plan, load_plan, loads_plan, save_plan
from rover_nfs.mission.verify import Difference, first_difference, verify
from rover_nfs.mission.waypoints_file import (
    dump_waypoints,
    load_waypoints,
    parse_waypoints,
    save_waypoints,
)

__all__ = [
    "Command",
    "Difference",
    "Fence",
    "FenceCircle",
    "FenceError",
    "FenceItem",
    "FencePolygon",
    "FenceReturnPoint",
    "Frame",
    "Mission",
    "MissionError",
    "MissionItem",
    "MissionType",
    "Plan",
    "Rally",
    "RallyPoint",
    "VerifyError",
    "degrees_to_e7",
    "dump_waypoints",
    "dumps_plan",
    "e7_to_degrees",
    "first_difference",
    "frames_equivalent",
    "load_plan",
    "load_waypoints",
    "loads_plan",
    "map_to_fence",
    "parse_waypoints",
    "route_to_mission",
    "save_plan",
    "save_waypoints",
    "verify",
]
