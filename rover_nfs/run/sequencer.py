"""A mission run as a sans-I/O state machine: ready, armed, AUTO, driving, done or stopped.

Fed with the vehicle's messages and the time (``receive(message, now_s)``,
``handle_timer(now_s)``), it returns the commands to send (``messages_to_send()``), what
happened (``events()``) and when it next needs attention (``next_deadline_s()``). It reads no
clock and does no I/O, so tests drive it through refusals, silence and lost links in
microseconds.

Phases, in order:

``WAITING_READY``
    ArduPilot accepts arming before its EKF has a position and then refuses AUTO, so the run
    first waits for the vehicle to be ready: past its initialising mode, home known
    (``HOME_POSITION``, requested every second) and, where the vehicle reports it, the
    pre-arm health bit of ``SYS_STATUS`` set.
``ARMING``
    Arm, until the heartbeat shows the armed flag (retrying; a refusal's ``PreArm:`` text is
    the reason given if it never arms).
``SWITCHING_TO_AUTO``
    Ask for AUTO until the heartbeat's custom mode *is* AUTO (an ACCEPTED acknowledgement is not
    enough: the heartbeat is what the vehicle does). "Flight mode change failed" is retried
    until ``ready_timeout_s``, since the EKF may still be converging.
``DRIVING``
    Until the last waypoint is reached (``MISSION_ITEM_REACHED``). The vehicle leaving AUTO or
    disarming on its own, or a status text of severity ERROR or worse, ends the run as a
    vehicle fault (on an error text the run asks for HOLD first); a fence breach has its own
    exit code, and the vehicle's own FENCE_ACTION is left to act; no heartbeat for
    ``link_timeout_s`` is a lost link: HOLD is sent in case the link recovers, and the run
    fails.
``STOPPING``
    After :meth:`RunSequencer.stop` (Ctrl-C, a script's stop): HOLD, until the heartbeat shows
    it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.run.commands import (
    RoverMode,
    arm_command,
    mode_name,
    request_message_command,
    set_message_interval_command,
    set_mode_command,
)
from rover_nfs.run.telemetry import TelemetryTracker, VehicleState

__all__ = [
    "Armed",
    "Event",
    "MissionComplete",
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

EXIT_LINK = 5
EXIT_REJECTED = 6
EXIT_VEHICLE_FAULT = 8
EXIT_FENCE_BREACH = 9
EXIT_INTERRUPTED = 130


class Phase(enum.Enum):
    IDLE = "idle"
    WAITING_READY = "waiting for the vehicle to be ready"
    ARMING = "arming"
    SWITCHING_TO_AUTO = "switching to AUTO"
    DRIVING = "driving"
    STOPPING = "stopping (HOLD)"
    COMPLETE = "complete"
    STOPPED = "stopped"
    FAILED = "failed"


@dataclass(frozen=True)
class RunConfig:
    """Timing of a run (seconds of the caller's clock)."""

    #: How long the vehicle may take to become ready and accept AUTO (ArduPilot's EKF uses GPS
    #: 30-40 s after boot).
    ready_timeout_s: float = 90.0
    #: How often a command is repeated while its effect is not seen in the heartbeat.
    retry_interval_s: float = 1.0
    #: Attempts at arming before giving up.
    arm_attempts: int = 5
    #: No heartbeat for this long is a lost link.
    link_timeout_s: float = 5.0
    #: How long a stop may take to show HOLD in the heartbeat.
    stop_timeout_s: float = 10.0
    #: Stream rate asked of the vehicle for its position.
    position_rate_hz: float = 5.0

    def __post_init__(self) -> None:
        for name in ("ready_timeout_s", "retry_interval_s", "link_timeout_s", "stop_timeout_s",
                     "position_rate_hz"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.arm_attempts < 1:
            raise ValueError(f"arm_attempts must be >= 1, got {self.arm_attempts!r}")


@dataclass(frozen=True)
class VehicleReady:
    time_s: float


@dataclass(frozen=True)
class Armed:
    time_s: float


@dataclass(frozen=True)
class ModeConfirmed:
    mode: int
    time_s: float


@dataclass(frozen=True)
class WaypointReached:
    seq: int
    time_s: float


@dataclass(frozen=True)
class MissionComplete:
    time_s: float
    driving_s: float


@dataclass(frozen=True)
class Stopped:
    """The vehicle is in HOLD after :meth:`RunSequencer.stop`."""

    reason: str
    time_s: float


@dataclass(frozen=True)
class RunFailed:
    """The run ended without completing; ``exit_code`` is the CLI's code for it."""

    reason: str
    exit_code: int
    time_s: float
    #: Whether the heartbeat showed HOLD after the failure (the vehicle is stopped).
    holding: bool = False


Event = VehicleReady | Armed | ModeConfirmed | WaypointReached | MissionComplete | Stopped | \
    RunFailed


@dataclass
class _Pending:
    next_send_s: float = 0.0
    attempts: int = 0
    deadline_s: float = 0.0


class RunSequencer:
    """Runs an uploaded mission whose last waypoint has sequence number ``last_seq``."""

    def __init__(
        self,
        *,
        target_system: int,
        target_component: int = 1,
        last_seq: int,
        config: RunConfig | None = None,
    ) -> None:
        self.config = config or RunConfig()
        self.target = (target_system, target_component)
        self.telemetry = TelemetryTracker(target_system, target_component)
        self.last_seq = last_seq
        self.phase = Phase.IDLE
        self._out: list[Message] = []
        self._events: list[Event] = []
        self._pending = _Pending()
        self._driving_since_s: float | None = None
        self._started_s = 0.0
        self._stop_reason: str | None = None
        self._stop_exit: int = EXIT_INTERRUPTED
        self._texts_seen = 0
        self._driving_texts_from = 0
        self._left_auto_s: float | None = None
        self._now_s = 0.0
        self._seen_reached: set[int] = set()
        self.failure: RunFailed | None = None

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

    def start(self, now_s: float) -> None:
        """Begin: ask for position streams and home, and wait for the vehicle to be ready."""
        if self.phase is not Phase.IDLE:
            raise RuntimeError(f"run already started ({self.phase.value})")
        self._started_s = now_s
        self._now_s = now_s
        self._out += [
            set_message_interval_command(
                self.target, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                self.config.position_rate_hz,
            ),
            set_message_interval_command(self.target, mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT,
                                         1.0),
        ]
        self._enter(Phase.WAITING_READY, now_s, deadline_s=now_s + self.config.ready_timeout_s)
        self._act(now_s)

    def stop(self, reason: str, now_s: float, *, exit_code: int = EXIT_INTERRUPTED) -> None:
        """Stop the vehicle: HOLD until the heartbeat shows it (Ctrl-C, a script's stop)."""
        if self.finished or self.phase is Phase.STOPPING:
            return
        self._stop_reason = reason
        self._stop_exit = exit_code
        self._enter(Phase.STOPPING, now_s, deadline_s=now_s + self.config.stop_timeout_s)
        self._act(now_s)

    def receive(self, message: Message, now_s: float) -> None:
        if self.finished or not self.telemetry.receive(message, now_s):
            return
        kind = message.get_type()
        if kind == "MISSION_ITEM_REACHED" and message.seq not in self._seen_reached:
            self._seen_reached.add(int(message.seq))
            self._events.append(WaypointReached(int(message.seq), now_s))
        self._act(now_s)

    def handle_timer(self, now_s: float) -> None:
        if not self.finished:
            self._act(now_s)

    def next_deadline_s(self) -> float | None:
        if self.finished or self.phase is Phase.IDLE:
            return None
        candidates = [self._pending.next_send_s, self._pending.deadline_s]
        last = self.state.last_heartbeat_s
        reference = last if last is not None else self._started_s
        link_deadline_s = reference + self.config.link_timeout_s
        if link_deadline_s > self._now_s:  # once passed, it needs no more wake-ups
            candidates.append(link_deadline_s)
        return min(candidates)

    def messages_to_send(self) -> list[Message]:
        out, self._out = self._out, []
        return out

    def events(self) -> list[Event]:
        out, self._events = self._events, []
        return out

    # -- the machine --------------------------------------------------------------------------

    def _enter(self, phase: Phase, now_s: float, *, deadline_s: float) -> None:
        self.phase = phase
        self._pending = _Pending(next_send_s=now_s, attempts=0, deadline_s=deadline_s)

    def _fail(self, reason: str, exit_code: int, now_s: float) -> None:
        holding = self.state.custom_mode == RoverMode.HOLD
        self.failure = RunFailed(reason, exit_code, now_s, holding=holding)
        self.phase = Phase.FAILED
        self._events.append(self.failure)

    def _new_error_text(self) -> str | None:
        texts = self.state.texts
        found = None
        for text in texts[self._texts_seen:]:
            if text.is_error and found is None:
                found = text.text
        self._texts_seen = len(texts)
        return found

    def _last_text(self, prefix: str) -> str | None:
        for text in reversed(self.state.texts):
            if text.text.startswith(prefix):
                return text.text
        return None

    def _due(self, now_s: float) -> bool:
        """True (and schedules the next repeat) when the current command should be sent."""
        if now_s + 1e-9 < self._pending.next_send_s:
            return False
        self._pending.next_send_s = now_s + self.config.retry_interval_s
        self._pending.attempts += 1
        return True

    def _link_ok(self, now_s: float) -> bool:
        last = self.state.last_heartbeat_s
        reference = last if last is not None else self._started_s
        return now_s - reference < self.config.link_timeout_s

    def _ready(self) -> bool:
        s = self.state
        return (
            s.last_heartbeat_s is not None
            and s.custom_mode is not None
            and s.custom_mode != RoverMode.INITIALISING
            and s.home_lat_deg is not None
            and s.prearm_healthy is not False
        )

    def _act(self, now_s: float) -> None:
        self._now_s = max(self._now_s, now_s)
        s = self.state
        phase = self.phase
        if phase is Phase.STOPPING:
            self._act_stopping(now_s)
            return
        if not self._link_ok(now_s):
            if phase is Phase.DRIVING:
                self.stop("link lost", now_s, exit_code=EXIT_LINK)
            else:
                self._fail(
                    f"no heartbeat from the vehicle for {self.config.link_timeout_s:g} s "
                    f"while {phase.value}", EXIT_LINK, now_s)
            return
        error_text = self._new_error_text()
        if phase is Phase.WAITING_READY:
            if self._ready():
                self._events.append(VehicleReady(now_s))
                self._enter(Phase.ARMING, now_s,
                            deadline_s=self._started_s + self.config.ready_timeout_s)
                self._act(now_s)
                return
            if now_s >= self._pending.deadline_s:
                self._fail(self._not_ready_reason(), EXIT_VEHICLE_FAULT, now_s)
                return
            if self._due(now_s):
                self._out.append(
                    request_message_command(self.target, mavlink2.MAVLINK_MSG_ID_HOME_POSITION))
        elif phase is Phase.ARMING:
            if s.armed:
                self._events.append(Armed(now_s))
                self._enter(Phase.SWITCHING_TO_AUTO, now_s,
                            deadline_s=max(self._pending.deadline_s,
                                           now_s + 10 * self.config.retry_interval_s))
                self._act(now_s)
                return
            if self._pending.attempts >= self.config.arm_attempts and self._due(now_s):
                reason = self._last_text("PreArm") or "no reason given"
                self._fail(f"the vehicle did not arm ({reason})", EXIT_REJECTED, now_s)
                return
            if self._due(now_s):
                self._out.append(arm_command(self.target, arm=True))
        elif phase is Phase.SWITCHING_TO_AUTO:
            if s.custom_mode == RoverMode.AUTO:
                self._events.append(ModeConfirmed(RoverMode.AUTO, now_s))
                self._driving_since_s = now_s
                self._driving_texts_from = len(s.texts)
                self._enter(Phase.DRIVING, now_s, deadline_s=float("inf"))
                self._pending.next_send_s = float("inf")
                return
            if not s.armed and self._pending.attempts > 0:
                self._fail("the vehicle disarmed before AUTO", EXIT_VEHICLE_FAULT, now_s)
                return
            if now_s >= self._pending.deadline_s:
                reason = self._last_text("Flight mode change failed") or self._last_text(
                    "No Mission") or f"still in {mode_name(s.custom_mode or 0)}"
                # Armed but not driving: don't leave it armed in a manual mode.
                self._out.append(arm_command(self.target, arm=False))
                self._fail(f"the vehicle did not switch to AUTO ({reason}); disarmed",
                           EXIT_REJECTED, now_s)
                return
            if self._due(now_s):
                self._out.append(set_mode_command(self.target, RoverMode.AUTO))
        elif phase is Phase.DRIVING:
            if self.last_seq in self._seen_reached:
                self.phase = Phase.COMPLETE
                started = self._driving_since_s if self._driving_since_s is not None else now_s
                self._events.append(MissionComplete(now_s, now_s - started))
                return
            breach = self._fence_text_while_driving()
            if breach is not None:
                # The vehicle's own fence action (FENCE_ACTION) is under way: don't override it.
                now_in = "" if s.custom_mode == RoverMode.AUTO else (
                    f"; the vehicle is now in {mode_name(s.custom_mode or 0)}")
                self._fail(f"fence breach: {breach}{now_in}", EXIT_FENCE_BREACH, now_s)
                return
            if error_text is not None:
                self.stop(f"the vehicle reported an error: {error_text}", now_s,
                          exit_code=EXIT_VEHICLE_FAULT)
                return
            if not s.armed:
                self._fail("the vehicle disarmed during the mission", EXIT_VEHICLE_FAULT, now_s)
                return
            if s.custom_mode != RoverMode.AUTO:
                # The heartbeat may show the fence action before the breach's status text
                # arrives: give the text one retry interval to say why.
                if self._left_auto_s is None:
                    self._left_auto_s = now_s
                    self._pending.next_send_s = now_s + self.config.retry_interval_s
                elif now_s >= self._left_auto_s + self.config.retry_interval_s - 1e-9:
                    self._fail(
                        f"the vehicle left AUTO by itself: now {mode_name(s.custom_mode or 0)}",
                        EXIT_VEHICLE_FAULT, now_s)
                return

    def _fence_text_while_driving(self) -> str | None:
        """The vehicle's word of a fence breach since the mission started, if any."""
        for text in self.state.texts[self._driving_texts_from:]:
            if "fence" in text.text.lower() and text.is_error:
                return text.text
        return None

    def _act_stopping(self, now_s: float) -> None:
        s = self.state
        reason = self._stop_reason or "stopped"
        if s.custom_mode == RoverMode.HOLD and self._link_ok(now_s):
            if self._stop_exit == EXIT_INTERRUPTED:
                self.phase = Phase.STOPPED
                self._events.append(Stopped(reason, now_s))
            else:
                self._fail(f"{reason}; the vehicle is in HOLD", self._stop_exit, now_s)
            return
        if now_s >= self._pending.deadline_s:
            if self._stop_exit == EXIT_INTERRUPTED:
                self._fail(f"{reason}; HOLD was not confirmed by the vehicle within "
                           f"{self.config.stop_timeout_s:g} s", EXIT_LINK, now_s)
            else:
                self._fail(f"{reason}; HOLD could not be confirmed", self._stop_exit, now_s)
            return
        if self._due(now_s):
            self._out.append(set_mode_command(self.target, RoverMode.HOLD))

    def _not_ready_reason(self) -> str:
        s = self.state
        if s.last_heartbeat_s is None:
            return "no heartbeat from the vehicle"
        if s.custom_mode == RoverMode.INITIALISING:
            return "the vehicle is still initialising"
        if s.home_lat_deg is None:
            return (f"the vehicle has no home position after {self.config.ready_timeout_s:g} s "
                    "(no GPS fix or EKF position yet)")
        return "the vehicle's pre-arm checks do not pass"
