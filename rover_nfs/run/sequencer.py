"""A mission run as a sans-I/O state machine: ready, first item, armed, AUTO, driving, an end.

Fed with the vehicle's messages and the time (``receive(message, now_s)``,
``handle_timer(now_s)``), it returns the commands to send (``messages_to_send()``), what
happened (``events()``) and when it next needs attention (``next_deadline_s()``). It reads no
clock and does no I/O, so tests drive it through refusals, silence, lost messages and stalls in
microseconds. Every phase has a bound: a run always ends with a verdict.

The phases and what moves the run from one to the next (failures aside)::

    WAITING_READY     ready: past initialising, home and position known,   -> LEAVING_AUTO
                      pre-arm healthy, standing at the route's start          (vehicle in AUTO)
                                                                           -> SETTING_CURRENT
    LEAVING_AUTO      the heartbeat shows a mode other than AUTO           -> SETTING_CURRENT
    SETTING_CURRENT   a MISSION_CURRENT shows the mission's first item     -> ARMING
    ARMING            the heartbeat shows the armed flag (refusals that    -> SWITCHING_TO_AUTO
                      clear by themselves are waited for, below)
    SWITCHING_TO_AUTO the heartbeat shows AUTO                             -> STARTING
    STARTING          a MISSION_CURRENT shows the mission running          -> DRIVING
    DRIVING           an end-of-mission signal (below)                     -> COMPLETE
    STOPPING          the heartbeat shows HOLD                             -> STOPPED / FAILED

Why the first three: ArduPilot accepts arming before its EKF has a position and then refuses
AUTO, so the run waits until the vehicle is ready. A finished mission leaves Rover armed in
AUTO, reporting "complete"; a new mission uploaded then does not start by itself, and asking
for AUTO changes nothing, since it is AUTO already. After an interrupted run the vehicle would
resume the new mission at the old run's item. So the run leaves AUTO, sets the first item as
the current one (``MAV_CMD_DO_SET_MISSION_CURRENT``), and enters AUTO afresh, each step
confirmed by what the vehicle reports, never by an acknowledgement alone.

Arming is asked for once per ``retry_interval_s`` until the heartbeat shows it. Every refusal
the vehicle states ("PreArm: ..." or "Arm: ...", :mod:`rover_nfs.run.arming_refusals`) is
read and shown (:class:`ArmingRefused`, once per new reason). A reason that clears by itself
(a freshly booted vehicle: IMUs settling, EKF, GPS) is waited for, up to ``ready_timeout_s``
from the start of the run; one that does not (a battery, a safety switch, a transmitter, a
fence, a mode) fails the run at once, naming it; no reason, or an unknown one, gets
``arm_attempts`` attempts, then the run fails with it.

The end of the mission is taken from every signal the vehicle gives, since on a lossy radio
any one of them may be lost: ``MISSION_ITEM_REACHED`` for the last waypoint; ``MISSION_CURRENT``
with mission_state COMPLETE; the position within the acceptance radius (``WP_RADIUS``) of the
goal while the last waypoint is the current item, or while stopped there; and a mode change at
the goal (Rover's ``MIS_DONE_BEHAVE`` may switch to MANUAL or ACRO at the end).

A user's mission (``run --through``) may loop back over its last waypoint (a ``DO_JUMP``
after it): its last waypoint reached, or the rover there, ends the run only after the vehicle
has said it took the last jump of each such loop ("Mission: N Jump k/k", ``AP_Mission``); one
that never ends by itself (a jump for ever, a ``NAV_LOITER_UNLIM``) or ends elsewhere (an RTL)
ends on the vehicle's word alone: ``MISSION_CURRENT`` COMPLETE or its "Mission Complete". With
a loop the distance left is not known: the watchdog measures progress to the current item
instead, and a new current item is progress.

A route through several goals (:mod:`rover_nfs.run.goals`) has an event per goal reached
(:class:`GoalReached`), at the first of the vehicle's signals for it; the end is still the
mission's last waypoint, and the position alone ends the run only once every goal before it
is reached (a route back to its start stands at its end when it begins).

While driving, a watchdog measures progress as the fall in the distance left along the route:
none for ``stall_timeout_s`` while the speed is below ``stall_speed_m_s``, or none for
``no_progress_timeout_s`` at any speed, and the run puts the vehicle in HOLD and fails with
its own kind of failure. A hold at a goal is no stall: while the rover waits it out (bounded
by the hold plus ``hold_margin_s``) the watchdog stands still, and counts from its end.

The vehicle leaving AUTO or disarming on its own, or a status text of severity ERROR or worse,
ends the run as a vehicle fault (on an error text the run asks for HOLD first); a fence breach
is a kind of its own, and the vehicle's own FENCE_ACTION is left to act, unless the vehicle is
still in AUTO a retry interval later (FENCE_ACTION 0 only reports): then the run puts it in
HOLD; no heartbeat for ``link_timeout_s`` is a lost link: HOLD is sent in case the link
recovers, and the run fails. :meth:`RunSequencer.stop` (Ctrl-C, a script's stop) asks for HOLD
until the heartbeat shows it.
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import ErrorKind, InputError
from rover_nfs.protocol.commands import (
    RoverMode,
    arm_command,
    mode_name,
    request_message_command,
    set_current_command,
    set_message_interval_command,
    set_mode_command,
)
from rover_nfs.run.arming_refusals import ArmingRefusal, Clears, refusal_from_text
from rover_nfs.run.goals import GoalReached, GoalTracker
from rover_nfs.run.progress import MissionRoute
from rover_nfs.run.telemetry import TelemetryTracker, VehicleState

__all__ = [
    "Armed",
    "ArmingRefused",
    "CurrentItemSet",
    "Event",
    "GoalReached",
    "MissionComplete",
    "MissionStarted",
    "ModeConfirmed",
    "Phase",
    "RunConfig",
    "RunFailed",
    "RunSequencer",
    "Stopped",
    "VehicleReady",
    "WaypointReached",
]

Message = Any

# MISSION_CURRENT.mission_state (MAVLink's MISSION_STATE).
_STATE_UNKNOWN = 0
_STATE_NO_MISSION = 1
_STATE_ACTIVE = 3
_STATE_COMPLETE = 5
_STATE_NAMES = {0: "unknown", 1: "no mission", 2: "not started", 3: "active", 4: "paused",
                5: "complete"}
#: ``AP_Mission::increment_jump_times_run``'s words (the count is -1 for ever).
_JUMP_TEXT = re.compile(r"^Mission: (\d+) Jump (\d+)/(-?\d+|unlimited)")
#: ``AP_Mission::complete``'s words, as Rover says them.
_COMPLETE_TEXT = "Mission Complete"


class Phase(enum.Enum):
    IDLE = "idle"
    WAITING_READY = "waiting for the vehicle to be ready"
    LEAVING_AUTO = "leaving the AUTO of a mission from before"
    SETTING_CURRENT = "setting the mission's first item as current"
    ARMING = "arming"
    SWITCHING_TO_AUTO = "switching to AUTO"
    STARTING = "waiting for the mission to start"
    DRIVING = "driving"
    STOPPING = "stopping (HOLD)"
    COMPLETE = "complete"
    STOPPED = "stopped"
    FAILED = "failed"


@dataclass(frozen=True)
class RunConfig:
    """Timing and bounds of a run (seconds of the caller's clock, metres)."""

    #: How long, from the start of the run, the vehicle may take to become ready, to arm while
    #: it refuses for reasons that clear by themselves, and to accept AUTO (ArduPilot's EKF
    #: uses GPS 30-40 s after boot; its IMUs may refuse arming for 25 s).
    ready_timeout_s: float = 90.0
    #: How often a command is repeated while its effect is not seen in the vehicle's reports.
    retry_interval_s: float = 1.0
    #: Attempts at arming while the vehicle gives no reason for refusing, or one not known to
    #: clear by itself (a known passing reason is waited for, a lasting one fails at once).
    arm_attempts: int = 5
    #: How long leaving AUTO and setting the current item may take each.
    command_timeout_s: float = 10.0
    #: No heartbeat for this long is a lost link.
    link_timeout_s: float = 5.0
    #: How long a stop may take to show HOLD in the heartbeat.
    stop_timeout_s: float = 10.0
    #: Stream rate asked of the vehicle for its position.
    position_rate_hz: float = 5.0
    #: In AUTO, how long the vehicle may take to report the mission running.
    start_timeout_s: float = 10.0
    #: No progress for this long while slower than ``stall_speed_m_s`` is a stall.
    stall_timeout_s: float = 15.0
    #: No progress for this long at any speed ends the run too.
    no_progress_timeout_s: float = 60.0
    #: Below this speed the vehicle counts as standing still.
    stall_speed_m_s: float = 0.2
    #: The distance left must fall by this much to count as progress (GPS noise is less).
    progress_min_m: float = 1.0
    #: Within this distance of the goal the mission's end is reached (Rover's ``WP_RADIUS``).
    acceptance_radius_m: float = 2.0
    #: How far the vehicle may stand from the route's start when the run begins.
    start_tolerance_m: float = 5.0
    #: How much longer than its hold a rover may stay at a goal before the watchdog runs
    #: again (the vehicle's word of the hold's end may come late, or be lost).
    hold_margin_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("ready_timeout_s", "retry_interval_s", "command_timeout_s",
                     "link_timeout_s", "stop_timeout_s", "position_rate_hz", "start_timeout_s",
                     "stall_timeout_s", "no_progress_timeout_s", "progress_min_m",
                     "acceptance_radius_m", "start_tolerance_m", "hold_margin_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError("must be a finite number > 0", field=name, value=value)
        speed = self.stall_speed_m_s
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed >= 0):
            raise InputError("must be a finite number >= 0", field="stall_speed_m_s",
                             value=speed)
        if not (isinstance(self.arm_attempts, int) and self.arm_attempts >= 1):
            raise InputError("must be a whole number >= 1", field="arm_attempts",
                             value=self.arm_attempts)


# -- events ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VehicleReady:
    time_s: float

    def __str__(self) -> str:
        return "vehicle ready (position and home known)"


@dataclass(frozen=True)
class CurrentItemSet:
    """The vehicle reports the mission's first item as its current one."""

    seq: int
    time_s: float

    def __str__(self) -> str:
        return f"mission reset to its first item (the vehicle reports item {self.seq})"


@dataclass(frozen=True)
class Armed:
    time_s: float

    def __str__(self) -> str:
        return "armed"


@dataclass(frozen=True)
class ArmingRefused:
    """The vehicle refused to arm and said why ("PreArm: ..." or "Arm: ...")."""

    reason: str
    will_retry: bool
    time_s: float
    #: Whether the reason clears by itself (the vehicle settling after boot).
    clears: Clears = Clears.UNKNOWN

    def __str__(self) -> str:
        then = "trying again" if self.will_retry else "giving up"
        return f"arming refused: {self.reason} ({self.clears.value}); {then}"


@dataclass(frozen=True)
class ModeConfirmed:
    mode: int
    time_s: float

    def __str__(self) -> str:
        return f"{mode_name(self.mode)} confirmed by the heartbeat"


@dataclass(frozen=True)
class MissionStarted:
    """The vehicle reports the new mission running (``MISSION_CURRENT``)."""

    seq: int | None
    time_s: float

    def __str__(self) -> str:
        item = f" (item {self.seq})" if self.seq is not None else ""
        return f"driving the mission{item}"


@dataclass(frozen=True)
class WaypointReached:
    seq: int
    time_s: float
    #: The waypoint's number, 1 for the first (``None`` when the route is not known).
    number: int | None = None
    waypoints: int | None = None

    def __str__(self) -> str:
        if self.number is not None and self.waypoints is not None:
            return f"reached waypoint {self.number}/{self.waypoints} (item {self.seq})"
        return f"item {self.seq} done"


@dataclass(frozen=True)
class MissionComplete:
    time_s: float
    driving_s: float
    #: Which signal showed the end (the others may have been lost).
    how: str = "the last waypoint was reached"

    def __str__(self) -> str:
        return f"goal reached after {self.driving_s:.1f} s ({self.how})"


@dataclass(frozen=True)
class Stopped:
    """The vehicle is in HOLD after :meth:`RunSequencer.stop`."""

    reason: str
    time_s: float

    def __str__(self) -> str:
        return f"stopped: {self.reason}; the rover is in HOLD"


@dataclass(frozen=True)
class RunFailed:
    """The run ended without completing, for a reason of ``kind``."""

    reason: str
    kind: ErrorKind
    time_s: float
    #: Whether the heartbeat showed HOLD after the failure (the vehicle is stopped).
    holding: bool = False

    def __str__(self) -> str:
        return f"run failed: {self.reason}"


Event = (VehicleReady | CurrentItemSet | ArmingRefused | Armed | ModeConfirmed
         | MissionStarted | WaypointReached | GoalReached | MissionComplete | Stopped
         | RunFailed)


@dataclass
class _Pending:
    """The command being repeated in the current phase, and the phase's deadline."""

    next_send_s: float = 0.0
    attempts: int = 0
    first_sent_s: float | None = None
    deadline_s: float = math.inf


@dataclass
class _ArmingWait:
    """What the arming phase has heard: the texts read so far, the latest refusal, the last
    one shown, and the attempts made without a reason known to clear by itself."""

    texts_read: int = 0
    refusal: ArmingRefusal | None = None
    shown: str | None = None
    unexplained_attempts: int = 0


@dataclass
class _Progress:
    """The watchdog's record: the least distance left so far, and when it last fell."""

    best_left_m: float = math.inf
    best_s: float = 0.0
    left_m: float | None = None
    at_goal_since_s: float | None = None
    stopped_at_goal_since_s: float | None = None
    #: With a loop: the item progress is measured to (a new one is progress).
    target_seq: int | None = None


class RunSequencer:
    """Runs an uploaded mission whose last waypoint has sequence number ``last_seq`` (and
    whose last item is ``last_item_seq``, the same by default).

    ``route`` (the mission's waypoints, :class:`MissionRoute`) gives the goal, the distance
    left and the route's start; without it the run can only take the vehicle's word for its
    end and for progress (reached waypoints).
    """

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int = 1,
        last_seq: int | None = None,
        route: MissionRoute | None = None,
        first_item_seq: int = 1,
        config: RunConfig | None = None,
        last_item_seq: int | None = None,
    ) -> None:
        if last_seq is None:
            if route is None:
                raise ValueError("give last_seq or route")
            last_seq = route.last_seq
        self.config = config or RunConfig()
        self.target = (target_system, target_component)
        self.telemetry = TelemetryTracker(target_system, target_component)
        self.route = route
        self.last_seq = last_seq
        #: The mission's last item (default: its last waypoint): a user's mission may go on
        #: past it (an RTL, a DO_JUMP back).
        self.last_item_seq = last_seq if last_item_seq is None else max(last_item_seq, last_seq)
        self.first_item_seq = first_item_seq
        self.first_waypoint_seq = route.first_seq if route is not None else first_item_seq
        self.phase = Phase.IDLE
        self.failure: RunFailed | None = None
        self._out: list[Message] = []
        self._events: list[Event] = []
        self._pending = _Pending()
        self._progress = _Progress()
        self._now_s = 0.0
        self._started_s = 0.0
        self._driving_since_s: float | None = None
        self._reset_s: float | None = None  # when the first item was confirmed as current
        self._auto_s: float | None = None  # when the heartbeat first showed AUTO
        self._running_seen = False
        self._reached: dict[int, float] = {}  # seq -> when, since the first item was set
        self._stop_reason: str | None = None
        self._stop_kind: ErrorKind = ErrorKind.INTERRUPTED
        self._texts_seen = 0
        self._arming = _ArmingWait()
        self._driving_texts_from = 0
        self._left_auto_s: float | None = None
        self._breach_s: float | None = None  # when a fence breach was first seen in AUTO
        #: The goals reached so far, and the hold at one (``None``: no route to follow).
        self.goals = None if route is None else GoalTracker(
            route, acceptance_radius_m=self.config.acceptance_radius_m,
            margin_s=self.config.hold_margin_s)
        self._goal_texts_from = 0
        #: The jumps that loop back over the last waypoint: the times each has been taken.
        self._end_jump_runs = {} if route is None else {seq: 0 for seq, _n in route.end_jumps}
        #: When the last of those loops was taken for the last time (-inf: none to wait for).
        self._laps_done_s: float | None = (
            -math.inf if route is None or not route.end_jumps else None)
        self._last_reached_s: float | None = None  # the latest report of the last waypoint
        self._complete_text_s: float | None = None

    def __repr__(self) -> str:
        return (f"<RunSequencer {self.phase.name} vehicle {self.target[0]}/{self.target[1]} "
                f"items {self.first_item_seq}..{self.last_item_seq}>")

    # -- the caller's interface ---------------------------------------------------------------

    @property
    def state(self) -> VehicleState:
        return self.telemetry.state

    @property
    def finished(self) -> bool:
        return self.phase in (Phase.COMPLETE, Phase.STOPPED, Phase.FAILED)

    @property
    def driving_since_s(self) -> float | None:
        return self._driving_since_s

    @property
    def distance_left_m(self) -> float | None:
        """Metres left along the route, from the latest position (``None``: not known)."""
        return self._progress.left_m

    @property
    def waypoint_number(self) -> int | None:
        """The current waypoint's number (1 for the first), from ``MISSION_CURRENT``."""
        if self.route is None:
            return self.state.mission_current_seq
        return self.route.waypoint_number(self.state.mission_current_seq)

    @property
    def waypoint_count(self) -> int:
        return self.route.waypoint_count if self.route is not None else self.last_seq

    @property
    def goals_reached(self) -> list[GoalReached]:
        """The goals reached so far, in visiting order (empty without a route)."""
        return [] if self.goals is None else list(self.goals.reached)

    @property
    def goal_number(self) -> int | None:
        """The goal being driven to (1 for the first; ``None``: all reached, or no route)."""
        return None if self.goals is None else self.goals.next_number

    @property
    def goal_count(self) -> int:
        return 1 if self.goals is None else self.goals.count

    def start(self, now_s: float) -> None:
        """Begin: ask for position and mission streams and home, and wait until ready."""
        if self.phase is not Phase.IDLE:
            raise RuntimeError(f"run already started ({self.phase.value})")
        self._started_s = now_s
        self._now_s = now_s
        self._out += [
            set_message_interval_command(
                self.target, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                self.config.position_rate_hz),
            set_message_interval_command(self.target, mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT,
                                         1.0),
        ]
        self._enter(Phase.WAITING_READY, now_s, deadline_s=now_s + self.config.ready_timeout_s)
        self._act(now_s)

    def stop(self, reason: str, now_s: float, *,
             kind: ErrorKind = ErrorKind.INTERRUPTED) -> None:
        """Stop the vehicle: HOLD until the heartbeat shows it (Ctrl-C, a script's stop)."""
        if self.finished or self.phase is Phase.STOPPING:
            return
        self._stop_reason = reason
        self._stop_kind = kind
        self._enter(Phase.STOPPING, now_s, deadline_s=now_s + self.config.stop_timeout_s)
        self._act(now_s)

    def cancel(self, now_s: float) -> None:
        """Ctrl-C: :meth:`stop` with the user's reason (the loop's cancel)."""
        self.stop("interrupted (Ctrl-C)", now_s, kind=ErrorKind.INTERRUPTED)

    def receive(self, message: Message, now_s: float) -> None:
        if self.finished or not self.telemetry.receive(message, now_s):
            return
        kind = message.get_type()
        if kind == "MISSION_ITEM_REACHED":
            self._on_reached(int(message.seq), now_s)
        elif kind == "GLOBAL_POSITION_INT" and self.state.lat_deg is not None:
            self._on_position(now_s)
        elif kind == "MISSION_CURRENT":
            self._on_mission_current(now_s)
        elif kind == "STATUSTEXT":
            self._on_goal_texts(now_s)
        self._act(now_s)

    def handle_timer(self, now_s: float) -> None:
        if not self.finished:
            self._act(now_s)

    def next_deadline_s(self) -> float | None:
        if self.finished or self.phase is Phase.IDLE:
            return None
        candidates = [self._pending.next_send_s, self._pending.deadline_s]
        if self.phase is Phase.DRIVING:
            candidates += self._watchdog_deadlines()
        for since_s in (self._left_auto_s, self._breach_s):
            if since_s is not None and since_s + self.config.retry_interval_s > self._now_s:
                candidates.append(since_s + self.config.retry_interval_s)
        link_deadline_s = self._link_reference_s() + self.config.link_timeout_s
        if link_deadline_s > self._now_s:  # once passed, it needs no more wake-ups
            candidates.append(link_deadline_s)
        future = [t for t in candidates if math.isfinite(t)]
        return min(future) if future else None

    def messages_to_send(self) -> list[Message]:
        out, self._out = self._out, []
        return out

    def events(self) -> list[Event]:
        out, self._events = self._events, []
        return out

    # -- what arrives -------------------------------------------------------------------------

    def _on_reached(self, seq: int, now_s: float) -> None:
        # Only reports of the new mission count: the first item must have been set since.
        if self._reset_s is None:
            return
        if seq == self.last_seq:
            self._last_reached_s = now_s  # each lap's
        if seq in self._reached:
            return
        self._reached[seq] = now_s
        number = self.route.number_of_waypoint(seq) if self.route is not None else None
        self._events.append(WaypointReached(seq, now_s, number, self.waypoint_count
                                            if number is not None else None))
        if self.goals is not None and self._auto_s is not None:
            self.goals.on_item_reached(seq, now_s)
            self._events += self.goals.events()

    def _on_goal_texts(self, now_s: float) -> None:
        """The vehicle's "Reached waypoint #N" words, once it drives this run's mission."""
        texts = self.state.texts
        if self.goals is None or self._auto_s is None:
            self._goal_texts_from = len(texts)
            return
        for text in texts[max(self._goal_texts_from, self._driving_texts_from):]:
            self.goals.on_text(text.text, text.time_s)
            self._on_mission_text(text.text, text.time_s)
        self._goal_texts_from = len(texts)
        self._events += self.goals.events()

    def _on_mission_text(self, text: str, now_s: float) -> None:
        """The vehicle's words of its mission's course: a jump taken, the mission complete."""
        if text.startswith(_COMPLETE_TEXT):
            self._complete_text_s = now_s
            return
        match = _JUMP_TEXT.match(text)
        if match is None or self.route is None or self._laps_done_s is not None:
            return
        seq = int(match.group(1))
        if seq in self._end_jump_runs:
            self._end_jump_runs[seq] = int(match.group(2))
            repeats = dict(self.route.end_jumps)
            if all(runs >= repeats[jump] >= 0 for jump, runs in self._end_jump_runs.items()):
                self._laps_done_s = now_s
                # The vehicle reports the last waypoint reached before it says the jump
                # (maybe at the same time): that report is of the lap before.
                self._last_reached_s = None

    def _on_position(self, now_s: float) -> None:
        if self.route is None or self.phase not in (Phase.STARTING, Phase.DRIVING):
            return
        s = self.state
        assert s.lat_deg is not None and s.lon_deg is not None
        here = self.route.to_local(s.lat_deg, s.lon_deg)
        current = s.mission_current_seq if self._running_seen else None
        goals = self.goals
        assert goals is not None  # there is a route
        goals.on_position(here, s.lat_deg, s.lon_deg, now_s)
        self._events += goals.events()
        p = self._progress
        if self.route.left_unknown is not None:
            # Which lap is the vehicle's count, or the end is no waypoint: the distance to
            # the current item instead, and circling a NAV_LOITER_TURNS (no nearer to
            # anything) counts while the rover moves.
            p.left_m = None
            target = self.route.target_of_seq(current)
            measure_m = None if target is None else math.dist(here, target)
            if current in self.route.circle_seqs and (
                    (s.speed_m_s or 0.0) >= self.config.stall_speed_m_s):
                p.best_s = now_s
        else:
            p.left_m = measure_m = self.route.distance_left_m(
                here, current, goals_reached=goals.reached_count)
        if measure_m is not None and measure_m < p.best_left_m - self.config.progress_min_m:
            p.best_left_m, p.best_s = measure_m, now_s
        at_goal = self.route.distance_to_goal_m(here) <= self.config.acceptance_radius_m
        slow = (s.speed_m_s or 0.0) < max(self.config.stall_speed_m_s, 1e-9)
        if not at_goal:
            p.at_goal_since_s = None
        elif p.at_goal_since_s is None:
            p.at_goal_since_s = now_s
        if not (at_goal and slow):
            p.stopped_at_goal_since_s = None
        elif p.stopped_at_goal_since_s is None:
            p.stopped_at_goal_since_s = now_s

    def _on_mission_current(self, now_s: float) -> None:
        s = self.state
        if (self._auto_s is None or s.mission_current_time_s is None
                or s.mission_current_time_s < self._auto_s):
            return  # only reports made since the heartbeat showed AUTO tell the mission runs
        seq = s.mission_current_seq
        state = s.mission_state or _STATE_UNKNOWN
        in_mission = seq is not None and self.first_item_seq <= seq <= self.last_item_seq
        if not self._running_seen and (
                state == _STATE_ACTIVE or (state == _STATE_UNKNOWN and in_mission)):
            self._running_seen = True
        if self._running_seen and in_mission and seq is not None and self.goals is not None:
            # This run's mission goes on at ``seq``: the goals before it are behind.
            self.goals.on_current(seq, now_s)
            self._events += self.goals.events()
        p = self._progress
        if (self.route is not None and self.route.left_unknown is not None and self._running_seen
                and seq is not None and seq != p.target_seq):
            # A new current item is progress, and is what progress is measured to.
            p.target_seq, p.best_left_m, p.best_s = seq, math.inf, now_s

    # -- the machine --------------------------------------------------------------------------

    def _enter(self, phase: Phase, now_s: float, *, deadline_s: float = math.inf) -> None:
        self.phase = phase
        self._pending = _Pending(next_send_s=now_s, deadline_s=deadline_s)

    def _fail(self, reason: str, kind: ErrorKind, now_s: float) -> None:
        holding = self.state.custom_mode == RoverMode.HOLD
        self.failure = RunFailed(reason, kind, now_s, holding=holding)
        self.phase = Phase.FAILED
        self._events.append(self.failure)

    def _complete(self, how: str, now_s: float) -> None:
        if self.goals is not None:
            self.goals.on_mission_end(now_s, how)
            self._events += self.goals.events()
        self.phase = Phase.COMPLETE
        started = self._driving_since_s if self._driving_since_s is not None else now_s
        self._events.append(MissionComplete(now_s, now_s - started, how))

    def _due(self, now_s: float) -> bool:
        """True (and schedules the next repeat) when the current command should be sent."""
        if now_s + 1e-9 < self._pending.next_send_s:
            return False
        self._pending.next_send_s = now_s + self.config.retry_interval_s
        self._pending.attempts += 1
        if self._pending.first_sent_s is None:
            self._pending.first_sent_s = now_s
        return True

    def _link_reference_s(self) -> float:
        last = self.state.last_heartbeat_s
        return last if last is not None else self._started_s

    def _link_ok(self, now_s: float) -> bool:
        return now_s - self._link_reference_s() < self.config.link_timeout_s

    def _act(self, now_s: float) -> None:
        self._now_s = max(self._now_s, now_s)
        if self.phase is Phase.STOPPING:
            self._act_stopping(now_s)
            return
        if not self._link_ok(now_s):
            if self.phase in (Phase.STARTING, Phase.DRIVING):
                self.stop("link lost", now_s, kind=ErrorKind.LINK)
            else:
                self._fail(f"no heartbeat from the vehicle for {self.config.link_timeout_s:g} s "
                           f"while {self.phase.value}", ErrorKind.LINK, now_s)
            return
        handler = self._HANDLERS.get(self.phase)
        if handler is not None:
            handler(self, now_s)

    # -- one handler per phase ----------------------------------------------------------------

    def _act_waiting_ready(self, now_s: float) -> None:
        self._texts_seen = len(self.state.texts)  # texts before the mission are no faults
        if self._ready():
            away = self._distance_from_start_m()
            if away is not None and away > self.config.start_tolerance_m:
                self._fail(f"the vehicle is {away:.1f} m from the route's start, more than "
                           f"{self.config.start_tolerance_m:g} m: it has moved since the route "
                           "was planned, or the start given is not where it stands",
                           ErrorKind.VEHICLE_POSITION, now_s)
                return
            self._events.append(VehicleReady(now_s))
            if self.state.custom_mode == RoverMode.AUTO:
                self._enter(Phase.LEAVING_AUTO, now_s,
                            deadline_s=now_s + self.config.command_timeout_s)
            else:
                self._enter(Phase.SETTING_CURRENT, now_s,
                            deadline_s=now_s + self.config.command_timeout_s)
            self._act(now_s)
            return
        if now_s >= self._pending.deadline_s:
            self._fail(self._not_ready_reason(), ErrorKind.VEHICLE_FAULT, now_s)
            return
        if self._due(now_s):
            self._out.append(
                request_message_command(self.target, mavlink2.MAVLINK_MSG_ID_HOME_POSITION))

    def _act_leaving_auto(self, now_s: float) -> None:
        s = self.state
        if s.custom_mode != RoverMode.AUTO:
            self._enter(Phase.SETTING_CURRENT, now_s,
                        deadline_s=now_s + self.config.command_timeout_s)
            self._act(now_s)
            return
        if now_s >= self._pending.deadline_s:
            self._fail("the vehicle stayed in AUTO with the mission from before (HOLD was "
                       f"asked for {self.config.command_timeout_s:g} s), so the new one "
                       "cannot be started", ErrorKind.VEHICLE_REJECTED, now_s)
            return
        if self._due(now_s):
            self._out.append(set_mode_command(self.target, RoverMode.HOLD))

    def _act_setting_current(self, now_s: float) -> None:
        s = self.state
        sent_s = self._pending.first_sent_s
        if (sent_s is not None and s.mission_current_time_s is not None
                and s.mission_current_time_s >= sent_s and self._shows_first_item()):
            total = self._reported_total()
            if total is not None and total != self.last_item_seq:
                self._fail(f"the vehicle's mission has {total + 1} items, the one uploaded "
                           f"{self.last_item_seq + 1}: it changed since the upload",
                           ErrorKind.VERIFY_FAILED, now_s)
                return
            self._reset_s = now_s
            self._events.append(CurrentItemSet(int(s.mission_current_seq or 0), now_s))
            self._enter(Phase.ARMING, now_s,
                        deadline_s=self._started_s + self.config.ready_timeout_s)
            self._arming = _ArmingWait(texts_read=len(s.texts))
            self._act(now_s)
            return
        if now_s >= self._pending.deadline_s:
            self._fail(f"the vehicle did not make item {self.first_item_seq} its current "
                       f"mission item within {self.config.command_timeout_s:g} s "
                       f"({self._mission_current_text()})", ErrorKind.VEHICLE_REJECTED, now_s)
            return
        if self._due(now_s):
            self._out.append(set_current_command(self.target, self.first_item_seq))

    def _act_arming(self, now_s: float) -> None:
        s = self.state
        if s.armed:
            self._events.append(Armed(now_s))
            self._enter(Phase.SWITCHING_TO_AUTO, now_s,
                        deadline_s=max(self._pending.deadline_s,
                                       now_s + 10 * self.config.retry_interval_s))
            self._act(now_s)
            return
        c = self.config
        wait = self._arming
        refusal = self._read_arming_refusals(now_s)
        if refusal is not None and refusal.clears is Clears.NEVER:
            self._fail(f"the vehicle refused to arm: {refusal.text} (this does not clear by "
                       "itself: it needs someone at the vehicle or its settings)",
                       ErrorKind.VEHICLE_REJECTED, now_s)
            return
        settling = wait.refusal is not None and wait.refusal.clears is Clears.BY_ITSELF
        due = now_s + 1e-9 >= self._pending.next_send_s
        if settling and now_s >= self._pending.deadline_s:
            assert wait.refusal is not None
            self._fail(f"the vehicle did not arm within {c.ready_timeout_s:g} s of the start: "
                       f"it still says {wait.refusal.text} (this usually clears by itself "
                       "after boot; allow longer with a larger ready timeout)",
                       ErrorKind.VEHICLE_REJECTED, now_s)
            return
        if not settling and wait.unexplained_attempts >= c.arm_attempts and due:
            reason = (wait.refusal.text if wait.refusal is not None
                      else self._last_refusal_text() or "no reason given")
            self._fail(f"the vehicle did not arm ({reason})", ErrorKind.VEHICLE_REJECTED, now_s)
            return
        if self._due(now_s):
            if not settling:
                wait.unexplained_attempts += 1
            self._out.append(arm_command(self.target, arm=True))

    def _read_arming_refusals(self, now_s: float) -> ArmingRefusal | None:
        """The refusals stated since the last look, each new reason shown once; returns the
        one that ends the wait (a lasting reason) if any, else the latest."""
        wait = self._arming
        texts = self.state.texts
        latest: ArmingRefusal | None = None
        for text in texts[wait.texts_read:]:
            refusal = refusal_from_text(text.text)
            if refusal is None:
                continue
            wait.refusal = latest = refusal
            if refusal.text != wait.shown:
                wait.shown = refusal.text
                self._events.append(ArmingRefused(
                    refusal.text, self._will_retry(refusal, now_s), now_s, refusal.clears))
            if refusal.clears is Clears.NEVER:
                break
        wait.texts_read = len(texts)
        return latest

    def _will_retry(self, refusal: ArmingRefusal, now_s: float) -> bool:
        if refusal.clears is Clears.BY_ITSELF:
            return now_s < self._pending.deadline_s
        if refusal.clears is Clears.UNKNOWN:
            return self._arming.unexplained_attempts < self.config.arm_attempts
        return False

    def _act_switching_to_auto(self, now_s: float) -> None:
        s = self.state
        if s.custom_mode == RoverMode.AUTO:
            self._events.append(ModeConfirmed(RoverMode.AUTO, now_s))
            self._auto_s = now_s
            self._driving_since_s = now_s
            self._driving_texts_from = len(s.texts)
            self._texts_seen = len(s.texts)
            self._on_mission_current(now_s)  # a report that came with the heartbeat
            self._enter(Phase.STARTING, now_s, deadline_s=now_s + self.config.start_timeout_s)
            self._pending.next_send_s = math.inf
            self._act(now_s)
            return
        if not s.armed and self._pending.attempts > 0:
            self._fail("the vehicle disarmed before AUTO", ErrorKind.VEHICLE_FAULT, now_s)
            return
        if now_s >= self._pending.deadline_s:
            reason = self._last_text("Flight mode change failed") or self._last_text(
                "No Mission") or f"still in {mode_name(s.custom_mode or 0)}"
            # Armed but not driving: don't leave it armed in a manual mode.
            self._out.append(arm_command(self.target, arm=False))
            self._fail(f"the vehicle did not switch to AUTO ({reason}); disarmed",
                       ErrorKind.VEHICLE_REJECTED, now_s)
            return
        if self._due(now_s):
            self._out.append(set_mode_command(self.target, RoverMode.AUTO))

    def _act_starting(self, now_s: float) -> None:
        how = self._end_signal(now_s)
        if how is not None:  # a mission short enough to end before it was seen running
            self._complete(how, now_s)
            return
        if self._vehicle_fault(now_s):
            return
        if self._running_seen or self._reached:
            self._events.append(MissionStarted(self.state.mission_current_seq, now_s))
            self._progress = _Progress(best_s=now_s)
            self._enter(Phase.DRIVING, now_s)
            self._pending.next_send_s = math.inf
            self._on_position(now_s)
            self._act(now_s)
            return
        if now_s >= self._pending.deadline_s:
            self.stop(f"in AUTO, but the vehicle did not start the mission within "
                      f"{self.config.start_timeout_s:g} s ({self._mission_current_text()})",
                      now_s, kind=ErrorKind.NO_PROGRESS)

    def _act_driving(self, now_s: float) -> None:
        how = self._end_signal(now_s)
        if how is not None:
            self._complete(how, now_s)
            return
        if self._vehicle_fault(now_s):
            return
        stall = self._stall_reason(now_s)
        if stall is not None:
            self.stop(stall, now_s, kind=ErrorKind.NO_PROGRESS)

    def _act_stopping(self, now_s: float) -> None:
        s = self.state
        reason = self._stop_reason or "stopped"
        if s.custom_mode == RoverMode.HOLD and self._link_ok(now_s):
            if self._stop_kind == ErrorKind.INTERRUPTED:
                self.phase = Phase.STOPPED
                self._events.append(Stopped(reason, now_s))
            else:
                self._fail(f"{reason}; the vehicle is in HOLD", self._stop_kind, now_s)
            return
        if now_s >= self._pending.deadline_s:
            if self._stop_kind == ErrorKind.INTERRUPTED:
                self._fail(f"{reason}; HOLD was not confirmed by the vehicle within "
                           f"{self.config.stop_timeout_s:g} s", ErrorKind.LINK, now_s)
            else:
                self._fail(f"{reason}; HOLD could not be confirmed", self._stop_kind, now_s)
            return
        if self._due(now_s):
            self._out.append(set_mode_command(self.target, RoverMode.HOLD))

    _HANDLERS: ClassVar[dict[Phase, Callable[[RunSequencer, float], None]]] = {
        Phase.WAITING_READY: _act_waiting_ready,
        Phase.LEAVING_AUTO: _act_leaving_auto,
        Phase.SETTING_CURRENT: _act_setting_current,
        Phase.ARMING: _act_arming,
        Phase.SWITCHING_TO_AUTO: _act_switching_to_auto,
        Phase.STARTING: _act_starting,
        Phase.DRIVING: _act_driving,
    }

    # -- the end, faults and the watchdog -----------------------------------------------------

    def _end_signal(self, now_s: float) -> str | None:
        """Which report shows the mission ended, if any does (each one may be lost alone)."""
        s = self.state
        # After the last lap over the last waypoint began (at once without such a loop).
        laps_done_s = self._laps_done_s
        if self.route is not None and self.route.end_by_vehicle_only:
            laps_done_s = None
        if laps_done_s is not None and self._last_reached_s is not None and (
                self._last_reached_s >= laps_done_s):
            return "the vehicle reported the last waypoint reached"
        reported_after_auto = (self._auto_s is not None and s.mission_current_time_s is not None
                               and s.mission_current_time_s >= self._auto_s)
        if reported_after_auto and s.mission_state == _STATE_COMPLETE and (
                self._running_seen or self._at_goal()):
            return "the vehicle reported the mission complete"
        # Its words too where its own reports are the only end known (a loop, an RTL).
        if self._complete_text_s is not None and self._running_seen and (
                self.route is not None and self.route.left_unknown is not None):
            return f"the vehicle said \"{_COMPLETE_TEXT}\""
        away = self._distance_to_goal_m()
        if away is None or away > self.config.acceptance_radius_m or laps_done_s is None:
            return None
        if self.goals is not None and not self.goals.only_end_left():
            return None  # at the end's place, with goals still to visit (it comes back here)
        if self.goals is not None and self.goals.holding_at_end(now_s):
            return None  # the last goal's hold: the mission ends when it does
        # The position alone decides only after the vehicle's own reports have had a retry
        # interval to arrive: they are the vehicle's verdict, ours is the fallback.
        p = self._progress
        settle_s = self.config.retry_interval_s
        if (self._running_seen and s.mission_current_seq == self.last_seq
                and p.at_goal_since_s is not None and p.at_goal_since_s >= laps_done_s
                and now_s - p.at_goal_since_s >= settle_s):
            return (f"on the last leg, {away:.1f} m from the goal: within the acceptance "
                    f"radius {self.config.acceptance_radius_m:g} m")
        if p.stopped_at_goal_since_s is not None and p.stopped_at_goal_since_s >= laps_done_s and (
                now_s - p.stopped_at_goal_since_s >= settle_s):
            return f"stopped {away:.1f} m from the goal"
        if self._left_auto_s is not None and s.custom_mode != RoverMode.AUTO:
            return f"the vehicle switched to {mode_name(s.custom_mode or 0)} at the goal"
        return None

    def _vehicle_fault(self, now_s: float) -> bool:
        """Ends the run on a fence breach, an error text, a disarm or leaving AUTO; True if so."""
        s = self.state
        breach = self._fence_text_while_driving()
        if breach is not None:
            if s.custom_mode != RoverMode.AUTO:
                # The vehicle's own fence action (FENCE_ACTION) is under way: don't override it.
                self._fail(f"fence breach: {breach}; the vehicle is now in "
                           f"{mode_name(s.custom_mode or 0)}", ErrorKind.FENCE_BREACH, now_s)
                return True
            # Still in AUTO: its action may show in the next heartbeat (give it a retry
            # interval); after that it is one that only reports (FENCE_ACTION 0), and the rover
            # would drive on outside its fence with nobody in charge: HOLD.
            if self._breach_s is None:
                self._breach_s = now_s
            elif now_s >= self._breach_s + self.config.retry_interval_s - 1e-9:
                self.stop(f"fence breach: {breach}; the vehicle drove on in AUTO (its fence "
                          "action only reports the breach)", now_s, kind=ErrorKind.FENCE_BREACH)
            return True
        error_text = self._new_error_text()
        if error_text is not None:
            self.stop(f"the vehicle reported an error: {error_text}", now_s,
                      kind=ErrorKind.VEHICLE_FAULT)
            return True
        if not s.armed:
            self._fail("the vehicle disarmed during the mission", ErrorKind.VEHICLE_FAULT, now_s)
            return True
        if s.custom_mode != RoverMode.AUTO:
            # The heartbeat may show the fence action (or the mission's end behaviour) before
            # the text or report that explains it arrives: give it one retry interval.
            if self._left_auto_s is None:
                self._left_auto_s = now_s
            elif now_s >= self._left_auto_s + self.config.retry_interval_s - 1e-9:
                self._fail(
                    f"the vehicle left AUTO by itself: now {mode_name(s.custom_mode or 0)}",
                    ErrorKind.VEHICLE_FAULT, now_s)
            return True
        self._left_auto_s = None
        return False

    def _stall_reason(self, now_s: float) -> str | None:
        c = self.config
        s = self.state
        p = self._progress
        if self.route is None:
            # Without the route, a reached waypoint is the only progress that can be seen.
            last = max([p.best_s, *self._reached.values()])
            if now_s - last >= c.no_progress_timeout_s:
                return (f"no waypoint reached for {c.no_progress_timeout_s:g} s "
                        f"({self._mission_current_text()})")
            return None
        goals = self.goals
        if goals is not None and goals.holding(now_s):
            return None  # waiting out a goal's hold is not a stall
        since_s = now_s - max(p.best_s, goals.released_s if goals is not None else p.best_s)
        if s.position_time_s is None or now_s - s.position_time_s >= c.stall_timeout_s:
            if since_s >= c.stall_timeout_s:
                return f"no position from the vehicle for {c.stall_timeout_s:g} s"
            return None
        speed = s.speed_m_s or 0.0
        left = f"{p.left_m:.1f} m left" if p.left_m is not None else "distance left unknown"
        if since_s >= c.stall_timeout_s and speed < c.stall_speed_m_s:
            return (f"no progress for {c.stall_timeout_s:g} s: {left}, speed {speed:.1f} m/s "
                    f"(below {c.stall_speed_m_s:g} m/s; stuck?)")
        if since_s >= c.no_progress_timeout_s:
            return (f"no progress for {c.no_progress_timeout_s:g} s although moving at "
                    f"{speed:.1f} m/s: {left}")
        return None

    def _watchdog_deadlines(self) -> list[float]:
        c = self.config
        p = self._progress
        base_s = p.best_s
        if self.goals is not None:
            base_s = max(base_s, self.goals.released_s)
            hold_until_s = self.goals.hold_deadline_s
            if hold_until_s is not None:
                base_s = max(base_s, hold_until_s)
        out = [base_s + c.stall_timeout_s, base_s + c.no_progress_timeout_s]
        if self.goals is not None and self.goals.hold_deadline_s is not None:
            out.append(self.goals.hold_deadline_s)  # the end may be the hold's end
        for since_s in (p.at_goal_since_s, p.stopped_at_goal_since_s):
            if since_s is not None:
                out.append(since_s + c.retry_interval_s)
        return [t for t in out if t > self._now_s]

    # -- what the vehicle reported, in words ---------------------------------------------------

    def _here_xy(self) -> tuple[float, float] | None:
        s = self.state
        if self.route is None or s.lat_deg is None or s.lon_deg is None:
            return None
        return self.route.to_local(s.lat_deg, s.lon_deg)

    def _distance_to_goal_m(self) -> float | None:
        here = self._here_xy()
        if here is None or self.route is None:
            return None
        s = self.state
        if self._auto_s is None or s.position_time_s is None or s.position_time_s < self._auto_s:
            return None  # only positions of this run's driving
        return self.route.distance_to_goal_m(here)

    def _at_goal(self) -> bool:
        away = self._distance_to_goal_m()
        return away is not None and away <= self.config.acceptance_radius_m

    def _distance_from_start_m(self) -> float | None:
        here = self._here_xy()
        if here is None or self.route is None:
            return None
        return math.dist(here, self.route.start_xy)

    def _shows_first_item(self) -> bool:
        s = self.state
        seq = s.mission_current_seq
        state = s.mission_state or _STATE_UNKNOWN
        # ArduPilot reports the current *navigation* item: set to 1 ahead of a speed change,
        # it reports the first waypoint.
        return (seq is not None and self.first_item_seq <= seq <= self.first_waypoint_seq
                and state not in (_STATE_COMPLETE, _STATE_NO_MISSION))

    def _reported_total(self) -> int | None:
        total = self.state.mission_total
        # 0 where the vehicle does not report it; 65535 is "no mission" (uint16 −1).
        return total if total and total != 0xFFFF else None

    def _mission_current_text(self) -> str:
        s = self.state
        if s.mission_current_seq is None:
            return "no MISSION_CURRENT from the vehicle"
        state = _STATE_NAMES.get(s.mission_state or 0, str(s.mission_state))
        return f"it reports item {s.mission_current_seq}, mission {state}"

    def _new_error_text(self) -> str | None:
        texts = self.state.texts
        found = None
        for text in texts[self._texts_seen:]:
            if text.is_fault and found is None:
                found = text.text
        self._texts_seen = len(texts)
        return found

    def _last_refusal_text(self) -> str | None:
        """The latest arming refusal the vehicle stated in this run, before the arming phase
        included (a periodic "PreArm: ..." report)."""
        for text in reversed(self.state.texts):
            if refusal_from_text(text.text) is not None:
                return text.text
        return None

    def _last_text(self, prefix: str) -> str | None:
        for text in reversed(self.state.texts):
            if text.text.startswith(prefix):
                return text.text
        return None

    def _fence_text_while_driving(self) -> str | None:
        """The vehicle's word of a fence breach since the mission started, if any."""
        for text in self.state.texts[self._driving_texts_from:]:
            if "fence" in text.text.lower() and text.is_fault:
                return text.text
        return None

    def _ready(self) -> bool:
        s = self.state
        return (
            s.last_heartbeat_s is not None
            and s.custom_mode is not None
            and s.custom_mode != RoverMode.INITIALISING
            and s.home_lat_deg is not None
            and s.prearm_healthy is not False
            and (self.route is None or s.lat_deg is not None)
        )

    def _not_ready_reason(self) -> str:
        s = self.state
        if s.last_heartbeat_s is None:
            return "no heartbeat from the vehicle"
        if s.custom_mode == RoverMode.INITIALISING:
            return "the vehicle is still initialising"
        fix = ""
        if s.gps_fix_type is not None and s.gps_fix_type < 3:
            fix = f"; its GPS has no 3D fix (fix type {s.gps_fix_type}, " \
                  f"{s.satellites_visible or 0} satellites)"
        if s.home_lat_deg is None:
            return (f"the vehicle has no home position after {self.config.ready_timeout_s:g} s "
                    f"(no GPS fix or EKF position yet{fix})")
        if self.route is not None and s.lat_deg is None:
            return (f"no position from the vehicle after {self.config.ready_timeout_s:g} s"
                    f"{fix}")
        return "the vehicle's pre-arm checks do not pass"
