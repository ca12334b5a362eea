"""Running a stored mission in AUTO the way Rover's ``ModeAuto`` and ``AP_Mission`` do.

:class:`MissionExecutor` walks the stored items: it starts each navigation command (STATUSTEXT
"Mission: N WP", a ``MISSION_CURRENT``), steers towards it and, once the rover is within
``WP_RADIUS`` of it (or has passed it), reports it ("Reached waypoint #N",
``MISSION_ITEM_REACHED``) and turns towards the next one at once. A waypoint Rover does not
stop at, between legs long enough, is blended as Rover blends it
(:func:`rover_nfs.planning.corner_model.corner_blend`: the curve that leaves the leg before the
corner and joins the next one as far after it), and reached half-way round the curve, where
the next leg begins. Cutting corners so, the driven track comes closer to obstacles at corners
than the planned legs. (The speed along the curve is the rover's own steering law's, not the
S-curve's.)
The rover stops at the last waypoint and says "Mission Complete"; the mission is then complete
and ``MISSION_CURRENT`` goes on reporting its last navigation item with state COMPLETE (what
the vehicle does next, ``MIS_DONE_BEHAVE``, is :mod:`sitl.vehicle`'s).

Starting, stopping, resuming and setting the current item follow ``AP_Mission``
(``libraries/AP_Mission/AP_Mission.cpp``: ``start``, ``stop``, ``resume``,
``start_or_resume``, ``set_current_cmd``): entering AUTO resumes a stopped mission at its
current item (``MIS_RESTART=0``) and starts a complete one from item 1; setting the current
item while not running moves it to the first navigation item from there and leaves the
mission stopped.

The items a route through several goals and a user's own missions use, as Rover runs them
(``Rover/mode_auto.cpp``, ``AP_Mission.cpp``):

- ``NAV_WAYPOINT`` with a hold (param1, whole seconds: ``AP_Mission`` keeps it in 16 bits and
  ``ModeAuto::do_nav_wp`` reads it as a signed number, so a negative one is none): the rover
  stops at it, says "Reached waypoint #N. Loiter for S seconds" on arriving, and reports the
  item reached once S seconds have passed;
- ``NAV_LOITER_TIME`` likewise (always stopped at, even with no time), then "Finished active
  loiter"; ``NAV_LOITER_UNLIM`` is stopped at for ever (its hold in the text is param3, the
  radius, as Rover's p1 holds it);
- ``NAV_DELAY`` stops the rover ("Delaying S sec") for more than param1 seconds (a relative
  delay; the absolute time of day in params 2-4 is not modelled: no wait);
- ``DO_JUMP`` jumps to param1 param2 times (``-1``: for ever), saying "Mission: N Jump k/n"
  each time; once its repeats are used up its count starts again (so an inner loop runs in
  full on each turn of an outer one), and a target that is no item (0, or past the end) ends
  the mission;
- ``DO_CHANGE_SPEED`` sets the speed (from ``AR_WPNAV_SPEED_MIN``, 0.05 m/s, up; a lower one
  is ignored) until AUTO is entered again; other "do" commands are acknowledged and skipped.

Sans-I/O: the vehicle calls :meth:`MissionExecutor.update` each physics step with the time and
pose, and sends the messages returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum

from rover_nfs.planning.corner_model import DrivingParams, corner_blend
from sitl.codec import MavMessage, mavlink
from sitl.kinematics import LegCommand, Pose, along_path_m, follow_leg, follow_path
from sitl.mission_items import StoredItem
from sitl.vocabulary import statustext

__all__ = ["MissionExecutor", "MissionState", "NavContext"]

_C = mavlink
_NAV_LAST = 95  # MAV_CMD_NAV_LAST: ids up to it are navigation commands
#: ``AR_WPNav::set_speed_max`` refuses a slower speed (``AR_WPNAV_SPEED_MIN``).
_SPEED_MIN_M_S = 0.05
#: A rover this slow at a destination it stops at has arrived (AR_WPNav's braking target is
#: there; Rover SITL reports it at about 0.25 m/s).
_STOPPED_M_S = 0.3
_LOITERS = {_C.MAV_CMD_NAV_LOITER_TIME, _C.MAV_CMD_NAV_LOITER_UNLIM}
#: Where a ``DO_JUMP`` with a target that is no item sends the mission: to its end.
_END_OF_MISSION = -1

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
    #: The hold the vehicle states on arriving ("Loiter for S seconds"; 0: none stated).
    stated_hold_s: int = 0
    #: With a blend: the path driven (the last corner's curve from its middle, the leg, this
    #: corner's curve and a little of the next leg), and how far along it this leg ends.
    path: tuple[tuple[float, float], ...] | None = None
    ends_at_m: float = 0.0


def _whole_hold_s(param: float) -> int:
    """A hold as Rover keeps it: whole seconds in 16 bits (``AP_Mission``'s p1), read as a
    signed number (``ModeAuto::do_nav_wp``), so a negative one, or one past 32767 s, is none."""
    if not math.isfinite(param) or param <= 0:
        return 0
    stored = int(param) & 0xFFFF
    return 0 if stored > 0x7FFF else stored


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
        #: The second half of the last corner's blend, which the next leg starts on.
        self._exit_curve: tuple[tuple[float, float], ...] = ()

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
        self._exit_curve = ()

    def stop(self) -> None:
        """Leaving AUTO: a running mission stops and keeps its current item; a complete one
        stays complete (``ModeAuto::_exit`` stops only a running mission)."""
        if self._run_state is _RunState.RUNNING:
            self._run_state = _RunState.STOPPED
            self._nav = None
            self._exit_curve = ()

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
        self._exit_curve = ()  # a new current item: its leg starts from here, not a blend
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
                target, _said = self._take_jump(index, item, len(items))
                if target == _END_OF_MISSION:
                    break
                if target is not None:
                    index = target
                    continue
            elif do_index is None:
                do_index = index
            index += 1
        return None, do_index

    def _take_jump(self, index: int, item: StoredItem,
                   item_count: int) -> tuple[int | None, MavMessage | None]:
        """Where ``DO_JUMP`` item ``index`` sends the mission (counting the jump, and what the
        vehicle says of it), or ``None`` once its repeats are used up (``-1`` repeats: it
        jumps for ever); :data:`_END_OF_MISSION` for a target that is no item
        (``AP_Mission::get_next_cmd``)."""
        target, repeats = int(item.params[0]), int(item.params[1])
        if target <= 0 or target >= item_count:
            return _END_OF_MISSION, None
        done = self._jump_counts.get(index, 0)
        if repeats >= 0 and done >= repeats:
            # Used up: its count starts again, so that an outer loop runs it in full again.
            self._jump_counts[index] = 0
            return None, None
        self._jump_counts[index] = done + 1
        of = "unlimited" if repeats < 0 else str(repeats)
        return target, statustext(f"Mission: {index} Jump {done + 1}/{of}")

    @staticmethod
    def _blended_towards(nav: _ActiveNav, next_nav: int | None, items: Sequence[StoredItem],
                         ctx: NavContext) -> tuple[float, float] | None:
        """Where the leg after a waypoint Rover blends goes (``None``: it stops there, or the
        next item has no place of its own)."""
        if (nav.command != _C.MAV_CMD_NAV_WAYPOINT or nav.stop_at_destination
                or nav.destination_xy is None or next_nav is None):
            return None
        following = items[next_nav]
        if following.command not in _DRIVE_TO_COMMANDS or (
                following.lat_e7, following.lon_e7) == (0, 0):
            return None
        if any(items[i].command == _C.MAV_CMD_DO_JUMP for i in range(nav.index + 1, next_nav)):
            return None  # where the jump leads is known only once it is taken: no blend
        return ctx.to_local(following.lat_e7, following.lon_e7)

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
            if item.command == _C.MAV_CMD_DO_JUMP:
                # A jump is no command the vehicle starts (AP_Mission::get_next_cmd follows
                # it): no "Mission: N Jump" of its own, no item reached.
                target, said = self._take_jump(index, item, len(items))
                if said is not None:
                    out.append(said)
                if target == _END_OF_MISSION:
                    break
                index = target if target is not None else index + 1
                continue
            out.append(statustext(f"Mission: {index} {_TYPE_NAMES.get(item.command, '?')}"))
            if is_nav_command(item.command):
                out += self._start_nav(index, item, items, origin, now_s, ctx)
                out.append(self.current_message(len(items)))
                return out
            if (item.command == _C.MAV_CMD_DO_CHANGE_SPEED
                    and item.params[1] >= _SPEED_MIN_M_S):
                self.speed_override_m_s = item.params[1]
                out.append(statustext(f"speed: {item.params[1]:.1f} m/s"))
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
        stated_hold_s = 0
        if command == _C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            destination = ctx.home_xy
        elif command in _DRIVE_TO_COMMANDS:
            if item.lat_e7 == 0 and item.lon_e7 == 0:
                destination = origin  # ArduPilot "sanitizes" a zero location to here
            else:
                destination = ctx.to_local(item.lat_e7, item.lon_e7)
            if command in (_C.MAV_CMD_NAV_WAYPOINT, _C.MAV_CMD_NAV_LOITER_TIME):
                stated_hold_s = _whole_hold_s(item.params[0])
                wait_s = float(stated_hold_s)
            elif command == _C.MAV_CMD_NAV_LOITER_UNLIM:
                # Rover keeps the radius (param3) in p1, and states it as the loiter time.
                stated_hold_s = _whole_hold_s(abs(item.params[2]))
                wait_s = math.inf
        elif command == _C.MAV_CMD_NAV_DELAY:
            # Milliseconds, as ModeAuto::do_nav_delay keeps them; waited "more than".
            wait_s = int(max(item.params[0], 0.0) * 1000.0) / 1000.0
            out.append(statustext(f"Delaying {int(wait_s)} sec"))
        next_nav = self._next_nav_after(index, items)
        self._nav_index = index
        # ModeAuto::do_nav_wp: a waypoint with a hold, and every loiter, is stopped at.
        always_stop = command in (_C.MAV_CMD_NAV_LOITER_TIME, _C.MAV_CMD_NAV_LOITER_UNLIM,
                                  _C.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        self._nav = nav = _ActiveNav(
            index, command, destination, origin, wait_s,
            stop_at_destination=wait_s > 0 or next_nav is None or always_stop,
            started_s=now_s, stated_hold_s=stated_hold_s,
        )
        if destination is None:
            self._nav.reached_s = now_s
        entry, self._exit_curve = self._exit_curve, ()
        after = self._blended_towards(nav, next_nav, items, ctx)
        if after is not None:
            assert destination is not None
            blend = _blend(origin, destination, after, ctx,
                           self.speed_override_m_s or ctx.speed_m_s)
            if blend is not None:
                into, self._exit_curve = blend
                nav.path = (*(entry or (origin,)), *into, *self._exit_curve)
                nav.ends_at_m = along_path_m(nav.path, into[-1])[0]
                return out
        if entry and destination is not None:
            nav.path = (*entry, destination)
            nav.ends_at_m = along_path_m(nav.path, destination)[0]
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
        if (nav.reached_s is None and nav.destination_xy is not None
                and self._reached(nav, pose, ctx.wp_radius_m)):
            nav.reached_s = now_s
            if nav.command in _DRIVE_TO_COMMANDS - {_C.MAV_CMD_NAV_RETURN_TO_LAUNCH}:
                if nav.stated_hold_s > 0:
                    out.append(statustext(
                        f"Reached waypoint #{nav.index}. Loiter for {nav.stated_hold_s} seconds"
                    ))
                else:
                    out.append(statustext(f"Reached waypoint #{nav.index}"))
        # ModeAuto::verify_nav_delay waits more than the delay; verify_nav_wp at least the hold.
        waited = (now_s - nav.reached_s > nav.wait_s if nav.command == _C.MAV_CMD_NAV_DELAY
                  else now_s - nav.reached_s >= nav.wait_s) if nav.reached_s is not None else False
        if waited:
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
        if nav.path is not None:
            return follow_path(pose, nav.path, speed_m_s=speed, accel_max_m_s2=ctx.accel_max_m_s2,
                               lookahead_m=_BLEND_LOOKAHEAD_M,
                               stop_at_m=nav.ends_at_m if nav.stop_at_destination else None), out
        command = follow_leg(
            pose, nav.origin_xy, nav.destination_xy,
            speed_m_s=speed, accel_max_m_s2=ctx.accel_max_m_s2,
            lookahead_m=max(ctx.wp_radius_m, 1.0), stop_at_destination=nav.stop_at_destination,
        )
        return command, out

    @staticmethod
    def _reached(nav: _ActiveNav, pose: Pose, wp_radius_m: float) -> bool:
        """Within ``WP_RADIUS`` of the destination, or past it along the leg; a waypoint with a
        hold, and a loiter, only once the rover has (nearly) stopped there: ``AR_WPNav`` counts
        a destination it stops at reached when its braking target has arrived (seen on Rover
        SITL: "Reached waypoint #2. Loiter for 3 seconds" at 0.1 m and 0.25 m/s, seconds after
        entering a 3 m ``WP_RADIUS``). The mission's last plain waypoint, which Rover stops at
        too, keeps the simpler test: reached on entering ``WP_RADIUS``, the rover braking."""
        assert nav.destination_xy is not None
        if nav.path is not None and not nav.stop_at_destination:
            # A blended corner: the leg ends half-way round the curve (Rover's next leg begins).
            here = (pose.x_east_m, pose.y_north_m)
            return along_path_m(nav.path, here)[0] >= nav.ends_at_m
        stands = nav.stated_hold_s > 0 or nav.command in _LOITERS
        if stands and pose.speed_m_s > _STOPPED_M_S:
            return False
        dest = nav.destination_xy
        here = (pose.x_east_m, pose.y_north_m)
        if math.hypot(dest[0] - here[0], dest[1] - here[1]) <= wp_radius_m:
            return True
        # Also reached once past the destination along the leg (AR_WPNav's overshoot test).
        dx, dy = dest[0] - nav.origin_xy[0], dest[1] - nav.origin_xy[1]
        leg_m = math.hypot(dx, dy)
        if leg_m < 1e-6:
            return False
        along_m = ((here[0] - nav.origin_xy[0]) * dx + (here[1] - nav.origin_xy[1]) * dy) / leg_m
        return along_m >= leg_m


#: Along a blend the rover aims this far ahead on the path: on the tightest blend (about 3 m
#: round at ArduPilot's defaults) it runs inside the curve by about a tenth of a metre.
_BLEND_LOOKAHEAD_M = 1.0


def _blend(origin: tuple[float, float], corner: tuple[float, float], after: tuple[float, float],
           ctx: NavContext, speed_m_s: float,
           ) -> tuple[tuple[tuple[float, float], ...], tuple[tuple[float, float], ...]] | None:
    """The curve through ``corner`` (legs from ``origin`` and to ``after``), split at its
    middle, as Rover blends it at ``speed_m_s`` with this ``WP_RADIUS`` and acceleration;
    ``None`` when a leg is too short for the blend (the rover then turns within
    ``WP_RADIUS``) or there is no turn."""
    l1 = math.dist(origin, corner)
    l2 = math.dist(corner, after)
    if l1 < 1e-6 or l2 < 1e-6:
        return None
    h1 = math.atan2(corner[1] - origin[1], corner[0] - origin[0])
    h2 = math.atan2(after[1] - corner[1], after[0] - corner[0])
    turn_deg = (math.degrees(h2 - h1) + 180.0) % 360.0 - 180.0
    if abs(turn_deg) < 1e-3:
        return None
    params = DrivingParams(wp_speed_m_s=speed_m_s, wp_radius_m=ctx.wp_radius_m,
                           atc_accel_max_m_s2=ctx.accel_max_m_s2)
    blend = corner_blend(turn_deg, params)
    if blend.overlap_s <= 0.0 or blend.start_m > 0.5 * min(l1, l2):
        return None
    c, s_ = math.cos(h1), math.sin(h1)
    curve = [(corner[0] + x * c - y * s_, corner[1] + x * s_ + y * c) for x, y in blend.curve]
    mid = len(curve) // 2
    return _thinned(curve[:mid + 1]), _thinned(curve[mid:])


#: The blend's points kept this far apart at least (its ends always): it is sampled every loop
#: step, and the rover follows it each physics step.
_PATH_SPACING_M = 0.25


def _thinned(points: list[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    kept = [points[0]]
    for p in points[1:-1]:
        if math.dist(p, kept[-1]) >= _PATH_SPACING_M:
            kept.append(p)
    return (*kept, points[-1]) if len(points) > 1 else tuple(kept)
