"""``rover-nfs upload``: put a mission file (and a fence) on a vehicle, and prove it arrived."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from rover_nfs.cli.arguments import DEFAULT_CLEARANCE_M, load_map_argument, metres
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.map_source import VEHICLE_MAP, download_map, is_vehicle_map
from rover_nfs.cli.transfer_common import (
    TRANSFER_EXIT_CODES,
    ProgressBars,
    add_link_arguments,
    add_transfer_argument,
    file_with_suffix,
    map_frame,
    open_link,
)
from rover_nfs.errors import LinkError, UnsafeRunError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.link import VehicleLink
from rover_nfs.maps.model import Map
from rover_nfs.mission import (
    Fence,
    FenceCapacity,
    FenceError,
    Mission,
    fit_map_fence,
    load_mission_file,
)
from rover_nfs.mission.fence_capacity import SD_FENCE_PARAM, fence_storage_bytes
from rover_nfs.mission.files import READ_SUFFIXES
from rover_nfs.run.params import read_params_if_present
from rover_nfs.run.position import (
    VehicleFix,
    VehiclePositionError,
    distance_words,
    mission_distance_m,
    read_vehicle_fix,
)
from rover_nfs.run.safety import vehicle_outside_fence
from rover_nfs.text import short_number

#: How far from the vehicle a mission's first waypoint may lie without --force: a field is a
#: few hundred metres across; a mission kilometres away is for another place.
DEFAULT_MAX_DISTANCE_M = 1000.0
#: How long to wait for the vehicle's position before uploading without that check.
POSITION_WAIT_S = 3.0

DESCRIPTION = """\
Upload FILE (a QGC WPL 110 mission, .waypoints or the .txt of MAVProxy's `wp save`, or a
QGroundControl .plan; told apart by content) to the vehicle on --connect, with
its fence: the .plan's geofence and rally points, or --fence-map MAP (the map's boundary as an
inclusion polygon and each obstacle, inflated by --clearance, as an exclusion polygon), which
replaces the file's geofence. The fence goes first: if it fails, no mission is uploaded.
The fence must fit the vehicle's fence storage (its BRD_SD_FENCE, else ArduPilot's 672 bytes,
84 items): a --fence-map fence that does not is simplified within --clearance (what changed is
printed), a file's own fence is refused before anything is sent (exit code 3).

Before anything is sent, the mission's first waypoint is compared with where the vehicle
reports it stands: further than --max-distance (a mission for another field, or the wrong
vehicle) is refused unless --force is given. So is a fence (--fence-map, or the .plan's) that
the vehicle stands outside of: outside an inclusion zone or inside an exclusion zone, ArduPilot
breaches as soon as the fence is enabled (exit code 12). A vehicle that reports no position
within a few seconds (no GPS fix yet) gets a warning, and the upload goes on.

Each upload counts as done only when the vehicle accepts it and the list read back from the
vehicle matches what was sent, field by field (--no-verify skips the read-back; it is still
made when the vehicle's final acknowledgement is lost, and then decides).
"""

EPILOG = TRANSFER_EXIT_CODES + """\
  10 the mission's first waypoint is more than --max-distance from the vehicle (see --force)
  12 the vehicle stands outside the fence being uploaded (see --force)

examples:
  rover-nfs upload mission.waypoints --connect tcp:127.0.0.1:5760
  rover-nfs upload saved-by-mavproxy.txt --connect udp:0.0.0.0:14550
  rover-nfs upload mission.plan --connect udp:0.0.0.0:14550 --fence-map field.json --clearance 2
  rover-nfs upload mission.waypoints --connect /dev/ttyUSB0,57600 --retries 15
  rover-nfs upload mission.plan --connect udp:0.0.0.0:14550 --fence-map vehicle:
"""


class _FenceNeedsAMap(argparse.Action):
    """``--fence`` is a flag in ``run``, ``mission``, ``download`` and ``clear``; an upload
    needs the fence's map, so point at the option that takes it."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        parser.error("upload takes the fence's map as --fence-map MAP (a map file or "
                     "example:NAME); a .plan file's own geofence goes up without it")


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "upload",
        help="upload a mission file (and fence) to a vehicle and verify it",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("file", metavar="FILE", type=file_with_suffix(*READ_SUFFIXES),
                        help="the mission: .waypoints or .txt (QGC WPL 110), or .plan")
    parser.add_argument("--fence-map", metavar="MAP",
                        help="upload a geofence built from MAP (a map file or example:NAME); "
                             "vehicle: keeps the vehicle's own fence (and uploads no other, "
                             "not even the .plan's)")
    parser.add_argument("--fence", nargs="?", action=_FenceNeedsAMap, help=argparse.SUPPRESS)
    parser.add_argument("--clearance", type=metres, default=DEFAULT_CLEARANCE_M, metavar="M",
                        help="metres the fence's exclusion polygons add around each obstacle "
                             f"(default: {short_number(DEFAULT_CLEARANCE_M)})")
    parser.add_argument("--max-distance", type=metres, default=DEFAULT_MAX_DISTANCE_M,
                        metavar="M",
                        help="metres the mission's first waypoint may lie from the vehicle "
                             f"(default: {short_number(DEFAULT_MAX_DISTANCE_M)})")
    parser.add_argument("--force", action="store_true",
                        help="upload even when the mission is further than --max-distance "
                             "from the vehicle, or the vehicle stands outside the fence being "
                             "uploaded (a warning is printed)")
    parser.add_argument("--no-verify", action="store_true",
                        help="do not read the upload back (unless the final ACK is lost)")
    add_link_arguments(parser)
    add_transfer_argument(parser)
    parser.set_defaults(handler=run)


def _load(args: argparse.Namespace) -> tuple[list[tuple[str, Mission]], Fence | None,
                                            tuple[Map, LocalFrame] | None]:
    """What to upload, in order (fence, rally points, mission), the fence among them (with
    its zones' names, for messages), and the --fence-map's map and frame, whose fence is made
    once the vehicle says how much it holds; read before connecting."""
    uploads: list[tuple[str, Mission]] = []
    fence: Fence | None = None
    plan = load_mission_file(args.file)
    mission = plan.mission
    if plan.fence is not None and (plan.fence.polygons or plan.fence.circles) and (
            not args.fence_map):
        fence = plan.fence
        uploads.append(("fence", fence.to_mission()))
    if plan.rally is not None and plan.rally.points:
        uploads.append(("rally", plan.rally.to_mission()))
    fence_map: tuple[Map, LocalFrame] | None = None
    if args.fence_map and not is_vehicle_map(args.fence_map):
        map_ = load_map_argument(args.fence_map)
        fence_map = (map_, map_frame(map_, args.fence_map))
    uploads.append(("mission", mission))
    return uploads, fence, fence_map


def vehicle_fence_capacity(link: VehicleLink) -> FenceCapacity:
    """How much fence the vehicle holds (its ``BRD_SD_FENCE``); one that does not say (or
    lacks the parameter) is taken to hold ArduPilot's 672 bytes."""
    try:
        # FENCE_ENABLE beside it: ArduPilot stays silent about a parameter it lacks, and a
        # reply to one of the two tells the other is missing.
        params = read_params_if_present(link, [SD_FENCE_PARAM, "FENCE_ENABLE"],
                                        timeout_s=POSITION_WAIT_S)
    except LinkError:
        params = {}
    return FenceCapacity.from_params(params)


def fit_fence(link: VehicleLink, uploads: list[tuple[str, Mission]], fence: Fence | None,
              fence_map: tuple[Map, LocalFrame] | None, *, clearance_m: float) -> Fence | None:
    """The fence to upload, fitted to what the vehicle holds: the --fence-map's, simplified
    to fit (what was, printed) and put first in ``uploads``; a file's own fence checked (it
    has no map to be simplified within)."""
    if fence is None and fence_map is None:
        return None
    capacity = vehicle_fence_capacity(link)
    if fence_map is not None:
        map_, frame = fence_map
        fitted = fit_map_fence(map_, clearance_m=clearance_m, frame=frame, capacity=capacity,
                               without_fence="leave out --fence-map")
        for line in fitted.notes:
            print(line)
        uploads.insert(0, ("fence", fitted.fence.to_mission()))
        return fitted.fence
    assert fence is not None
    if not capacity.fits(fence):
        raise FenceError(
            f"the file's geofence does not fit the vehicle: it {capacity.needs(fence)}, and the "
            f"vehicle holds {capacity.describe()}; simplify it, set {SD_FENCE_PARAM} (kB of the "
            "SD card for the fence, then reboot), or give --fence-map MAP (simplified to fit)",
            field="geoFence", value=fence_storage_bytes(fence))
    return fence


def vehicle_fix_or_warn(link: VehicleLink) -> VehicleFix | None:
    """The vehicle's position, or ``None`` with a warning that it could not be checked."""
    try:
        return read_vehicle_fix(link, timeout_s=POSITION_WAIT_S)
    except VehiclePositionError as error:
        print(f"warning: {error}; the mission's distance from it and the fence around it were "
              "not checked", file=sys.stderr)
        return None


def check_distance(fix: VehicleFix, mission: Mission, *, max_distance_m: float,
                   force: bool) -> None:
    """Refuse (with ``force``: warn about) a mission whose first waypoint is far from the
    vehicle."""
    found = mission_distance_m(mission, fix)
    if found is None:
        return
    away_m, seq = found
    if away_m <= max_distance_m:
        return
    text = (f"the mission's first waypoint (item {seq}) is {distance_words(away_m)} from the "
            f"vehicle, which stands at {fix.describe()}: more than --max-distance "
            f"{short_number(max_distance_m)} m")
    if not force:
        raise VehiclePositionError(f"{text}; not uploaded (a mission for another place, or the "
                                   "wrong vehicle?): --force uploads it anyway")
    print(f"warning: {text}; uploading anyway (--force)", file=sys.stderr)


def check_inside_fence(fix: VehicleFix, fence: Fence, *, force: bool) -> None:
    """Refuse (with ``force``: warn about) a fence the vehicle stands outside of."""
    problems = vehicle_outside_fence(fence, (fix.lat_deg, fix.lon_deg))
    if not problems:
        return
    text = (f"{'; and '.join(problems)} of the fence being uploaded: ArduPilot breaches it as "
            "soon as it is enabled (FENCE_ENABLE 1), and its FENCE_ACTION takes over")
    if not force:
        raise UnsafeRunError(f"not uploaded: {text}; drive the vehicle inside it, or --force "
                             "uploads it anyway")
    print(f"warning: {text}; uploading anyway (--force)", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    uploads, fence, fence_map = _load(args)
    with open_link(args) as link, ProgressBars(enabled=not args.quiet) as bars:
        if args.fence_map and is_vehicle_map(args.fence_map):
            # The vehicle's own fence: kept as it is (nothing to upload), and checked below.
            fence = download_map(link, args).fence
            print(f"fence: the vehicle's own ({VEHICLE_MAP}), kept as it is")
        else:
            fence = fit_fence(link, uploads, fence, fence_map, clearance_m=args.clearance)
        fix = vehicle_fix_or_warn(link)
        if fix is not None:
            check_distance(fix, uploads[-1][1], max_distance_m=args.max_distance,
                           force=args.force)
            if fence is not None:
                check_inside_fence(fix, fence, force=args.force)
        for label, mission in uploads:
            if label == "mission":
                mission = link.mission_for_vehicle(mission)
            report = link.upload(mission, verify=not args.no_verify, progress=bars,
                                 transfer=args.transfer)
            bars.close()
            print(f"{label}: {report.summary}")
            print(f"  content sha256 {report.content_hash}")
    return ExitCode.OK
