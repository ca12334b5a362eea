"""Verified uploads side by side (for ``benchmarks/upload.py``): rover-nfs by MAVFTP, rover-nfs
by the mission protocol, and pymavlink's own ``pymavlink.mavftp`` as a peer.

Each rover-nfs row is an upload proven on the vehicle: by MAVFTP the write of
``@MISSION/mission.dat`` and its read-back (``VehicleLink.upload(transfer="ftp")``, which always
reads back); by the mission protocol the upload and its read-back (``verify=True``). The two
alternate which goes first, on one rover per case, and each upload sends a mission a little
apart from the one before (so that each changes what the vehicle stores).

The peer is a put of the same file bytes with pymavlink's ``MAVFTP`` class as its ``main()``
uses it (default settings, ``cmd_ftp(["put", local, remote])`` then
``process_ftp_reply("put")``), timed from the put to its return. Its word is then checked
against the rover's own stored mission (``rover.state.mission_items``, asked of the child
process, not read over the link) a second after it returned: a "false success" is a put that
reported success while the vehicle holds something else.

The FTP byte bound is what the write and the proof need on the wire, both directions, every
``FILE_TRANSFER_PROTOCOL`` request and reply packed by pymavlink in MAVLink 2 (CreateFile,
239-byte WriteFile chunks, TerminateSession; OpenFileRO, the burst's packets, TerminateSession),
over the byte rate. For the rows on the radio model the run is split into its write and its
read-back, with what the rover's burst pacing and its telemetry cost there.
"""

from __future__ import annotations

import contextlib
import logging
import statistics
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import count
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from transfer_soak import stored_difference
from upload_rig import RoverChild, flight_plan, rover_child

from rover_nfs.link import VehicleLink, connect
from rover_nfs.mission import Mission
from rover_nfs.protocol import FtpOpcode, FtpPayload, encode_mission_file, mission_file_path
from rover_nfs.protocol.ftp_wire import ftp_message

BAUD = 57600
BYTES_PER_S = BAUD / 10.0  # 10 bits a byte on the radio model
#: The links of the verified table: (shown as, FaultConfig fields).
LINKS: dict[str, tuple[str, dict[str, Any]]] = {
    "loopback": ("loopback", {}),
    "radio": (f"{BAUD} baud", {"baud": BAUD}),
    "lossy": ("20%+5% dup", {"loss": 0.2, "dup": 0.05}),
}
SETTLE_S = 0.2
#: A mission-protocol run longer than this is not repeated (through 20% loss each lost exchange
#: costs the vehicle's 1 s re-request: 700 items take minutes).
LONG_RUN_S = 60.0
#: How long pymavlink's put may take (its example allows 500 s; ours take seconds).
PEER_TIMEOUT_S = 60.0
#: The rover's stored mission is looked at this long after the put returned: pymavlink returns
#: once it has sent TerminateSession, whose arrival commits the file.
PEER_CHECK_AFTER_S = 1.0
TARGET_ITEMS = 60
TARGET_SPEEDUP = 5.0
TARGET_RATIO_TO_BOUND = 1.3
TARGET_BOUND_ITEMS = 700
#: ArduPilot's pause after each burst packet on a link without flow control (a third of the
#: link; ``sitl.ftp_server``): 3000 ms × the packet's 266 bytes / bytes per second, whole ms.
BURST_PAUSE_S = int(3000 * 266 / BYTES_PER_S) / 1000.0
_ACK, _NAK, _NAK_EOF = 128, 129, 6


@dataclass
class FtpRun:
    """One verified MAVFTP upload: its time, how it split, and what else came down meanwhile."""

    total_s: float
    write_s: float
    read_s: float
    telemetry_bytes: int
    burst_packets: int
    retries: int


@dataclass
class PeerRun:
    seconds: float
    reported_success: bool
    stored_ok: bool


@dataclass
class VerifiedRow:
    link: str
    key: str
    items: int
    ftp: list[FtpRun] = field(default_factory=list)
    mission_s: list[float] = field(default_factory=list)
    peer: list[PeerRun] = field(default_factory=list)
    bound_s: float | None = None

    @property
    def ftp_s(self) -> list[float]:
        return [run.total_s for run in self.ftp]

    def paired_speedups(self) -> list[float]:
        """mission protocol / MAVFTP of each pair run back to back (a slow moment of the
        machine slows both of a pair alike)."""
        return [m / f for m, f in zip(self.mission_s, self.ftp_s, strict=False)]


class WireTap:
    """Watches a link's connection during an FTP upload: when the read-back starts (our
    first OpenFileRO), the last FTP reply, the burst packets and the other (telemetry) bytes
    received in between."""

    def __init__(self, link: VehicleLink) -> None:
        self.first_sent_s: float | None = None
        self.read_started_s: float | None = None
        self.last_reply_s: float | None = None
        self.burst_packets = 0
        self.telemetry_bytes = 0
        receive, send = link.connection.receive, link.connection.send

        def tapped_send(message: Any) -> None:
            if message.get_type() == "FILE_TRANSFER_PROTOCOL":
                now_s = time.perf_counter()
                self.first_sent_s = self.first_sent_s or now_s
                if message.payload[3] == FtpOpcode.OPEN_FILE_RO and self.read_started_s is None:
                    self.read_started_s = now_s
            send(message)

        def tapped_receive(until_s: float) -> Any:
            message = receive(until_s)
            if message is None or self.first_sent_s is None:
                return message
            if message.get_type() == "FILE_TRANSFER_PROTOCOL":
                self.last_reply_s = time.perf_counter()
                # A burst packet: an ACK (opcode, byte 3) to BurstReadFile (req_opcode, 5).
                self.burst_packets += (message.payload[3] == _ACK
                                       and message.payload[5] == FtpOpcode.BURST_READ_FILE)
            else:
                self.telemetry_bytes += len(message.get_msgbuf())
            return message

        link.connection.send = tapped_send  # type: ignore[method-assign]
        link.connection.receive = tapped_receive  # type: ignore[method-assign]


def ftp_upload(url: str, mission: Mission) -> FtpRun:
    """A verified upload by MAVFTP (write, then the vehicle's copy read back and compared)."""
    with connect(url, timeout_s=10.0) as link:
        tap = WireTap(link)
        time.sleep(SETTLE_S)
        report = link.upload(mission, verify=True, transfer="ftp")
        assert report.verified and report.transfer == "MAVFTP", report
    first, read, last = tap.first_sent_s, tap.read_started_s, tap.last_reply_s
    assert first is not None and read is not None and last is not None
    return FtpRun(report.elapsed_s, read - first, last - read, tap.telemetry_bytes,
                  tap.burst_packets, report.retries)


def mission_upload(url: str, mission: Mission) -> float:
    """Seconds of a verified upload by the mission protocol (upload, then read-back)."""
    with connect(url, timeout_s=10.0) as link:
        time.sleep(SETTLE_S)
        report = link.upload(mission, verify=True, transfer="mission")
        assert report.verified and report.transfer == "mission protocol", report
    return report.elapsed_s


@contextlib.contextmanager
def _quiet_root_logger() -> Iterator[None]:
    """pymavlink's mavftp logs through the root logger (its timeouts as errors): keep them
    out of the table; what the put returned is what is counted."""
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        root.setLevel(level)


def peer_put(child: RoverChild, mission: Mission, workdir: Path) -> PeerRun:
    """pymavlink's MAVFTP put of the mission file, as its ``main()`` does it; then the rover's
    stored mission compared with the one sent."""
    from pymavlink import mavftp, mavutil

    local = workdir / "mission.dat"
    local.write_bytes(encode_mission_file(mission))
    master = mavutil.mavlink_connection(child.url, source_system=255, source_component=190)
    try:
        if master.wait_heartbeat(timeout=10) is None:
            raise RuntimeError("pymavlink mavftp: no heartbeat")
        with _quiet_root_logger():
            ftp = mavftp.MAVFTP(master, master.target_system, master.target_component)
            time.sleep(SETTLE_S)
            started = time.perf_counter()
            result = ftp.cmd_ftp(["put", str(local), mission_file_path(mission.mission_type)])
            if result.error_code == mavftp.FtpError.Success:
                result = ftp.process_ftp_reply("put", timeout=PEER_TIMEOUT_S)
            seconds = time.perf_counter() - started
        time.sleep(PEER_CHECK_AFTER_S)
    finally:
        master.close()
    stored_ok = stored_difference(mission, child.stored_items()) is None
    return PeerRun(seconds, result.error_code == mavftp.FtpError.Success, stored_ok)


def ftp_wire_bytes(data: bytes, path: str) -> tuple[int, int]:
    """Bytes on the wire, both directions, of writing ``data`` to ``path`` and of reading it
    back, as (write, read-back): every request and reply packed by pymavlink in MAVLink 2
    (which drops a payload's trailing zeros, so the sizes depend on the values)."""
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    vehicle = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    seq = count(1)

    def exchange(opcode: int, data: bytes = b"", *, offset: int = 0, size: int | None = None,
                 reply: bytes = b"") -> int:
        request = FtpPayload(next(seq), 1, opcode, len(data) if size is None else size,
                             offset=offset, data=data)
        answer = FtpPayload(next(seq), 1, _ACK, len(reply), opcode, offset=offset, data=reply)
        return (len(ftp_message(request, 1, 1).pack(gcs))
                + len(ftp_message(answer, 255, 190).pack(vehicle)))

    name, chunk = path.encode(), 239
    write = exchange(FtpOpcode.CREATE_FILE, name)
    write += sum(exchange(FtpOpcode.WRITE_FILE, data[o:o + chunk], offset=o)
                 for o in range(0, len(data), chunk))
    write += exchange(FtpOpcode.TERMINATE_SESSION)
    read = exchange(FtpOpcode.OPEN_FILE_RO, name, reply=len(data).to_bytes(4, "little"))
    burst = [data[o:o + chunk] for o in range(0, len(data), chunk)]
    request = FtpPayload(next(seq), 1, FtpOpcode.BURST_READ_FILE, chunk)
    read += len(ftp_message(request, 1, 1).pack(gcs))
    for index, part in enumerate(burst):
        packet = FtpPayload(next(seq), 1, _ACK, len(part), FtpOpcode.BURST_READ_FILE,
                            burst_complete=index == len(burst) - 1 and len(part) < chunk,
                            offset=index * chunk, data=part)
        read += len(ftp_message(packet, 255, 190).pack(vehicle))
    if len(data) % chunk == 0:  # no short packet ends the burst: a NAK EOF does
        eof = FtpPayload(next(seq), 1, _NAK, 1, FtpOpcode.BURST_READ_FILE, offset=len(data),
                         data=bytes([_NAK_EOF]))
        read += len(ftp_message(eof, 255, 190).pack(vehicle))
    read += exchange(FtpOpcode.TERMINATE_SESSION)
    return write, read


def ftp_bound_s(mission: Mission) -> float:
    """The FTP byte bound on the radio model: write and proof bytes over the byte rate."""
    write, read = ftp_wire_bytes(encode_mission_file(mission),
                                 mission_file_path(mission.mission_type))
    return (write + read) / BYTES_PER_S


def measure_verified(key: str, n_items: int, repeats: int, peer_repeats: int, *,
                     seed: int = 1, long_run_s: float | None = LONG_RUN_S) -> VerifiedRow:
    """``repeats`` verified uploads by MAVFTP and by the mission protocol, alternating which
    goes first (a mission-protocol run over ``long_run_s`` is not repeated), then
    ``peer_repeats`` puts by pymavlink's mavftp, all on one fresh rover."""
    link_name, faults = LINKS[key]
    if "loss" in faults:
        faults = {**faults, "seed": seed}
    row = VerifiedRow(link_name, key, n_items)
    variants = count()
    with rover_child(capacity=max(1000, n_items + 1), **faults) as child, \
            tempfile.TemporaryDirectory() as tmp:
        def ours() -> None:
            row.ftp.append(ftp_upload(child.url, flight_plan(n_items, next(variants))))

        def theirs() -> None:
            if long_run_s is not None and any(s > long_run_s for s in row.mission_s):
                return  # one such run is figure enough
            row.mission_s.append(mission_upload(child.url, flight_plan(n_items, next(variants))))

        for i in range(repeats):
            for run in ((ours, theirs) if i % 2 == 0 else (theirs, ours)):
                run()
        for _ in range(peer_repeats):
            row.peer.append(peer_put(child, flight_plan(n_items, next(variants)), Path(tmp)))
    if key == "radio":
        row.bound_s = ftp_bound_s(flight_plan(n_items))
    return row


# -- printing ----------------------------------------------------------------------------------

def _median_min(values: list[float], width: int = 8) -> str:
    if not values:
        return f"{'-':>{width + 9}}"
    return f"{statistics.median(values):{width}.3f} ({min(values):6.3f})"


def print_verified(rows: list[VerifiedRow]) -> list[tuple[str, bool]]:
    """The verified table, the radio rows' split, and the verdict of the byte-bound target."""
    header = (f"{'link':<11} {'items':>5}  {'MAVFTP':>17}  {'mission prot.':>17} {'n':>2}  "
              f"{'prot/FTP':>8}  {'FTP bound':>9}  {'FTP/bound':>9}  {'pymavlink put':>17}  "
              f"{'said ok':>7}  {'false ok':>8}")
    print(header)
    print("-" * len(header))
    for row in rows:
        speedups = row.paired_speedups()
        speedup = f"{statistics.median(speedups):8.1f}" if speedups else f"{'-':>8}"
        bound = f"{row.bound_s:9.3f}" if row.bound_s is not None else f"{'-':>9}"
        ratio = (f"{statistics.median(row.ftp_s) / row.bound_s:9.2f}"
                 if row.bound_s is not None else f"{'-':>9}")
        said_ok = sum(p.reported_success for p in row.peer)
        false_ok = sum(p.reported_success and not p.stored_ok for p in row.peer)
        print(f"{row.link:<11} {row.items:>5}  {_median_min(row.ftp_s)}  "
              f"{_median_min(row.mission_s)} {len(row.mission_s):>2}  {speedup}  {bound}  "
              f"{ratio}  {_median_min([p.seconds for p in row.peer])}  "
              f"{said_ok:>3}/{len(row.peer):<3}  {false_ok:>8}")
    print("MAVFTP: write + read-back; mission prot.: upload + read-back (verify=True), n runs "
          f"(one when a run took over {LONG_RUN_S:g} s); prot/FTP: median over pairs run back "
          "to back; pymavlink put: its MAVFTP class, timed to its return; said ok: puts that "
          "reported success; false ok: of those, how many left the rover holding another "
          "mission")
    radio = [row for row in rows if row.bound_s is not None]
    if radio:
        print()
        print_split(radio)
    return [bound_verdict(row) for row in radio if row.items == TARGET_BOUND_ITEMS]


def print_split(rows: list[VerifiedRow]) -> None:
    """Where a verified FTP upload's time goes on the radio model (medians)."""
    print(f"MAVFTP on the {BAUD}-baud model, medians: write / read-back (wire minimum of "
          f"each), the burst's packets and the rover's {BURST_PAUSE_S * 1e3:.0f} ms pause between "
          "two (ArduPilot paces a burst to a third of a link without flow control), and the "
          "telemetry received meanwhile")
    for row in rows:
        mission = flight_plan(row.items)
        write_b, read_b = ftp_wire_bytes(encode_mission_file(mission),
                                         mission_file_path(mission.mission_type))
        write_s = statistics.median(run.write_s for run in row.ftp)
        read_s = statistics.median(run.read_s for run in row.ftp)
        packets = statistics.median(run.burst_packets for run in row.ftp)
        span_s = write_s + read_s
        telemetry = statistics.median(run.telemetry_bytes for run in row.ftp) / span_s
        paced_s = max(packets - 1, 0) * BURST_PAUSE_S  # no pause after the last packet
        print(f"  {row.items:>4} items: write {write_s:.3f} s ({write_b / BYTES_PER_S:.3f})"
              f" / read-back {read_s:.3f} s ({read_b / BYTES_PER_S:.3f}); {packets:.0f} "
              f"packets, paced: {paced_s:.3f} s; telemetry "
              f"{telemetry:.0f} B/s ({telemetry / BYTES_PER_S:.0%} of the downlink)")


def bound_verdict(row: VerifiedRow) -> tuple[str, bool]:
    assert row.bound_s is not None
    ratio = statistics.median(row.ftp_s) / row.bound_s
    return (f"{row.link}, {row.items} items: verified MAVFTP upload within "
            f"{TARGET_RATIO_TO_BOUND}x of the FTP byte bound ({ratio:.2f}x: "
            f"{statistics.median(row.ftp_s):.2f} s against {row.bound_s:.2f} s)",
            ratio <= TARGET_RATIO_TO_BOUND)


def lossy_target(repeats: int, n_items: int = TARGET_ITEMS) -> tuple[str, bool]:
    """The 60-item target through 20% loss + 5% duplication: prints each pair's times and
    returns its verdict (median MAVFTP at least 5x faster than the mission protocol)."""
    row = measure_verified("lossy", n_items, repeats, 0, seed=60, long_run_s=None)
    print(f"{n_items} items, verified, through 20% loss each way + 5% duplication, one rover, "
          f"{repeats} runs each, alternating (seconds):")
    print(f"  MAVFTP:            {' '.join(f'{s:6.2f}' for s in row.ftp_s)}")
    print(f"  mission protocol:  {' '.join(f'{s:6.2f}' for s in row.mission_s)}")
    print(f"  protocol / MAVFTP: {' '.join(f'{r:6.1f}' for r in row.paired_speedups())}")
    ftp, mission = statistics.median(row.ftp_s), statistics.median(row.mission_s)
    speedup = mission / ftp
    return (f"{row.link}, {n_items} items: verified MAVFTP median at least "
            f"{TARGET_SPEEDUP:g}x faster than the mission protocol ({ftp:.2f} s against "
            f"{mission:.2f} s: {speedup:.1f}x; paired median "
            f"{statistics.median(row.paired_speedups()):.1f}x)", speedup >= TARGET_SPEEDUP)
