"""``rover-nfs mission MAP --through MISSION``: a mission the user already has, routed around
the map's obstacles (:func:`rover_nfs.mission.through.route_mission_through`), and written as
``mission`` writes its files. ``run MAP --through MISSION`` shares the refusal of the options
``--through`` excludes, the reading of MISSION and its warnings (:func:`read_through`)."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.map_source import load_map_or_vehicle
from rover_nfs.cli.plan_cmd import UsageError, usage_error
from rover_nfs.cli.transfer_common import map_fence, map_frame
from rover_nfs.mission import (
    Command,
    Plan,
    load_mission_file,
    save_mission_file,
)
from rover_nfs.mission.errors import MissionError
from rover_nfs.mission.files import FENCE_SUFFIXES
from rover_nfs.mission.through import route_mission_through
from rover_nfs.planning import prepare

__all__ = ["RUN_EXCLUDED", "check_through_options", "mission_file_named", "read_through",
           "run_through", "through_warnings"]

#: The options that plan a route of their own or change the items, which --through excludes:
#: (the argument's dest, the option, its value when not given).
_EXCLUDED: tuple[tuple[str, str, object], ...] = (
    ("goals", "--goal/--goal-latlon", None), ("start", "--start", None),
    ("start_latlon", "--start-latlon", None), ("visit", "--visit", None),
    ("order", "--order", "given"), ("return_to_start", "--return", False),
    ("skip_unreachable", "--skip-unreachable", False), ("hold", "--hold", 0),
    ("speed", "--speed", None), ("alt", "--alt", 0.0),
)


#: What ``run --through`` excludes: the goal and tour options, ``--speed`` (the mission's
#: items are kept) and ``--resume``; its ``--start`` is a check of where the vehicle stands.
RUN_EXCLUDED: tuple[tuple[str, str, object], ...] = (
    *(entry for entry in _EXCLUDED if entry[0] not in ("start", "start_latlon", "alt")),
    ("resume", "--resume", None),
)


def check_through_options(args: argparse.Namespace,
                          excluded: Sequence[tuple[str, str, object]] = _EXCLUDED) -> None:
    """:class:`UsageError` for an option that ``--through`` excludes (``excluded``: dest,
    option, its value when not given): the route comes from the mission, whose items
    (speeds, holds, altitudes) are kept as they are; inserted waypoints take the frame and
    altitude of the item their leg drives to."""
    for dest, option, unset in excluded:
        value = getattr(args, dest, unset)
        if value != unset and value != [] and value is not None:
            raise UsageError(f"argument --through: not allowed with argument {option} (the "
                             "mission gives the route and keeps its own items)")


def read_through(path: str) -> Plan:
    """The mission file ``--through`` names (a file that cannot be read: exit code 3)."""
    return load_mission_file(path)


@contextlib.contextmanager
def mission_file_named(path: str) -> Iterator[None]:
    """A :class:`MissionError` raised inside (a bad jump or frame) says which file holds it."""
    try:
        yield
    except MissionError as error:
        raise error.with_source(path) from None


def through_warnings(source: Plan) -> list[str]:
    """What the mission file's own parts mean for the route (its rally points and an RTL)."""
    if source.rally is not None and source.rally.points and any(
            item.command == Command.NAV_RETURN_TO_LAUNCH for item in source.mission.items):
        return ["the mission's rally points: an RTL drives to the nearest of them or home, "
                "and its leg is checked to home only"]
    return []


def run_through(args: argparse.Namespace, *, parser: argparse.ArgumentParser) -> int:
    """Route ``args.through`` on ``args.map``, print the summary and write every ``-o``
    file."""
    try:
        check_through_options(args)
    except UsageError as error:
        return usage_error(parser, error)
    map_ = load_map_or_vehicle(args)
    frame = map_frame(map_, args.map)
    source = read_through(args.through)
    prepared = prepare(map_, args.clearance)
    with mission_file_named(args.through):
        result = route_mission_through(source.mission, prepared, frame, planner=args.planner)
    fence = map_fence(args, map_, frame) if args.fence else source.fence
    warnings = [*prepared.warnings, *result.warnings, *through_warnings(source)]
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    for line in result.summary_lines():
        print(line)
    out = Plan(result.mission, fence, source.rally)
    for path in args.output:
        save_mission_file(out, path)
        also = ""
        if fence is not None and Path(path).suffix.lower() in FENCE_SUFFIXES:
            also = f", fence of {fence.zones_text}"
        print(f"wrote {path}: {len(result.mission)} mission items{also}")
    return ExitCode.OK
