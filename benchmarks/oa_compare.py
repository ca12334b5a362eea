"""ArduPilot's own path planner (object avoidance, Dijkstra) against ``rover-nfs run`` on
ArduPilot's autotest scenario ``PolyFenceObjectAvoidanceAuto`` (opt-in: needs the SITL binary
and the ArduPilot checkout).

The scenario's files are read from the ArduPilot tree (``--ardupilot``, default: two levels
above ``$ARDUPILOT_SITL_BIN``'s ``build/``): ``Tools/autotest/ArduRover_Tests/
PolyFenceObjectAvoidanceAuto/rover-path-planning-fence.txt`` (a 19-vertex inclusion polygon,
a 4-vertex exclusion polygon, a 20 m exclusion circle; MAVProxy's fence items 5001–5004) and
``rover-path-planning-mission.txt`` (home, one waypoint, RTL). SITL starts where
``Tools/autotest/rover.py`` starts it (``SITL_START_LOCATION``), a fresh one for each side:

- **ArduPilot Dijkstra**, as ``AutoTestRover.PolyFenceObjectAvoidanceAuto`` sets it up: the
  fence and the mission uploaded, ``AVOID_ENABLE 3``, ``OA_TYPE 2``, ``FENCE_MARGIN 0`` (given
  as boot defaults, where the test reboots after setting them), AUTO, armed, then
  ``FENCE_ENABLE 1``;
- **rover-nfs**: ``rover-nfs run MAP --clearance C --corners K`` (``--clearance``, default
  2.5; ``--corners``, default ``placed``: the corners placed for the track Rover drives,
  ``wide``: the legs at the clearance + ``WP_RADIUS``, as before), the map
  being the same fence and mission as a QGroundControl ``.plan`` (:func:`fence_plan`:
  inclusion polygon as the boundary, the exclusion polygon and circle as obstacles, the
  mission's home as the start and its waypoint as the goal: one file that holds the start
  and goal too; ``rover-nfs`` reads the fence file itself as a polyfence map, but not the
  mission beside it).

Each side is watched on a connection of its own (SERIAL1 for the rover-nfs run, beside the
run's own on SERIAL0), GLOBAL_POSITION_INT at 20 Hz of vehicle time. Printed per side: the
length driven and the time from the first fix armed in AUTO to the first within 2 m of the
waypoint, the closest approach to each zone (the circle as the true circle; the inclusion
polygon's edge from inside) and breaches (fixes outside the inclusion or inside an exclusion
zone).

    ARDUPILOT_SITL_BIN=.../build/sitl/bin/ardurover \\
    ARDUPILOT_SITL_DEFAULTS=.../Tools/autotest/default_params/rover.parm \\
    LD_PRELOAD=.../bindlo.so flock /tmp/ardupilot-sitl.lock python benchmarks/oa_compare.py
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ardupilot_drive import ROVER_AUTO, Fix, Station, log, sitl_config
from machine import describe
from shapely.geometry import LineString, Point, Polygon

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.mission import Command, loads_waypoints
from rover_nfs.planning.corner_model import DrivingParams, predict_route
from sitl.ardupilot import ARDUPILOT_BIN_ENV, ArduPilotSitl

#: Tools/autotest/rover.py SITL_START_LOCATION (lat, lon, alt m, heading deg).
START = (40.071374969556928, -105.22978898137808, 1583.702759, 246.0)
SCENARIO = Path("Tools/autotest/ArduRover_Tests/PolyFenceObjectAvoidanceAuto")
#: AutoTestRover.PolyFenceObjectAvoidanceAuto's parameters.
OA_PARAMS = {"AVOID_ENABLE": 3, "OA_TYPE": 2, "FENCE_MARGIN": 0}
ARRIVED_M = 2.0
SERIAL1_PORT = 5762  # ArduPilot SITL's second MAVLink port, fixed


@dataclass(frozen=True)
class WplRow:
    """One row of a QGC WPL 110 file (MAVProxy's mission and fence files)."""

    line: int
    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat_deg: float
    lon_deg: float
    alt_m: float


def read_wpl(path: Path) -> list[WplRow]:
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise SystemExit(f"{path}: line 1: not a QGC WPL 110 file")
    rows = []
    for number, text in enumerate(lines[1:], start=2):
        fields = text.split()
        if not fields:
            continue
        if len(fields) != 12:
            raise SystemExit(f"{path}: line {number}: expected 12 fields, got {len(fields)}")
        values = [float(f) for f in fields]
        rows.append(WplRow(number, int(values[3]), int(values[2]),
                           (values[4], values[5], values[6], values[7]),
                           values[8], values[9], values[10]))
    return rows


@dataclass(frozen=True)
class Zones:
    inclusion: list[list[tuple[float, float]]]  # polygons, (lat, lon)
    exclusion: list[list[tuple[float, float]]]
    circles: list[tuple[tuple[float, float], float, bool]]  # centre, radius m, inclusion


def fence_zones(rows: list[WplRow]) -> Zones:
    """The zones of MAVProxy's fence items: 5001/5002 inclusion/exclusion polygon vertices
    (param1 the vertex count), 5003/5004 inclusion/exclusion circles (param1 the radius)."""
    zones = Zones([], [], [])
    k = 0
    while k < len(rows):
        row = rows[k]
        if row.command in (5001, 5002):
            count = int(row.params[0])
            vertices = rows[k:k + count]
            if count < 3 or len(vertices) < count or any(v.command != row.command
                                                        for v in vertices):
                raise SystemExit(f"line {row.line}: a polygon of {count} vertices expected")
            target = zones.inclusion if row.command == 5001 else zones.exclusion
            target.append([(v.lat_deg, v.lon_deg) for v in vertices])
            k += count
        elif row.command in (5003, 5004):
            zones.circles.append(((row.lat_deg, row.lon_deg), row.params[0], row.command == 5003))
            k += 1
        else:
            raise SystemExit(f"line {row.line}: command {row.command} is not a fence item")
    return zones


def fence_plan(zones: Zones, mission: list[WplRow]) -> dict[str, object]:
    """A QGroundControl plan of the zones, its home the mission's home and its one waypoint
    the mission's last positioned waypoint (what ``rover-nfs run`` reads as start and goal)."""
    home = mission[0]
    goal = [r for r in mission[1:] if r.command == 16 and (r.lat_deg, r.lon_deg) != (0, 0)][-1]
    polygons = [{"inclusion": True, "polygon": [list(p) for p in poly], "version": 1}
                for poly in zones.inclusion]
    polygons += [{"inclusion": False, "polygon": [list(p) for p in poly], "version": 1}
                 for poly in zones.exclusion]
    circles = [{"circle": {"center": list(c), "radius": r}, "inclusion": inc, "version": 1}
               for c, r, inc in zones.circles]
    item = {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
            "doJumpId": 1, "params": [0, 0, 0, 0, goal.lat_deg, goal.lon_deg, 0]}
    return {"fileType": "Plan", "version": 1, "groundStation": "rover-nfs benchmark",
            "mission": {"version": 2, "firmwareType": 3, "vehicleType": 10,
                        "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m],
                        "items": [item], "cruiseSpeed": 5, "hoverSpeed": 5},
            "geoFence": {"version": 2, "polygons": polygons, "circles": circles},
            "rallyPoints": {"version": 2, "points": []}}


@dataclass
class Drive:
    name: str
    record: list[tuple[Fix, bool]]  # each fix, and whether armed in AUTO then
    route: list[tuple[float, float]] | None = None  # the waypoints uploaded, when known


def measure(drive: Drive, frame: LocalFrame, zones: Zones, goal: tuple[float, float],
            ) -> dict[str, object]:
    """Length, time, closest approach to each zone, breaches, from armed in AUTO to 2 m from
    the goal."""
    fixes = [f for f, _ in drive.record]
    local = [_xy(frame, f.lat_deg, f.lon_deg) for f in fixes]
    goal_xy = _xy(frame, *goal)
    first = next((i for i, (_, on) in enumerate(drive.record) if on), None)
    if first is None:
        raise SystemExit(f"{drive.name}: never armed in AUTO")
    last = next((i for i in range(first, len(local)) if math.dist(local[i], goal_xy) <= ARRIVED_M),
                None)
    if last is None:
        raise SystemExit(f"{drive.name}: never came within {ARRIVED_M:g} m of the waypoint")
    track = local[first:last + 1]
    shapes: list[tuple[str, Polygon | None, tuple[tuple[float, float], float] | None, bool]] = []

    def poly(points: list[tuple[float, float]]) -> Polygon:
        return Polygon([_xy(frame, la, lo) for la, lo in points])

    for i, p in enumerate(zones.inclusion):
        shapes.append((f"inclusion polygon {i + 1}", poly(p), None, True))
    for i, p in enumerate(zones.exclusion):
        shapes.append((f"exclusion polygon {i + 1}", poly(p), None, False))
    for i, (c, r, inc) in enumerate(zones.circles):
        shapes.append((f"{'inclusion' if inc else 'exclusion'} circle {i + 1}", None,
                       (_xy(frame, *c), r), inc))
    closest: dict[str, float] = {}
    breaches = 0
    line = LineString(track)
    for name, polygon, circle, inclusion in shapes:
        if polygon is not None:
            closest[name] = line.distance(polygon.exterior)
            inside = [polygon.contains(Point(p)) for p in track]
        else:
            assert circle is not None
            centre, radius = circle
            # the true circle: the track's closest approach to the centre, less the radius
            gap = line.distance(Point(centre))
            far = max(math.dist(p, centre) for p in track)
            closest[name] = radius - far if inclusion else gap - radius
            inside = [math.dist(p, centre) < radius for p in track]
        breaches += sum(not i for i in inside) if inclusion else sum(inside)
    predicted = ""
    if drive.route:
        # The model, from where the vehicle was when it started (the route's start is the map's).
        prediction = predict_route([track[0], *drive.route], driving_params())
        arrival_s = next(s.time_s for s in prediction.track
                         if math.dist((s.x_m, s.y_m), drive.route[-1]) <= ARRIVED_M)
        predicted = f"{arrival_s:.1f} s"
    return {"side": drive.name, "driven_m": line.length, "predicted": predicted,
            "time_s": fixes[last].time_s - fixes[first].time_s,
            "closest_m": closest, "breaches": breaches}


def driving_params() -> DrivingParams:
    """The vehicle's parameters as SITL boots with them: ArduPilot's defaults and the
    ``$ARDUPILOT_SITL_DEFAULTS`` files (name value lines)."""
    values: dict[str, float] = {}
    for path in os.environ.get("ARDUPILOT_SITL_DEFAULTS", "").split(","):
        if path:
            for line in Path(path).read_text(encoding="utf-8").splitlines():
                fields = line.split()
                if len(fields) >= 2 and not fields[0].startswith("#"):
                    values[fields[0]] = float(fields[1])
    return DrivingParams.from_params(values)


def _xy(frame: LocalFrame, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    x, y = frame.to_local(lat_deg, lon_deg)
    return float(x), float(y)


def watch(station: Station, done: Callable[[], bool], timeout_s: float) -> None:
    """Let the station record until ``done()`` or the timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not done():
        station.recv(["GLOBAL_POSITION_INT"], 1.0)
    if not done():
        raise SystemExit(f"not done in {timeout_s:g} s: {station.texts[-5:]}")


def ardupilot_side(args: argparse.Namespace, fence: list[WplRow], mission: list[WplRow],
                   goal: tuple[float, float], frame: LocalFrame) -> Drive:
    with tempfile.TemporaryDirectory(prefix="oa-compare-") as tmp:
        extra = Path(tmp) / "oa.parm"
        extra.write_text("".join(f"{k} {v}\n" for k, v in OA_PARAMS.items()), encoding="utf-8")
        config = sitl_config(START, args.speedup, Path(tmp))
        config = replace(config, defaults=(*config.defaults, extra))
        with ArduPilotSitl(config) as sitl:
            station = Station(sitl.endpoint)
            try:
                station.stream_positions(20.0)
                station.wait_fix()
                station.upload([(r.command, r.lat_deg, r.lon_deg, r.params) for r in fence],
                               mission_type=1)
                station.upload([(r.command, r.lat_deg, r.lon_deg, r.params) for r in mission])
                for name, value in OA_PARAMS.items():
                    got = station.get_param(name)
                    if got is None or not math.isclose(got, value):
                        raise SystemExit(f"{name} is {got}, not {value}, after boot")
                drive = Drive("ArduPilot Dijkstra (OA_TYPE 2)", [])
                station.recording = drive.record
                station.conn.mav.mission_set_current_send(1, 1, 1)
                station.set_mode(ROVER_AUTO)
                station.arm()
                station.set_param("FENCE_ENABLE", 1)
                log("ArduPilot: armed in AUTO")
                goal_xy = _xy(frame, *goal)

                def arrived() -> bool:
                    f = station.last_fix
                    return f is not None and math.dist(_xy(frame, f.lat_deg, f.lon_deg),
                                                       goal_xy) <= ARRIVED_M

                watch(station, arrived, 900.0)
                log(f"ArduPilot said: {station.texts[-5:]}")
                return drive
            finally:
                station.close()


def rover_nfs_side(args: argparse.Namespace, plan_path: Path, goal: tuple[float, float],
                   frame: LocalFrame) -> tuple[Drive, str]:
    with tempfile.TemporaryDirectory(prefix="oa-compare-") as tmp:
        config = sitl_config(START, args.speedup, Path(tmp))
        with ArduPilotSitl(config) as sitl:
            watcher = Station(f"tcp:127.0.0.1:{SERIAL1_PORT}")
            try:
                watcher.stream_positions(20.0)
                record = Path(tmp) / "record"
                command = [str(Path(sys.executable).with_name("rover-nfs")), "run", str(plan_path),
                           "--connect", sitl.endpoint, "--clearance", f"{args.clearance:g}",
                           "--record", str(record), "--ready-timeout", "300",
                           "--timeout", "60", "--corners", args.corners]
                log(" ".join(command))
                process = subprocess.Popen(command, stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, text=True)
                drive = Drive(f"rover-nfs run --clearance {args.clearance:g} --corners "
                              f"{args.corners}", [])
                watcher.recording = drive.record
                watch(watcher, lambda: process.poll() is not None, 1200.0)
                out, _ = process.communicate(timeout=60)
                summary = record / "summary.json"
                outcome = "no summary"
                if summary.is_file():
                    data = json.loads(summary.read_text(encoding="utf-8"))
                    outcome = f"outcome {data.get('outcome')}"
                uploaded = record / "mission.waypoints"
                if uploaded.is_file():
                    items = loads_waypoints(uploaded.read_text(encoding="utf-8")).items
                    drive.route = [_xy(frame, i.lat_deg, i.lon_deg) for i in items[1:]
                                   if i.command == Command.NAV_WAYPOINT]
                return drive, f"exit {process.returncode}, {outcome}\n{out[-1500:]}"
            finally:
                watcher.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ardupilot", type=Path, help="the ArduPilot checkout")
    parser.add_argument("--clearance", type=float, default=2.5)
    parser.add_argument("--corners", choices=["placed", "wide"], default="placed")
    parser.add_argument("--speedup", type=float, default=10.0)
    parser.add_argument("--side", choices=["both", "ardupilot", "rover-nfs"], default="both")
    parser.add_argument("--repeats", type=int, default=1, help="runs of each side")
    args = parser.parse_args(argv)
    tree = args.ardupilot
    if tree is None:
        binary = os.environ.get(ARDUPILOT_BIN_ENV)
        if not binary:
            raise SystemExit(f"set {ARDUPILOT_BIN_ENV} or --ardupilot")
        tree = Path(binary).resolve().parents[3]
    fence = read_wpl(tree / SCENARIO / "rover-path-planning-fence.txt")
    mission = read_wpl(tree / SCENARIO / "rover-path-planning-mission.txt")
    zones = fence_zones(fence)
    goal_row = [r for r in mission[1:] if r.command == 16][-1]
    goal = (goal_row.lat_deg, goal_row.lon_deg)
    frame = LocalFrame(GeoOrigin(START[0], START[1], START[2]))
    print(describe())
    results = []
    with tempfile.TemporaryDirectory(prefix="oa-compare-") as tmp:
        plan_path = Path(tmp) / "PolyFenceObjectAvoidanceAuto.plan"
        plan_path.write_text(json.dumps(fence_plan(zones, mission)), encoding="utf-8")
        for _ in range(args.repeats):
            if args.side in ("both", "ardupilot"):
                results.append(measure(ardupilot_side(args, fence, mission, goal, frame), frame,
                                       zones, goal))
            if args.side in ("both", "rover-nfs"):
                drive, said = rover_nfs_side(args, plan_path, goal, frame)
                print(f"rover-nfs run: {said}")
                results.append(measure(drive, frame, zones, goal))
    names = list(results[0]["closest_m"])  # type: ignore[call-overload]
    print(f"\nSITL SPEEDUP {args.speedup:g}; time from armed in AUTO to within {ARRIVED_M:g} m "
          "of the waypoint; closest approach to each zone (the circle as a circle)")
    print("| | driven | time | " + " | ".join(names) + " | breaches | model's time |")
    print("|---|---:|---:|" + "---:|" * len(names) + "---:|---:|")
    for r in results:
        closest = r["closest_m"]
        assert isinstance(closest, dict)
        print(f"| {r['side']} | {r['driven_m']:.1f} m | {r['time_s']:.1f} s | "
              + " | ".join(f"{closest[n]:.2f} m" for n in names)
              + f" | {r['breaches']} | {r['predicted'] or '-'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
