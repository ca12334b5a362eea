"""A run over a vehicle link: the :class:`~rover_nfs.run.sequencer.RunSequencer` in the link's
one loop (:func:`~rover_nfs.link.loop.drive`), and how the run ended (:class:`RunResult`).

Around the loop it records the driven track from ``GLOBAL_POSITION_INT`` and reports to the
caller. Every interrupt the loop catches (Ctrl-C, SIGTERM, SIGHUP, a closed output: see
:mod:`rover_nfs.interrupts`) or ``stop_requested()`` turns into the sequencer's stop, so the
vehicle is told to HOLD and the run waits for it to show HOLD; a second Ctrl-C while stopping
gives up at once. A link that closes under the run (the other end of a TCP connection gone)
ends it too, with a result that says HOLD could not be sent, so that the caller still writes
the record and exits with the link's code.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from rover_nfs.errors import ErrorKind, LinkError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.interrupts import StopCause, cause_of
from rover_nfs.link import VehicleLink
from rover_nfs.link.loop import drive
from rover_nfs.run.goals import GoalReached
from rover_nfs.run.record.track import TrackPoint
from rover_nfs.run.sequencer import (
    Event,
    MissionComplete,
    RunFailed,
    RunSequencer,
    Stopped,
)

__all__ = ["RunResult", "run_sequencer"]

Message = Any


@dataclass
class RunResult:
    """How a run ended: ``outcome`` is ``"complete"``, ``"stopped"`` or ``"failed"``.

    ``kind`` is what kind of failure ended a run that did not complete (``None`` when it
    completed); ``driving_s`` the seconds from AUTO confirmed to the end, whatever the end
    (``None``: the run ended before AUTO); ``reason`` says why it stopped or failed (or why
    nothing was driven); ``how`` which of the vehicle's signals showed a complete mission;
    ``reached`` the items the vehicle reported reached (some may have been lost on the radio);
    ``track`` the driven positions; ``goals`` the goals reached, in visiting order, of
    ``goal_count``.
    """

    outcome: str
    kind: ErrorKind | None
    reason: str | None
    driving_s: float | None
    track: list[TrackPoint] = field(default_factory=list, repr=False)
    reached: list[int] = field(default_factory=list)
    holding: bool = False
    how: str | None = None
    #: What asked the run to stop (Ctrl-C, SIGTERM, SIGHUP, a closed output), if anything did.
    stop_cause: StopCause | None = None
    goals: list[GoalReached] = field(default_factory=list)
    goal_count: int = 1
    #: When the run began driving (AUTO confirmed), on the link's clock (``None``: never).
    driving_since_s: float | None = None

    def __repr__(self) -> str:
        parts = [f"outcome={self.outcome!r}"]
        if self.kind is not None:
            parts.append(f"kind={self.kind.name}")
        if self.reason:
            parts.append(f"reason={self.reason!r}")
        if self.how:
            parts.append(f"how={self.how!r}")
        if self.driving_s is not None:
            parts.append(f"driving_s={self.driving_s:.1f}")
        parts += [f"reached={self.reached}", f"track=<{len(self.track)} points>"]
        if self.goal_count > 1:
            parts.append(f"goals={len(self.goals)}/{self.goal_count}")
        if self.holding:
            parts.append("holding=True")
        if self.stop_cause is not None:
            parts.append(f"stop_cause={self.stop_cause.name}")
        return f"RunResult({', '.join(parts)})"

    def __str__(self) -> str:
        if self.outcome == "complete":
            took = f" in {self.driving_s:.1f} s" if self.driving_s else ""
            goals = f"{self.goal_count} goals" if self.goal_count > 1 else "goal"
            return f"complete: {goals} reached{took} ({self.how or self.reason})"
        kind = f" ({self.kind.value})" if self.kind is not None else ""
        return f"{self.outcome}{kind}: {self.reason}"


def run_sequencer(
    link: VehicleLink,
    sequencer: RunSequencer,
    *,
    frame: LocalFrame,
    on_event: Callable[[Event], None] | None = None,
    on_tick: Callable[[RunSequencer], None] | None = None,
    stop_requested: Callable[[], bool] | None = None,
) -> RunResult:
    """Run ``sequencer`` to its end over ``link`` (the link's one loop and clock); returns how
    it ended."""
    track: list[TrackPoint] = []
    ended: list[Event] = []  # the events that end a run
    started_s = link.clock()

    def record(message: Message, now_s: float) -> None:
        if (message.get_type() == "GLOBAL_POSITION_INT"
                and sequencer.telemetry.is_from_vehicle(message)
                and not (message.lat == 0 and message.lon == 0)):
            lat, lon = message.lat / 1e7, message.lon / 1e7
            x, y = frame.to_local(lat, lon)
            track.append(TrackPoint(now_s - started_s, lat, lon, float(x), float(y),
                                    sequencer.state.speed_m_s))

    def event(happened: Event) -> None:
        if isinstance(happened, (MissionComplete, Stopped, RunFailed)):
            ended.append(happened)
        if on_event is not None:
            on_event(happened)

    def tick(now_s: float) -> None:
        if on_tick is not None:
            on_tick(sequencer)
        if stop_requested is not None and not sequencer.finished and stop_requested():
            sequencer.stop("stopped by the caller", now_s)

    def cancel(interrupt: KeyboardInterrupt, now_s: float) -> None:
        sequencer.stop(cause_of(interrupt).value, now_s, kind=ErrorKind.INTERRUPTED)

    sequencer.start(started_s)
    try:
        interrupt = drive(link.connection, sequencer, clock=link.clock, heartbeat=link.heartbeat,
                          on_event=event, on_message=record, on_tick=tick, on_cancel=cancel)
    except LinkError as error:
        # The link itself is gone (not merely silent: that the sequencer handles): nothing
        # more can be sent, HOLD included.
        reason = (f"{error}; HOLD could not be sent: the rover is left to its own failsafe "
                  f"(the run was {sequencer.phase.value})")
        ended_s = link.clock()
        event(RunFailed(reason, ErrorKind.LINK, ended_s))
        return RunResult("failed", ErrorKind.LINK, reason, _driving_s(sequencer, ended_s), track,
                         list(sequencer.state.reached_seqs), **_goals_of(sequencer))
    stop_cause = cause_of(interrupt) if interrupt is not None else None
    reached = list(sequencer.state.reached_seqs)
    goals = _goals_of(sequencer)
    last = ended[-1] if ended else sequencer.failure
    if isinstance(last, MissionComplete):
        return RunResult("complete", None, None, last.driving_s, track, reached, how=last.how,
                         stop_cause=stop_cause, **goals)
    driving_s = _driving_s(sequencer, None if last is None else last.time_s)
    if isinstance(last, Stopped):
        return RunResult("stopped", ErrorKind.INTERRUPTED, last.reason, driving_s, track,
                         reached, holding=True, stop_cause=stop_cause, **goals)
    assert isinstance(last, RunFailed)  # a finished sequencer ended one of three ways
    return RunResult("failed", last.kind, last.reason, driving_s, track, reached,
                     holding=last.holding, stop_cause=stop_cause, **goals)


def _goals_of(sequencer: RunSequencer) -> dict[str, Any]:
    """The goals part of a :class:`RunResult`."""
    return {"goals": sequencer.goals_reached, "goal_count": sequencer.goal_count,
            "driving_since_s": sequencer.driving_since_s}


def _driving_s(sequencer: RunSequencer, end_s: float | None) -> float | None:
    """Seconds from AUTO confirmed to ``end_s``: a run that was stopped or failed after AUTO
    drove too (``None``: it never reached AUTO)."""
    since_s = sequencer.driving_since_s
    if since_s is None or end_s is None:
        return None
    return max(end_s - since_s, 0.0)
