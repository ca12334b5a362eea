"""``rover-nfs demo``: the whole job against the built-in simulated rover, no arguments needed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.run_cmd import add_run_arguments, execute
from rover_nfs.examples import EXAMPLES, load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.run.field import FieldRun
from rover_nfs.run.sequencer import RunConfig

DESCRIPTION = """\
Start the built-in simulated ArduPilot rover on a free local port, and for each built-in map
(the paper's two-obstacle scene, then a 30-obstacle field) run the whole job: plan from where
the rover stands, upload the mission, verify it, arm, AUTO, drive to the goal at --speedup,
and write a run record with a picture of the planned route against the driven track. The
simulated rover's collision monitor checks that it never touched an obstacle.
"""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "demo", help="run the whole job on the built-in maps against the simulated rover",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--map", action="append", choices=sorted(EXAMPLES),
                        help="built-in map(s) to drive (default: paper, then field)")
    parser.add_argument("--speedup", type=float, default=10.0,
                        help="simulated seconds per wall second (default: 10)")
    parser.add_argument("--out", default="rover-nfs-demo", metavar="DIR",
                        help="where the run records go (default: ./rover-nfs-demo)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    add_run_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from sitl import SimulatedRover, SitlConfig

    if not args.speedup > 0:
        print("rover-nfs demo: error: --speedup must be > 0", file=sys.stderr)
        return ExitCode.USAGE
    names = args.map or ["paper", "field"]
    out = Path(args.out)
    worst = ExitCode.OK
    for name in names:
        map_ = load_example(name)
        assert map_.origin is not None and map_.start is not None
        lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
        config = SitlConfig(
            listen=("tcp:127.0.0.1:0",),
            home=(float(lat), float(lon), map_.origin.alt_m, 0.0),
            speedup=args.speedup,
            ekf_delay_s=5.0,
            field_map=map_,
            # A 1 m WP_RADIUS is wider than the simulated rover's 0.95 m turning circle at
            # 2 m/s, so it cuts corners by at most 1 m and never swings wide.
            params={"WP_RADIUS": args.wp_radius if args.wp_radius is not None else 1.0},
        )
        print(f"== {name}: {map_.name} ==")
        with SimulatedRover(config) as rover:
            print(f"simulated rover on {rover.endpoints[0]} (speed-up {args.speedup:g}: "
                  "times below are wall-clock)")
            link = connect(rover.endpoints[0], timeout_s=10.0)
            run_config = RunConfig(link_timeout_s=args.link_timeout,
                                   ready_timeout_s=args.ready_timeout)
            with FieldRun(link, map_, clearance_m=args.clearance, planner=args.planner,
                          speed_m_s=args.speed, run_config=run_config) as field_run:
                code = execute(field_run, args, record_dir=out / name, start=None, goal=None)
            collisions = rover.state.collisions
        approach = None
        summary = out / name / "summary.json"
        if summary.exists():
            approach = json.loads(summary.read_text()).get("closest_approach_m")
        if collisions:
            print(f"collision monitor: {len(collisions)} contact(s): {collisions[0]}")
            code = max(code, ExitCode.VEHICLE_FAULT)
        else:
            print("collision monitor: no contact with any obstacle")
        if approach is not None:
            verdict = "kept" if approach >= args.clearance - 1e-6 else "NOT kept"
            print(f"closest approach to an obstacle: {approach:.2f} m (clearance "
                  f"{args.clearance:g} m {verdict})")
            if approach < args.clearance - 1e-6:
                code = max(code, ExitCode.VEHICLE_FAULT)
        worst = max(worst, ExitCode(code))
    print(f"pictures and records: {out.resolve()}/<map>/route.png, summary.json, track.csv")
    return worst

