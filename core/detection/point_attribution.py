"""Occupied voxels from as-built points attributed to the nearest planned surface (a Workface extension).

The paper (§3.4.2) counts any as-built point in a voxel, or in a face-adjacent cell outside
``V_k``, as evidence for the voxel's owner. With 1 in voxels and 10 mm mortar joints, the top
edge of a built brick falls in voxels owned by the unbuilt brick above it, and that brick then
looks partly occupied. Here a point is evidence only for the element whose planned surface is
nearest to it among the elements placed by step k, and only within half a voxel width of it
(:data:`SURFACE_TOLERANCE`): dense stereo puts points within a few millimetres of the surface
they belong to (median error about 1 mm on the flush-wall bench), while the points that its
edge fattening strews over the joints lie farther out.

Which element that is depends on k: a point supports an element from the element's step until a
later element with a nearer surface joins the plan. So each point supports a few elements, each
over an interval of step columns, and each (voxel, element) pair is occupied for the columns
below one bound, as in :func:`workface.core.detection.voxel_labels.occupied_until`.
"""

from typing import TYPE_CHECKING

import numpy as np

from workface.core.detection.voxel_grid import FACE_OFFSETS, VoxelGrid, cells_of, pack_cells

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

#: Points farther than this many voxel widths from every planned surface support nothing.
SURFACE_TOLERANCE = 0.5
#: Nearest surface samples looked at per point: enough for the two or three elements that meet
#: at a joint (about 8 samples of one face lie within half an inch of a point at rho = 15,500 / m^2).
_NEIGHBOURS = 32
#: Points handled at once, to bound the memory of the neighbour query.
_CHUNK = 100_000


def supported_intervals(points: np.ndarray, samples: np.ndarray, sample_element: np.ndarray,
                        element_column: np.ndarray, radius: float, n_columns: int) -> tuple[np.ndarray, ...]:
    """The elements each point is evidence for, and from which to which step column.

    Parameters
    ----------
    points : (n, 3) float64
        As-built points.
    samples : (s, 3) float64
        As-planned surface points.
    sample_element : (s,) int64
        Element row of each sample.
    element_column : (E,) int64
        Step column of each element row.
    radius : float
        Points farther than this from every sample support nothing.
    n_columns : int

    Returns
    -------
    point, element, start, end : (m,) int64
        Point ``point[i]`` supports element row ``element[i]`` for columns ``start[i] <= j < end[i]``:
        from the element's column until the first later column at which a nearer element joins.
    """
    # SciPy's spatial package takes a quarter of a second to load: only the nearest-surface option needs it.
    from scipy.spatial import cKDTree

    tree = cKDTree(samples)
    parts = [_supported_chunk(tree, points[first:first + _CHUNK], first, sample_element, element_column, radius,
                              n_columns) for first in range(0, len(points), _CHUNK)]
    if not parts:
        return tuple(np.zeros(0, dtype=np.int64) for _ in range(4))
    return tuple(np.concatenate(column) for column in zip(*parts))


def _supported_chunk(tree: "cKDTree", points: np.ndarray, first: int, sample_element: np.ndarray,
                     element_column: np.ndarray, radius: float, n_columns: int) -> tuple[np.ndarray, ...]:
    distance, index = tree.query(points, k=min(_NEIGHBOURS, tree.n), distance_upper_bound=radius, workers=-1)
    distance, index = distance.reshape(len(points), -1), index.reshape(len(points), -1)
    found = np.isfinite(distance)
    point = np.broadcast_to(np.arange(len(points))[:, None], found.shape)[found]
    element, distance = sample_element[index[found]], distance[found]
    column = element_column[element]
    # Per point, candidates by column, nearest first (then by row); a candidate supports the point
    # while it is nearer than every candidate of an earlier column (a running minimum restarted
    # per point), so a tie goes to the earlier step.
    order = np.lexsort((element, distance, column, point))
    point, element, distance, column = point[order], element[order], distance[order], column[order]
    shifted = distance - point * (4.0 * radius)
    running = np.minimum.accumulate(shifted)
    record = np.ones(len(point), dtype=bool)
    record[1:] = (point[1:] != point[:-1]) | (shifted[1:] < running[:-1])
    point, element, column = point[record], element[record], column[record]
    end = np.full(len(point), n_columns, dtype=np.int64)
    same_point_next = point[1:] == point[:-1]
    end[:-1][same_point_next] = column[1:][same_point_next]
    return point + first, element, column, end


def attributed_occupied_until(grid: VoxelGrid, birth: np.ndarray, owner_voxel: np.ndarray, owner_element: np.ndarray,
                              points: np.ndarray, samples: np.ndarray, sample_element: np.ndarray,
                              element_column: np.ndarray, n_columns: int) -> np.ndarray:
    """For every ownership segment, the first column from which its voxel is no longer occupied by its element.

    A voxel owned by element e at column j is occupied when it holds a point that supports e at
    j, or when a face-adjacent cell outside ``V_j`` holds one (the paper's neighbour rule, with
    attributed points).

    Parameters
    ----------
    grid : VoxelGrid
    birth : (V,) int64
        First column of each voxel in ``V_k``.
    owner_voxel, owner_element : (S,) int64
        The ownership segments' voxels and element rows.
    points : (n, 3) float64
        As-built points.
    samples, sample_element : (s, 3) float64, (s,) int64
        As-planned surface points and their element rows.
    element_column : (E,) int64
    n_columns : int

    Returns
    -------
    (S,) int64
        Segment ``s`` is occupied (if visible) in its columns ``j < result[s]``.
    """
    cells = cells_of(points, grid.origin, grid.voxel_size)
    point_voxel = grid.lookup(pack_cells(cells))
    # The voxels whose face neighbour is each point's cell (FACE_OFFSETS holds both signs of each axis).
    beside_voxels = np.stack([grid.lookup(pack_cells(cells - offset)) for offset in FACE_OFFSETS])
    kept = np.flatnonzero((point_voxel >= 0) | np.any(beside_voxels >= 0, axis=0))
    # A point supports an element from the element's own column, before which the element owns no
    # voxel, so only where each support ends matters.
    point, element, _, end = supported_intervals(points[kept], samples, sample_element, element_column,
                                                 SURFACE_TOLERANCE * grid.voxel_size, n_columns)
    point_voxel, beside_voxels = point_voxel[kept][point], beside_voxels[:, kept][:, point]
    cell_birth = np.where(point_voxel >= 0, birth[np.maximum(point_voxel, 0)], n_columns)
    n_elements = len(element_column)
    pair_keys, pair_until = [], []
    own = point_voxel >= 0
    pair_keys.append(point_voxel[own] * n_elements + element[own])
    pair_until.append(end[own])
    for voxel in beside_voxels:
        # The point's cell is this voxel's face neighbour, outside V_j until the cell is born.
        beside = voxel >= 0
        pair_keys.append(voxel[beside] * n_elements + element[beside])
        pair_until.append(np.minimum(end[beside], cell_birth[beside]))
    keys, until = np.concatenate(pair_keys), np.concatenate(pair_until)
    unique_keys, inverse = np.unique(keys, return_inverse=True)
    best = np.zeros(len(unique_keys), dtype=np.int64)
    np.maximum.at(best, inverse, until)
    segment_keys = owner_voxel * n_elements + owner_element
    if len(unique_keys) == 0:
        return np.zeros(len(segment_keys), dtype=np.int64)
    position = np.minimum(np.searchsorted(unique_keys, segment_keys), len(unique_keys) - 1)
    return np.where(unique_keys[position] == segment_keys, best[position], 0).astype(np.int64)
