#!/usr/bin/env python3
"""A field run script: copy it, edit the settings below, run it beside the rover.

It connects to the rover, checks that it stands on MAP clear of its obstacles, plans a route
from there to GOAL around the obstacles, uploads the mission (and the map as a geofence),
verifies it by read-back, sets the mission's first item, arms, switches to AUTO, follows the
rover to the goal, and writes a run record. Ctrl-C, a stall or a lost link puts the rover in
HOLD. Run it again and again: each run starts its own mission from the first item. Everything
it does is also ``rover-nfs run``; a script lets you add your own steps (a second goal, a photo
at the end, a log line to your own system).

Try it against the simulated rover first:

    rover-nfs sitl --map paddock.json &          # serves tcp:127.0.0.1:5760
    python examples/field_run.py --connect tcp:127.0.0.1:5760
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime

from rover_nfs import RoverNfsError, load_map
from rover_nfs.cli.exit_codes import exit_code_for
from rover_nfs.run import FieldRun
from rover_nfs.run.sequencer import Event

# --- settings: edit these ------------------------------------------------------------------
#: The telemetry radio on the rover's TELEM port (SiK radios default to 57600 baud). Over
#: Wi-Fi or a companion computer use e.g. "udp:0.0.0.0:14550"; for SITL "tcp:127.0.0.1:5760".
CONNECT = "/dev/ttyUSB0,57600"
#: The map of the field: local JSON, GeoJSON or a QGroundControl .plan geofence, with an origin.
MAP = "paddock.json"
#: Where to drive, in the map's metres (x east, y north); None: the map's own goal.
GOAL: tuple[float, float] | None = None
#: Metres the rover's centre keeps from every obstacle: half its width plus a margin.
CLEARANCE_M = 1.5
#: Driving speed (None: the rover's WP_SPEED).
SPEED_M_S: float | None = 1.5
#: Upload the map as a geofence too (exclusion zones around the obstacles) and enable it.
FENCE = True
#: "hold": a fence breach stops the rover (FENCE_ACTION 2 for the run, put back at the end)
#: instead of RTL's straight line home, which can cross an obstacle; "keep": the rover's own.
FENCE_ACTION = "hold"
#: MAVLink 2 signing: a key file (32 bytes, or 64 hex digits) or a passphrase; None: unsigned.
SIGNING_KEY: str | None = None
# -----------------------------------------------------------------------------------------


def report(event: Event) -> None:
    print(f"{datetime.now():%H:%M:%S}  {event}")


def main() -> int:
    parser = argparse.ArgumentParser(description="Drive the rover across the field.")
    parser.add_argument("--connect", default=CONNECT, help=f"link (default {CONNECT})")
    parser.add_argument("--map", default=MAP, help=f"map file (default {MAP})")
    args = parser.parse_args()
    try:
        field = load_map(args.map)
        with FieldRun.connect(args.connect, field, clearance_m=CLEARANCE_M,
                              speed_m_s=SPEED_M_S, fence=FENCE, fence_action=FENCE_ACTION,
                              signing_key=SIGNING_KEY) as run:
            print(f"connected: {run.link.vehicle.describe()}")
            warning = run.link.signing_warning()
            if warning:
                print(f"warning: {warning}")
            route = run.plan(goal=GOAL)
            print(f"route: {route.length_m:.1f} m, {len(route.points) - 2} corners "
                  f"(planned with {run.planning_clearance_m:g} m clearance)")
            for line in run.run_safety.describe():  # the fence, failsafes, home, rally points
                print(line)
            for upload in run.upload():
                print(f"upload: {upload.summary}")
            result = run.start(on_event=report)
            record = f"run-{datetime.now():%Y%m%d-%H%M%S}"
            run.write_record(record, result)
            print(f"{result}; record in {record}/")
            return 0 if result.outcome == "complete" else exit_code_for(result.kind)
    except RoverNfsError as error:
        print(f"error: {error}", file=sys.stderr)
        return exit_code_for(error.kind)


if __name__ == "__main__":
    sys.exit(main())
