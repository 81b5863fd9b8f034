"""Occupied and empty voxels from the as-built cloud (paper §3.4.2).

A voxel of ``V_k`` that is not blocked is occupied if it contains an as-built point, or if one
of its six face-adjacent cells that is *not part of* ``V_k`` contains one (points that missed
the voxel by a little, next to an element face); otherwise it is empty. Blocked stays blocked.

A neighbour cell stops counting once it joins ``V_k``, so "occupied" only switches off as k
grows: a voxel is occupied exactly for the step columns ``j < occupied_until``.
"""

import numpy as np
from numba import njit

from workface.core.detection.voxel_grid import FACE_OFFSETS, VoxelGrid, cells_of, pack_cells

#: Above this many cells around the grid, occupied cells are kept as sorted keys instead of a bitmap.
_BITMAP_CELLS = 1 << 30


class CellSet:
    """The cells around a voxel grid that hold at least one as-built point.

    Only the grid's bounding block grown by one cell matters (voxels and their face
    neighbours), so points elsewhere are dropped. The set is a bitmap over that block, or
    sorted packed keys when the block is huge.
    """

    def __init__(self, cloud: np.ndarray, grid: VoxelGrid):
        cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
        cells = grid.cells
        self.low = cells.min(axis=0) - 1 if len(cells) else np.zeros(3, dtype=np.int64)
        self.shape = (cells.max(axis=0) - self.low + 2) if len(cells) else np.ones(3, dtype=np.int64)
        if int(np.prod(self.shape)) <= _BITMAP_CELLS:
            self.bitmap = np.zeros(int(np.prod(self.shape)), dtype=np.bool_)
            _mark_points(cloud, np.asarray(grid.origin, dtype=np.float64), float(grid.voxel_size), self.low,
                         self.shape, self.bitmap)
            self.keys = None
        else:
            # Cells as the grid computes them (same rounding), then only those in the block.
            local = cells_of(cloud, grid.origin, grid.voxel_size) - self.low
            local = local[np.all((local >= 0) & (local < self.shape), axis=1)]
            self.bitmap = None
            self.keys = np.unique(pack_cells(local + self.low))

    def contains(self, cells: np.ndarray) -> np.ndarray:
        """``(n,) bool``: which ``(n, 3) int64`` cells hold a point."""
        cells = np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 3)
        result = np.zeros(len(cells), dtype=np.bool_)
        if self.bitmap is not None:
            _test_cells(cells, self.low, self.shape, self.bitmap, result)
            return result
        local = cells - self.low
        inside = np.all((local >= 0) & (local < self.shape), axis=1)
        if len(self.keys):
            keys = pack_cells(cells[inside])
            position = np.minimum(np.searchsorted(self.keys, keys), len(self.keys) - 1)
            result[inside] = self.keys[position] == keys
        return result


@njit(cache=True, nogil=True)
def _block_index(a, b, c, low, shape):
    """Flat index of cell ``(a, b, c)`` in the block ``low + [0, shape)``, or -1 outside it."""
    a, b, c = a - low[0], b - low[1], c - low[2]
    if a < 0 or a >= shape[0] or b < 0 or b >= shape[1] or c < 0 or c >= shape[2]:
        return -1
    return (a * shape[1] + b) * shape[2] + c


@njit(cache=True, nogil=True)
def _mark_points(points, origin, voxel_size, low, shape, bitmap):
    """Set the bitmap bit of the cell of every point inside the block (cells as :func:`cells_of` rounds them)."""
    for index in range(points.shape[0]):
        flat = _block_index(np.int64(np.floor((points[index, 0] - origin[0]) / voxel_size)),
                            np.int64(np.floor((points[index, 1] - origin[1]) / voxel_size)),
                            np.int64(np.floor((points[index, 2] - origin[2]) / voxel_size)), low, shape)
        if flat >= 0:
            bitmap[flat] = True


@njit(cache=True, nogil=True)
def _test_cells(cells, low, shape, bitmap, result):
    """``result[i]`` = whether cell i is inside the block and its bit is set."""
    for index in range(cells.shape[0]):
        flat = _block_index(cells[index, 0], cells[index, 1], cells[index, 2], low, shape)
        result[index] = flat >= 0 and bitmap[flat]


def occupied_until(grid: VoxelGrid, birth: np.ndarray, occupied_cells: CellSet, n_columns: int) -> np.ndarray:
    """For every voxel, the first step column from which it is no longer occupied.

    Parameters
    ----------
    grid : VoxelGrid
    birth : (V,) int64
        First column of each voxel in ``V_k``.
    occupied_cells : CellSet
        Cells with as-built points.
    n_columns : int
        Number of step columns K.

    Returns
    -------
    (V,) int64
        The voxel is occupied (if visible) in columns ``j < occupied_until``: ``n_columns`` when
        it holds a point itself, else the latest column at which a face neighbour with points
        joins the grid (``n_columns`` for neighbours that never do), 0 when no neighbour has points.
    """
    cells = grid.cells
    until = np.where(occupied_cells.contains(cells), n_columns, 0).astype(np.int64)
    for offset in FACE_OFFSETS:
        neighbour_cells = cells + offset
        with_point = occupied_cells.contains(neighbour_cells)
        neighbour = grid.lookup(pack_cells(neighbour_cells[with_point]))
        joins = np.where(neighbour >= 0, birth[np.maximum(neighbour, 0)], n_columns)
        until[with_point] = np.maximum(until[with_point], joins)
    return until
