"""The shortcuts that read and prepare a large map quickly give exactly what the general code
gave: GEOS's validity test skipped for rings convex beyond doubt, the unions of merged groups
made size by size, the node rings' convexity from their edges, the NFS view's hulls of single
convex obstacles taken as they are, only grown hulls looked up for touching ones."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from rover_nfs.errors import MapError
from rover_nfs.geometry.polygons import (
    convex_turn,
    lowest_first,
    ring_neighbours,
    ring_vertices,
    rings_of,
    take_rings,
)
from rover_nfs.maps.model import Map, make_polygon, make_polygons_or_none
from rover_nfs.planning.api import plan
from rover_nfs.planning.scene import (
    MERGE_GAP_M,
    PreparedMap,
    _components,
    _node_rings,
    _unions,
    prepare,
)
from rover_nfs.testing import orchard, random_field


def _rings(seed: int) -> list[list[list[float]]]:
    """Convex rings both ways round, stars, bow-ties, repeated and nearly collinear points,
    spikes: the rings the convex test must call convex only when they are."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(300):
        n = 3 + k % 10
        angles = np.sort(rng.uniform(0, math.tau, size=n))
        radius = rng.choice([1e-6, 1e-3, 1.0, 40.0])
        ring = (np.column_stack([np.cos(angles), np.sin(angles)]) * radius
                + rng.uniform(-100, 100, size=2)).tolist()
        kind = k % 6
        if kind == 1:
            ring.reverse()
        elif kind == 2:  # a star: every turn one way, round twice
            ring = [[math.cos(2 * math.tau * i / 5), math.sin(2 * math.tau * i / 5)]
                    for i in range(5)]
        elif kind == 3:
            ring = rng.uniform(-5, 5, size=(n, 2)).tolist()  # often a bow-tie
        elif kind == 4:
            ring.insert(1, list(ring[1]))  # a repeated point
        elif kind == 5:  # a corner that barely turns, or a spike
            ring = [[0.0, 0.0], [1.0, 0.0], [2.0, float(rng.choice([1e-13, -1e-13, 1e-8]))],
                    [1.0, 1.0]]
        out.append(ring)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rings_read_at_once_are_those_read_one_by_one(seed: int) -> None:
    for ring in _rings(seed):
        at_once = make_polygons_or_none([ring])
        try:
            one = make_polygon(ring, "p")
        except MapError:
            assert at_once is None
            continue
        assert at_once is not None
        assert list(at_once[0].exterior.coords) == list(one.exterior.coords)


def test_convex_turn_says_the_way_round_and_refuses_stars() -> None:
    square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    star = [[math.cos(2 * math.tau * i / 5), math.sin(2 * math.tau * i / 5)] for i in range(5)]
    collinear = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [1.0, 1.0]]
    rings = [square, square[::-1], star, collinear]
    coords = np.array([p for ring in rings for p in ring])
    offsets = np.cumsum([0] + [len(ring) for ring in rings])
    assert convex_turn(coords, offsets).tolist() == [1, -1, 0, 0]


def test_unions_size_by_size_equal_each_group_united_alone() -> None:
    rng = np.random.default_rng(4)
    sizes = [2, 3, 2, 5, 1, 3, 2]
    pieces = [shapely.box(x, y, x + 1.5, y + 1.5)
              for x, y in rng.uniform(0, 3, size=(sum(sizes), 2))]
    united = _unions(pieces, sizes)
    start = 0
    for size, union in zip(sizes, united.tolist(), strict=True):
        alone = shapely.union_all(pieces[start:start + size])
        start += size
        assert shapely.to_wkb(union) == shapely.to_wkb(alone)


def test_node_ring_convexity_is_the_cross_product_at_each_vertex() -> None:
    trees = [o.polygon for o in orchard(5, 8, seed=1).obstacles]
    blocking = list(shapely.buffer(np.asarray(trees), 1.0, join_style="mitre",
                                   mitre_limit=2.0))
    rings = _node_rings(blocking, rings_of(blocking))
    prev, nxt = ring_neighbours(rings.xy, rings.offsets)
    xy = rings.xy
    cross = (xy[:, 0] - prev[:, 0]) * (nxt[:, 1] - xy[:, 1]) - (xy[:, 1] - prev[:, 1]) * (
        nxt[:, 0] - xy[:, 0])
    assert np.array_equal(rings.convex, cross > 0.0)


def _mixed_map(seed: int) -> Map:
    """Convex polygons of every kind (regular, axis-aligned rectangles whose lowest edge ties,
    both ways round, with a collinear midpoint, sharp triangles the mitre bevels), L-shapes,
    crowded enough that groups merge and their hulls merge again."""
    rng = np.random.default_rng(seed)
    obstacles: list[list[tuple[float, float]]] = []
    for k in range(250):
        x, y = rng.uniform(0, 120, size=2)
        kind = k % 5
        if kind == 0:
            n = int(rng.integers(3, 16))
            phase = rng.uniform(0, math.tau)
            r = rng.uniform(0.3, 3.0)
            ring = [(x + r * math.cos(phase + math.tau * i / n),
                     y + r * math.sin(phase + math.tau * i / n)) for i in range(n)]
            if k % 2:
                ring.reverse()
        elif kind == 1:
            w, h = rng.uniform(0.2, 6.0, size=2)
            ring = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
            start = int(rng.integers(4))
            ring = ring[start:] + ring[:start]
        elif kind == 2:
            w, h = rng.uniform(1.0, 5.0, size=2)
            ring = [(x, y), (x + w / 2, y), (x + w, y), (x + w, y + h), (x, y + h)]
        elif kind == 3:
            ring = [(x, y), (x + 4.0, y + 0.3), (x, y + 0.6)]  # sharp: bevelled
        else:
            a, b = rng.uniform(1.0, 6.0, size=2)
            ring = [(x, y), (x + a, y), (x + a, y + 1), (x + 1, y + 1), (x + 1, y + b),
                    (x, y + b)]
        obstacles.append(ring)
    return Map.create(obstacles, boundary=[(-10, -10), (130, -10), (130, 130), (-10, 130)])


def _nfs_view_by_geos(prepared: PreparedMap) -> list[tuple[tuple[str, ...], shapely.Polygon]]:
    """The NFS view as GEOS makes it: the convex hull of every group, oriented, and hulls
    that touch merged until none do, every pair looked up."""
    clusters = prepared._exact_clusters
    hulls = shapely.orient_polygons(shapely.convex_hull(
        np.asarray([poly for _, poly in clusters], dtype=object))).tolist()
    items = [(names, hull) for (names, _), hull in zip(clusters, hulls, strict=True)]
    while True:
        groups = _components([p for _, p in items], MERGE_GAP_M)
        if len(groups) == len(items):
            return items
        items = [items[g[0]] if len(g) == 1 else (
            tuple(n for i in g for n in items[i][0]),
            shapely.orient_polygons(shapely.Polygon(
                shapely.union_all([items[i][1] for i in g]).convex_hull.exterior)))
            for g in groups]


@pytest.mark.parametrize("field", ["mixed-0", "mixed-1", "orchard", "crowded"])
@pytest.mark.parametrize("clearance_m", [0.0, 1.0])
def test_the_nfs_view_is_the_one_geos_hulls_give(field: str, clearance_m: float) -> None:
    map_ = {"orchard": lambda: orchard(8, 10, seed=2),
            "crowded": lambda: random_field(200, seed=1, spacing_m=0.5, density=0.3),
            }.get(field, lambda: _mixed_map(int(field[-1])))()
    prepared = prepare(map_, clearance_m)
    scene = prepared.nfs_scene
    expected = _nfs_view_by_geos(prepared)
    assert [o.ids for o in scene.obstacles] == [names for names, _ in expected]
    hulls = [hull for _, hull in expected]
    assert all(shapely.equals(o.blocking, hull)
               for o, hull in zip(scene.obstacles, hulls, strict=True))
    # Vertex for vertex, and in GEOS's order: NFS's tie-breaks read the rings.
    xy, offsets = scene.ring_source.blocking_rings
    want_xy, want_offsets = rings_of(hulls)
    assert np.array_equal(offsets, want_offsets) and np.array_equal(xy, want_xy)
    as_given = {id(poly) for _, poly in prepared._exact_clusters}
    assert any(id(o.blocking) in as_given for o in scene.obstacles)  # the shortcut ran
    if field == "mixed-0" and clearance_m:
        kinds = {change.kind.value for change in prepared.changes}
        assert {"merged", "hull", "hulls-merged"} <= kinds


def test_lowest_first_starts_a_convex_ring_where_geos_starts_its_hull() -> None:
    rng = np.random.default_rng(7)
    polygons = []
    for k in range(400):
        n = 3 + k % 12
        angles = np.sort(rng.uniform(0, math.tau, size=n))
        ring = np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(0.1, 9.0)
        if k % 3 == 0:
            ring = np.round(ring, 1)  # ties in the lowest y
        polygons.append(shapely.Polygon(ring + rng.uniform(-50, 50, size=2)))
    polygons += [shapely.box(x, 0.0, x + 1.0, 2.0) for x in range(5)]  # lowest edge level
    polygons = [p for p in polygons if len(ring_vertices(p)) >= 3]  # rounding can flatten one
    xy, offsets = rings_of(polygons)
    convex = np.flatnonzero(convex_turn(xy, offsets) == 1)
    assert len(convex) > 300
    ring_xy, ring_offsets = take_rings(xy, offsets, convex)
    hulls = shapely.orient_polygons(shapely.convex_hull(np.asarray(polygons)[convex]))
    hull_xy, hull_offsets = rings_of(hulls)
    assert np.array_equal(ring_offsets, hull_offsets)
    assert np.array_equal(lowest_first(ring_xy, ring_offsets), hull_xy)


def test_lowest_first_takes_the_first_lowest_vertex_when_it_appears_twice() -> None:
    # Not a ring a valid polygon has, but one the turning must not trip over.
    rings = np.array([[2.0, 1.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [3.0, 3.0],
                      [5.0, 5.0], [4.0, 4.0], [6.0, 4.0]])
    offsets = np.array([0, 5, 8])
    assert lowest_first(rings, offsets).tolist() == [
        [0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [3.0, 3.0], [2.0, 1.0],
        [4.0, 4.0], [6.0, 4.0], [5.0, 5.0]]


def test_take_rings_takes_whole_rings_in_the_order_asked() -> None:
    polygons = [shapely.box(i, 0, i + 1, 1 + i) for i in range(4)] + [
        shapely.Polygon([(0, 0), (3, 0), (1, 2)])]
    xy, offsets = rings_of(polygons)
    rows = np.array([4, 1, 1, 0])
    got_xy, got_offsets = take_rings(xy, offsets, rows)
    want = [ring_vertices(polygons[i]) for i in rows]
    assert np.array_equal(got_xy, np.vstack(want))
    assert got_offsets.tolist() == np.cumsum([0] + [len(r) for r in want]).tolist()


def test_rings_of_polygons_with_holes_are_their_exteriors() -> None:
    ring = shapely.box(0, 0, 10, 10).buffer(-4.0, join_style="mitre")
    framed = shapely.box(0, 0, 10, 10).difference(ring)
    polygons = [framed, shapely.box(20, 0, 21, 1), shapely.orient_polygons(framed)]
    xy, offsets = rings_of(polygons)
    assert np.array_equal(xy, np.vstack([ring_vertices(p) for p in polygons]))
    oriented = list(shapely.orient_polygons(np.asarray(polygons)))
    assert all(np.array_equal(a, b) for a, b in zip(
        rings_of(oriented, counter_clockwise=True), (xy, offsets), strict=True))


def test_a_repeated_vertex_keeps_its_corner() -> None:
    # Both copies of a repeated vertex once went, and the corner with them: with no
    # clearance to clean the ring (GEOS's buffer does), the exact planner drove through it.
    square = Map.create([[(0, 0), (10, 0), (10, 10), (10, 10), (0, 10)]], start=(-1, 12),
                        goal=(12, -1))
    ring = ring_vertices(square.obstacles[0].polygon)
    assert ring.tolist() == [[0, 0], [10, 0], [10, 10], [0, 10]]
    assert np.array_equal(rings_of([square.obstacles[0].polygon])[0], ring)
    for planner in ("nfs", "exact"):
        route = plan(square, planner=planner, clearance_m=0.0)
        assert len(route.points) == 3 and route.points[1] == pytest.approx((10, 10), abs=1e-5)


def test_components_looked_up_for_some_are_those_of_all() -> None:
    # Boxes in a row, apart but for the pairs around the two that grew: asking only of the
    # grown ones finds the same groups as asking of all.
    boxes = [shapely.box(3.0 * i, 0.0, 3.0 * i + 1.0, 1.0) for i in range(12)]
    boxes[4] = shapely.box(10.0, 0.0, 15.0, 1.0)  # touches boxes 3 (9-10) and 5 (15-16)
    boxes[9] = shapely.box(27.0, 0.0, 31.0, 1.0)  # overlaps box 10 (30-31)
    every = _components(boxes, MERGE_GAP_M)
    assert [g for g in every if len(g) > 1] == [[3, 4, 5], [9, 10]]
    assert _components(boxes, MERGE_GAP_M, only=np.array([4, 9])) == every
    apart = [shapely.box(3.0 * i, 0.0, 3.0 * i + 1.0, 1.0) for i in range(5)]
    assert _components(apart, MERGE_GAP_M, only=np.array([2])) == [[i] for i in range(5)]


def _union_find_groups(polygons: list[shapely.Polygon], gap_m: float) -> list[list[int]]:
    parent = list(range(len(polygons)))

    def find(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i, p in enumerate(polygons):
        for j, q in enumerate(polygons):
            if i != j and shapely.dwithin(p, q, gap_m):
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(len(polygons)):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values())


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_components_are_the_groups_a_union_find_makes(seed: int) -> None:
    # Random boxes, and a long chain of touching ones, shuffled together.
    rng = np.random.default_rng(seed)
    boxes = [shapely.box(x, y, x + w, y + w) for (x, y), w in zip(
        rng.uniform(0, 30, size=(60, 2)), rng.uniform(0.5, 3.0, size=60), strict=True)]
    boxes += [shapely.box(40.0 + i, 0.0, 41.0 + i, 1.0) for i in range(25)]
    order = rng.permutation(len(boxes))
    shuffled = [boxes[i] for i in order]
    assert _components(shuffled, MERGE_GAP_M) == _union_find_groups(shuffled, MERGE_GAP_M)
