"""The visiting order with the shortest total length, over a matrix of leg lengths.

:func:`shortest_order` takes the lengths between a start (index 0) and the goals (the other
indices), as :func:`~rover_nfs.planning.leg_lengths.leg_lengths` gives them, and returns the
order that visits every goal once: the end free, or back at the start with ``returns``.

- **Exact** up to :data:`EXACT_MAX_GOALS` goals: Held–Karp's dynamic programme over the sets
  of goals visited (every order is considered, in 2^n · n² steps, array operations per set
  size): 13 goals take a few milliseconds.
- **Beyond**, a local search that is known to work well on routing problems of a few hundred
  stops: the nearest-neighbour tour, improved to a local optimum of 2-opt (reverse a stretch)
  and Or-opt (move a stretch of up to three goals elsewhere, either way round), taking the
  best move of the whole neighbourhood each time (array operations over every pair of
  positions); then an iterated local search kicks the best tour found (a double bridge: two
  stretches swap places, a move 2-opt and Or-opt cannot undo) and improves it again,
  :data:`KICKS` times, keeping a tour only when it is shorter. The kicks come from a
  generator with a fixed seed and every search is bounded in moves: the same lengths give
  the same order on any machine, however loaded. The result is never longer than the
  nearest-neighbour tour (each step only shortens it) nor than the order given (the two are
  compared at the end). On 200 goals it takes one to three seconds.

Why not a solver package: OR-Tools (Apache-2.0) is the benchmark's peer, too heavy for the
core install, and its good results come from a time limit (guided local search stops on the
clock), so its order depends on the machine. PyVRP (MIT) is deterministic with a seed and an
iteration limit but is a vehicle-routing framework (integer costs, matplotlib and vrplib
among its dependencies, an API still at 0.x); elkai and lkh wrap LKH, whose licence is for
non-commercial use; python-tsp's heuristics are pure Python and far slower than these array
operations. ``benchmarks/tour_order.py`` compares this order with OR-Tools'.

Pure: no I/O, no clock, no randomness but the fixed seed.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from rover_nfs.errors import InputError

__all__ = ["EXACT_MAX_GOALS", "KICKS", "order_length_m", "shortest_order"]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Up to this many goals the order is exact (Held–Karp): 2^13 · 13 partial tours, a few MB.
EXACT_MAX_GOALS = 13
#: Kicks of the iterated local search (module docstring).
KICKS = 200
#: The seed of the kicks: fixed, so that an order never depends on the run.
_SEED = 0
#: A move must shorten the tour by more than this share of it: rounding never loops.
_GAIN_TOLERANCE = 1e-12
#: Or-opt moves stretches of up to this many goals.
_OR_OPT_LONGEST = 3


def order_length_m(lengths: FloatArray, order: tuple[int, ...] | list[int], *,
                   returns: bool) -> float:
    """The total length of visiting ``order`` (indices into ``lengths``, the start first),
    with the way back to ``order[0]`` when ``returns``."""
    at = np.asarray(order, dtype=np.int64)
    total = float(lengths[at[:-1], at[1:]].sum())
    if returns and len(at) > 1:
        total += float(lengths[at[-1], at[0]])
    return total


def shortest_order(lengths: npt.ArrayLike, *, returns: bool) -> tuple[int, ...]:
    """The order of shortest total length that starts at index 0 and visits every other
    index of the square matrix ``lengths`` (metres: finite, symmetric, as
    :func:`~rover_nfs.planning.leg_lengths.leg_lengths` gives them) once; the end is free,
    or back at 0 with ``returns``. The result starts with 0.

    Exact up to :data:`EXACT_MAX_GOALS` goals, a local search beyond (module docstring).

    >>> shortest_order([[0, 5, 1], [5, 0, 4], [1, 4, 0]], returns=False)
    (0, 2, 1)
    """
    matrix = np.asarray(lengths, dtype=np.float64)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1] or not len(matrix):
        raise InputError("must be a square matrix with a row for the start", field="lengths",
                         value=matrix.shape)
    if not np.isfinite(matrix).all():
        raise InputError("every length must be a finite number", field="lengths",
                         value=matrix[~np.isfinite(matrix)][0])
    if not np.allclose(matrix, matrix.T, rtol=1e-9, atol=0.0):
        # 2-opt reverses stretches of the tour: that keeps their length only both ways equal.
        raise InputError("must be symmetric (the length from i to j that from j to i)",
                         field="lengths")
    goals = len(matrix) - 1
    if goals <= 1:
        return tuple(range(len(matrix)))
    if goals <= EXACT_MAX_GOALS:
        return _held_karp(matrix, returns=returns)
    return _local_search(matrix, returns=returns)


def _held_karp(lengths: FloatArray, *, returns: bool) -> tuple[int, ...]:
    """Every order considered: ``best[S, j]`` is the shortest way from the start through the
    goals of set S (a bit mask over goals 1..n), ending at goal j in S; sets one size at a
    time, each size in array operations."""
    n = len(lengths) - 1
    full = (1 << n) - 1
    best = np.full((1 << n, n), np.inf)
    came_from = np.full((1 << n, n), -1, dtype=np.int64)
    goal_lengths = lengths[1:, 1:]
    for j in range(n):
        best[1 << j, j] = lengths[0, j + 1]
    masks = np.arange(1 << n)
    sizes = np.array([bin(mask).count("1") for mask in range(1 << n)])
    bits = 1 << np.arange(n)
    for size in range(2, n + 1):
        layer = masks[sizes == size]
        for j in range(n):
            sets = layer[(layer & bits[j]) != 0]
            before = sets ^ bits[j]
            # Ends at i (in the set before) then goes to j; i outside it is inf already.
            through = best[before] + goal_lengths[:, j]
            pick = np.argmin(through, axis=1)
            best[sets, j] = through[np.arange(len(sets)), pick]
            came_from[sets, j] = pick
    ends = best[full] + (lengths[1:, 0] if returns else 0.0)
    last = int(np.argmin(ends))
    order: list[int] = []
    mask = full
    while last >= 0:
        order.append(last + 1)
        last, mask = int(came_from[mask, last]), mask ^ (1 << last)
    return (0, *reversed(order))


def _local_search(lengths: FloatArray, *, returns: bool) -> tuple[int, ...]:
    """The iterated local search of the module docstring. A tour is worked on as a path
    from the start to an end node added as the last index, whose length to each goal is
    the way back to the start with ``returns`` and 0 without: then both ends are fixed and
    one set of moves serves both."""
    n = len(lengths)
    back = lengths[:, 0] if returns else np.zeros(n)
    table = np.zeros((n + 1, n + 1))
    table[:n, :n] = lengths
    table[:n, n] = table[n, :n] = back
    table[n, n] = 0.0
    end = n

    def path_of(order: list[int]) -> IntArray:
        return np.asarray([*order, end], dtype=np.int64)

    best = _descend(table, path_of(_nearest_neighbour(lengths)))
    best_length = _path_length(table, best)
    kicks = np.random.default_rng(_SEED)
    goals = n - 1
    for _ in range(KICKS if goals >= 4 else 0):
        # Three cuts among the goals' positions 1..goals (the start and the end node stay).
        cuts = np.sort(kicks.choice(np.arange(1, goals + 1), size=3, replace=False))
        a, b, c = (int(x) for x in cuts)
        kicked = np.concatenate([best[:a], best[b:c], best[a:b], best[c:]])
        tried = _descend(table, kicked)
        length = _path_length(table, tried)
        if length < best_length - _GAIN_TOLERANCE * best_length:
            best, best_length = tried, length
    given = path_of(list(range(n)))
    if _path_length(table, given) < best_length:
        best = given  # a promise kept, though a tour searched from is rarely this long
    return tuple(int(i) for i in best[:-1])


def _nearest_neighbour(lengths: FloatArray) -> list[int]:
    """From the start, always on to the nearest goal not yet visited (ties: lowest index)."""
    n = len(lengths)
    visited = np.zeros(n, dtype=bool)
    visited[0] = True
    order = [0]
    for _ in range(n - 1):
        row = np.where(visited, np.inf, lengths[order[-1]])
        nxt = int(np.argmin(row))
        visited[nxt] = True
        order.append(nxt)
    return order


def _path_length(table: FloatArray, path: IntArray) -> float:
    return float(table[path[:-1], path[1:]].sum())


def _descend(table: FloatArray, path: IntArray) -> IntArray:
    """``path`` (both ends fixed) improved by the best 2-opt or Or-opt move until none
    shortens it; at most a few moves per goal squared (never reached in practice)."""
    path = path.copy()
    for _ in range(4 * len(path) ** 2):
        length = _path_length(table, path)
        tolerance = _GAIN_TOLERANCE * max(length, 1.0)
        two = _best_two_opt(table, path)
        moved = _best_or_opt(table, path)
        if two[0] >= -tolerance and moved[0] >= -tolerance:
            break
        if two[0] <= moved[0]:
            _gain, i, j = two
            path[i:j + 1] = path[i:j + 1][::-1]
        else:
            _gain, start, size, gap, flip = moved
            piece = path[start:start + size]
            if flip:
                piece = piece[::-1]
            if gap < start:
                parts = [path[:gap + 1], piece, path[gap + 1:start], path[start + size:]]
            else:
                parts = [path[:start], path[start + size:gap + 1], piece, path[gap + 1:]]
            path = np.concatenate(parts)
    return path


def _best_two_opt(table: FloatArray, path: IntArray) -> tuple[float, int, int]:
    """The best reversal of ``path[i..j]`` (1 ≤ i < j ≤ last goal): its change in length,
    i and j."""
    before, first = path[:-2], path[1:-1]  # the node before position i, and at i
    last, after = path[1:-1], path[2:]  # the node at j, and after it
    change = (table[before[:, None], last[None, :]] + table[first[:, None], after[None, :]]
              - table[before, first][:, None] - table[last, after][None, :])
    count = len(first)
    change[_lower_triangle(count)] = np.inf
    at = int(np.argmin(change))
    i, j = divmod(at, count)
    return float(change[i, j]), i + 1, j + 1


@functools.lru_cache(maxsize=4)
def _lower_triangle(count: int) -> tuple[IntArray, IntArray]:
    """The positions (i, j ≤ i) of a count × count matrix: a tour's size is the same for
    every move of its search."""
    rows, columns = np.tril_indices(count)
    return rows, columns


def _best_or_opt(table: FloatArray, path: IntArray) -> tuple[float, int, int, int, bool]:
    """The best move of a stretch of 1 to 3 goals elsewhere in ``path``, either way round:
    its change in length, where the stretch starts, its size, the edge of ``path`` (from
    position ``gap`` to ``gap + 1``) it goes into, and whether it is reversed."""
    goals = len(path) - 2
    best: tuple[float, int, int, int, bool] = (np.inf, 0, 0, 0, False)
    left, right = path[:-1], path[1:]
    gap_length = table[left, right]
    # Lengths from every node to each edge's ends, in path order (the table is symmetric):
    # each stretch then reads whole rows.
    to_left, to_right = table[:, left], table[:, right]
    for size in range(1, min(_OR_OPT_LONGEST, goals - 1) + 1):
        starts = np.arange(1, goals - size + 2)
        head, tail = path[starts], path[starts + size - 1]
        before, after = path[starts - 1], path[starts + size]
        saved = table[before, head] + table[tail, after] - table[before, after]
        # The edges next to the stretch or in it are no place to put it.
        rows = np.arange(len(starts))[:, None]
        beside = starts[:, None] - 1 + np.arange(size + 1)[None, :]
        for flip in (False, True):
            first, last = (tail, head) if flip else (head, tail)
            change = (to_left[first] + to_right[last] - gap_length[None, :]
                      - saved[:, None])
            change[rows, beside] = np.inf
            at = int(np.argmin(change))
            r, gap = divmod(at, change.shape[1])
            if change[r, gap] < best[0]:
                best = (float(change[r, gap]), int(starts[r]), size, gap, flip)
    return best
