"""Transfer soak: many verified uploads to the simulated rover through a faulty link, and a
check against the vehicle's own storage that no upload reports success when it failed.

For each loss level (default 0, 10, 30 and 50 %, both directions, each with 5 % duplication
and 5 % reordering) one simulated rover is started and one link connected to it; then
missions of 5–120 items (seeded) are uploaded one after another over the previous one with
``VehicleLink.upload(mission, verify=True)``. In one upload in ten the rover reboots
mid-transfer (``SimulatedRover.schedule_reboot``: at a random item, the upload is forgotten
half-written, the vehicle is silent, then boots again and answers the stale items with
``MAV_MISSION_ERROR``, as ArduPilot does). After each upload the rover's stored mission
(``rover.state.mission_items``, not a download) is compared with what was sent, and the
upload is classed as:

- **verified**: ``upload`` returned and the stored mission equals the sent one (within the
  wire's rounding: float32 parameters, whole centimetres of altitude; seq 0 is home, which
  ArduPilot replaces with its own, so only the count is compared there);
- **failed (clear error)**: a ``RoverNfsError`` with a message (tallied by kind);
- **WRONG**: ``upload`` returned but the stored mission differs. Must be 0; each is printed
  in full. Any other exception (not a ``RoverNfsError``, or one without a message) is counted
  apart as **unclear** and fails the run too.

The rover runs ``--speedup`` times faster than real time (with ``protocol_clock="simulated"``
its 1 s re-request and 8 s cancel shrink alike) and the link's timeouts and the radio's
reordering hold-back are divided by the same factor, as in ``tests/test_link_transfer.py``,
so all timing ratios are those of a real-time run. The link keeps its default retry count
(``rover_nfs.link.DEFAULT_RETRIES``).

Each level's uploads are shared by ``--rovers`` rovers (2), run side by side in ``--jobs``
processes (4) so that the waiting for timeouts overlaps; each rover takes its uploads one
after another over one link.

With ``--transfer ftp`` every upload goes by MAVFTP (``mission.dat``, proven by reading the
vehicle's copy back); the reboot then comes once that many items of the file have reached
the vehicle, which forgets the file being written.

Usage: ``python benchmarks/transfer_soak.py [--uploads N] [--levels 0,0.1,0.3,0.5]
[--seed S] [--speedup X] [--rovers R] [--jobs J] [--transfer mission|ftp] [--quick]``.
Exit status 1 if any WRONG or unclear outcome.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import random
import re
import sys
import time
from collections import Counter
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

from machine import describe

from rover_nfs.errors import LinkError, RoverNfsError
from rover_nfs.link import DEFAULT_RETRIES, VehicleLink, connect
from rover_nfs.mission import Frame, Mission, MissionItem
from rover_nfs.mission.model import GLOBAL_FRAMES
from rover_nfs.protocol import FtpConfig, TransferConfig
from sitl import FaultConfig, SimulatedRover, SitlConfig, StoredItem

HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M = -35.363262, 149.165237, 584.0
DEFAULT_LEVELS = (0.0, 0.1, 0.3, 0.5)
DUP = 0.05
REORDER = 0.05
#: A real radio's reordering hold-back, in real-time milliseconds (divided by the speedup).
REORDER_DELAY_MS = 60.0
REBOOT_EVERY = 10
SIZES = (5, 120)
#: ArduPilot's frames as stored: the ``_INT`` variants read back as the plain ones.
_STORED_FRAME = {Frame.GLOBAL: 0, Frame.GLOBAL_INT: 0, Frame.GLOBAL_RELATIVE_ALT: 3,
                 Frame.GLOBAL_RELATIVE_ALT_INT: 3, Frame.GLOBAL_TERRAIN_ALT: 10,
                 Frame.GLOBAL_TERRAIN_ALT_INT: 10}


def build_mission(rng: random.Random, n_items: int) -> Mission:
    """A flight plan of ``n_items``: home at seq 0, waypoints within ~300 m with whole-second
    holds, and now and then a speed change."""
    items = [MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=HOME_LAT_DEG,
                         lon_deg=HOME_LON_DEG, alt_m=HOME_ALT_M)]
    while len(items) < n_items:
        if rng.random() < 0.1:
            items.append(MissionItem.change_speed(rng.choice((0.5, 1.0, 1.5, 2.0, 3.0))))
            continue
        items.append(MissionItem.waypoint(
            HOME_LAT_DEG + rng.uniform(-0.003, 0.003), HOME_LON_DEG + rng.uniform(-0.003, 0.003),
            round(rng.uniform(0.0, 20.0), 2), hold_s=float(rng.randint(0, 5))))
    return Mission(tuple(items), home_seq0=True)


def stored_difference(sent: Mission, stored: Sequence[StoredItem]) -> str | None:
    """How the rover's stored mission differs from ``sent`` (``None``: it does not).

    Written here, apart from the link's own read-back check, from what ArduPilot stores:
    the count, and for seq ≥ 1 the command, frame, parameters (float32), position (1e-7°)
    and altitude (whole centimetres, truncated).
    """
    if len(stored) != len(sent.items):
        return f"stored {len(stored)} items, sent {len(sent.items)}"
    for seq in range(1, len(sent.items)):
        want, got = sent.items[seq].wire_fields(), stored[seq]
        if got.command != want.command:
            return f"seq {seq}: command {got.command}, sent {want.command}"
        params = (want.param1, want.param2, want.param3, want.param4)
        if any(not math.isclose(g, w, rel_tol=1e-6, abs_tol=1e-6)
               for g, w in zip(got.params, params, strict=True)):
            return f"seq {seq}: params {got.params}, sent {params}"
        if want.frame not in GLOBAL_FRAMES:
            continue  # no position: ArduPilot keeps none
        if got.frame != _STORED_FRAME.get(Frame(want.frame), want.frame):
            return f"seq {seq}: frame {got.frame}, sent {want.frame}"
        if (got.lat_e7, got.lon_e7) != (want.x, want.y):
            return f"seq {seq}: position {(got.lat_e7, got.lon_e7)}, sent {(want.x, want.y)}"
        if abs(got.alt_m - want.z) > 0.0101:
            return f"seq {seq}: altitude {got.alt_m}, sent {want.z}"
    return None


def error_kind(error: BaseException) -> str:
    """An error's class and message with the numbers taken out, to tally alike failures."""
    text = re.sub(r"\d+(\.\d+)?", "N", str(error))
    return f"{type(error).__name__}: {text}"


@dataclass
class Level:
    """The outcomes at one loss level."""

    loss: float
    uploads: int = 0
    verified: int = 0
    failed: int = 0
    wrong: int = 0
    unclear: int = 0
    items_sent: int = 0
    reboots: int = 0
    reboots_failed: int = 0
    failed_but_stored: int = 0  #: failed, yet the stored mission equals the sent one
    seconds: float = 0.0
    kinds: Counter[str] = field(default_factory=Counter)
    cases: list[str] = field(default_factory=list)


def scaled_config(speedup: float) -> TransferConfig:
    """The link's default timeouts and retries, with the times divided by ``speedup``."""
    d = TransferConfig()
    return TransferConfig(operation_timeout_s=d.operation_timeout_s / speedup,
                          item_timeout_s=d.item_timeout_s / speedup,
                          stall_timeout_s=d.stall_timeout_s / speedup,
                          max_retries=DEFAULT_RETRIES)


def scaled_ftp_config(speedup: float) -> FtpConfig:
    """MAVFTP's default timeouts with the times divided by ``speedup``."""
    d = FtpConfig()
    return replace(d, initial_timeout_s=d.initial_timeout_s / speedup,
                   min_timeout_s=d.min_timeout_s / speedup,
                   max_timeout_s=d.max_timeout_s / speedup)


def run_level(loss: float, uploads: int, seed: int, speedup: float,
              sizes: tuple[int, int] = SIZES, reboot_every: int = REBOOT_EVERY,
              shard: int = 0, transfer: str = "mission") -> Level:
    """``uploads`` verified uploads to one rover at ``loss``; see the module docstring.
    ``shard`` numbers the rovers of one level (each gets its own seeds)."""
    level = Level(loss)
    rng = random.Random(f"soak:{seed}:{loss}:{shard}")
    faults = FaultConfig(loss=loss, dup=DUP, reorder=REORDER, seed=seed * 1000 + shard,
                         reorder_delay_ms=REORDER_DELAY_MS / speedup)
    # The rover's own protocol timers scale with it too (``protocol_clock="simulated"``), as the
    # link's do: the soak is a real-time run played fast.
    config = SitlConfig(listen=("tcp:127.0.0.1:0",), speedup=speedup, faults=faults,
                        boot_s=1.0, ekf_delay_s=3.0, reboot_s=2.0, protocol_clock="simulated")
    started_s = time.monotonic()
    link: VehicleLink | None = None
    with SimulatedRover(config) as rover:
        try:
            for index in range(uploads):
                if link is None:
                    link = connect(rover.endpoints[0], timeout_s=10.0,
                                   config=scaled_config(speedup),
                                   ftp_config=scaled_ftp_config(speedup))
                n_items = rng.randint(*sizes)
                mission = build_mission(rng, n_items)
                reboot_at = (rng.randint(0, n_items - 1)
                             if reboot_every and index % reboot_every == reboot_every // 2
                             else None)
                link = _one_upload(level, rover, link, mission, index, reboot_at,
                                   f"seed {seed}, rover {shard}", transfer)
        finally:
            if link is not None:
                link.close()
    level.seconds = time.monotonic() - started_s
    return level


def _one_upload(level: Level, rover: SimulatedRover, link: VehicleLink, mission: Mission,
                index: int, reboot_at: int | None, where: str,
                transfer: str = "mission") -> VehicleLink | None:
    """Upload once, classify the outcome into ``level``; returns the link to go on with
    (``None`` when it broke and must be reopened)."""
    level.uploads += 1
    level.items_sent += len(mission)
    reboots_before = rover.state.reboots
    rover.schedule_reboot(reboot_at)
    error: BaseException | None = None
    try:
        link.upload(mission, verify=True, transfer=transfer)
    except RoverNfsError as caught:
        error = caught
    except Exception as caught:  # counted as unclear: a bug to look at, not a crash here
        error = caught
    rover.schedule_reboot(None)  # an upload that failed early never reached the trigger
    state = rover.state
    rebooted = state.reboots > reboots_before
    level.reboots += rebooted
    difference = stored_difference(mission, state.mission_items)
    case = (f"loss {level.loss:g}, {where}, upload #{index}: {len(mission)} items, "
            f"reboot at item {reboot_at} ({'happened' if rebooted else 'not reached'})")
    if error is None:
        if difference is None:
            level.verified += 1
        else:
            level.wrong += 1
            sent = "\n".join(f"    {seq}: {item.wire_fields()}"
                             for seq, item in enumerate(mission.items))
            kept = "\n".join(f"    {seq}: {item}" for seq, item in enumerate(state.mission_items))
            level.cases.append(f"WRONG: {case}: upload returned but {difference}; mission hash "
                               f"{mission.content_hash()}\n  sent:\n{sent}\n  stored:\n{kept}")
        return link
    level.reboots_failed += rebooted
    if isinstance(error, RoverNfsError) and str(error):
        level.failed += 1
        level.kinds[error_kind(error)] += 1
        level.failed_but_stored += difference is None
    else:
        level.unclear += 1
        level.cases.append(f"UNCLEAR: {case}: {type(error).__name__}: {error!r}")
    if isinstance(error, LinkError):
        link.close()
        return None
    return link


def merge(parts: Sequence[Level]) -> Level:
    """One level's outcome from those of its rovers (``seconds``: the longest rover)."""
    whole = Level(parts[0].loss)
    for part in parts:
        for name in ("uploads", "verified", "failed", "wrong", "unclear", "items_sent",
                     "reboots", "reboots_failed", "failed_but_stored"):
            setattr(whole, name, getattr(whole, name) + getattr(part, name))
        whole.seconds = max(whole.seconds, part.seconds)
        whole.kinds.update(part.kinds)
        whole.cases += part.cases
    return whole


def _run_shard(task: tuple[float, int, int, int, float, tuple[int, int], str]) -> Level:
    loss, shard, uploads, seed, speedup, sizes, transfer = task
    return run_level(loss, uploads, seed, speedup, sizes, shard=shard, transfer=transfer)


def run_all(levels: Sequence[float], per_level: int, seed: int, speedup: float,
            sizes: tuple[int, int], rovers: int, jobs: int,
            transfer: str = "mission") -> list[Level]:
    """Every level, each shared by ``rovers`` rovers, in ``jobs`` processes (1: in this one)."""
    tasks = []
    for loss in levels:
        shares = [per_level // rovers + (i < per_level % rovers) for i in range(rovers)]
        tasks += [(loss, i, n, seed, speedup, sizes, transfer)
                  for i, n in enumerate(shares) if n]
    # The lossiest levels take longest: start them first.
    tasks.sort(key=lambda task: -task[0])
    if jobs <= 1:
        parts = [_run_shard(task) for task in tasks]
    else:
        context = multiprocessing.get_context("spawn")  # no fork of a threaded process
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
            parts = list(pool.map(_run_shard, tasks))
    return [merge([p for p in parts if p.loss == loss]) for loss in levels]


def report(levels: Sequence[Level]) -> str:
    """The table and the error kinds, as printed."""
    lines = [
        f"{'loss':>5} {'uploads':>7} {'items':>6} {'verified':>8} {'failed':>6} "
        f"{'WRONG':>5} {'unclear':>7} {'reboots':>7} {'rb-fail':>8} {'time s':>7}",
    ]
    for lv in levels:
        lines.append(
            f"{lv.loss:>5.0%} {lv.uploads:>7} {lv.items_sent:>6} {lv.verified:>8} "
            f"{lv.failed:>6} {lv.wrong:>5} {lv.unclear:>7} {lv.reboots:>7} "
            f"{lv.reboots_failed:>8} {lv.seconds:>7.1f}")
    total = [sum(getattr(lv, name) for lv in levels) for name in (
        "uploads", "items_sent", "verified", "failed", "wrong", "unclear", "reboots",
        "reboots_failed")]
    lines.append(f"{'all':>5} {total[0]:>7} {total[1]:>6} {total[2]:>8} {total[3]:>6} "
                 f"{total[4]:>5} {total[5]:>7} {total[6]:>7} {total[7]:>8}")
    lines.append("reboots: uploads in which the rover rebooted; rb-fail: of those, how many "
                 "failed; time s: the level's slowest rover")
    for lv in levels:
        if lv.kinds or lv.failed_but_stored:
            lines.append(f"failures at {lv.loss:.0%} loss (N stands for numbers):")
            for kind, count in lv.kinds.most_common():
                lines.append(f"  {count:>4} x {kind}")
            if lv.failed_but_stored:
                lines.append(f"  ({lv.failed_but_stored} of them had stored the mission "
                             "completely all the same)")
    for lv in levels:
        lines.extend(lv.cases)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uploads", type=int, default=500,
                        help="uploads in total, shared evenly by the levels (default 500)")
    parser.add_argument("--levels", default=",".join(f"{p:g}" for p in DEFAULT_LEVELS),
                        help="loss probabilities, both ways (default 0,0.1,0.3,0.5)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--speedup", type=float, default=100.0,
                        help="the rover's clock rate; link timeouts are divided by it")
    parser.add_argument("--rovers", type=int, default=None,
                        help="rovers per level, each taking a share of its uploads "
                             "(default 2; 1 with --quick)")
    parser.add_argument("--jobs", type=int, default=4,
                        help="processes running rovers at once (1: all in this process)")
    parser.add_argument("--transfer", choices=("mission", "ftp"), default="mission",
                        help="the mission protocol, or MAVFTP (ArduPilot's @MISSION files, "
                             "each upload proven by reading the vehicle's copy back)")
    parser.add_argument("--quick", action="store_true",
                        help="24 uploads of 5-40 items (a smoke run)")
    args = parser.parse_args(argv)
    levels = [float(text) for text in args.levels.split(",") if text.strip()]
    uploads, sizes = (24, (5, 40)) if args.quick else (args.uploads, SIZES)
    rovers = max(1, args.rovers if args.rovers is not None else 1 if args.quick else 2)
    per_level = max(1, math.ceil(uploads / len(levels)))
    print(describe())
    print(f"settings: {args.transfer} transfer; {per_level} uploads per level at loss "
          f"{', '.join(f'{p:.0%}' for p in levels)}"
          f" (both ways), dup {DUP:.0%}, reorder {REORDER:.0%}; missions of {sizes[0]}-"
          f"{sizes[1]} items; a reboot mid-upload in 1 of {REBOOT_EVERY}; rover speedup "
          f"{args.speedup:g} with the link's timeouts scaled alike; {DEFAULT_RETRIES} retries; "
          f"{rovers} rover(s) per level, {args.jobs} processes; seed {args.seed}",
          flush=True)
    started_s = time.monotonic()
    results = run_all(levels, per_level, args.seed, args.speedup, sizes,
                      rovers, args.jobs, args.transfer)
    print(report(results))
    bad = sum(lv.wrong + lv.unclear for lv in results)
    print(f"time: {time.monotonic() - started_s:.1f} s; "
          + ("no upload reported success wrongly" if bad == 0
             else f"{bad} WRONG or unclear outcome(s)"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
