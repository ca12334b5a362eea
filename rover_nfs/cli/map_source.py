"""Where a command's MAP comes from: a map file, a built-in example, or ``vehicle:``, the fence
the vehicle on ``--connect`` holds (:mod:`rover_nfs.run.vehicle_map`).

``run`` always connects, so its ``vehicle:`` is read on the run's own link. ``plan`` and
``mission`` connect only for ``vehicle:``, read the fence and close the link again; their link
options are the transfer commands' (:func:`~rover_nfs.cli.transfer_common.add_link_arguments`)
and are checked by them, once MAP is known to need them: a one-shot plan of a file loads
neither the link nor pymavlink, not even to build its parser.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from rover_nfs.cli.arguments import load_map_argument
from rover_nfs.maps.model import Map

if TYPE_CHECKING:
    from rover_nfs.link import VehicleLink
    from rover_nfs.run.vehicle_map import VehicleMap

__all__ = ["MAP_HELP", "VEHICLE_MAP", "add_vehicle_map_arguments", "check_map_link",
           "download_map", "is_vehicle_map", "load_map_or_vehicle", "open_vehicle_link"]

#: The MAP that names the vehicle's own fence (:data:`rover_nfs.run.vehicle_map.VEHICLE_MAP`,
#: said here again so that telling it from a file name loads nothing of the link).
VEHICLE_MAP = "vehicle:"

#: How the MAP argument's help names its choices.
MAP_HELP = ("map file, example:paper / example:field, or vehicle: (the fence the vehicle on "
            "--connect holds)")

#: The link options of :func:`add_vehicle_map_arguments`: (option, metavar).
_LINK_OPTIONS = (("--connect", "URL"), ("--target-system", "N"), ("--timeout", "S"),
                 ("--retries", "N"), ("--signing-key", "FILE|PASSPHRASE"),
                 ("--source-system", "N"), ("--source-component", "N"),
                 ("--transfer", "auto|ftp|mission"))


def is_vehicle_map(text: str) -> bool:
    """Whether a MAP argument names the vehicle's own fence (``vehicle:``, any case)."""
    return text.strip().lower() == VEHICLE_MAP


def add_vehicle_map_arguments(parser: argparse.ArgumentParser, command: str) -> None:
    """The link options, for a command (``plan``, ``mission``) that connects only to read MAP
    ``vehicle:``; taken as text here, and checked as ``rover-nfs download`` checks them by
    :func:`open_vehicle_link`."""
    group = parser.add_argument_group(
        "link (only with MAP vehicle:)",
        f"The vehicle whose fence is the map: as for 'rover-nfs download' (see its --help). "
        f"'rover-nfs {command} vehicle: --connect URL' reads the fence, then plans offline.")
    for option, metavar in _LINK_OPTIONS:
        group.add_argument(option, metavar=metavar, dest=f"link_{option[2:].replace('-', '_')}",
                           help=argparse.SUPPRESS if option != "--connect" else
                           "the vehicle's link (tcp:HOST:PORT, udp:HOST:PORT, a serial device, "
                           "auto); also --target-system, --timeout, --retries, --signing-key, "
                           "--source-system, --source-component and --transfer")


def check_map_link(args: argparse.Namespace) -> str | None:
    """What is wrong with MAP and the link options together, as a usage error says it
    (``None``: nothing): ``vehicle:`` needs ``--connect``, and the link options are only for
    ``vehicle:``."""
    given = [option for option, _ in _LINK_OPTIONS if _link_value(args, option) is not None]
    if is_vehicle_map(args.map):
        if "--connect" not in given:
            return (f"MAP {VEHICLE_MAP} is the fence the vehicle holds: give its link with "
                    "--connect URL")
    elif given:
        return (f"argument {given[0]}: only with MAP {VEHICLE_MAP} (the vehicle's fence as the "
                f"map); {args.map} is read from its file")
    return None


def _link_value(args: argparse.Namespace, option: str) -> str | None:
    value: str | None = getattr(args, f"link_{option[2:].replace('-', '_')}", None)
    return value


def open_vehicle_link(args: argparse.Namespace, *, stdout_is_data: bool = False) -> VehicleLink:
    """The link the options of :func:`add_vehicle_map_arguments` name, parsed as ``rover-nfs
    download`` parses them (its errors and exit code 2; its defaults). ``stdout_is_data``: the
    vehicle found is said on stderr (``--json``)."""
    from rover_nfs.cli.transfer_common import (
        add_link_arguments,
        add_transfer_argument,
        open_link,
    )

    parser = argparse.ArgumentParser(prog=f"rover-nfs {args.command} (MAP {VEHICLE_MAP})")
    add_link_arguments(parser)
    add_transfer_argument(parser)
    argv = [f"{option}={value}" for option, _ in _LINK_OPTIONS
            if (value := _link_value(args, option)) is not None]
    for name, value in vars(parser.parse_args(argv)).items():
        setattr(args, name, value)
    announce = (lambda line: print(line, file=sys.stderr)) if stdout_is_data else print
    return open_link(args, announce=announce)


def download_map(link: VehicleLink, args: argparse.Namespace) -> VehicleMap:
    """The map the vehicle on ``link`` holds, downloaded as ``--transfer`` says."""
    from rover_nfs.run.vehicle_map import read_vehicle_map

    return read_vehicle_map(link, transfer=args.transfer)


def load_map_or_vehicle(args: argparse.Namespace, *, stdout_is_data: bool = False) -> Map:
    """MAP: the file or example, or for ``vehicle:`` the fence read over a link opened for it
    and closed again (see :func:`open_vehicle_link`)."""
    if not is_vehicle_map(args.map):
        return load_map_argument(args.map)
    with open_vehicle_link(args, stdout_is_data=stdout_is_data) as link:
        return download_map(link, args).map
