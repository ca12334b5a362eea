"""An occupancy grid rasterised from a map's inflated obstacles, for the grid planners.

A cell is free when its whole square lies inside the boundary shrunk by the clearance and
touches no obstacle inflated by the clearance. Moves go to the 8 neighbours, a diagonal move
only when both cells beside it are free: then every move stays inside the union of free
squares, so a grid path keeps the clearance just as the planners' routes do. Used by
``benchmarks/paper_table.py`` (grid BFS) and ``benchmarks/aco.py``; not run on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.strtree import STRtree

from rover_nfs.geometry import inflate
from rover_nfs.maps.model import Map

XY = tuple[float, float]
Cell = tuple[int, int]  # (row, column): row along y, column along x

#: The 8 moves (row step, column step): 4 straight, then 4 diagonal.
MOVES: tuple[Cell, ...] = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True)
class OccupancyGrid:
    """Free cells of a map (``free[row, col]``), with the cell size and the grid's corner."""

    free: npt.NDArray[np.bool_]
    cell_m: float
    x0: float
    y0: float

    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.free.shape
        return rows, cols

    def cell_of(self, p: XY) -> Cell:
        """The cell holding point ``p``."""
        return (int((p[1] - self.y0) // self.cell_m), int((p[0] - self.x0) // self.cell_m))

    def centre(self, cell: Cell) -> XY:
        row, col = cell
        return (self.x0 + (col + 0.5) * self.cell_m, self.y0 + (row + 0.5) * self.cell_m)

    def move_allowed(self) -> npt.NDArray[np.bool_]:
        """``allowed[k, row, col]``: move ``MOVES[k]`` from that free cell lands on a free
        cell (and, diagonally, passes between two free cells)."""
        rows, cols = self.shape
        padded = np.zeros((rows + 2, cols + 2), dtype=bool)
        padded[1:-1, 1:-1] = self.free

        def shifted(dr: int, dc: int) -> npt.NDArray[np.bool_]:
            return padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]

        allowed = np.zeros((len(MOVES), rows, cols), dtype=bool)
        for k, (dr, dc) in enumerate(MOVES):
            ok = self.free & shifted(dr, dc)
            if dr and dc:
                ok &= shifted(dr, 0) & shifted(0, dc)
            allowed[k] = ok
        return allowed


def rasterise(map_: Map, clearance_m: float, cell_m: float) -> OccupancyGrid:
    """The occupancy grid of ``map_`` (which needs a boundary) at ``cell_m`` resolution."""
    if map_.boundary is None:
        raise ValueError("the grid planners need a map with a boundary")
    xmin, ymin, xmax, ymax = map_.boundary.bounds
    cols = math.ceil((xmax - xmin) / cell_m)
    rows = math.ceil((ymax - ymin) / cell_m)
    xs = xmin + np.arange(cols) * cell_m
    ys = ymin + np.arange(rows) * cell_m
    gx, gy = np.meshgrid(xs, ys)
    squares = shapely.box(gx.ravel(), gy.ravel(), gx.ravel() + cell_m, gy.ravel() + cell_m)
    shrunk = map_.boundary.buffer(-clearance_m, join_style="mitre", mitre_limit=2.0)
    free = shapely.covers(shrunk, squares)
    inflated = [inflate(o.polygon, clearance_m) for o in map_.obstacles]
    if inflated:
        hit, _ = STRtree(inflated).query(squares, predicate="intersects")
        free[hit] = False
    return OccupancyGrid(free.reshape(rows, cols), cell_m, float(xmin), float(ymin))


def grid_path_points(grid: OccupancyGrid, start: XY, goal: XY, cells: list[Cell]) -> list[XY]:
    """The route of a grid path: the true start, the cell centres in order, the true goal."""
    return [start, *(grid.centre(c) for c in cells), goal]
