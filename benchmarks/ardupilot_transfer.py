"""Verified uploads to a real ArduPilot Rover SITL through a lossy radio: MAVFTP against the
mission protocol (opt-in: needs the ``ardurover`` binary).

ArduPilot SITL (``$ARDUPILOT_SITL_BIN``, parameters from ``$ARDUPILOT_SITL_DEFAULTS``, speedup
1) serves MAVLink on TCP; a relay between it and rover-nfs passes each MAVLink frame through
sitl's seeded fault model (``sitl.faults.FaultyChannel``, one per direction: ``--loss`` each
way, ``--dup``), frame by frame, as a radio would. The two transfers take turns on the same
vehicle and link, each upload a different mission of ``--items`` items, verified (MAVFTP:
proven by reading ``mission.dat`` back; mission protocol: ``verify=True``). After every upload
the mission is read once more over a direct, loss-free connection to ArduPilot's second
serial port and compared with what was sent: an upload that reported success while the
vehicle holds something else is counted **WRONG** (must be 0).

Usage: ``python benchmarks/ardupilot_transfer.py [--items 60] [--repeats 5] [--loss 0.2]
[--dup 0.05] [--seed S]``; run it with ``LD_PRELOAD=bindlo.so`` (see tests/test_ardupilot_sitl.py)
so that ArduPilot binds to 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import os
import selectors
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

from machine import describe
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from rover_nfs.errors import RoverNfsError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.link import VehicleLink, connect
from rover_nfs.mission import Frame, Mission, MissionItem, first_difference
from sitl.ardupilot import ARDUPILOT_BIN_ENV, ArduPilotConfig, ArduPilotSitl, _free_port
from sitl.faults import FaultConfig, FaultyChannel

HOME = (-35.363261, 149.165230, 584.0, 353.0)


class LossyRelay:
    """Ground ⇄ ArduPilot over TCP, each MAVLink frame through a seeded fault channel."""

    def __init__(self, vehicle_port: int, faults: FaultConfig) -> None:
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self._vehicle_port = vehicle_port
        self._faults = faults
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"tcp:127.0.0.1:{self.port}"

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._listener.close()

    def _serve(self) -> None:
        self._listener.settimeout(0.2)
        while not self._stop.is_set():
            try:
                ground, _ = self._listener.accept()
            except TimeoutError:
                continue
            with ground, socket.create_connection(("127.0.0.1", self._vehicle_port)) as vehicle:
                self._relay(ground, vehicle)

    def _relay(self, ground: socket.socket, vehicle: socket.socket) -> None:
        ends = {ground: (vehicle, FaultyChannel[bytes](self._faults, 1), mavlink2.MAVLink(None)),
                vehicle: (ground, FaultyChannel[bytes](self._faults, 2), mavlink2.MAVLink(None))}
        for end in ends:
            end.setblocking(False)
        selector = selectors.DefaultSelector()
        for end in ends:
            selector.register(end, selectors.EVENT_READ)
        while not self._stop.is_set():
            now_s = time.monotonic()
            waits = [c.next_due_s() for _, c, _ in ends.values()]
            due = min((w for w in waits if w is not None), default=now_s + 0.05)
            for key, _ in selector.select(max(0.0, min(due - now_s, 0.05))):
                end = key.fileobj
                assert isinstance(end, socket.socket)
                try:
                    data = end.recv(65536)
                except BlockingIOError:
                    continue
                except ConnectionError:
                    return  # one side went away
                if not data:
                    return  # one side closed: the connection is over
                _, channel, parser = ends[end]
                for message in parser.parse_buffer(data) or []:
                    frame = bytes(message.get_msgbuf())
                    channel.push(frame, len(frame), time.monotonic())
            now_s = time.monotonic()
            for other, channel, _ in ends.values():
                for frame in channel.pop_due(now_s):
                    other.sendall(frame)


def mission(n_items: int, variant: int) -> Mission:
    frame = LocalFrame(GeoOrigin(HOME[0], HOME[1], HOME[2]))
    items = [MissionItem(command=16, frame=Frame.GLOBAL, lat_deg=HOME[0], lon_deg=HOME[1],
                         alt_m=HOME[2])]
    for i in range(1, n_items):
        lat, lon = frame.to_latlon(3.0 * i, 2.0 * ((i + variant) % 7))
        items.append(MissionItem.waypoint(float(lat), float(lon), 0.0,
                                          hold_s=float((i + variant) % 3)))
    return Mission(tuple(items), home_seq0=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--items", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=5, help="uploads per transfer")
    parser.add_argument("--loss", type=float, default=0.2, help="frame loss each way")
    parser.add_argument("--dup", type=float, default=0.05, help="frame duplication each way")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--transfers", default="ftp,mission",
                        help="which transfers take turns (default ftp,mission)")
    args = parser.parse_args()
    transfers = [t.strip() for t in args.transfers.split(",") if t.strip()]
    if not transfers or not set(transfers) <= {"ftp", "mission"}:
        parser.error(f"--transfers takes ftp, mission or both, got {args.transfers!r}")
    binary = os.environ.get(ARDUPILOT_BIN_ENV)
    if not binary:
        print(f"set {ARDUPILOT_BIN_ENV} to an ArduPilot Rover SITL binary (ardurover)")
        return 2
    defaults = tuple(Path(p) for p in os.environ.get("ARDUPILOT_SITL_DEFAULTS", "").split(",")
                     if p)
    print(describe())
    direct_port = _free_port()
    times: dict[str, list[float]] = {"ftp": [], "mission": []}
    failures: dict[str, list[str]] = {"ftp": [], "mission": []}
    wrong = 0
    with tempfile.TemporaryDirectory() as workdir:
        config = ArduPilotConfig(binary=Path(binary), home=HOME, port=0, speedup=1.0,
                                 defaults=defaults, workdir=Path(workdir),
                                 extra_args=("--serial1", f"tcp:{direct_port}"))
        with ArduPilotSitl(config) as sitl:
            relay = LossyRelay(sitl.port, FaultConfig(loss=args.loss, dup=args.dup,
                                                      seed=args.seed))
            try:
                time.sleep(3.0)  # past ArduPilot's boot phase: its storage is ready
                direct = connect(f"tcp:127.0.0.1:{direct_port}", timeout_s=30.0)
                lossy = connect(relay.url, timeout_s=30.0)
                print(f"ArduPilot SITL {binary}; relay with {args.loss:.0%} loss and "
                      f"{args.dup:.0%} duplication each way; {args.items}-item missions, "
                      f"{args.repeats} verified uploads per transfer, alternating")
                for i in range(len(transfers) * args.repeats):
                    transfer = transfers[i % len(transfers)]
                    wrong += _one(lossy, direct, mission(args.items, i), transfer, times,
                                  failures)
                lossy.close()
                direct.close()
            finally:
                relay.close()
    for transfer in transfers:
        done = times[transfer]
        median = f"median {statistics.median(done):.1f} s, min {min(done):.1f}, max " \
                 f"{max(done):.1f}" if done else "none completed"
        print(f"{transfer:>8}: {len(done)}/{args.repeats} verified; {median}")
        for reason in failures[transfer]:
            print(f"          failed: {reason}")
    if times["ftp"] and times["mission"]:
        print(f"mission protocol / MAVFTP, medians: "
              f"{statistics.median(times['mission']) / statistics.median(times['ftp']):.1f}x")
    print(f"WRONG (reported verified, the vehicle holds another mission): {wrong}")
    return 1 if wrong else 0


def _one(lossy: VehicleLink, direct: VehicleLink, sent: Mission, transfer: str,
         times: dict[str, list[float]], failures: dict[str, list[str]]) -> int:
    """One upload; 1 when it reported success and the vehicle holds something else."""
    started_s = time.monotonic()
    try:
        report = lossy.upload(sent, transfer=transfer)
    except RoverNfsError as error:
        failures[transfer].append(str(error))
        return 0
    times[transfer].append(time.monotonic() - started_s)
    assert report.verified
    print(f"  {transfer:>8}: {report.summary} (restarts {report.restarts})", flush=True)
    held = direct.download(transfer="mission")
    return int(first_difference(sent, held) is not None)


if __name__ == "__main__":
    sys.exit(main())
