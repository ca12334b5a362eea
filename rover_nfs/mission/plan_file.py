"""QGroundControl's ``.plan`` JSON format: mission, geofence and rally points in one file.

Follows QGroundControl's documented schema (file ``version`` 1, ``fileType`` ``"Plan"``):

- ``mission`` (version 2): ``items`` as ``SimpleItem`` objects (``autoContinue``, ``command``,
  ``doJumpId``, ``frame``, ``params`` = param1..4, latitude, longitude, altitude, NaN as
  ``null``), ``plannedHomePosition`` = [lat, lon, AMSL alt], ``firmwareType``
  (``MAV_AUTOPILOT``), ``vehicleType`` (``MAV_TYPE``), ``cruiseSpeed``, ``hoverSpeed``,
  ``globalPlanAltitudeMode``. Home is not among the items: a mission whose seq 0 is home
  (``home_seq0``) has it written as ``plannedHomePosition``, and reading a plan back puts it
  at seq 0 again. Frames are written as ``MISSION_ITEM`` has them (3, not its ``_INT`` twin 6),
  as QGroundControl writes them; both mean the same to a vehicle.
- ``geoFence`` (version 2): ``polygons`` ({``inclusion``, ``polygon`` = [[lat, lon], ...],
  ``version`` 1}), ``circles`` ({``circle`` = {``center``, ``radius``}, ``inclusion``,
  ``version`` 1}), optional ``breachReturn`` = [lat, lon, alt]. (QGroundControl's loader
  accepts only version 1 for the polygon and circle objects.)
  A fence whose exclusion zones rover-nfs grew by the clearance (:attr:`Fence.clearance_m
  <rover_nfs.mission.fence.Fence.clearance_m>`) has ``roverNfsClearance_m`` too, the metres
  they hold (:data:`CLEARANCE_KEY`): QGroundControl ignores a geoFence key it does not know,
  and :mod:`rover_nfs.maps.qgc_plan` reads the plan as a map without growing them again.
- ``rallyPoints`` (version 2): ``points`` = [[lat, lon, alt above home], ...].

Complex items (surveys, corridor scans) are QGroundControl's own and are refused on reading.
:func:`dump_plan` / :func:`parse_plan` (decoded JSON) and :func:`dumps_plan` /
:func:`loads_plan` (text) are pure, named as :mod:`json` names them; :func:`save_plan` /
:func:`load_plan` are the file wrappers.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any

from rover_nfs.errors import InputError
from rover_nfs.maps.inflated import PLAN_KEY
from rover_nfs.maps.io import check_save_order, read_text_file, write_text_file
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.fence import (
    Fence,
    FenceCircle,
    FencePolygon,
    FenceReturnPoint,
    Rally,
    RallyPoint,
)
from rover_nfs.mission.model import Command, Frame, Mission, MissionItem, MissionType

__all__ = ["CLEARANCE_KEY", "Plan", "dump_plan", "dumps_plan", "load_plan", "loads_plan",
           "parse_plan", "save_plan"]

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_GROUND_ROVER = 10
#: The geoFence key that says how many metres of clearance its exclusion zones already hold
#: (:mod:`rover_nfs.maps.inflated`).
CLEARANCE_KEY = PLAN_KEY
#: ArduPilot Rover's default ``WP_SPEED`` (m/s), written when the mission sets no speed.
_DEFAULT_SPEED_M_S = 2.0
#: QGroundControl's "relative to home" plan-wide altitude mode.
_ALTITUDE_MODE_RELATIVE = 1
_TO_ITEM_FRAME: dict[int, int] = {Frame.GLOBAL_INT: Frame.GLOBAL, Frame.GLOBAL_RELATIVE_ALT_INT:
                  Frame.GLOBAL_RELATIVE_ALT, Frame.GLOBAL_TERRAIN_ALT_INT:
                  Frame.GLOBAL_TERRAIN_ALT}

LatLonAlt = tuple[float, float, float]
#: What the file wrappers' errors call the file.
_WHAT = "plan file (QGroundControl .plan)"


@dataclass(frozen=True)
class Plan:
    """What a ``.plan`` file holds.

    ``planned_home`` (lat_deg, lon_deg, AMSL alt_m) is written as ``plannedHomePosition`` when
    the mission has no home item; when it has one, the home item is used.
    """

    mission: Mission
    fence: Fence | None = None
    rally: Rally | None = None
    planned_home: LatLonAlt | None = None


def _json_number(value: float) -> float | None:
    return None if math.isnan(value) else value


def _planned_home(plan: Plan) -> list[float]:
    mission = plan.mission
    if mission.home_seq0:
        home = mission.items[0]
        return [home.lat_deg, home.lon_deg, home.alt_m]
    if plan.planned_home is not None:
        return list(plan.planned_home)
    for item in mission.items:  # QGroundControl's own fallback: the first position
        if item.is_global:
            return [item.lat_deg, item.lon_deg, 0.0]
    return [0.0, 0.0, 0.0]


def dump_plan(
    plan: Plan,
    *,
    firmware_type: int = MAV_AUTOPILOT_ARDUPILOTMEGA,
    vehicle_type: int = MAV_TYPE_GROUND_ROVER,
) -> dict[str, Any]:
    """The plan as the JSON object QGroundControl reads (keys as its schema documents)."""
    if plan.mission.mission_type != MissionType.MISSION:
        raise MissionError("a plan's mission must be of the flight-plan type")
    # The plan-wide speed is the mission's first DO_CHANGE_SPEED, if it has one.
    speeds = [i.param2 for i in plan.mission.items
              if i.command == Command.DO_CHANGE_SPEED and i.param2 > 0]
    speed_m_s = speeds[0] if speeds else _DEFAULT_SPEED_M_S
    items = []
    for jump_id, item in enumerate(plan.mission.waypoints, start=1):
        items.append({
            "autoContinue": item.autocontinue,
            "command": item.command,
            "doJumpId": jump_id,
            "frame": int(_TO_ITEM_FRAME.get(item.frame, item.frame)),
            "params": [_json_number(v) for v in (item.param1, item.param2, item.param3,
                                                 item.param4, item.lat_deg, item.lon_deg,
                                                 item.alt_m)],
            "type": "SimpleItem",
        })
    fence = plan.fence or Fence()
    geofence: dict[str, Any] = {
        "circles": [
            {"circle": {"center": list(c.center), "radius": c.radius_m},
             "inclusion": c.inclusion, "version": 1}
            for c in fence.circles
        ],
        "polygons": [
            {"inclusion": p.inclusion, "polygon": [list(v) for v in p.vertices], "version": 1}
            for p in fence.polygons
        ],
        "version": 2,
    }
    if fence.return_point is not None:
        rp = fence.return_point
        geofence["breachReturn"] = [rp.lat_deg, rp.lon_deg, rp.alt_m]
    if fence.clearance_m is not None:
        # QGroundControl checks only the geoFence keys it knows (JsonHelper::validateKeys):
        # this one it leaves alone, and rover-nfs reads it back (maps.qgc_plan).
        geofence[CLEARANCE_KEY] = fence.clearance_m
    rally = plan.rally or Rally()
    return {
        "fileType": "Plan",
        "geoFence": geofence,
        "groundStation": "rover-nfs",
        "mission": {
            "cruiseSpeed": speed_m_s,
            "firmwareType": firmware_type,
            "globalPlanAltitudeMode": _ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": speed_m_s,
            "items": items,
            "plannedHomePosition": _planned_home(plan),
            "vehicleType": vehicle_type,
            "version": 2,
        },
        "rallyPoints": {
            "points": [[p.lat_deg, p.lon_deg, p.alt_m] for p in rally.points],
            "version": 2,
        },
        "version": 1,
    }


def dumps_plan(plan: Plan, **options: int) -> str:
    """The plan as ``.plan`` text (see :func:`dump_plan` for ``options``)."""
    return json.dumps(dump_plan(plan, **options), indent=4, allow_nan=False) + "\n"


# -- reading ----------------------------------------------------------------------------------

def _get(obj: Any, key: str, kind: type | tuple[type, ...], path: str, *,
         required: bool = True) -> Any:
    if not isinstance(obj, dict):
        raise MissionError("expected an object", field=path)
    if key not in obj:
        if required:
            raise MissionError("missing key", field=f"{path}.{key}" if path else key)
        return None
    value = obj[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and bool not in (
            kind if isinstance(kind, tuple) else (kind,))):
        raise MissionError("wrong type", field=f"{path}.{key}" if path else key, value=value)
    return value


def _number(value: Any, path: str, *, nullable: bool = False) -> float:
    if value is None and nullable:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MissionError("expected a number", field=path, value=value)
    return float(value)


def _coordinate(value: Any, path: str, size: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != size:
        raise MissionError(f"expected [{', '.join(['lat', 'lon', 'alt'][:size])}]", field=path,
                           value=value)
    return tuple(_number(v, f"{path}[{i}]") for i, v in enumerate(value))


def _version(obj: Any, path: str, expected: int) -> None:
    version = _get(obj, "version", int, path)
    if version != expected:
        raise MissionError(f"only version {expected} is supported",
                           field=f"{path}.version" if path else "version", value=version)


def _simple_item(obj: Any, path: str) -> MissionItem:
    kind = _get(obj, "type", str, path)
    if kind != "SimpleItem":
        raise MissionError("only SimpleItem mission items are supported (complex items such "
                           "as surveys are QGroundControl's own)", field=f"{path}.type",
                           value=kind)
    params = _get(obj, "params", list, path)
    if len(params) != 7:
        raise MissionError("params must hold 7 values", field=f"{path}.params",
                           value=len(params))
    values = [_number(v, f"{path}.params[{i}]", nullable=True) for i, v in enumerate(params)]
    try:
        return MissionItem(
            command=_get(obj, "command", int, path),
            frame=_get(obj, "frame", int, path),
            param1=values[0], param2=values[1], param3=values[2], param4=values[3],
            lat_deg=values[4], lon_deg=values[5], alt_m=values[6],
            autocontinue=_get(obj, "autoContinue", bool, path),
        )
    except MissionError as error:
        if error.field and error.field.startswith(path):
            raise
        raise MissionError(error.reason, field=f"{path}.{error.field or 'params'}") from None


def _fence(obj: Any) -> Fence:
    path = "geoFence"
    _version(obj, path, 2)
    polygons = []
    for i, poly in enumerate(_get(obj, "polygons", list, path)):
        where = f"{path}.polygons[{i}]"
        _version(poly, where, 1)
        vertices = [_coordinate(v, f"{where}.polygon[{j}]", 2)
                    for j, v in enumerate(_get(poly, "polygon", list, where))]
        polygons.append(FencePolygon(tuple((v[0], v[1]) for v in vertices),
                                     inclusion=_get(poly, "inclusion", bool, where)))
    circles = []
    for i, circ in enumerate(_get(obj, "circles", list, path)):
        where = f"{path}.circles[{i}]"
        _version(circ, where, 1)
        body = _get(circ, "circle", dict, where)
        center = _coordinate(_get(body, "center", list, f"{where}.circle"),
                             f"{where}.circle.center", 2)
        radius = _number(_get(body, "radius", (int, float), f"{where}.circle"),
                         f"{where}.circle.radius")
        circles.append(FenceCircle((center[0], center[1]), radius,
                                   inclusion=_get(circ, "inclusion", bool, where)))
    return_point = None
    breach = _get(obj, "breachReturn", list, path, required=False)
    if breach is not None:
        lat, lon, alt = _coordinate(breach, f"{path}.breachReturn", 3)
        return_point = FenceReturnPoint(lat, lon, alt)
    clearance = _get(obj, CLEARANCE_KEY, (int, float), path, required=False)
    if clearance is not None and not (math.isfinite(clearance) and clearance >= 0):
        raise MissionError("expected metres >= 0", field=f"{path}.{CLEARANCE_KEY}",
                           value=clearance)
    return Fence(tuple(polygons), tuple(circles), return_point,
                 clearance_m=None if clearance is None else float(clearance))


def _rally(obj: Any) -> Rally:
    path = "rallyPoints"
    _version(obj, path, 2)
    points = []
    for i, point in enumerate(_get(obj, "points", list, path)):
        lat, lon, alt = _coordinate(point, f"{path}.points[{i}]", 3)
        points.append(RallyPoint(lat, lon, alt))
    return Rally(tuple(points))


def parse_plan(data: Any, *, home_seq0: bool = True) -> Plan:
    """A plan from decoded ``.plan`` JSON; errors name the offending key path.

    With ``home_seq0`` (ArduPilot) the mission gets ``plannedHomePosition`` as its seq-0 home
    item; without, the mission is the items alone and the position is kept as ``planned_home``.
    """
    if not isinstance(data, dict) or data.get("fileType") != "Plan":
        raise MissionError('not a plan file: fileType must be "Plan"', field="fileType",
                           value=data.get("fileType") if isinstance(data, dict) else data)
    _version(data, "", 1)
    mission_obj = _get(data, "mission", dict, "")
    _version(mission_obj, "mission", 2)
    lat, lon, alt = _coordinate(_get(mission_obj, "plannedHomePosition", list, "mission"),
                                "mission.plannedHomePosition", 3)
    items = [_simple_item(obj, f"mission.items[{i}]")
             for i, obj in enumerate(_get(mission_obj, "items", list, "mission"))]
    if home_seq0:
        home = MissionItem(command=Command.NAV_WAYPOINT, frame=Frame.GLOBAL, lat_deg=lat,
                           lon_deg=lon, alt_m=alt)
        mission = Mission((home, *items), MissionType.MISSION, home_seq0=True)
    else:
        mission = Mission(tuple(items), MissionType.MISSION)
    fence_obj = _get(data, "geoFence", dict, "", required=False)
    rally_obj = _get(data, "rallyPoints", dict, "", required=False)
    fence = _fence(fence_obj) if fence_obj is not None else None
    rally = _rally(rally_obj) if rally_obj is not None else None
    return Plan(mission, fence, rally, planned_home=(lat, lon, alt))


def loads_plan(text: str, *, source: str | None = None, home_seq0: bool = True) -> Plan:
    """A plan from ``.plan`` text (see :func:`parse_plan`)."""
    try:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise MissionError(f"not valid JSON: {error.msg}", line=error.lineno) from None
        return parse_plan(data, home_seq0=home_seq0)
    except InputError as error:
        raise (error.with_source(source) if source else error) from None


def load_plan(path: str | os.PathLike[str], *, home_seq0: bool = True) -> Plan:
    """Read a ``.plan`` file; a missing file, a folder or an unreadable one is a
    :class:`MissionError` naming it."""
    text = read_text_file(path, what=_WHAT, error=MissionError)
    return loads_plan(text, source=str(path), home_seq0=home_seq0)


def save_plan(plan: Plan, path: str | os.PathLike[str]) -> None:
    """Write ``plan`` to a ``.plan`` file: the plan first, then the path, as every
    ``save_*``."""
    check_save_order("save_plan", plan, Plan, path)
    write_text_file(path, dumps_plan(plan), what=_WHAT, error=MissionError)
