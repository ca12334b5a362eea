"""The directions from a point in which obstacles right next to it hide everything beyond.

The exact planner expands a corner u along the edges tangent at u (:mod:`.sectors`). On a
dense map nearly all of them end behind the obstacles next to u: in an orchard a corner sees
two nodes on average, out of a hundred or more in its tangent arcs. :class:`Occluders` tells
which directions those obstacles close: for points u and a radius ρ, the arcs of directions
in which every point farther than ρ from u is certainly hidden. The planner then reads the
nodes of u's tangent arcs only out to ρ, and beyond ρ only in the directions left open
(:func:`open_arcs`) (:mod:`.sightlines`, for many corners at once).

*Certainly* hidden: inside each convex part of an obstacle (the scene's visibility index tests
legs against the same parts) lies a disc, shrunk by :data:`SHRINK_M` from the largest around
the part's centre. A segment from u in a direction of the arc the disc spans meets it at some
point q; the disc of radius SHRINK_M around q lies in the part, so a segment that goes on past
the disc's far side by SHRINK_M (each disc's shadow starts there, :attr:`Shadows.beyond_m`)
runs through the part's interior for at least 2·SHRINK_M, a million times the index's
tolerance. No rounding of angles can undo that, and the edges dropped are ones the search's
own test would find blocked: the route and the nodes expanded stay the same. The same shadows
also drop the nodes read that lie behind a disc (:meth:`Shadows.hide`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rover_nfs.planning.sectors import runs

__all__ = ["SHRINK_M", "Occluders", "Shadows", "open_arcs"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: How much each disc is shrunk from the largest its part holds (metres).
SHRINK_M = 1e-3
#: The cells around a query's cell whose discs it reads (a 5 × 5 block).
_BLOCK_REACH = 2
#: Each shadow is narrowed by this much at both ends (radians) before :func:`open_arcs`
#: takes it out of an arc, far more than the rounding of the arithmetic there: what is left
#: open is then never less than the exact difference.
_CUT_MARGIN_RAD = 1e-9


class Occluders:
    """The discs ``centres``, ``radii`` (as
    :meth:`~rover_nfs.geometry.SegmentIndex.inner_discs` gives them, each inside an obstacle
    part), each shrunk by :data:`SHRINK_M` (those left without an area are dropped). They sit
    in a grid of ``cell_m`` cells by centre, and :meth:`shadows` reads those of the cells
    within :data:`_BLOCK_REACH` of the point's cell, so its radius must not exceed
    ``_BLOCK_REACH * cell_m`` (discs farther off would be missed: fewer shadows, never a
    wrong one).

    A disc stands for its part because its shadow is one arc worked out from the distance to
    its centre alone, the cheapest test there is; inside a 12-gon it gives up 3% of the
    radius."""

    def __init__(self, centres: FloatArray, radii: FloatArray, cell_m: float) -> None:
        self.cell_m = cell_m
        radius = radii - SHRINK_M
        keep = radius > 0.0
        centre, radius = centres[keep], radius[keep]
        self.count = len(radius)
        if self.count:
            # The grid reaches a block beyond the outermost centres: a point there can still
            # have discs within its radius.
            reach = _BLOCK_REACH
            self.x0 = float(centre[:, 0].min()) - reach * cell_m
            self.y0 = float(centre[:, 1].min()) - reach * cell_m
            ix = ((centre[:, 0] - self.x0) // cell_m).astype(np.int64)
            iy = ((centre[:, 1] - self.y0) // cell_m).astype(np.int64)
            self.nx, self.ny = int(ix.max()) + 1 + reach, int(iy.max()) + 1 + reach
            # Each cell's block: the discs of the cells within ``reach`` cells of it, stored
            # together (each disc in (2 reach + 1)² blocks), so that a query reads one slice.
            span = 2 * reach + 1
            shift = np.arange(-reach, reach + 1, dtype=np.int64)
            bx = (ix[:, None] + np.repeat(shift, span)[None, :]).ravel()
            by = (iy[:, None] + np.tile(shift, span)[None, :]).ravel()
            disc = np.repeat(np.arange(self.count, dtype=np.int64), span * span)
            inside = (bx >= 0) & (bx < self.nx) & (by >= 0) & (by < self.ny)
            block = (by * self.nx + bx)[inside]
            disc = disc[inside]
            order = np.argsort(block, kind="stable")
            disc = disc[order]
            self._starts: IntArray = np.searchsorted(block[order],
                                                     np.arange(self.nx * self.ny + 1))
            self.x_m: FloatArray = centre[disc, 0].copy()
            self.y_m: FloatArray = centre[disc, 1].copy()
            self.radius_m: FloatArray = radius[disc]
        else:
            self.x0 = self.y0 = 0.0
            self.nx = self.ny = 0
            self.x_m = self.y_m = self.radius_m = np.zeros(0)
            self._starts = np.zeros(1, dtype=np.int64)

    def __len__(self) -> int:
        return self.count

    def shadows(self, x: FloatArray, y: FloatArray, radius_m: float) -> Shadows:
        """The shadows seen from each point (``x[i]``, ``y[i]``) of the discs lying within
        ``radius_m`` of it, owned by ``i``. The points must lie outside every part (the
        corners of a scene do)."""
        i = np.floor((x - self.x0) / self.cell_m)
        j = np.floor((y - self.y0) / self.cell_m)
        inside = (i >= 0.0) & (i < self.nx) & (j >= 0.0) & (j < self.ny)
        cell = np.where(inside, j * self.nx + i, 0.0).astype(np.int64)
        first, last = self._starts[cell], self._starts[cell + 1]
        last[~inside] = first[~inside]
        at = runs(first, last)
        owner = np.repeat(np.arange(len(x)), last - first)
        dx, dy = self.x_m[at] - x[owner], self.y_m[at] - y[owner]
        radius = self.radius_m[at]
        distance = np.hypot(dx, dy)
        # A segment in a disc's arc that goes on past its far side (and SHRINK_M more)
        # crosses the part for at least 2·SHRINK_M.
        beyond = distance + radius
        beyond += SHRINK_M
        near = np.flatnonzero(beyond <= radius_m)
        # The point lies outside every part, so outside its disc: the ratio is below 1.
        half = np.arcsin(radius[near] / distance[near])
        centre = np.arctan2(dy[near], dx[near])
        return Shadows(owner[near], centre - half, 2.0 * half, beyond[near])


class Shadows:
    """Arcs of directions from points, each with a distance beyond which everything in it is
    hidden: arc ``k``, seen from point ``owner[k]`` (sorted), runs from ``lo[k]`` for
    ``width[k]`` radians (under π), hiding what lies farther than ``beyond_m[k]``."""

    __slots__ = ("_ends", "_nearest", "beyond_m", "lo", "owner", "width")

    def __init__(self, owner: IntArray, lo: FloatArray, width: FloatArray,
                 beyond_m: FloatArray) -> None:
        self.owner, self.lo, self.width, self.beyond_m = owner, lo, width, beyond_m
        self._ends: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None
        self._nearest: FloatArray = np.zeros(0)

    def __len__(self) -> int:
        return len(self.lo)

    def select(self, kept: BoolArray) -> Shadows:
        """The shadows ``kept`` (a mask)."""
        return Shadows(self.owner[kept], self.lo[kept], self.width[kept], self.beyond_m[kept])

    def of(self, owners: IntArray) -> tuple[IntArray, IntArray]:
        """Every pair of an entry of ``owners`` and a shadow its point casts: the entry's
        position and the shadow's."""
        first = self.owner.searchsorted(owners, side="left")
        last = self.owner.searchsorted(owners, side="right")
        return np.repeat(np.arange(len(owners)), last - first), runs(first, last)

    def hide(self, owner: IntArray, dx: FloatArray, dy: FloatArray, distance_m: FloatArray
             ) -> BoolArray:
        """Which of the points at offsets ``dx``, ``dy`` (at ``distance_m``) from point
        ``owner`` an arc of that point hides.

        A direction lies in an arc under π wide when it is left of the arc's first end and
        right of its last: two cross products, no angles. (At an end, rounding may say
        either; a segment there still crosses the part for nearly 2·SHRINK_M.)"""
        out = np.zeros(len(dx), dtype=bool)
        if not len(self.lo) or not len(dx):
            return out
        if self._ends is None:
            hi = self.lo + self.width
            self._ends = (np.cos(self.lo), np.sin(self.lo), np.cos(hi), np.sin(hi))
            # Each owner's nearest start of a shadow (inf for owners without one).
            first = np.flatnonzero(np.concatenate([[True], self.owner[1:] != self.owner[:-1]]))
            self._nearest = np.full(int(self.owner[-1]) + 2, np.inf)
            self._nearest[self.owner[first]] = np.minimum.reduceat(self.beyond_m, first)
        cos_lo, sin_lo, cos_hi, sin_hi = self._ends
        # Only points beyond their owner's nearest start of a shadow can be hidden.
        nearest = self._nearest[np.minimum(owner, len(self._nearest) - 1)]
        far = np.flatnonzero(distance_m > nearest)
        if not len(far):
            return out
        point, arc = self.of(owner[far])
        x, y = dx[far][point], dy[far][point]
        hidden = cos_lo[arc] * y >= sin_lo[arc] * x
        hidden &= sin_hi[arc] * x >= cos_hi[arc] * y
        hidden &= distance_m[far][point] > self.beyond_m[arc]
        out[far[point[hidden]]] = True
        return out


def open_arcs(owner: IntArray, lo: FloatArray, hi: FloatArray, shadows: Shadows
              ) -> tuple[IntArray, FloatArray, FloatArray, BoolArray]:
    """What is left of each arc ``lo[i]`` to ``hi[i]`` (under π wide) seen from point
    ``owner[i]`` once that point's ``shadows`` (under π wide, angles in any turn) are taken
    out: the arcs left, as ``(arc, lo, hi)``, closed (and a little wider than the exact
    difference, never narrower: ``_CUT_MARGIN_RAD``); and which shadows cut an arc.

    Every arc's cuts are sorted and swept at once: in each arc's own frame (0 at ``lo``) the
    cuts lie within (-2π, 3π), so lifted by 32 per arc the arcs' cuts follow one another,
    and one running maximum over all of them is each arc's running maximum."""
    width = hi - lo
    cut_of, shadow = shadows.of(owner)
    # Each shadow in its arc's frame, in the two turns it can touch.
    start = np.remainder(shadows.lo[shadow] - lo[cut_of], math.tau)
    start = np.concatenate([start, start - math.tau])
    end = start + np.tile(shadows.width[shadow], 2)
    cut_of = np.tile(cut_of, 2)
    start += _CUT_MARGIN_RAD
    end -= _CUT_MARGIN_RAD
    keep = np.flatnonzero((end >= 0.0) & (start <= width[cut_of]) & (end > start))
    start, end, cut_of = start[keep], end[keep], cut_of[keep]
    cutting = np.zeros(len(shadows), dtype=bool)
    cutting[np.tile(shadow, 2)[keep]] = True
    order = np.lexsort((start, cut_of))
    start, end, cut_of = start[order], end[order], cut_of[order]
    arcs = np.arange(len(lo))
    # Lifted: arc i's frame from 32 i + 16 on (its cuts start above -2π, end below 3π).
    base = 32.0 * arcs + 16.0
    lifted_start = start + base[cut_of]
    covered = np.maximum.accumulate(end + base[cut_of])
    # Open before each cut: from the furthest any earlier cut of its arc reached (or the
    # arc's start) to the cut's start.
    before = np.empty_like(covered)
    before[:1] = -np.inf
    before[1:] = covered[:-1]
    np.maximum(before, base[cut_of], out=before)
    gap = np.flatnonzero(lifted_start > before)
    gap_of = cut_of[gap]
    gap_lo = lo[gap_of] + (before[gap] - base[gap_of])
    gap_hi = lo[gap_of] + (lifted_start[gap] - base[gap_of])
    # Open after the last cut of each arc (the whole arc, for one without cuts).
    reached = np.zeros(len(lo))
    last = np.searchsorted(cut_of, arcs, side="right") - 1
    cut = last >= 0
    cut[cut] = cut_of[last[cut]] == arcs[cut]
    reached[cut] = covered[last[cut]] - base[cut]
    tail = np.flatnonzero(reached < width)
    return (np.concatenate([gap_of, tail]),
            np.concatenate([gap_lo, lo[tail] + reached[tail]]),
            np.concatenate([gap_hi, hi[tail]]), cutting)
