"""Compiled rasterisation of voxel footprints, and the traversal-order pass over them.

The footprint of a voxel (:mod:`workface.core.detection.visibility`) is the set of sampled pixels whose
viewing ray meets its cube. A full-resolution board touches about 16 million (pixel, voxel)
pairs per 2048 x 1536 image, and the numpy formulation of the pass (expand every pair, sort
by pixel, running minima) spent about 120 ns on each. Here one compiled loop visits each
pixel of each footprint once, in traversal order, with no pair arrays at all: a few ns per pair.

Two ways of finding a footprint, chosen by the caller:

Hull rows (no lens distortion)
    Each pixel row crosses the convex hull of the 8 projected corners in one interval, whose
    ends are the extreme crossings of the row with the cube's silhouette edges: the 4 or 6 edges
    between a face the camera sees and one it does not, whose projections bound the hull. Which
    edges those are depends only on where the camera centre lies against the cube's three slabs
    (:func:`silhouette_case`, 27 cases); their inverse slopes are found once per cube.
Ray test (distortion)
    Each candidate pixel's ray, through the undistorted pixel centre, is slab-tested against
    the cube.

The kernels release the GIL, so images can be processed on several threads. They are
compiled on first use and cached next to this file (numba's ``cache=True``). The helpers of the
per-row loop are inlined into it (``inline="always"``): as calls they cost a tenth of the pass.
"""

import numpy as np
from numba import njit

#: The 12 edges of a cube, as corner indices (corner = 4x + 2y + z of the unit cube).
EDGE_START = np.array([corner for corner in range(8) for bit in (4, 2, 1) if not corner & bit], dtype=np.int64)
EDGE_END = np.array([corner | bit for corner in range(8) for bit in (4, 2, 1) if not corner & bit], dtype=np.int64)
#: Corner bit of each axis (corner = 4x + 2y + z).
_AXIS_BITS = (4, 2, 1)


def _silhouette_table() -> tuple[np.ndarray, np.ndarray]:
    """The silhouette edges of a cube for each place of the camera centre against its slabs.

    Case ``9 * p_x + 3 * p_y + p_z``, with ``p`` 0 below the cube's slab on that axis, 1 within
    it, 2 above it. The camera sees the low face of an axis from below and the high face from
    above; an edge is on the silhouette when exactly one of its two faces is seen.

    Returns
    -------
    edges : (27, 6) int64
        Indices into ``EDGE_START`` / ``EDGE_END``, the first ``sizes[case]`` of each row used.
    sizes : (27,) int64
        4 when one face is seen, 6 when two or three are, 0 inside the cube.
    """
    edges, sizes = np.zeros((27, 6), dtype=np.int64), np.zeros(27, dtype=np.int64)
    for case in range(27):
        places = (case // 9, case // 3 % 3, case % 3)
        seen = [(axis, side) for axis, place in enumerate(places) for side in (0, 1) if place == 2 * side]
        for edge, (start, end) in enumerate(zip(EDGE_START.tolist(), EDGE_END.tolist())):
            faces = [(axis, int(bool(start & bit))) for axis, bit in enumerate(_AXIS_BITS) if bit != start ^ end]
            if sum(face in seen for face in faces) == 1:
                edges[case, sizes[case]] = edge
                sizes[case] += 1
    return edges, sizes


SILHOUETTE_EDGES, SILHOUETTE_SIZES = _silhouette_table()


@njit(cache=True, nogil=True)
def silhouette_case(centre, box_min, cube, voxel_size):
    """The :func:`_silhouette_table` case of cube ``box_min[cube]`` (edge ``voxel_size``) seen from ``centre``."""
    case = 0
    for axis in range(3):
        low = box_min[cube, axis]
        place = 0 if centre[axis] < low else (2 if centre[axis] > low + voxel_size else 1)
        case = 3 * case + place
    return case


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _hull_edges(corners, cube, case, edges):
    """Fill the first columns of ``(4, 6)`` ``edges`` with the projected silhouette edges of cube ``cube``
    (its silhouette ``case``), once for all its rows; returns how many.

    Per edge: the start's y, ``1 / (end y - start y)``, the start's x and ``end x - start x``.
    """
    size = SILHOUETTE_SIZES[case]
    for position in range(size):
        edge = SILHOUETTE_EDGES[case, position]
        start, end = EDGE_START[edge], EDGE_END[edge]
        start_y = corners[cube, start, 1]
        start_x = corners[cube, start, 0]
        edges[0, position] = start_y
        edges[1, position] = 1.0 / (corners[cube, end, 1] - start_y)
        edges[2, position] = start_x
        edges[3, position] = corners[cube, end, 0] - start_x
    return size


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _hull_row(edges, size, row, stride, column_low, column_high):
    """First and last sampled column of a pixel row inside the hull bounded by the first ``size``
    :func:`_hull_edges` ``edges`` (last < first: none)."""
    y = row + 0.5
    x_low, x_high = np.inf, -np.inf
    for edge in range(size):
        fraction = (y - edges[0, edge]) * edges[1, edge]
        if fraction >= 0.0 and fraction <= 1.0:
            x = edges[2, edge] + fraction * edges[3, edge]
            x_low = min(x_low, x)
            x_high = max(x_high, x)
    if not np.isfinite(x_low):
        return 0, -1
    first = max(np.int64(np.ceil(x_low - 0.5)), column_low)
    last = min(np.int64(np.floor(x_high - 0.5)), column_high)
    if stride == 1:
        # Every column is sampled: two integer divisions per row spared.
        return first, last
    offset = stride // 2
    return first + (offset - first) % stride, last - (last - offset) % stride


@njit(cache=True, nogil=True, error_model="numpy")
def _ray_meets_cube(low, voxel, inverse_rays, pixel, voxel_size):
    """Slab test of pixel ``pixel``'s ray (component-wise inverse direction) against cube ``low[voxel]``.

    ``low`` holds the cubes' minimum corners relative to the camera centre.
    """
    t_near, t_far = -np.inf, np.inf
    for axis in range(3):
        inverse = inverse_rays[pixel, axis]
        t_low = low[voxel, axis] * inverse
        t_high = (low[voxel, axis] + voxel_size) * inverse
        # fmin / fmax ignore the NaN of 0 * inf (a ray parallel to a face, on its plane).
        t_near = np.fmax(t_near, np.fmin(t_low, t_high))
        t_far = np.fmin(t_far, np.fmax(t_low, t_high))
    return t_near <= t_far and t_far >= 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def raster_footprints(corners, cases, low, boxes, inverse_rays, visit, width, stride, voxel_size,
                      birth, nearest_birth, until, pixel_out, voxel_out):
    """Visit every pixel of the footprints of cubes ``visit``, in that order.

    With ``pixel_out`` empty this is the traversal pass: for each cube, ``until`` receives the
    largest ``nearest_birth`` over its pixels (0 when it has none), and then each of its pixels'
    ``nearest_birth`` is lowered to the cube's birth. Otherwise the (pixel, cube) pairs are
    written to ``pixel_out`` and ``voxel_out``.

    Parameters
    ----------
    corners : (n, 8, 2) float64
        Projected cube corners (hull rows), or shape (0, 8, 2) to use the ray test.
    cases : (n,) int64
        Each cube's :func:`silhouette_case` (hull rows), else unused.
    low : (n, 3) float64
        Cube minimum corners minus the camera centre (ray test), else unused.
    boxes : (n, 4) int64
        Inclusive sampled pixel ranges ``(col_low, row_low, col_high, row_high)`` to search.
    inverse_rays : (height * width, 3) float64
        Component-wise inverse of each pixel's world ray (ray test), else unused.
    visit : (m,) int64
        The cubes to visit, in traversal order.
    width, stride : int
    voxel_size : float
    birth : (n,) int32
    nearest_birth : (height * width,) int32
        Per pixel, the earliest birth among the cubes already visited on its ray; updated.
    until : (n,) int32
        Output of the traversal pass, for the cubes visited.
    pixel_out, voxel_out : (capacity,) int64
        Pair outputs, capacity at least the total area of the visited ``boxes``; empty for the pass.

    Returns
    -------
    int
        Number of pairs written (0 for the traversal pass).
    """
    by_rays = corners.shape[0] == 0
    emit = pixel_out.shape[0] > 0
    edges = np.empty((4, 6))
    count = 0
    for cube in visit:
        if by_rays:
            latest, count = _ray_cube(low, boxes, inverse_rays, cube, width, stride, voxel_size, birth[cube],
                                      nearest_birth, pixel_out, voxel_out, emit, count)
        else:
            size = _hull_edges(corners, cube, cases[cube], edges)
            latest, count = _hull_cube(edges, size, boxes, cube, width, stride, birth[cube], nearest_birth,
                                       pixel_out, voxel_out, emit, count)
        if not emit:
            until[cube] = latest
    return count


@njit(cache=True, nogil=True, error_model="numpy")
def _hull_cube(edges, size, boxes, cube, width, stride, own_birth, nearest_birth, pixel_out, voxel_out, emit,
               count):
    """:func:`raster_footprints` for one cube by hull rows; returns its ``until`` and the pairs written so far."""
    column_low, row_low, column_high, row_high = boxes[cube, 0], boxes[cube, 1], boxes[cube, 2], boxes[cube, 3]
    latest = np.int32(0)
    for row in range(row_low, row_high + 1, stride):
        first, last = _hull_row(edges, size, row, stride, column_low, column_high)
        base = row * width
        if emit:
            for pixel in range(base + first, base + last + 1, stride):
                pixel_out[count] = pixel
                voxel_out[count] = cube
                count += 1
        elif last < first:
            # No pixel; a slice would count a negative end from the image's end.
            continue
        elif stride == 1:
            # A contiguous run: its loop compiles to faster code than the strided one below.
            latest = max(latest, _lower_run(nearest_birth[base + first:base + last + 1], own_birth))
        else:
            latest = max(latest, _lower_run(nearest_birth[base + first:base + last + 1:stride], own_birth))
    return latest, count


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _lower_run(run, own_birth):
    """Lower every entry of ``run`` (pixels of one row) to at most ``own_birth``; returns its largest entry before."""
    latest = np.int32(0)
    for pixel in range(run.shape[0]):
        earliest = run[pixel]
        latest = max(latest, earliest)
        # Stored unconditionally: no branch to mispredict.
        run[pixel] = min(earliest, own_birth)
    return latest


@njit(cache=True, nogil=True, error_model="numpy")
def _ray_cube(low, boxes, inverse_rays, cube, width, stride, voxel_size, own_birth, nearest_birth,
              pixel_out, voxel_out, emit, count):
    """:func:`raster_footprints` for one cube by the ray test; returns its ``until`` and the pairs written so far."""
    column_low, row_low, column_high, row_high = boxes[cube, 0], boxes[cube, 1], boxes[cube, 2], boxes[cube, 3]
    latest = np.int32(0)
    for row in range(row_low, row_high + 1, stride):
        for pixel in range(row * width + column_low, row * width + column_high + 1, stride):
            if not _ray_meets_cube(low, cube, inverse_rays, pixel, voxel_size):
                continue
            if emit:
                pixel_out[count] = pixel
                voxel_out[count] = cube
                count += 1
            else:
                earliest = nearest_birth[pixel]
                latest = max(latest, earliest)
                nearest_birth[pixel] = min(earliest, own_birth)
    return latest, count
