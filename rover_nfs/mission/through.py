"""A mission the user already has, routed around the map's obstacles (``mission --through``).

:func:`route_mission_through` keeps every item of the mission, in order and unchanged, and
inserts ``NAV_WAYPOINT`` items where a driven leg would come closer than the clearance to an
obstacle (or leave the boundary). Sequence references (``DO_JUMP``'s target) are renumbered
for the inserted items. Pure: no I/O, no clock.

What the rover drives, as ArduPilot Rover runs a mission (``Rover/mode_auto.cpp``,
``AP_Mission.cpp``):

- ``NAV_WAYPOINT``, ``NAV_LOITER_UNLIM`` and ``NAV_LOITER_TIME`` drive straight to their
  position (``do_nav_wp``; the two loiters stop there: a car holds still, a boat holds within
  the vehicle's ``LOIT_RADIUS``). A non-zero radius (param3) of a loiter is checked as a disc
  around its position all the same: the item says the vehicle may be anywhere in it.
- ``NAV_LOITER_TURNS`` (``do_circle``) drives from where the rover is straight onto the circle
  (along the line through the centre), circles it param1 turns (clockwise for param3 >= 0) and
  leaves from where the turns end. Its radius is what ``AP_Mission`` stores: whole metres up
  to 255, tens of metres beyond, at least 0.1 m. The circle must keep the clearance; its
  centre may be inside an obstacle (circling a shed).
- A position of 0, 0 is "here": ``Location::sanitize`` puts such an item where the rover is,
  so it drives nowhere. ``NAV_DELAY`` and navigation commands Rover does not run (its
  ``start_command`` refuses them and the mission moves on) drive nowhere either.
- ``NAV_RETURN_TO_LAUNCH`` drives to home (or to the nearest rally point, which this does not
  know: the leg is checked to home).
- DO and CONDITION items run at the start of the leg after the navigation item before them;
  ``DO_JUMP`` (param1 the target seq, param2 the repeat count, -1 for ever) makes a leg from
  the last navigation item before it to the first one at or after its target.

Where waypoints go: a leg's detour is inserted just before the item it drives to, after the
DO items that start the leg (so they still run as the leg starts), but before its first
CONDITION item (so that a ``CONDITION_DISTANCE`` still counts to the item it was written for;
the summary warns that such a condition now starts at the last inserted waypoint).

Jumps: every driven transition is checked, the legs ``DO_JUMP`` makes as well as the
sequential ones. A jump leg that is blocked gets its detour inserted just before the
``DO_JUMP`` (driven whether the jump is taken or not); the leg after an exhausted jump then
starts from the detour's end and is routed in its turn, so that every transition stays clear.
A jump whose target walk meets another ``DO_JUMP`` before any navigation item is refused.

What is driven: :attr:`ThroughResult.driven_path` is every transition of the routed mission as
one polyline in driving order (each ``DO_JUMP`` taken once, then passed: a loop is driven once
again, the way on after it too), the way onto and around each loiter circle included, for the
checks a run makes against the vehicle's fence and RTL lines.

What is not known is said, not guessed: the first leg starts at home when home is a valid start
on the map (or at the vehicle's position, given), else it is left unchecked with a warning, as
is a leg to or from a home that is not on the map (RTL). A circle entered from its own centre
is refused: Rover enters it where the rover's heading points.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.strtree import STRtree

from rover_nfs.errors import NoRouteError, RoverNfsError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.geometry.polygons import NODE_OFFSET_M
from rover_nfs.maps.model import Obstacle
from rover_nfs.maps.model import Point as XY
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.model import Command, Frame, Mission, MissionItem, command_name
from rover_nfs.planning.api import Planner, plan
from rover_nfs.planning.route import path_length_m
from rover_nfs.planning.scene import PreparedMap
from rover_nfs.text import short_number

__all__ = ["Insertion", "ThroughResult", "route_mission_through", "rover_circle_radius_m",
           "rover_circle_turns"]

# MAV_CMD numbers this module reads (Command names only those the package builds).
_LOITER_UNLIM = 17
_LOITER_TURNS = 18
_LOITER_TIME = 19
_NAV_DELAY = 93
#: ``AP_Mission::is_nav_cmd``: ids up to MAV_CMD_NAV_LAST, and three beyond it.
_NAV_LAST = 95
_NAV_BEYOND_LAST = frozenset({213, 42702, 42703})
#: MAV_CMD_CONDITION_* (112 to 159, MAV_CMD_CONDITION_LAST).
_CONDITIONS = range(112, 160)
#: ``AP_MISSION_JUMP_REPEAT_FOREVER``.
_REPEAT_FOREVER = -1
#: Commands common.xml gives sequence numbers in params (param1, param2), beside DO_JUMP:
#: ``DO_SET_MISSION_CURRENT`` and ``MISSION_START`` (ArduPilot's ``AP_Mission`` refuses both
#: as mission items; a generic vehicle may take them). ``DO_JUMP_TAG`` names tags, not seqs.
_SEQ_PARAMS: dict[int, tuple[str, ...]] = {
    Command.DO_JUMP: ("param1",),
    Command.DO_SET_MISSION_CURRENT: ("param1",),
    300: ("param1", "param2"),
}
#: Planned points closer than this to the previous one are one point.
_SAME_POINT_M = 1e-6
#: Bound on re-planning: each fix can make one later leg need another.
_FIXES_PER_LEG = 4


def _is_nav(command: int) -> bool:
    return command <= _NAV_LAST or command in _NAV_BEYOND_LAST


def _short_name(command: int) -> str:
    name = command_name(command)
    if name.startswith("MAV_CMD_"):
        return name[len("MAV_CMD_"):]
    return {_LOITER_UNLIM: "NAV_LOITER_UNLIM", _LOITER_TURNS: "NAV_LOITER_TURNS",
            _LOITER_TIME: "NAV_LOITER_TIME", _NAV_DELAY: "NAV_DELAY", 112: "CONDITION_DELAY",
            113: "CONDITION_CHANGE_ALT", 114: "CONDITION_DISTANCE", 115: "CONDITION_YAW",
            300: "MISSION_START"}.get(command, f"command {command}")


def _item_words(seq: int, item: MissionItem) -> str:
    return f"mission item {seq} {_short_name(item.command)}"


def rover_circle_radius_m(param3: float) -> float:
    """The radius Rover circles a ``NAV_LOITER_TURNS`` at: ``AP_Mission`` keeps whole metres
    up to 255 m and tens of metres beyond (at most 2550 m), ``ModeCircle`` at least 0.1 m.

    >>> rover_circle_radius_m(7.9), rover_circle_radius_m(-300.0), rover_circle_radius_m(0.0)
    (7.0, 300.0, 0.1)
    """
    r = 0.0 if math.isnan(param3) else abs(param3)  # a NaN (QGC's null) converts to 0
    stored = float(math.trunc(r)) if r <= 255 else 10.0 * min(255, math.trunc(r * 0.1))
    return max(stored, 0.1)


def rover_circle_turns(param1: float) -> float:
    """The turns Rover circles: ``AP_Mission`` keeps whole turns up to 255, and a fraction
    below one in 1/256ths.

    >>> rover_circle_turns(2.7), rover_circle_turns(0.5), rover_circle_turns(300)
    (2.0, 0.5, 255.0)
    """
    if math.isnan(param1):
        return 0.0
    if 0 < param1 < 1:
        return math.trunc(param1 * 256.0) / 256.0
    return float(max(0, min(255, math.trunc(param1))))


def _ring_gap_m(polygon: Polygon, centre: XY, radius_m: float, *, disc: bool) -> float:
    """How far the circle (or with ``disc`` the whole disc) of ``radius_m`` around ``centre``
    stays from ``polygon``: negative when it runs into its interior, 0 when it touches.

    Exact, without a polygon for the circle: the points of a polygon lie between its nearest
    distance from the centre and its farthest (a vertex), so a circle between the two meets it.
    """
    nearest_m = float(polygon.distance(Point(centre)))
    if disc:
        return nearest_m - radius_m
    coords = shapely.get_coordinates(polygon.exterior).tolist()
    farthest_m = max(math.dist(centre, (x, y)) for x, y in coords)
    if nearest_m < radius_m < farthest_m:
        return -min(radius_m - nearest_m, farthest_m - radius_m)
    if radius_m <= nearest_m:
        return nearest_m - radius_m  # the polygon is outside the circle
    return radius_m - farthest_m  # inside it


class _Kind(Enum):
    POINT = "point"  # drives to a position
    CIRCLE = "circle"  # NAV_LOITER_TURNS
    HOME = "home"  # NAV_RETURN_TO_LAUNCH


@dataclass(frozen=True)
class _Drive:
    """An item the rover drives to."""

    kind: _Kind
    xy: XY | None  # the position, the circle's centre, or home (None: unknown)
    radius_m: float = 0.0
    turns: float = 0.0
    clockwise: bool = True

    def entry(self, source: XY | None) -> XY | None:
        """Where the drive from ``source`` ends."""
        if self.kind is not _Kind.CIRCLE:
            return self.xy
        if source is None or self.xy is None:
            return None
        cx, cy = self.xy
        dx, dy = source[0] - cx, source[1] - cy
        d = math.hypot(dx, dy)
        if d == 0.0:
            return None
        return (cx + self.radius_m * dx / d, cy + self.radius_m * dy / d)

    def exit(self, entry: XY | None) -> XY | None:
        """Where the rover leaves this item, having arrived at ``entry``."""
        if self.kind is not _Kind.CIRCLE or entry is None or self.xy is None:
            return entry if self.kind is _Kind.CIRCLE else self.xy
        cx, cy = self.xy
        angle = math.atan2(entry[1] - cy, entry[0] - cx)
        # Clockwise seen from above is a falling angle in east/north coordinates.
        angle += (-1.0 if self.clockwise else 1.0) * 2.0 * math.pi * self.turns
        return (cx + self.radius_m * math.cos(angle), cy + self.radius_m * math.sin(angle))


@dataclass(frozen=True)
class Insertion:
    """Waypoints inserted into the mission: after input item ``after_seq``, on the leg from
    item ``from_seq`` (``None``: the start) to item ``to_seq``, made by ``DO_JUMP`` item
    ``jump_seq`` (``None``: the items in order)."""

    after_seq: int
    from_seq: int | None
    to_seq: int | None
    jump_seq: int | None
    points: tuple[XY, ...]
    #: How much longer the leg is with them (metres).
    added_m: float

    def describe(self) -> str:
        """``after item 4: 2 waypoints, 13.2 m longer (leg 4 -> 6)``: item numbers of the
        mission as given."""
        leg_from = "start" if self.from_seq is None else f"{self.from_seq}"
        leg_to = "?" if self.to_seq is None else f"{self.to_seq}"
        # Before the jump, so driven when it is not taken too (see the module docstring).
        via = (f" by the DO_JUMP at {self.jump_seq}, driven whether it jumps or not"
               if self.jump_seq is not None else "")
        n = len(self.points)
        return (f"after item {self.after_seq}: {n} waypoint{'s' if n != 1 else ''}, "
                f"{short_number(self.added_m, 1)} m longer (leg {leg_from} -> {leg_to}{via})")


@dataclass(frozen=True)
class ThroughResult:
    """What :func:`route_mission_through` made."""

    #: The mission with the waypoints inserted and sequence references renumbered.
    mission: Mission
    #: What was inserted where, in mission order.
    insertions: tuple[Insertion, ...]
    #: The new seq of each input item (``new_seq[i]`` for input item ``i``).
    new_seq: tuple[int, ...]
    planner: str
    clearance_m: float
    #: Transitions not checked, and item semantics the insertions change.
    warnings: tuple[str, ...] = ()
    #: What the rover drives, start first (see the module docstring), in local metres; it
    #: ends early where a position is not known (a home off the map).
    driven_path: tuple[XY, ...] = ()
    #: The new seq of each item of the input the rover drives to a position of its own
    #: (waypoints, loiters: not RTL, not a 0, 0 "here"), in mission order.
    positioned_seqs: tuple[int, ...] = ()

    @property
    def added_m(self) -> float:
        return math.fsum(i.added_m for i in self.insertions)

    def summary_lines(self) -> list[str]:
        """One line for the whole, then one per insertion."""
        n_in = len(self.new_seq)
        n_added = sum(len(i.points) for i in self.insertions)
        if not self.insertions:
            head = (f"through: {n_in} items kept, every leg already clear by "
                    f"{short_number(self.clearance_m)} m: nothing inserted")
        else:
            head = (f"through: {n_in} items kept, {n_added} waypoints inserted on "
                    f"{len(self.insertions)} legs ({self.planner}, clearance "
                    f"{short_number(self.clearance_m)} m), "
                    f"{short_number(self.added_m, 1)} m longer")
        return [head, *(f"  {i.describe()}" for i in self.insertions)]


@dataclass
class _Slot:
    """Waypoints to insert before input item ``key``, and what they lead to."""

    key: int
    points: tuple[XY, ...]
    #: the input item the detour drives to (its frame and altitude are the waypoints')
    end_item: int
    jump: int | None  # the DO_JUMP (input index) whose leg this is


@dataclass(frozen=True)
class _Entry:
    """One item of the output: an input item (``item``) or an inserted waypoint."""

    item: int | None
    slot: int | None = None  # for an inserted waypoint: the slot's key
    point: XY | None = None


@dataclass
class _Walk:
    """One pass over the output's transitions."""

    entries: list[_Entry]
    position_of_item: dict[int, int]
    #: (from, to, source point, arrival point, jump) of each transition found blocked
    blocked: list[tuple[int, int, XY, XY, int | None]] = field(default_factory=list)
    incoming: dict[int, XY] = field(default_factory=dict)
    unchecked: list[str] = field(default_factory=list)
    #: Every transition by where it starts (output position, rounded point): where it goes
    #: (output position, the DO_JUMP that makes it, the points driven, where it leaves).
    driven: dict[tuple[int, XY | None], list[tuple[int, int | None, tuple[XY, ...] | None,
                                                    XY | None]]] = field(default_factory=dict)


def _state_key(pos: int, point: XY | None) -> tuple[int, XY | None]:
    """A place in the walk: an output position and where the rover is there (rounded, so
    that the same place reached two ways is one)."""
    return (pos, None if point is None else (round(point[0], 3), round(point[1], 3)))


#: Arcs around a loiter circle are drawn with a point at least every this many radians.
_ARC_STEP_RAD = math.pi / 18


def _arc(drive: _Drive, entry: XY, leave: XY | None) -> tuple[XY, ...]:
    """The points of the turns of a circle from ``entry`` (one full turn stands for any more:
    they drive the same circle), ending at ``leave``."""
    assert drive.xy is not None
    cx, cy = drive.xy
    sweep = 2.0 * math.pi * drive.turns
    if sweep > 2.0 * math.pi:
        sweep = 2.0 * math.pi + math.fmod(sweep, 2.0 * math.pi)
    steps = max(1, math.ceil(sweep / _ARC_STEP_RAD))
    start = math.atan2(entry[1] - cy, entry[0] - cx)
    sign = -1.0 if drive.clockwise else 1.0
    points = [(cx + drive.radius_m * math.cos(start + sign * sweep * k / steps),
               cy + drive.radius_m * math.sin(start + sign * sweep * k / steps))
              for k in range(1, steps)]
    return (*points, leave if leave is not None else entry)


def route_mission_through(
    mission: Mission,
    prepared: PreparedMap,
    frame: LocalFrame,
    *,
    planner: str | Planner = Planner.NFS,
    start_xy: XY | None = None,
) -> ThroughResult:
    """``mission`` with ``NAV_WAYPOINT`` items inserted wherever a leg it drives would come
    closer than ``prepared.clearance_m`` to an obstacle or leave the boundary.

    Every item is kept, in order and unchanged; ``DO_JUMP`` targets (and the sequence
    numbers of ``DO_SET_MISSION_CURRENT`` and ``MISSION_START``) are renumbered. Clear legs
    are tested with the map's own segment test, and only blocked ones planned (``planner``).

    The first leg starts at ``start_xy`` (local metres; the vehicle's position in a run), or
    else at home (seq 0 of a ``home_seq0`` mission) when home is a valid start on the map.
    Otherwise the drive to the first item is not checked, and a warning says so.

    Raises
    ------
    NoRouteError
        A positioned item inside an obstacle, outside the boundary or closer than the
        clearance (naming its seq, the obstacle and the distance); a loiter's circle or disc
        that does not fit; a blocked leg no route can replace.
    MissionError
        A ``DO_JUMP`` whose target is not an item, a jump onto a jump, a navigation item in a
        frame without a position, a mission of another type.
    """
    return _Router(mission, prepared, frame, Planner.parse(planner), start_xy).run()


class _Router:
    def __init__(self, mission: Mission, prepared: PreparedMap, frame: LocalFrame,
                 planner: Planner, start_xy: XY | None) -> None:
        if mission.mission_type != 0:
            raise MissionError("only a flight-plan mission can be routed",
                               field="mission_type", value=mission.mission_type.word)
        self.mission = mission
        self.items = mission.items
        self.prepared = prepared
        self.frame = frame
        self.planner = planner
        self.warnings: list[str] = []
        self.scene = prepared.exact_scene
        self._visible: dict[tuple[XY, XY], bool] = {}
        self._start_unknown_said = False
        self.home_xy = self._home()
        self.start = self._start(start_xy)
        self.drives: dict[int, _Drive] = {}
        self.jumps: dict[int, tuple[int, bool]] = {}  # input index: (target, taken ever)
        self._classify()
        self.slots: dict[int, _Slot] = {}

    # -- the items -----------------------------------------------------------------------

    def _local(self, item: MissionItem) -> XY:
        x, y = self.frame.to_local(item.lat_deg, item.lon_deg)
        return (float(x), float(y))

    def _all_local(self) -> dict[int, XY]:
        """Every global item's position in local metres, in one conversion (pymap3d costs
        a fraction of a millisecond per call, whatever its size)."""
        seqs = [k for k, item in enumerate(self.items) if item.is_global]
        if not seqs:
            return {}
        xs, ys = self.frame.to_local(np.array([self.items[k].lat_deg for k in seqs]),
                                     np.array([self.items[k].lon_deg for k in seqs]))
        return {k: (float(x), float(y)) for k, x, y in zip(
            seqs, np.atleast_1d(xs).tolist(), np.atleast_1d(ys).tolist(), strict=True)}

    def _home(self) -> XY | None:
        if not self.mission.home_seq0:
            return None
        home = self.items[0]
        if not home.is_global or (home.lat_deg == 0.0 and home.lon_deg == 0.0):
            self.warnings.append("home (item 0) has no position: the drive to the first "
                                 "item is not checked")
            self._start_unknown_said = True
            return None
        xy = self._local(home)
        try:
            self.prepared.check_endpoint("home (item 0)", xy)
        except RoverNfsError as error:
            self.warnings.append(f"{error}: the drive from home to the first item is not "
                                 "checked (a run checks it from where the rover is)")
            self._start_unknown_said = True
            return None
        return xy

    def _start(self, start_xy: XY | None) -> XY | None:
        if start_xy is None:
            return self.home_xy
        point = (float(start_xy[0]), float(start_xy[1]))
        self.prepared.check_endpoint("start", point)
        return point

    def _classify(self) -> None:
        first = 1 if self.mission.home_seq0 else 0
        positions = self._all_local()
        for seq in range(first, len(self.items)):
            item = self.items[seq]
            command = item.command
            if command == Command.DO_JUMP:
                self.jumps[seq] = self._jump(seq, item)
                continue
            if command == Command.NAV_RETURN_TO_LAUNCH:
                self.drives[seq] = _Drive(_Kind.HOME, self.home_xy)
                continue
            if command not in (Command.NAV_WAYPOINT, _LOITER_UNLIM, _LOITER_TURNS,
                               _LOITER_TIME):
                continue
            if item.lat_deg == 0.0 and item.lon_deg == 0.0:
                continue  # sanitized to where the rover is, in any frame: it drives nowhere
            if not item.is_global:
                raise MissionError(f"a {_short_name(command)} in frame {item.frame} has no "
                                   "latitude and longitude to route", field=f"items[{seq}]",
                                   value=item.frame)
            xy = positions[seq]
            radius_m = 0.0 if math.isnan(item.param3) else item.param3
            if command == _LOITER_TURNS:
                drive = _Drive(_Kind.CIRCLE, xy, rover_circle_radius_m(radius_m),
                               rover_circle_turns(item.param1), radius_m >= 0.0)
                self._check_circle(seq, item, drive, disc=False)
            else:
                self.prepared.check_endpoint(_item_words(seq, item), xy)
                drive = _Drive(_Kind.POINT, xy)
                if command in (_LOITER_UNLIM, _LOITER_TIME) and radius_m != 0.0:
                    self._check_circle(seq, item, _Drive(_Kind.CIRCLE, xy, abs(radius_m)),
                                       disc=True)
            self.drives[seq] = drive

    def _jump(self, seq: int, item: MissionItem) -> tuple[int, bool]:
        target = item.param1
        if not (math.isfinite(target) and target == math.trunc(target)
                and 0 <= target < len(self.items)):
            raise MissionError(
                f"DO_JUMP at seq {seq} targets seq {short_number(target)}, which is not an "
                f"item of this mission (0 to {len(self.items) - 1})", field=f"items[{seq}]",
                value=target)
        repeat = math.trunc(item.param2) if math.isfinite(item.param2) else 0
        taken = repeat == _REPEAT_FOREVER or repeat >= 1
        if int(target) == 0 and self.mission.home_seq0:
            taken = False  # ArduPilot ends the mission at a jump to home (AP_Mission)
        return int(target), taken

    def _check_circle(self, seq: int, item: MissionItem, drive: _Drive, *, disc: bool) -> None:
        """Refuse a loiter circle (or disc) that enters an obstacle or the boundary as the
        planner inflates them by the clearance (the segment test's shapes, so that the legs
        onto the circle can be tested and planned), naming the item, the obstacle and the
        true distance."""
        assert drive.xy is not None
        centre, r = Point(drive.xy), drive.radius_m
        what = (f"{_item_words(seq, item)}: its {'loiter disc' if disc else 'circle'} "
                f"(radius {short_number(r)} m around {self._where(drive.xy)})")
        shrunk = self.prepared.boundary
        outline = self.prepared.map.boundary
        # NODE_OFFSET_M: points on the circle are where legs start and end, and
        # check_endpoint refuses a point on an inflated edge itself.
        if shrunk is not None and outline is not None and not (
                shrunk.covers(centre) and shrunk.exterior.distance(centre) >= r + NODE_OFFSET_M):
            edge_m = outline.exterior.distance(centre)
            gap_m = edge_m - r if outline.covers(centre) else -(edge_m + r)
            raise NoRouteError(f"{what} {self._gap_words(gap_m, 'the boundary')}")
        obstacles = self.scene.obstacles
        if not len(obstacles):
            return
        tree = self._blocking_tree()
        cx, cy = drive.xy
        for k in sorted(tree.query(shapely.box(cx - r, cy - r, cx + r, cy + r),
                                   predicate="intersects").tolist()):
            blocking = obstacles[k].blocking
            if _ring_gap_m(blocking, drive.xy, r, disc=disc) >= NODE_OFFSET_M:
                continue
            by_id = self._obstacles_by_id()
            xy = drive.xy
            nearest = min(obstacles[k].ids,
                          key=lambda i: _ring_gap_m(by_id[i].polygon, xy, r, disc=disc))
            gap_m = _ring_gap_m(by_id[nearest].polygon, xy, r, disc=disc)
            margin_m = by_id[nearest].margin_m(self.prepared.clearance_m)
            said = self._gap_words(gap_m, f"obstacle {nearest!r}", margin_m)
            raise NoRouteError(f"{what} {said}", obstacle_id=nearest)

    def _blocking_tree(self) -> STRtree:
        tree: STRtree | None = getattr(self, "_tree", None)
        if tree is None:
            tree = self._tree = STRtree([o.blocking for o in self.scene.obstacles])
        return tree

    def _obstacles_by_id(self) -> dict[str, Obstacle]:
        return {o.id: o for o in self.prepared.map.obstacles}

    def _gap_words(self, gap_m: float, what: str, margin_m: float | None = None) -> str:
        """How close ``gap_m`` comes to ``what``, against the clearance (``margin_m``: what
        is left of it for an obstacle whose polygon already holds some)."""
        needed_m = self.prepared.clearance_m if margin_m is None else margin_m
        clearance = short_number(needed_m)
        if gap_m < 0.0:
            verb = "reaches" if what == "the boundary" else "runs"
            where = "beyond" if what == "the boundary" else "into"
            return f"{verb} {short_number(-gap_m)} m {where} {what}"
        if gap_m < needed_m:
            return f"comes {short_number(gap_m)} m from {what}, closer than the clearance " \
                   f"{clearance} m"
        # Only at a corner: the planner grows obstacles with mitred corners.
        return (f"comes {short_number(gap_m)} m from {what}, inside the clearance {clearance} m "
                "as the planner grows it (mitred at the corners)")

    def _where(self, xy: XY) -> str:
        lat, lon = self.frame.to_latlon(*xy)
        return (f"({short_number(xy[0])}, {short_number(xy[1])}; lat {float(lat):.7f}, "
                f"lon {float(lon):.7f})")

    # -- the output and its transitions ---------------------------------------------------

    def _entries(self) -> list[_Entry]:
        out: list[_Entry] = []
        for i in range(len(self.items)):
            slot = self.slots.get(i)
            if slot is not None:
                out.extend(_Entry(None, slot=i, point=p) for p in slot.points)
            out.append(_Entry(i))
        return out

    def _drive_of(self, entry: _Entry) -> _Drive | None:
        if entry.item is None:
            return _Drive(_Kind.POINT, entry.point)
        return self.drives.get(entry.item)

    def _next_driven(self, entries: list[_Entry], position_of_item: dict[int, int],
                     pos: int) -> list[tuple[int, int | None]]:
        """The driven entries the mission may go on to from output position ``pos``: the
        one in order, and through each DO_JUMP met first, its target's (the jump's input
        index with it)."""
        found: list[tuple[int, int | None]] = []
        jump: int | None = None
        while pos < len(entries):
            entry = entries[pos]
            if entry.item is None or entry.item in self.drives:
                found.append((pos, jump))
                return found
            target_taken = self.jumps.get(entry.item)
            if target_taken is not None and target_taken[1]:
                landing = self._landing(entries, position_of_item, entry.item)
                if landing is not None:
                    found.append((landing, entry.item))
            pos += 1
        return found

    def _landing(self, entries: list[_Entry], position_of_item: dict[int, int],
                 jump: int) -> int | None:
        target = self.jumps[jump][0]
        # The jump lands on its target item itself (its seq is renumbered to the item's),
        # past the waypoints inserted before it; those after it are driven on the way.
        pos = position_of_item[target]
        while pos < len(entries):
            entry = entries[pos]
            if entry.item is None or entry.item in self.drives:
                return pos
            if entry.item in self.jumps and self.jumps[entry.item][1]:
                raise MissionError(
                    f"DO_JUMP at seq {jump} lands on the DO_JUMP at seq {entry.item} before "
                    "any navigation item: jumps onto jumps are not routed",
                    field=f"items[{jump}]", value=target)
            pos += 1
        return None  # the jump ends the mission

    def _clear(self, p: XY, q: XY) -> bool:
        key = (p, q)
        known = self._visible.get(key)
        if known is None:
            known = self._visible[key] = math.dist(p, q) <= _SAME_POINT_M or \
                self.scene.visible(p, q)
        return known

    def _walk(self) -> _Walk:
        entries = self._entries()
        position_of_item = {e.item: k for k, e in enumerate(entries) if e.item is not None}
        walk = _Walk(entries, position_of_item)
        # (from position, source point): the transitions still to look at, in mission order.
        queue: list[tuple[int, int, XY | None]] = [(-1, 0, self.start)]
        seen: set[tuple[int, XY | None]] = set()
        order = 0
        while queue:
            from_pos, _, source = heapq.heappop(queue)
            for to_pos, jump in self._next_driven(entries, position_of_item, from_pos + 1):
                drive = self._drive_of(entries[to_pos])
                assert drive is not None
                arrive = drive.entry(source)
                if source is not None and arrive is not None:
                    if not self._clear(source, arrive):
                        # Went on with as if it were clear: the fix ends where it arrives.
                        walk.blocked.append((from_pos, to_pos, source, arrive, jump))
                    elif jump is None:
                        walk.incoming.setdefault(to_pos, source)
                elif source is not None and drive.kind is _Kind.CIRCLE:
                    raise NoRouteError(
                        f"the drive to {self._entry_words(entries, to_pos)} "
                        f"{_short_name(_LOITER_TURNS)} starts at its centre: Rover enters "
                        "the circle where the rover's heading points, which no plan can "
                        "know; move the item before it off the centre")
                elif from_pos < 0 and self._start_unknown_said:
                    pass  # the warning about home says so already
                elif drive.xy is not None or source is not None:
                    walk.unchecked.append(self._unchecked_words(entries, from_pos, to_pos,
                                                                source, drive))
                leave = drive.exit(arrive if arrive is not None else
                                   (drive.xy if drive.kind is _Kind.POINT else None))
                driven: tuple[XY, ...] | None = None
                if source is not None and arrive is not None:
                    driven = (source, arrive)
                    if drive.kind is _Kind.CIRCLE and drive.turns > 0:
                        driven = (*driven, *_arc(drive, arrive, leave))
                walk.driven.setdefault(_state_key(from_pos, source), []).append(
                    (to_pos, jump, driven, leave))
                key = _state_key(to_pos, leave)
                if key not in seen:
                    seen.add(key)
                    order += 1
                    heapq.heappush(queue, (to_pos, order, leave))
        return walk

    def _unchecked_words(self, entries: list[_Entry], from_pos: int, to_pos: int,
                         source: XY | None, drive: _Drive) -> str:
        to_words = self._entry_words(entries, to_pos)
        if source is None:
            start = "the start" if from_pos < 0 else self._entry_words(entries, from_pos)
            return (f"the drive from {start} (no known position) to {to_words} is not "
                    "checked")
        assert drive.kind is _Kind.HOME
        return f"the drive to {to_words} is not checked: home has no position on the map"

    def _entry_words(self, entries: list[_Entry], pos: int) -> str:
        entry = entries[pos]
        if entry.item is not None:
            return f"item {entry.item}"
        assert entry.slot is not None
        return f"an inserted waypoint before item {entry.slot}"

    # -- fixing a blocked transition --------------------------------------------------------

    def _slot_key(self, entries: list[_Entry], from_pos: int, to_pos: int,
                  jump: int | None, position_of_item: dict[int, int]) -> int:
        """The input index the detour goes before: the item driven to (or, for a jump's leg,
        the DO_JUMP), unless a CONDITION item comes first after the last navigation item or
        jump before it."""
        end = position_of_item[jump] if jump is not None else to_pos
        slot = entries[end].slot
        if slot is not None:  # the leg ends on an inserted waypoint: its slot
            return slot
        region_start = from_pos + 1
        for k in range(end - 1, from_pos, -1):
            item = entries[k].item
            if item is None or item in self.jumps or _is_nav(self.items[item].command):
                region_start = k + 1
                break
        for k in range(region_start, end):
            item = entries[k].item
            if item is not None and self.items[item].command in _CONDITIONS:
                return item
        item = entries[end].item
        assert item is not None
        return item

    def _end_item(self, entries: list[_Entry], to_pos: int) -> int:
        """The input item a detour to output entry ``to_pos`` finally drives to."""
        for k in range(to_pos, len(entries)):
            item = entries[k].item
            if item is not None:
                return item
        raise AssertionError("an inserted waypoint is always followed by its item")

    def _fix_all(self, walk: _Walk) -> None:
        """Fix the blocked transitions of ``walk`` that do not depend on each other: one per
        source and per slot (the others are looked at again after them)."""
        sources: set[int] = set()
        keys: set[int] = set()
        for blocked in walk.blocked:
            from_pos, to_pos, _, _, jump = blocked
            key = self._slot_key(walk.entries, from_pos, to_pos, jump, walk.position_of_item)
            if from_pos in sources or key in keys:
                continue
            sources.add(from_pos)
            keys.add(key)
            self._fix(walk, blocked, key)

    def _fix(self, walk: _Walk, blocked: tuple[int, int, XY, XY, int | None],
             key: int) -> None:
        from_pos, to_pos, source, arrive, jump = blocked
        entries = walk.entries
        existing = self.slots.get(key)
        goal, end_item, onto = arrive, self._end_item(entries, to_pos), entries[to_pos]
        kept: tuple[XY, ...] = ()
        if jump is None and existing is not None and onto.slot == key:
            # The leg runs into a detour planned from elsewhere: plan that one again, from here.
            jump = existing.jump
            if jump is None:
                end_item = existing.end_item
                onto = _Entry(end_item)
            else:
                landing = self._landing(entries, walk.position_of_item, jump)
                assert landing is not None
                onto = entries[landing]
                end_item = self._end_item(entries, landing)
            drive = self._drive_of(onto)
            assert drive is not None
            target = drive.entry(source)
            assert target is not None
            goal = target
        elif jump is not None and existing is not None and existing.jump == jump:
            kept = existing.points  # the leg starts at that detour's end: go on from there
        points = self._plan(source, goal, from_pos, entries, end_item, jump)
        drive = self._drive_of(onto)
        if drive is not None and drive.kind is _Kind.CIRCLE:
            points = (*points, goal)  # onto the circle where the detour meets it
        self.slots[key] = _Slot(key, (*kept, *points), end_item, jump)

    def _plan(self, source: XY, goal: XY, from_pos: int, entries: list[_Entry],
              end_item: int, jump: int | None) -> tuple[XY, ...]:
        try:
            route = plan(self.prepared, source, goal, planner=self.planner)
        except NoRouteError as error:
            start = "the start" if from_pos < 0 else self._entry_words(entries, from_pos)
            via = f" (by the DO_JUMP at seq {jump})" if jump is not None else ""
            raise NoRouteError(f"the leg from {start} to item {end_item}{via} is blocked, "
                               f"and no route replaces it: {error.reason}",
                               obstacle_id=error.obstacle_id) from None
        inner = route.points[1:-1]
        return tuple(inner)

    # -- the result -------------------------------------------------------------------------

    def run(self) -> ThroughResult:
        limit = _FIXES_PER_LEG * (len(self.drives) + len(self.jumps) + 1)
        for _ in range(limit):
            walk = self._walk()
            if not walk.blocked:
                return self._result(walk)
            self._fix_all(walk)
        _, to_pos, _, _, jump = walk.blocked[0]
        raise NoRouteError(  # detours keep moving each other's start
            f"routing does not settle around the leg to "
            f"{self._entry_words(walk.entries, to_pos)}"
            + (f" made by the DO_JUMP at seq {jump}" if jump is not None else "")
            + ": add a waypoint to the mission where the leg should go")

    def _result(self, walk: _Walk) -> ThroughResult:
        entries = walk.entries
        new_seq = tuple(walk.position_of_item[i] for i in range(len(self.items)))
        inserted = [e.point for e in entries if e.point is not None]
        lats, lons = (np.atleast_1d(v).tolist() for v in self.frame.to_latlon(
            np.array([p[0] for p in inserted]), np.array([p[1] for p in inserted]))) \
            if inserted else ([], [])
        degrees = iter(zip(lats, lons, strict=True))
        items: list[MissionItem] = []
        for entry in entries:
            if entry.item is not None:
                items.append(self._renumbered(self.items[entry.item], new_seq))
                continue
            assert entry.slot is not None
            end = self.items[self.slots[entry.slot].end_item]
            frame = end.frame if end.is_global else Frame.GLOBAL_RELATIVE_ALT_INT
            alt_m = end.alt_m if end.is_global else 0.0
            lat, lon = next(degrees)
            items.append(MissionItem.waypoint(lat, lon, alt_m, frame=frame))
        mission = Mission(tuple(items), self.mission.mission_type,
                          home_seq0=self.mission.home_seq0)
        insertions = [self._insertion(walk, slot) for slot in
                      sorted(self.slots.values(), key=lambda s: s.key)]
        warnings = [*self.warnings, *dict.fromkeys(walk.unchecked)]
        for slot in self.slots.values():
            condition = self.items[slot.key]
            if condition.command in _CONDITIONS:
                warnings.append(
                    f"item {slot.key} {_short_name(condition.command)} now starts at the "
                    f"waypoints inserted before it, not at the item before them")
        positioned = tuple(new_seq[i] for i, d in sorted(self.drives.items())
                           if d.kind is not _Kind.HOME and d.xy is not None)
        return ThroughResult(mission, tuple(insertions), new_seq, self.planner.value,
                             self.prepared.clearance_m, tuple(warnings),
                             self._driven_path(walk), positioned)

    def _driven_path(self, walk: _Walk) -> tuple[XY, ...]:
        """The walk's transitions in driving order (see the module docstring): each DO_JUMP
        is taken the first time it is met and passed after, which ends (every jump taken
        at most once, and the mission goes forward between them)."""
        if self.start is None:
            return ()
        path: list[XY] = [self.start]
        state = _state_key(-1, self.start)
        taken: set[int] = set()
        for _ in range((len(self.jumps) + 1) * (len(walk.entries) + 1)):
            ways = walk.driven.get(state, [])
            way = next((w for w in ways if w[1] is not None and w[1] not in taken), None)
            if way is None:
                way = next((w for w in ways if w[1] is None), None)
            if way is None:
                break  # the mission ends
            to_pos, jump, points, leave = way
            if points is None:
                break  # a position not known (said in the warnings): the path ends here
            if jump is not None:
                taken.add(jump)
            path.extend(p for p in points[1:] if math.dist(p, path[-1]) > _SAME_POINT_M)
            state = _state_key(to_pos, leave)
        return tuple(path)

    def _renumbered(self, item: MissionItem, new_seq: Sequence[int]) -> MissionItem:
        names = _SEQ_PARAMS.get(item.command)
        if not names:
            return item
        changes: dict[str, float] = {}
        for name in names:
            value = getattr(item, name)
            # A value that names no item (NaN, a fraction, beyond the end) is kept as it is:
            # only DO_JUMP's is refused (see _jump), the others ArduPilot refuses itself.
            if math.isfinite(value) and value == math.trunc(value) and 0 <= value < len(new_seq):
                changes[name] = float(new_seq[int(value)])
        return replace(item, param1=changes.get("param1", item.param1),
                       param2=changes.get("param2", item.param2))

    def _insertion(self, walk: _Walk, slot: _Slot) -> Insertion:
        entries = walk.entries
        first = next(k for k, e in enumerate(entries) if e.slot == slot.key)
        source = walk.incoming.get(first)
        drive = self.drives[slot.end_item] if slot.jump is None else None
        if slot.jump is not None:
            landing = self._landing(entries, walk.position_of_item, slot.jump)
            drive = None if landing is None else self._drive_of(entries[landing])
        added_m = 0.0
        if source is not None and drive is not None:
            straight_to = drive.entry(source)
            detour_to = drive.entry(slot.points[-1])
            if straight_to is not None and detour_to is not None:
                added_m = (path_length_m([source, *slot.points, detour_to])
                           - math.dist(source, straight_to))
        from_seq = None
        for k in range(first - 1, -1, -1):
            item = entries[k].item
            if item is not None and item in self.drives:
                from_seq = item
                break
        return Insertion(after_seq=slot.key - 1, from_seq=from_seq, to_seq=slot.end_item,
                         jump_seq=slot.jump, points=slot.points, added_m=max(added_m, 0.0))
