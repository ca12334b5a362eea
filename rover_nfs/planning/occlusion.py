"""The directions from a point in which obstacles right next to it hide everything beyond.

The exact planner expands a corner u along the edges tangent at u (:mod:`.sectors`). On a
dense map nearly all of them end behind the obstacles next to u: in an orchard a corner sees
two nodes on average, out of a hundred or more in its tangent arcs. :class:`Occluders` tells
which directions those obstacles close: for u and a radius ρ, the arcs of directions in which
every point farther than ρ from u is certainly hidden. The planner then reads the nodes of its
tangent arcs only out to ρ, and beyond ρ only in the directions left open.

*Certainly* hidden: inside each convex part of an obstacle (the scene's visibility index tests
legs against the same parts) lies a disc, shrunk by :data:`SHRINK_M` from the largest around
the part's centre. A segment from u in a direction of the arc the disc spans meets it at some
point q; the disc of radius SHRINK_M around q lies in the part, so a segment that goes on past
the disc's far side by SHRINK_M (each disc's shadow starts there, :attr:`Shadows.beyond_m`)
runs through the part's interior for at least 2·SHRINK_M, a million times the index's
tolerance. No rounding of angles can undo that, and the edges dropped are ones the search's
own test would find blocked: the route and the nodes expanded stay the same. The same shadows
also drop the nodes read within ρ that lie behind a disc (:meth:`Shadows.hide`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rover_nfs.planning.sectors import Arc

__all__ = ["NO_SHADOWS", "SHRINK_M", "Occluders", "Shadows", "open_arcs"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: How much each disc is shrunk from the largest its part holds (metres).
SHRINK_M = 1e-3
#: The cells around a query's cell whose discs it reads (a 5 × 5 block).
_BLOCK_REACH = 2


class Occluders:
    """The discs ``centres``, ``radii`` (as
    :meth:`~rover_nfs.geometry.SegmentIndex.inner_discs` gives them, each inside an obstacle
    part), each shrunk by :data:`SHRINK_M` (those left without an area are dropped). They sit
    in a grid of ``cell_m`` cells by centre, and :meth:`shadows` reads those of the cells
    within :data:`_BLOCK_REACH` of the point's cell, so its radius must not exceed
    ``_BLOCK_REACH * cell_m`` (discs farther off would be missed: fewer shadows, never a
    wrong one).

    A disc stands for its part because its shadow is one arc worked out from the distance to
    its centre alone, the cheapest test an expansion can make; inside a 12-gon it gives up
    3% of the radius."""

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
            self._starts: list[int] = np.searchsorted(
                block[order], np.arange(self.nx * self.ny + 1)).tolist()
            self.x_m: FloatArray = centre[disc, 0].copy()
            self.y_m: FloatArray = centre[disc, 1].copy()
            self.radius_m: FloatArray = radius[disc]
        else:
            self.x0 = self.y0 = 0.0
            self.nx = self.ny = 0
            self.x_m = self.y_m = self.radius_m = np.zeros(0)
            self._starts = [0]

    def __len__(self) -> int:
        return self.count

    def shadows(self, x: float, y: float, radius_m: float) -> Shadows:
        """The shadows seen from (``x``, ``y``) of the discs lying within ``radius_m`` of it.
        The point must lie outside every part (a corner of the scene does)."""
        if not self.nx:
            return NO_SHADOWS
        i = math.floor((x - self.x0) / self.cell_m)
        j = math.floor((y - self.y0) / self.cell_m)
        if not (0 <= i < self.nx and 0 <= j < self.ny):
            return NO_SHADOWS
        cell = j * self.nx + i
        at = slice(self._starts[cell], self._starts[cell + 1])
        dx, dy = self.x_m[at] - x, self.y_m[at] - y
        radius = self.radius_m[at]
        distance = np.hypot(dx, dy)
        # A segment in a disc's arc that goes on past its far side (and SHRINK_M more)
        # crosses the part for at least 2·SHRINK_M.
        beyond = distance + radius
        beyond += SHRINK_M
        near = np.flatnonzero(beyond <= radius_m)
        if not len(near):
            return NO_SHADOWS
        # The point lies outside every part, so outside its disc: the ratio is below 1.
        half = np.arcsin(radius[near] / distance[near])
        centre = np.arctan2(dy[near], dx[near])
        return Shadows(centre - half, 2.0 * half, beyond[near])


class Shadows:
    """Arcs of directions from a point, each with a distance beyond which everything in it
    is hidden: arc ``k`` runs from ``lo[k]`` for ``width[k]`` radians (under π), hiding
    what lies farther than ``beyond_m[k]``."""

    __slots__ = ("beyond_m", "lo", "width")

    def __init__(self, lo: FloatArray, width: FloatArray, beyond_m: FloatArray) -> None:
        self.lo, self.width, self.beyond_m = lo, width, beyond_m

    def __len__(self) -> int:
        return len(self.lo)

    def arcs(self) -> list[Arc]:
        """The arcs as ``(from, to)`` pairs."""
        return list(zip(self.lo.tolist(), (self.lo + self.width).tolist(), strict=True))

    def hide(self, dx: FloatArray, dy: FloatArray, distance_m: FloatArray
             ) -> npt.NDArray[np.bool_]:
        """Which of the points at offsets ``dx``, ``dy`` (at ``distance_m``) some arc hides.

        A direction lies in an arc under π wide when it is left of the arc's first end and
        right of its last: two cross products, no angles. (At an end, rounding may say
        either; a segment there still crosses the part for nearly 2·SHRINK_M.)"""
        lo, hi = self.lo[:, None], (self.lo + self.width)[:, None]
        hidden = np.cos(lo) * dy >= np.sin(lo) * dx
        hidden &= np.sin(hi) * dx >= np.cos(hi) * dy
        hidden &= distance_m > self.beyond_m[:, None]
        return np.logical_or.reduce(hidden, axis=0)


NO_SHADOWS = Shadows(np.zeros(0), np.zeros(0), np.zeros(0))


def open_arcs(arcs: list[Arc], shadows: list[Arc]) -> list[Arc]:
    """What is left of each of ``arcs`` (each under π wide) once ``shadows`` (each under π
    wide, angles in any turn) are taken out; closed shadows leave open arcs, returned as
    their closures."""
    left: list[Arc] = []
    for lo, hi in arcs:
        width = hi - lo
        cuts: list[tuple[float, float]] = []
        for s, e in shadows:
            # The shadow in the arc's frame (0 at lo), in the two turns it can touch.
            d = (s - lo) % math.tau
            for start in (d, d - math.tau):
                end = start + (e - s)
                if end >= 0.0 and start <= width:
                    cuts.append((start, end))
        cuts.sort()
        at = 0.0
        for start, end in cuts:
            if start > at:
                left.append((lo + at, lo + start))
            at = max(at, end)
            if at >= width:
                break
        if at < width:
            left.append((lo + at, hi))
    return left
