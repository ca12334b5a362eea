"""For each corner of an exact search, the nodes an edge from it may lead to, made in blocks.

The exact planner expands a corner u along the edges to open nodes that are tangent at u and
at their other end, lie within the bound and are not hidden (:mod:`rover_nfs.planning.exact`).
All of that but two tests is the same whenever u is expanded: which nodes lie in u's tangent
arcs (:mod:`.sectors`), which the obstacle parts near u hide (:mod:`.occlusion`), which are
tangent at both ends. Only whether a node is still open, the taut test (which needs u's
parent) and the bound with u's cost ``g`` depend on the search.

:class:`SightLines` makes the part that does not, for a whole block of nearby corners at
once, the first time one of them is expanded: array operations over a few hundred corners
cost far less per corner than the same operations made for each (numpy's cost per call
dominates at a few hundred nodes). The bound is taken from the corner's distance from the
start, which no cost ``g`` is below: the nodes kept are a superset of those the search's own
bound test keeps, which the search then applies.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rover_nfs.planning.occlusion import Occluders, open_arcs
from rover_nfs.planning.sectors import Reads, SectorIndex, tangent, tangent_arcs

__all__ = ["SightLines"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Tangent arcs narrower than this (radians; a corner within 0.06° of straight) are not read.
MIN_ARC_RAD = 1e-3
#: The blocks of corners made at once are squares this many node spacings wide (about this
#: number squared corners each).
_BLOCK_SPACINGS = 16.0
#: Sight lines pay only while a corner reads a small share of the nodes: a scan tests every
#: open node at a few array operations each, a read costs several times that per node read
#: (and is made for corners never expanded too). When the first block's corners read more
#: than this share of the nodes on average, the sight lines give up and every corner not
#: made yet is scanned. ``benchmarks/exact_reads.py`` prints the share: 0.008 on the
#: 100 × 100 orchard (the reads about 3 times faster), 0.158 on a random field of 10,000
#: rectangles (``--random 10000``), where the parts near a corner hide little; on the
#: orchards and random fields of ``benchmarks/field_scale.py`` orchards read at most 0.05
#: and random fields 0.13 and more.
MAX_READ_SHARE = 0.1
#: Above this many shadows in its arcs per corner, a block's nodes are not tested against
#: them (the test compares each node with each shadow; the nodes it would drop are ones the
#: search finds blocked anyway): in an orchard a corner has about 4.
_MAX_HIDING_SHADOWS = 16.0
#: Marks a corner whose block is not made yet.
_PENDING = np.empty(0, dtype=np.int64)


class SightLines:
    """The nodes at ``x_m``, ``y_m`` (corners ``0 .. corners - 1``, then the goal), ``h_m``
    from the goal, with the offsets to each one's ring neighbours (zeros for the goal),
    searched from ``start`` to
    ``goal`` within ``reach_m``: for each corner u, :meth:`nodes_from` gives the nodes v ≠ u
    (sorted, each once) with the edge u→v tangent at both ends, ``|su| + |uv| + |vG|`` within
    ``reach_m``, and not hidden behind a part within ``occlusion_m`` of u (the shadows of
    ``occluders``), read from ``sectors``; ``None`` for a corner whose tangent arcs cannot
    be read (nearly straight, or arcs under :data:`MIN_ARC_RAD`): every node must be tested
    for it.

    ``arc_margin_rad`` widens each corner's arcs by more than the rounding of the directions
    of its offsets can turn them; ``near_m``: the nodes within it of u are read whatever
    their direction."""

    def __init__(self, x_m: FloatArray, y_m: FloatArray, h_m: FloatArray, corners: int,
                 offsets: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
                 start: tuple[float, float], goal: tuple[float, float], reach_m: float,
                 sectors: SectorIndex, occluders: Occluders, occlusion_m: float,
                 near_m: float, arc_margin_rad: FloatArray, spacing_m: float) -> None:
        self.x_m, self.y_m = x_m, y_m
        #: The offsets as rows (prev dx, prev dy, next dx, next dy): one gather a node.
        self._offsets: FloatArray = np.stack(offsets, axis=1)
        self.h_m = h_m
        self.start, self.goal, self.reach_m = start, goal, reach_m
        self.sectors, self.occluders = sectors, occluders
        self.occlusion_m, self.near_m = occlusion_m, near_m
        self.arc_margin_rad = arc_margin_rad
        #: Each corner's nodes, once its block is made.
        self._nodes: list[IntArray | None] = [_PENDING] * corners
        # The blocks: squares of the grid over the corners, by row-major cell.
        block_m = _BLOCK_SPACINGS * spacing_m
        x0 = float(x_m[:corners].min()) if corners else 0.0
        y0 = float(y_m[:corners].min()) if corners else 0.0
        cx = np.floor((x_m[:corners] - x0) / block_m).astype(np.int64)
        cy = np.floor((y_m[:corners] - y0) / block_m).astype(np.int64)
        cell = cy * (int(cx.max()) + 1 if corners else 1) + cx
        order = np.argsort(cell, kind="stable")
        bounds = np.flatnonzero(np.diff(cell[order])) + 1
        self._members = np.split(order, bounds)
        block_of = np.empty(corners, dtype=np.int64)
        block_of[order] = np.repeat(np.arange(len(self._members)),
                                    [len(ids) for ids in self._members])
        self._block_of: list[int] = block_of.tolist()
        #: Corners made in blocks so far (for tests and benchmarks).
        self.made = 0
        #: The share of the nodes the first block's corners read on average (``None``
        #: before it is made), and whether that was too many (``MAX_READ_SHARE``): from then
        #: on every corner not made yet is scanned.
        self.first_share: float | None = None
        self.gave_up = False

    def nodes_from(self, u: int) -> IntArray | None:
        """The nodes an edge from corner ``u`` may lead to (class docstring)."""
        nodes = self._nodes[u]
        if nodes is _PENDING:
            if self.gave_up:
                return None
            self._make(self._members[self._block_of[u]])
            nodes = self._nodes[u]
        return nodes

    def _make(self, ids: IntArray) -> None:
        """Make the nodes of the corners ``ids`` (one block) in array operations."""
        self.made += len(ids)
        offsets = self._offsets[ids]
        prev_dx, prev_dy, next_dx, next_dy = offsets.T
        lo, hi, valid = tangent_arcs(prev_dx, prev_dy, next_dx, next_dy,
                                     self.arc_margin_rad[ids])
        valid &= (hi - lo).min(axis=1) >= MIN_ARC_RAD
        for u in ids[~valid].tolist():
            self._nodes[u] = None
        ids, lo, hi, offsets = ids[valid], lo[valid], hi[valid], offsets[valid]
        count = len(ids)
        if not count:
            return
        x, y = self.x_m[ids], self.y_m[ids]
        # No path to u is shorter than the straight line from the start (up to rounding,
        # far below the margins): the nodes that can pass the bound lie in the ellipse
        # |uv| + |vG| <= reach - |su| (widened).
        reach_left = self.reach_m - np.hypot(x - self.start[0], y - self.start[1])
        reach = (reach_left + 1e-9) * (1.0 + 1e-9) + self.sectors.tolerance_m
        # Out to the occlusion radius the whole arcs (and the nodes too near u to tell their
        # direction); beyond it, what the parts within it leave open.
        owner = np.repeat(np.arange(count), 2)
        shadows = self.occluders.shadows(x, y, self.occlusion_m)
        arc_of, open_lo, open_hi, cutting = open_arcs(owner, lo.ravel(), hi.ravel(), shadows)
        reads = Reads(
            np.concatenate([owner, owner[arc_of]]),
            np.concatenate([lo.ravel(), open_lo]),
            np.concatenate([hi.ravel(), open_hi]),
            np.concatenate([np.full(2 * count, self.occlusion_m), np.full(len(arc_of), math.inf)]),
            np.concatenate([np.full(2 * count, self.near_m), np.zeros(len(arc_of))]),
        )
        of, v = self.sectors.rows_in(x, y, reach, self.goal, reads)
        if self.first_share is None:
            self.first_share = len(v) / (len(self.x_m) * count)
            self.gave_up = self.first_share > MAX_READ_SHARE
        # The tests that do not depend on the search, with the arithmetic the search's own
        # tests use (the same offsets, the same products), most selective first: on the
        # 100 × 100 orchard tangent at v drops four nodes read in five (the reads already
        # hold only directions tangent at u).
        dx = self.x_m[v]
        dx -= x[of]
        dy = self.y_m[v]
        dy -= y[of]
        at = np.flatnonzero(tangent(dx, dy, *self._offsets[v].T))
        of, v, dx, dy = of[at], v[at], dx[at], dy[at]
        keep = tangent(dx, dy, *offsets[of].T)
        keep &= v != ids[of]
        length = np.hypot(dx, dy)
        keep &= length + self.h_m[v] <= reach_left[of] + 1e-6
        # The nodes hidden behind a part near u: those read within the occlusion radius, and
        # those the reads' margins bring in beyond it. Only the shadows that fall in u's arcs
        # can hide one: the nodes kept are tangent at u, so in its arcs.
        at = np.flatnonzero(keep)
        if np.count_nonzero(cutting) <= _MAX_HIDING_SHADOWS * count:
            at = at[~shadows.select(cutting).hide(of[at], dx[at], dy[at], length[at])]
        # Each corner's nodes sorted, each once.
        key = np.unique(of[at] * len(self.x_m) + v[at])
        of, v = np.divmod(key, len(self.x_m))
        ends = np.searchsorted(of, np.arange(1, count + 1)).tolist()
        begin = 0
        for u_id, end in zip(ids.tolist(), ends, strict=True):
            self._nodes[u_id] = v[begin:end]
            begin = end

