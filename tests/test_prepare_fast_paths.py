"""The shortcuts that read and prepare a large map quickly give exactly what the general code
gave: GEOS's validity test skipped for rings convex beyond doubt, the unions of merged groups
made size by size, the node rings' convexity from their edges."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from rover_nfs.errors import MapError
from rover_nfs.geometry.polygons import ring_neighbours, rings_of
from rover_nfs.maps.model import _convex_turn, make_polygon, make_polygons_or_none
from rover_nfs.planning.scene import _node_rings, _unions
from rover_nfs.testing import orchard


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
    counts = np.array([len(ring) for ring in rings])
    assert _convex_turn(coords, counts).tolist() == [1, -1, 0, 0]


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
