"""Planner properties on seeded random maps, checked independently with shapely.

Spaced maps are the paper's setting; messy maps add what the paper excludes: touching,
overlapping and collinear obstacles, non-convex shapes and a non-convex boundary.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from planning_checks import assert_route_valid, brute_force_length_m
from shapely.affinity import rotate, translate
from shapely.geometry import Polygon, box

from rover_nfs import Map, NoRouteError, plan, prepare
from rover_nfs.testing import random_endpoints, random_field

#: NFS's corners on merged hulls sit micrometres from the exact view's (the node offset points
#: along different edges), so "exact <= NFS" holds to this many metres.
CORNER_SLACK_M = 1e-5


def messy_map(seed: int) -> Map:
    """Rectangles on a coarse grid (so edges align and touch), L-shapes and triangles."""
    rng = np.random.default_rng(seed)
    shapes: list[Polygon] = []
    for _ in range(int(rng.integers(2, 9))):
        kind = rng.integers(0, 4)
        x, y = (float(v) for v in rng.integers(0, 10, size=2) * 5.0)
        if kind == 0:  # grid-aligned box: neighbours touch or overlap
            shapes.append(box(x, y, x + float(rng.integers(1, 3)) * 5.0, y + 5.0))
        elif kind == 1:  # rotated rectangle
            rect = rotate(box(-4, -1.5, 4, 1.5), float(rng.uniform(0, 180)))
            shapes.append(translate(rect, x, y))
        elif kind == 2:  # L-shape (non-convex)
            shapes.append(
                Polygon([(x, y), (x + 8, y), (x + 8, y + 3), (x + 3, y + 3), (x + 3, y + 8),
                         (x, y + 8)])
            )
        else:  # triangle
            shapes.append(Polygon([(x, y), (x + 6, y + 1), (x + 2, y + 5)]))
    boundary = None
    if seed % 3 == 0:
        boundary = Polygon([(-10, -10), (60, -10), (60, 60), (25, 60), (25, 35), (-10, 35)])
    elif seed % 3 == 1:
        boundary = box(-10, -10, 60, 60)
    return Map.create(shapes, boundary=boundary)


def endpoints(map_: Map, seed: int, clearance_m: float):
    rng = np.random.default_rng(seed + 1000)
    prepared = prepare(map_, clearance_m)
    out = []
    for _ in range(200):
        p = (float(rng.uniform(-9, 59)), float(rng.uniform(-9, 59)))
        try:
            prepared.check_endpoint("p", p)
        except NoRouteError:
            continue
        out.append(p)
        if len(out) == 4:
            break
    return prepared, list(zip(out[::2], out[1::2], strict=False))


@pytest.mark.parametrize("seed", range(60))
def test_messy_maps_routes_valid_and_exact_is_shortest(seed: int) -> None:
    map_ = messy_map(seed)
    clearance_m = [0.0, 0.5, 1.5][seed % 3]
    prepared, pairs = endpoints(map_, seed, clearance_m)
    for start, goal in pairs:
        try:
            exact = plan(prepared, start, goal, planner="exact")
        except NoRouteError:
            # Then no planner may claim a route.
            for planner in ("nfs", "nfs-paper"):
                with pytest.raises(NoRouteError):
                    plan(prepared, start, goal, planner=planner)
            continue
        assert_route_valid(map_, exact.points, clearance_m)
        for planner in ("nfs", "nfs-paper"):
            route = plan(prepared, start, goal, planner=planner)
            assert_route_valid(map_, route.points, clearance_m)
            assert route.length_m >= exact.length_m - CORNER_SLACK_M


@pytest.mark.parametrize("seed", range(25))
def test_exact_equals_brute_force_visibility_graph(seed: int) -> None:
    map_ = messy_map(seed) if seed % 2 else random_field(6, seed=seed)
    clearance_m = 0.0 if seed % 4 < 2 else 1.0
    prepared, pairs = endpoints(map_, seed, clearance_m)
    if seed % 2 == 0:
        pairs = random_endpoints(map_, 2, seed=seed, clearance_m=clearance_m)
    for start, goal in pairs:
        expected = brute_force_length_m(prepared.exact_scene, start, goal)
        if math.isinf(expected):
            with pytest.raises(NoRouteError):
                plan(prepared, start, goal, planner="exact")
            continue
        route = plan(prepared, start, goal, planner="exact")
        assert math.isclose(route.length_m, expected, rel_tol=1e-9), (start, goal)


@pytest.mark.parametrize("seed", range(20))
def test_exact_route_reversed_is_reversed_route(seed: int) -> None:
    map_ = random_field(15, seed=seed)
    prepared = prepare(map_, 1.0)
    forward = plan(prepared, map_.start, map_.goal, planner="exact")
    backward = plan(prepared, map_.goal, map_.start, planner="exact")
    assert math.isclose(forward.length_m, backward.length_m, rel_tol=1e-9)
    # Equal length; the same corners unless two routes tie exactly.
    assert len(forward.points) == len(backward.points)
    for p, q in zip(forward.points, reversed(backward.points), strict=True):
        assert math.dist(p, q) < 1e-6


@pytest.mark.parametrize("n_obstacles", [2, 5, 10, 25])
def test_nfs_on_spaced_maps_is_valid_and_mostly_exact(n_obstacles: int) -> None:
    equal = total = 0
    for seed in range(12):
        map_ = random_field(n_obstacles, seed=seed)
        prepared = prepare(map_, 1.0)
        for start, goal in [(map_.start, map_.goal)]:
            exact = plan(prepared, start, goal, planner="exact")
            route = plan(prepared, start, goal, planner="nfs")
            paper = plan(prepared, start, goal, planner="nfs-paper")
            for r in (exact, route, paper):
                assert_route_valid(map_, r.points, 1.0)
            assert exact.length_m <= route.length_m + CORNER_SLACK_M
            assert route.length_m <= paper.length_m * (1 + 1e-9)  # the improvement never hurts
            assert route.trace.fallback is None
            total += 1
            equal += route.length_m <= exact.length_m * (1 + 1e-9)
    # The benchmark measures the rate precisely; here only a floor that catches regressions.
    assert equal >= 0.8 * total


@pytest.mark.parametrize("n_obstacles", [25, 100])
def test_nfs_met_limit_changes_what_is_collected_never_the_route(n_obstacles: int) -> None:
    # met_limit lets each query stop walking once it knows the obstacle nearest its target
    # and the collection is past the limit: the route must not change, and what it collects
    # must be obstacles the legs really cross (a subset of what full queries find).
    from rover_nfs.planning.nfs import plan_nfs

    for seed in range(6):
        map_ = random_field(n_obstacles, seed=seed)
        scene = prepare(map_, 1.0).nfs_scene
        pairs = [(map_.start, map_.goal), *random_endpoints(map_, 2, seed=seed, clearance_m=1.0)]
        for start, goal in pairs:
            full = plan_nfs(scene, start, goal, met_limit=10**9)
            for limit in (0, 3, 8, 16):
                limited = plan_nfs(scene, start, goal, met_limit=limit)
                assert limited.points == full.points
                assert limited.trace.steps == full.trace.steps
                assert bool(limited.met_obstacles) == bool(full.met_obstacles)
                assert limited.met_obstacles <= full.met_obstacles


def notched_field(seed: int, n_obstacles: int) -> Map | None:
    """A random field with three rectangular bays cut into its boundary from the sides (the
    obstacles in or near them dropped), or ``None`` when the cuts split it."""
    field = random_field(n_obstacles, seed=seed)
    assert field.boundary is not None
    x0, y0, x1, y1 = field.boundary.bounds
    rng = np.random.default_rng(seed)
    cut = field.boundary
    for _ in range(3):
        side = int(rng.integers(0, 4))
        half_w = (x1 - x0) * float(rng.uniform(0.05, 0.125))
        depth = (y1 - y0) * float(rng.uniform(0.2, 0.5))
        c = float(rng.uniform(x0 + 2 * half_w, x1 - 2 * half_w))
        cut = cut.difference([box(c - half_w, y0 - 1, c + half_w, y0 + depth),
                              box(c - half_w, y1 - depth, c + half_w, y1 + 1),
                              box(x0 - 1, c - half_w, x0 + depth, c + half_w),
                              box(x1 - depth, c - half_w, x1 + 1, c + half_w)][side])
    if not isinstance(cut, Polygon):
        return None
    inner = cut.buffer(-2.0)
    return Map.create([o for o in field.obstacles if inner.contains(o.polygon)], boundary=cut)


def test_nfs_plans_in_non_convex_fields_and_mostly_finds_the_exact_route() -> None:
    """Bays in the boundary are pockets NFS goes around: it no longer gives up on them."""
    routes = fallbacks = equal = 0
    for seed in range(16):
        field = notched_field(seed, 40)
        if field is None:
            continue
        prepared = prepare(field, 1.0)
        for start, goal in random_endpoints(field, 2, seed=seed, clearance_m=1.0):
            try:
                exact = plan(prepared, start, goal, planner="exact")
            except NoRouteError:
                continue
            for planner in ("nfs", "nfs-paper"):
                route = plan(prepared, start, goal, planner=planner)
                assert_route_valid(field, route.points, 1.0)
                assert route.length_m >= exact.length_m - CORNER_SLACK_M
            routes += 1
            fallbacks += route.trace.fallback is not None
            equal += route.length_m <= exact.length_m * (1 + 1e-9)
    # Before pockets, NFS gave up on most of these (24 of 38 in a run of 40 seeds).
    assert routes >= 12
    assert fallbacks <= 0.1 * routes
    assert equal >= 0.8 * routes
