"""Running a stored mission in AUTO the way Rover's ``ModeAuto`` and ``AP_Mission`` do.

:class:`MissionExecutor` walks the stored items: it starts each navigation command (STATUSTEXT
"Mission: N WP", a ``MISSION_CURRENT``), steers towards it and, once the rover is within
``WP_RADIUS`` of it (or has passed it), reports it ("Reached waypoint #N",
``MISSION_ITEM_REACHED``) and turns towards the next one at once. Turning early is what makes
Rover cut corners: the driven track comes closer to obstacles at corners than the planned legs.
The rover stops at the last waypoint, says "Mission Complete" and holds there, still in AUTO.

``DO_JUMP`` repeats (``-1``: for ever), ``DO_CHANGE_SPEED`` changes the speed; delays and
loiters wait; other "do" commands are acknowledged and skipped. Sans-I/O: the vehicle calls
:meth:`MissionExecutor.update` each physics step with the time and pose, and sends the
messages returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum

from sitl.codec import MavMessage, mavlink
from sitl.kinematics import LegCommand, Pose, follow_leg
from sitl.mission_items import StoredItem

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


def _text(text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> MavMessage:
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii")[:50])


def is_nav_command(command: int) -> bool:
    """True for navigation ("may move the vehicle") commands."""
    return command <= _NAV_LAST


class MissionExecutor:
    """Which mission item runs, and the steering towards it."""

    def __init__(self) -> None:
        self.running = False
        self.complete = False
        self._nav: _ActiveNav | None = None
        self._resume_index: int | None = None
        self._jump_counts: dict[int, int] = {}
        #: from DO_CHANGE_SPEED; ``None``: use WP_SPEED
        self.speed_override_m_s: float | None = None

    @property
    def current_index(self) -> int:
        """The item ``MISSION_CURRENT`` reports (0 before any has started)."""
        if self._nav is not None:
            return self._nav.index
        return self._resume_index or 0

    def state(self, item_count: int) -> MissionState:
        """The mission state for ``MISSION_CURRENT``."""
        if item_count <= 1:
            return MissionState.NO_MISSION
        if self.complete:
            return MissionState.COMPLETE
        if self.running:
            return MissionState.ACTIVE
        return MissionState.PAUSED if self._resume_index else MissionState.NOT_STARTED

    def reset(self) -> None:
        """Back to the start (on disarm outside AUTO, as Rover does)."""
        self.running = False
        self.complete = False
        self._nav = None
        self._resume_index = None
        self._jump_counts.clear()
        self.speed_override_m_s = None

    def stop(self) -> None:
        """Pause (leaving AUTO); :meth:`resume` continues with the same item."""
        if self._nav is not None:
            self._resume_index = self._nav.index
        self._nav = None
        self.running = False

    def start_or_resume(
        self, restart: bool, items: Sequence[StoredItem], now_s: float, pose: Pose,
        ctx: NavContext,
    ) -> list[MavMessage]:
        """Begin running (entering AUTO): resume the paused item, or restart from item 1."""
        if restart or self.complete or self._resume_index is None:
            self.reset()
            self.running = True
            return self._advance(1, items, now_s, pose, ctx)
        index = self._resume_index
        self._resume_index = None
        self.running = True
        return self._advance(index, items, now_s, pose, ctx)

    def set_current(
        self, index: int, items: Sequence[StoredItem], now_s: float, pose: Pose,
        ctx: NavContext,
    ) -> tuple[bool, list[MavMessage]]:
        """Jump to item ``index`` (0 means restart); False if there is no such item."""
        if index >= len(items) or len(items) <= 1:
            return False, []
        index = max(index, 1)
        self.complete = False
        if not self.running:
            self._resume_index = index
            return True, [self.current_message(len(items))]
        self._nav = None
        return True, self._advance(index, items, now_s, pose, ctx)

    def current_message(self, item_count: int) -> MavMessage:
        """A ``MISSION_CURRENT`` for the present state (total excludes home, as ArduPilot's)."""
        return mavlink.MAVLink_mission_current_message(
            self.current_index, max(item_count - 1, 0), int(self.state(item_count)), 0
        )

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
            out.append(_text(f"Mission: {index} {_TYPE_NAMES.get(item.command, '?')}"))
            if is_nav_command(item.command):
                out += self._start_nav(index, item, items, origin, now_s, ctx)
                out.append(self.current_message(len(items)))
                return out
            if item.command == _C.MAV_CMD_DO_JUMP:
                target, repeats = int(item.params[0]), int(item.params[1])
                done = self._jump_counts.get(index, 0)
                if repeats < 0 or done < repeats:
                    self._jump_counts[index] = done + 1
                    index = target
                    continue
            elif item.command == _C.MAV_CMD_DO_CHANGE_SPEED and item.params[1] > 0:
                self.speed_override_m_s = item.params[1]
                out.append(_text(f"speed: {item.params[1]:.1f} m/s"))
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
            out.append(_text(f"Delaying {int(wait_s)} sec"))
        next_nav = self._next_nav_after(index, items)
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
        self._nav = None
        self.running = False
        self.complete = True
        return [
            _text("Mission Complete", mavlink.MAV_SEVERITY_NOTICE),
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
                    out.append(_text(
                        f"Reached waypoint #{nav.index}. Loiter for {int(nav.wait_s)} seconds"
                    ))
                else:
                    out.append(_text(f"Reached waypoint #{nav.index}"))
        if nav.reached_s is not None and now_s - nav.reached_s >= nav.wait_s:
            if nav.command == _C.MAV_CMD_NAV_LOITER_TIME:
                out.append(_text("Finished active loiter", mavlink.MAV_SEVERITY_WARNING))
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
