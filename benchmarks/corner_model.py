"""The corner model (``rover_nfs.planning.corner_model``) against ArduPilot Rover SITL.

On one ArduPilot Rover SITL (``$ARDUPILOT_SITL_BIN``, parameters ``$ARDUPILOT_SITL_DEFAULTS``,
e.g. Tools/autotest/default_params/rover.parm: WP_SPEED 5, WP_RADIUS 3), the rover drives, each
from where the last ended and straight ahead at first:

- a zigzag with corners of 30°, 60°, 90° and 135° on legs long enough to reach the speed, at
  ``--speeds`` (WP_SPEED set before each);
- a drawn circle of ``--circle-radius`` as a 16-gon and as a 64-gon, at the first speed.

The track is recorded from GLOBAL_POSITION_INT at 20 Hz of vehicle time. Printed per corner:
the measured and predicted cut (the track's closest distance to the waypoint), the speed
there, and the time from the start (the first fix in AUTO) to that closest point; per
mission the time to the stop at the last waypoint (MISSION_ITEM_REACHED of the last item).
The prediction takes the vehicle's parameters as read from it (``DrivingParams.from_params``).

    ARDUPILOT_SITL_BIN=.../build/sitl/bin/ardurover \\
    ARDUPILOT_SITL_DEFAULTS=.../Tools/autotest/default_params/rover.parm \\
    LD_PRELOAD=.../bindlo.so flock /tmp/ardupilot-sitl.lock python benchmarks/corner_model.py
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from ardupilot_drive import ROVER_HOLD, Fix, Station, moved_s, sitl_config
from machine import describe

from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.planning.corner_model import DrivingParams, predict_route
from sitl.ardupilot import ArduPilotSitl

HOME = (-35.363261, 149.165230, 584.0, 0.0)
Point = tuple[float, float]


def zigzag(start: Point, heading_rad: float, turns_deg: Sequence[float], leg_m: float,
           ) -> list[Point]:
    """Start, then a leg straight ahead and one after each turn (alternating sides)."""
    points = [start]
    h = heading_rad
    x, y = start
    for k, turn in enumerate([0.0, *turns_deg]):
        h += math.radians(turn if k % 2 else -turn)
        x, y = x + leg_m * math.cos(h), y + leg_m * math.sin(h)
        points.append((x, y))
    return points


def polygon(start: Point, heading_rad: float, radius_m: float, sides: int) -> list[Point]:
    """Start, then round a regular ``sides``-gon once (back to its first vertex), its first
    vertex 5 m ahead and the polygon on the left."""
    first = (start[0] + 5.0 * math.cos(heading_rad), start[1] + 5.0 * math.sin(heading_rad))
    cx = first[0] - radius_m * math.sin(heading_rad)
    cy = first[1] + radius_m * math.cos(heading_rad)
    a0 = math.atan2(first[1] - cy, first[0] - cx)
    ring = [(cx + radius_m * math.cos(a0 + 2 * math.pi * k / sides),
             cy + radius_m * math.sin(a0 + 2 * math.pi * k / sides)) for k in range(sides + 1)]
    return [start, *ring]


def _point_segment_m(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = dx * dx + dy * dy
    t = 0.0 if n == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / n))
    return math.dist(p, (a[0] + t * dx, a[1] + t * dy))


def measured_corners(route: Sequence[Point], track: Sequence[Point]) -> list[tuple[float, int]]:
    """Per interior waypoint, the track's closest distance to it and the sample index there;
    each searched from the last corner's sample on, over the legs either side of it."""
    out: list[tuple[float, int]] = []
    begin = 0
    for k in range(1, len(route) - 1):
        reach = math.dist(route[k - 1], route[k]) + 0.5 * math.dist(route[k], route[k + 1])
        along, end = 0.0, begin
        while end + 1 < len(track) and along <= reach + 2.0:
            along += math.dist(track[end], track[end + 1])
            end += 1
        best = min(range(begin, max(end, begin + 1)),
                   key=lambda i: _point_segment_m(route[k], track[i], track[min(i + 1, end)]))
        out.append((_point_segment_m(route[k], track[best], track[min(best + 1, end)]), best))
        begin = best
    return out


def wide_m(route: Sequence[Point], track: Sequence[Point], corners: list[tuple[float, int]],
           ) -> list[float]:
    """Per interior waypoint, how far the track swings out beyond the next leg on the outside
    of the turn (0 if it does not), between its closest points to this corner and the next."""
    out: list[float] = []
    for k in range(1, len(route) - 1):
        (ax, ay), (bx, by), (cx, cy) = route[k - 1], route[k], route[k + 1]
        length = math.dist(route[k], route[k + 1])
        wx, wy = (cx - bx) / length, (cy - by) / length
        left = (bx - ax) * wy - (by - ay) * wx > 0  # a left turn: the outside is to the right
        begin = corners[k - 1][1]
        end = corners[k][1] if k < len(corners) else len(track) - 1
        worst = 0.0
        for x, y in track[begin:end + 1]:
            along = (x - bx) * wx + (y - by) * wy
            lateral = wx * (y - by) - wy * (x - bx)  # to the left of the leg
            if 0.0 <= along <= 0.5 * length:  # the next corner's cut is not this one's
                worst = max(worst, -lateral if left else lateral)
        out.append(worst)
    return out


def read_params(station: Station) -> DrivingParams:
    values = {}
    for name in DrivingParams.NAMES:
        value = station.get_param(name)
        if value is not None:
            values[name] = value
    return DrivingParams.from_params(values)


def run_mission(station: Station, frame: LocalFrame, name: str, route: list[Point],
                rows: list[str], save: Path | None = None) -> None:
    params = read_params(station)
    items = [(16, *frame_point(frame, route[0]), (0.0, 0.0, 0.0, 0.0))]
    items += [(16, *frame_point(frame, p), (0.0, 0.0, 0.0, 0.0)) for p in route[1:]]
    station.upload(items)
    last_seq = len(items) - 1
    fixes = station.drive(lambda fix, reached: reached >= last_seq and fix.speed_m_s < 0.2,
                          timeout_s=900.0)
    station.set_mode(ROVER_HOLD)
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        (save / (re.sub(r"[^A-Za-z0-9]+", "_", name) + ".json")).write_text(json.dumps(
            {"route": route, "params": dataclasses.asdict(params),
             "fixes": [dataclasses.astuple(f) for f in fixes]}))
    track = [_local(frame, f) for f in fixes]
    prediction = predict_route(route, params)
    # Times on the prediction's clock, from the moment each is 0.5 m along.
    t0 = moved_s([f.time_s for f in fixes], track) - moved_s(
        [s.time_s for s in prediction.track], prediction.track_xy())
    measured = measured_corners(route, track)
    wide = wide_m(route, track, measured)
    predicted_xy = prediction.track_xy()
    wide_predicted = wide_m(route, predicted_xy, measured_corners(route, predicted_xy))
    reached_s = next((f.time_s for f in fixes if f.speed_m_s < 0.2 and f.time_s - t0 > 1.0
                      and math.dist(_local(frame, f), route[-1]) < params.wp_radius_m + 1.0),
                     fixes[-1].time_s) - t0
    print(f"\n{name}: WP_SPEED {params.wp_speed_m_s:g} m/s, WP_RADIUS {params.wp_radius_m:g} m, "
          f"accel {params.accel_m_s2:g} m/s², jerk {params.jerk_m_s3:g} m/s³; "
          f"{len(route) - 2} corners")
    print(f"{'corner':>6} {'turn':>7} | {'cut m':>6} {'pred':>6} | {'speed':>5} {'pred':>5} | "
          f"{'time s':>7} {'pred':>7} | {'wide m':>6} {'pred':>5}")
    for k, (cut, index) in enumerate(measured):
        p = prediction.corners[k]
        f = fixes[index]
        print(f"{k + 1:>6} {p.turn_deg:>6.1f}° | {cut:>6.2f} {p.cut_m:>6.2f} | "
              f"{f.speed_m_s:>5.2f} {p.speed_m_s:>5.2f} | {f.time_s - t0:>7.1f} {p.time_s:>7.1f} | "
              f"{wide[k]:>6.2f} {wide_predicted[k]:>5.2f}")
    cuts = [c for c, _ in measured]
    errors = [abs(c - p.cut_m) for c, p in zip(cuts, prediction.corners, strict=True)]
    print(f"  to the stop at the last waypoint: {reached_s:.1f} s, predicted "
          f"{prediction.time_s:.1f} s ({100 * (prediction.time_s / reached_s - 1):+.1f}%); "
          f"cut error: mean {sum(errors) / len(errors):.2f} m, max {max(errors):.2f} m")
    rows.append(f"| {name} | {len(cuts)} | {sum(errors) / len(errors):.2f} | {max(errors):.2f} "
                f"| {max(wide):.2f} | {reached_s:.1f} | {prediction.time_s:.1f} |")


def frame_point(frame: LocalFrame, p: Point) -> tuple[float, float]:
    lat, lon = frame.to_latlon(*p)
    return float(lat), float(lon)


def _local(frame: LocalFrame, fix: Fix) -> Point:
    x, y = frame.to_local(fix.lat_deg, fix.lon_deg)
    return float(x), float(y)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[5.0, 2.0])
    parser.add_argument("--turns", type=float, nargs="+", default=[30.0, 60.0, 90.0, 135.0])
    parser.add_argument("--circle-radius", type=float, default=20.0)
    parser.add_argument("--speedup", type=float, default=10.0)
    parser.add_argument("--save", type=Path, help="write each mission's route and fixes here")
    args = parser.parse_args(argv)
    print(describe())
    frame = LocalFrame(GeoOrigin(HOME[0], HOME[1], HOME[2]))
    rows: list[str] = []
    with ArduPilotSitl(sitl_config(HOME, args.speedup)) as sitl:
        station = Station(sitl.endpoint)
        try:
            station.stream_positions(20.0)
            station.wait_fix()
            station.set_mode(ROVER_HOLD)
            station.arm()
            for speed in args.speeds:
                station.set_param("WP_SPEED", speed)
                here = station.wait_fix()
                start = _local(frame, here)
                heading = _heading_rad(station)
                leg = max(25.0, 8.0 * speed)
                run_mission(station, frame, f"corners at {speed:g} m/s",
                            zigzag(start, heading, args.turns, leg), rows, args.save)
            station.set_param("WP_SPEED", args.speeds[0])
            for sides in (16, 64):
                start = _local(frame, station.wait_fix())
                run_mission(station, frame, f"circle r {args.circle_radius:g} m, {sides}-gon",
                            polygon(start, _heading_rad(station), args.circle_radius, sides),
                            rows, args.save)
        finally:
            station.close()
    print("\n| mission | corners | mean cut error m | max cut error m | widest m | driven s "
          "| predicted s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print("\n".join(rows))
    return 0


def _heading_rad(station: Station) -> float:
    """The vehicle's heading as a direction in the local frame (x east, y north)."""
    msg = station.recv(["GLOBAL_POSITION_INT"], 5.0)
    hdg_deg = msg.hdg / 100.0 if msg is not None and msg.hdg != 65535 else 0.0
    return math.radians(90.0 - hdg_deg)


if __name__ == "__main__":
    raise SystemExit(main())
