"""Polygon helpers: inflation that keeps convex shapes convex, vertex rings, convex hulls.

Inflation uses a mitred offset (``join_style="mitre"``): for a convex polygon the result is
the intersection of the edge half-planes pushed out by the clearance, which contains the
rounded (Minkowski) offset, so any path outside it keeps the clearance, and a rectangle stays a
rectangle with four corners. Corners sharper than the mitre limit are bevelled; the bevel
still lies at least ``clearance_m`` from the corner (GEOS places it ``mitre_limit × clearance``
out), so containment holds there too.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon

__all__ = [
    "CONVEX_SINE",
    "MITRE_LIMIT",
    "NODE_OFFSET_M",
    "convex_hull_indices",
    "convex_turn",
    "drop_collinear",
    "extend_convex_ring",
    "grow_rings",
    "grows_plainly",
    "inflate",
    "inflate_all",
    "lowest_first",
    "ring_edge_vectors",
    "ring_edges",
    "ring_neighbours",
    "ring_next",
    "ring_previous",
    "ring_vertices",
    "rings_of",
    "take_rings",
]

FloatArray = npt.NDArray[np.float64]

#: Ratio of mitre length to offset beyond which a corner is bevelled. 2.0 keeps every corner
#: of 60° or more (all rectangle corners) sharp.
MITRE_LIMIT = 2.0

#: Route corners (nodes) are placed this far outside the inflated obstacles that legs are tested
#: against. That gap is the tolerance of the blocked-segment test: a leg that grazes a corner or
#: runs along an edge passes about a micrometre clear instead of exactly on the boundary, so
#: floating-point rounding can never turn a grazing leg into a blocked one, nor let a leg
#: scrape below the clearance.
NODE_OFFSET_M = 1e-6


def inflate(polygon: Polygon, distance_m: float) -> Polygon:
    """``polygon`` grown by ``distance_m`` with mitred corners (``distance_m`` ≥ 0)."""
    return inflate_all([polygon], distance_m)[0]


def inflate_all(polygons: Sequence[Polygon],
                distance_m: float | Sequence[float] | FloatArray) -> list[Polygon]:
    """:func:`inflate` for each of ``polygons``, in one call to GEOS for them all;
    ``distance_m`` one distance for all, or one per polygon."""
    # GEOS returns an empty polygon for subnormal distances; nothing below a picometre is real.
    # Oriented either way, so that the result always runs counter-clockwise.
    array = np.asarray(polygons, dtype=object)
    if np.ndim(distance_m) == 0:
        if float(distance_m) <= 1e-12:  # type: ignore[arg-type]
            return list(shapely.orient_polygons(array))
        grown = shapely.buffer(array, distance_m, join_style="mitre", mitre_limit=MITRE_LIMIT)
        return list(shapely.orient_polygons(grown))
    distances = np.asarray(distance_m, dtype=np.float64)
    grown = array.copy()
    some = distances > 1e-12
    if some.any():
        grown[some] = shapely.buffer(array[some], distances[some], join_style="mitre",
                                     mitre_limit=MITRE_LIMIT)
    return list(shapely.orient_polygons(grown))


def ring_previous(ring: FloatArray) -> FloatArray:
    """Each row's predecessor around the ring (``np.roll(ring, 1, axis=0)``, without its
    overhead: preparing a map of 1000 obstacles calls this thousands of times)."""
    return np.concatenate((ring[-1:], ring[:-1]))


def ring_next(ring: FloatArray) -> FloatArray:
    """Each row's successor around the ring (``np.roll(ring, -1, axis=0)``)."""
    return np.concatenate((ring[1:], ring[:1]))


def ring_vertices(polygon: Polygon) -> FloatArray:
    """The exterior's vertices, counter-clockwise, without the closing repeat, as (n, 2)."""
    ring = shapely.orient_polygons(polygon).exterior
    coords = np.asarray(ring.coords, dtype=np.float64)[:-1]
    # Drop repeated and collinear vertices: they are no corners and would only add nodes.
    return drop_collinear(coords, np.array([0, len(coords)], dtype=np.int64))[0]


def rings_of(polygons: Sequence[Polygon], *, counter_clockwise: bool = False
             ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """:func:`ring_vertices` of every polygon at once: all vertices stacked as (n, 2), and the
    index where each polygon's ring starts (one more entry at the end: the total).

    The same vertices as :func:`ring_vertices` polygon by polygon, in a few numpy and GEOS
    calls: preparing a map of 10,000 obstacles took a second polygon by polygon.
    ``counter_clockwise``: the exteriors are known to run counter-clockwise already (as
    :func:`inflate_all` leaves them), so they are not oriented again.
    """
    if not len(polygons):
        return np.zeros((0, 2)), np.zeros(1, dtype=np.int64)
    array = np.asarray(polygons, dtype=object)
    if not counter_clockwise:
        array = shapely.orient_polygons(array)
    # A polygon's coordinates are its exterior's, then its holes': only with holes is the
    # exterior taken out first (it costs an object per polygon).
    if shapely.get_num_interior_rings(array).any():
        array = shapely.get_exterior_ring(array)
    coords, owner = shapely.get_coordinates(array, return_index=True)
    counts = np.bincount(owner, minlength=len(polygons))
    ends = np.cumsum(counts)
    closing = np.zeros(len(coords), dtype=bool)
    closing[ends - 1] = True
    coords = coords[~closing]
    counts = counts - 1
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    return drop_collinear(coords, offsets)


def drop_collinear(coords: FloatArray, offsets: npt.NDArray[np.int64]
                   ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Rings stacked as :func:`rings_of` returns them, without their repeated vertices (one
    of each run kept) and then their collinear ones."""
    ex, ey, ex_in, ey_in = ring_edge_vectors(coords, offsets)
    # A repeated vertex first: kept once. Left in, both copies would go below (the edge
    # between them has no length), and with them a corner of the polygon.
    fresh = (ex_in != 0.0) | (ey_in != 0.0)
    if not fresh.all():
        coords, offsets = _keep_rows(coords, offsets, fresh)
        ex, ey, ex_in, ey_in = ring_edge_vectors(coords, offsets)
    cross = ex_in * ey - ey_in * ex
    scale = np.hypot(ex_in, ey_in) * np.hypot(ex, ey)
    keep = (scale > 0.0) & (np.abs(cross) > 1e-12 * scale)
    return _keep_rows(coords, offsets, keep)


def _keep_rows(coords: FloatArray, offsets: npt.NDArray[np.int64], keep: npt.NDArray[np.bool_]
               ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """The rows ``keep`` of rings stacked as :func:`rings_of` returns them, stacked so."""
    owner = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    kept_counts = np.bincount(owner[keep], minlength=len(offsets) - 1)
    return coords[keep], np.concatenate(([0], np.cumsum(kept_counts))).astype(np.int64)


def _mitre_corners(xy: FloatArray, offsets: npt.NDArray[np.int64]
                   ) -> tuple[npt.NDArray[np.bool_], FloatArray, FloatArray, FloatArray]:
    """At each vertex of rings stacked as :func:`rings_of` returns them: whether the corner
    is convex with a mitre of at most MITRE_LIMIT times the distance (grown vertex for
    vertex, see :func:`grow_rings`), and the outward unit normals of the edges into and out
    of it with their dot product."""
    ex, ey, ex_in, ey_in = ring_edge_vectors(xy, offsets)
    len_in = np.hypot(ex_in, ey_in)
    len_out = np.hypot(ex, ey)
    n_in = np.column_stack([ey_in / len_in, -ex_in / len_in])
    n_out = np.column_stack([ey / len_out, -ex / len_out])
    dot = n_in[:, 0] * n_out[:, 0] + n_in[:, 1] * n_out[:, 1]
    # Convex, and a mitre of at most MITRE_LIMIT times the distance: 2 / (1 + dot) <= limit².
    plain = (ex_in * ey - ey_in * ex > 0.0) & (
        (1.0 + dot) * MITRE_LIMIT**2 > 2.0 * (1.0 + 1e-9))
    return plain, n_in, n_out, dot


def grows_plainly(xy: FloatArray, offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
    """For each ring stacked as :func:`rings_of` returns them (none empty): whether
    :func:`grow_rings` grows it vertex for vertex, without GEOS."""
    return np.logical_and.reduceat(_mitre_corners(xy, offsets)[0], offsets[:-1])


def grow_rings(polygons: Sequence[Polygon], distance_m: float,
               rings: tuple[FloatArray, npt.NDArray[np.int64]] | None = None,
               ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """:func:`rings_of` the polygons grown by a small ``distance_m`` (> 0) with mitred
    corners, as :func:`inflate_all` grows them, in a few numpy calls for all of them.

    A convex polygon whose corners all stay within the mitre limit is grown vertex by vertex:
    each corner moves out along its bisector to where the two edges pushed out by
    ``distance_m`` meet, ``v + d (n1 + n2) / (1 + n1·n2)`` with the edges' outward unit
    normals, one vertex for one vertex. That is GEOS's mitre join, to within GEOS's rounding
    (about 1e-10 m where it intersects nearly parallel offset edges; this formula has no such
    cancellation), at a tenth of its cost. Other polygons (a reflex corner, a corner sharp
    enough to be bevelled) go to GEOS. Each polygon's vertices come out the same whichever
    others it is grown with. ``rings``: the polygons' own :func:`rings_of`, when already made.
    """
    xy, offsets = rings if rings is not None else rings_of(polygons)
    if not len(xy):
        return xy, offsets
    plain, n_in, n_out, dot = _mitre_corners(xy, offsets)
    plain_polygon = np.logical_and.reduceat(plain, offsets[:-1])
    grown = xy + (n_in + n_out) * (distance_m / (1.0 + dot))[:, None]
    if not plain_polygon.all():
        owner = np.repeat(np.arange(len(polygons)), np.diff(offsets))
        by_geos = np.flatnonzero(~plain_polygon)
        geos_xy, geos_offsets = rings_of(inflate_all([polygons[i] for i in by_geos.tolist()],
                                                     distance_m), counter_clockwise=True)
        mine = plain_polygon[owner]
        grown = np.concatenate([grown[mine], geos_xy])
        owners = np.concatenate([owner[mine], np.repeat(by_geos, np.diff(geos_offsets))])
        order = np.argsort(owners, kind="stable")
        grown = grown[order]
        counts = np.bincount(owners, minlength=len(polygons))
        offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    return drop_collinear(grown, offsets)


#: How clearly every corner of a ring must turn one way for :func:`convex_turn` to call the
#: ring convex: the sine of the turn, far above the rounding of the cross product.
CONVEX_SINE = 1e-9


def convex_turn(coords: FloatArray, offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.int8]:
    """For rings stacked as :func:`rings_of` returns them (at least three vertices each, no
    closing point): 1 where the ring is convex and counter-clockwise beyond doubt, -1 where
    it is so clockwise, 0 otherwise. Beyond doubt: every corner turns the same way, with a
    sine of at least :data:`CONVEX_SINE`, and the edges turn round once (not a star that
    winds twice). Such a ring is a simple polygon, valid as GEOS tests it, and every vertex
    of it is a vertex of its convex hull."""
    starts = offsets[:-1]
    # Vertex k's corner turns from the edge before it (``ex_in``, ``ey_in``) to the edge to
    # the next vertex round its ring.
    ex, ey, ex_in, ey_in = ring_edge_vectors(coords, offsets)
    cross = ex_in * ey - ey_in * ex
    clear = cross * cross > CONVEX_SINE**2 * (ex_in * ex_in + ey_in * ey_in) * (ex * ex + ey * ey)
    left = np.logical_and.reduceat(clear & (cross > 0.0), starts)
    right = np.logical_and.reduceat(clear & (cross < 0.0), starts)
    # Turning one way by less than half a turn at each corner, the edges' direction passes
    # from below the x axis (ey < 0) to above it once per full turn: once for a simple ring,
    # twice for a pentagram. (Signs of differences of floats are exact.)
    rises = np.add.reduceat(((ey_in < 0.0) & (ey >= 0.0)).astype(np.int64), starts)
    once = rises == 1
    return np.where(left & once, 1, np.where(right & once, -1, 0)).astype(np.int8)


def take_rings(coords: FloatArray, offsets: npt.NDArray[np.int64], rows: npt.NDArray[np.int64]
               ) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Rings ``rows`` (in that order) of rings stacked as :func:`rings_of` returns them,
    stacked the same way."""
    counts = np.diff(offsets)[rows]
    out_offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    # Output row k of ring j comes from its input row offsets[rows[j]] + (k - out_offsets[j]).
    shift = np.repeat(offsets[:-1][rows] - out_offsets[:-1], counts)
    return coords[np.arange(int(out_offsets[-1])) + shift], out_offsets


def lowest_first(coords: FloatArray, offsets: npt.NDArray[np.int64]) -> FloatArray:
    """Each ring stacked as :func:`rings_of` returns them (none empty), turned to start at
    its lowest vertex (least y, then least x; the first such, should one appear twice),
    keeping its order: where GEOS starts the convex hull of a convex polygon, once oriented
    counter-clockwise."""
    starts = offsets[:-1]
    counts = np.diff(offsets)
    x, y = coords[:, 0], coords[:, 1]
    owner = np.repeat(np.arange(len(counts)), counts)
    low = y == np.minimum.reduceat(y, starts)[owner]
    low_x = np.where(low, x, np.inf)
    lowest = low & (x == np.minimum.reduceat(low_x, starts)[owner])
    # The first lowest row of each ring: the one with no lowest row before it in its ring.
    seen = np.cumsum(lowest)
    before = (seen - lowest)[starts]
    first = np.flatnonzero(lowest & (seen - before[owner] == 1))
    # Row k of a ring takes the vertex (k + first - start) round it.
    turn = (first - starts)[owner]
    local = np.arange(len(coords)) - starts[owner]
    return coords[starts[owner] + (local + turn) % counts[owner]]


def ring_neighbours(coords: FloatArray, offsets: npt.NDArray[np.int64]
                    ) -> tuple[FloatArray, FloatArray]:
    """Each vertex's predecessor and successor around its own ring, for rings stacked as
    :func:`rings_of` returns them."""
    # Each vertex's neighbour is the next or previous row, but at a ring's first and last
    # vertex, which wrap round to its last and first.
    starts, ends = offsets[:-1], offsets[1:]
    filled = ends > starts
    starts, ends = starts[filled], ends[filled]
    before = np.arange(-1, len(coords) - 1)
    before[starts] = ends - 1
    after = np.arange(1, len(coords) + 1)
    after[ends - 1] = starts
    return coords[before], coords[after]


def ring_edge_vectors(coords: FloatArray, offsets: npt.NDArray[np.int64]
                      ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """For rings stacked as :func:`rings_of` returns them: at each vertex the edge to the next
    vertex round its ring (``ex``, ``ey``) and the edge from the previous one (``ex_in``,
    ``ey_in``), by differences of neighbouring rows (the same differences as from
    :func:`ring_neighbours`' rows, without gathering them)."""
    starts, ends = offsets[:-1], offsets[1:]
    filled = ends > starts
    starts, ends = starts[filled], ends[filled]
    x, y = coords[:, 0], coords[:, 1]
    ex, ey = np.empty_like(x), np.empty_like(y)
    ex[:-1], ey[:-1] = x[1:] - x[:-1], y[1:] - y[:-1]
    ex[ends - 1], ey[ends - 1] = x[starts] - x[ends - 1], y[starts] - y[ends - 1]
    ex_in, ey_in = np.empty_like(ex), np.empty_like(ey)
    ex_in[1:], ey_in[1:] = ex[:-1], ey[:-1]
    ex_in[starts], ey_in[starts] = ex[ends - 1], ey[ends - 1]
    return ex, ey, ex_in, ey_in


def convex_hull_indices(points: Sequence[Sequence[float]] | FloatArray) -> list[int]:
    """Indices of the convex hull's vertices of ``points`` (n × 2), counter-clockwise.

    Andrew's monotone chain; collinear points on the hull's edges are left out, and duplicate
    points appear once (the lowest index wins).
    """
    pts = [(float(x), float(y)) for x, y in points]  # plain floats: this runs per core step
    order = sorted(range(len(pts)), key=lambda i: (pts[i][0], pts[i][1], i))
    unique: list[int] = []
    for i in order:
        if unique and pts[unique[-1]] == pts[i]:
            continue
        unique.append(i)
    if len(unique) <= 2:
        return unique

    def cross(o: int, a: int, b: int) -> float:
        (ox, oy), (ax, ay), (bx, by) = pts[o], pts[a], pts[b]
        return (ax - ox) * (by - oy) - (ay - oy) * (bx - ox)

    lower: list[int] = []
    for i in unique:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 0.0:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(unique):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 0.0:
            upper.pop()
        upper.append(i)
    return lower[:-1] + upper[:-1]


def ring_edges(ring: Sequence[tuple[float, float]]
               ) -> tuple[tuple[float, float, float, float], ...]:
    """Each edge ``ring[i] → ring[i + 1]`` of a ring (the last back to the first) as
    ``(ax, ay, bx - ax, by - ay)``: what a test of many points against one convex ring's
    edges reads, worked out once."""
    return tuple((ax, ay, bx - ax, by - ay)
                 for (ax, ay), (bx, by) in zip(ring, [*ring[1:], *ring[:1]], strict=True))


def extend_convex_ring(
    ring: Sequence[tuple[float, float]], point: tuple[float, float]
) -> list[tuple[float, float]] | None:
    """The convex hull of a convex counter-clockwise ``ring`` and one more ``point``.

    The edges that ``point`` sees from outside form one run; they are replaced by the two
    edges to ``point``. Returns the new ring (counter-clockwise, starting anywhere), or
    ``None`` when ``point`` sees no edge (it lies inside the ring or on its boundary).
    Linear in the ring's size, with no sorting: it runs once or twice per NFS core step.
    """
    px, py = point
    n = len(ring)
    twice = [*ring, *ring]  # the ring's vertices twice round: every run is one slice of it
    sees = [(bx - ax) * (py - ay) - (by - ay) * (px - ax) < 0.0
            for (ax, ay), (bx, by) in zip(ring, twice[1:n + 1], strict=True)]
    if True not in sees or False not in sees:
        return None  # inside or on the ring, or the ring is not convex counter-clockwise
    # The seen edges form one run (the ring is convex): the first run after an unseen edge
    # is edges first .. end - 1, counted twice round.
    sees_twice = sees + sees
    first = sees_twice.index(True, sees.index(False))
    end = sees_twice.index(False, first)
    # Keep the vertices from the end of the last seen edge round to the start of the first.
    start = end % n
    out = twice[start:start + n - end + first + 1]
    out.append(point)
    return out
