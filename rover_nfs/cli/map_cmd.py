"""``rover-nfs map``: look at a map file as rover-nfs reads it (``check``), or write it in
another format (``convert``).

``check`` says what was read: the format, the boundary, every obstacle by name (polygon or
circle, size, where), the origin and the start and goal with where each came from, what the
reader decided (the role rule, renamed duplicates, parts not read) and what planning at a
clearance merges or changes. ``convert`` writes the map in any format that can be written,
then reads the written file back and says what the new format did not keep.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from rover_nfs.cli.arguments import DEFAULT_CLEARANCE_M, latlon, load_map_argument, metres
from rover_nfs.cli.exit_codes import ExitCode
from rover_nfs.cli.plan_cmd import frame_lines
from rover_nfs.errors import NoRouteError
from rover_nfs.geodesy import GeoOrigin, LocalFrame
from rover_nfs.maps.io import FORMATS, format_of_file, load_map, save_map
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.text import format_number, short_number

__all__ = ["compare_maps", "describe_map", "register"]

DESCRIPTION = """\
check: print what rover-nfs reads in a map file: the boundary, the obstacles by name, circles,
the origin, the start and goal and where each came from, what the reader decided for a file
without roles, and what planning at --clearance merges or changes.

convert: write the map of IN to OUT in the format OUT's extension (or --to) names, then read
OUT back and say what the new format did not keep (a .plan keeps no obstacle names, start or
goal, for example).
"""

EPILOG = """\
exit codes:
  0 done
  2 bad command-line arguments
  3 a map that cannot be read (the message names the file, the feature or line, the value),
    or one the output format cannot hold (a geographic format needs an origin: --origin)

examples:
  rover-nfs map check field.geojson
  rover-nfs map check example:field --clearance 2 --json
  rover-nfs map convert field.kml field.plan
  rover-nfs map convert paddock.json paddock.geojson --origin 52.0,5.0
"""

#: Obstacles ``check`` lists by default; ``--all`` lists every one.
LISTED_OBSTACLES = 20
#: How far (m) a shape read back may lie from the one written before it counts as changed:
#: the geographic formats round positions to 1e-7 degrees, about a centimetre.
SAME_SHAPE_M = 0.05


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "map", help="check a map file, or convert it to another format",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = parser.add_subparsers(dest="map_action", metavar="ACTION", required=True)
    check = actions.add_parser(
        "check", help="print what is read from a map file", description=DESCRIPTION,
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    check.add_argument("map", metavar="MAP", help="map file, or example:paper / example:field")
    check.add_argument("--clearance", type=metres, default=DEFAULT_CLEARANCE_M,
                       dest="clearance_m", metavar="M",
                       help="say what planning at this clearance (metres) merges or changes "
                            f"(default: {short_number(DEFAULT_CLEARANCE_M)})")
    check.add_argument("--all", action="store_true", dest="list_all",
                       help=f"list every obstacle (default: the first {LISTED_OBSTACLES})")
    check.add_argument("--json", action="store_true", help="print JSON instead of text")
    check.set_defaults(handler=run_check)
    convert = actions.add_parser(
        "convert", help="write a map in another format", description=DESCRIPTION,
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    convert.add_argument("input", metavar="IN", help="map file, or example:NAME")
    convert.add_argument("output", metavar="OUT", help="file to write")
    convert.add_argument("--to", choices=FORMATS, dest="format",
                         help="output format (default: from OUT's extension)")
    convert.add_argument("--origin", type=latlon, metavar="LAT,LON",
                         help="the geographic point of local (0, 0), for a map in local metres "
                              "written to a geographic format (replaces none the map has)")
    convert.set_defaults(handler=run_convert)


# --- check ---------------------------------------------------------------------------------


def _area_words(area_m2: float) -> str:
    if area_m2 >= 10_000.0:
        return f"{format_number(area_m2 / 10_000.0, '.2f')} ha"
    return f"{format_number(area_m2, '.1f')} m²"


def _place(map_: Map, x: float, y: float) -> str:
    text = f"x {format_number(x, '.1f')}, y {format_number(y, '.1f')}"
    if map_.origin is not None:
        lat, lon = LocalFrame(map_.origin).to_latlon(x, y)
        text += f" (lat {float(lat):.7f}, lon {float(lon):.7f})"
    return text


def _obstacle_json(map_: Map, obstacle: Obstacle) -> dict[str, Any]:
    polygon = obstacle.polygon
    out: dict[str, Any] = {"id": obstacle.id}
    if obstacle.circle is not None:
        (x, y), radius = obstacle.circle.center, obstacle.circle.radius_m
        out.update(shape="circle", radius_m=radius, area_m2=math.pi * radius * radius)
    else:
        centre = polygon.centroid
        x, y = float(centre.x), float(centre.y)
        out.update(shape="polygon", vertices=len(polygon.exterior.coords) - 1,
                   area_m2=float(polygon.area), convex=obstacle.is_convex)
    out.update(x_m=x, y_m=y)
    if map_.origin is not None:
        lat, lon = LocalFrame(map_.origin).to_latlon(x, y)
        out.update(lat_deg=float(lat), lon_deg=float(lon))
    return out


def _obstacle_line(map_: Map, item: dict[str, Any]) -> str:
    if item["shape"] == "circle":
        shape = f"circle, radius {short_number(item['radius_m'])} m"
    else:
        shape = (f"polygon of {item['vertices']} vertices"
                 + ("" if item["convex"] else ", not convex"))
    return (f"  {item['id']}: {shape}, {_area_words(item['area_m2'])}, at "
            f"{_place(map_, item['x_m'], item['y_m'])}")


def _boundary_json(map_: Map) -> dict[str, Any] | None:
    if map_.boundary is None:
        return None
    min_x, min_y, max_x, max_y = map_.boundary.bounds
    out: dict[str, Any] = {"area_m2": float(map_.boundary.area),
                           "width_m": max_x - min_x, "height_m": max_y - min_y,
                           "holes": len(map_.boundary.interiors)}
    if map_.boundary_circle is not None:
        (x, y) = map_.boundary_circle.center
        out.update(shape="circle", radius_m=map_.boundary_circle.radius_m, x_m=x, y_m=y)
    else:
        out.update(shape="polygon", vertices=len(map_.boundary.exterior.coords) - 1)
    return out


def describe_map(map_: Map, *, clearance_m: float) -> dict[str, Any]:
    """What ``map check`` prints, as plain data (its ``--json``)."""
    from rover_nfs.planning import prepare

    try:
        prepared = prepare(map_, clearance_m)
        # Both views: merges at the clearance (exact) and hulls merged again (nfs).
        prepared.exact_scene  # noqa: B018
        prepared.nfs_scene  # noqa: B018
        planning: dict[str, Any] = {"clearance_m": clearance_m,
                                    "changes": [c.to_json() for c in prepared.changes],
                                    "summary": prepared.warnings}
    except NoRouteError as err:  # the clearance leaves no room: say so, do not fail
        planning = {"clearance_m": clearance_m, "changes": [], "summary": [],
                    "error": str(err)}
    obstacles = [_obstacle_json(map_, o) for o in map_.obstacles]
    return {
        "name": map_.name,
        "boundary": _boundary_json(map_),
        "obstacles": obstacles,
        "circles": sum(1 for o in obstacles if o["shape"] == "circle")
        + (map_.boundary_circle is not None),
        "origin": None if map_.origin is None else {
            "lat_deg": map_.origin.lat_deg, "lon_deg": map_.origin.lon_deg,
            "alt_m": map_.origin.alt_m, "source": map_.origin_source},
        "start": None if map_.start is None else {
            "x_m": map_.start[0], "y_m": map_.start[1], "source": map_.start_source},
        "goal": None if map_.goal is None else {
            "x_m": map_.goal[0], "y_m": map_.goal[1], "source": map_.goal_source},
        "notes": list(map_.notes),
        "planning": planning,
    }


def _check_lines(map_: Map, source: str, fmt: str | None, described: dict[str, Any],
                 list_all: bool) -> list[str]:
    obstacles = described["obstacles"]
    circles = sum(1 for o in obstacles if o["shape"] == "circle")
    kinds = f"{len(obstacles)} obstacle{'s' if len(obstacles) != 1 else ''}" + (
        f" ({circles} circle{'s' if circles != 1 else ''})" if circles else "")
    lines = [f"map {source}" + (f" ({fmt})" if fmt else "") + f": {kinds}, "
             + ("a boundary" if map_.boundary is not None else "no boundary")]
    boundary = described["boundary"]
    if boundary is None:
        lines.append("boundary: none (the rover may go anywhere outside the obstacles)")
    elif boundary["shape"] == "circle":
        lines.append(f"boundary: circle, radius {short_number(boundary['radius_m'])} m, around "
                     f"{_place(map_, boundary['x_m'], boundary['y_m'])} (planned within as "
                     f"a polygon inscribed in it)")
    else:
        holes = boundary["holes"]
        lines.append(
            f"boundary: polygon of {boundary['vertices']} vertices, "
            f"{_area_words(boundary['area_m2'])}, {format_number(boundary['width_m'], '.1f')} "
            f"x {format_number(boundary['height_m'], '.1f')} m"
            + (f", {holes} hole{'s' if holes != 1 else ''}" if holes else ""))
    if obstacles:
        shown = obstacles if list_all else obstacles[:LISTED_OBSTACLES]
        lines.append(f"obstacles ({len(obstacles)}):")
        lines.extend(_obstacle_line(map_, item) for item in shown)
        if len(shown) < len(obstacles):
            lines.append(f"  ... and {len(obstacles) - len(shown):,} more (--all lists "
                         "every one)")
    lines.extend(frame_lines(map_))
    planning = described["planning"]
    clearance = short_number(planning["clearance_m"])
    if "error" in planning:
        lines.append(f"planning at clearance {clearance} m: {planning['error']}")
    elif planning["summary"]:
        lines.extend(f"planning at clearance {clearance} m: {line}"
                     for line in planning["summary"])
    else:
        lines.append(f"planning at clearance {clearance} m: nothing merged or changed")
    return lines


def _format_of(text: str) -> str | None:
    """The format the file is read as (``None`` for a built-in example)."""
    if text.startswith("example:"):
        return None
    return format_of_file(text)


def run_check(args: argparse.Namespace) -> int:
    map_ = load_map_argument(args.map)
    described = describe_map(map_, clearance_m=args.clearance_m)
    if args.json:
        described = {"file": args.map, "format": _format_of(args.map)} | described
        json.dump(described, sys.stdout, indent=2, allow_nan=False)
        print()
        return ExitCode.OK
    for line in _check_lines(map_, args.map, _format_of(args.map), described, args.list_all):
        print(line)
    return ExitCode.OK


# --- convert -------------------------------------------------------------------------------


def _shape_changed(a: Obstacle, b: Obstacle) -> bool:
    if (a.circle is None) != (b.circle is None):
        return True
    return bool(a.polygon.hausdorff_distance(b.polygon) > SAME_SHAPE_M)


def compare_maps(written: Map, read_back: Map) -> list[str]:
    """What ``read_back`` (the written file, read again) lost or changed of ``written``, as
    sentences; empty when the two are the same map (shapes within :data:`SAME_SHAPE_M`)."""
    lost: list[str] = []
    if (written.boundary is None) != (read_back.boundary is None):
        lost.append("the boundary" if written.boundary is not None else
                    "no boundary (one was added)")
    elif written.boundary is not None and read_back.boundary is not None and (
            written.boundary.hausdorff_distance(read_back.boundary) > SAME_SHAPE_M):
        lost.append("the boundary's shape")
    if (written.boundary_circle is None) != (read_back.boundary_circle is None):
        lost.append("the boundary as a circle")
    for name in ("start", "goal", "origin"):
        if getattr(written, name) is not None and getattr(read_back, name) is None:
            lost.append(f"the {name}")
    if len(written.obstacles) != len(read_back.obstacles):
        lost.append(f"the number of obstacles ({len(written.obstacles)} written, "
                    f"{len(read_back.obstacles)} read back)")
        return lost
    pairs = _matched(written.obstacles, read_back.obstacles)
    kept_ids = {o.id for o in read_back.obstacles}
    renamed = sum(o.id not in kept_ids for o in written.obstacles)
    if renamed:
        lost.append(f"the names of {renamed} obstacle{'s' if renamed != 1 else ''}")
    circles = sum((a.circle is not None) and b.circle is None for a, b in pairs)
    if circles:
        lost.append(f"{circles} circle{'s' if circles != 1 else ''} (written as polygons)")
    reshaped = sum(_shape_changed(a, b) for a, b in pairs)
    if reshaped > circles:
        lost.append(f"the shapes of {reshaped - circles} obstacles")
    return lost


def _matched(written: tuple[Obstacle, ...], read_back: tuple[Obstacle, ...]
             ) -> list[tuple[Obstacle, Obstacle]]:
    """Each written obstacle with the one read back for it: the one of the same id, else the
    one nearest its centre (a format may keep no names, or write circles after polygons)."""
    import shapely

    by_id = {o.id: o for o in read_back}
    tree = shapely.STRtree([o.polygon for o in read_back])
    pairs = []
    for obstacle in written:
        match = by_id.get(obstacle.id)
        if match is None:
            nearest = tree.nearest(obstacle.polygon.centroid)
            match = read_back[int(nearest)]
        pairs.append((obstacle, match))
    return pairs


def run_convert(args: argparse.Namespace) -> int:
    map_ = load_map_argument(args.input)
    if args.origin is not None:
        import dataclasses

        map_ = dataclasses.replace(map_, origin=GeoOrigin(*args.origin),
                                   origin_source="--origin")
    save_map(map_, args.output, format=args.format)
    read_back = load_map(args.output, format=args.format)
    fmt = args.format or format_of_file(args.output)
    circles = sum(o.circle is not None for o in map_.obstacles)
    print(f"wrote {args.output} ({fmt}): {len(map_.obstacles)} obstacles"
          + (f" ({circles} circles)" if circles else "")
          + (", a boundary" if map_.boundary is not None else ", no boundary"))
    lost = compare_maps(map_, read_back)
    if lost:
        print(f"note: read back, {args.output} does not keep: {'; '.join(lost)}")
    else:
        print(f"read back: the same map (shapes within {short_number(SAME_SHAPE_M)} m)")
    return ExitCode.OK

