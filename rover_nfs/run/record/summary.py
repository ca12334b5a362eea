"""What ``summary.json`` says about a run: how it ended, where it went, what it drove.

Pure functions of what the run and the record hold; :class:`~rover_nfs.run.record.RunRecord`
writes their result.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from importlib import metadata
from typing import TYPE_CHECKING, Any

from rover_nfs.errors import ErrorKind
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link.report import UploadReport

if TYPE_CHECKING:  # the driver imports the record's TrackPoint
    from rover_nfs.run.driver import RunResult

__all__ = ["ending", "goal_entries", "place", "through_entry", "tour_entry", "upload_entry",
           "utc_iso", "versions"]


def utc_iso(unix_time_s: float) -> str:
    """ISO 8601 in UTC with a ``Z``, to the millisecond: ``2026-12-22T07:45:03.125Z``."""
    stamp = datetime.fromtimestamp(unix_time_s, UTC)
    return stamp.strftime("%Y-%m-%dT%H:%M:%S.") + f"{stamp.microsecond // 1000:03d}Z"


def place(frame: LocalFrame | None, xy: Sequence[float] | None) -> dict[str, float] | None:
    """A point of the map in both forms: local metres and, with a frame, WGS84 degrees."""
    if xy is None:
        return None
    entry = {"x_m": float(xy[0]) + 0.0, "y_m": float(xy[1]) + 0.0}  # no "-0.0"
    if frame is not None:
        lat, lon = frame.to_latlon(float(xy[0]), float(xy[1]))
        entry |= {"lat_deg": round(float(lat), 8), "lon_deg": round(float(lon), 8)}
    return entry


def versions() -> dict[str, str | None]:
    """The versions of rover-nfs and pymavlink that made the record."""
    from rover_nfs import __version__

    try:
        pymavlink = metadata.version("pymavlink")
    except metadata.PackageNotFoundError:
        pymavlink = None
    return {"rover_nfs": __version__, "pymavlink": pymavlink}


def upload_entry(report: UploadReport) -> dict[str, Any]:
    return {"type": report.mission_type.name.lower(), "items": report.item_count,
            "transfer": report.transfer, "verified": report.verified,
            "acknowledged": report.acknowledged, "content_hash": report.content_hash,
            "elapsed_s": report.elapsed_s, "summary": report.summary}


def _error_kind(error: BaseException) -> ErrorKind | None:
    if isinstance(error, KeyboardInterrupt):
        return ErrorKind.INTERRUPTED
    kind = getattr(error, "kind", None)
    return kind if isinstance(kind, ErrorKind) else None


def ending(result: RunResult | None, error: BaseException | None,
           exit_code: int | None) -> dict[str, Any]:
    """How the run ended: ``outcome`` (``complete``, ``stopped``, ``failed``), ``kind``,
    ``reason``, ``exit_code`` (when known), and ``partial``: the run did not complete, or the
    record was finished from an exception (``error`` holds its text)."""
    if error is not None:
        kind = _error_kind(error)
        name = type(error).__name__
        text = str(error) or ("interrupted (Ctrl-C)" if kind is ErrorKind.INTERRUPTED else name)
        return {
            "outcome": "stopped" if kind is ErrorKind.INTERRUPTED else "failed",
            "kind": None if kind is None else kind.value,
            "reason": text if result is None else result.reason or text,
            "exit_code": exit_code,
            "partial": True,
            "error": f"{name}: {error}" if str(error) else name,
        }
    if result is None:
        return {"outcome": None, "kind": None,
                "reason": "the record was finished without the run's result",
                "exit_code": exit_code, "partial": True, "error": None}
    return {
        "outcome": result.outcome,
        "kind": None if result.kind is None else result.kind.value,
        "reason": result.reason,
        "exit_code": exit_code,
        "partial": result.outcome != "complete",
        "error": None,
    }


def goal_entries(run: Any, result: RunResult | None,
                 to_unix_s: Callable[[float], float | None]) -> list[dict[str, Any]]:
    """One entry per goal of the run's tour, in visiting order, then those skipped: its
    ``number`` (as the user knows it), ``visit`` (1 for the first visited), the point
    (``goal``), its ``hold_s``, whether it was ``reached`` and, if so, when (``reached_utc``;
    ``reached_s`` into the drive), how it was seen, and where the rover was (``position``,
    ``distance_m`` from the goal). ``to_unix_s`` turns a time of the link's clock into Unix
    seconds (``None``: not known). Without a tour (nothing planned): the map's goal."""
    frame: LocalFrame = run.frame
    tour = getattr(run, "tour", None)
    if getattr(run, "through", None) is not None:
        return _through_goal_entries(run, result, to_unix_s)
    if tour is None:
        goal = run.map.goal
        return [{"number": 1, "visit": None, "goal": place(frame, goal), "hold_s": 0,
                 "reached": False, "reached_utc": None, "reached_s": None, "how": None,
                 "position": None, "distance_m": None}] if goal is not None else []
    events, since_s = _reached_events(run, result)
    reached = {event.number: event for event in events}
    # Complete without driving: every goal was within reach of where the rover stood.
    there = result is not None and result.outcome == "complete" and result.driving_s == 0.0
    hold_s = getattr(run, "hold_s", 0)
    entries: list[dict[str, Any]] = []
    for visit, index in enumerate(tour.order, start=1):
        entry: dict[str, Any] = {
            "number": run.goal_number(visit), "visit": visit,
            "goal": place(frame, tour.goals[index]), "hold_s": hold_s, "reached": there,
            "reached_utc": None, "reached_s": 0.0 if there else None,
            "how": result.reason if there and result is not None else None,
            "position": None, "distance_m": None}
        event = reached.get(visit)
        if event is not None:
            entry |= _reached_fields(event, since_s, frame, to_unix_s)
        entries.append(entry)
    numbers = getattr(run, "goal_numbers", None)
    for skip in tour.skipped:
        number = numbers[skip.goal_index] if numbers else skip.goal_index + 1
        entries.append({"number": number, "visit": None, "goal": place(frame, skip.point),
                        "hold_s": hold_s, "reached": False, "reached_utc": None,
                        "reached_s": None, "how": None, "position": None, "distance_m": None,
                        "skipped": skip.reason})
    return entries


def _reached_events(run: Any, result: RunResult | None) -> tuple[list[Any], float | None]:
    """The goals reached and when driving began: the result's, or without one (the run
    ended by an exception) what its sequencer had seen."""
    sequencer = getattr(run, "sequencer", None)
    if result is not None:
        return result.goals, result.driving_since_s
    if sequencer is not None:
        return sequencer.goals_reached, sequencer.driving_since_s
    return [], None


def _reached_fields(event: Any, since_s: float | None, frame: LocalFrame,
                    to_unix_s: Callable[[float], float | None]) -> dict[str, Any]:
    unix_s = to_unix_s(event.time_s)
    return {"reached": True, "reached_utc": None if unix_s is None else utc_iso(unix_s),
            "reached_s": None if since_s is None else max(event.time_s - since_s, 0.0),
            "how": event.how, "position": place(frame, event.position_xy),
            "distance_m": event.distance_m}


def _through_goal_entries(run: Any, result: RunResult | None,
                          to_unix_s: Callable[[float], float | None]) -> list[dict[str, Any]]:
    """The goals of a ``--through`` run: the mission's items that drive to a position, by
    their number among them, with their item (``seq``, in the mission uploaded) and hold;
    a goal visited again (a loop) counts as reached at its first visit."""
    frame: LocalFrame = run.frame
    route = run.mission_route
    events, since_s = _reached_events(run, result)
    reached = {event.number: event for event in events}
    entries = []
    for k in range(route.goal_count):
        hold_s = route.goal_holds_s[k]
        entry: dict[str, Any] = {
            "number": k + 1, "visit": k + 1, "seq": route.goal_seqs[k],
            # JSON has no infinity: a hold for ever (NAV_LOITER_UNLIM) is said in words.
            "goal": place(frame, route.goal_xy_of(k)),
            "hold_s": hold_s if math.isfinite(hold_s) else "until stopped",
            "reached": False, "reached_utc": None, "reached_s": None, "how": None,
            "position": None, "distance_m": None}
        event = reached.get(k + 1)
        if event is not None:
            entry |= _reached_fields(event, since_s, frame, to_unix_s)
        entries.append(entry)
    return entries


def through_entry(run: Any) -> dict[str, Any] | None:
    """What a ``--through`` run ran (``None``: a run planned to goals): the mission's items,
    those inserted, where, and the warnings of the routing."""
    through = getattr(run, "through", None)
    if through is None:
        return None
    route = run.mission_route
    return {
        "items": len(through.new_seq), "items_uploaded": len(through.mission),
        "inserted": sum(len(i.points) for i in through.insertions),
        "added_m": through.added_m, "new_seq": list(through.new_seq),
        "summary": through.summary_lines(), "warnings": list(through.warnings),
        "loops": None if route is None else route.loops,
        "ends_by_itself": None if route is None else not route.for_ever,
        "files": ["through-source.waypoints", "mission.waypoints", "through-summary.txt"],
    }


def tour_entry(run: Any) -> dict[str, Any] | None:
    """What a run through goals was asked to do, for ``run --resume``: the goals as given (in
    metres, with their numbers), the visiting order (by number), the way back and where it
    ends, the hold, a speed per goal and whether unreachable goals are skipped (``None``:
    nothing planned)."""
    tour = getattr(run, "tour", None)
    if tour is None:
        return None
    numbers = getattr(run, "goal_numbers", None) or tuple(range(1, len(tour.goals) + 1))
    speeds = getattr(run, "leg_speeds_m_s", None)
    return {
        "goals": [{"number": numbers[i], "x_m": float(xy[0]), "y_m": float(xy[1]),
                   "speed_m_s": None if speeds is None else speeds[i]}
                  for i, xy in enumerate(tour.goals)],
        "visit_order": [numbers[i] for i in tour.order],
        "skipped": [numbers[s.goal_index] for s in tour.skipped],
        "returns": tour.returns,
        # Where the way back ends: the start (of the first run, for one that resumes it).
        "return_to": None if not tour.returns else [float(v) + 0.0 for v in tour.legs[-1].goal],
        "hold_s": getattr(run, "hold_s", 0),
        "skip_unreachable": bool(getattr(run, "skip_unreachable", False)),
    }
