"""Argument types and loaders shared by the subcommands (points, distances, speeds, output
paths, maps).

Each type either returns a valid value or raises :class:`argparse.ArgumentTypeError` with one
line that quotes the value, so argparse refuses bad input at parse time (exit code 2) naming
the option, before any work is done.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from rover_nfs.errors import MapError
from rover_nfs.maps.local_json import MAX_LOCAL_DISTANCE_M
from rover_nfs.maps.model import Map
from rover_nfs.mission.speed import MAX_SPEED_M_S, MIN_SPEED_M_S, speed_range_words
from rover_nfs.planning.clearance import DEFAULT_CLEARANCE_M
from rover_nfs.planning.corner_model import DrivingParams
from rover_nfs.planning.corner_place import LENGTH_EXCESS, PREFER_CHOICES
from rover_nfs.text import short_number

__all__ = [
    "DEFAULT_CLEARANCE_M",
    "PICTURE_SUFFIXES",
    "latlon",
    "load_map_argument",
    "metres",
    "output_directory",
    "output_file",
    "picture_path",
    "point_xy",
    "speed_m_s",
]

#: The picture formats ``--plot`` writes, by file extension.
PICTURE_SUFFIXES = (".png", ".svg", ".pdf")


def _finite_pair(text: str, expected: str) -> tuple[float, float]:
    """Two finite numbers written ``A,B``; ``expected`` says what they are, for the error."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected} (got {text!r})") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError(f"coordinates must be finite (got {text!r})")
    return (a, b)


def point_xy(text: str) -> tuple[float, float]:
    """``X,Y`` in metres (east, north), for ``--start`` and ``--goal``."""
    x, y = _finite_pair(text, "X,Y in metres, e.g. 12.5,-3")
    if math.hypot(x, y) > MAX_LOCAL_DISTANCE_M:
        raise argparse.ArgumentTypeError(
            f"point is more than {short_number(MAX_LOCAL_DISTANCE_M / 1000.0)} km from the map "
            "origin "
            f"(got {text!r})"
        )
    return (x, y)


def latlon(text: str) -> tuple[float, float]:
    """``LAT,LON`` in degrees, for ``--start-latlon`` and ``--goal-latlon``."""
    lat, lon = _finite_pair(text, "LAT,LON in degrees, e.g. -35.3621,149.1662")
    if not -90.0 <= lat <= 90.0:
        raise argparse.ArgumentTypeError(
            f"latitude must be within -90..90 degrees (got {text!r}; LAT comes first)")
    if not -180.0 <= lon <= 180.0:
        raise argparse.ArgumentTypeError(
            f"longitude must be within -180..180 degrees (got {text!r})")
    return (lat, lon)


def _check_path_text(text: str, what: str) -> None:
    """Refuse a path the operating system cannot even name: empty, with a NUL character, or
    not encodable in the file system's encoding (``os.stat`` raises ValueError for those, which
    ``Path.is_dir`` turns into False, so they would pass every check and fail only when the
    file is written, after the work)."""
    if not text:
        raise argparse.ArgumentTypeError(f"expected a {what}, got an empty string")
    if "\0" in text:
        raise argparse.ArgumentTypeError(f"a {what} cannot contain NUL characters ({text!r})")
    try:
        os.fsencode(text)
    except UnicodeError:
        raise argparse.ArgumentTypeError(
            f"the {what} cannot be encoded for this file system ({text!r})") from None


def _writable_target(text: str, *, directory: bool) -> str:
    _check_path_text(text, "folder name" if directory else "file name")
    path = Path(text)
    try:
        if directory:
            if path.exists() and not path.is_dir():
                raise argparse.ArgumentTypeError(f"{text!r} is a file, not a folder")
            if path.is_dir():
                if not os.access(path, os.W_OK | os.X_OK):
                    raise argparse.ArgumentTypeError(f"cannot write in folder {text!r}")
                return text
        elif text.endswith(("/", "\\")) or path.is_dir():
            raise argparse.ArgumentTypeError(f"expected a file name, got a folder ({text!r})")
        folder = path.parent
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(
                f"folder {str(folder)!r} does not exist (for {text!r}): create it first")
        if path.exists() and not os.access(path, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text!r} exists and cannot be written")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(
                f"cannot write in folder {str(folder)!r} (for {text!r})")
    except OSError as error:
        # ENAMETOOLONG and the like, which pathlib raises instead of answering False; argparse
        # would let an OSError escape as a traceback.
        raise argparse.ArgumentTypeError(
            f"cannot use {text!r}: {error.strerror or error}") from None
    return text


def output_file(text: str) -> str:
    """A file to write (``-o``, ``--plot``, ``--summary``): its folder must exist.

    The one rule for every command: an output file's folder is never created on the fly (a
    typo in a path must not scatter files), and a missing one is refused before any work is
    done, so a download or a run is never thrown away at the end for want of a folder. A name
    that is a folder, that the file system cannot name, or that cannot be written there is
    refused too.
    """
    return _writable_target(text, directory=False)


def output_directory(text: str) -> str:
    """A folder to write records into (``demo --out``, ``run --record``): it may be created
    (with the subfolders the command makes in it), but its parent must exist, by the rule of
    :func:`output_file`; an existing file of that name is refused."""
    return _writable_target(text, directory=True)


def metres(text: str) -> float:
    """A distance in metres, finite and not negative."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a distance in metres (got {text!r})") from None
    if not math.isfinite(value) or value < 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite distance >= 0 (got {text!r})")
    if value > MAX_LOCAL_DISTANCE_M:
        raise argparse.ArgumentTypeError(
            f"must be at most {short_number(MAX_LOCAL_DISTANCE_M)} m, the size of the largest map "
            f"(got {text!r})"
        )
    return value


#: ``BRD_SD_FENCE``'s range (``AP_BoardConfig``: 0 to 64 kB).
SD_FENCE_MAX_KB = 64


def sd_fence_kb(text: str) -> int:
    """``--sd-fence``: the vehicle's ``BRD_SD_FENCE``, a whole number of kB from 0 to 64."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of kB (got {text!r})") from None
    if not 0 <= value <= SD_FENCE_MAX_KB:
        raise argparse.ArgumentTypeError(
            f"must be from 0 to {SD_FENCE_MAX_KB} kB, BRD_SD_FENCE's range (got {text!r})")
    return value


def speed_m_s(text: str) -> float:
    """A driving speed in m/s (``--speed``), within what ArduPilot Rover takes at all (see
    :mod:`rover_nfs.mission.speed`): at least :data:`~rover_nfs.mission.speed.MIN_SPEED_M_S`,
    below which it ignores a speed, and at most
    :data:`~rover_nfs.mission.speed.MAX_SPEED_M_S`, beyond any Rover."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a speed in m/s (got {text!r})") from None
    if not (math.isfinite(value) and MIN_SPEED_M_S <= value <= MAX_SPEED_M_S):
        raise argparse.ArgumentTypeError(f"must be {speed_range_words()} (got {text!r})")
    return value


def picture_path(text: str) -> str:
    """A picture file name for ``--plot``: its extension picks the format; its folder must
    exist (see :func:`output_file`)."""
    if Path(text).suffix.lower() not in PICTURE_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"the picture's extension picks its format: use one of "
            f"{', '.join(PICTURE_SUFFIXES)} (got {text!r})"
        )
    return output_file(text)


def load_map_argument(text: str) -> Map:
    """A map file, or a built-in example written ``example:NAME``, read as
    ``rover_nfs.load_map`` reads it. ``vehicle:`` is for the commands that connect
    (:mod:`rover_nfs.cli.map_source`); here it is an error that says so."""
    from rover_nfs.examples import load_map

    if text.strip().lower() == "vehicle:":
        raise MapError("the vehicle's fence as the map is read by plan, mission, run and "
                       "upload --fence-map, with --connect URL; give a map file here",
                       source=text)

    return load_map(text)


def add_planning_arguments(parser: argparse.ArgumentParser, *, clearance_default_m: float,
                           clearance_help: str,
                           map_help: str = "map file, or example:paper / example:field"
                           ) -> None:
    """``MAP``, ``--start``, ``--planner`` and ``--clearance``, as ``plan`` and ``mission``
    take them (the goals: :func:`rover_nfs.cli.goals.add_goal_arguments`)."""
    from rover_nfs.planning import Planner

    parser.add_argument("map", metavar="MAP", help=map_help)
    parser.add_argument("--start", type=point_xy, metavar="X,Y",
                        help="start in metres (default: the map's start)")
    parser.add_argument("--planner", choices=[p.value for p in Planner], default="nfs",
                        help="planner to use (default: nfs)")
    parser.add_argument("--clearance", type=metres, default=clearance_default_m, metavar="M",
                        help=clearance_help)


def add_corner_arguments(parser: argparse.ArgumentParser, *, corners_default: str,
                         choices: tuple[str, ...]) -> None:
    """``--corners`` and ``--prefer``: how the corners Rover cuts are allowed for, and which
    of near-equal routes to drive (see :mod:`rover_nfs.planning.driving`)."""
    said = {"placed": "placed: the legs at the clearance + 0.2 m, each corner pushed out as "
                      "far as the track Rover drives through it needs, runs of small corners "
                      "merged (planned wide where that cannot keep the clearance)",
            "wide": "wide: the legs at the clearance + WP_RADIUS everywhere",
            "none": "none: the legs at the clearance, the corners as planned (Rover cuts "
                    "them)"}
    parser.add_argument("--corners", choices=choices, default=corners_default,
                        help="how the corners Rover cuts are allowed for: "
                             + "; ".join(said[c] for c in choices)
                             + f" (default: {corners_default})")
    parser.add_argument("--prefer", choices=PREFER_CHOICES, default="time",
                        help="with --corners placed, of the routes that keep the clearance: "
                             "time, the quickest to drive (by the model of Rover's driving) "
                             f"among those at most {LENGTH_EXCESS * 100:g}%% longer than the "
                             "shortest, as arriving sooner is what a run waits for; length, "
                             "the shortest (default: time)")


def add_driving_arguments(parser: argparse.ArgumentParser) -> None:
    """``--wp-speed`` and ``--wp-radius``: the vehicle's parameters the expected driving time
    and placed corners are worked out with (ArduPilot's defaults otherwise)."""
    parser.add_argument("--wp-speed", type=speed_m_s, metavar="M/S",
                        help="the rover's WP_SPEED, for the driving time and the corners "
                             "(default: ArduPilot's, 2)")
    parser.add_argument("--wp-radius", type=metres, metavar="M",
                        help="the rover's WP_RADIUS, likewise (default: ArduPilot's, 2)")


def driving_params(args: argparse.Namespace) -> DrivingParams:
    """The :class:`~rover_nfs.planning.corner_model.DrivingParams` of ``--wp-speed`` and
    ``--wp-radius`` (``--speed``, a mission's own speed, before ``--wp-speed``)."""
    values: dict[str, float] = {}
    speed = getattr(args, "speed", None) or args.wp_speed
    if speed is not None:
        values["WP_SPEED"] = speed
    if args.wp_radius is not None:
        values["WP_RADIUS"] = args.wp_radius
    return DrivingParams.from_params(values)
