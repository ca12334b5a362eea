"""The command line of the simulated rover: ``python -m sitl`` and ``rover-nfs sitl``.

:func:`build_parser` returns the parser (``rover-nfs sitl`` can embed its arguments with
:func:`add_arguments`), :func:`run` starts a rover from parsed arguments and serves until
SIGINT or SIGTERM, :func:`main` does both and returns the exit code.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import FrameType

from sitl.ardupilot import (
    ARDUPILOT_BIN_ENV,
    ArduPilotConfig,
    ArduPilotSitl,
    ArduPilotSitlError,
    binary_from_env,
)
from sitl.faults import FaultConfig
from sitl.server import DEFAULT_HOME, SimulatedRover, SitlConfig
from sitl.signing import load_key
from sitl.transport import parse_endpoint

__all__ = ["add_arguments", "build_parser", "config_from_args", "main", "run"]

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_BAD_INPUT = 3
EXIT_LINK = 5


def _home(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) not in (2, 3, 4):
        raise argparse.ArgumentTypeError("expected LAT,LON[,ALT[,HEADING]] in degrees and metres")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not numbers: {text!r}") from None
    defaults = list(DEFAULT_HOME)
    values += defaults[len(values):]
    lat, lon, alt, heading = values
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"latitude/longitude out of range: {text!r}")
    return lat, lon, alt, heading


def _endpoint(text: str) -> str:
    try:
        parse_endpoint(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def _probability(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be within [0, 1], got {text}")
    return value


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text}")
    return value


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return name.strip().upper(), float(value)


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
                             " repeat for several clients (default tcp:127.0.0.1:5760)")
    parser.add_argument("--home", type=_home, default=DEFAULT_HOME,
                        metavar="LAT,LON,ALT,HEADING",
                        help="start and home position (default ArduPilot SITL's CMAC)")
    parser.add_argument("--speedup", type=_positive, default=1.0,
                        help="simulated seconds per wall second (default 1)")
    parser.add_argument("--ekf-delay-s", type=_non_negative, default=3.0,
                        help="seconds until the EKF has a position and AUTO is allowed (3)")
    parser.add_argument("--map", metavar="MAP", help="map file for the collision monitor")
    parser.add_argument("--summary", metavar="FILE",
                        help="write a JSON run summary (collisions, driven track) on exit")
    parser.add_argument("--request-int", action="store_true",
                        help="request upload items with MISSION_REQUEST_INT, as PX4 does")
    parser.add_argument("--param", action="append", type=_param, default=[],
                        metavar="NAME=VALUE", help="set a parameter at start (repeatable)")
    parser.add_argument("--sysid", type=int, default=1, help="MAVLink system id (1)")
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
    faults.add_argument("--baud", type=int, default=None,
                        help="link rate in bits/s, e.g. 57600 (10 bits per byte)")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m sitl``."""
    parser = argparse.ArgumentParser(
        prog="python -m sitl",
        description="A simulated ArduPilot Rover speaking MAVLink, for testing ground "
                    "stations. Runs until interrupted (SIGINT/SIGTERM).",
    )
    add_arguments(parser)
    return parser


def _load_map(path: str) -> object:
    # Imported here: the map file loader is an optional dependency of the simulator.
    from rover_nfs.maps import io as maps_io

    return maps_io.load_map(path)


def config_from_args(args: argparse.Namespace) -> SitlConfig:
    """A :class:`SitlConfig` from parsed arguments (loads ``--map``)."""
    field_map = _load_map(args.map) if args.map else None
    return SitlConfig(
        listen=tuple(args.listen or ["tcp:127.0.0.1:5760"]),
        home=args.home, speedup=args.speedup, ekf_delay_s=args.ekf_delay_s,
        request_int=args.request_int, summary_path=args.summary,
        field_map=field_map,  # type: ignore[arg-type]
        params=dict(args.param), sysid=args.sysid,
        signing_key=getattr(args, "signing_key", None),
        faults=FaultConfig(loss=args.loss, dup=args.dup, reorder=args.reorder,
                           latency_ms=args.latency_ms, baud=args.baud, seed=args.seed),
    )


def _run_ardupilot(args: argparse.Namespace, binary: Path, stop: threading.Event) -> int:
    if getattr(args, "signing_key", None) is not None:
        print("sitl: error: --signing-key is for the built-in simulator; a real ArduPilot "
              "takes its key by SETUP_SIGNING", file=sys.stderr)
        return EXIT_USAGE
    listen = (args.listen or ["tcp:127.0.0.1:5760"])[0]
    endpoint = parse_endpoint(listen)
    if endpoint.kind != "tcp" or endpoint.host not in ("127.0.0.1", "localhost", "0.0.0.0"):
        print(f"sitl: error: --ardupilot serves on a TCP port: use --listen tcp:127.0.0.1:PORT "
              f"(got {listen})", file=sys.stderr)
        return EXIT_USAGE
    config = ArduPilotConfig(
        binary=binary, home=args.home, port=endpoint.port, speedup=args.speedup,
        defaults=tuple(Path(p) for p in args.defaults),
    )
    try:
        with ArduPilotSitl(config) as sitl:
            print(f"sitl: ArduPilot SITL {binary} serving MAVLink on {sitl.endpoint}",
                  file=sys.stderr, flush=True)
            while not stop.wait(0.2):
                if not sitl.running:
                    print("sitl: ArduPilot SITL exited", file=sys.stderr)
                    return 1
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
    except (OSError, ValueError, KeyError) as error:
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
        for url in rover.endpoints:
            print(f"sitl: serving MAVLink on {url}{signed}", file=sys.stderr, flush=True)
        while not stop.wait(0.2):
            if rover.error is not None:
                print(f"sitl: internal error: {rover.error!r}", file=sys.stderr)
                return 1
        return EXIT_OK
    finally:
        rover.stop()
        print("sitl: stopped", file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` and run; returns the exit code."""
    args = build_parser().parse_args(argv)
    return run(args)
