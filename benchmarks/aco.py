"""Ant colony optimisation on an occupancy grid: the ACO column of ``benchmarks/paper_table.py``.

A small, seeded Ant System with an elitist ant (Dorigo, Maniezzo and Colorni, 1996) on the
8-connected grid of :mod:`gridmap` (a diagonal move only between two free cells):

- Every iteration, ``ants`` ants walk from the start cell. At each step an ant picks one of the
  allowed moves to a cell it has not visited yet with probability proportional to
  ``tau ** alpha * eta ** beta``, where ``tau`` is the pheromone on that move (per cell and
  direction) and ``eta = exp(cos θ)`` the distance heuristic, ``θ`` the angle between the move
  and the straight line to the goal (a move straight at the goal is preferred ``e ** (2 beta)``
  to one straight away from it). An ant with no move left, or past ``max_steps``, is lost.
- After each iteration the pheromone evaporates (``tau *= 1 - rho``), every ant that arrived
  deposits ``q * D / L`` on each of its moves (``L`` its path length, ``D`` the straight
  start-goal distance, so a straight path deposits ``q`` per move), and the best path so far
  deposits ``elite`` times as much again.
- The answer is the shortest path any ant walked.

All ants of an iteration walk at once, vectorised with numpy. The walk is seeded, so a run is
reproducible. No command of its own; run ``python benchmarks/paper_table.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from gridmap import MOVES, Cell, OccupancyGrid

_DR = np.array([m[0] for m in MOVES])
_DC = np.array([m[1] for m in MOVES])
_STEP = np.hypot(_DR, _DC)


@dataclass(frozen=True)
class AcoParams:
    """The colony's parameters (the defaults are the ones the benchmark uses)."""

    ants: int = 20
    iterations: int = 40
    alpha: float = 1.0  # weight of the pheromone
    beta: float = 7.0  # weight of the heuristic exp(cos θ)
    rho: float = 0.1  # evaporation per iteration
    q: float = 1.0  # deposit scale
    elite: float = 5.0  # extra deposits of the best path so far
    tau0: float = 1.0  # initial pheromone on every move

    def describe(self) -> str:
        return (
            f"{self.ants} ants x {self.iterations} iterations, alpha {self.alpha:g}, "
            f"beta {self.beta:g}, rho {self.rho:g}, q {self.q:g}, elite {self.elite:g}, "
            f"tau0 {self.tau0:g}"
        )


@dataclass(frozen=True)
class AcoResult:
    """The best path (cells from start to goal), its length in cells, and how many ants
    reached the goal out of how many set off."""

    cells: list[Cell]
    length_cells: float
    arrived: int
    walked: int


def _heuristic(grid: OccupancyGrid, goal: Cell, beta: float) -> npt.NDArray[np.float64]:
    """``eta ** beta`` per move and cell: ``exp(beta * cos θ)``."""
    rows, cols = grid.shape
    r, c = np.mgrid[0:rows, 0:cols]
    to_r, to_c = goal[0] - r, goal[1] - c
    norm = np.hypot(to_r, to_c)
    norm[norm == 0.0] = 1.0
    cos = (_DR[:, None, None] * to_r + _DC[:, None, None] * to_c) / (
        _STEP[:, None, None] * norm
    )
    return np.exp(beta * cos)


class _Colony:
    """The state of one ACO run on one grid: pheromone, heuristic, best path so far."""

    def __init__(self, grid: OccupancyGrid, start: Cell, goal: Cell, params: AcoParams,
                 seed: int) -> None:
        self.grid, self.start, self.goal, self.p = grid, start, goal, params
        self.rng = np.random.default_rng(seed)
        self.allowed = grid.move_allowed()
        self.eta = _heuristic(grid, goal, params.beta)
        self.tau = np.full(self.allowed.shape, params.tau0)
        self.straight = math.dist(start, goal)
        rows, cols = grid.shape
        self.max_steps = 4 * (rows + cols)
        self.best: tuple[float, list[int], npt.NDArray[np.int64], npt.NDArray[np.int64]] | None
        self.best = None

    def walk(self) -> list[tuple[float, list[int], npt.NDArray[np.int64],
                                 npt.NDArray[np.int64]]]:
        """One iteration: every ant walks; returns (length, moves, rows, cols) of each that
        arrived (rows and cols: the cells each move left from)."""
        m = self.p.ants
        rows, cols = self.grid.shape
        visited = np.zeros((m, rows, cols), dtype=bool)
        r = np.full(m, self.start[0])
        c = np.full(m, self.start[1])
        visited[np.arange(m), r, c] = True
        active = np.ones(m, dtype=bool)
        length = np.zeros(m)
        moves: list[npt.NDArray[np.int64]] = []
        from_r: list[npt.NDArray[np.int64]] = []
        from_c: list[npt.NDArray[np.int64]] = []
        arrived = np.zeros(m, dtype=bool)
        for _ in range(self.max_steps):
            ants = np.flatnonzero(active)
            if not len(ants):
                break
            ar, ac = r[ants], c[ants]
            nr = np.clip(ar[:, None] + _DR[None, :], 0, rows - 1)
            nc = np.clip(ac[:, None] + _DC[None, :], 0, cols - 1)
            ok = self.allowed[:, ar, ac].T & ~visited[ants[:, None], nr, nc]
            weight = np.where(
                ok, self.tau[:, ar, ac].T ** self.p.alpha * self.eta[:, ar, ac].T, 0.0
            )
            total = weight.sum(axis=1)
            stuck = total <= 0.0
            active[ants[stuck]] = False
            go = ~stuck
            ants, weight, total = ants[go], weight[go], total[go]
            draw = self.rng.random(len(ants)) * total
            choice = np.minimum((np.cumsum(weight, axis=1) < draw[:, None]).sum(axis=1), 7)
            step = np.full(m, -1)
            step[ants] = choice
            moves.append(step)
            from_r.append(r.copy())
            from_c.append(c.copy())
            r[ants] += _DR[choice]
            c[ants] += _DC[choice]
            length[ants] += _STEP[choice]
            visited[ants, r[ants], c[ants]] = True
            done = ants[(r[ants] == self.goal[0]) & (c[ants] == self.goal[1])]
            arrived[done] = True
            active[done] = False
        return self._arrivals(arrived, length, moves, from_r, from_c)

    @staticmethod
    def _arrivals(
        arrived: npt.NDArray[np.bool_],
        length: npt.NDArray[np.float64],
        moves: list[npt.NDArray[np.int64]],
        from_r: list[npt.NDArray[np.int64]],
        from_c: list[npt.NDArray[np.int64]],
    ) -> list[tuple[float, list[int], npt.NDArray[np.int64], npt.NDArray[np.int64]]]:
        if not moves:
            return []
        mv = np.array(moves)
        fr, fc = np.array(from_r), np.array(from_c)
        out = []
        for k in np.flatnonzero(arrived).tolist():
            taken = mv[:, k] >= 0
            out.append((float(length[k]), mv[taken, k].tolist(), fr[taken, k], fc[taken, k]))
        return out

    def deposit(self, paths: list[tuple[float, list[int], npt.NDArray[np.int64],
                                        npt.NDArray[np.int64]]]) -> None:
        self.tau *= 1.0 - self.p.rho
        for length, mv, fr, fc in paths:
            np.add.at(self.tau, (np.array(mv), fr, fc), self.p.q * self.straight / length)
            if self.best is None or length < self.best[0]:
                self.best = (length, mv, fr, fc)
        if self.best is not None:
            length, mv, fr, fc = self.best
            amount = self.p.elite * self.p.q * self.straight / length
            np.add.at(self.tau, (np.array(mv), fr, fc), amount)


def aco_path(
    grid: OccupancyGrid, start: Cell, goal: Cell, params: AcoParams | None = None, *,
    seed: int = 0
) -> AcoResult:
    """The shortest path the colony finds from ``start`` to ``goal`` (free cells).

    Raises ``RuntimeError`` when no ant ever reaches the goal.
    """
    params = params or AcoParams()
    if start == goal:
        return AcoResult([start], 0.0, params.ants * params.iterations, params.ants *
                         params.iterations)
    colony = _Colony(grid, start, goal, params, seed)
    arrived = 0
    for _ in range(params.iterations):
        paths = colony.walk()
        arrived += len(paths)
        colony.deposit(paths)
    if colony.best is None:
        raise RuntimeError(f"no ant reached the goal in {params.iterations} iterations")
    length, mv, _fr, _fc = colony.best
    cells = [start]
    for k in mv:
        row, col = cells[-1]
        cells.append((row + MOVES[k][0], col + MOVES[k][1]))
    return AcoResult(cells, length, arrived, params.ants * params.iterations)
