"""How long ``rover-nfs run --fence`` takes to put its mission and fence on the vehicle, proven,
through a lossy radio: the upload step of a field run on the demo's 30-obstacle field.

Each trial starts a fresh simulated rover (real time, home at the map's start) behind a link
that loses 20% of packets each way and duplicates 5% (``FaultConfig(loss=0.2, dup=0.05)``, a
seed per trial), connects, plans (not timed) and times ``FieldRun(..., fence=True).upload()``:
the mission, the fence (the obstacles inflated by the clearance, as polygons) and
``FENCE_ENABLE``, each upload verified (by MAVFTP: write and read-back; by the mission
protocol: ``verify=True``). The two transfers alternate which goes first within a trial
seed. Driving the rover is not part of this figure. Target: fence and mission verified in
under 10 s by ``--transfer auto`` (MAVFTP on this vehicle).

Usage: ``python benchmarks/run_fence_lossy.py [--trials N] [--mission-trials N] [--map NAME]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

from machine import describe

from rover_nfs.examples import load_example
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import connect
from rover_nfs.maps.model import Map
from rover_nfs.run import FieldRun
from sitl import FaultConfig, SimulatedRover, SitlConfig

TARGET_S = 10.0
DEFAULT_LOSS, DEFAULT_DUP = 0.2, 0.05


@dataclass
class Trial:
    """One upload step: its wall time, and each upload's items, transfer and own time."""

    transfer: str
    seed: int
    seconds: float
    uploads: list[tuple[str, int, str, float]]  #: (list, items, transfer, elapsed s)


def rover_config(map_: Map, faults: FaultConfig) -> SitlConfig:
    """The demo's rover for ``map_`` (home at its start), at real time behind ``faults``."""
    assert map_.origin is not None and map_.start is not None
    lat, lon = LocalFrame(map_.origin).to_latlon(*map_.start)
    return SitlConfig(listen=("tcp:127.0.0.1:0",),
                      home=(float(lat), float(lon), map_.origin.alt_m, 0.0),
                      speedup=1.0, field_map=map_, params={"WP_RADIUS": 1.0},
                      faults=faults)


def trial(map_: Map, transfer: str, faults: FaultConfig) -> Trial:
    """Plan on a fresh rover, then time the run's verified upload of mission and fence."""
    with SimulatedRover(rover_config(map_, faults)) as rover:
        link = connect(rover.endpoints[0], timeout_s=30.0)
        # force: the paper map's RTL lines cross its obstacles with FENCE_ACTION 1, which the
        # run refuses; the check is not the upload timed here (made before the clock starts).
        with FieldRun(link, map_, clearance_m=1.0, fence=True, transfer=transfer,
                      force=True) as run:
            run.plan()
            run.check_safety()
            started = time.perf_counter()
            reports = run.upload()
            seconds = time.perf_counter() - started
    uploads = [(report.mission_type.name.lower(), report.item_count, report.transfer,
                report.elapsed_s) for report in reports]
    assert all(report.verified for report in reports), reports
    return Trial(transfer, faults.seed, seconds, uploads)


def run_trials(map_: Map, trials: int, mission_trials: int,
               faults: FaultConfig) -> list[Trial]:
    """``trials`` with ``auto`` and ``mission_trials`` with the mission protocol, alternating
    which goes first (each its own rover; the same seed for both of a pair)."""
    results = []
    for seed in range(trials):
        transfers = ["auto"] + (["mission"] if seed < mission_trials else [])
        for transfer in transfers if seed % 2 == 0 else reversed(transfers):
            results.append(trial(map_, transfer, replace(faults, seed=seed)))
            print(f"  seed {seed}, {transfer}: {results[-1].seconds:.2f} s", flush=True)
    return results


def print_table(results: list[Trial], faults: FaultConfig) -> tuple[str, bool]:
    """One row per trial, the medians, and the verdict of the target (on the whole step, what
    a user waits: the two uploads, and before them the capability query that picks MAVFTP,
    after them setting FENCE_ENABLE)."""
    print("| --transfer | seed | mission (items, transfer, s) | fence (items, transfer, s) "
          "| uploads s | rest s | upload step s |")
    print("|---|---:|---|---|---:|---:|---:|")
    for t in results:
        parts = [f"{items}, {how}, {s:.3f}" for _, items, how, s in t.uploads]
        uploads_s = sum(s for *_, s in t.uploads)
        print(f"| {t.transfer} | {t.seed} | {' | '.join(parts)} | {uploads_s:.2f} | "
              f"{t.seconds - uploads_s:.2f} | {t.seconds:.2f} |")
    print("rest: the step less its two uploads (the AUTOPILOT_VERSION query of --transfer auto, "
          "FENCE_ENABLE set and confirmed), through the same loss")
    print()
    for transfer in ("auto", "mission"):
        times = [t.seconds for t in results if t.transfer == transfer]
        if times:
            print(f"{transfer}: median {statistics.median(times):.2f} s, max {max(times):.2f} s "
                  f"over {len(times)} trial(s)")
    auto = [t.seconds for t in results if t.transfer == "auto"]
    late = sum(s >= TARGET_S for s in auto)
    return (f"run --fence through {faults.loss:.0%} loss + {faults.dup:.0%} dup: fence and "
            f"mission verified in under {TARGET_S:g} s (auto: median "
            f"{statistics.median(auto):.2f} s, max {max(auto):.2f} s; {late} of {len(auto)} "
            f"trials over)", late == 0)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10,
                        help="trials with --transfer auto (default 10)")
    parser.add_argument("--mission-trials", type=int, default=2,
                        help="of them, how many also with --transfer mission (minutes each "
                             "through this loss; default 2)")
    parser.add_argument("--map", default="field", help="built-in map (default: field)")
    parser.add_argument("--loss", type=float, default=DEFAULT_LOSS,
                        help=f"packets lost each way (default {DEFAULT_LOSS})")
    parser.add_argument("--dup", type=float, default=DEFAULT_DUP,
                        help=f"packets duplicated (default {DEFAULT_DUP})")
    args = parser.parse_args(argv)
    faults = FaultConfig(loss=args.loss, dup=args.dup)
    map_ = load_example(args.map)
    print(describe())
    print(f"example:{args.map} ({len(map_.obstacles)} obstacles), simulated rover at real time "
          f"in this process, {faults.loss:.0%} loss each way + {faults.dup:.0%} duplication, "
          "a fresh rover per trial; upload step = FieldRun(fence=True).upload(): mission, fence, "
          "FENCE_ENABLE, each verified")
    results = run_trials(map_, args.trials, min(args.mission_trials, args.trials), faults)
    print()
    text, ok = print_table(results, faults)
    print()
    print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
