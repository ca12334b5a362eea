"""The nodes in sectors around points, read without looking at the others.

The exact planner expands a corner u only along edges tangent at u: their directions lie in
two opposite arcs set by u's ring neighbours (:func:`tangent_arcs`), about a sixth of the
circle at a corner of a 12-gon. On a large map those arcs, cut to the search's ellipse, hold a
small share of the corners, and reading only them, instead of testing every corner, keeps the
cost of an expansion from growing with the map.

:class:`SectorIndex` sorts the nodes into strips twice: strips across x (sorted by y within
each) and strips across y (sorted by x). A sector is read as one slice of one sorting per strip
it crosses, in the sorting whose strips it crosses most squarely. What it returns is a
superset: every node in the sector and some near it. The caller still tests every node it
gets; the sector only spares it the nodes that would fail. Every bound is widened by far more
than its rounding (``tolerance_m``), so no node of the sector is ever left out.

Everything here works on many sectors at once, of many points, in array operations: numpy's
cost per call, not its arithmetic, is what a read of a few hundred nodes costs, so the reads
of a few hundred corners are made together (:mod:`.sightlines`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = ["Reads", "SectorIndex", "runs", "tangent", "tangent_arcs"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: Sectors wider than this are read as several. A sector is read in the sorting whose strips
#: its middle crosses within 45° of square, so both its rays cross them within 67.5°: their
#: slopes stay below 2.5 and its cut by a strip is the segment between them.
_MAX_SECTOR_RAD = math.pi / 4
#: Neighbours closer to parallel than this (the sine of their angle) leave the tangent set a
#: whole plane or a line, which no pair of arcs describes well: :func:`tangent_arcs` gives up.
_PARALLEL_SINE = 1e-6


def tangent(dx: FloatArray, dy: FloatArray, prev_dx: FloatArray | float,
            prev_dy: FloatArray | float, next_dx: FloatArray | float,
            next_dy: FloatArray | float) -> BoolArray:
    """Which lines through a corner, by offsets ``dx``, ``dy``, keep its ring neighbours (at
    offsets ``prev_*`` and ``next_*``) on one side: ``cross(d, P) * cross(d, N) >= 0``. The
    exact planner's tangent test, at either end of an edge; every caller computes it here,
    so that the same edge gets the same answer wherever it is tested."""
    return ((dx * prev_dy - dy * prev_dx) * (dx * next_dy - dy * next_dx)) >= 0.0


def tangent_arcs(prev_dx: FloatArray, prev_dy: FloatArray, next_dx: FloatArray,
                 next_dy: FloatArray, margin_rad: FloatArray | float
                 ) -> tuple[FloatArray, FloatArray, BoolArray]:
    """For each corner, the directions d that pass :func:`tangent` for the offsets P (to
    the previous ring neighbour) and N (to the next): the lines through the
    corner that keep both neighbours on one side. They form two opposite closed arcs,
    returned as ``lo``, ``hi`` (shape (m, 2)) widened by ``margin_rad`` at each end, and
    ``valid``: ``False`` where P and N are (nearly) parallel (the arcs are then meaningless)."""
    p_len, n_len = np.hypot(prev_dx, prev_dy), np.hypot(next_dx, next_dy)
    valid = np.abs(prev_dx * next_dy - prev_dy * next_dx) > _PARALLEL_SINE * p_len * n_len
    a, b = np.arctan2(prev_dy, prev_dx), np.arctan2(next_dy, next_dx)
    # The product changes sign where d runs along P or N: four directions, two opposite pairs.
    zeros = np.remainder(np.stack([a, a + math.pi, b, b + math.pi], axis=1), math.tau)
    zeros.sort(axis=1)
    z0, z1, z2, z3 = zeros.T
    mid = 0.5 * (z0 + z1)
    dx, dy = np.cos(mid), np.sin(mid)
    first = (dx * prev_dy - dy * prev_dx) * (dx * next_dy - dy * next_dx) > 0.0
    lo = np.where(first[:, None], np.stack([z0, z2], axis=1), np.stack([z1, z3], axis=1))
    hi = np.where(first[:, None], np.stack([z1, z3], axis=1), np.stack([z2, z0 + math.tau], axis=1))
    margin = np.asarray(margin_rad, dtype=np.float64)
    if margin.ndim:
        margin = margin[:, None]
    return lo - margin, hi + margin, valid


class Reads(NamedTuple):
    """Arcs of directions to read, one entry per arc: from the point ``owner`` (a row of the
    points read from), ``lo`` to ``hi`` (radians, counter-clockwise) out to ``radius_m``,
    and all around out to ``near_m``."""

    owner: IntArray
    lo: FloatArray
    hi: FloatArray
    radius_m: FloatArray
    near_m: FloatArray


class _Strips:
    """Nodes sorted by strip of one coordinate (``across``), then by the other (``along``),
    under one float key per node: ``strip * span + (along - along0)``, whose offsets stay
    below ``span``, so each strip's nodes are one run of the sorted keys."""

    def __init__(self, across: FloatArray, along: FloatArray, strip_m: float) -> None:
        self.lo = float(across.min())
        self.strip_m = strip_m
        strip = np.floor((across - self.lo) / strip_m)
        self.count = int(strip.max()) + 1
        self.along0 = float(along.min())
        self.span = (float(along.max()) - self.along0) * (1.0 + 1e-9) + 1.0
        key = strip * self.span + (along - self.along0)
        self.order: IntArray = np.argsort(key, kind="stable")
        self.keys: FloatArray = key[self.order]

    def keep(self, kept: BoolArray) -> None:
        """Drop the nodes not ``kept`` (a mask by node); the rest stay sorted."""
        at = kept[self.order]
        self.order, self.keys = self.order[at], self.keys[at]

    def slices(self, wedges: _Wedges, tolerance_m: float
               ) -> tuple[IntArray, IntArray, IntArray]:
        """For each strip a wedge meets inside its box: the wedge, and the slice
        ``start:stop`` of the sorted nodes whose along coordinate lies within the wedge's
        extent over the strip (cut to its band), all widened by ``tolerance_m``.

        A strip's extent along is spanned by the wedge's two rays at the strip's two sides:
        a cut of a cone by a line across is the segment between its rays, when both rays
        point forward across. Plain ufuncs with ``out=`` throughout: numpy's wrappers cost
        more than the work."""
        w = wedges
        strip_m = self.strip_m
        firsts = np.minimum(w.apex_across, w.end_across)
        np.maximum(firsts, w.box_lo, out=firsts)
        firsts -= tolerance_m
        lasts = np.maximum(w.apex_across, w.end_across)
        np.minimum(lasts, w.box_hi, out=lasts)
        lasts += tolerance_m
        j0 = np.floor((firsts - self.lo) / strip_m)
        np.maximum(j0, 0.0, out=j0)
        j1 = np.floor((lasts - self.lo) / strip_m)
        np.minimum(j1, float(self.count - 1), out=j1)
        first_strips = j0.astype(np.int64)
        counts = j1.astype(np.int64) - first_strips + 1
        np.maximum(counts, 0, out=counts)
        wedge = np.repeat(np.arange(len(counts)), counts)
        j = runs(first_strips, first_strips + counts).astype(np.float64)
        edge = j * strip_m
        edge += self.lo
        apex_across = w.apex_across[wedge]
        # Each strip's sides, measured from the apex.
        left = np.subtract(edge, tolerance_m)
        np.maximum(left, firsts[wedge], out=left)
        left -= apex_across
        right = np.add(edge, strip_m + tolerance_m)
        np.minimum(right, lasts[wedge], out=right)
        right -= apex_across
        # Along each ray at each side: the extent is spanned by the four.
        slope_a, slope_b = w.slope_a[wedge], w.slope_b[wedge]
        a_left, a_right = left * slope_a, right * slope_a
        b_left, b_right = left * slope_b, right * slope_b
        low = np.minimum(a_left, a_right)
        np.minimum(low, np.minimum(b_left, b_right), out=low)
        apex_along = w.apex_along[wedge]
        low += apex_along
        high = np.maximum(a_left, a_right)
        np.maximum(high, np.maximum(b_left, b_right), out=high)
        high += apex_along
        np.maximum(low, w.along_lo[wedge], out=low)
        np.minimum(high, w.along_hi[wedge], out=high)
        # The band's edges are lines too: over a strip, its lower edge is lowest and its
        # upper edge highest at one of the strip's sides.
        shift = apex_across - w.band_at[wedge]
        band_slope = w.band_slope[wedge]
        left += shift
        left *= band_slope
        right += shift
        right *= band_slope
        np.maximum(low, np.minimum(left, right) + w.band_low[wedge], out=low)
        np.minimum(high, np.maximum(left, right) + w.band_high[wedge], out=high)
        # The same expression as the nodes' keys: rounding is monotone, so a node within the
        # bounds has its key within the keys of the bounds.
        span = self.span
        base = j * span
        low -= self.along0 + tolerance_m
        np.maximum(low, 0.0, out=low)
        np.minimum(low, span, out=low)
        high -= self.along0 - tolerance_m
        np.maximum(high, 0.0, out=high)
        np.minimum(high, span, out=high)
        low += base
        high += base
        start = self.keys.searchsorted(low, side="left")
        stop = self.keys.searchsorted(high, side="right")
        return wedge, start, stop


class _Wedges(NamedTuple):
    """Sectors to read, in the frame of one sorting (across, along), as columns: each one's
    apex, the slopes (along per across) of its two rays, which both point forward across,
    where across its far end lies, and the box (``box_lo`` to ``box_hi`` across,
    ``along_lo`` to ``along_hi`` along) and band (lines through ``band_at`` across, from
    ``band_low`` to ``band_high`` along, of slope ``band_slope``) to cut it to."""

    apex_across: FloatArray
    apex_along: FloatArray
    slope_a: FloatArray
    slope_b: FloatArray
    end_across: FloatArray
    box_lo: FloatArray
    box_hi: FloatArray
    along_lo: FloatArray
    along_hi: FloatArray
    band_at: FloatArray
    band_low: FloatArray
    band_high: FloatArray
    band_slope: FloatArray

    def subset(self, at: IntArray) -> _Wedges:
        return _Wedges(*(column[at] for column in self))


def runs(start: IntArray, stop: IntArray) -> IntArray:
    """The positions ``start[i] .. stop[i] - 1`` of every run, concatenated (a run whose stop
    is not past its start is empty)."""
    lengths = stop - start
    np.maximum(lengths, 0, out=lengths)
    ends = lengths.cumsum()
    total = int(ends[-1]) if len(ends) else 0
    if not total:
        return np.empty(0, dtype=np.int64)
    ends -= lengths
    ends -= start
    at = np.arange(total, dtype=np.int64)
    at -= ends.repeat(lengths)
    return at


class SectorIndex:
    """The nodes at ``x_m``, ``y_m`` (row ``i`` is node ``i``), sorted for sector reads in
    strips ``strip_m`` wide."""

    def __init__(self, x_m: FloatArray, y_m: FloatArray, strip_m: float) -> None:
        self._across_x = _Strips(x_m, y_m, strip_m)
        self._across_y = _Strips(y_m, x_m, strip_m)
        scale = float(max(np.abs(x_m).max(), np.abs(y_m).max())) if len(x_m) else 0.0
        #: Far above the rounding of any coordinate, far below any distance that matters.
        self.tolerance_m = 1e-3 + 1e-9 * scale

    def keep(self, kept: BoolArray) -> None:
        """From now on read only the nodes ``kept`` (a mask by node)."""
        self._across_x.keep(kept)
        self._across_y.keep(kept)

    def rows_in(self, x: FloatArray, y: FloatArray, reach_m: FloatArray,
                focus: tuple[float, float], reads: Reads) -> tuple[IntArray, IntArray]:
        """For points u = (``x[i]``, ``y[i]``), the nodes v in a direction from u of one of
        the ``reads``' arcs (those whose owner is i), within its radius of u and inside the
        ellipse ``|uv| + |v focus| <= reach_m[i]``, and those within a read's ``near_m`` of u
        (whatever their direction); and some near them. As pairs ``(owner, node)``, sorted by
        owner, with repeats.

        Each arc is read as sectors at most π/4 wide, each from an apex moved back from u far
        enough that its rays pass ``near_m`` from u, as far as the ellipse reaches in its
        directions (or the read's radius), and cut to the ellipse's bounding box and to the
        band around its major axis."""
        empty = np.empty(0, dtype=np.int64)
        if not len(reads.owner):
            return empty, empty
        # The pieces: each read cut into sectors at most π/4 wide.
        width = reads.hi - reads.lo
        pieces = np.ceil(width / _MAX_SECTOR_RAD).astype(np.int64)
        np.maximum(pieces, 1, out=pieces)
        read = np.repeat(np.arange(len(pieces)), pieces)
        k = runs(np.zeros(len(pieces), dtype=np.int64), pieces).astype(np.float64)
        half = (0.5 * width / pieces)[read]
        mid = reads.lo[read] + (2.0 * k + 1.0) * half
        near_m = reads.near_m[read]
        with np.errstate(divide="ignore", invalid="ignore"):
            back_m = np.where(near_m > 0.0, near_m / np.sin(half), 0.0)
        owner = reads.owner[read]
        ux, uy = x[owner], y[owner]
        # The ellipse of each piece's point: centre, half axes, direction of the major one.
        fx, fy = focus
        focal = np.hypot(fx - ux, fy - uy)
        reach = np.maximum(reach_m[owner], focal)
        cx, cy = 0.5 * (ux + fx), 0.5 * (uy + fy)
        chord = reach * reach - focal * focal
        major = 0.5 * reach
        minor = 0.5 * np.sqrt(chord)
        phi = np.where(focal > 0.0, np.arctan2(fy - uy, fx - ux), 0.0)
        cos_phi, sin_phi = np.cos(phi), np.sin(phi)
        half_x = np.hypot(major * cos_phi, minor * sin_phi)
        half_y = np.hypot(major * sin_phi, minor * cos_phi)
        # From u, the ellipse reaches (R² - c²) / (2 (R - c cos(θ - φ))) in direction θ: at
        # its farthest in the piece's direction nearest the focus.
        off = np.abs(np.remainder(mid - phi + math.pi, math.tau) - math.pi)
        nearest = np.where(off <= half, 1.0, np.cos(off - half))
        with np.errstate(divide="ignore", invalid="ignore"):
            far_m = np.where(chord > 0.0, chord / (2.0 * (reach - focal * nearest)), 0.0)
        np.minimum(far_m, reads.radius_m[read], out=far_m)
        far_m *= 1.0 + 1e-9
        far_m += self.tolerance_m
        far_m += back_m
        cos_mid, sin_mid = np.cos(mid), np.sin(mid)
        apex_x, apex_y = ux - back_m * cos_mid, uy - back_m * sin_mid
        tan_a, tan_b = np.tan(mid - half), np.tan(mid + half)
        x_lo, x_hi, y_lo, y_hi = cx - half_x, cx + half_x, cy - half_y, cy + half_y
        band_x = _band(cx, cy, cos_phi, sin_phi, minor)
        band_y = _band(cy, cx, sin_phi, cos_phi, minor)
        with np.errstate(divide="ignore"):
            across_x = _Wedges(apex_x, apex_y, tan_a, tan_b,
                               apex_x + np.copysign(far_m, cos_mid),
                               x_lo, x_hi, y_lo, y_hi, *band_x)
            across_y = _Wedges(apex_y, apex_x, 1.0 / tan_a, 1.0 / tan_b,
                               apex_y + np.copysign(far_m, sin_mid),
                               y_lo, y_hi, x_lo, x_hi, *band_y)
        squarely_x = np.abs(cos_mid) >= np.abs(sin_mid)
        in_x, in_y = np.flatnonzero(squarely_x), np.flatnonzero(~squarely_x)
        wedge_x, start_x, stop_x = self._across_x.slices(across_x.subset(in_x), self.tolerance_m)
        wedge_y, start_y, stop_y = self._across_y.slices(across_y.subset(in_y), self.tolerance_m)
        # Both sortings' slices, by owner, as positions in their orders laid end to end.
        size_x = len(self._across_x.order)
        strip_owner = np.concatenate([owner[in_x][wedge_x], owner[in_y][wedge_y]])
        start = np.concatenate([start_x, start_y + size_x])
        stop = np.concatenate([stop_x, stop_y + size_x])
        by_owner = np.argsort(strip_owner, kind="stable")
        start, stop, strip_owner = start[by_owner], stop[by_owner], strip_owner[by_owner]
        lengths = stop - start
        np.maximum(lengths, 0, out=lengths)
        nodes = np.concatenate([self._across_x.order, self._across_y.order])[runs(start, stop)]
        return strip_owner.repeat(lengths), nodes


#: The band around an ellipse's major axis is used only where that axis crosses the strips
#: at more than this cosine (elsewhere the band's edges are too steep to cut much).
_BAND_MIN_COS = 0.3


def _band(centre_across: FloatArray, centre_along: FloatArray, cos_across: FloatArray,
          cos_along: FloatArray, half_width_m: FloatArray
          ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The band within ``half_width_m`` of the line through the centre in direction
    (``cos_across``, ``cos_along``), in a sorting's frame, as columns (at_across, low, high,
    slope); where it is steep, a band that cuts nothing."""
    steep = np.abs(cos_across) < _BAND_MIN_COS
    with np.errstate(divide="ignore", invalid="ignore"):
        half = half_width_m / np.abs(cos_across)
        slope = cos_along / cos_across
    low = np.where(steep, -np.inf, centre_along - half)
    high = np.where(steep, np.inf, centre_along + half)
    return centre_across, low, high, np.where(steep, 0.0, slope)
