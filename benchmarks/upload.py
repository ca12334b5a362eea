"""Mission upload time to the simulated rover: rover-nfs's link against the link-bound minimum
and against the loop a pymavlink user writes; then verified uploads by MAVFTP against the
mission protocol and against pymavlink's own mavftp.

For 10, 100 and 700 items, over plain loopback TCP and over the simulated rover's 57600-baud
radio model (``FaultConfig(baud=57600)``: 10 bits a byte, both directions), it times:

- **rover-nfs**: ``VehicleLink.upload(mission, verify=False, transfer="mission")``, from
  ``MISSION_COUNT`` to the final ``MISSION_ACK`` (the read-back is timed apart, as ``+verify``);
- **baseline**: pymavlink's ``mavwp.MAVWPLoader`` reading the same ``.waypoints`` file, then a
  plain loop answering each ``MISSION_REQUEST``/``_REQUEST_INT`` with the item asked for
  until the ``MISSION_ACK`` (written below, as its documentation and examples suggest);
- **link bound**: the bytes the upload needs on the wire (``MISSION_COUNT``, per item the
  vehicle's ``MISSION_REQUEST`` and our ``MISSION_ITEM_INT``, the final ``MISSION_ACK``, each
  packed by pymavlink in MAVLink 2) over the byte rate. The protocol is stop-and-wait, so the
  two directions never overlap and this is a floor no client can beat.

The second table (:mod:`ftp_rows`) has verified uploads only, on those two links and through
20% loss each way with 5% duplication: MAVFTP (write + read-back) and the mission protocol
(upload + read-back) alternating, pymavlink's ``mavftp`` put as a peer (timed, and checked
against the mission the rover stores), and on the radio model the FTP byte bound. Then 60
items through the lossy link, several runs of each.

The rover runs in a child process with its clock at speedup 1 (timing runs need real time),
fresh for each link model and size. Targets: within 1.3x of the link bound at 57600 baud, and
faster than the baseline over loopback (the median, over pairs of runs made back to back, of
ours/baseline below 1: on a shared machine a slow moment slows both runs of a pair alike);
a 700-item verified MAVFTP upload within 1.3x of the FTP byte bound at 57600 baud; 60 items
through the lossy link verified by MAVFTP at least 5x faster (medians) than by the mission
protocol.

Usage: ``python benchmarks/upload.py [--repeats N] [--sizes 10,100,700]
[--links loopback,radio,lossy] [--ftp-repeats N] [--peer-repeats N] [--target-repeats N]``;
with ``--client-delay-us 0,50,100,200,400`` it shows instead how much of our side of an
exchange is on its critical path (uploads with that much busy work added before each item).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ftp_rows
from machine import describe
from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from upload_rig import flight_plan, rover_child

from rover_nfs.link import VehicleLink, connect
from rover_nfs.mission import Mission, save_waypoints
from rover_nfs.protocol import codec

BAUD = 57600
TARGET_RATIO_TO_BOUND = 1.3
#: Both clients wait this long after connecting before the timed upload, so that each starts
#: on a quiet link (a new connection first gets the rover's telemetry burst).
SETTLE_S = 0.2

@contextmanager
def simulated_rover(*, baud: int | None, capacity: int) -> Iterator[str]:
    """A simulated rover in a child process (:mod:`upload_rig`); yields its ``tcp:`` URL."""
    with rover_child(capacity=capacity, baud=baud) as child:
        yield child.url


def wire_bytes(mission: Mission) -> int:
    """Bytes the upload puts on the wire, both directions, as pymavlink packs them in MAVLink 2
    (which drops trailing zero bytes of a payload, so sizes depend on the values)."""
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    vehicle = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    total = len(codec.count(len(mission), 0, 1, 1).pack(gcs))
    for seq, item in enumerate(mission.items):
        # ArduPilot asks with the deprecated MISSION_REQUEST (MAVLINK.md); same size as _INT.
        total += len(mavlink2.MAVLink_mission_request_message(255, 190, seq, 0).pack(vehicle))
        total += len(codec.item_int(item, seq, 0, 1, 1).pack(gcs))
    total += len(mavlink2.MAVLink_mission_ack_message(255, 190, 0, 0).pack(vehicle))
    return total


def baseline_upload_s(url: str, waypoints_path: str,
                      turnaround: list[float] | None = None) -> float:
    """The upload a pymavlink user writes: mavutil, mavwp, and a request loop. Appends to
    ``turnaround`` its part of each exchange (request returned by recv_match -> item sent)."""
    from pymavlink import mavutil, mavwp

    master = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    try:
        if master.wait_heartbeat(timeout=10) is None:
            raise RuntimeError("baseline: no heartbeat")
        loader = mavwp.MAVWPLoader(target_system=master.target_system,
                                   target_component=master.target_component)
        loader.load(waypoints_path)
        time.sleep(SETTLE_S)
        started = time.perf_counter()
        master.mav.mission_count_send(master.target_system, master.target_component,
                                      loader.count())
        while True:
            message = master.recv_match(
                type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                blocking=True, timeout=10)
            if message is None:
                raise RuntimeError("baseline: the vehicle stopped answering")
            if message.get_type() == "MISSION_ACK":
                if message.type != mavlink2.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"baseline: vehicle answered {message.type}")
                return time.perf_counter() - started
            requested_s = time.perf_counter()
            master.mav.send(loader.wp(message.seq))
            if turnaround is not None:
                turnaround.append(time.perf_counter() - requested_s)
    finally:
        master.close()


@dataclass
class Row:
    link: str
    items: int
    ours_s: list[float]
    verify_s: list[float]
    baseline_s: list[float]
    bound_s: float | None
    turnaround_s: list[float]
    baseline_turnaround_s: list[float]

    def paired_ratios(self) -> list[float]:
        """ours/baseline of each pair of runs made back to back: a slow moment of the
        machine slows both runs of a pair, so these scatter less than the medians' ratio."""
        return [o / b for o, b in zip(self.ours_s, self.baseline_s, strict=True)]


class TurnaroundClock:
    """Times our side of each exchange (a request received → its item sent), by wrapping the
    link's connection; what is left of an upload's time is the link and the vehicle."""

    def __init__(self, link: VehicleLink) -> None:
        self.samples: list[float] = []
        self._requested_s: float | None = None
        receive, send = link.connection.receive, link.connection.send

        def timed_receive(until_s: float) -> Any:
            message = receive(until_s)
            if message is not None and message.get_type() in ("MISSION_REQUEST",
                                                               "MISSION_REQUEST_INT"):
                self._requested_s = time.perf_counter()
            return message

        def timed_send(message: Any) -> None:
            send(message)
            if message.get_type() == "MISSION_ITEM_INT" and self._requested_s is not None:
                self.samples.append(time.perf_counter() - self._requested_s)
                self._requested_s = None

        link.connection.receive = timed_receive  # type: ignore[method-assign]
        link.connection.send = timed_send  # type: ignore[method-assign]


def measure(link_name: str, baud: int | None, n_items: int, repeats: int,
            workdir: Path) -> Row:
    """Time ``repeats`` uploads of each client, alternating which goes first; each run opens
    its own connection (not timed), so that no idle client shares the rover meanwhile."""
    mission = flight_plan(n_items)
    path = workdir / f"m{n_items}.waypoints"
    save_waypoints(mission, path)
    ours: list[float] = []
    baseline: list[float] = []
    turnaround: list[float] = []
    baseline_turnaround: list[float] = []

    def run_ours() -> None:
        with connect(url, timeout_s=10.0) as link:
            clock = TurnaroundClock(link)
            time.sleep(SETTLE_S)
            report = link.upload(mission, verify=False, transfer="mission")
            assert report.acknowledged
            ours.append(report.elapsed_s)
            turnaround.extend(clock.samples)

    with simulated_rover(baud=baud, capacity=max(1000, n_items + 1)) as url:
        for i in range(repeats):
            if i % 2 == 0:
                run_ours()
                baseline.append(baseline_upload_s(url, str(path), baseline_turnaround))
            else:
                baseline.append(baseline_upload_s(url, str(path), baseline_turnaround))
                run_ours()
        with connect(url, timeout_s=10.0) as link:
            started = time.perf_counter()
            assert link.upload(mission, verify=True, transfer="mission").verified
            verify = [time.perf_counter() - started]
    bound = wire_bytes(mission) * 10.0 / baud if baud is not None else None
    return Row(link_name, n_items, ours, verify, baseline, bound, turnaround,
               baseline_turnaround)


def client_delay_sensitivity(delays_us: list[int], n_items: int, rounds: int) -> None:
    """How much of our side of an exchange is on the critical path over loopback: uploads with
    a busy wait of each of ``delays_us`` added before every item is sent, alternating, to one
    rover; prints the median time per item for each."""
    mission = flight_plan(n_items)
    per_item_ms: dict[int, list[float]] = {d: [] for d in delays_us}
    with simulated_rover(baud=None, capacity=max(1000, n_items + 1)) as url:
        for _ in range(rounds):
            for delay_us in delays_us:
                with connect(url, timeout_s=10.0) as link:
                    send = link.connection.send

                    def delayed_send(message: Any, send: Any = send,
                                     delay_s: float = delay_us * 1e-6) -> None:
                        if message.get_type() == "MISSION_ITEM_INT":
                            until = time.perf_counter() + delay_s
                            while time.perf_counter() < until:
                                pass
                        send(message)

                    link.connection.send = delayed_send  # type: ignore[method-assign]
                    time.sleep(SETTLE_S)
                    report = link.upload(mission, verify=False, transfer="mission")
                    per_item_ms[delay_us].append(report.elapsed_s / n_items * 1e3)
    print(f"client work added before each item is sent ({n_items} items over loopback, "
          f"{rounds} uploads each, alternating): median time per item")
    base_ms = statistics.median(per_item_ms[delays_us[0]])
    for delay_us in delays_us:
        ms = statistics.median(per_item_ms[delay_us])
        print(f"  +{delay_us:4d} us: {ms:.3f} ms per item ({(ms - base_ms) * 1e3:+.0f} us)")


def parse_arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5,
                        help=f"runs per case at {BAUD} baud (median shown; default 5)")
    parser.add_argument("--loopback-repeats", type=int, default=15,
                        help="runs per case over loopback, which are quick (default 15)")
    parser.add_argument("--sizes", default="10,100,700", help="mission sizes (items)")
    parser.add_argument("--links", default="loopback,radio,lossy",
                        help=f"which links: loopback, radio ({BAUD} baud), lossy (20%% loss "
                             "each way + 5%% duplication; verified table only); default all")
    parser.add_argument("--ftp-repeats", type=int, default=3,
                        help="verified uploads per case and client in the MAVFTP table "
                             "(default 3; 0: no such table)")
    parser.add_argument("--peer-repeats", type=int, default=8,
                        help="puts by pymavlink's mavftp per case (default 8)")
    parser.add_argument("--target-repeats", type=int, default=7,
                        help=f"runs of each client for the {ftp_rows.TARGET_ITEMS}-item target "
                             "through 20%% loss (default 7; 0: skip)")
    parser.add_argument("--client-delay-us", metavar="LIST",
                        help="instead: how much added client work (e.g. 0,50,100,200,400 "
                             "microseconds before each item) lengthens a 100-item upload "
                             "over loopback")
    args = parser.parse_args()

    def int_list(text: str, flag: str, minimum: int) -> list[int]:
        try:
            values = [int(part) for part in text.split(",")]
        except ValueError:
            parser.error(f"{flag} takes whole numbers separated by commas, got {text!r}")
        if any(v < minimum for v in values):
            parser.error(f"{flag} takes numbers >= {minimum}, got {text!r}")
        return values

    if args.client_delay_us:
        args.client_delay_us = int_list(args.client_delay_us, "--client-delay-us", 0)
    args.sizes = int_list(args.sizes, "--sizes", 1)
    args.links = {name.strip() for name in args.links.split(",")}
    if not args.links or not args.links <= set(ftp_rows.LINKS):
        parser.error(f"--links takes loopback, radio, lossy or several, got {args.links!r}")
    return args


def mission_protocol_table(args: argparse.Namespace) -> list[tuple[str, bool]]:
    """The unverified mission-protocol uploads against the baseline and the link bound."""
    print(f"mission protocol, unverified: {args.loopback_repeats} (loopback) or "
          f"{args.repeats} ({BAUD} baud) runs per case, rover-nfs and the baseline "
          "alternating; median (min) in seconds; +verify: one upload with its read-back")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for key, link_name, baud in (("loopback", "loopback", None),
                                     ("radio", f"{BAUD} baud", BAUD)):
            if key not in args.links:
                continue
            for n_items in args.sizes:
                repeats = args.repeats if baud is not None else args.loopback_repeats
                rows.append(measure(link_name, baud, n_items, repeats, Path(tmp)))
    header = (f"{'link':<11} {'items':>5}  {'rover-nfs':>17}  {'+verify':>7}  "
              f"{'baseline':>17}  {'link bound':>10}  {'ours/bound':>10}  {'ours/base':>9}  "
              f"{'faster':>7}")
    print(header)
    print("-" * len(header))
    verdicts = []
    for row in rows:
        ours, base = statistics.median(row.ours_s), statistics.median(row.baseline_s)
        paired = statistics.median(row.paired_ratios())
        faster = sum(r < 1.0 for r in row.paired_ratios())
        bound = f"{row.bound_s:10.3f}" if row.bound_s is not None else f"{'-':>10}"
        ratio = f"{ours / row.bound_s:10.2f}" if row.bound_s is not None else f"{'-':>10}"
        print(f"{row.link:<11} {row.items:>5}  {ours:8.3f} ({min(row.ours_s):6.3f})  "
              f"{statistics.median(row.verify_s):7.3f}  {base:8.3f} ({min(row.baseline_s):6.3f})"
              f"  {bound}  {ratio}  {paired:9.2f}  {faster:>3}/{len(row.ours_s):<3}")
        if row.bound_s is not None:
            verdicts.append((f"{row.link}, {row.items} items: within {TARGET_RATIO_TO_BOUND}x "
                             f"of the link bound ({ours / row.bound_s:.2f}x)",
                             ours <= TARGET_RATIO_TO_BOUND * row.bound_s))
        else:
            verdicts.append((f"{row.link}, {row.items} items: faster than the baseline "
                             f"(median of paired ratios {paired:.2f}; faster in {faster} of "
                             f"{len(row.ours_s)} pairs)", paired < 1.0))
    print("ours/base: median over pairs of runs made back to back of ours/baseline; "
          "faster: in how many pairs ours was")
    print()
    print("per item: whole exchange of rover-nfs / the client's own part (request received "
          "-> item sent) for rover-nfs and for the baseline / the wire's minimum; the rest is "
          f"the simulated rover's turnaround (and, at {BAUD} baud, its telemetry sharing the "
          "downlink)")
    for row in rows:
        per_item_ms = statistics.median(row.ours_s) / row.items * 1e3
        ours_ms = statistics.median(row.turnaround_s) * 1e3
        base_ms = statistics.median(row.baseline_turnaround_s) * 1e3
        wire = f"{row.bound_s / row.items * 1e3:.3f} ms" if row.bound_s is not None else "-"
        print(f"  {row.link:<11} {row.items:>5} items: {per_item_ms:.3f} ms / {ours_ms:.3f} ms"
              f" vs {base_ms:.3f} ms / {wire}")
    return verdicts


def verified_table(args: argparse.Namespace) -> list[tuple[str, bool]]:
    """Verified uploads by MAVFTP and by the mission protocol, and pymavlink's mavftp."""
    print(f"verified uploads: {args.ftp_repeats} runs per case of MAVFTP and of the mission "
          f"protocol, alternating, then {args.peer_repeats} puts by pymavlink's mavftp, one "
          "rover per case; median (min) in seconds")
    rows = [ftp_rows.measure_verified(key, n_items, args.ftp_repeats, args.peer_repeats,
                                      seed=n_items)
            for key in ftp_rows.LINKS if key in args.links for n_items in args.sizes]
    return ftp_rows.print_verified(rows)


def main() -> int:
    args = parse_arguments()
    print(describe())
    if args.client_delay_us:
        client_delay_sensitivity(args.client_delay_us, 100, rounds=10)
        return 0
    print("simulated rover: child process, speedup 1, TCP loopback")
    verdicts = []
    if args.links & {"loopback", "radio"}:
        verdicts += mission_protocol_table(args)
    if args.ftp_repeats > 0:
        print()
        verdicts += verified_table(args)
    if args.target_repeats > 0 and "lossy" in args.links:
        print()
        verdicts.append(ftp_rows.lossy_target(args.target_repeats))
    print()
    for text, ok in verdicts:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return 0 if all(ok for _, ok in verdicts) else 1


if __name__ == "__main__":
    sys.exit(main())
