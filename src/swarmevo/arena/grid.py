"""A uniform grid over one arena, compiled: what lies near a point, or in a view
(docs/design.md "Arena", the spatial index).

The arena ``[0, width] x [0, height]`` is cut into ``nx x ny`` square cells of
side ``h`` (cell ``(i, j)`` is index ``i + nx * j``). Two tables, each a
counting sort (``start[c] : start[c + 1]`` are the rows of cell ``c`` in
``item``, in ascending row order):

- the discs (stations, then robots: the vision's disc list), each in the cell
  of its centre; rebuilt every tick (:func:`build_disc_grid`, O(discs + cells));
- the boxes, each in every cell it overlaps; built once (:func:`box_grid`,
  plain NumPy), since boxes never move.

A disc of radius at most ``r_max`` whose centre lies in a cell touches only
that cell grown by ``r_max``, so a query of the discs within distance ``d``
of a point visits the cells that the square of half side ``d + r_max`` around
it overlaps (:func:`cell_range`). Centres lie inside the arena (robots and
stations always do); a coordinate outside is counted in the nearest cell.

Robots move during a tick after the grid was built; the kernel keeps
``moved``, the largest distance any robot has moved since, and widens its
queries by it, so a query still returns every disc that is within reach now.
"""

from __future__ import annotations

import math

import numpy as np

from swarmevo._jit import U as _U
from swarmevo._jit import kernel

#: Mean number of discs per cell the grid is sized for (docs/design.md "Arena").
DISCS_PER_CELL = 2.0
#: At most this many cells per side (a larger arena gets larger cells).
MAX_CELLS_PER_SIDE = 1024


def grid_shape(width: float, height: float, n_discs: int, r_max: float,
               reach: float) -> tuple[float, int, int]:
    """``(h, nx, ny)`` of the grid of an arena holding ``n_discs`` discs: about
    :data:`DISCS_PER_CELL` discs per cell, never smaller than ``reach`` (the
    largest neighbour query of the tick, so that such a query visits at most
    3 x 3 cells plus what the robots moved) nor than ``2 r_max``."""
    area = width * height
    h = math.sqrt(DISCS_PER_CELL * area / max(n_discs, 1))
    h = max(h, reach, 2.0 * r_max, max(width, height) / MAX_CELLS_PER_SIDE)
    nx = max(1, min(MAX_CELLS_PER_SIDE, math.ceil(width / h)))
    ny = max(1, min(MAX_CELLS_PER_SIDE, math.ceil(height / h)))
    return float(h), int(nx), int(ny)


@kernel(inline="always")
def cell_index(x, h, n):
    """The cell column (or row) of coordinate x, clamped to ``0 .. n - 1``."""
    v = x / h
    if not v >= 0.0:  # also NaN
        return 0
    if v >= n:
        return n - 1
    return int(v)


@kernel(inline="always")
def cell_range(x, d, h, n):
    """The columns (or rows) ``lo, hi`` (inclusive) that ``[x - d, x + d]`` overlaps."""
    return cell_index(x - d, h, n), cell_index(x + d, h, n)


@kernel()
def build_disc_grid(discs, h, nx, ny, start, item):
    """Counting sort of the discs ``(x, y, r)`` by cell into ``start[nx * ny + 1]``
    and ``item[n_discs]`` (rows of a cell in ascending order)."""
    n_cells = nx * ny
    for c in range(n_cells + 1):
        start[_U(c)] = 0
    n = discs.shape[0]
    for i in range(n):
        c = cell_index(discs[_U(i), 0], h, nx) + nx * cell_index(discs[_U(i), 1], h, ny)
        start[_U(c)] += 1
    acc = 0
    for c in range(n_cells):  # start[c] = end of cell c, then filled downwards
        acc += start[_U(c)]
        start[_U(c)] = acc
    start[_U(n_cells)] = n
    for i in range(n - 1, -1, -1):
        c = cell_index(discs[_U(i), 0], h, nx) + nx * cell_index(discs[_U(i), 1], h, ny)
        k = start[_U(c)] - 1
        start[_U(c)] = k
        item[_U(k)] = i


def box_grid(boxes: np.ndarray, h: float, nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    """``(start[nx * ny + 1], item)``: every box ``(x0, y0, x1, y1)`` in each cell it
    overlaps (closed), boxes of a cell in ascending order."""
    cells: list[list[int]] = [[] for _ in range(nx * ny)]
    for b, (x0, y0, x1, y1) in enumerate(np.asarray(boxes, dtype=np.float64).reshape(-1, 4)):
        i0, i1 = int(cell_index(x0, h, nx)), int(cell_index(x1, h, nx))
        j0, j1 = int(cell_index(y0, h, ny)), int(cell_index(y1, h, ny))
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                cells[i + nx * j].append(b)
    start = np.zeros(nx * ny + 1, np.int64)
    start[1:] = np.cumsum([len(c) for c in cells])
    item = np.array([b for c in cells for b in c], dtype=np.int64)
    return start, item


@kernel(inline="always")
def gather(px, py, d, h, nx, ny, start, item, out, n_max):
    """Rows of ``item`` in the cells that the square of half side ``d`` around
    ``(px, py)`` overlaps, each once (a box may lie in several cells), written to
    ``out`` in ascending order (at most ``n_max``); returns their number, or -1
    when there are more than ``n_max``.

    The rows come cell by cell and are then insertion-sorted: a neighbour query
    finds a handful, and the kernels visit them in index order so that they
    compute what a loop over every row would (docs/design.md "Arena").
    """
    i0, i1 = cell_range(px, d, h, nx)
    j0, j1 = cell_range(py, d, h, ny)
    n = 0
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            c = i + nx * j
            for k in range(start[_U(c)], start[_U(c + 1)]):
                v = item[_U(k)]
                m = n
                while m > 0 and out[_U(m - 1)] > v:
                    m -= 1
                if m > 0 and out[_U(m - 1)] == v:
                    continue  # a box in several cells
                if n >= n_max:
                    return -1
                for q in range(n, m, -1):
                    out[_U(q)] = out[_U(q - 1)]
                out[_U(m)] = v
                n += 1
    return n
