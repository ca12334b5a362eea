"""What the transfer subcommands (upload, download, clear) share: the connection options,
opening the link, progress bars on stderr, map origins and the help text on exit codes."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

from rover_nfs.errors import InputError, MapError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import DEFAULT_RETRIES, TransferMethod, VehicleLink, connect, link_config
from rover_nfs.link.signing import SigningKey, load_signing_key
from rover_nfs.maps.model import Map
from rover_nfs.mission import Fence, FenceCapacity, fit_map_fence
from rover_nfs.mission.fence_capacity import SD_FENCE_PARAM
from rover_nfs.mission.model import MissionType
from rover_nfs.protocol import Operation, Progress
from rover_nfs.protocol.identity import DEFAULT_SOURCE_COMPONENT, DEFAULT_SOURCE_SYSTEM

__all__ = [
    "TRANSFER_EXIT_CODES",
    "ProgressBars",
    "add_link_arguments",
    "add_source_arguments",
    "add_transfer_argument",
    "file_with_suffix",
    "map_fence",
    "map_frame",
    "open_link",
    "positive_number",
    "print_note",
]

TRANSFER_EXIT_CODES = """\
exit codes:
  0 done (accepted by the vehicle, and read back and matched unless --no-verify)
  2 bad arguments, 3 bad file or map, 5 no vehicle or no answer on the link,
  6 the vehicle refused, 7 read-back differs from what was sent, 130 interrupted,
  1 internal error
"""

DEFAULT_TIMEOUT_S = 10.0

_OPERATION_WORDS = {Operation.UPLOAD: "upload", Operation.DOWNLOAD: "read-back"}


def _mavlink_id(what: str) -> Callable[[str], int]:
    """An argparse type: a MAVLink ``what`` id, 1..255 (0 addresses everyone)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a {what} id 1..255 (got {text!r})") from None
        if not 1 <= value <= 255:
            raise argparse.ArgumentTypeError(f"a {what} id is within 1..255 (got {text!r})")
        return value

    return parse


_system_id = _mavlink_id("system")


def _retries(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number (got {text!r})") from None
    if not 0 <= value <= 100:
        raise argparse.ArgumentTypeError(f"retries must be within 0..100 (got {text!r})")
    return value


def positive_number(text: str) -> float:
    """A finite number above 0 (seconds, metres per second)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number (got {text!r})") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number above 0 (got {text!r})")
    return value


def _signing_key(text: str) -> SigningKey:
    # ArgumentTypeError, not ValueError: argparse would quote the value (the key) otherwise.
    try:
        return load_signing_key(text)
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_link_arguments(parser: argparse.ArgumentParser, *, required: bool = True,
                       connect_help: str = "") -> None:
    """``--connect`` (``required`` or not; ``connect_help`` said after its usual help),
    ``--target-system``, ``--timeout``, ``--retries``, ``--signing-key``,
    ``--source-system``, ``--source-component``, ``--quiet``."""
    group = parser.add_argument_group("link")
    group.add_argument("--connect", required=required, metavar="URL",
                       help="the vehicle's link: tcp:HOST:PORT, udp:HOST:PORT (listen), "
                            "udpout:HOST:PORT (send to), a serial device such as "
                            "/dev/ttyUSB0,57600 (a telemetry radio; 'rover-nfs ports' lists "
                            "them), or auto[,BAUD]: the serial port a vehicle answers on"
                            + connect_help)
    group.add_argument("--target-system", type=_system_id, metavar="N",
                       help="the vehicle's MAVLink system id (default: the first vehicle heard)")
    group.add_argument("--timeout", type=positive_number, default=DEFAULT_TIMEOUT_S,
                       metavar="S", help="seconds to wait for the vehicle's heartbeat "
                                         f"(default: {DEFAULT_TIMEOUT_S:g})")
    group.add_argument("--retries", type=_retries, default=DEFAULT_RETRIES, metavar="N",
                       help="times one message is sent again without an answer before giving "
                            f"up (default: {DEFAULT_RETRIES}, for lossy telemetry radios; "
                            "the MAVLink spec suggests 5 for good links)")
    group.add_argument("--signing-key", type=_signing_key, metavar="FILE|PASSPHRASE",
                       help="sign our messages with this MAVLink 2 key, as the vehicle's "
                            "SETUP_SIGNING key: a file of 32 raw bytes or 64 hex digits, or "
                            "a passphrase (SHA-256, as MAVProxy's 'signing setup'); warns when "
                            "the vehicle's replies are not signed")
    add_source_arguments(group)
    group.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def add_source_arguments(group: Any) -> None:
    """``--source-system``, ``--source-component``: our MAVLink ids (see
    :mod:`rover_nfs.protocol.identity`)."""
    group.add_argument("--source-system", type=_system_id, default=DEFAULT_SOURCE_SYSTEM,
                       metavar="N",
                       help="our MAVLink system id (default: %(default)s). ArduPilot's GCS "
                            "failsafe counts heartbeats only from the system in its "
                            "SYSID_MYGCS (MAV_GCS_SYSID in newer firmware; default 255), and "
                            "with SYSID_ENFORCE it ignores other systems: give that "
                            "parameter's value")
    group.add_argument("--source-component", type=_mavlink_id("component"),
                       default=DEFAULT_SOURCE_COMPONENT, metavar="N",
                       help="our MAVLink component id (default: %(default)s, "
                            "MAV_COMP_ID_PATHPLANNER; QGroundControl and Mission Planner use "
                            "190, MAVProxy 230). Each ground station on one vehicle needs a "
                            "system and component pair of its own, or it takes the others' "
                            "answers as its own")


def add_transfer_argument(parser: argparse.ArgumentParser) -> None:
    """``--transfer auto|ftp|mission``."""
    parser.add_argument(
        "--transfer", choices=[m.value for m in TransferMethod], default=TransferMethod.AUTO.value,
        help="how missions travel: 'ftp' writes and reads ArduPilot's @MISSION files over "
             "MAVFTP (fast on lossy radios; every upload proven by reading the vehicle's copy "
             "back), 'mission' uses the MAVLink mission protocol, 'auto' takes MAVFTP when the "
             "vehicle is ArduPilot and advertises it, and falls back to the mission protocol "
             "when MAVFTP fails before the vehicle's copy could change (default: auto)")


def open_link(args: argparse.Namespace, *,
              announce: Callable[[str], None] = print) -> VehicleLink:
    """Connect as the link options say, and say which vehicle answered (``announce``: on
    stdout, or where a command whose stdout is JSON says it)."""
    link = connect(args.connect, target_system=args.target_system, timeout_s=args.timeout,
                   config=link_config(retries=args.retries),
                   signing_key=getattr(args, "signing_key", None), notice=print_note,
                   source_system=args.source_system, source_component=args.source_component,
                   forward=getattr(args, "forward", None) or (), forward_notice=print_said)
    announce(f"vehicle: {link.vehicle.describe()} on {link.url}")
    warning = link.signing_warning()
    if warning is not None:
        print(f"warning: {warning}", file=sys.stderr)
    return link


def print_note(sentence: str) -> None:
    """What the link does on its own (waiting, falling back), as a note on stderr."""
    print(f"note: {sentence}", file=sys.stderr)


def print_said(sentence: str) -> None:
    """A sentence that says what it is ("warning: ...", "note: ..."), on stderr."""
    print(sentence, file=sys.stderr, flush=True)


def file_with_suffix(*allowed: str) -> Callable[[str], str]:
    """An argparse type: a file name whose extension (one of ``allowed``) picks its format."""

    def check(text: str) -> str:
        if Path(text).suffix.lower() not in allowed:
            raise argparse.ArgumentTypeError(
                f"the extension picks the format: use one of {', '.join(allowed)} "
                f"(got {text!r})")
        return text

    return check


def map_frame(map_: Map, name: str) -> LocalFrame:
    """The frame tying the map's metres to WGS84; a clear error when the map has no origin."""
    if map_.origin is None:
        raise MapError("the map has no geographic origin, so its local metres cannot become "
                       "latitudes and longitudes: add an \"origin\" {\"lat_deg\", \"lon_deg\", "
                       "\"alt_m\"} to the map (or use a GeoJSON or .plan map)", source=name)
    return LocalFrame(map_.origin)


class ProgressBars:
    """One tqdm bar on stderr per operation (upload, read-back), as progress comes in.

    Disabled with ``enabled=False`` (``--quiet``) and whenever stderr is not a terminal.
    """

    def __init__(self, *, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self._bar: Any = None
        self._key: tuple[Operation, MissionType] | None = None

    def __call__(self, event: Progress) -> None:
        if not self.enabled:
            return
        key = (event.operation, event.mission_type)
        if key != self._key or self._bar is None:
            self.close()
            from tqdm import tqdm

            label = f"{event.mission_type.word} " \
                    f"{_OPERATION_WORDS.get(event.operation, event.operation.value)}"
            self._bar = tqdm(total=event.total, desc=label, unit="item", file=sys.stderr,
                             leave=False, dynamic_ncols=True)
            self._key = key
        if self._bar.total != event.total:
            self._bar.total = event.total
        self._bar.update(max(event.done - self._bar.n, 0))

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._bar, self._key = None, None

    def __enter__(self) -> ProgressBars:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def map_fence(args: argparse.Namespace, map_: Map, frame: LocalFrame) -> Fence | None:
    """With ``--fence``, the map's fence fitted to ``--sd-fence`` (or ArduPilot's storage),
    printing what was simplified to make it fit."""
    if not args.fence:
        return None
    fitted = fit_map_fence(map_, clearance_m=args.clearance, frame=frame,
                           capacity=FenceCapacity.from_params({SD_FENCE_PARAM: args.sd_fence}),
                           without_fence="leave out --fence")
    for line in fitted.notes:
        print(line)
    return fitted.fence
