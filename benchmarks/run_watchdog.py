"""How long a run takes to notice that it is over: a stalled rover, and an end of mission whose
messages were lost.

Each trial is a whole run (``FieldRun``: plan, upload, ready, first item, arm, AUTO, follow) on
the example field against the simulated rover over loopback TCP, one rover per trial:

- **stall**: once the rover drives in AUTO (two waypoints reached), its wheels are blocked
  (``SimulatedRover.set_wheels_blocked``): the autopilot carries on, the rover stands still.
  Noticed = the run's verdict (``RunFailed`` of kind NO_PROGRESS, the vehicle in HOLD) less the
  moment the wheels were blocked. The bound is ``stall_timeout_s`` after the last progress
  (a fall of ``progress_min_m`` in the distance left), plus the HOLD being confirmed.
- **lost end**: once the rover drives its last leg, its ``MISSION_ITEM_REACHED`` and
  ``STATUSTEXT`` never reach the ground (``SimulatedRover.set_drop_types``), and with
  ``+ MISSION_CURRENT`` neither does any mission report: the end can only be seen in the
  position. Noticed = the run's ``MissionComplete`` less the moment the rover itself
  finished its mission (``rover.state.mission_complete``, polled every 2 ms, the figures'
  resolution). Bounds: the 1 Hz ``MISSION_CURRENT`` stream (sent at once on change), or
  ``retry_interval_s`` (1 s) stopped within ``WP_RADIUS`` of the goal, at 5 Hz positions.
- the same with 30 % of all other packets lost both ways (seeded).

The rover runs at ``--speedup`` (default 5) times real time; the run's own bounds are wall
time, so the figures are what a user waits. Usage: ``python benchmarks/run_watchdog.py
[--trials N] [--speedup X] [--stall-timeout S] [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from machine import describe

from rover_nfs.errors import ErrorKind
from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.run import FieldRun, RunConfig, RunResult
from sitl import FaultConfig, SimulatedRover, SitlConfig

AUTO = 10


@dataclass(frozen=True)
class Scenario:
    name: str
    #: Message types lost from the moment the rover starts its last leg.
    lost_on_last_leg: frozenset[str]
    loss: float
    stall: bool
    bound: str


_END = frozenset({"MISSION_ITEM_REACHED", "STATUSTEXT"})
SCENARIOS = (
    Scenario("stall", frozenset(), 0.0, True, "stall_timeout_s after the last progress"),
    Scenario("stall, 30% loss", frozenset(), 0.3, True, "stall_timeout_s after the last progress"),
    Scenario("lost end: last REACHED, STATUSTEXT", _END, 0.0, False,
             "MISSION_CURRENT complete (sent on change, 1 Hz stream)"),
    Scenario("lost end: + MISSION_CURRENT", _END | {"MISSION_CURRENT"}, 0.0, False,
             "1 s within WP_RADIUS of the goal (5 Hz positions)"),
    Scenario("lost end: last REACHED, STATUSTEXT, 30% loss", _END, 0.3, False,
             "the first MISSION_CURRENT complete to get through, or the position"),
)


#: How often the rover's own state is looked at: the resolution of the figures.
POLL_S = 0.002


def _watch(rover: SimulatedRover, until: Callable[[], bool], stop: threading.Event,
           on_event: Callable[[], None]) -> None:
    while not stop.is_set():
        if until():
            on_event()
            return
        time.sleep(POLL_S)


def trial(scenario: Scenario, *, seed: int, speedup: float, config: RunConfig) -> float:
    """Seconds from the event (wheels blocked, mission finished on board) to the verdict."""
    map_ = load_example("field")
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    faults = FaultConfig(loss=scenario.loss, seed=seed)
    rover = SimulatedRover(SitlConfig(
        listen=("tcp:127.0.0.1:0",), home=(float(lat), float(lon), map_.origin.alt_m, 0.0),
        speedup=speedup, ekf_delay_s=2.0, field_map=map_, params={"WP_RADIUS": 1.0},
        faults=faults))
    happened: list[float] = []
    stop = threading.Event()
    with rover:
        if scenario.stall:
            def blocked() -> None:
                rover.set_wheels_blocked(True)
                happened.append(time.monotonic())

            def driving() -> bool:
                s = rover.state
                return s.mode == AUTO and len(s.reached) >= 2 and s.speed_m_s > 0.5

            watcher = threading.Thread(target=_watch, args=(rover, driving, stop, blocked))
        else:
            def on_last_leg() -> bool:
                s = rover.state
                if s.mission_complete:
                    happened.append(time.monotonic())
                    return True
                if s.mission_running and s.mission_current == len(s.mission_items) - 1:
                    rover.set_drop_types(scenario.lost_on_last_leg)
                return False

            watcher = threading.Thread(target=_watch, args=(
                rover, on_last_leg, stop, lambda: None))
        watcher.start()
        try:
            link = connect(rover.endpoints[0], timeout_s=30.0)
            with FieldRun(link, map_, clearance_m=1.0, run_config=config) as run:
                run.plan()
                run.upload()
                result: RunResult = run.start()
            ended = time.monotonic()
            watcher.join(timeout=2.0)  # a verdict may come before the poll sees the event
        finally:
            stop.set()
            watcher.join(timeout=5)
    expected = "failed" if scenario.stall else "complete"
    if result.outcome != expected or not happened:
        raise RuntimeError(f"{scenario.name}: run ended {result!r}, expected {expected}")
    if scenario.stall and result.kind is not ErrorKind.NO_PROGRESS:
        raise RuntimeError(f"{scenario.name}: ended as {result.kind}, expected no progress")
    # The verdict can be seen a poll before the rover's own state shows the event: that is 0.
    return max(ended - happened[0], 0.0)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5, help="runs per scenario (default 5)")
    parser.add_argument("--speedup", type=float, default=5.0,
                        help="simulated rover speed-up (default 5)")
    parser.add_argument("--stall-timeout", type=float, default=RunConfig().stall_timeout_s,
                        help=f"the run's stall bound (default {RunConfig().stall_timeout_s:g})")
    parser.add_argument("--quick", action="store_true",
                        help="one trial per scenario, 2 s stall bound (a smoke run)")
    args = parser.parse_args(argv)
    trials = 1 if args.quick else args.trials
    stall_timeout_s = 2.0 if args.quick else args.stall_timeout
    config = RunConfig(stall_timeout_s=stall_timeout_s, link_timeout_s=8.0)
    print(describe())
    print(f"simulated rover at speed-up {args.speedup:g}, {trials} trial(s) a scenario; run "
          f"bounds: stall_timeout_s {config.stall_timeout_s:g}, progress_min_m "
          f"{config.progress_min_m:g}, stall_speed_m_s {config.stall_speed_m_s:g}, "
          f"retry_interval_s {config.retry_interval_s:g}")
    print()
    print("| scenario | decided by | noticed after, median s | max s |")
    print("|---|---|---:|---:|")
    for scenario in SCENARIOS:
        noticed = [trial(scenario, seed=seed, speedup=args.speedup, config=config)
                   for seed in range(trials)]
        print(f"| {scenario.name} | {scenario.bound} | {statistics.median(noticed):.2f} | "
              f"{max(noticed):.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
