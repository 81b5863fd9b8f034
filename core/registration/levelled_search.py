"""The levelled search: coarse poses of an as-built cloud that stand its ground on a level of the plan.

A photographed site is mostly ground. Its dominant plane is taken for the plan's bottom or a slab,
which fixes "up" and one height; the scale comes from the heights of the cloud's horizontal
surfaces matched to the plan's upward faces; yaw and plan position are then searched exhaustively
by correlating occupancy grids. :mod:`workface.core.registration.automatic` refines what this finds.
"""

from functools import cached_property

import numpy as np

from workface.core.progress import ProgressCallback, report
from workface.core.registration.alignment import MIN_POINTS_NEAR_PLAN
from workface.core.transforms import Similarity

#: The dominant plane must hold this fraction of the cloud to be taken for the ground.
MIN_GROUND_FRACTION = 0.2
#: Plane and height tolerance as a fraction of the cloud's spread (its own units).
LEVEL_TOLERANCE = 0.005
#: Scales further than this factor from the clouds' spread ratio are not tried.
SCALE_RANGE = 8.0
#: Yaw step (degrees), the most grid cells along a side, hypotheses kept for ICP.
YAW_STEP_DEG = 3.0
MAX_SEARCH_CELLS = 400
LEVELLED_HYPOTHESES = 6
#: Threads of each grid transform: the engine runs with two (as COLMAP does here).
FFT_WORKERS = 2


def levelled_hypotheses(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, target: np.ndarray,
                        voxel_size: float, estimate_scale: bool, seed: int,
                        progress: ProgressCallback | None,
                        scale_reference: np.ndarray | None = None) -> list[tuple[Similarity, float]]:
    """Coarse poses that put the cloud's dominant plane on a horizontal level of the plan.

    For each pairing of a plan level with that plane, and (with ``estimate_scale``) of a plan face
    height with a height of the cloud's horizontal surfaces above the plane, the yaw and the plan
    position are searched on voxel grids (:func:`_yaw_translation_search`).

    Parameters
    ----------
    points : (n, 3) float64
        As-built cloud in its own frame (metric unless ``estimate_scale``).
    vertices : (v, 3) float64, faces : (m, 3) int64
        As-planned surface in the BIM frame (z up).
    target : (t, 3) float64
        Samples of that surface.
    voxel_size : float
        Feature scale in the BIM frame: the grids' cell.
    scale_reference : (r, 3) float64, optional
        Samples of the surface whose spread, against the cloud's, centres the scales tried
        (:data:`SCALE_RANGE`); default ``target``.

    Returns
    -------
    list of (Similarity, float)
        The best :data:`LEVELLED_HYPOTHESES` poses (cloud to BIM frame), each with the plan level its
        ground was put on; none when the cloud has no dominant plane.
    """
    cloud = _levelled_cloud(points, seed)
    if cloud.fraction < MIN_GROUND_FRACTION:
        return []
    tolerance, level, levelled = cloud.tolerance, cloud.level, cloud.levelled
    ground_levels, face_levels = _plan_levels(vertices, faces)
    candidates = [(ground, 1.0) for ground in ground_levels]
    if estimate_scale:
        guess = spread(target if scale_reference is None else scale_reference) / cloud.spread
        candidates = _scale_candidates(ground_levels, face_levels, cloud.peaks, guess)
    top = float(vertices[:, 2].max())
    found = []
    for number, (ground, scale) in enumerate(candidates):
        report(progress, number / max(len(candidates), 1),
               f"alignment: levelled search {number + 1} of {len(candidates)} (scale {scale:.3g})")
        placed = levelled * scale + [0.0, 0.0, ground]
        objects = placed[(placed[:, 2] > ground + 3 * tolerance * scale) & (placed[:, 2] < top + voxel_size)]
        objects = _thinned(objects, voxel_size / 2)
        if len(objects) < MIN_POINTS_NEAR_PLAN:
            continue
        pre = Similarity(scale, np.eye(3), np.array([0.0, 0.0, ground])) @ level
        for score, horizontal in _yaw_translation_search(objects, target, ground, voxel_size):
            found.append((score, horizontal @ pre, ground))
    found.sort(key=lambda item: -item[0])
    return [(transform, ground) for _, transform, ground in found[:LEVELLED_HYPOTHESES]]


class _LevelledCloud:
    """What the levelled search takes of a cloud ``(n, 3)`` alone, the same whatever plan it is searched
    against: its spread, dominant plane (``normal``, ``offset``, the ``fraction`` of points on it), the
    rigid motion ``level`` that lays that plane on z = 0, the cloud so levelled, and the heights of its
    horizontal surfaces (``peaks``, :func:`_height_peaks`)."""

    def __init__(self, points: np.ndarray, seed: int):
        self.points = points
        self.spread = spread(points)
        self.tolerance = LEVEL_TOLERANCE * self.spread
        self.normal, self.offset, self.fraction = _dominant_plane(points, self.tolerance, seed)

    @cached_property
    def level(self) -> Similarity:
        return _levelling(self.normal, self.offset)

    @cached_property
    def levelled(self) -> np.ndarray:
        return self.level.apply(self.points)

    @cached_property
    def peaks(self) -> list[float]:
        return _height_peaks(_horizontal_heights(self.levelled, self.tolerance), self.tolerance)


#: The last cloud :func:`_levelled_cloud` levelled, with its seed: the plan-order registration searches one
#: cloud (the same array) against the whole plan and each of its built prefixes.
_LAST_LEVELLED: list[tuple[np.ndarray, int, _LevelledCloud]] = []


def _levelled_cloud(points: np.ndarray, seed: int) -> _LevelledCloud:
    """The :class:`_LevelledCloud` of ``points``, kept for the next search of the same array (which the
    registration never changes in place)."""
    for cached, cached_seed, cloud in tuple(_LAST_LEVELLED):
        if cached is points and cached_seed == seed:
            return cloud
    cloud = _LevelledCloud(points, seed)
    _LAST_LEVELLED[:] = [(points, seed, cloud)]
    return cloud


def ground_plane(points: np.ndarray, seed: int = 0) -> tuple[np.ndarray, float] | None:
    """The cloud's ground ``normal @ x + offset = 0`` in its own frame: a ``(3,) float64`` unit normal and
    the offset; None if it has no dominant plane.

    The ground is the dominant plane when it holds at least :data:`MIN_GROUND_FRACTION` of the
    ``(n, 3)`` points, as for the levelled search; the normal points to the side most points lie on.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    normal, offset, fraction = _dominant_plane(points, LEVEL_TOLERANCE * spread(points), seed)
    return (normal, offset) if fraction >= MIN_GROUND_FRACTION else None


def ground_tilt_deg(bim_from_cloud: Similarity, plane: tuple[np.ndarray, float]) -> float:
    """How far from horizontal a pose stands the cloud's ground ``plane`` (:func:`ground_plane`), degrees."""
    moved = bim_from_cloud.rotation @ plane[0]
    return float(np.degrees(np.arccos(np.clip(abs(moved[2]) / np.linalg.norm(moved), 0.0, 1.0))))


def ground_level(bim_from_cloud: Similarity, plane: tuple[np.ndarray, float], vertices: np.ndarray,
                 faces: np.ndarray) -> float:
    """The level of the plan (``(v, 3)`` vertices, ``(m, 3)`` faces) where a levelled pose stands the cloud's
    ground ``plane``: of the levels the levelled search puts the ground on, the nearest to where
    ``bim_from_cloud`` moves it."""
    normal, offset = plane
    height = bim_from_cloud.apply(-offset * normal)[0, 2]
    return min(_plan_levels(vertices, faces)[0], key=lambda level: abs(level - height))


def _dominant_plane(points: np.ndarray, tolerance: float, seed: int) -> tuple[np.ndarray, float, float]:
    """RANSAC plane ``normal @ x + offset = 0``, the normal towards the side most points lie on.

    Returns
    -------
    normal : (3,) float64, unit
    offset : float
    fraction : float
        Share of the points within ``tolerance`` of the plane.
    """
    import open3d as o3d

    rng = np.random.default_rng(seed)
    sample = points if len(points) <= 100_000 else points[rng.choice(len(points), 100_000, replace=False)]
    o3d.utility.random.seed(seed)
    plane, inliers = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sample)).segment_plane(tolerance, 3, 2000)
    # RANSAC keeps the first plane inside the band; a least-squares fit to its inliers levels better.
    on_plane = sample[np.asarray(inliers)]
    centroid = on_plane.mean(axis=0)
    normal = np.linalg.svd(on_plane - centroid, full_matrices=False)[2][2]
    offset = -float(normal @ centroid)
    heights = sample @ normal + offset
    # Objects stand on the ground: most points off the plane are above it.
    if (heights > 3 * tolerance).sum() < (heights < -3 * tolerance).sum():
        normal, offset = -normal, -offset
    return normal, offset, len(inliers) / len(sample)


def _levelling(normal: np.ndarray, offset: float) -> Similarity:
    """The rigid motion taking the plane ``normal @ x + offset = 0`` to ``z = 0``, ``normal`` to +z."""
    z = np.array([0.0, 0.0, 1.0])
    axis, cosine = np.cross(normal, z), float(normal @ z)
    if np.linalg.norm(axis) < 1e-12:
        rotation = np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rotation = np.eye(3) + skew + skew @ skew / (1.0 + cosine)
    return Similarity(1.0, rotation, np.array([0.0, 0.0, offset]))


def _plan_levels(vertices: np.ndarray, faces: np.ndarray) -> tuple[list[float], list[float]]:
    """Where the cloud's ground can be, and the heights of the plan's upward faces, metres.

    The ground is the plan's bottom, or a slab: a level whose upward faces cover at least half of
    the plan's footprint box. The tops of separate blocks are no ground: taking them for one
    would let a row of blocks match an upper course of the plan as well as the first.
    """
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    normals = np.cross(b - a, c - a)
    areas = 0.5 * np.linalg.norm(normals, axis=1)
    upward = normals[:, 2] > 0.99 * np.maximum(2 * areas, 1e-300)
    levels = np.round(a[upward, 2], 3)
    face_levels = sorted(set(levels.tolist()))
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    slabs = [z for z in face_levels if areas[upward][levels == z].sum() >= 0.5 * extent[0] * extent[1]]
    return sorted({round(float(vertices[:, 2].min()), 3), *slabs}), face_levels


def _horizontal_heights(levelled: np.ndarray, tolerance: float) -> np.ndarray:
    """``(k,) float64`` heights above the ground of the points on horizontal surfaces (levelled cloud)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(levelled)).voxel_down_sample(tolerance)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(20))
    normals, sampled = np.asarray(cloud.normals), np.asarray(cloud.points)
    return sampled[(np.abs(normals[:, 2]) > 0.95) & (sampled[:, 2] > 3 * tolerance), 2]


def _height_peaks(heights: np.ndarray, bin_width: float, count: int = 4) -> list[float]:
    """The ``count`` most populated heights (tops of things standing on the ground), cloud units."""
    if len(heights) == 0:
        return []
    histogram, edges = np.histogram(heights, np.arange(0.0, heights.max() + 2 * bin_width, bin_width))
    smooth = np.convolve(histogram, [0.25, 0.5, 0.25], mode="same")
    padded = np.concatenate([[-1.0], smooth, [-1.0]])
    maxima = [i for i in range(len(smooth))
              if smooth[i] > 0 and padded[i + 1] >= padded[i] and padded[i + 1] >= padded[i + 2]]
    peaks = []
    for i in sorted(maxima, key=lambda i: -smooth[i])[:count]:
        around = heights[(heights >= edges[max(i - 1, 0)]) & (heights < edges[min(i + 2, len(edges) - 1)])]
        peaks.append(float(np.median(around)))
    return peaks


def _scale_candidates(ground_levels: list[float], face_levels: list[float], peaks: list[float],
                      guess: float) -> list[tuple[float, float]]:
    """``(ground level, scale)`` pairs: a plan face ``h`` metres above the ground seen ``p`` units above the plane."""
    candidates = []
    for ground in ground_levels:
        for face in face_levels:
            for peak in peaks:
                scale = (face - ground) / peak
                if face > ground + 1e-3 and guess / SCALE_RANGE <= scale <= guess * SCALE_RANGE and not any(
                        g == ground and abs(np.log(scale / s)) < 0.02 for g, s in candidates):
                    candidates.append((ground, scale))
    return candidates


def _yaw_translation_search(objects: np.ndarray, target: np.ndarray, ground: float,
                            cell: float) -> list[tuple[float, Similarity]]:
    """Yaw and horizontal shift best laying ``objects`` onto ``target``, by correlating occupancy grids.

    Both clouds are levelled and at one scale, with z in the BIM frame, so only a rotation about z
    and a shift in x, y remain. For each yaw the grids' correlation (FFT) counts, for every shift,
    the occupied object cells landing on plan cells (``matched``), and sums over rectangles the
    occupied object cells landing in the plan's box (``inside``, :func:`_cells_in_box`).

    Parameters
    ----------
    objects : (n, 3) float64
        Cloud points above the ground, BIM scale and heights.
    target : (m, 3) float64
        Samples of the plan's surface.

    Returns
    -------
    list of (score, Similarity)
        The best shift of the best yaw, and of the best yaw more than 30 degrees from it
        (symmetric parts fit twice); score ``matched ** 2 / inside``.
    """
    from scipy import fft

    low = target.min(axis=0) - 2 * cell
    low[2] = ground
    target_shape = np.ceil((target.max(axis=0) + 2 * cell - low) / cell).astype(int)
    # Heights first: each height's plane is then one contiguous block for the transforms.
    target_grid = occupancy_grid(target[:, [2, 0, 1]], low[[2, 0, 1]], cell, target_shape[[2, 0, 1]])
    centre = np.array([*np.median(objects[:, :2], axis=0), 0.0])
    reach = float(np.max(np.linalg.norm(objects[:, :2] - centre[:2], axis=1))) + cell
    side = int(np.ceil(2 * reach / cell)) + 1
    if side > MAX_SEARCH_CELLS:
        return []
    # Padding past side + target cells only adds shifts at which the grids do not overlap; lengths
    # with small prime factors transform several times faster.
    shape = (fft.next_fast_len(side + target_shape[0], real=True), fft.next_fast_len(side + target_shape[1], real=True))
    target_spectrum = fft.rfft2(target_grid, s=shape, axes=(1, 2), workers=FFT_WORKERS)
    source_low = np.array([ground, -reach, -reach])
    by_yaw = []
    for yaw in np.radians(np.arange(0.0, 360.0, YAW_STEP_DEG)):
        rotation = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
        source_grid = occupancy_grid(((objects - centre) @ rotation.T)[:, [2, 0, 1]], source_low, cell,
                                     (target_shape[2], side, side))
        source_spectrum = fft.rfft2(source_grid[:, ::-1, ::-1], s=shape, axes=(1, 2), workers=FFT_WORKERS)
        # Both are counts of cells: rounded, they are exact, and the best shift does not depend on the
        # transforms' rounding errors.
        matched = np.rint(fft.irfft2(np.einsum("zij,zij->ij", target_spectrum, source_spectrum), s=shape,
                                     workers=FFT_WORKERS)).astype(np.float64)
        inside = _cells_in_box(source_grid.sum(axis=0), target_shape[:2], shape)
        score = matched ** 2 / np.maximum(inside, 1.0)
        best = np.unravel_index(np.argmax(score), score.shape)
        # Source cell v lands on target cell v + best - (side - 1).
        shift = (np.array(best) - (side - 1)) * cell + low[:2] - source_low[1:]
        translation = np.array([shift[0], shift[1], 0.0]) - rotation @ centre
        by_yaw.append((float(score[best]), yaw, Similarity(1.0, rotation, translation)))
    by_yaw.sort(key=lambda item: -item[0])
    first = by_yaw[0]
    second = next((item for item in by_yaw if abs(np.angle(np.exp(1j * (item[1] - first[1])))) > np.radians(30)), None)
    return [(score, transform) for score, _, transform in ([first] + ([second] if second else []))]


def _cells_in_box(columns: np.ndarray, box: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``shape`` float64: for each shift of :func:`_yaw_translation_search`'s correlation, how many of the
    source's occupied cells (``columns``, ``(side, side)`` counts per column) land in the plan's
    ``box`` ``(2,)`` of cells; exact, by sums over rectangles of the counts' integral image.

    Shift ``b`` lays source column ``v`` on plan column ``v + b - (side - 1)``.
    """
    side = columns.shape[0]
    integral = np.zeros((side + 1, side + 1), dtype=np.int64)
    integral[1:, 1:] = columns.astype(np.int64).cumsum(axis=0).cumsum(axis=1)
    first = [np.clip(side - 1 - np.arange(length), 0, side) for length in shape]
    last = [np.clip(side - 1 - np.arange(length) + size, 0, side) for length, size in zip(shape, box)]
    return (integral[np.ix_(last[0], last[1])] - integral[np.ix_(first[0], last[1])]
            - integral[np.ix_(last[0], first[1])] + integral[np.ix_(first[0], first[1])]).astype(np.float64)


def _thinned(points: np.ndarray, spacing: float) -> np.ndarray:
    """One point per ``spacing`` voxel: the grids only need occupancy, and the yaw loop gets faster."""
    return np.unique(np.floor(points / spacing), axis=0) * spacing + spacing / 2


def occupancy_grid(points: np.ndarray, low: np.ndarray, cell: float, shape, dtype=np.float32) -> np.ndarray:
    """``shape`` grid of ``dtype`` (float32 unless told), 1 where a point falls, origin ``low``, cubic cells of
    side ``cell``."""
    index = np.floor((points - low) / cell).astype(np.int64)
    keep = np.all((index >= 0) & (index < np.asarray(shape)), axis=1)
    grid = np.zeros(shape, dtype=dtype)
    grid[tuple(index[keep].T)] = 1
    return grid


def spread(points: np.ndarray) -> float:
    """RMS distance to the centroid: a scale measure robust enough for a first scale guess."""
    return float(np.sqrt(((points - np.median(points, axis=0)) ** 2).sum(axis=1).mean()))
