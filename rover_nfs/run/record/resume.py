"""What is left of a run through several goals, read from its record (``run --resume RECORD``).

:func:`read_remaining` reads a run record's ``summary.json``: the goals it was to visit (its
``tour``), which of them were reached (``goals``), and the SHA-256 of its map. What is left are
the goals not reached, in the order the run was to visit them, then those it skipped as
unreachable, each with its number as that run gave it, and the run's hold, way back (to that
run's start) and speeds. A folder that is no run record, a record without a tour (an older one),
and a record whose goals were all reached are refused (:class:`~rover_nfs.errors.InputError`,
exit code 3), naming the file and field.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rover_nfs.errors import InputError

__all__ = ["RemainingGoal", "RemainingGoals", "read_remaining"]


@dataclass(frozen=True)
class RemainingGoal:
    """A goal still to visit: its number in the run resumed, where, and its leg's speed."""

    number: int
    xy: tuple[float, float]
    speed_m_s: float | None


@dataclass(frozen=True)
class RemainingGoals:
    """The goals a record's run did not reach, and how that run was to visit them."""

    record: Path
    goals: tuple[RemainingGoal, ...]
    reached: tuple[int, ...]
    returns: bool
    #: Where that run's way back ended (its start): the way back of the rest ends there too.
    return_to: tuple[float, float] | None
    hold_s: int
    skip_unreachable: bool
    #: The SHA-256 of the map file that run drove (``None``: the record does not say).
    map_sha256: str | None


def read_remaining(folder: str | Path) -> RemainingGoals:
    """The goals left by the run recorded in ``folder`` (see the module docstring)."""
    directory = Path(folder)
    path = directory / "summary.json"
    if not directory.is_dir():
        raise InputError("no such run record folder", source=str(directory))
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("not a run record: it has no summary.json (a run writes one "
                         "whatever its end)", source=str(directory)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputError(f"cannot be read as a run's summary: {error}",
                         source=str(path)) from None
    if not isinstance(summary, dict) or "outcome" not in summary or "map" not in summary:
        raise InputError("not a run record's summary (no outcome, no map)", source=str(path))
    if summary.get("through"):
        raise InputError("that run ran a mission of its own (--through): run the mission "
                         "again, there are no goals to resume", source=str(path),
                         field="through")
    tour = summary.get("tour")
    if not isinstance(tour, dict):
        raise InputError("this record does not say which goals its run was to visit (a "
                         "record of an older rover-nfs, or of a run that planned nothing)",
                         source=str(path), field="tour")
    try:
        return _remaining(directory, path, summary, tour)
    except InputError:
        raise
    except (KeyError, TypeError, ValueError) as error:
        raise InputError(f"a run record's tour cannot be read: {error!r}", source=str(path),
                         field="tour") from None


def _remaining(directory: Path, path: Path, summary: dict[str, Any],
               tour: dict[str, Any]) -> RemainingGoals:
    goals = {int(goal["number"]): goal for goal in tour["goals"]}
    reached = tuple(int(n) for n in summary.get("goals_reached") or [])
    left = [n for n in [*tour["visit_order"], *tour.get("skipped", [])] if n not in reached]
    if not left:
        raise InputError(f"every goal of that run was reached ({_numbers(reached)}): "
                         "there is nothing to resume", source=str(path), field="goals_reached")
    remaining = []
    for number in left:
        goal = goals[int(number)]
        xy = (float(goal["x_m"]), float(goal["y_m"]))
        if not all(math.isfinite(v) for v in xy):
            raise ValueError(f"goal {number} at {xy}")
        speed = goal.get("speed_m_s")
        remaining.append(RemainingGoal(int(number), xy, None if speed is None else float(speed)))
    sha = summary["map"].get("sha256") if isinstance(summary["map"], dict) else None
    back = tour.get("return_to")
    return_to = None if back is None else (float(back[0]), float(back[1]))
    return RemainingGoals(directory, tuple(remaining), reached, bool(tour["returns"]),
                          return_to, int(tour.get("hold_s", 0)),
                          bool(tour.get("skip_unreachable", False)),
                          sha if isinstance(sha, str) else None)


def _numbers(numbers: tuple[int, ...]) -> str:
    return "goal " + ", ".join(str(n) for n in numbers) if len(numbers) == 1 else (
        "goals " + ", ".join(str(n) for n in numbers))
