"""``rover-nfs plan``: plan a route on a map and print it (text or JSON), optionally drawn."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from rover_nfs.cli.arguments import add_planning_arguments, load_map_argument, picture_path
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.errors import InputError
from rover_nfs.planning import NfsTrace, plan, prepare

DESCRIPTION = """\
Plan a route from START to GOAL around the obstacles of MAP.

MAP is a map file (local JSON, GeoJSON or a QGroundControl .plan geofence; the format is
recognised from the content) or a built-in example: example:paper, example:field.
Coordinates are local metres, x east and y north of the map's origin.
"""

EPILOG = """\
planners:
  nfs        Next First Search, then pulled taut and re-routed among the obstacles it met
             (default; never longer than nfs-paper)
  nfs-paper  Next First Search exactly as the paper describes it
  exact      the true shortest route on the inflated map (visibility graph, A*)

exit codes:
  0 route found, 2 bad arguments, 3 bad map file, 4 no route exists, 1 internal error

examples:
  rover-nfs plan example:field --clearance 2 --plot route.png
  rover-nfs plan field.json --start 0,0 --goal 120,40 --planner exact --json
"""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "plan",
        help="plan a route around the obstacles of a map",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_planning_arguments(
        parser, clearance_default_m=0.0,
        clearance_help="metres every leg keeps from obstacles and the boundary: half the "
                       "rover's width plus a margin (default: 0)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object instead of text")
    parser.add_argument("--plot", metavar="FILE", type=picture_path,
                        help="draw map and route into FILE (.png, .svg or .pdf)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    map_ = load_map_argument(args.map)
    for name, given, own in (("start", args.start, map_.start), ("goal", args.goal, map_.goal)):
        if given is None and own is None:
            raise InputError(f"the map has no {name}: give one with --{name} X,Y",
                             source=args.map, field=name)
    started = time.perf_counter()
    prepared = prepare(map_, args.clearance)
    # Build both views now, so the planning time below is the query alone.
    _ = prepared.nfs_scene, prepared.exact_scene
    prepare_s = time.perf_counter() - started
    started = time.perf_counter()
    route = plan(prepared, args.start, args.goal, planner=args.planner)
    elapsed_s = time.perf_counter() - started
    if args.plot:
        from rover_nfs.plotting import plot_route

        try:
            plot_route(map_, route, args.plot, prepared=prepared)
        except OSError as err:
            raise InputError(f"cannot write the picture ({err.strerror or err})",
                             source=args.plot) from None
    if args.json:
        out = route.to_json()
        out["time_s"] = elapsed_s
        out["prepare_time_s"] = prepare_s
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
        return ExitCode.OK
    for warning in route.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    trace = route.trace
    note = ""
    if isinstance(trace, NfsTrace) and trace.fallback:
        note = f" (NFS gave up: {trace.fallback_reason}; route from the {trace.fallback} planner)"
    print(
        f"{route.planner}: {len(route.points) - 2} corners, {route.length_m:.2f} m, "
        f"planned in {elapsed_s * 1e3:.1f} ms (map prepared in {prepare_s * 1e3:.0f} ms), "
        f"clearance {route.clearance_m:g} m{note}"
    )
    for i, (x, y) in enumerate(route.points):
        label = "start" if i == 0 else "goal" if i == len(route.points) - 1 else f"{i:>5}"
        print(f"  {label:>5}  {x:10.2f} {y:10.2f}")
    if args.plot:
        print(f"picture: {args.plot}")
    return ExitCode.OK
