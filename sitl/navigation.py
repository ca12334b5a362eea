"""Running a stored mission in AUTO the way Rover's ``ModeAuto`` and ``AP_Mission`` do.

:class:`MissionExecutor` walks the stored items: it starts each navigation command (STATUSTEXT
"Mission: N WP", a ``MISSION_CURRENT``), steers towards it and, once the rover is within
``WP_RADIUS`` of it (or has passed it), reports it ("Reached waypoint #N",
``MISSION_ITEM_REACHED``) and turns towards the next one at once. Turning early is what makes
Rover cut corners: the driven track comes closer to obstacles at corners than the planned legs.
The rover stops at the last waypoint and says "Mission Complete"; the mission is then complete
and ``MISSION_CURRENT`` goes on reporting its last navigation item with state COMPLETE (what
the vehicle does next, ``MIS_DONE_BEHAVE``, is :mod:`sitl.vehicle`'s).

Starting, stopping, resuming and setting the current item follow ``AP_Mission``
(``libraries/AP_Mission/AP_Mission.cpp``: ``start``, ``stop``, ``resume``,
``start_or_resume``, ``set_current_cmd``): entering AUTO resumes a stopped mission at its
current item (``MIS_RESTART=0``) and starts a complete one from item 1; setting the current
item while not running moves it to the first navigation item from there and leaves the
mission stopped.

``DO_JUMP`` repeats (``-1``: for ever), ``DO_CHANGE_SPEED`` changes the speed; delays and
loiters wait; other "do" commands are acknowledged and skipped. Sans-I/O: the vehicle calls
:meth:`MissionExecutor.update` each physics step with the time and pose, and sends the
messages returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum

from sitl.codec import MavMessage, mavlink
from sitl.kinematics import LegCommand, Pose, follow_leg
from sitl.mission_items import StoredItem
from sitl.vocabulary import statustext

__all__ = ["MissionExecutor", "MissionState", "NavContext"]

_C = mavlink
_NAV_LAST = 95  # MAV_CMD_NAV_LAST: ids up to it are navigation commands

_TYPE_NAMES = {
    _C.MAV_CMD_NAV_WAYPOINT: "WP",
    _C.MAV_CMD_NAV_LOITER_UNLIM: "LoitUnlim",
    _C.MAV_CMD_NAV_LOITER_TIME: "LoitTime",
    _C.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
    _C.MAV_CMD_NAV_LAND: "Land",
    _C.MAV_CMD_NAV_TAKEOFF: "Takeoff",
    _C.MAV_CMD_NAV_SPLINE_WAYPOINT: "SplineWP",
    _C.MAV_CMD_NAV_DELAY: "Delay",
    _C.MAV_CMD_CONDITION_DELAY: "CondDelay",
    _C.MAV_CMD_CONDITION_DISTANCE: "CondDist",
    _C.MAV_CMD_CONDITION_YAW: "CondYaw",
    _C.MAV_CMD_DO_JUMP: "Jump",
    _C.MAV_CMD_DO_CHANGE_SPEED: "ChangeSpeed",
    _C.MAV_CMD_DO_SET_HOME: "SetHome",
    _C.MAV_CMD_DO_SET_SERVO: "SetServo",
    _C.MAV_CMD_DO_SET_RELAY: "SetRelay",
    _C.MAV_CMD_DO_LAND_START: "LandStart",
    _C.MAV_CMD_DO_SET_ROI: "SetROI",
    _C.MAV_CMD_DO_FENCE_ENABLE: "FenceEnable",
    _C.MAV_CMD_DO_SET_REVERSE: "SetReverse",
}
_DRIVE_TO_COMMANDS = {
    _C.MAV_CMD_NAV_WAYPOINT, _C.MAV_CMD_NAV_SPLINE_WAYPOINT, _C.MAV_CMD_NAV_LAND,
    _C.MAV_CMD_NAV_TAKEOFF, _C.MAV_CMD_NAV_LOITER_UNLIM, _C.MAV_CMD_NAV_LOITER_TIME,
    _C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
}


class MissionState(IntEnum):
    """As ``MISSION_CURRENT.mission_state`` reports it."""

    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


@dataclass(frozen=True)
class NavContext:
    """What the executor needs from the vehicle each step."""

    wp_radius_m: float
    speed_m_s: float
    accel_max_m_s2: float
    home_xy: tuple[float, float]
    to_local: Callable[[int, int], tuple[float, float]]  # (lat_e7, lon_e7) → (x, y) metres


@dataclass
class _ActiveNav:
    index: int
    command: int
    destination_xy: tuple[float, float] | None
    origin_xy: tuple[float, float]
    wait_s: float  # loiter or delay at the destination; inf: for ever
    stop_at_destination: bool
    started_s: float
    reached_s: float | None = None


def is_nav_command(command: int) -> bool:
    """True for navigation ("may move the vehicle") commands."""
    return command <= _NAV_LAST


class _RunState(Enum):
    """``AP_Mission``'s ``mission_state``: whether the mission runs, not where it is."""

    STOPPED = "stopped"  # not started yet, left mid-way, or moved to an item while not running
    RUNNING = "running"
    COMPLETE = "complete"


class MissionExecutor:
    """Which mission item runs, and the steering towards it.

    Its state follows ``AP_Mission``: *stopped* (the start state; also after leaving AUTO
    mid-mission or setting the current item while not running), *running*, *complete*. The
    current navigation index (``_nav_cmd.index``) survives stopping and completion: a
    completed mission keeps reporting its last navigation item, and :meth:`resume` continues
    from the stored index.
    """

    def __init__(self) -> None:
        self._run_state = _RunState.STOPPED
        self._nav: _ActiveNav | None = None  # the navigation command being driven
        #: ``AP_Mission._nav_cmd.index``: the current navigation item (``None``: none yet).
        self._nav_index: int | None = None
        #: A "do" item that ``set_current`` found before the navigation item while stopped
        #: (``AP_Mission._do_cmd``): :meth:`resume` runs the mission from it.
        self._do_index: int | None = None
        self._jump_counts: dict[int, int] = {}
        #: from DO_CHANGE_SPEED; ``None``: use WP_SPEED
        self.speed_override_m_s: float | None = None

    @property
    def running(self) -> bool:
        """True while the mission runs (AUTO, started and not complete)."""
        return self._run_state is _RunState.RUNNING

    @property
    def complete(self) -> bool:
        """True once the mission has ended (until it is started again or the current item
        is set)."""
        return self._run_state is _RunState.COMPLETE

    @property
    def current_index(self) -> int:
        """The item ``MISSION_CURRENT`` reports: the current *navigation* item, as
        ``AP_Mission::get_current_nav_index`` (0 when there is none)."""
        if self._nav is not None:
            return self._nav.index
        return self._nav_index if self._nav_index is not None else 0

    def state(self, item_count: int) -> MissionState:
        """The mission state for ``MISSION_CURRENT``, mapped as ArduPilot's
        ``GCS_MAVLINK::mission_state`` does: stopped is NOT_STARTED (ArduPilot never reports
        PAUSED), running ACTIVE, complete COMPLETE; NO_MISSION without items past home."""
        if item_count <= 1:
            return MissionState.NO_MISSION
        if self._run_state is _RunState.COMPLETE:
            return MissionState.COMPLETE
        if self._run_state is _RunState.RUNNING:
            return MissionState.ACTIVE
        return MissionState.NOT_STARTED

    def reset(self) -> None:
        """Back to the first item, keeping the state (``AP_Mission::reset``: Rover does it on
        disarm outside AUTO)."""
        self._nav = None
        self._nav_index = None
        self._do_index = None
        self._jump_counts.clear()
        self.speed_override_m_s = None

    def stop(self) -> None:
        """Leaving AUTO: a running mission stops and keeps its current item; a complete one
        stays complete (``ModeAuto::_exit`` stops only a running mission)."""
        if self._run_state is _RunState.RUNNING:
            self._run_state = _RunState.STOPPED
            self._nav = None

    def start(
        self, items: Sequence[StoredItem], now_s: float, pose: Pose, ctx: NavContext,
    ) -> list[MavMessage]:
        """Run from item 1 (``AP_Mission::start``)."""
        self._run_state = _RunState.RUNNING
        self.reset()
        return self._advance(1, items, now_s, pose, ctx)

    def resume(
        self, items: Sequence[StoredItem], now_s: float, pose: Pose, ctx: NavContext,
    ) -> list[MavMessage]:
        """Continue where the mission stopped (``AP_Mission::resume``): a complete mission, or
        one with no current item, starts from item 1; otherwise the stored navigation item
        runs again from here (or the "do" item set current before it)."""
        if self._run_state is _RunState.COMPLETE or self._nav_index is None or (
                self._nav_index >= len(items)):
            # Past the end: the mission was shortened, and ArduPilot cannot read the item back.
            return self.start(items, now_s, pose, ctx)
        self._run_state = _RunState.RUNNING
        index = self._do_index if self._do_index is not None else self._nav_index
        self._do_index = None
        return self._advance(index, items, now_s, pose, ctx)

    def start_or_resume(
        self, restart: bool, items: Sequence[StoredItem], now_s: float, pose: Pose,
        ctx: NavContext,
    ) -> list[MavMessage]:
        """Begin running on entering AUTO: ``restart`` (``MIS_RESTART=1``) starts from item 1,
        otherwise :meth:`resume`. A speed from ``DO_CHANGE_SPEED`` does not survive: Rover
        re-initialises its waypoint controller on entering AUTO."""
        self.speed_override_m_s = None
        if restart:
            return self.start(items, now_s, pose, ctx)
        return self.resume(items, now_s, pose, ctx)

    def set_current(
        self, index: int, items: Sequence[StoredItem], now_s: float, pose: Pose,
        ctx: NavContext,
    ) -> tuple[bool, list[MavMessage]]:
        """Make item ``index`` current, as ``AP_Mission::set_current_cmd``; False if there is
        no such item, or no navigation item from it on.

        Index 0 means item 1, and setting the current item of a complete mission resets its
        jump counters. While the mission is not running it stays stopped, its current item
        the first *navigation* item at or after ``index`` (a "do" item before it is kept and
        runs first on :meth:`resume`); while it runs, it goes on from ``index`` at once.
        """
        if index >= len(items) or len(items) <= 1:
            return False, []
        if index == 0 or self._run_state is _RunState.COMPLETE:
            self._jump_counts.clear()
            index = max(index, 1)
        if self._run_state is not _RunState.RUNNING:
            self._nav = None
            nav_index, do_index = self._find_nav_from(index, items)
            if nav_index is None:
                self._nav_index = None
                return False, []
            self._nav_index, self._do_index = nav_index, do_index
            self._run_state = _RunState.STOPPED
            return True, [self.current_message(len(items))]
        self._nav = None
        out = self._advance(index, items, now_s, pose, ctx)
        return not self.complete, out

    def current_message(self, item_count: int) -> MavMessage:
        """A ``MISSION_CURRENT`` for the present state (total excludes home, as ArduPilot's)."""
        return mavlink.MAVLink_mission_current_message(
            self.current_index, max(item_count - 1, 0), int(self.state(item_count)), 0
        )

    def _find_nav_from(
        self, index: int, items: Sequence[StoredItem]
    ) -> tuple[int | None, int | None]:
        """The first navigation item at or after ``index`` (following jumps, counting them,
        as ``AP_Mission::get_next_cmd`` does), and the first "do" item met on the way."""
        do_index: int | None = None
        guard = 0
        while index < len(items):
            guard += 1
            if guard > 10 * len(items) + 10:  # a jump loop with no navigation in it
                break
            item = items[index]
            if is_nav_command(item.command):
                return index, do_index
            if item.command == _C.MAV_CMD_DO_JUMP:
                target = self._take_jump(index, item)
                if target is not None:
                    index = target
                    continue
            elif do_index is None:
                do_index = index
            index += 1
        return None, do_index

    def _take_jump(self, index: int, item: StoredItem) -> int | None:
        """Where ``DO_JUMP`` item ``index`` sends the mission (counting the jump), or ``None``
        once its repeats are used up (``-1``: it jumps for ever)."""
        target, repeats = int(item.params[0]), int(item.params[1])
        done = self._jump_counts.get(index, 0)
        if repeats >= 0 and done >= repeats:
            return None
        self._jump_counts[index] = done + 1
        return target

    def _next_nav_after(self, index: int, items: Sequence[StoredItem]) -> int | None:
        for i in range(index + 1, len(items)):
            if is_nav_command(items[i].command):
                return i
        return None

    def _advance(
        self, index: int, items: Sequence[StoredItem], now_s: float, pose: Pose,
        ctx: NavContext,
    ) -> list[MavMessage]:
        out: list[MavMessage] = []
        here = (pose.x_east_m, pose.y_north_m)
        origin = self._nav.destination_xy if self._nav and self._nav.destination_xy else here
        self._nav = None
        guard = 0
        while index < len(items):
            guard += 1
            if guard > 10 * len(items) + 10:  # a jump loop with no navigation in it
                break
            item = items[index]
            out.append(statustext(f"Mission: {index} {_TYPE_NAMES.get(item.command, '?')}"))
            if is_nav_command(item.command):
                out += self._start_nav(index, item, items, origin, now_s, ctx)
                out.append(self.current_message(len(items)))
                return out
            if item.command == _C.MAV_CMD_DO_JUMP:
                target = self._take_jump(index, item)
                if target is not None:
                    index = target
                    continue
            elif item.command == _C.MAV_CMD_DO_CHANGE_SPEED and item.params[1] > 0:
                self.speed_override_m_s = item.params[1]
                out.append(statustext(f"speed: {item.params[1]:.1f} m/s"))
            if item.command != _C.MAV_CMD_DO_JUMP:
                # A "do" item done at once is reported reached, as ArduPilot's
                # ModeAuto::verify_command_callback does (seen on Rover SITL: 1 for the
                # DO_CHANGE_SPEED at seq 1).
                out.append(mavlink.MAVLink_mission_item_reached_message(index))
            index += 1
        out += self._finish(len(items))
        return out

    def _start_nav(
        self, index: int, item: StoredItem, items: Sequence[StoredItem],
        origin: tuple[float, float], now_s: float, ctx: NavContext,
    ) -> list[MavMessage]:
        command = item.command
        out: list[MavMessage] = []
        destination: tuple[float, float] | None = None
        wait_s = 0.0
        if command == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            destination = ctx.home_xy
        elif command in _DRIVE_TO_COMMANDS:
            if item.lat_e7 == 0 and item.lon_e7 == 0:
                destination = origin  # ArduPilot "sanitizes" a zero location to here
            else:
                destination = ctx.to_local(item.lat_e7, item.lon_e7)
            if command in (_C.MAV_CMD_NAV_WAYPOINT, _C.MAV_CMD_NAV_LOITER_TIME):
                wait_s = item.params[0]
            elif command == _C.MAV_CMD_NAV_LOITER_UNLIM:
                wait_s = math.inf
        elif command == _C.MAV_CMD_NAV_DELAY:
            wait_s = max(item.params[0], 0.0)
            out.append(statustext(f"Delaying {int(wait_s)} sec"))
        next_nav = self._next_nav_after(index, items)
        self._nav_index = index
        self._nav = _ActiveNav(
            index, command, destination, origin, wait_s,
            stop_at_destination=wait_s > 0 or next_nav is None
            or command == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
            started_s=now_s,
        )
        if destination is None:
            self._nav.reached_s = now_s
        return out

    def _finish(self, item_count: int) -> list[MavMessage]:
        # The current navigation index stays at the last one: ArduPilot's MISSION_CURRENT
        # goes on reporting the last item of a completed mission (AP_Mission::complete
        # leaves _nav_cmd as it was).
        self._nav = None
        self._do_index = None
        self._run_state = _RunState.COMPLETE
        return [
            statustext("Mission Complete", mavlink.MAV_SEVERITY_NOTICE),
            self.current_message(item_count),
        ]

    def update(
        self, items: Sequence[StoredItem], now_s: float, pose: Pose, ctx: NavContext
    ) -> tuple[LegCommand | None, list[MavMessage]]:
        """One step: the steering command (``None``: stop) and the messages to send."""
        nav = self._nav
        if not self.running or nav is None:
            return None, []
        if nav.index >= len(items):  # the mission was shortened under us
            return None, self._finish(len(items))
        out: list[MavMessage] = []
        here = (pose.x_east_m, pose.y_north_m)
        if (nav.reached_s is None and nav.destination_xy is not None
                and self._reached(nav, here, ctx.wp_radius_m)):
            nav.reached_s = now_s
            if nav.command in _DRIVE_TO_COMMANDS - {_C.MAV_CMD_NAV_RETURN_TO_LAUNCH}:
                if 0 < nav.wait_s < math.inf:
                    out.append(statustext(
                        f"Reached waypoint #{nav.index}. Loiter for {int(nav.wait_s)} seconds"
                    ))
                else:
                    out.append(statustext(f"Reached waypoint #{nav.index}"))
        if nav.reached_s is not None and now_s - nav.reached_s >= nav.wait_s:
            if nav.command == _C.MAV_CMD_NAV_LOITER_TIME:
                out.append(statustext("Finished active loiter", mavlink.MAV_SEVERITY_WARNING))
            out.append(mavlink.MAVLink_mission_item_reached_message(nav.index))
            out += self._advance(nav.index + 1, items, now_s, pose, ctx)
            nav = self._nav
            if nav is None:
                return None, out
        if nav.destination_xy is None or nav.reached_s is not None:
            return None, out
        speed = self.speed_override_m_s or ctx.speed_m_s
        command = follow_leg(
            pose, nav.origin_xy, nav.destination_xy,
            speed_m_s=speed, accel_max_m_s2=ctx.accel_max_m_s2,
            lookahead_m=max(ctx.wp_radius_m, 1.0), stop_at_destination=nav.stop_at_destination,
        )
        return command, out

    @staticmethod
    def _reached(nav: _ActiveNav, here: tuple[float, float], wp_radius_m: float) -> bool:
        assert nav.destination_xy is not None
        dest = nav.destination_xy
        if math.hypot(dest[0] - here[0], dest[1] - here[1]) <= wp_radius_m:
            return True
        # Also reached once past the destination along the leg (AR_WPNav's overshoot test).
        dx, dy = dest[0] - nav.origin_xy[0], dest[1] - nav.origin_xy[1]
        leg_m = math.hypot(dx, dy)
        if leg_m < 1e-6:
            return False
        along_m = ((here[0] - nav.origin_xy[0]) * dx + (here[1] - nav.origin_xy[1]) * dy) / leg_m
        return along_m >= leg_m
