"""``rover-nfs run``: from a map to a rover that has driven the route."""

from __future__ import annotations

import argparse
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from rover_nfs.cli.arguments import load_map_argument, metres, point_xy
from rover_nfs.cli.transfer_common import ProgressBars, add_link_arguments, open_link
from rover_nfs.errors import MapError
from rover_nfs.planning import Planner
from rover_nfs.run.driver import RunResult
from rover_nfs.run.field import FieldRun
from rover_nfs.run.progress import distance_left_m, format_progress
from rover_nfs.run.sequencer import (
    Armed,
    Event,
    MissionComplete,
    ModeConfirmed,
    RunConfig,
    RunFailed,
    RunSequencer,
    Stopped,
    VehicleReady,
    WaypointReached,
)

DESCRIPTION = """\
Drive a rover across MAP: wait for the vehicle on --connect, take its position as the start
(or --start), plan a route to the goal, upload it as a mission (and with --fence the map as a
geofence), verify it by read-back, wait until the vehicle is ready, arm, switch to AUTO
(confirmed by its heartbeat), and follow it to the goal with a progress line.

The route is planned with --clearance plus the vehicle's WP_RADIUS: Rover turns for the next
waypoint once within WP_RADIUS of a corner and so cuts it by up to that much; the track it
drives keeps --clearance. --wp-radius sets WP_RADIUS on the vehicle first.

Ctrl-C, a link silent for --link-timeout seconds, or an error reported by the vehicle puts
the rover in HOLD. A run record (plan, mission, driven track, picture, summary) is written to
--record (default: runs/<date-time>).
"""

EPILOG = """\
exit codes:
  0 goal reached, 2 bad arguments, 3 bad map, 4 no route, 5 link lost or vehicle silent,
  6 vehicle refused (upload, arming, AUTO), 7 read-back differs, 8 vehicle fault during the
  run (left AUTO or disarmed by itself, an error it reported), 9 fence breach,
  130 stopped by Ctrl-C (rover in HOLD)

examples:
  rover-nfs run field.json --connect tcp:127.0.0.1:5760 --goal 120,40 --clearance 1.5
  rover-nfs run field.json --connect /dev/ttyUSB0,57600 --goal-latlon -35.3621,149.1662 --fence
"""


def latlon(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON in degrees, e.g. -35.3621,149.1662 (got {text!r})") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"latitude/longitude out of range (got {text!r})")
    return (lat, lon)


def positive_speed(text: str) -> float:
    value = metres(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a speed > 0 in m/s (got {text!r})")
    return value


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The planning and run options that ``run`` and ``demo`` share."""
    parser.add_argument("--planner", choices=[p.value for p in Planner], default="nfs",
                        help="planner (default: nfs)")
    parser.add_argument("--clearance", type=metres, default=1.0, metavar="M",
                        help="metres the driven track keeps from every obstacle and the "
                             "boundary (default: 1)")
    parser.add_argument("--speed", type=positive_speed, metavar="M/S",
                        help="driving speed (a DO_CHANGE_SPEED item; default: the vehicle's "
                             "WP_SPEED)")
    parser.add_argument("--wp-radius", type=metres, metavar="M",
                        help="set the vehicle's WP_RADIUS first (default: keep its own)")
    parser.add_argument("--link-timeout", type=positive_speed, default=5.0, metavar="S",
                        help="seconds without a heartbeat that count as a lost link (default: 5)")
    parser.add_argument("--ready-timeout", type=positive_speed, default=90.0, metavar="S",
                        help="seconds the vehicle may take to be ready for AUTO (default: 90)")


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "run", help="plan, upload, start and follow a mission on a rover",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("map", metavar="MAP", help="map file, or example:paper / example:field")
    goal = parser.add_mutually_exclusive_group()
    goal.add_argument("--goal", type=point_xy, metavar="X,Y",
                      help="goal in the map's metres (default: the map's goal)")
    goal.add_argument("--goal-latlon", type=latlon, metavar="LAT,LON", help="goal in degrees")
    parser.add_argument("--start", type=point_xy, metavar="X,Y",
                        help="start in metres (default: where the vehicle is)")
    parser.add_argument("--fence", action="store_true",
                        help="also upload the map as a geofence and enable it")
    parser.add_argument("--record", metavar="DIR", help="run record directory "
                                                        "(default: runs/<date-time>)")
    add_run_arguments(parser)
    add_link_arguments(parser)
    parser.set_defaults(handler=run)


class ProgressLine:
    """The progress display: one line, redrawn in place on a terminal, every 5 s otherwise."""

    def __init__(self, run: FieldRun, *, quiet: bool) -> None:
        self.run = run
        self.quiet = quiet
        self.tty = sys.stdout.isatty()
        self.started_s = time.monotonic()
        self._last_print_s = 0.0
        route = run.route
        assert route is not None
        self.points = list(route.points)

    def event(self, event: Event, sequencer: RunSequencer) -> None:
        text = None
        if isinstance(event, VehicleReady):
            text = "vehicle ready (position and home known)"
        elif isinstance(event, Armed):
            text = "armed"
        elif isinstance(event, ModeConfirmed):
            text = "AUTO confirmed by the heartbeat: driving"
        elif isinstance(event, WaypointReached):
            text = f"reached waypoint {event.seq}"
        elif isinstance(event, MissionComplete):
            text = f"goal reached after {event.driving_s:.1f} s"
        elif isinstance(event, Stopped):
            text = f"stopped: {event.reason}; the rover is in HOLD"
        elif isinstance(event, RunFailed):
            text = f"run failed: {event.reason}"
        if text is not None and not self.quiet:
            self._clear()
            print(text, flush=True)

    def tick(self, sequencer: RunSequencer) -> None:
        if self.quiet or sequencer.driving_since_s is None or sequencer.finished:
            return
        now_s = time.monotonic()
        if now_s - self._last_print_s < (0.2 if self.tty else 5.0):
            return
        self._last_print_s = now_s
        s = sequencer.state
        left = None
        seq = s.mission_current_seq
        if s.lat_deg is not None and s.lon_deg is not None and seq is not None:
            x, y = self.run.frame.to_local(s.lat_deg, s.lon_deg)
            # The mission ends with one waypoint per route point after the start, so the
            # item ``last_seq - k`` is route point ``-1 - k`` (home and a speed item come first).
            index = min(len(self.points) - 1, max(1, len(self.points) - 1 - (
                sequencer.last_seq - seq)))
            left = distance_left_m((float(x), float(y)), self.points, index)
        line = format_progress(waypoint=seq, waypoints=sequencer.last_seq, left_m=left,
                               speed_m_s=s.speed_m_s,
                               elapsed_s=now_s - sequencer.driving_since_s,
                               phase=sequencer.phase.value)
        if self.tty:
            print("\r" + line, end="", flush=True)
        else:
            print(line, flush=True)

    def _clear(self) -> None:
        if self.tty:
            print("\r\033[K", end="")


def goal_point(args: argparse.Namespace, run: FieldRun) -> tuple[float, float] | None:
    if getattr(args, "goal_latlon", None) is not None:
        x, y = run.frame.to_local(*args.goal_latlon)
        return (float(x), float(y))
    return args.goal


def execute(run: FieldRun, args: argparse.Namespace, *, record_dir: Path,
            start: tuple[float, float] | None, goal: tuple[float, float] | None) -> int:
    """Plan, upload, start, follow and record: what ``run`` and ``demo`` both do."""
    quiet = getattr(args, "quiet", False)
    allowance = run.corner_allowance(wp_radius_m=args.wp_radius)
    route = run.plan(start=start, goal=goal)
    for warning in run.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"route: {len(route.points) - 2} corners, {route.length_m:.1f} m ({route.planner}), "
          f"planned with {run.planning_clearance_m:g} m = clearance {run.clearance_m:g} m "
          f"+ WP_RADIUS {allowance.wp_radius_m:g} m")
    with ProgressBars(enabled=not quiet) as bars:
        reports = run.upload(progress=bars)
    for report in reports:
        print(f"upload: {report.summary}")
    display = ProgressLine(run, quiet=quiet)
    result: RunResult = run.start(on_event=display.event, on_tick=display.tick)
    paths = run.write_record(record_dir, result)
    print(f"record: {record_dir} (picture {paths['picture'].name}, "
          f"track {paths['track_csv'].name})")
    if result.outcome == "complete":
        print(f"done: {len(result.reached)} waypoints in {result.driving_s or 0:.1f} s")
    return result.exit_code


def run(args: argparse.Namespace) -> int:
    map_ = load_map_argument(args.map)
    if map_.origin is None:
        raise MapError("the map has no geographic origin, so it cannot be driven: add "
                       "\"origin\" (lat_deg, lon_deg, alt_m)", source=args.map, field="origin")
    record_dir = Path(args.record) if args.record else Path("runs") / datetime.now().strftime(
        "%Y%m%d-%H%M%S")
    link = open_link(args)
    config = RunConfig(link_timeout_s=args.link_timeout, ready_timeout_s=args.ready_timeout)
    with FieldRun(link, map_, clearance_m=args.clearance, planner=args.planner,
                  speed_m_s=args.speed, fence=args.fence, run_config=config) as field_run:
        goal = goal_point(args, field_run)
        return execute(field_run, args, record_dir=record_dir, start=args.start, goal=goal)

