"""The command line of the simulated rover: ``python -m sitl`` and ``rover-nfs sitl``.

:func:`build_parser` returns the parser (``rover-nfs sitl`` can embed its arguments with
:func:`add_arguments`, and its help's exit codes with :data:`EXIT_CODES_EPILOG`), :func:`run`
starts a rover from parsed arguments and serves until SIGINT or SIGTERM, :func:`main` does
both and returns the exit code. Bad arguments are refused while parsing, each naming the
option and the value (exit 2); an unusable map file is exit 3; never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from sitl.ardupilot import (
    ARDUPILOT_BIN_ENV,
    ArduPilotConfig,
    ArduPilotSitl,
    ArduPilotSitlError,
    binary_from_env,
)
from sitl.faults import FaultConfig, unknown_message_reason
from sitl.params import unknown_param_reason
from sitl.pty_link import parse_pty
from sitl.server import (
    DEFAULT_HOME,
    PROTOCOL_CLOCKS,
    SimulatedRover,
    SitlConfig,
    arm_refused_reason_problem,
    home_problem,
)
from sitl.signing import load_key
from sitl.transport import parse_endpoint

if TYPE_CHECKING:
    from rover_nfs.maps.model import Map

__all__ = ["EXIT_CODES_EPILOG", "add_arguments", "build_parser", "config_from_args", "main",
           "run"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_BAD_INPUT = 3
EXIT_LINK = 5

#: The help's list of exit codes, for both ``python -m sitl`` and ``rover-nfs sitl``.
EXIT_CODES_EPILOG = f"""\
exit codes:
  {EXIT_OK}  stopped by SIGINT or SIGTERM
  {EXIT_INTERNAL}  internal error (the simulator's loop failed, or ArduPilot SITL exited)
  {EXIT_USAGE}  bad arguments: each error names the option and the value
  {EXIT_BAD_INPUT}  unusable input: a map (--map, --home-from-map), the ArduPilot binary
  {EXIT_LINK}  cannot listen on a --listen address"""

#: The map prefix every rover-nfs command takes for a built-in example (``example:paper``);
#: kept here as text so that the parser does not import the maps package.
_EXAMPLE_PREFIX = "example:"


def _number(text: str, what: str) -> float:
    """``text`` as a finite float, or an error saying it should be ``what``."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r} (not finite)")
    return value


def _home(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) not in (2, 3, 4):
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON[,ALT[,HEADING]] in degrees and metres, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"not numbers: {text!r} (expected LAT,LON[,ALT[,HEADING]])") from None
    values += list(DEFAULT_HOME)[len(values):]
    home = (values[0], values[1], values[2], values[3])
    problem = home_problem(home)
    if problem is not None:
        raise argparse.ArgumentTypeError(f"{text}: {problem}")
    return home


def _endpoint(text: str) -> str:
    try:
        if parse_pty(text) is None:
            parse_endpoint(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def _probability(text: str) -> float:
    value = _number(text, "a probability within 0..1")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a probability within 0..1, got {text}")
    return value


def _positive(text: str) -> float:
    value = _number(text, "a positive number")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _non_negative(text: str) -> float:
    value = _number(text, "a number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text}")
    return value


def _baud(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected bits per second, e.g. 57600, got {text!r}") \
            from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _system_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a MAVLink system id 1..255, got {text!r}") \
            from None
    if not 1 <= value <= 255:
        raise argparse.ArgumentTypeError(f"must be a MAVLink system id 1..255, got {text}")
    return value


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    name = name.strip().upper()
    if not sep or not name:
        raise argparse.ArgumentTypeError(
            f"expected NAME=VALUE, e.g. WP_RADIUS=1.5, got {text!r}")
    reason = unknown_param_reason(name)
    if reason is not None:
        raise argparse.ArgumentTypeError(f"{text}: {reason}")
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text}: value {value.strip()!r} is not a number") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text}: value {value.strip()!r} is not finite")
    return name, number


def _message_types(text: str) -> frozenset[str]:
    names = [n.strip().upper() for n in text.split(",") if n.strip()]
    if not names:
        raise argparse.ArgumentTypeError(
            f"expected MAVLink message names, e.g. MISSION_ITEM_REACHED,STATUSTEXT, got {text!r}")
    for name in names:
        reason = unknown_message_reason(name)
        if reason is not None:
            raise argparse.ArgumentTypeError(reason)
    return frozenset(names)


def _arm_refused_reason(text: str) -> str:
    problem = arm_refused_reason_problem(text)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return text


def _signing_key(text: str) -> bytes:
    # ArgumentTypeError: for a ValueError argparse would quote the value, i.e. the key.
    try:
        return load_key(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the simulated rover's options to ``parser``."""
    parser.add_argument("--listen", action="append", type=_endpoint, metavar="ADDRESS",
                        help="serve on tcp:HOST:PORT, udp:/udpin:HOST:PORT or udpout:HOST:PORT;"
                             " or on a serial device: pty[:BAUD[:LINK]] makes a pseudo-terminal "
                             "(its name is printed; LINK: a symbolic link to it), paced at BAUD "
                             "(or --baud) like a telemetry radio; repeat for several clients "
                             "(default tcp:127.0.0.1:5760)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--home", type=_home, default=None,
                       metavar="LAT,LON,ALT,HEADING",
                       help="start and home position: latitude and longitude (degrees), "
                            "altitude above mean sea level (m, -500..9000), heading (degrees, "
                            "0..360); default ArduPilot SITL's CMAC")
    where.add_argument("--home-from-map", metavar="MAP",
                       help="start at the map's start (a map file, or example:paper / "
                            "example:field), facing its goal; the map needs an origin and a "
                            "start. Also the collision monitor's map unless --map is given")
    parser.add_argument("--speedup", type=_positive, default=1.0,
                        help="simulated seconds per wall second (default 1). The mission "
                             "protocol's timeouts stay in wall time (see --protocol-clock)")
    parser.add_argument("--protocol-clock", choices=PROTOCOL_CLOCKS, default="wall",
                        help="what the mission protocol's timers (re-request after 1 s, cancel "
                             "after 8 s) run on: wall time, as a real vehicle (default), or "
                             "simulated time, as ArduPilot SITL under --speedup")
    parser.add_argument("--ekf-delay-s", type=_non_negative, default=3.0,
                        help="seconds until the EKF has a position and AUTO is allowed (3)")
    parser.add_argument("--map", metavar="MAP",
                        help="map for the collision monitor: a file, or example:paper / "
                             "example:field")
    parser.add_argument("--summary", metavar="FILE",
                        help="write a JSON run summary (collisions, driven track) on exit")
    parser.add_argument("--request-int", action="store_true",
                        help="request upload items with MISSION_REQUEST_INT, as PX4 does")
    parser.add_argument("--param", action="append", type=_param, default=[],
                        metavar="NAME=VALUE", help="set a parameter at start (repeatable)")
    parser.add_argument("--sysid", type=_system_id, default=1, help="MAVLink system id (1)")
    parser.add_argument("--no-ftp", dest="ftp", action="store_false",
                        help="a vehicle without MAVFTP: FILE_TRANSFER_PROTOCOL is ignored and "
                             "AUTOPILOT_VERSION does not advertise it. By default the rover "
                             "serves ArduPilot's @MISSION/mission.dat, fence.dat and rally.dat "
                             "(read, CRC32, and write: stored when the file is closed)")
    parser.add_argument("--storage-ready-delay", dest="storage_ready_s", type=_non_negative,
                        default=1.5, metavar="SECONDS",
                        help="for this long after each boot the mission storage has no room, "
                             "as ArduPilot's first 1.5 s or so: MISSION_COUNT gets NO_SPACE "
                             "(\"Only 0 items are supported\") and a mission file written over "
                             "FTP leaves only home (default 1.5; 0: ready at once)")
    parser.add_argument("--arm-refused-s", dest="arm_refused_s", type=_non_negative,
                        default=0.0, metavar="SECONDS",
                        help="for this long after each boot arming is refused with STATUSTEXT "
                             "\"Arm: Accels/Gyros inconsistent\" (CRITICAL) and COMMAND_ACK "
                             "FAILED, as ArduPilot Rover SITL for about 24 s while its IMUs "
                             "settle; the SYS_STATUS pre-arm bit stays healthy, as seen there "
                             "(default 0: no such phase)")
    parser.add_argument("--arm-refused-reason", type=_arm_refused_reason,
                        default="Accels/Gyros inconsistent", metavar="TEXT",
                        help="the reason --arm-refused-s gives, after \"Arm: \" (default "
                             "\"Accels/Gyros inconsistent\")")
    parser.add_argument("--signing-key", type=_signing_key, metavar="FILE|PASSPHRASE",
                        help="MAVLink 2 signing, as after ArduPilot's SETUP_SIGNING: sign "
                             "everything, ignore unsigned or wrongly signed messages. A file "
                             "of 32 raw bytes or 64 hex digits, or a passphrase (SHA-256, as "
                             "MAVProxy's 'signing setup')")
    real = parser.add_argument_group(
        "real ArduPilot SITL (instead of the built-in simulator)")
    real.add_argument("--ardupilot", metavar="PATH",
                      help="run this ArduPilot Rover SITL binary (ardurover) instead; also "
                           f"taken from ${ARDUPILOT_BIN_ENV} when set. It serves MAVLink on "
                           "the TCP port of the first --listen (default 5760)")
    real.add_argument("--defaults", action="append", default=[], metavar="FILE",
                      help="ArduPilot parameter file for --ardupilot, e.g. rover.parm "
                           "(repeatable)")
    real.add_argument("--builtin", action="store_true",
                      help=f"use the built-in simulator even when ${ARDUPILOT_BIN_ENV} is set")
    faults = parser.add_argument_group("link faults (both directions, per packet)")
    faults.add_argument("--seed", type=int, default=0, help="seed of the fault decisions (0)")
    faults.add_argument("--loss", type=_probability, default=0.0, help="loss probability")
    faults.add_argument("--dup", type=_probability, default=0.0,
                        help="duplication probability")
    faults.add_argument("--reorder", type=_probability, default=0.0,
                        help="probability that a packet is held back and overtaken")
    faults.add_argument("--latency-ms", type=_non_negative, default=0.0,
                        help="one-way latency in milliseconds")
    faults.add_argument("--baud", type=_baud, default=None,
                        help="link rate in bits/s, e.g. 57600 (10 bits per byte)")
    faults.add_argument("--drop-types", type=_message_types, action="append", default=[],
                        metavar="NAME[,NAME...]",
                        help="MAVLink messages the link always drops from vehicle to ground "
                             "(e.g. MISSION_ITEM_REACHED,STATUSTEXT); the ground's pass")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m sitl``."""
    parser = argparse.ArgumentParser(
        prog="python -m sitl",
        description="A simulated ArduPilot Rover speaking MAVLink, for testing ground "
                    "stations: the mission protocol and MAVFTP's @MISSION files as "
                    "ArduPilot serves them, telemetry, modes, a rover driving its mission. "
                    "Runs until interrupted (SIGINT/SIGTERM).",
        epilog=EXIT_CODES_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    return parser


class _InputError(Exception):
    """An input that cannot be used (exit 3); the message names the option and the value."""


def _load_map(option: str, text: str) -> Map:
    """The map an option names: a file, or a built-in example ``example:NAME``, as every
    rover-nfs command takes it."""
    # Imported here: the map readers are only needed when a map is given.
    from rover_nfs.examples import load_example
    from rover_nfs.maps.io import load_map

    try:
        if text.startswith(_EXAMPLE_PREFIX):
            return load_example(text[len(_EXAMPLE_PREFIX):])
        return load_map(text)
    except (OSError, ValueError) as error:  # MapError is a ValueError
        raise _InputError(f"{option} {text}: {error}") from None


def _home_from_map(text: str, field_map: Map) -> tuple[float, float, float, float]:
    """The map's start as a home: its origin plus the start, facing the goal (north when
    the map has no goal)."""
    from sitl.frames import EnuFrame

    option = f"--home-from-map {text}"
    if field_map.origin is None:
        raise _InputError(f"{option}: the map has no geographic origin, so its start cannot be "
                          "placed on the earth (give it an \"origin\" with lat_deg, lon_deg, "
                          "alt_m)")
    if field_map.start is None:
        raise _InputError(f"{option}: the map has no start point to put the rover on")
    start_x_m, start_y_m = field_map.start
    origin = field_map.origin
    lat, lon = EnuFrame(origin.lat_deg, origin.lon_deg, origin.alt_m).to_latlon(start_x_m,
                                                                               start_y_m)
    heading_deg = 0.0
    if field_map.goal is not None:
        goal_x_m, goal_y_m = field_map.goal
        if (goal_x_m, goal_y_m) != (start_x_m, start_y_m):
            heading_deg = math.degrees(
                math.atan2(goal_x_m - start_x_m, goal_y_m - start_y_m)) % 360.0
    home = (float(lat), float(lon), float(field_map.origin.alt_m), heading_deg)
    problem = home_problem(home)
    if problem is not None:
        raise _InputError(f"{option}: the map's start is not a usable home: {problem}")
    return home


def _maps_and_home(
    args: argparse.Namespace,
) -> tuple[Map | None, tuple[float, float, float, float]]:
    """The collision monitor's map and the home, from ``--map``, ``--home`` and
    ``--home-from-map``; :class:`_InputError` for a map that cannot be used."""
    field_map = _load_map("--map", args.map) if args.map else None
    home = args.home if args.home is not None else DEFAULT_HOME
    from_map = getattr(args, "home_from_map", None)
    if from_map:
        if field_map is not None and from_map == args.map:
            start_map = field_map  # the same map twice: read it once
        else:
            start_map = _load_map("--home-from-map", from_map)
        home = _home_from_map(from_map, start_map)
        if field_map is None:
            field_map = start_map
    return field_map, home


def config_from_args(args: argparse.Namespace) -> SitlConfig:
    """A :class:`SitlConfig` from parsed arguments (loads ``--map`` and ``--home-from-map``;
    ValueError, naming the option, for a map that cannot be used)."""
    try:
        field_map, home = _maps_and_home(args)
    except _InputError as error:
        raise ValueError(str(error)) from None
    drop_types: frozenset[str] = frozenset().union(*getattr(args, "drop_types", []))
    return SitlConfig(
        listen=tuple(args.listen or ["tcp:127.0.0.1:5760"]),
        home=home, speedup=args.speedup, ekf_delay_s=args.ekf_delay_s,
        request_int=args.request_int, summary_path=args.summary,
        field_map=field_map,
        params=dict(args.param), sysid=args.sysid,
        signing_key=getattr(args, "signing_key", None),
        protocol_clock=getattr(args, "protocol_clock", "wall"),
        ftp=getattr(args, "ftp", True),
        storage_ready_s=getattr(args, "storage_ready_s", 1.5),
        arm_refused_s=getattr(args, "arm_refused_s", 0.0),
        arm_refused_reason=getattr(args, "arm_refused_reason", "Accels/Gyros inconsistent"),
        faults=FaultConfig(loss=args.loss, dup=args.dup, reorder=args.reorder,
                           latency_ms=args.latency_ms, baud=args.baud, seed=args.seed,
                           drop_types=drop_types),
    )


def _run_ardupilot(args: argparse.Namespace, binary: Path, stop: threading.Event) -> int:
    if getattr(args, "signing_key", None) is not None:
        print("sitl: error: --signing-key is for the built-in simulator; a real ArduPilot "
              "takes its key by SETUP_SIGNING", file=sys.stderr)
        return EXIT_USAGE
    listen = (args.listen or ["tcp:127.0.0.1:5760"])[0]
    if parse_pty(listen) is not None:
        print("sitl: error: --ardupilot serves on a TCP port; a pty is the built-in "
              "simulator's (use --builtin)", file=sys.stderr)
        return EXIT_USAGE
    endpoint = parse_endpoint(listen)
    if endpoint.kind != "tcp" or endpoint.host not in ("127.0.0.1", "localhost", "0.0.0.0"):
        print(f"sitl: error: --ardupilot serves on a TCP port: use --listen tcp:127.0.0.1:PORT "
              f"(got {listen})", file=sys.stderr)
        return EXIT_USAGE
    try:
        _field_map, home = _maps_and_home(args)
    except _InputError as error:
        print(f"sitl: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    config = ArduPilotConfig(
        binary=binary, home=home, port=endpoint.port, speedup=args.speedup,
        defaults=tuple(Path(p) for p in args.defaults),
    )
    try:
        with ArduPilotSitl(config) as sitl:
            print(f"sitl: ArduPilot SITL {binary} serving MAVLink on {sitl.endpoint}",
                  file=sys.stderr, flush=True)
            while not stop.wait(0.2):
                if not sitl.running:
                    print("sitl: ArduPilot SITL exited", file=sys.stderr)
                    return EXIT_INTERNAL
    except ArduPilotSitlError as error:
        print(f"sitl: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print("sitl: stopped", file=sys.stderr, flush=True)
    return EXIT_OK


def run(args: argparse.Namespace, *, stop_event: threading.Event | None = None) -> int:
    """Start a rover from ``args`` and serve until SIGINT/SIGTERM (or ``stop_event``)."""
    binary = None if getattr(args, "builtin", False) else binary_from_env(
        getattr(args, "ardupilot", None))
    if binary is not None:
        stop_real = stop_event or threading.Event()
        with _signals_set(stop_real):
            return _run_ardupilot(args, binary, stop_real)
    try:
        config = config_from_args(args)
    except (OSError, ValueError) as error:
        print(f"sitl: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    stop = stop_event or threading.Event()
    with _signals_set(stop):
        return _serve(config, stop)


@contextlib.contextmanager
def _signals_set(stop: threading.Event) -> Iterator[None]:
    """SIGINT and SIGTERM set ``stop`` while inside (only in the main thread)."""

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, on_signal)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _serve(config: SitlConfig, stop: threading.Event) -> int:
    rover = SimulatedRover(config)
    try:
        try:
            rover.start()
        except OSError as error:
            print(f"sitl: error: cannot listen: {error}", file=sys.stderr)
            return EXIT_LINK
        signed = ", signed (MAVLink 2 signing)" if config.signing_key is not None else ""
        devices = set(rover.serial_devices)
        for url in rover.endpoints:
            device, _, baud = url.partition(",")
            if device in devices:  # as ArduPilot SITL's --serialN, say where to connect
                paced = f", paced at {baud} baud" if baud else ""
                print(f"sitl: serving MAVLink on the serial device {device}{paced}{signed}: "
                      f"connect with --connect {device},{baud or 57600}", file=sys.stderr,
                      flush=True)
            else:
                print(f"sitl: serving MAVLink on {url}{signed}", file=sys.stderr, flush=True)
        while not stop.wait(0.2):
            if rover.error is not None:
                print(f"sitl: internal error: {rover.error!r}", file=sys.stderr)
                return EXIT_INTERNAL
        return EXIT_OK
    finally:
        rover.stop()
        print("sitl: stopped", file=sys.stderr, flush=True)


#: A value such as ``-35.36,149.16,584,353``: numbers separated by commas, the first negative.
#: argparse takes such a token for an option (it is not a plain negative number), so
#: ``--home -35.36,149.16`` would fail with "expected one argument".
_NEGATIVE_LIST = re.compile(
    r"-\d*\.?\d+(?:[eE][-+]?\d+)?(?:,[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)+")


def _attach_negative_values(argv: Sequence[str]) -> list[str]:
    """``argv`` with ``--opt -35.36,149.16`` written ``--opt=-35.36,149.16``, so that argparse
    reads the negative list as the option's value (after ``--`` nothing is touched)."""
    out: list[str] = []
    for token in argv:
        previous = out[-1] if out else ""
        if (_NEGATIVE_LIST.fullmatch(token) and previous.startswith("--")
                and "=" not in previous and "--" not in out):
            out[-1] = f"{previous}={token}"
        else:
            out.append(token)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``) and run; returns the exit code.

    Bad arguments and ``--help`` return their code too (argparse's exit is caught), so a
    caller in the same process gets a code, never an exception.
    """
    arguments = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse_args(_attach_negative_values(arguments))
    except SystemExit as exit_:
        code = exit_.code
        return code if isinstance(code, int) else EXIT_OK if code is None else EXIT_USAGE
    return run(args)
