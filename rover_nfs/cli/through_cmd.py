"""``rover-nfs mission MAP --through MISSION``: a mission the user already has, routed around
the map's obstacles (:func:`rover_nfs.mission.through.route_mission_through`), and written as
``mission`` writes its files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.plan_cmd import UsageError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.maps.model import Map
from rover_nfs.mission import (
    Command,
    Plan,
    load_mission_file,
    map_to_fence,
    save_mission_file,
)
from rover_nfs.mission.files import FENCE_SUFFIXES
from rover_nfs.mission.through import route_mission_through
from rover_nfs.planning import prepare

__all__ = ["THROUGH_HELP", "check_through_options", "run_through"]

THROUGH_HELP = ("a mission file (.waypoints, .txt or .plan) to route around the map's "
                "obstacles instead of planning from START to GOAL: every item is kept, and "
                "waypoints are inserted where a leg comes closer than --clearance to an "
                "obstacle")

#: The options that plan a route of their own, or change the items: not with --through.
_EXCLUDED = (("goals", "--goal/--goal-latlon"), ("start", "--start"),
             ("start_latlon", "--start-latlon"), ("speed", "--speed"))


def check_through_options(args: argparse.Namespace) -> None:
    """:class:`UsageError` for an option that ``--through`` excludes: the route's ends come
    from the mission, and its items (speeds, altitudes) are kept as they are."""
    for name, option in _EXCLUDED:
        if getattr(args, name, None):
            raise UsageError(f"argument --through: not allowed with argument {option} (the "
                             "mission gives the route and keeps its own items)")
    if getattr(args, "alt", 0.0) != 0.0:
        raise UsageError("argument --through: not allowed with argument --alt (inserted "
                         "waypoints take the altitude of the item their leg drives to)")


def run_through(args: argparse.Namespace, map_: Map, frame: LocalFrame) -> int:
    """Route ``args.through`` on ``map_``, print the summary and write every ``-o`` file."""
    source = load_mission_file(args.through)
    prepared = prepare(map_, args.clearance)
    result = route_mission_through(source.mission, prepared, frame, planner=args.planner)
    fence = (map_to_fence(map_, clearance_m=args.clearance, frame=frame) if args.fence
             else source.fence)
    warnings = [*prepared.warnings, *result.warnings]
    if source.rally is not None and source.rally.points and any(
            item.command == Command.NAV_RETURN_TO_LAUNCH for item in source.mission.items):
        warnings.append("the mission's rally points: an RTL drives to the nearest of them or "
                        "home, and its leg is checked to home only")
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    for line in result.summary_lines():
        print(line)
    out = Plan(result.mission, fence, source.rally)
    for path in args.output:
        save_mission_file(out, path)
        also = ""
        if fence is not None and Path(path).suffix.lower() in FENCE_SUFFIXES:
            also = f", fence of {len(fence.polygons)} polygons"
        print(f"wrote {path}: {len(result.mission)} mission items{also}")
    return ExitCode.OK
