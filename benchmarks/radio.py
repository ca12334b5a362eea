"""A field run over a serial radio link, and how soon a replugged radio is back.

1. ``run --fence`` of ``example:field`` through a pseudo-terminal paced at 57600 baud, as a SiK
   telemetry radio (5760 bytes/s each way), the simulated rover at real time (``--speedup``
   to change): connect (first heartbeat), plan, upload mission and fence (each verified by
   read-back) and ``FENCE_ENABLE``, then ready, arm, AUTO and drive to the goal. Timed on the
   wall clock: the upload step and the whole run.
2. The radio unplugged (the pty closed: its device disappears) and plugged in again after
   ``--outage`` seconds (plus up to one look's interval), ``--replug-trials`` times on one
   connection: the time from the device being back to the link having reopened it, and to the
   vehicle's first heartbeat through it.

Usage: ``python benchmarks/radio.py [--speedup X] [--replug-trials N] [--outage S] [--no-run]``.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from machine import describe

from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.link.connection import SERIAL_REOPEN_INTERVAL_S, SerialConnection
from rover_nfs.maps.model import Map
from rover_nfs.protocol.codec import Message
from rover_nfs.run import FieldRun
from sitl import SimulatedRover, SitlConfig

BAUD = 57600


def rover_config(map_: Map, speedup: float, link: str) -> SitlConfig:
    """The demo's rover for ``map_`` (home at its start) on a pty paced at :data:`BAUD`."""
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    return SitlConfig(listen=(f"pty:{BAUD}:{link}",),
                      home=(float(lat), float(lon), map_.origin.alt_m, 0.0),
                      speedup=speedup, field_map=map_, params={"WP_RADIUS": 1.0})


def field_run(speedup: float, workdir: Path) -> str:
    """One ``run --fence`` of example:field over the paced pty; its figures as a line."""
    map_ = load_example("field")
    with SimulatedRover(rover_config(map_, speedup, str(workdir / "radio"))) as rover:
        started = time.perf_counter()
        link = connect(rover.endpoints[0], timeout_s=30.0)
        connected_s = time.perf_counter() - started
        # HOLD on a breach (run --fence --fence-action hold): RTL from the field crosses crates.
        with FieldRun(link, map_, clearance_m=1.0, fence=True, fence_action="hold") as run:
            run.plan()
            upload_started = time.perf_counter()
            reports = run.upload()
            upload_s = time.perf_counter() - upload_started
            result = run.start()
        total_s = time.perf_counter() - started
        state = rover.state
    assert result.outcome == "complete", result
    assert all(report.verified for report in reports) and not state.collisions
    parts = ", ".join(f"{r.mission_type.name.lower()} {r.item_count} items {r.elapsed_s:.2f} s "
                      f"({r.transfer})" for r in reports)
    return (f"run --fence example:field over a pty at {BAUD} baud, rover at {speedup:g}x: "
            f"heartbeat after {connected_s:.2f} s, upload step {upload_s:.2f} s ({parts}), "
            f"driving {result.driving_s:.1f} s, whole run {total_s:.1f} s")


def replugs(trials: int, outage_s: float, workdir: Path) -> str:
    """``trials`` outages on one connection; the times back, as a line."""
    map_ = load_example("field")
    reopened, heartbeat = [], []
    rng = random.Random(1)
    with SimulatedRover(rover_config(map_, 1.0, str(workdir / "radio"))) as rover, \
            connect(rover.endpoints[0], timeout_s=30.0) as link:
        connection = link.connection
        assert isinstance(connection, SerialConnection)
        for _ in range(trials):
            rover.unplug()
            _listen(connection, 5.0, until=lambda _message: connection.lost)
            # The link's loop goes on meanwhile, as in a run; the outage's length varies by up
            # to one look's interval, so that the device returns at any point between two.
            _listen(connection, outage_s + rng.uniform(0.0, SERIAL_REOPEN_INTERVAL_S))
            rover.replug()
            back = time.monotonic()
            _listen(connection, 5.0, until=lambda _message: not connection.lost)
            reopened.append(time.monotonic() - back)
            _listen(connection, 5.0, until=lambda message: message is not None
                    and message.get_type() == "HEARTBEAT" and message.get_srcSystem() == 1)
            heartbeat.append(time.monotonic() - back)
    return (f"radio replugged after {outage_s:g}-{outage_s + SERIAL_REOPEN_INTERVAL_S:g} s, "
            f"{trials} times: link reopened after median "
            f"{statistics.median(reopened):.3f} s (max {max(reopened):.3f}), the vehicle's "
            f"first heartbeat through it after median {statistics.median(heartbeat):.3f} s "
            f"(max {max(heartbeat):.3f}; it sends one a second)")


def _listen(connection: SerialConnection, seconds: float,
            until: Callable[[Message | None], bool] | None = None) -> None:
    """Receive for ``seconds``, or until ``until(message)`` (TimeoutError if it never is)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        message = connection.receive(connection.clock() + 0.02)
        if until is not None and until(message):
            return
    if until is not None:
        raise TimeoutError(f"the link did not change within {seconds:g} s")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speedup", type=float, default=1.0,
                        help="the rover's simulated seconds per second for the run (default 1)")
    parser.add_argument("--replug-trials", type=int, default=10, help="outages (default 10)")
    parser.add_argument("--outage", type=float, default=1.0,
                        help="seconds the radio stays unplugged (default 1)")
    parser.add_argument("--no-run", action="store_true", help="only the replug figures")
    args = parser.parse_args(argv)
    print(describe())
    with tempfile.TemporaryDirectory() as directory:
        if not args.no_run:
            print(field_run(args.speedup, Path(directory)), flush=True)
        print(replugs(args.replug_trials, args.outage, Path(directory)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
