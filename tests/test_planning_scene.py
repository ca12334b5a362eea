"""A prepared scene's corner table: every usable corner of every obstacle, built at once for the
exact view; the NFS view's node rings made per obstacle when first read."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from rover_nfs import prepare
from rover_nfs.geometry import NODE_OFFSET_M
from rover_nfs.maps.model import Map, Obstacle
from rover_nfs.planning.scene import Scene
from rover_nfs.testing import random_field


def corners_one_by_one(scene: Scene) -> tuple[np.ndarray, ...]:
    """The corner table's definition, corner by corner: convex ring vertices inside the
    boundary, with their ring neighbours and owner."""
    xy, prev, nxt, owner = [], [], [], []
    for i, obstacle in enumerate(scene.obstacles):
        ring = obstacle.ring
        for k in range(len(ring)):
            point = (float(ring[k, 0]), float(ring[k, 1]))
            if obstacle.convex_mask[k] and scene.inside_boundary(point):
                xy.append(ring[k])
                prev.append(ring[k - 1])
                nxt.append(ring[(k + 1) % len(ring)])
                owner.append(i)
    return np.array(xy), np.array(prev), np.array(nxt), np.array(owner)


def l_shaped_field() -> Map:
    # A non-convex boundary (an L), obstacles near its inner corner, one reaching outside it.
    boundary = Polygon([(0, 0), (60, 0), (60, 25), (25, 25), (25, 60), (0, 60)])
    obstacles = (
        Obstacle("a", box(10, 10, 15, 16)),
        Obstacle("b", Polygon([(30, 5), (40, 8), (35, 15)])),
        Obstacle("c", box(20, 20, 30, 30)),  # its corner (30, 30) lies outside the L
        Obstacle("d", Polygon([(5, 40), (15, 40), (15, 50), (10, 45), (5, 50)])),  # not convex
    )
    return Map(obstacles=obstacles, boundary=boundary)


@pytest.mark.parametrize("field", ["l-shaped", "random"])
@pytest.mark.parametrize("clearance_m", [0.0, 1.0])
def test_corner_table_holds_each_usable_corner_once(field: str, clearance_m: float) -> None:
    map_ = l_shaped_field() if field == "l-shaped" else random_field(60, seed=4)
    prepared = prepare(map_, clearance_m)
    for scene in (prepared.nfs_scene, prepared.exact_scene):
        table = scene.corner_table
        want_xy, want_prev, want_next, want_owner = corners_one_by_one(scene)
        assert np.array_equal(table.xy, want_xy)
        assert np.array_equal(table.prev, want_prev)
        assert np.array_equal(table.next, want_next)
        assert np.array_equal(table.obstacle, want_owner)
    if field == "l-shaped":  # the boundary did leave corners out
        total = sum(int(o.convex_mask.sum()) for o in prepared.exact_scene.obstacles)
        assert len(prepared.exact_scene.corner_table.xy) < total


def test_the_exact_corner_table_is_built_when_the_map_is_prepared() -> None:
    prepared = prepare(random_field(30, seed=1), 1.0)
    assert "corner_table" in vars(prepared.exact_scene)  # cached already: no query pays for it


def test_the_nfs_view_makes_node_rings_when_first_read_and_then_all_at_once() -> None:
    prepared = prepare(random_field(30, seed=1), 1.0)
    scene = prepared.nfs_scene
    source = scene.ring_source
    assert "node_rings" not in vars(source) and "corner_table" not in vars(scene)
    _ = scene.index  # the index reads the blocking polygons' rings, not the node rings
    assert "blocking_rings" in vars(source) and "node_rings" not in vars(source)
    ring = scene.obstacles[3].ring
    assert "node_rings" in vars(source)
    offsets = source.node_rings.offsets
    assert np.array_equal(ring, source.node_rings.xy[offsets[3]:offsets[4]])


@pytest.mark.parametrize("field", ["l-shaped", "random"])
def test_node_rings_are_the_blocking_polygons_grown_by_the_node_offset(field: str) -> None:
    # Grown vertex by vertex (convex polygons) or by GEOS (the rest): every node lies the
    # node offset outside its polygon, to within rounding.
    map_ = l_shaped_field() if field == "l-shaped" else random_field(60, seed=4)
    prepared = prepare(map_, 1.0)
    for scene in (prepared.nfs_scene, prepared.exact_scene):
        for obstacle in scene.obstacles:
            gaps = shapely.distance(obstacle.blocking.exterior,
                                    shapely.points(obstacle.ring))
            assert np.all(gaps > 0.5 * NODE_OFFSET_M) and np.all(gaps < 3.0 * NODE_OFFSET_M)
            assert not obstacle.blocking.intersects(shapely.multipoints(obstacle.ring))


@pytest.mark.parametrize("field", ["l-shaped", "random"])
def test_corners_of_a_subset_are_the_corner_table_rows_of_those_obstacles(field: str) -> None:
    map_ = l_shaped_field() if field == "l-shaped" else random_field(60, seed=4)
    for scene in (prepare(map_, 1.0).nfs_scene, prepare(map_, 1.0).exact_scene):
        subset = list(range(0, len(scene.obstacles), 3))[::-1]  # any order, as a set
        part = scene.corners_of(subset)
        table = scene.corner_table
        rows = np.isin(table.obstacle, subset)
        assert np.array_equal(part.xy, table.xy[rows])
        assert np.array_equal(part.prev, table.prev[rows])
        assert np.array_equal(part.next, table.next[rows])
        assert np.array_equal(part.obstacle, table.obstacle[rows])
