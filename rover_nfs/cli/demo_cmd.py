"""``rover-nfs demo``: the whole job against the built-in simulated rover, no arguments needed.

Owns the demo's options (where the simulated rover listens, where the records go) and its
verdict per map: the run's own exit code, made worse by any contact the collision monitor saw
or a closest approach below the clearance.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from shapely.geometry import LineString

from rover_nfs.cli.arguments import output_directory
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.run_cmd import add_run_arguments, execute, run_config
from rover_nfs.cli.transfer_common import add_source_arguments, positive_number, print_said
from rover_nfs.errors import LinkError
from rover_nfs.examples import EXAMPLE_PREFIX, EXAMPLES, load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.run.field import FieldRun
from rover_nfs.run.record import RunRecord

DESCRIPTION = """\
Start the built-in simulated ArduPilot rover on a free local port (or on --listen), and for
each built-in map (the paper's two-obstacle scene, then a 30-obstacle field) run the whole job:
plan from where the rover stands, upload the mission, verify it, arm, AUTO, drive to the goal
at --speedup, and write a run record with a picture of the planned route against the driven
track. The simulated rover's collision monitor checks that it never touched an obstacle.
Unlike run's, the demo's records are its own: a rerun replaces the previous one of each map.

To watch with your own ground station, give the rover a known port, e.g. --listen
tcp:127.0.0.1:5760, and connect to it (MAVProxy: --master tcp:127.0.0.1:5760; Mission
Planner: TCP, 127.0.0.1, 5760). The rover starts afresh for each map, on the same port, so
the ground station reconnects between maps.
"""

EPILOG = """\
exit codes:
  0 every map driven to its goal without contact and with the clearance kept,
  2 bad arguments, 4 no route, 5 link lost, or the rover cannot listen on --listen,
  6 vehicle refused, 7 read-back differs, 8 vehicle fault, a contact with an obstacle or
  the clearance not kept, 130 stopped by Ctrl-C, 1 internal error
  (with several maps, the worst code of them)

examples:
  rover-nfs demo
  rover-nfs demo --map paper --listen tcp:127.0.0.1:5760 --speedup 2
  rover-nfs demo --out /tmp/demo --clearance 1.5
"""

#: Where the simulated rover listens unless told: port 0 is a free port, picked when it starts.
DEFAULT_LISTEN = "tcp:127.0.0.1:0"


def tcp_listen_address(text: str) -> str:
    """``tcp:HOST:PORT`` for ``--listen``: the demo's own link is a TCP client of the rover, so
    the rover serves on TCP (a ground station connects there too, as a second client)."""
    from sitl.transport import parse_endpoint

    try:
        spec = parse_endpoint(text)
    except ValueError:
        spec = None
    if spec is None or spec.kind != "tcp" or not spec.host:
        raise argparse.ArgumentTypeError(
            f"expected tcp:HOST:PORT, e.g. tcp:127.0.0.1:5760, with PORT 0 for a free one "
            f"(got {text!r})")
    return text


def _client_url(endpoint: str) -> str:
    # A rover listening on every interface is reached, from here, through the loopback one.
    kind, host, port = endpoint.split(":")
    return f"{kind}:{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{port}"


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "demo", help="run the whole job on the built-in maps against the simulated rover",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--map", action="append", choices=sorted(EXAMPLES),
                        help="built-in map(s) to drive (default: paper, then field)")
    parser.add_argument("--listen", type=tcp_listen_address, default=DEFAULT_LISTEN,
                        metavar="tcp:HOST:PORT",
                        help="where the simulated rover serves MAVLink, for a ground station "
                             "to watch it too (default: a free port on 127.0.0.1)")
    parser.add_argument("--speedup", type=positive_number, default=10.0,
                        help="simulated seconds per wall second (default: 10)")
    parser.add_argument("--out", type=output_directory, default="rover-nfs-demo",
                        metavar="DIR",
                        help="where the run records go, one folder per map (DIR/paper, "
                             "DIR/field); a rerun replaces the demo's previous records there. "
                             "DIR is created if missing, but the folder it is in must exist "
                             "(default: ./rover-nfs-demo)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    add_run_arguments(parser)
    add_source_arguments(parser)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from sitl import SimulatedRover, SitlConfig

    names = args.map or ["paper", "field"]
    out = Path(args.out)
    worst = ExitCode.OK
    for name in names:
        map_ = load_example(name)
        assert map_.origin is not None and map_.start is not None
        lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
        config = SitlConfig(
            listen=(args.listen,),
            home=(float(lat), float(lon), map_.origin.alt_m, 0.0),
            speedup=args.speedup,
            ekf_delay_s=5.0,
            field_map=map_,
            # A 1 m WP_RADIUS is wider than the simulated rover's 0.95 m turning circle at
            # 2 m/s, so it cuts corners by at most 1 m and never swings wide.
            params={"WP_RADIUS": args.wp_radius if args.wp_radius is not None else 1.0},
        )
        print(f"== {name}: {map_.name} ==")
        rover = SimulatedRover(config)
        try:
            rover.start()
        except OSError as error:
            raise LinkError(f"the simulated rover cannot listen on {args.listen}: "
                            f"{error.strerror or error}") from None
        with rover:
            print(f"simulated rover on {rover.endpoints[0]} (speed-up {args.speedup:g}: "
                  "times below are wall-clock)", flush=True)
            # The demo's own folders: a rerun replaces its previous record of this map.
            record = RunRecord.create(out / name, overwrite=True)
            record.save_map(map_, f"{EXAMPLE_PREFIX}{name}")
            try:
                link = connect(_client_url(rover.endpoints[0]), timeout_s=10.0,
                               source_system=args.source_system,
                               source_component=args.source_component,
                               forward=args.forward or (), forward_notice=print_said)
            except BaseException:
                record.abandon()
                raise
            with FieldRun(link, map_, clearance_m=args.clearance, planner=args.planner,
                          speed_m_s=args.speed, run_config=run_config(args),
                          corners=args.corners, prefer=args.prefer) as field_run:
                record.attach(field_run)
                code = execute(field_run, args, record=record, start=None, goal=None)
            collisions = rover.state.collisions
            # The simulated rover's own track (every half metre it drove), not the telemetry:
            # at a high speed-up the positions sent are seconds of driving apart, and the
            # straight lines between them cut the corners the rover drove round.
            driven = [(x, y) for _t, x, y in rover.state.track]
        approach = None
        if len(driven) > 1 and map_.obstacles:
            line = LineString(driven)
            approach = min(line.distance(o.polygon) for o in map_.obstacles)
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
    print(f"pictures and records: {out.resolve()}/<map>/route.png, summary.json, track.csv, "
          "telemetry.tlog")
    return worst

