"""Seeded random maps for tests and benchmarks (public, like ``trio.testing``).

:func:`random_field` scatters rotated rectangles in a square field, at least ``spacing_m``
apart, so the field has the paper's "free space between any two obstacles" at the chosen
spacing. The field grows with the obstacle count so the density stays the same.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.affinity import rotate, translate
from shapely.geometry import Point, Polygon, box
from shapely.strtree import STRtree

from rover_nfs.geometry import inflate
from rover_nfs.maps.model import Map, Obstacle

__all__ = ["orchard", "random_endpoints", "random_field"]


def random_field(
    n_obstacles: int,
    *,
    seed: int,
    size_range_m: tuple[float, float] = (5.0, 25.0),
    spacing_m: float = 4.0,
    density: float = 0.12,
    with_boundary: bool = True,
) -> Map:
    """A map of ``n_obstacles`` rotated rectangles, spaced at least ``spacing_m`` apart.

    ``density`` is the share of the field the rectangles cover (about). The field is a square
    with its corner at (0, 0); the map's start and goal are on the middle of its west and east
    edges, 1 m inside. Raises ``ValueError`` if the rectangles do not fit.
    """
    rng = np.random.default_rng(seed)
    lo, hi = size_range_m
    mean_area = ((lo + hi) / 2.0) ** 2
    side_m = math.sqrt(max(n_obstacles, 1) * mean_area / density)
    start = (1.0, side_m / 2.0)
    goal = (side_m - 1.0, side_m / 2.0)
    keep_clear = [Point(start).buffer(spacing_m + 1.0), Point(goal).buffer(spacing_m + 1.0)]
    placed: list[Polygon] = []
    grown: list[Polygon] = []
    tree: STRtree | None = None
    indexed = 0
    attempts = 0
    while len(placed) < n_obstacles:
        attempts += 1
        if attempts > 200 * max(n_obstacles, 10):
            raise ValueError(f"could not place {n_obstacles} obstacles (seed {seed})")
        w, h = rng.uniform(lo, hi, size=2)
        cx, cy = rng.uniform(0.0, side_m, size=2)
        rect = rotate(box(-w / 2, -h / 2, w / 2, h / 2), float(rng.uniform(0.0, 180.0)))
        rect = translate(rect, float(cx), float(cy))
        if not shapely.contains(box(0, 0, side_m, side_m), rect):
            continue
        if any(rect.intersects(k) for k in keep_clear):
            continue
        halo = rect.buffer(spacing_m / 2.0)
        # The halos placed so far: those in the index, then the few placed since it was
        # built (rebuilding it for every attempt made a field of 10,000 take minutes).
        if tree is not None and len(tree.query(halo, predicate="intersects")):
            continue
        if len(grown) > indexed and shapely.intersects(
                np.asarray(grown[indexed:], dtype=object), halo).any():
            continue
        placed.append(shapely.orient_polygons(rect))
        grown.append(halo)
        if len(grown) - indexed > max(32, indexed // 4):
            tree, indexed = STRtree(grown), len(grown)
    obstacles = tuple(Obstacle(f"rect-{i + 1}", p) for i, p in enumerate(placed))
    boundary = box(-spacing_m, -spacing_m, side_m + spacing_m, side_m + spacing_m)
    return Map(
        obstacles=obstacles,
        boundary=shapely.orient_polygons(boundary) if with_boundary else None,
        start=start,
        goal=goal,
        name=f"random-{n_obstacles}-seed{seed}",
    )


def random_endpoints(
    map_: Map, count: int, *, seed: int, clearance_m: float = 0.0
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """``count`` (start, goal) pairs in free space, at least half the field apart."""
    rng = np.random.default_rng(seed)
    if map_.boundary is not None:
        xmin, ymin, xmax, ymax = map_.boundary.bounds
    else:
        xmin, ymin, xmax, ymax = shapely.union_all([o.polygon for o in map_.obstacles]).bounds
    inner = (xmin + clearance_m + 1, ymin + clearance_m + 1, xmax - clearance_m - 1,
             ymax - clearance_m - 1)
    # The planner inflates with mitred corners, which reach further than a round buffer.
    grown = [inflate(o.polygon, o.margin_m(clearance_m) + 0.01) for o in map_.obstacles]
    tree = STRtree(grown) if grown else None
    span = math.hypot(xmax - xmin, ymax - ymin)

    def free_point() -> tuple[float, float]:
        while True:
            p = (float(rng.uniform(inner[0], inner[2])), float(rng.uniform(inner[1], inner[3])))
            if tree is None or not len(tree.query(Point(p), predicate="intersects")):
                return p

    pairs: list[tuple[tuple[float, float], tuple[float, float]]] = []
    while len(pairs) < count:
        a, b = free_point(), free_point()
        if math.dist(a, b) >= span / 2.0:
            pairs.append((a, b))
    return pairs


def orchard(
    rows: int,
    trees_per_row: int,
    *,
    seed: int,
    row_spacing_m: float = 6.0,
    tree_spacing_m: float = 4.0,
    radius_range_m: tuple[float, float] = (0.4, 1.1),
    missing: float = 0.03,
    sheds: int = 2,
) -> Map:
    """An orchard: ``rows`` rows of ``trees_per_row`` trees (12-gons of a random radius in
    ``radius_range_m``), rows ``row_spacing_m`` apart running east, trees ``tree_spacing_m``
    apart, a share ``missing`` of them left out, and ``sheds`` 8 × 5 m sheds in the headland.

    The boundary leaves a 10 m headland around the rows. The start is in the south-west
    headland; the goal in the middle of the top row's alley, so a route must cross the rows
    through gaps or go round them. Tree ids are ``tree-ROW-INDEX``.
    """
    rng = np.random.default_rng(seed)
    headland_m = 10.0
    width_m = (trees_per_row - 1) * tree_spacing_m
    height_m = (rows - 1) * row_spacing_m
    angles = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
    unit = np.column_stack([np.cos(angles), np.sin(angles)])
    radii = rng.uniform(*radius_range_m, size=(rows, trees_per_row))
    keep = rng.random((rows, trees_per_row)) >= missing
    obstacles: list[Obstacle] = []
    for r in range(rows):
        for t in range(trees_per_row):
            if keep[r, t]:
                centre = np.array([t * tree_spacing_m, r * row_spacing_m])
                obstacles.append(Obstacle(f"tree-{r}-{t}",
                                          Polygon(centre + radii[r, t] * unit)))
    for k in range(sheds):
        x0 = -headland_m + 1.0 + k * 12.0
        obstacles.append(Obstacle(f"shed-{k + 1}", shapely.orient_polygons(
            box(x0, height_m + 3.0, x0 + 8.0, height_m + 8.0))))
    boundary = box(-headland_m, -headland_m, width_m + headland_m, height_m + headland_m)
    return Map(
        obstacles=tuple(obstacles),
        boundary=shapely.orient_polygons(boundary),
        start=(-headland_m / 2.0, -headland_m / 2.0),
        goal=(width_m / 2.0 + tree_spacing_m / 2.0, height_m - row_spacing_m / 2.0),
        name=f"orchard-{rows}x{trees_per_row}-seed{seed}",
    )
