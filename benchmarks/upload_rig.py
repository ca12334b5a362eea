"""What the upload benchmarks share: the simulated rover in a child process, and the missions.

Timing runs need the rover out of our interpreter (its loop thread would share our GIL), so it
runs in a child told its configuration as JSON. The child prints its endpoint, then answers
one line on its stdin, ``stored``, with the mission it stores (``rover.state.mission_items``),
so that a benchmark can check an upload on the vehicle itself, not through the link; it stops
when its stdin closes.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from rover_nfs.mission import Frame, Mission, MissionItem
from sitl.mission_items import StoredItem

HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M = -35.363262, 149.165237, 584.0

_ROVER_CHILD = """
import dataclasses, json, sys
from sitl import FaultConfig, SimulatedRover, SitlConfig
options = json.loads(sys.argv[1])
config = SitlConfig(listen=["tcp:127.0.0.1:0"], speedup=1.0, boot_s=0.0, ekf_delay_s=0.0,
                    mission_capacity_items=options["capacity"], ftp=options["ftp"],
                    faults=FaultConfig(**options["faults"]))
with SimulatedRover(config) as rover:
    print(rover.endpoints[0], flush=True)
    for line in sys.stdin:
        if line.strip() == "stored":
            items = [dataclasses.astuple(item) for item in rover.state.mission_items]
            print(json.dumps(items), flush=True)
"""


def flight_plan(n_items: int, variant: int = 0) -> Mission:
    """Home plus waypoints along a line, ``n_items`` in all; each ``variant`` a little apart
    (so that each of a series of uploads changes what the vehicle stores)."""
    home = MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=HOME_LAT_DEG,
                       lon_deg=HOME_LON_DEG, alt_m=HOME_ALT_M)
    north_deg = 1e-6 * variant
    waypoints = (MissionItem.waypoint(HOME_LAT_DEG + north_deg + 1.3e-5 * i,
                                      HOME_LON_DEG + 7e-6 * i, 0.0)
                 for i in range(1, n_items))
    return Mission((home, *waypoints), home_seq0=True)


@dataclasses.dataclass
class RoverChild:
    """A running child rover: its ``tcp:`` URL, and a way to ask what it stores."""

    url: str
    process: subprocess.Popen[str]

    def stored_items(self) -> tuple[StoredItem, ...]:
        """The mission the rover stores now, as it keeps it (independent of any link)."""
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write("stored\n")
        self.process.stdin.flush()
        rows = json.loads(self.process.stdout.readline())
        return tuple(StoredItem(row[0], row[1], tuple(row[2]), *row[3:]) for row in rows)


@contextmanager
def rover_child(*, capacity: int = 1000, ftp: bool = True,
                **faults: Any) -> Iterator[RoverChild]:
    """A simulated rover in a child process (``faults``: :class:`sitl.FaultConfig` fields,
    e.g. ``baud=57600`` or ``loss=0.2, dup=0.05, seed=1``); always stops it."""
    options = {"capacity": capacity, "ftp": ftp, "faults": faults}
    child = subprocess.Popen([sys.executable, "-c", _ROVER_CHILD, json.dumps(options)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None
        url = child.stdout.readline().strip()
        if not url.startswith("tcp:"):
            raise RuntimeError(f"the simulated rover did not start (said {url!r})")
        yield RoverChild(url, child)
    finally:
        if child.stdin is not None:
            child.stdin.close()
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait(timeout=5)
        if child.stdout is not None:
            child.stdout.close()
