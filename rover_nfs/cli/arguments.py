"""Argument types and loaders shared by the subcommands (points, distances, maps)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rover_nfs.maps.local_json import MAX_LOCAL_DISTANCE_M
from rover_nfs.maps.model import Map

__all__ = ["PICTURE_SUFFIXES", "load_map_argument", "metres", "picture_path", "point_xy"]

#: The picture formats ``--plot`` writes, by file extension.
PICTURE_SUFFIXES = (".png", ".svg", ".pdf")


def point_xy(text: str) -> tuple[float, float]:
    """``X,Y`` in metres (east, north), for ``--start`` and ``--goal``."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y in metres, e.g. 12.5,-3 (got {text!r})"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"coordinates must be finite (got {text!r})")
    if math.hypot(x, y) > MAX_LOCAL_DISTANCE_M:
        raise argparse.ArgumentTypeError(
            f"point is more than {MAX_LOCAL_DISTANCE_M / 1000.0:g} km from the map origin "
            f"(got {text!r})"
        )
    return (x, y)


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
            f"must be at most {MAX_LOCAL_DISTANCE_M:g} m, the size of the largest map "
            f"(got {text!r})"
        )
    return value


def picture_path(text: str) -> str:
    """A picture file name for ``--plot``: its extension picks the format."""
    if Path(text).suffix.lower() not in PICTURE_SUFFIXES:
        raise argparse.ArgumentTypeError(
            f"the picture's extension picks its format: use one of "
            f"{', '.join(PICTURE_SUFFIXES)} (got {text!r})"
        )
    return text


def load_map_argument(text: str) -> Map:
    """A map file, or a built-in example written ``example:NAME``."""
    from rover_nfs.examples import EXAMPLE_PREFIX, load_example
    from rover_nfs.maps.io import load_map

    if text.startswith(EXAMPLE_PREFIX):
        return load_example(text[len(EXAMPLE_PREFIX):])
    return load_map(text)


def add_planning_arguments(parser: argparse.ArgumentParser, *, clearance_default_m: float,
                           clearance_help: str) -> None:
    """``MAP``, ``--start``, ``--goal``, ``--planner`` and ``--clearance``, as ``plan`` and
    ``mission`` take them."""
    from rover_nfs.planning import Planner

    parser.add_argument("map", metavar="MAP", help="map file, or example:paper / example:field")
    parser.add_argument("--start", type=point_xy, metavar="X,Y",
                        help="start in metres (default: the map's start)")
    parser.add_argument("--goal", type=point_xy, metavar="X,Y",
                        help="goal in metres (default: the map's goal)")
    parser.add_argument("--planner", choices=[p.value for p in Planner], default="nfs",
                        help="planner to use (default: nfs)")
    parser.add_argument("--clearance", type=metres, default=clearance_default_m, metavar="M",
                        help=clearance_help)
