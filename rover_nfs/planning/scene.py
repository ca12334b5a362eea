"""A map prepared for planning: obstacles inflated, merged, indexed; nodes and boundary ready.

:func:`prepare` turns a :class:`~rover_nfs.maps.model.Map` and a clearance into a
:class:`PreparedMap`, which holds two views of the same field:

- the **exact view**: each obstacle inflated by the clearance with its true shape, obstacles
  that touch or overlap after inflation united into one;
- the **NFS view**: the same, with every obstacle replaced by its convex hull (NFS works on
  convex polygons) and hulls that then touch or overlap merged again, until none do.

Each view owns a :class:`Scene`: the blocking polygons behind a
:class:`~rover_nfs.geometry.SegmentIndex`, the nodes (route corners, placed
:data:`~rover_nfs.geometry.NODE_OFFSET_M` outside the blocking polygons) and the boundary
shrunk by the clearance. Preparing costs far more than a query, so a map is prepared once and
queried many times.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import overload

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.strtree import STRtree

from rover_nfs.errors import MapError, NoRouteError
from rover_nfs.geodesy import LocalFrame
from rover_nfs.geometry import (
    NODE_OFFSET_M,
    SegmentIndex,
    inflate_all,
    ring_next,
    ring_previous,
    ring_vertices,
)
from rover_nfs.geometry.polygons import (
    convex_turn,
    grow_rings,
    grows_plainly,
    lowest_first,
    ring_edge_vectors,
    ring_edges,
    ring_neighbours,
    rings_of,
    take_rings,
)
from rover_nfs.maps.model import MAX_EXTENT_M, Map, Obstacle
from rover_nfs.maps.model import Point as XY
from rover_nfs.planning.changes import ChangeKind, MapChange, summarise
from rover_nfs.planning.clearance import DEFAULT_CLEARANCE_M, check_clearance_m
from rover_nfs.text import format_number, short_number

__all__ = ["MapChange", "PreparedMap", "Scene", "SceneObstacle", "prepare"]

FloatArray = npt.NDArray[np.float64]

#: Obstacles closer than this after inflation count as touching and are merged: a gap that
#: narrow could never be driven through, and keeping it would put nodes of one obstacle
#: inside another.
MERGE_GAP_M = 4 * NODE_OFFSET_M

@dataclass(frozen=True)
class SceneObstacle:
    """One obstacle as a planner sees it.

    ``ids`` are the map obstacles it stands for (several when merged). ``blocking`` is the
    inflated polygon legs are tested against; ``ring`` the vertices of the node polygon (the
    blocking polygon grown by NODE_OFFSET_M), counter-clockwise; ``convex_mask`` marks the
    ring vertices that are corners a shortest path can bend around.

    The ring and mask are rows ``position`` of the scene's rings (:class:`_RingSource`),
    which are made for every obstacle at once when one of them is first read.
    """

    ids: tuple[str, ...]
    blocking: Polygon
    source: _RingSource = field(repr=False, compare=False)
    position: int = field(repr=False, compare=False)

    @cached_property
    def _node_ring(self) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
        rings = self.source.node_rings
        a, b = rings.offsets[self.position], rings.offsets[self.position + 1]
        return rings.xy[a:b], rings.convex[a:b]

    @property
    def ring(self) -> FloatArray:
        return self._node_ring[0]

    @property
    def convex_mask(self) -> npt.NDArray[np.bool_]:
        return self._node_ring[1]

    @cached_property
    def nodes(self) -> FloatArray:
        """The convex corners of the node polygon, counter-clockwise, as (k, 2)."""
        return self.ring[self.convex_mask]

    @cached_property
    def node_points(self) -> tuple[XY, ...]:
        """The same corners as plain tuples, for the per-step code of NFS (made when NFS first
        meets the obstacle: most obstacles of a large map it never meets)."""
        return tuple((x, y) for x, y in self.nodes.tolist())

    @cached_property
    def node_edges(self) -> tuple[tuple[float, float, float, float], ...]:
        """The edges between consecutive :attr:`node_points` (the last back to the first) as
        ``(ax, ay, bx - ax, by - ay)``, for NFS's core step."""
        return ring_edges(self.node_points)

    @property
    def label(self) -> str:
        return "+".join(self.ids)


@dataclass(frozen=True)
class _Rings:
    """The node rings of all obstacles of a scene stacked: ``xy`` (n, 2), ring ``i`` is
    ``xy[offsets[i]:offsets[i + 1]]``, ``convex`` marks its convex vertices."""

    xy: FloatArray
    offsets: npt.NDArray[np.int64]
    convex: npt.NDArray[np.bool_]


def _ring_and_convexity(polygon: Polygon) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """The exterior's vertices (counter-clockwise) and which of them turn left (convex)."""
    ring = ring_vertices(polygon)
    prev = ring_previous(ring)
    nxt = ring_next(ring)
    cross = (ring[:, 0] - prev[:, 0]) * (nxt[:, 1] - ring[:, 1]) - (ring[:, 1] - prev[:, 1]) * (
        nxt[:, 0] - ring[:, 0]
    )
    return ring, cross > 0.0


class _RingSource:
    """The blocking polygons of one scene with their rings (:func:`rings_of`, which the
    segment index reads too) and node rings, each made once, for all of them, when first
    read: a query that never reads a corner (the start sees the goal) pays for neither.
    (Made a block of nearby obstacles at a time instead, the node rings an NFS query across
    an orchard of 10,000 trees reads cost it more: its route meets about 170 obstacles in
    about 100 places.)"""

    def __init__(self, blocking: list[Polygon],
                 rings: tuple[FloatArray, npt.NDArray[np.int64]] | None = None) -> None:
        self.blocking = blocking
        if rings is not None:  # already made: the cached property's value
            self.__dict__["blocking_rings"] = rings

    @cached_property
    def blocking_rings(self) -> tuple[FloatArray, npt.NDArray[np.int64]]:
        return rings_of(self.blocking)

    @cached_property
    def node_rings(self) -> _Rings:
        return _node_rings(self.blocking, self.blocking_rings)


def _node_rings(blocking: list[Polygon],
                rings: tuple[FloatArray, npt.NDArray[np.int64]] | None = None) -> _Rings:
    """The node rings of the ``blocking`` polygons (each grown by NODE_OFFSET_M) stacked,
    with their convexity, in a few numpy calls for all of them (``rings``: the polygons'
    own rings, when already made)."""
    xy, offsets = grow_rings(blocking, NODE_OFFSET_M, rings)
    # (v - prev) × (next - v) at each vertex.
    ex, ey, ex_in, ey_in = ring_edge_vectors(xy, offsets)
    return _Rings(xy, offsets, ex_in * ey - ey_in * ex > 0.0)


class _SceneObstacles(Sequence[SceneObstacle]):
    """A scene's obstacles, each :class:`SceneObstacle` made when first read: a query on a
    map of 10,000 obstacles reads a few hundred of them, and making them all cost it 10-20
    ms."""

    def __init__(self, items: list[tuple[tuple[str, ...], Polygon]],
                 source: _RingSource) -> None:
        self._items = items
        self._source = source
        self._made: list[SceneObstacle | None] = [None] * len(items)

    def __len__(self) -> int:
        return len(self._items)

    @overload
    def __getitem__(self, k: int) -> SceneObstacle: ...

    @overload
    def __getitem__(self, k: slice) -> tuple[SceneObstacle, ...]: ...

    def __getitem__(self, k: int | slice) -> SceneObstacle | tuple[SceneObstacle, ...]:
        if isinstance(k, slice):
            return tuple(self[i] for i in range(*k.indices(len(self._items))))
        made = self._made[k]  # IndexError, and negative k, as a list has them
        if made is None:
            k %= len(self._items)
            ids, blocking = self._items[k]
            # Positional: keywords cost a map of 10,000 obstacles a few milliseconds.
            made = self._made[k] = SceneObstacle(ids, blocking, self._source, k)
        return made

    def __iter__(self) -> Iterator[SceneObstacle]:
        return (self[k] for k in range(len(self._items)))


def _components(polygons: list[Polygon], gap_m: float, tree: STRtree | None = None,
                only: npt.NDArray[np.int64] | None = None) -> list[list[int]]:
    """Groups of indices of polygons that are within ``gap_m`` of each other, transitively,
    each in increasing order and ordered by their least index: the index gives the close
    pairs, a union-find joins them (``tree``: an index of ``polygons`` already built).
    ``only``: the indices of the polygons that may be close to another, when no two of the
    others are; only they are looked up in the index."""
    n = len(polygons)
    if not n:
        return []
    tree = tree if tree is not None else STRtree(polygons)
    if only is None:
        left, right = tree.query(polygons, predicate="dwithin", distance=gap_m)
    else:
        left, right = tree.query(np.asarray(polygons, dtype=object)[only],
                                 predicate="dwithin", distance=gap_m)
        left = only[left]
    apart = left != right
    if not apart.any():
        return [[i] for i in range(n)]
    parent = list(range(n))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b in zip(left[apart].tolist(), right[apart].tolist(), strict=True):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return sorted(groups.values())


def _merge_groups(polygons: list[Polygon], groups: list[list[int]]
                  ) -> dict[int, tuple[Polygon, list[Polygon]]]:
    """For each group of several ``polygons``, keyed by its first index: the group's union,
    and parts whose union has the same interior (the grown polygons; the union itself when
    they do not unite into one polygon and it is replaced by a hull).

    Each part is grown by the merge gap first (all in one GEOS call), so parts that only
    touch overlap and unite into one polygon instead of a multipolygon joined at a point. Its
    holes, pockets no route can enter, are filled: a leg from outside meets the parts before
    it could reach one.
    """
    several = [g for g in groups if len(g) > 1]
    if not several:
        return {}
    members = [i for g in several for i in g]
    grown = inflate_all([polygons[i] for i in members], MERGE_GAP_M)
    united = _unions(grown, [len(g) for g in several])
    # A polygon without holes is its own _as_polygon: only the others are made again.
    remade = np.flatnonzero((shapely.get_type_id(united) != shapely.GeometryType.POLYGON)
                            | (shapely.get_num_interior_rings(united) > 0)).tolist()
    unions = united.copy()
    for k in remade:
        unions[k] = _as_polygon(united[k])
    parts: list[list[Polygon]] = []
    start = 0
    for group, union, whole in zip(several, unions.tolist(), united.tolist(), strict=True):
        pieces = grown[start:start + len(group)]
        start += len(group)
        parts.append(pieces if isinstance(whole, Polygon) else [union])
    oriented = shapely.orient_polygons(unions).tolist()
    return {g[0]: (union, pieces) for g, union, pieces in zip(several, oriented, parts,
                                                              strict=True)}


def _unions(pieces: list[Polygon], sizes: list[int]) -> npt.NDArray[np.object_]:
    """The union of each run of ``pieces``, ``sizes`` long each, in order: a GEOS call for
    all runs of one size (a row of them each) instead of one per run, the same union as
    ``shapely.union_all`` of the run alone. An orchard of 10,000 trees has 516 runs, nearly
    all of two or three trees."""
    stacked = np.asarray(pieces, dtype=object)
    lengths = np.asarray(sizes, dtype=np.int64)
    starts = np.cumsum(lengths) - lengths
    out = np.empty(len(lengths), dtype=object)
    for size in np.unique(lengths).tolist():
        rows = np.flatnonzero(lengths == size)
        out[rows] = shapely.union_all(stacked[starts[rows, None] + np.arange(size)], axis=1)
    return out


def _as_polygon(geom: BaseGeometry) -> Polygon:
    """A single polygon without holes: holes are enclosed, unreachable pockets."""
    if isinstance(geom, Polygon):
        return Polygon(geom.exterior)
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]
    if len(parts) == 1:
        return Polygon(parts[0].exterior)
    return Polygon(geom.convex_hull.exterior)


@dataclass(frozen=True)
class CornerTable:
    """Every usable obstacle corner of a scene (convex, inside the boundary), as arrays.

    Row ``k`` is corner ``xy[k]`` of obstacle ``obstacle[k]``, with its ring neighbours
    ``prev[k]`` and ``next[k]`` (for the tangent test of the exact planner).
    """

    xy: FloatArray
    prev: FloatArray
    next: FloatArray
    obstacle: npt.NDArray[np.int64]


@dataclass(frozen=True)
class Scene:
    """Obstacles, nodes and boundary of one view of a prepared map (see module docstring)."""

    obstacles: Sequence[SceneObstacle]
    boundary: Polygon | None
    boundary_nodes: FloatArray
    boundary_ring_prev: FloatArray
    boundary_ring_next: FloatArray
    #: The obstacles' rings and node rings (see :attr:`rings`).
    ring_source: _RingSource = field(repr=False)
    #: Convex pieces whose union has the interior of the blocking polygons (``None``: the
    #: blocking polygons themselves), for :meth:`visible`.
    blocking_parts: tuple[Polygon, ...] | None = field(default=None, repr=False)

    @classmethod
    def build(cls, items: list[tuple[tuple[str, ...], Polygon]], boundary: Polygon | None,
              blocking_parts: list[Polygon] | None = None,
              rings: tuple[FloatArray, npt.NDArray[np.int64]] | None = None) -> Scene:
        """The scene of the (ids, blocking polygon) pairs ``items`` inside ``boundary``; see
        :attr:`blocking_parts`. ``rings``: the blocking polygons' :func:`rings_of`, when
        already made. Node rings are made when first read (:class:`_RingSource`).
        """
        source = _RingSource([blocking for _, blocking in items], rings)
        obstacles = _SceneObstacles(items, source)
        nodes = np.zeros((0, 2))
        prev = np.zeros((0, 2))
        nxt = np.zeros((0, 2))
        if boundary is not None:
            shapely.prepare(boundary)
            inner = boundary.buffer(-NODE_OFFSET_M, join_style="mitre", mitre_limit=2.0)
            if isinstance(inner, Polygon) and not inner.is_empty:
                ring, convex = _ring_and_convexity(inner)
                # Free space lies inside the boundary, so the corners a path bends around are
                # the boundary's reflex vertices.
                reflex = ~convex
                nodes = ring[reflex]
                prev = ring_previous(ring)[reflex]
                nxt = ring_next(ring)[reflex]
        return cls(
            obstacles=obstacles,
            boundary=boundary,
            boundary_nodes=nodes,
            boundary_ring_prev=prev,
            boundary_ring_next=nxt,
            ring_source=source,
            blocking_parts=None if blocking_parts is None else tuple(blocking_parts),
        )

    @cached_property
    def index(self) -> SegmentIndex:
        """The blocking polygons, indexed: which of them a leg passes through."""
        if self.blocking_parts is None:
            return self.visibility_index
        return SegmentIndex(self.ring_source.blocking, self.ring_source.blocking_rings)

    @cached_property
    def visibility_index(self) -> SegmentIndex:
        """What :meth:`visible` tests legs against: :attr:`blocking_parts`, indexed."""
        if self.blocking_parts is None:
            return SegmentIndex(self.ring_source.blocking, self.ring_source.blocking_rings)
        return SegmentIndex(self.blocking_parts)

    @property
    def rings(self) -> _Rings:
        """Every obstacle's node ring, stacked (ring ``i`` the same as obstacle ``i``'s)."""
        return self.ring_source.node_rings

    @cached_property
    def _corner_owner_all(self) -> npt.NDArray[np.int64]:
        return np.repeat(np.arange(len(self.obstacles), dtype=np.int64),
                         np.diff(self.rings.offsets))

    @cached_property
    def _inside_all(self) -> npt.NDArray[np.bool_]:
        return self.inside_boundary_all(self.rings.xy)

    @cached_property
    def corner_table(self) -> CornerTable:
        """Every usable corner at once, from the stacked rings (an orchard of 10,000 trees
        has over 90,000)."""
        rings = self.rings
        prev, nxt = ring_neighbours(rings.xy, rings.offsets)
        keep = rings.convex & self._inside_all
        return CornerTable(rings.xy[keep], prev[keep], nxt[keep], self._corner_owner_all[keep])

    def corners_of(self, subset: Iterable[int]) -> CornerTable:
        """The rows of :attr:`corner_table` of the obstacles in ``subset``, in the same order,
        from those obstacles' rings alone (the table itself is not built)."""
        chosen = sorted(set(subset))
        if not chosen:
            return CornerTable(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)),
                               np.zeros(0, dtype=np.int64))
        rings = [self.obstacles[i].ring for i in chosen]
        offsets = np.concatenate(([0], np.cumsum([len(r) for r in rings]))).astype(np.int64)
        xy = np.vstack(rings)
        prev, nxt = ring_neighbours(xy, offsets)
        owner = np.repeat(np.asarray(chosen, dtype=np.int64), np.diff(offsets))
        convex = np.concatenate([self.obstacles[i].convex_mask for i in chosen])
        keep = convex & self.inside_boundary_all(xy)
        return CornerTable(xy[keep], prev[keep], nxt[keep], owner[keep])

    def nodes_outside_boundary(self, obstacle: int) -> frozenset[XY]:
        """The corners (``node_points``) of ``obstacles[obstacle]`` that
        :meth:`inside_boundary` rejects; worked out once per obstacle."""
        if self.boundary is None:
            return frozenset()
        found = self._outside_of.get(obstacle)
        if found is None:
            o = self.obstacles[obstacle]
            if self.boundary_is_convex:
                # Every corner at once is cheaper than a numpy pass per obstacle met (the
                # same arithmetic, row by row).
                a, b = self.rings.offsets[obstacle], self.rings.offsets[obstacle + 1]
                outside = o.ring[o.convex_mask & ~self._inside_all[a:b]]
            else:
                nodes = o.ring[o.convex_mask]
                outside = nodes[~self.inside_boundary_all(nodes)]
            found = self._outside_of[obstacle] = frozenset(
                (x, y) for x, y in outside.tolist())
        return found

    @cached_property
    def _outside_of(self) -> dict[int, frozenset[XY]]:
        return {}

    @cached_property
    def node_count(self) -> int:
        return int(self.rings.convex.sum())

    @cached_property
    def boundary_is_convex(self) -> bool:
        if self.boundary is None:
            return True
        hull = self.boundary.convex_hull
        return bool(hull.area - self.boundary.area <= 1e-12 * max(hull.area, 1.0))

    @cached_property
    def _boundary_half_planes(self) -> list[tuple[float, float, float]]:
        """(nx, ny, c) with n·x <= c inside, for a convex boundary (tested per node, in Python)."""
        assert self.boundary is not None
        ring = ring_vertices(self.boundary).tolist()
        planes = []
        for (ax, ay), (bx, by) in zip(ring, ring[1:] + ring[:1], strict=True):
            nx, ny = by - ay, -(bx - ax)
            norm = math.hypot(nx, ny)
            planes.append((nx / norm, ny / norm, (nx * ax + ny * ay) / norm))
        return planes

    def inside_boundary(self, p: XY) -> bool:
        """True when ``p`` is inside or on the (shrunk) boundary."""
        if self.boundary is None:
            return True
        if self.boundary_is_convex:
            x, y = p
            # Tolerance far below NODE_OFFSET_M, so nodes on the inside never fail it.
            return all(nx * x + ny * y <= c + 1e-9 for nx, ny, c in self._boundary_half_planes)
        return bool(self.boundary.covers(Point(p)))

    def inside_boundary_all(self, xy: FloatArray) -> npt.NDArray[np.bool_]:
        """:meth:`inside_boundary` for each row of ``xy`` (n, 2), with the same arithmetic."""
        if self.boundary is None:
            return np.ones(len(xy), dtype=bool)
        if self.boundary_is_convex:
            inside = np.ones(len(xy), dtype=bool)
            for nx, ny, c in self._boundary_half_planes:
                inside &= nx * xy[:, 0] + ny * xy[:, 1] <= c + 1e-9
            return inside
        # For a point, intersecting a polygon is being covered by it.
        return np.asarray(shapely.intersects_xy(self.boundary, xy[:, 0], xy[:, 1]), dtype=bool)

    def segment_inside_boundary(self, p: XY, q: XY) -> bool:
        if self.boundary is None:
            return True
        if self.boundary_is_convex:
            return self.inside_boundary(p) and self.inside_boundary(q)
        return bool(self.boundary.covers(LineString([p, q])))

    def visible(self, p: XY, q: XY) -> bool:
        """True when the leg P→Q is free: through no obstacle, and inside the boundary."""
        return self.segment_inside_boundary(p, q) and not self.visibility_index.blocked(p, q)

    def obstacle_containing(self, p: XY) -> SceneObstacle | None:
        """The obstacle whose blocking polygon's interior holds ``p``, if any."""
        for i, _t0, _t1 in self.index.crossings(p, p):
            return self.obstacles[i]
        return None


class PreparedMap:
    """A map inflated by ``clearance_m`` and indexed, ready for many queries.

    Use :func:`prepare` to make one. Each view (:attr:`exact_scene`, :attr:`nfs_scene`) is
    built when a query first needs it, and once: an NFS query never pays for the exact view.
    ``changes`` says what preparation changed about the map (merged obstacles, hulls of
    non-convex ones), group by group; ``warnings`` sums them up, one line per kind.
    """

    def __init__(self, map_: Map, clearance_m: float = DEFAULT_CLEARANCE_M, *,
                 clearance_note: str = "") -> None:
        self.clearance_m = check_clearance_m(clearance_m)
        #: What the clearance is made of, said after it in messages (``clearance 1 m +
        #: WP_RADIUS 2 m``), for a caller that adds an allowance of its own to the user's.
        self.clearance_note = clearance_note
        _check_extent(map_)
        self.map = map_
        # Each obstacle grown by what its polygon does not hold already (Obstacle.margin_m):
        # one distance for all when none holds any, as nearly every map.
        obstacles = map_.obstacles
        distance: float | list[float] = self.clearance_m
        if any(o.inflated_m for o in obstacles):
            distance = [o.margin_m(self.clearance_m) for o in obstacles]
        self._inflated = inflate_all([o.polygon for o in obstacles], distance)
        self._inflated_tree = STRtree(self._inflated) if self._inflated else None
        self.boundary: Polygon | None = None
        if map_.boundary is not None:
            shrunk = map_.boundary
            if self.clearance_m > 0.0:
                shrunk = map_.boundary.buffer(
                    -self.clearance_m, join_style="mitre", mitre_limit=2.0
                )
            if shrunk.is_empty:
                raise NoRouteError(
                    f"the boundary leaves no room: shrunk by the clearance of "
                    f"{self._clearance_words()} nothing of it is left"
                )
            self.boundary = _as_polygon(shrunk) if not isinstance(shrunk, Polygon) else shrunk
        self.changes: list[MapChange] = []
        self._exact_clusters = self._cluster_exact()

    @property
    def warnings(self) -> list[str]:
        """:attr:`changes` summed up, one line per kind (see :func:`summarise`)."""
        return summarise(self.changes, self.clearance_m)

    def _cluster_exact(self) -> list[tuple[tuple[str, ...], Polygon]]:
        ids = [o.id for o in self.map.obstacles]
        groups = _components(self._inflated, MERGE_GAP_M, self._inflated_tree)
        merged = _merge_groups(self._inflated, groups)
        clusters: list[tuple[tuple[str, ...], Polygon]] = []
        # The exact planner tests legs against the convex parts of merged obstacles: in
        # GEOS, a leg against a merged row of trees cost several times the scalar test of
        # each of its trees (see Scene.blocking_parts).
        self._exact_parts: list[Polygon] = []
        for group in groups:
            if len(group) == 1:
                alone = self._inflated[group[0]]
                clusters.append(((ids[group[0]],), alone))
                self._exact_parts.append(alone)
                continue
            names = tuple(ids[i] for i in group)
            union, parts = merged[group[0]]
            clusters.append((names, union))
            self._exact_parts.extend(parts)
            self.changes.append(MapChange(
                ChangeKind.MERGED, names,
                f"obstacles {', '.join(repr(n) for n in names)} touch or overlap after "
                f"inflation by {short_number(self.clearance_m)} m: merged into one (the gap "
                "between them is too narrow to drive)"))
        return clusters

    @cached_property
    def _cluster_rings(self) -> tuple[FloatArray, npt.NDArray[np.int64]]:
        """The rings (:func:`rings_of`) of the exact view's blocking polygons, which the NFS
        view starts from too."""
        # Counter-clockwise: inflate_all and _merge_groups orient what they make.
        return rings_of([poly for _, poly in self._exact_clusters], counter_clockwise=True)

    @cached_property
    def exact_scene(self) -> Scene:
        """True shapes (merged where touching): what the exact planner searches."""
        scene = Scene.build(self._exact_clusters, self.boundary, self._exact_parts,
                            self._cluster_rings)
        _ = scene.corner_table  # part of preparing the map, not of its first query
        return scene

    @cached_property
    def nfs_scene(self) -> Scene:
        """Convex hulls, merged until none touch: what NFS searches.

        A single obstacle convex beyond doubt (:func:`convex_turn`) is its own hull: it is
        taken as it is, its ring turned to start where GEOS starts the hull
        (:func:`lowest_first`), so the view is the one GEOS's hulls give, vertex for vertex,
        at a fraction of the cost on a map of 10,000 trees. Only the others (merged groups,
        non-convex shapes) are given to GEOS. Two obstacles taken as they are were apart
        after inflation (else they would be one group), so only hulls that grew, and then
        hulls merged, can touch another.
        """
        clusters = self._exact_clusters
        boundary, pockets = self._nfs_boundary
        if pockets:
            clusters = clusters + pockets
        if not clusters:
            return Scene.build([], boundary)
        if pockets:
            xy, offsets = rings_of([poly for _, poly in clusters], counter_clockwise=True)
        else:
            xy, offsets = self._cluster_rings
        n = len(clusters)
        counts = np.diff(offsets)
        single = np.fromiter((len(names) == 1 for names, _ in clusters), dtype=bool, count=n)
        candidates = np.flatnonzero(single & (counts >= 3))
        cand_xy, cand_offsets = take_rings(xy, offsets, candidates)
        # Grown vertex for vertex too (grow_rings): GEOS, which would grow the rest, may start
        # the grown ring elsewhere for a polygon that starts elsewhere.
        as_is = (convex_turn(cand_xy, cand_offsets) == 1) & grows_plainly(cand_xy, cand_offsets)
        own = np.zeros(n, dtype=bool)
        own[candidates[as_is]] = True
        rest = np.flatnonzero(~own)
        polygons = np.asarray([poly for _, poly in clusters], dtype=object)
        hulls = shapely.convex_hull(polygons[rest])
        hull_area = shapely.area(hulls)
        not_convex = hull_area - shapely.area(polygons[rest]) > 1e-9 * np.maximum(hull_area, 1.0)
        for k in rest[not_convex].tolist():
            names = clusters[k][0]
            self.changes.append(MapChange(
                ChangeKind.HULL, names,
                f"obstacle {'+'.join(names)!r} is not convex: NFS plans around its convex "
                "hull (the exact planner uses its true shape)"))
        oriented = shapely.orient_polygons(hulls)
        polygons[rest] = oriented
        # Stacked rings: the candidates' (turned), then the hulls'; each item's row in them.
        rest_xy, rest_offsets = rings_of(oriented, counter_clockwise=True)
        ring_xy = np.concatenate([lowest_first(cand_xy, cand_offsets), rest_xy])
        ring_offsets = np.concatenate([cand_offsets[:-1], rest_offsets + cand_offsets[-1]])
        rows = np.empty(n, dtype=np.int64)
        rows[candidates] = np.arange(len(candidates))
        rows[rest] = len(candidates) + np.arange(len(rest))
        items = [(names, hull) for (names, _), hull in zip(clusters, polygons.tolist(),
                                                            strict=True)]
        may_touch = rest
        while True:
            groups = _components([p for _, p in items], MERGE_GAP_M, only=may_touch)
            if len(groups) == len(items):
                break
            merged: list[tuple[tuple[str, ...], Polygon]] = []
            merged_rows: list[int] = []
            grown: list[int] = []
            for group in groups:
                if len(group) == 1:
                    merged.append(items[group[0]])
                    merged_rows.append(int(rows[group[0]]))
                    continue
                names = tuple(n for i in group for n in items[i][0])
                hull = shapely.union_all([items[i][1] for i in group]).convex_hull
                grown.append(len(merged))
                merged.append((names, shapely.orient_polygons(Polygon(hull.exterior))))
                merged_rows.append(-1)
                self.changes.append(MapChange(
                    ChangeKind.HULLS_MERGED, names,
                    f"convex hulls of {', '.join(repr(n) for n in names)} overlap: NFS treats "
                    "them as one obstacle"))
            new_xy, new_offsets = rings_of([merged[k][1] for k in grown], counter_clockwise=True)
            first_new = len(ring_offsets) - 1
            ring_xy = np.concatenate([ring_xy, new_xy])
            ring_offsets = np.concatenate([ring_offsets[:-1], new_offsets + ring_offsets[-1]])
            rows = np.asarray(merged_rows, dtype=np.int64)
            may_touch = np.asarray(grown, dtype=np.int64)
            rows[may_touch] = first_new + np.arange(len(grown))
            items = merged
        return Scene.build(items, boundary, rings=take_rings(ring_xy, ring_offsets, rows))

    @cached_property
    def _nfs_boundary(self) -> tuple[Polygon | None,
                                     list[tuple[tuple[str, ...], Polygon]]]:
        """The boundary NFS plans within, and the obstacles that stand for the rest of it.

        NFS goes around obstacles; a non-convex boundary has no obstacle to go around where a
        straight leg leaves it (the search could only give up). So NFS plans within the
        boundary's convex hull, with each pocket (a part of the hull outside the boundary:
        the bays between its arms) as an obstacle: the same free space, in the terms NFS
        works in. A pocket that is not convex is seen as its hull, as any obstacle is.
        """
        boundary = self.boundary
        if boundary is None:
            return None, []
        hull = boundary.convex_hull
        if hull.area - boundary.area <= 1e-12 * max(hull.area, 1.0):
            return boundary, []
        parts = shapely.get_parts(shapely.make_valid(hull.difference(boundary)))
        pockets = [shapely.orient_polygons(part) for part in parts
                   if isinstance(part, Polygon) and part.area > 1e-9 * hull.area]
        if not pockets:
            return boundary, []
        items: list[tuple[tuple[str, ...], Polygon]] = [
            ((f"boundary pocket {k}",), pocket) for k, pocket in enumerate(pockets, 1)]
        self.changes.append(MapChange(
            ChangeKind.POCKETS, tuple(names[0] for names, _ in items),
            f"the boundary is not convex: NFS plans within its convex hull, with its "
            f"{len(items)} pocket{'s' if len(items) != 1 else ''} (the bays outside the "
            "boundary) as obstacles"))
        hull_polygon = shapely.orient_polygons(Polygon(hull.exterior))
        return hull_polygon, items

    @cached_property
    def _merged_tree(self) -> tuple[list[tuple[tuple[str, ...], Polygon]], STRtree | None]:
        """The clusters of several obstacles, and an index of them (for enclosed points)."""
        merged = [c for c in self._exact_clusters if len(c[0]) > 1]
        return merged, STRtree([poly for _, poly in merged]) if merged else None

    def _clearance_words(self) -> str:
        """``3 m (clearance 1 m + WP_RADIUS 2 m)``: the clearance, and what it is made of."""
        note = f" ({self.clearance_note})" if self.clearance_note else ""
        return f"{short_number(self.clearance_m)} m{note}"

    def _where(self, name: str, point: XY) -> str:
        """``goal (12.5, -3)``, with latitude and longitude too on a map with an origin (the
        frame a GeoJSON or .plan map's user thinks in)."""
        x, y = point
        text = f"{name} ({short_number(x)}, {short_number(y)}"
        if self.map.origin is not None:
            lat, lon = LocalFrame(self.map.origin).to_latlon(x, y)
            text += (f"; lat {format_number(float(lat), '.7f')}, "
                     f"lon {format_number(float(lon), '.7f')}")
        return text + ")"

    def _too_close(self, gap_m: float, what: str, *, obstacle: Obstacle | None = None) -> str:
        """``1.2 m from obstacle 'shed', closer than the clearance 3 m (...)``; ``obstacle``:
        the one measured to, whose polygon may hold some of the clearance already."""
        held_m = obstacle.inflated_m if obstacle is not None else 0.0
        margin_m = obstacle.margin_m(self.clearance_m) if obstacle is not None else (
            self.clearance_m)
        gap, needed = short_number(gap_m), short_number(margin_m)
        # A point on the inflated edge itself is refused too (no node can be placed there).
        relation = "at the edge of" if gap == needed else "closer than"
        said = f"{gap} m from {what}, {relation} the clearance {self._clearance_words()}"
        if held_m:
            said += (f" less the {short_number(held_m)} m its polygon already holds "
                     f"({needed} m)")
        return said

    def check_endpoint(self, name: str, point: XY) -> None:
        """Raise :class:`NoRouteError` when ``point`` (start or goal) cannot be driven to,
        saying whether it is inside an obstacle or the boundary or only closer than the
        clearance, and by how much."""
        x, y = point
        if not (math.isfinite(x) and math.isfinite(y)):
            raise MapError("must be a finite point", field=name, value=point)
        if max(abs(x), abs(y)) > MAX_EXTENT_M:
            raise MapError(f"{name} is beyond {short_number(MAX_EXTENT_M)} m from the origin",
                           field=name, value=point)
        here = Point(point)

        def where() -> str:  # only for a refusal: it converts to lat/lon
            return self._where(name, point)

        if self.boundary is not None and not self.boundary.covers(here):
            outline = self.map.boundary
            assert outline is not None  # the shrunk boundary is made from it
            edge_m = outline.exterior.distance(here)
            if not outline.covers(here):
                raise NoRouteError(f"{where()} is outside the boundary, {short_number(edge_m)} m "
                                   "beyond it")
            raise NoRouteError(f"{where()} is {self._too_close(edge_m, 'the boundary')}")
        if self._inflated_tree is not None:
            for i in self._inflated_tree.query(here, predicate="intersects").tolist():
                poly = self._inflated[i]
                if poly.contains_properly(here) or poly.boundary.distance(here) < NODE_OFFSET_M:
                    obstacle = self.map.obstacles[i]
                    if obstacle.polygon.covers(here):
                        inside_m = obstacle.polygon.exterior.distance(here)
                        reason = (f"is inside obstacle {obstacle.id!r} "
                                  f"({short_number(inside_m)} m from its edge)")
                    else:
                        reason = "is " + self._too_close(obstacle.polygon.distance(here),
                                                         f"obstacle {obstacle.id!r}",
                                                         obstacle=obstacle)
                    raise NoRouteError(f"{where()} {reason}", obstacle_id=obstacle.id)
        # Not inside any one obstacle, but perhaps in a pocket that merged ones close (their
        # union's holes are filled): only clusters of several can hold such a point.
        merged, tree = self._merged_tree
        if tree is not None:
            hits = tree.query(Point(point), predicate="within").tolist()  # in the interior
            if hits:
                names = merged[min(hits)][0]
                raise NoRouteError(
                    f"{where()} is enclosed by obstacles {'+'.join(names)} (they touch or "
                    "overlap after inflation and leave no way out)",
                    obstacle_id=names[0],
                )


def _check_extent(map_: Map) -> None:
    """Refuse the first shape (obstacles in order, then the boundary) reaching beyond
    MAX_EXTENT_M; the bounds of all of them in one GEOS call."""
    shapes = [o.polygon for o in map_.obstacles]
    if map_.boundary is not None:
        shapes.append(map_.boundary)
    if not shapes:
        return
    reach = np.abs(shapely.bounds(np.asarray(shapes, dtype=object))).max(axis=1)
    beyond = np.flatnonzero(reach > MAX_EXTENT_M)
    if not len(beyond):
        return
    k = int(beyond[0])
    name = f"obstacle {map_.obstacles[k].id!r}" if k < len(map_.obstacles) else "the boundary"
    raise MapError(
        f"{name} reaches beyond {short_number(MAX_EXTENT_M)} m from the origin: local coordinates "
        "are metres from the map's origin",
        value=shapes[k].bounds,
    )


def prepare(map_: Map, clearance_m: float = DEFAULT_CLEARANCE_M, *,
            clearance_note: str = "") -> PreparedMap:
    """Inflate, merge and index ``map_`` for planning with ``clearance_m`` (metres; by default
    :data:`~rover_nfs.planning.clearance.DEFAULT_CLEARANCE_M`, as ``rover-nfs plan``).

    ``clearance_note`` says what the clearance is made of, where messages report it (``run``
    plans with the user's clearance plus the vehicle's ``WP_RADIUS``). A clearance that is not
    a finite number >= 0 is an :class:`~rover_nfs.errors.InputError`.
    """
    return PreparedMap(map_, clearance_m, clearance_note=clearance_note)
