"""The vehicle's own safety state as a value, and the checks a run makes on it before arming.

:class:`VehicleSafety` holds what the vehicle would do on its own: the fence it holds and its
``FENCE_*`` parameters, its failsafes (``FS_*``), home and rally points (``RALLY_*``), read by
:mod:`rover_nfs.run.vehicle_safety`. :meth:`VehicleSafety.for_run` is the same state as the run
will leave it (the map's fence with ``--fence``, ``FENCE_ACTION``/``FS_ACTION`` 2 with
``--fence-action hold``/``--failsafe-action hold``), and :func:`check_before_arming` checks a
planned route against that, raising :class:`~rover_nfs.errors.UnsafeRunError` (exit code 12):

- a route the enabled fence would breach (:mod:`rover_nfs.run.fence_zones`), naming the zone
  and the route's first point outside it, with the fixes;
- with the map's fence replacing the vehicle's: a vehicle that stands outside it (ArduPilot
  would breach at once);
- a fence or failsafe action that drives a straight line (RTL) to home or a rally point
  through one of the map's obstacles from any point of the route
  (:mod:`rover_nfs.run.return_paths`).

A parameter the vehicle does not have is ``None`` (unknown); the checks then take the value
that makes them strictest (:data:`ASSUMED_WHEN_UNKNOWN`) and say so. Values of ArduPilot Rover
(Rover/Parameters.cpp, libraries/AC_Fence/AC_Fence.cpp, libraries/AP_Rally/AP_Rally.cpp).

Pure: no I/O, no clock.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

from shapely.geometry import LineString
from shapely.geometry import Point as ShapelyPoint

from rover_nfs.errors import UnsafeRunError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.model import Map
from rover_nfs.mission.fence import Fence, Rally
from rover_nfs.mission.fence_capacity import SD_FENCE_PARAM
from rover_nfs.run.fence_zones import Zone, first_breach, zones_of
from rover_nfs.run.position import describe_xy
from rover_nfs.run.return_paths import RallyRule, blocked_returns

__all__ = [
    "ASSUMED_WHEN_UNKNOWN",
    "FENCE_ACTIONS",
    "FS_ACTIONS",
    "HOLD_ACTION",
    "SAFETY_PARAMS",
    "VehicleSafety",
    "check_before_arming",
    "check_vehicle_in_zones",
    "vehicle_outside_fence",
]

Point = tuple[float, float]

#: The parameters read (``FS_THR_ENABLE`` is Rover's radio failsafe; some vehicles lack it;
#: ``BRD_SD_FENCE`` sizes the fence storage the map's fence must fit, boards without an SD
#: card lack it).
SAFETY_PARAMS = ("FENCE_ENABLE", "FENCE_TYPE", "FENCE_ACTION", "FENCE_RADIUS", "FENCE_MARGIN",
                 "FS_ACTION", "FS_GCS_ENABLE", "FS_TIMEOUT", "FS_THR_ENABLE",
                 "RALLY_INCL_HOME", "RALLY_LIMIT_KM", SD_FENCE_PARAM)

#: Rover's ``FENCE_ACTION`` values (AC_Fence.cpp, ``@Values{Rover}``).
FENCE_ACTIONS = {0: "Report only", 1: "RTL or Hold", 2: "Hold", 3: "SmartRTL or RTL or Hold",
                 4: "SmartRTL or Hold", 5: "Terminate", 6: "Loiter or Hold"}
#: Rover's ``FS_ACTION`` values (Rover/Parameters.cpp).
FS_ACTIONS = {0: "Nothing", 1: "RTL", 2: "Hold", 3: "SmartRTL or RTL", 4: "SmartRTL or Hold",
              5: "Terminate", 6: "Loiter or Hold"}
#: Actions that may end in RTL's straight line (SmartRTL falls back to RTL when it has no
#: recorded path, as right after arming).
_STRAIGHT_LINE_ACTIONS = frozenset({1, 3})
#: The stopping action of both parameters, which ``--fence-action hold`` and
#: ``--failsafe-action hold`` set for the run.
HOLD_ACTION = 2

#: A parameter the vehicle lacks is taken as this: a straight-line action and failsafes on
#: (strictest), ArduPilot Rover's defaults where strictness does not hang on the value.
ASSUMED_WHEN_UNKNOWN: Mapping[str, float] = MappingProxyType({
    "FENCE_TYPE": 6.0, "FENCE_ACTION": 1.0, "FENCE_RADIUS": 300.0, "FENCE_MARGIN": 2.0,
    "FS_ACTION": 1.0, "FS_GCS_ENABLE": 1.0, "FS_TIMEOUT": 5.0, "FS_THR_ENABLE": 1.0,
    "RALLY_INCL_HOME": 1.0, "RALLY_LIMIT_KM": 0.5,
})

#: How many blocked obstacles a refusal names (the rest are counted).
_OBSTACLES_SHOWN = 3

_FENCE_TYPE_CIRCLE = 2  # bit 1: FENCE_RADIUS around home
_FENCE_TYPE_POLYGON = 4  # bit 2: the inclusion/exclusion polygons and circles uploaded


def _g(value: float) -> str:
    return f"{value:g}"


@dataclass(frozen=True)
class VehicleSafety:
    """What the vehicle would do on its own: ``params`` (each of :data:`SAFETY_PARAMS`,
    ``None`` when it does not have it), the ``fence`` and ``rally`` points it holds, ``home``
    (lat_deg, lon_deg; ``None``: not reported). ``changes`` says, in words, what the run
    changes (empty for the state as read); ``fence_from_map``: the fence is the map's;
    ``notes`` what could not be read."""

    params: Mapping[str, float | None] = field(default_factory=dict)
    fence: Fence = field(default_factory=Fence)
    rally: Rally = field(default_factory=Rally)
    home: tuple[float, float] | None = None
    changes: tuple[str, ...] = ()
    fence_from_map: bool = False
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    # -- values --------------------------------------------------------------------------------

    def value(self, name: str) -> float | None:
        """The vehicle's value of ``name`` (``None``: it does not have it, or it was not read)."""
        return self.params.get(name)

    def assumed(self, name: str) -> float:
        """The value the checks use: the vehicle's, or :data:`ASSUMED_WHEN_UNKNOWN`'s."""
        value = self.value(name)
        return ASSUMED_WHEN_UNKNOWN[name] if value is None else value

    def shown(self, name: str) -> str:
        """``FENCE_ACTION 1``, or ``FS_THR_ENABLE unknown (taken as 1)``: for messages."""
        value = self.value(name)
        return (f"{name} {_g(value)}" if value is not None
                else f"{name} unknown (taken as {_g(ASSUMED_WHEN_UNKNOWN[name])})")

    @property
    def zone_count(self) -> int:
        return len(self.fence.polygons) + len(self.fence.circles)

    @property
    def fence_enabled(self) -> bool:
        """``FENCE_ENABLE`` 1; unknown counts as enabled when the vehicle holds a fence."""
        value = self.value("FENCE_ENABLE")
        return self.zone_count > 0 if value is None else value >= 1

    @property
    def fence_type(self) -> int:
        return int(self.assumed("FENCE_TYPE"))

    @property
    def fence_stops_straight(self) -> bool:
        """The fence is enabled and its breach action may be RTL's straight line."""
        return self.fence_enabled and int(self.assumed("FENCE_ACTION")) in _STRAIGHT_LINE_ACTIONS

    @property
    def failsafes_on(self) -> list[str]:
        """The failsafes that act in AUTO (1; 2 continues the mission, 0 is off), in words."""
        on = []
        for name, what in (("FS_GCS_ENABLE", "GCS"), ("FS_THR_ENABLE", "throttle")):
            if int(self.assumed(name)) == 1:
                on.append(f"the {what} failsafe ({self.shown(name)})")
        return on

    @property
    def failsafe_drives_straight(self) -> bool:
        return bool(self.failsafes_on) and int(self.assumed("FS_ACTION")) in _STRAIGHT_LINE_ACTIONS

    def while_link_lost(self) -> str:
        """What the vehicle does on its own while it hears no ground station (its GCS
        failsafe, from ``FS_GCS_ENABLE`` and ``FS_ACTION``), in words."""
        fs_action = int(self.assumed("FS_ACTION"))
        action = f"{self.shown('FS_ACTION')} ({FS_ACTIONS.get(fs_action, '?')})"
        enabled = self.value("FS_GCS_ENABLE")
        if enabled is None:
            return f"the vehicle's GCS failsafe is unknown (no FS_GCS_ENABLE); if on: {action}"
        if int(enabled) == 0:
            return ("the vehicle's GCS failsafe is off (FS_GCS_ENABLE 0): in AUTO it drives on "
                    "with its mission")
        if int(enabled) == 2:
            return ("the vehicle's GCS failsafe lets AUTO go on (FS_GCS_ENABLE 2): it drives on "
                    f"with its mission (in other modes: {action})")
        return (f"the vehicle's GCS failsafe (FS_GCS_ENABLE 1) acts once it has heard no ground "
                f"station for its timeout: {action}")

    # -- the run's changes ---------------------------------------------------------------------

    def for_run(self, *, fence: Fence | None = None, fence_action: float | None = None,
                failsafe_action: float | None = None, fence_kept: bool = False
                ) -> VehicleSafety:
        """This state as the run leaves it: ``fence`` replacing the vehicle's and enabled
        (``--fence``; ``fence_kept``: it is the vehicle's own, the map was read from it),
        ``FENCE_ACTION``/``FS_ACTION`` set (``--fence-action``, ``--failsafe-action``)."""
        params = dict(self.params)
        changes = list(self.changes)
        if fence is not None:
            params["FENCE_ENABLE"] = 1.0
            changes.append("the vehicle's fence, which is the map, stays and is enabled "
                           "(--fence)" if fence_kept else
                           "the map's fence replaces the vehicle's and is enabled (--fence)")
        for name, value, option, words in (
                ("FENCE_ACTION", fence_action, "--fence-action", FENCE_ACTIONS),
                ("FS_ACTION", failsafe_action, "--failsafe-action", FS_ACTIONS)):
            if value is not None and params.get(name) != value:
                params[name] = value
                changes.append(f"{name} {_g(value)} ({words.get(int(value), '?')}) for the "
                               f"run ({option}), put back afterwards")
        return replace(self, params=params, fence=fence if fence is not None else self.fence,
                       changes=tuple(changes),
                       fence_from_map=self.fence_from_map or fence is not None)

    # -- words ---------------------------------------------------------------------------------

    def _fence_types(self) -> str:
        kinds = []
        if self.fence_type & _FENCE_TYPE_CIRCLE:
            kinds.append(f"circle {_g(self.assumed('FENCE_RADIUS'))} m")
        if self.fence_type & _FENCE_TYPE_POLYGON:
            kinds.append("polygons")
        return ", ".join(kinds) or "no horizontal fence"

    def describe(self) -> list[str]:
        """The lines the CLI prints before anything moves."""
        whose = "the map's fence" if self.fence_from_map else "vehicle fence"
        zones = f"{self.zone_count} zone{'s' if self.zone_count != 1 else ''}"
        action = int(self.assumed("FENCE_ACTION"))
        if self.fence_enabled:
            state = f"enabled ({self.shown('FENCE_TYPE')}: {self._fence_types()}; {zones})"
        else:
            state = f"disabled ({self.shown('FENCE_ENABLE')}; it holds {zones})"
        lines = [f"{whose}: {state}, {self.shown('FENCE_ACTION')} "
                 f"({FENCE_ACTIONS.get(action, 'unknown action')}), "
                 f"margin {_g(self.assumed('FENCE_MARGIN'))} m"]
        failsafes = []
        for name, what in (("FS_GCS_ENABLE", "GCS"), ("FS_THR_ENABLE", "throttle")):
            value = self.value(name)
            if value is None:
                failsafes.append(f"{what} unknown (no {name}; taken as on)")
            else:
                word = {0: "off", 1: "on", 2: "on, continues in AUTO"}.get(int(value), "on")
                failsafes.append(f"{what} {word} ({name} {_g(value)})")
        fs_action = int(self.assumed("FS_ACTION"))
        lines.append(f"failsafe: {', '.join(failsafes)}, after {_g(self.assumed('FS_TIMEOUT'))}"
                     f" s: {self.shown('FS_ACTION')} ({FS_ACTIONS.get(fs_action, '?')})")
        lines.append("home: not reported" if self.home is None
                     else f"home: {self.home[0]:.7f}, {self.home[1]:.7f}")
        count = len(self.rally.points)
        lines.append(f"rally points: {count}" + (
            f" ({self.shown('RALLY_LIMIT_KM')}, {self.shown('RALLY_INCL_HOME')})"
            if count else ""))
        lines += [f"for this run: {change}" for change in self.changes]
        lines += [f"note: {note}" for note in self.notes]
        return lines

    def to_dict(self) -> dict[str, Any]:
        """The state as plain data (for the run record's ``summary.json``)."""
        return {
            "params": dict(self.params),
            "fence": {
                "enabled": self.fence_enabled,
                "from_map": self.fence_from_map,
                "polygons": [{"inclusion": p.inclusion, "vertices": [list(v) for v in p.vertices]}
                             for p in self.fence.polygons],
                "circles": [{"inclusion": c.inclusion, "center": list(c.center),
                             "radius_m": c.radius_m} for c in self.fence.circles],
            },
            "rally_points": [[p.lat_deg, p.lon_deg] for p in self.rally.points],
            "home": list(self.home) if self.home is not None else None,
            "changes": list(self.changes),
            "notes": list(self.notes),
        }

    # -- geometry in a map's frame -------------------------------------------------------------

    def home_xy(self, frame: LocalFrame) -> Point | None:
        if self.home is None:
            return None
        x, y = frame.to_local(*self.home)
        return (float(x), float(y))

    def zones(self, frame: LocalFrame) -> list[Zone]:
        """The zones ArduPilot would enforce (none when the fence is disabled)."""
        if not self.fence_enabled:
            return []
        circle = bool(self.fence_type & _FENCE_TYPE_CIRCLE)
        return zones_of(self.fence, frame, polygons=bool(self.fence_type & _FENCE_TYPE_POLYGON),
                        circle_home=self.home_xy(frame) if circle else None,
                        circle_radius_m=self.assumed("FENCE_RADIUS") if circle else None)

    def rally_rule(self, frame: LocalFrame) -> RallyRule | None:
        """What RTL picks between (``None``: home unknown, so RTL cannot be predicted)."""
        home = self.home_xy(frame)
        if home is None:
            return None
        points = []
        for p in self.rally.points:
            x, y = frame.to_local(p.lat_deg, p.lon_deg)
            points.append((float(x), float(y)))
        return RallyRule(home, tuple(points), include_home=self.assumed("RALLY_INCL_HOME") >= 1,
                         limit_m=1000.0 * self.assumed("RALLY_LIMIT_KM"))


# -- checks ------------------------------------------------------------------------------------

def _at(frame: LocalFrame, xy: Point) -> str:
    lat, lon = frame.to_latlon(*xy)
    return f"{describe_xy(xy)} m ({float(lat):.7f}, {float(lon):.7f})"


def check_vehicle_in_zones(zones: Sequence[Zone], vehicle_xy: Point,
                           frame: LocalFrame) -> list[str]:
    """What is wrong with a vehicle standing at ``vehicle_xy`` under ``zones`` (empty: it
    stands where they allow), one sentence per zone it breaches."""
    problems = []
    for zone in zones:
        if zone.allows(vehicle_xy):
            continue
        side = "outside" if zone.inclusion else "inside"
        problems.append(f"the vehicle, at {_at(frame, vehicle_xy)}, stands {side} {zone.label} "
                        f"(around {_at(frame, zone.where)})")
    return problems


def vehicle_outside_fence(fence: Fence, vehicle_latlon: tuple[float, float]) -> list[str]:
    """What is wrong with a vehicle at ``vehicle_latlon`` under ``fence`` (its polygons and
    circles): one sentence per zone it stands outside (inclusion) or inside (exclusion)."""
    frame = LocalFrame(GeoOrigin(*vehicle_latlon))
    return check_vehicle_in_zones(zones_of(fence, frame), (0.0, 0.0), frame)


def _fence_breach_problem(safety: VehicleSafety, zones: Sequence[Zone], route: Sequence[Point],
                          frame: LocalFrame) -> str | None:
    breach = first_breach(zones, route)
    if breach is None:
        return None
    side = "outside" if breach.zone.inclusion else "inside"
    action = int(safety.assumed("FENCE_ACTION"))
    whose = "the map's fence" if safety.fence_from_map else "the fence the vehicle holds"
    fixes = ("" if safety.fence_from_map else
             ": --fence replaces it with the map's, or `rover-nfs clear --fence` (or "
             "FENCE_ENABLE 0) removes it")
    return (f"the route would breach {whose} (enabled, {safety.shown('FENCE_ACTION')}: "
            f"{FENCE_ACTIONS.get(action, '?')}): it goes {side} {breach.zone.label} (around "
            f"{_at(frame, breach.zone.where)}) at {_at(frame, breach.point)}, "
            f"{breach.along_m:.1f} m along the route{fixes}")


def _margin_warnings(safety: VehicleSafety, zones: Sequence[Zone],
                     route: Sequence[Point]) -> list[str]:
    margin_m = safety.assumed("FENCE_MARGIN")
    if margin_m <= 0 or not zones:
        return []
    path = LineString(route) if len(route) > 1 else ShapelyPoint(route[0])
    warnings = []
    for zone in zones:
        gap_m = zone.edge_distance_m(path)
        if 0 <= gap_m < margin_m:
            warnings.append(f"the route comes within {gap_m:.1f} m of {zone.label}'s edge, "
                            f"inside FENCE_MARGIN {_g(margin_m)} m: ArduPilot warns there, and "
                            "with avoidance on it slows or stops the rover")
    return warnings


def _return_problems(safety: VehicleSafety, map_: Map, route: Sequence[Point],
                     frame: LocalFrame, warnings: list[str]) -> list[str]:
    triggers = []
    if safety.fence_stops_straight:
        action = int(safety.assumed("FENCE_ACTION"))
        triggers.append(f"a fence breach ({safety.shown('FENCE_ACTION')}: "
                        f"{FENCE_ACTIONS[action]})")
    if safety.failsafe_drives_straight:
        action = int(safety.assumed("FS_ACTION"))
        triggers.append(f"{' or '.join(safety.failsafes_on)} ({safety.shown('FS_ACTION')}: "
                        f"{FS_ACTIONS[action]})")
    if not triggers or not map_.obstacles:
        return []
    rule = safety.rally_rule(frame)
    if rule is None:
        warnings.append(f"{' and '.join(triggers)} would drive the rover straight to home, but "
                        "the vehicle reported no home: that line was not checked")
        return []
    blocked = blocked_returns(map_, route, rule)
    if not blocked:
        return []
    names = rule.names()
    shown: dict[str, str] = {}
    for b in blocked:  # the first stretch of the route per obstacle, the first few obstacles
        if b.obstacle_id in shown or len(shown) == _OBSTACLES_SHOWN:
            continue
        shown[b.obstacle_id] = (
            f"from the route between {b.from_m:.1f} m and {b.to_m:.1f} m along it (first at "
            f"{_at(frame, b.first_point)}), the straight line to {names[b.target]} "
            f"{_at(frame, b.target_point)} goes through obstacle {b.obstacle_id!r}")
    more = len({b.obstacle_id for b in blocked}) - len(shown)
    if more:
        shown["..."] = f"{more} more obstacle{'s' if more != 1 else ''} likewise"
    fixes = []
    if safety.fence_stops_straight:
        fixes.append("--fence-action hold (FENCE_ACTION 2 for the run)")
    if safety.failsafe_drives_straight:
        fixes.append("--failsafe-action hold (FS_ACTION 2 for the run)")
    fixes.append("rally points that every part of the route sees in a straight line")
    return [f"{' and '.join(triggers)} would switch the rover to RTL, which drives a straight "
            f"line from wherever it is: {'; '.join(shown.values())}. Fixes: "
            f"{', or '.join(fixes)}"]


def check_before_arming(safety: VehicleSafety, map_: Map, route: Sequence[Point],
                        frame: LocalFrame, *, force: bool = False) -> list[str]:
    """Check a planned ``route`` (local metres, from where the vehicle stands) against the
    vehicle's safety state as the run leaves it (:meth:`VehicleSafety.for_run`).

    Raises :class:`UnsafeRunError` naming every problem; with ``force`` the problems come back
    as warnings instead, after the other warnings (a route within ``FENCE_MARGIN`` of a fence,
    a straight-line action that could not be checked).
    """
    if not route:
        return []
    zones = safety.zones(frame)
    problems: list[str] = []
    warnings: list[str] = list(safety.notes)
    if safety.fence_from_map:
        problems += [f"{p} of the map's fence: ArduPilot would breach it as soon as it is "
                     "enabled" for p in check_vehicle_in_zones(zones, route[0], frame)]
    if not problems:
        breach = _fence_breach_problem(safety, zones, route, frame)
        if breach is not None:
            problems.append(breach)
    warnings += _margin_warnings(safety, zones, route)
    problems += _return_problems(safety, map_, route, frame, warnings)
    if not problems:
        return warnings
    if not force:
        raise UnsafeRunError("not armed: " + "; and ".join(problems) + " (--force runs anyway)")
    return warnings + [f"{p} (running anyway: --force)" for p in problems]
