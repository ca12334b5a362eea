"""The nodes in a sector around a point, read without looking at the others.

The exact planner expands a corner u only along edges tangent at u: their directions lie in
two opposite arcs set by u's ring neighbours (:func:`tangent_arcs`), about a sixth of the
circle at a corner of a 12-gon. On a large map those arcs, cut to the search's ellipse, hold a
small share of the corners, and reading only them, instead of testing every corner, keeps the
cost of an expansion from growing with the map.

:class:`SectorIndex` sorts the nodes into strips twice: strips across x (sorted by y within
each) and strips across y (sorted by x). A sector is read as one slice of one sorting per strip
it crosses, in the sorting whose strips it crosses most squarely. What it returns is a
superset: every node in the sector and some near it, each once. The caller still tests every
node it gets; the sector only spares it the nodes that would fail. Every bound is widened by
far more than its rounding (``tolerance_m``), so no node of the sector is ever left out.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

__all__ = ["Arc", "Read", "SectorIndex", "runs", "tangent_arcs"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: A closed arc of directions ``(from, to)`` in radians, counter-clockwise, ``from < to``.
Arc = tuple[float, float]

#: Sectors wider than this are read as several. A sector is read in the sorting whose strips
#: its middle crosses within 45° of square, so both its rays cross them within 67.5°: their
#: slopes stay below 2.5 and its cut by a strip is the segment between them.
_MAX_SECTOR_RAD = math.pi / 4
#: Neighbours closer to parallel than this (the sine of their angle) leave the tangent set a
#: whole plane or a line, which no pair of arcs describes well: :func:`tangent_arcs` gives up.
_PARALLEL_SINE = 1e-6


def tangent_arcs(prev_dx: float, prev_dy: float, next_dx: float, next_dy: float,
                 margin_rad: float) -> list[Arc] | None:
    """The directions d with ``cross(d, P) * cross(d, N) >= 0`` for the offsets P (to the
    previous ring neighbour) and N (to the next): the lines through the corner that keep
    both neighbours on one side. They form two opposite closed arcs, returned widened by
    ``margin_rad`` at each end. ``None`` when P and N are (nearly) parallel."""
    p_len, n_len = math.hypot(prev_dx, prev_dy), math.hypot(next_dx, next_dy)
    if abs(prev_dx * next_dy - prev_dy * next_dx) <= _PARALLEL_SINE * p_len * n_len:
        return None
    a, b = math.atan2(prev_dy, prev_dx), math.atan2(next_dy, next_dx)
    # The product changes sign where d runs along P or N: four directions, two opposite pairs.
    zeros = sorted(angle % math.tau for angle in (a, a + math.pi, b, b + math.pi))
    mid = 0.5 * (zeros[0] + zeros[1])
    dx, dy = math.cos(mid), math.sin(mid)
    if (dx * prev_dy - dy * prev_dx) * (dx * next_dy - dy * next_dx) > 0.0:
        arcs = [(zeros[0], zeros[1]), (zeros[2], zeros[3])]
    else:
        arcs = [(zeros[1], zeros[2]), (zeros[3], zeros[0] + math.tau)]
    return [(lo - margin_rad, hi + margin_rad) for lo, hi in arcs]


class Read(NamedTuple):
    """An arc of directions ``lo`` to ``hi`` (radians, counter-clockwise) to read out to
    ``radius_m``, and all around out to ``near_m``."""

    lo: float
    hi: float
    radius_m: float = math.inf
    near_m: float = 0.0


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

    def keep(self, kept: npt.NDArray[np.bool_]) -> None:
        """Drop the nodes not ``kept`` (a mask by node); the rest stay sorted."""
        at = kept[self.order]
        self.order, self.keys = self.order[at], self.keys[at]


#: A sorting's frame for one read: the box (across_lo, across_hi, along_lo, along_hi) and the
#: band (at_across, low, high, slope) to cut each wedge to.
_Frame = tuple[tuple[float, float, float, float], tuple[float, float, float, float]]


def _read(sortings: tuple[_Strips, _Strips], wedges: tuple[list[_Wedge], list[_Wedge]],
          frames: tuple[_Frame, _Frame], tolerance_m: float) -> IntArray:
    """The nodes (with repeats) whose strip, in the wedge's sorting, meets one of the wedges
    inside its frame's box and whose along coordinate lies within that wedge's extent over
    the strip (cut to the frame's band), all widened by ``tolerance_m``.

    The wedges of both sortings are read together, all their strips in one array (plain
    ufuncs and array methods throughout: numpy's wrappers cost more than the work on a few
    dozen strips). A strip's extent along is spanned by the wedge's two rays at the strip's
    two sides: a cut of a cone by a line across is the segment between its rays, when both
    rays point forward across."""
    values: list[tuple[float, ...]] = []
    counts: list[int] = []
    starts: list[int] = []
    split = 0  # strips of the first sorting
    for side, (sorting, (box, band)) in enumerate(zip(sortings, frames, strict=True)):
        box_lo, box_hi, along_lo, along_hi = box
        lo, strip_m, last_strip = sorting.lo, sorting.strip_m, sorting.count - 1
        frame = (along_lo, along_hi, *band, lo, sorting.span, sorting.along0)
        for w in wedges[side]:
            first = max(min(w.apex_across, w.end_across), box_lo) - tolerance_m
            last = min(max(w.apex_across, w.end_across), box_hi) + tolerance_m
            j0 = max(0, math.floor((first - lo) / strip_m))
            j1 = min(last_strip, math.floor((last - lo) / strip_m))
            if j1 < j0:
                continue
            values.append((first, last, w.apex_across, w.slope_a, w.slope_b, w.apex_along,
                           *frame))
            counts.append(j1 - j0 + 1)
            starts.append(j0)
        if not side:
            split = sum(counts)
    if not counts:
        return np.empty(0, dtype=np.int64)
    per_strip = np.array(values).T.repeat(counts, axis=1)
    (firsts, lasts, apex_across, slope_a, slope_b, apex_along, along_lo, along_hi,
     band_at, band_low, band_high, band_slope, lo, span, along0) = per_strip
    first_strips = np.array(starts)
    j = runs(first_strips, first_strips + np.array(counts)).astype(np.float64)
    strip_m = sortings[0].strip_m
    edge = j * strip_m
    edge += lo
    # Each strip's sides, measured from the apex.
    left = np.subtract(edge, tolerance_m)
    np.maximum(left, firsts, out=left)
    left -= apex_across
    right = np.add(edge, strip_m + tolerance_m)
    np.minimum(right, lasts, out=right)
    right -= apex_across
    # Along each ray at each side: the extent is spanned by the four.
    a_left, a_right = left * slope_a, right * slope_a
    b_left, b_right = left * slope_b, right * slope_b
    low = np.minimum(a_left, a_right)
    np.minimum(low, np.minimum(b_left, b_right), out=low)
    low += apex_along
    high = np.maximum(a_left, a_right)
    np.maximum(high, np.maximum(b_left, b_right), out=high)
    high += apex_along
    np.maximum(low, along_lo, out=low)
    np.minimum(high, along_hi, out=high)
    # The band's edges are lines too: over a strip, its lower edge is lowest and its upper
    # edge highest at one of the strip's sides.
    shift = apex_across - band_at
    left += shift
    left *= band_slope
    right += shift
    right *= band_slope
    np.maximum(low, np.minimum(left, right) + band_low, out=low)
    np.minimum(high, np.maximum(left, right) + band_high, out=high)
    # The same expression as the nodes' keys: rounding is monotone, so a node within the
    # bounds has its key within the keys of the bounds.
    base = j * span
    low -= along0 + tolerance_m
    np.maximum(low, 0.0, out=low)
    np.minimum(low, span, out=low)
    high -= along0 - tolerance_m
    np.maximum(high, 0.0, out=high)
    np.minimum(high, span, out=high)
    low += base
    high += base
    found = []
    for sorting, at in ((sortings[0], slice(0, split)), (sortings[1], slice(split, None))):
        if at.start == at.stop or (at.start == len(j)):
            continue
        start = sorting.keys.searchsorted(low[at], side="left")
        stop = sorting.keys.searchsorted(high[at], side="right")
        found.append(sorting.order[runs(start, stop)])
    return np.concatenate(found) if len(found) > 1 else found[0]


class _Wedge:
    """A sector to read, in the frame of one sorting (across, along): its apex, the slopes
    (along per across) of its two rays, which both point forward across, and where across
    its far end lies."""

    __slots__ = ("apex_across", "apex_along", "end_across", "slope_a", "slope_b")

    def __init__(self, apex_across: float, apex_along: float, slope_a: float, slope_b: float,
                 end_across: float) -> None:
        self.apex_across, self.apex_along = apex_across, apex_along
        self.slope_a, self.slope_b = slope_a, slope_b
        self.end_across = end_across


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

    def keep(self, kept: npt.NDArray[np.bool_]) -> None:
        """From now on read only the nodes ``kept`` (a mask by node)."""
        self._across_x.keep(kept)
        self._across_y.keep(kept)

    def rows_in(self, x: float, y: float, reads: list[Read], focus: tuple[float, float],
                reach_m: float) -> IntArray:
        """The nodes (sorted, each once) v in a direction from u = (``x``, ``y``) of one of
        the ``reads``' arcs, within its radius of u and inside the ellipse
        ``|uv| + |v focus| <= reach_m``, and those within a read's ``near_m`` of u (whatever
        their direction); and some near them.

        Each arc is read as sectors at most π/4 wide, each from an apex moved back from u far
        enough that its rays pass ``near_m`` from u, as far as the ellipse reaches in its
        directions (or the read's radius), and cut to the ellipse's bounding box and to the
        band around its major axis."""
        fx, fy = focus
        focal_m = math.hypot(fx - x, fy - y)
        if reach_m < focal_m:
            reach_m = focal_m
        # The ellipse: centre, half axes, direction of the major one.
        cx, cy = 0.5 * (x + fx), 0.5 * (y + fy)
        major, minor = 0.5 * reach_m, 0.5 * math.sqrt(reach_m * reach_m - focal_m * focal_m)
        phi = math.atan2(fy - y, fx - x) if focal_m > 0.0 else 0.0
        cos_phi, sin_phi = math.cos(phi), math.sin(phi)
        half_x = math.hypot(major * cos_phi, minor * sin_phi)
        half_y = math.hypot(major * sin_phi, minor * cos_phi)
        # From u, the ellipse reaches (R² - c²) / (2 (R - c cos(θ - φ))) in direction θ.
        chord = reach_m * reach_m - focal_m * focal_m
        across_x: list[_Wedge] = []
        across_y: list[_Wedge] = []
        for lo, hi, radius_m, near_m in reads:
            pieces = max(1, math.ceil((hi - lo) / _MAX_SECTOR_RAD))
            step = (hi - lo) / pieces
            half = 0.5 * step
            back_m = near_m / math.sin(half)
            for k in range(pieces):
                mid = lo + (2 * k + 1) * half
                # The direction of the piece nearest the focus: cos(θ - φ) at its largest.
                off = abs(math.remainder(mid - phi, math.tau))
                nearest = 1.0 if off <= half else math.cos(off - half)
                far_m = chord / (2.0 * (reach_m - focal_m * nearest)) if chord > 0.0 else 0.0
                far_m = min(far_m, radius_m) * (1.0 + 1e-9) + self.tolerance_m + back_m
                cos_mid, sin_mid = math.cos(mid), math.sin(mid)
                apex_x, apex_y = x - back_m * cos_mid, y - back_m * sin_mid
                a, b = mid - half, mid + half
                if abs(cos_mid) >= abs(sin_mid):
                    across_x.append(_Wedge(apex_x, apex_y, math.tan(a), math.tan(b),
                                           apex_x + math.copysign(far_m, cos_mid)))
                else:
                    across_y.append(_Wedge(apex_y, apex_x, 1.0 / math.tan(a), 1.0 / math.tan(b),
                                           apex_y + math.copysign(far_m, sin_mid)))
        x_lo, x_hi, y_lo, y_hi = cx - half_x, cx + half_x, cy - half_y, cy + half_y
        frames = (((x_lo, x_hi, y_lo, y_hi), _band(cx, cy, cos_phi, sin_phi, minor)),
                  ((y_lo, y_hi, x_lo, x_hi), _band(cy, cx, sin_phi, cos_phi, minor)))
        rows = _read((self._across_x, self._across_y), (across_x, across_y), frames,
                     self.tolerance_m)
        if len(rows) < 2:
            return rows
        rows.sort()
        return rows[np.concatenate(([True], rows[1:] != rows[:-1]))]


#: The band around an ellipse's major axis is used only where that axis crosses the strips
#: at more than this cosine (elsewhere the band's edges are too steep to cut much).
_BAND_MIN_COS = 0.3


def _band(centre_across: float, centre_along: float, cos_across: float, cos_along: float,
          half_width_m: float) -> tuple[float, float, float, float]:
    """The band within ``half_width_m`` of the line through the centre in direction
    (``cos_across``, ``cos_along``), in a sorting's frame, as (at_across, low, high, slope);
    where it is steep, a band that cuts nothing."""
    if abs(cos_across) < _BAND_MIN_COS:
        return (centre_across, -math.inf, math.inf, 0.0)
    half = half_width_m / abs(cos_across)
    return (centre_across, centre_along - half, centre_along + half, cos_along / cos_across)
