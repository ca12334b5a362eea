"""The blocked-segment test and the spatial index behind it.

:class:`SegmentIndex` holds the obstacles the planners test legs against (already inflated by
the clearance) and answers, for a segment P→Q, which of them it passes through the *interior*
of, ordered by where it enters them; or, walking from Q and stopping as soon as it is known,
just the one it leaves last (NFS's core step needs only the obstacle nearest its target).
Touching a corner or running along an edge is not blocked;
:data:`~rover_nfs.geometry.polygons.NODE_OFFSET_M` explains the tolerance.

How a query avoids looking at every obstacle: obstacles are registered in a uniform grid by
their bounding boxes (about one obstacle per cell), a segment visits only the cells it crosses,
and only the obstacles registered there are tested. Convex obstacles are tested exactly with
the Cyrus–Beck clipping of the segment against their edge half-planes, in scalar code after a
bounding-circle rejection (numpy over the candidates of even a long segment across 1000
obstacles, about 75, was slower: its per-call overhead outweighs the loop); non-convex ones (the
exact planner keeps true shapes) go to GEOS.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, Point, Polygon

from rover_nfs.geometry.polygons import ring_edge_vectors, rings_of

__all__ = ["Crossing", "SegmentIndex", "last_exit", "passes_through_all"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: A leg must run at least this far (metres) through an obstacle's interior to count as blocked.
INTERIOR_TOLERANCE_M = 1e-9

#: Slack (fraction of a segment) between a cell's entry along a walk and an exit found
#: before it stops the walk early: far above the rounding of either, far below a cell.
_WALK_MARGIN = 1e-9

Crossing = tuple[int, float, float]  # (obstacle index, t_enter, t_exit), t in [0, 1] along P→Q


def last_exit(crossings: Sequence[Crossing]) -> Crossing:
    """The crossing that leaves last along P→Q (the obstacle in the way nearest Q): largest
    ``t_exit``, then largest ``t_enter``, then the lowest index."""
    return max(crossings, key=lambda c: (c[2], c[1], -c[0]))


def _clip_axis(start: float, delta: float, low: float, high: float,
               t_lo: float, t_hi: float) -> tuple[float, float] | None:
    """Narrow ``[t_lo, t_hi]`` to where ``start + t·delta`` lies within ``[low, high]``;
    ``None`` when nothing is left."""
    if delta == 0.0:
        return None if start < low or start > high else (t_lo, t_hi)
    ta, tb = (low - start) / delta, (high - start) / delta
    if ta > tb:
        ta, tb = tb, ta
    if ta > t_lo:
        t_lo = ta
    if tb < t_hi:
        t_hi = tb
    return None if t_lo > t_hi else (t_lo, t_hi)


def _clip_convex(planes: Sequence[tuple[float, float, float]], px: float, py: float,
                 dx: float, dy: float, length_m: float) -> tuple[float, float] | None:
    """Where P + t·d, t in [0, 1], runs through the interior of the convex polygon given by
    its open half-planes n·x < c (Cyrus–Beck): ``(t_enter, t_exit)``, or ``None`` when it
    runs through it for no more than INTERIOR_TOLERANCE_M (``length_m``: |d|; 0 for a point,
    which is inside or not)."""
    t_enter, t_exit = 0.0, 1.0
    for nx, ny, c in planes:
        num = c - (nx * px + ny * py)
        den = nx * dx + ny * dy
        if den > 0.0:
            bound = num / den
            if bound < t_exit:
                t_exit = bound
        elif den < 0.0:
            bound = num / den
            if bound > t_enter:
                t_enter = bound
        elif num <= 0.0:
            return None  # parallel to this edge and on or outside it
        if t_enter >= t_exit:
            return None
    if length_m == 0.0 or (t_exit - t_enter) * length_m > INTERIOR_TOLERANCE_M:
        return t_enter, t_exit
    return None


def passes_through_all(nx: FloatArray, ny: FloatArray, c: FloatArray, px: FloatArray | float,
                       py: FloatArray | float, dx: FloatArray, dy: FloatArray
                       ) -> npt.NDArray[np.bool_]:
    """:func:`_clip_convex` for many segments at once, with the same answers: which segments
    P + t·d (``px``, ``py`` one point or one per segment; ``dx``, ``dy`` a row of offsets) run
    through the interior of the convex polygon with half-plane columns ``nx``, ``ny``, ``c``
    (n·x < c, shaped ``(planes, 1)``).

    It is the same Cyrus–Beck clipping, operation for operation (IEEE float64 arithmetic
    gives the same in numpy elementwise as in Python): the loop there leaves early only when
    its answer can no longer change, so the span clipped is the largest entry and the
    smallest exit over all the planes.
    """
    num = c - (nx * px + ny * py)
    den = nx * dx + ny * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t_exit = np.where(den > 0.0, t, 1.0).min(axis=0)
    t_enter = np.where(den < 0.0, t, 0.0).max(axis=0)
    outside = ((den == 0.0) & (num <= 0.0)).any(axis=0)
    length_m = np.sqrt(dx * dx + dy * dy)
    hit: npt.NDArray[np.bool_] = (t_enter < t_exit) & ~outside & (
        (length_m == 0.0) | ((t_exit - t_enter) * length_m > INTERIOR_TOLERANCE_M))
    return hit


class SegmentIndex:
    """Obstacles as polygons in local metres, with fast "what does P→Q pass through" queries.

    >>> from shapely.geometry import box
    >>> index = SegmentIndex([box(0, 0, 1, 1), box(3, 0, 4, 1)])
    >>> [i for i, _, _ in index.crossings((-1.0, 0.5), (5.0, 0.5))]
    [0, 1]
    >>> index.blocked((-1.0, 1.0), (5.0, 1.0))  # runs along the top edges: not blocked
    False
    """

    def __init__(self, polygons: Sequence[Polygon],
                 rings: tuple[FloatArray, IntArray] | None = None) -> None:
        """Index ``polygons``; ``rings``: their :func:`rings_of`, when already made."""
        self.polygons: tuple[Polygon, ...] = tuple(polygons)
        n = len(self.polygons)
        # Everything per polygon is computed for all of them at once: a map of 10,000
        # obstacles took over half a second polygon by polygon.
        array = np.asarray(self.polygons, dtype=object)
        coords, offsets = rings if rings is not None else rings_of(self.polygons)
        counts = np.diff(offsets)
        if n:
            # Edge half-planes n·x < c of each ring, outward normals (ey, -ex) for CCW rings.
            ex, ey, ex_in, ey_in = ring_edge_vectors(coords, offsets)
            # Convex: a simple ring (the polygons are valid) turning left at every vertex.
            left = ex_in * ey - ey_in * ex > 0.0
            convex = (np.logical_and.reduceat(left, offsets[:-1])
                      & (shapely.get_num_interior_rings(array) == 0))
            plane_rows = np.column_stack([ey, -ex, ey * coords[:, 0] + (-ex) * coords[:, 1]])
            # Each polygon's bounding circle, the first (cheap) test of a candidate.
            owner = np.repeat(np.arange(n), counts)
            centres = np.add.reduceat(coords, offsets[:-1], axis=0) / counts[:, None]
            reach = np.hypot(coords[:, 0] - centres[owner, 0], coords[:, 1] - centres[owner, 1])
            radii = np.maximum.reduceat(reach, offsets[:-1]) * (1 + 1e-9) + 1e-9
        else:
            convex = np.zeros(0, dtype=bool)
            plane_rows = np.zeros((0, 3))
            centres, radii = np.zeros((0, 2)), np.zeros(0)
        self._convex_mask = convex
        self._centres = centres
        # Plain lists: the scan reads one entry per candidate, where numpy indexing is slow.
        self._convex: list[bool] = convex.tolist()
        self._circles: list[tuple[float, float, float]] = list(
            zip(centres[:, 0].tolist(), centres[:, 1].tolist(), radii.tolist(), strict=True))
        self._plane_rows = plane_rows
        self._plane_offsets = offsets
        # Each convex polygon's half-planes as plain tuples, made when a query first tests
        # it: a query meets only a handful of candidates, for which scalar code beats numpy's
        # per-call overhead, and most polygons of a large map are never tested at all.
        self._planes: list[list[tuple[float, float, float]] | None] = [None] * n
        self._build_grid()

    def _planes_of(self, i: int) -> list[tuple[float, float, float]]:
        rows = self._plane_rows[self._plane_offsets[i]:self._plane_offsets[i + 1]]
        planes = [(a, b, c) for a, b, c in rows.tolist()]
        self._planes[i] = planes
        return planes

    # -- grid -------------------------------------------------------------------------------

    def _build_grid(self) -> None:
        n = len(self.polygons)
        if n == 0:
            self._cell_m: float = 1.0
            self._box = (0.0, 0.0, 1.0, 1.0)
            self._nx = self._ny = 1
            self._members: list[int] = []
            self._cell_starts: list[int] = [0, 0]
            return
        bounds = shapely.bounds(np.asarray(self.polygons, dtype=object))
        xmin, ymin = bounds[:, 0].min(), bounds[:, 1].min()
        xmax, ymax = bounds[:, 2].max(), bounds[:, 3].max()
        width_m = max(xmax - xmin, 1e-9)
        height_m = max(ymax - ymin, 1e-9)
        # About one obstacle per cell: queries then test few obstacles, and a long segment
        # visits O(sqrt(n)) cells.
        cell_m = math.sqrt(width_m * height_m / n)
        cell_m = max(cell_m, width_m / 1024.0, height_m / 1024.0, 1e-6)
        self._cell_m = cell_m
        self._nx = max(1, math.ceil(width_m / cell_m))
        self._ny = max(1, math.ceil(height_m / cell_m))
        #: The grid's box (x0, y0, x1, y1) as plain floats, for the walk.
        self._box = (float(xmin), float(ymin), float(xmin + self._nx * cell_m),
                     float(ymin + self._ny * cell_m))
        ix0 = np.clip(((bounds[:, 0] - xmin) // cell_m).astype(np.int64), 0, self._nx - 1)
        iy0 = np.clip(((bounds[:, 1] - ymin) // cell_m).astype(np.int64), 0, self._ny - 1)
        ix1 = np.clip(((bounds[:, 2] - xmin) // cell_m).astype(np.int64), 0, self._nx - 1)
        iy1 = np.clip(((bounds[:, 3] - ymin) // cell_m).astype(np.int64), 0, self._ny - 1)
        # Every (cell, obstacle) pair at once; a stable sort by cell keeps each cell's
        # obstacles in index order, the order the scan tests them in.
        wide = ix1 - ix0 + 1
        per_obstacle = wide * (iy1 - iy0 + 1)
        owner = np.repeat(np.arange(n, dtype=np.int64), per_obstacle)
        local = np.arange(int(per_obstacle.sum()), dtype=np.int64) - np.repeat(
            np.cumsum(per_obstacle) - per_obstacle, per_obstacle)
        cell_of = (iy0[owner] + local // wide[owner]) * self._nx + ix0[owner] + local % wide[owner]
        order = np.argsort(cell_of, kind="stable")
        members = owner[order].tolist()
        edges = np.searchsorted(cell_of[order], np.arange(self._nx * self._ny + 1)).tolist()
        # Cell c holds members[cell_starts[c]:cell_starts[c + 1]]: sliced as a walk visits it,
        # not 10,000 lists made up front for the few hundred cells a query visits.
        self._members = members
        self._cell_starts = edges

    def candidates(self, p: Sequence[float], q: Sequence[float]) -> IntArray:
        """Indices of the obstacles registered in the grid cells that segment P→Q crosses."""
        found: set[int] = set()
        members, starts = self._members, self._cell_starts
        for cell, _t in self._cells_on_segment(p, q):
            found.update(members[starts[cell]:starts[cell + 1]])
        return np.fromiter(found, dtype=np.int64, count=len(found))

    def _cells_on_segment(self, p: Sequence[float],
                          q: Sequence[float]) -> Iterator[tuple[int, float]]:
        """Grid cells whose interior segment P→Q passes through, from P (Amanatides–Woo).

        Each comes with the fraction ``t`` of the way from P to Q at which the segment enters it.
        """
        if not self.polygons:
            return
        cell = self._cell_m
        x0, y0, x1, y1 = self._box
        nx, ny = self._nx, self._ny
        px, py = float(p[0]), float(p[1])
        dx, dy = float(q[0]) - px, float(q[1]) - py
        # Clip the segment to the grid's box (Liang–Barsky).
        span = _clip_axis(px, dx, x0, x1, 0.0, 1.0)
        if span is None:
            return
        span = _clip_axis(py, dy, y0, y1, *span)
        if span is None:
            return
        t_lo, t_hi = span
        # Walk from the clipped start, one cell boundary at a time.
        ix = min(max(int((px + t_lo * dx - x0) / cell), 0), nx - 1)
        iy = min(max(int((py + t_lo * dy - y0) / cell), 0), ny - 1)
        ix_end = min(max(int((px + t_hi * dx - x0) / cell), 0), nx - 1)
        iy_end = min(max(int((py + t_hi * dy - y0) / cell), 0), ny - 1)
        inf = math.inf
        if dx > 0.0:
            step_x, t_max_x, t_delta_x = 1, (x0 + (ix + 1) * cell - px) / dx, cell / dx
        elif dx < 0.0:
            step_x, t_max_x, t_delta_x = -1, (x0 + ix * cell - px) / dx, -cell / dx
        else:
            step_x, t_max_x, t_delta_x = 0, inf, inf
        if dy > 0.0:
            step_y, t_max_y, t_delta_y = 1, (y0 + (iy + 1) * cell - py) / dy, cell / dy
        elif dy < 0.0:
            step_y, t_max_y, t_delta_y = -1, (y0 + iy * cell - py) / dy, -cell / dy
        else:
            step_y, t_max_y, t_delta_y = 0, inf, inf
        yield iy * nx + ix, t_lo
        # Bounded: a segment crosses at most nx + ny cell boundaries.
        for _ in range(nx + ny + 2):
            if ix == ix_end and iy == iy_end:
                break
            if t_max_x < t_max_y:
                if t_max_x > t_hi:
                    break
                t_entry = t_max_x
                ix += step_x
                if not 0 <= ix < nx:
                    break
                t_max_x += t_delta_x
            else:
                if t_max_y > t_hi:
                    break
                t_entry = t_max_y
                iy += step_y
                if not 0 <= iy < ny:
                    break
                t_max_y += t_delta_y
            yield iy * nx + ix, t_entry

    # -- exact tests --------------------------------------------------------------------------

    def crossings(self, p: Sequence[float], q: Sequence[float]) -> list[Crossing]:
        """Obstacles whose interior segment P→Q passes through, ordered by entry along P→Q.

        Each item is ``(index, t_enter, t_exit)`` with ``t`` the fraction of the way from P
        to Q.
        """
        found = self._scan(p, q, first_only=False)
        found.sort(key=lambda c: (c[1], c[0]))
        return found

    def crossings_from_end(self, p: Sequence[float], q: Sequence[float], *,
                           all_up_to: int = 0) -> list[Crossing]:
        """Enough crossings of P→Q to know the one that exits last (the obstacle in the way
        nearest Q), in the order found walking from Q: all of them when there are at most
        ``all_up_to``, else more than ``all_up_to`` of them, that one among them.

        The walk stops once it has more than ``all_up_to`` and no cell left can hold a later
        exit: a segment runs through an obstacle's interior just before its exit, so the
        obstacle is registered in a cell the segment enters before that exit. Pick that one
        with :func:`last_exit`.
        """
        return self._scan(p, q, first_only=False, from_end=True, all_up_to=all_up_to)

    def blocked(self, p: Sequence[float], q: Sequence[float]) -> bool:
        """True when segment P→Q passes through the interior of any obstacle.

        Walks the cells from P and stops at the first blocking obstacle, so a leg blocked near
        its start costs little.
        """
        return bool(self._scan(p, q, first_only=True))

    def first_blocking(self, p: Sequence[float], q: Sequence[float]) -> int | None:
        """The index of an obstacle whose interior P→Q passes through (the first the walk
        from P finds), or ``None`` when the segment is free: :meth:`blocked` that says by
        what."""
        found = self._scan(p, q, first_only=True)
        return found[0][0] if found else None

    def convex_half_planes(self, i: int) -> FloatArray | None:
        """The open half-planes ``n·x < c`` of obstacle ``i`` as rows ``(nx, ny, c)``, the
        ones its test reads, when it is tested as a convex polygon; ``None`` when it is not
        (its test goes to GEOS). For tests of many segments against one obstacle at once."""
        if not self._convex[i]:
            return None
        return self._plane_rows[self._plane_offsets[i]:self._plane_offsets[i + 1]]

    def inner_discs(self) -> tuple[FloatArray, FloatArray]:
        """For each obstacle tested as convex, the disc around the mean of its vertices as
        large as its nearest edge allows, which lies inside it: centres (n, 2) and radii
        (n,); the radius is ``-inf`` for the other obstacles (not convex, or with holes)."""
        rows, offsets, centres = self._plane_rows, self._plane_offsets, self._centres
        if not len(centres):
            return centres, np.zeros(0)
        owner = np.repeat(np.arange(len(centres)), np.diff(offsets))
        # Distance from the centre to each edge's line, positive inside (n·x < c).
        normal = np.hypot(rows[:, 0], rows[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            inward = (rows[:, 2] - rows[:, 0] * centres[owner, 0]
                      - rows[:, 1] * centres[owner, 1]) / normal
        inward[~(normal > 0.0)] = np.inf
        radii = np.minimum.reduceat(inward, offsets[:-1])
        radii[~self._convex_mask] = -np.inf
        return centres, radii

    def passes_through(self, i: int, p: Sequence[float], q: Sequence[float]) -> bool:
        """Whether P→Q passes through the interior of obstacle ``i``, by the same test (and
        the same arithmetic) as :meth:`blocked` applies to each obstacle it meets."""
        px, py = float(p[0]), float(p[1])
        dx, dy = float(q[0]) - px, float(q[1]) - py
        if not self._convex[i]:
            return self._general_crossing(i, p, q) is not None
        planes = self._planes[i] or self._planes_of(i)
        return _clip_convex(planes, px, py, dx, dy, math.sqrt(dx * dx + dy * dy)) is not None

    def _scan(self, p: Sequence[float], q: Sequence[float], *, first_only: bool,
              from_end: bool = False, all_up_to: int = 0) -> list[Crossing]:
        """The crossings of P→Q with the obstacles registered in the cells it visits, walking
        from P, in the order found; with ``first_only``, just the first. With ``from_end`` the
        walk starts at Q, and once more than ``all_up_to`` are found it stops at the first
        cell it enters (towards P) before the latest exit found, with a margin for rounding:
        that cell and the ones after it cannot hold a later exit (see
        :meth:`crossings_from_end`).

        One loop with the candidate test written out in it: a long segment over 1000 obstacles
        meets about 75 candidates, most rejected by their bounding circle, and a method call
        per candidate cost 7–19% of the time of these tests.
        """
        px, py = float(p[0]), float(p[1])
        dx, dy = float(q[0]) - px, float(q[1]) - py
        length_sq = dx * dx + dy * dy
        length = math.sqrt(length_sq)
        circles, planes, convex = self._circles, self._planes, self._convex
        members, starts = self._members, self._cell_starts
        tested: set[int] = set()
        found: list[Crossing] = []
        # from_end: stop once the walk back from Q enters a cell at 1 - t > 1 - latest exit.
        stop_after = math.inf
        latest_exit = -math.inf
        walk = self._cells_on_segment(q, p) if from_end else self._cells_on_segment(p, q)
        for cell, t_entry in walk:
            if t_entry > stop_after:
                break
            for i in members[starts[cell]:starts[cell + 1]]:
                if i in tested:
                    continue
                tested.add(i)
                if not convex[i]:
                    hit = self._general_crossing(i, p, q)
                else:
                    # Bounding-circle rejection: distance from the centre to the segment.
                    cx, cy, r = circles[i]
                    if length_sq > 0.0:
                        t = ((cx - px) * dx + (cy - py) * dy) / length_sq
                        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                    else:
                        t = 0.0
                    ex, ey = px + t * dx - cx, py + t * dy - cy
                    if ex * ex + ey * ey >= r * r:
                        continue
                    span = _clip_convex(planes[i] or self._planes_of(i), px, py, dx, dy,
                                        length)
                    hit = None if span is None else (i, span[0], span[1])
                if hit is None:
                    continue
                found.append(hit)
                if first_only:
                    return found
                if from_end:
                    latest_exit = max(latest_exit, hit[2])
                    if len(found) > all_up_to:
                        stop_after = 1.0 - latest_exit + _WALK_MARGIN
        return found

    def _general_crossing(self, i: int, p: Sequence[float], q: Sequence[float]) -> Crossing | None:
        poly = self.polygons[i]
        shapely.prepare(poly)  # once per polygon (a no-op after), and only for those tested
        if tuple(p) == tuple(q):
            return (i, 0.0, 0.0) if poly.contains_properly(Point(p)) else None
        line = LineString([p, q])
        if not shapely.relate_pattern(poly, line, "T********"):
            return None
        inside = poly.intersection(line)
        if inside.length <= INTERIOR_TOLERANCE_M:
            return None
        length_m = line.length
        parts = getattr(inside, "geoms", [inside])
        t_values = [line.project(Point(c)) / length_m for g in parts for c in g.coords]
        return (i, min(t_values), max(t_values))
