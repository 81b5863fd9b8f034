"""Fusing the point sets of several stereo pairs with a multi-view consistency check.

Every pair's points are rendered into depth maps of the pair's two cameras (a z-buffer on a
grid ``DEPTH_MAP_STRIDE`` times coarser than the image). A point of pair *a* counts as
supported by pair *b* when, in one of *b*'s cameras, it projects onto a depth that agrees with
its own within a relative tolerance, and as seen through by *b* when a camera of *b* looks past
it at a surface clearly farther away. A point is kept when another pair supports it and at most
one other pair sees through it, or with known poses no more pairs than support it: this removes
SGBM's mismatches, which different pairs do not repeat, and its foreground fattening at
silhouettes. (With exact poses a pair that sees through a point many pairs confirm has most
likely mismatched there itself; with SfM's poses it may be the confirming pairs' pose error.)

A point no other pair supports is kept when its own match was well-posed: the image changes
along the epipolar line there (:func:`workface.core.reconstruction.sgbm.epipolar_texture`), and the
pair's rays meet at the point at an angle wide enough for a depth to need no averaging. For
such a point only cameras that face its surface are asked whether they see through it: one that
sees the surface edge-on or from behind puts the point on the surface's silhouette, where a
pixel of rounding lands on the background. This keeps the faces only two cameras see (a wall's
end face, which no other pair can confirm) and still drops the phantoms a rule without the
texture test would keep: on the foundation renders a pair matches the horizon, at the cameras'
height and so parallel to the baseline, at any depth within the search range, and those points
would lift unbuilt units of the upper courses to P 0.9. Supported points face the see-through
test of every camera, those behind their surface too: exempted like the unsupported ones, half
as many points again survive on a stereo tripod set, and its registration misses the 2 cm RMSE
gate. Where the image is flat along the epipolar line (a clear sky) no point is kept at all,
since the pairs' fill-ins there agree.

Each kept point moves to the mean of its own and its supporters' estimates along the supporting
camera's ray (pairs with different baselines err differently, so the mean is closer to the
surface), and the kept points are averaged per small voxel. With known poses a merged point that
has few others within a few pixels of it is dropped (:func:`isolated_points`): what the rules
above let through beside a surface is a point or two where the surface has dozens.

``pycolmap.stereo_fusion`` would need COLMAP's dense workspace (undistorted images, depth *and*
normal maps per image, patch-match configuration) and does not average across pairs; it is used
on the CUDA path, where patch-match writes that workspace.
"""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.progress import ProgressCallback, report
from workface.core.reconstruction.sgbm import PairCloud
from workface.interruptible_wait import result_of

#: Depth maps for the consistency check are this many times coarser than the images.
DEPTH_MAP_STRIDE = 1
#: Pairs checked at a time (:func:`consistent_points`), one per core.
CONSISTENCY_WORKERS = 2
#: Depth agreement between pairs, as a fraction of the depth. Loose on purpose: each pair's SGBM
#: depths carry their own bias of a few millimetres (a few tenths of a pixel of disparity) and
#: err by pixels at grazing angles, and averaging a point with the other pairs' estimates cancels
#: part of that; mismatches (background matched as foreground) miss by far more. No looser than
#: that: at 2 % the unbuilt units of the foundation renders stay below P 0.11.
RELATIVE_TOLERANCE = 0.02
#: Below this cosine between a point's normal and the ray to a camera (73 degrees off the normal)
#: the camera sees the point's surface edge-on or from behind and cannot see through it.
MIN_FACING = 0.3
#: Epipolar texture, (grey levels per pixel)^2, above which a point no other pair agrees with is
#: kept on its own pair's match. The horizon of the foundation renders lies below it, and so does
#: sensor noise of sigma = 3 grey levels (0.19 sigma^2 = 1.7 after the Sobel filter). Not higher:
#: what it keeps lies mostly on faces only two cameras see, and twice the bar costs dense coverage.
MIN_EPIPOLAR_TEXTURE = 2.0
#: Narrowest angle (degrees) between a pair's two rays at a point that is kept without support.
MIN_UNSUPPORTED_ANGLE = 6.0
#: Epipolar texture below which no point is kept, confirmed or not: the image is flat along the
#: epipolar line there (a clear sky, a clipped highlight), and SGBM's smoothness fills it with the
#: disparities of its edges, alike in every pair, so the pairs confirm each other. On the
#: foundation's step-2 render such points hang in the air before the upper courses (38 % of the
#: confirmed points there are below it) and would lift an unbuilt unit to P 0.43; of the confirmed
#: points within 1 cm of a placed unit none is below it, there or on cmu_corner. Sensor noise
#: alone (sigma = 3 grey levels) gives 1.7. The flat points still take part in the consistency
#: check: dropping them before it costs cmu_corner's coverage a few voxels.
MIN_KEPT_TEXTURE = 0.1
#: Default merge voxel as a fraction of the median depth.
MERGE_VOXEL_PER_DEPTH = 0.0013
#: A merged point with fewer other points than this within :data:`ISOLATION_RADIUS_PX` pixel
#: footprints of it is dropped, where the fusion is asked to (known poses). On the bench's flush
#: wall a merged point has a median of 60 others within that radius (a quarter of them fewer than
#: 46; rows upsampled 1.5 times, merged per 4 mm at 3 m), while the false occupied voxels beside
#: the wall's ends and above its top hold one or two points each: the drop halves the wall's false
#: occupied voxels and takes most of cmu_corner's stray ones, for about a voxel of coverage in a
#: hundred. The radius is in pixels because one fixed in metres suits one image size only: at
#: cmu_corner's 640 x 480 a pixel is 6 mm wide at 3 m.
ISOLATION_NEIGHBOURS = 12
ISOLATION_RADIUS_PX = 4.0


def depth_map(camera: Camera, points_world: np.ndarray, stride: int = DEPTH_MAP_STRIDE,
              relative_tolerance: float = RELATIVE_TOLERANCE) -> np.ndarray:
    """Depth of ``(n, 3)`` points per cell of a ``stride``-coarse pixel grid of ``camera``.

    A cell holds the mean depth of its points, or, where they spread over more than the
    tolerance (a depth edge), the nearest one: the minimum alone would bias every depth towards
    the camera.

    Returns
    -------
    (ceil(height / stride), ceil(width / stride)) float64, +inf where no point falls.
    """
    _, cells, depth = _projection(camera, points_world, stride)
    shape = _grid_shape(camera, stride)
    size = shape[0] * shape[1]
    counts = np.bincount(cells, minlength=size)
    mean = np.bincount(cells, weights=depth, minlength=size) / np.maximum(counts, 1)
    nearest = np.full(size, np.inf)
    farthest = np.full(size, -np.inf)
    np.minimum.at(nearest, cells, depth)
    np.maximum.at(farthest, cells, depth)
    edge = farthest - nearest > relative_tolerance * nearest
    grid = np.where(edge, nearest, mean)
    grid[counts == 0] = np.inf
    return grid.reshape(shape)


def _grid_shape(camera: Camera, stride: int) -> tuple[int, int]:
    """Rows and columns of the ``stride``-coarse pixel grid of ``camera``."""
    return -(-camera.height // stride), -(-camera.width // stride)


def _projection(camera: Camera, points_world: np.ndarray, stride: int = DEPTH_MAP_STRIDE):
    """Which ``(n,) bool`` points fall in the image, their flat cells of the ``stride``-coarse grid
    (:func:`_grid_shape`, row by row) and their depths."""
    pixels, depth = camera.project(points_world)
    inside = (depth > 0) & camera.in_image(pixels)
    # Pixels inside the image are not negative, so truncating them is taking their floor.
    cells = pixels[inside].astype(np.int64) // stride
    return inside, cells[:, 1] * _grid_shape(camera, stride)[1] + cells[:, 0], depth[inside]


class _PairView:
    """One pair cloud as one camera sees it: which points fall in its image (``index``, ``(k,) int64``), at
    which cells of its ``stride``-coarse depth grid (``cells``, flat) and at what depths (``depth``)."""

    def __init__(self, cloud: PairCloud, camera: Camera, stride: int):
        inside, self.cells, self.depth = _projection(camera, cloud.points, stride)
        self.index = np.flatnonzero(inside)


def consistent_points(clouds: list[PairCloud], cameras: list[Camera], relative_tolerance: float = RELATIVE_TOLERANCE,
                      stride: int = DEPTH_MAP_STRIDE, progress: ProgressCallback | None = None
                      ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Check every pair cloud against the others.

    Returns
    -------
    For each cloud: ``support (n,) int`` (how many *other* pairs agree with each point within
    ``relative_tolerance`` of its depth), ``violations (n,) int`` (how many other pairs see
    *through* it: a camera of theirs looks past the point at a surface clearly farther away,
    which a real surface would have hidden), ``facing_violations (n,) int`` (the same, counting
    only cameras that face the point's surface), ``refined (n, 3) float64`` (each point averaged
    with the agreeing estimates).
    """
    maps = {}
    for index, cloud in enumerate(clouds):
        for camera_index in (cloud.left_index, cloud.right_index):
            maps[index, camera_index] = depth_map(cameras[camera_index], cloud.points, stride,
                                                  relative_tolerance).ravel()
    # Each pair is checked on its own (numpy releases the GIL in its array loops; 2 cores).
    pool = ThreadPoolExecutor(max_workers=CONSISTENCY_WORKERS)
    try:
        checks = [pool.submit(_checked_against_others, index, clouds, cameras, maps, relative_tolerance, stride)
                  for index in range(len(clouds))]
        results = []
        for check in checks:
            results.append(result_of(check))
            report(progress, len(results) / len(clouds), f"fusion: checked pair {len(results)} of {len(clouds)}")
        return results
    finally:
        # A cancelled fusion (the progress callback raised) waits for the pairs being checked only.
        pool.shutdown(cancel_futures=True)


def _checked_against_others(index: int, clouds: list[PairCloud], cameras: list[Camera],
                            maps: dict[tuple[int, int], np.ndarray], relative_tolerance: float,
                            stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`consistent_points`' answer for ``clouds[index]``, given every pair's flat depth ``maps`` by
    (pair, camera)."""
    cloud = clouds[index]
    count = len(cloud.points)
    support = np.zeros(count, dtype=np.int64)
    violations = np.zeros(count, dtype=np.int64)
    facing_violations = np.zeros(count, dtype=np.int64)
    # One row per coordinate: taking from and adding into a 1-D array at an index is several times
    # faster than into the rows of an (n, 3) one, and gives the same sums.
    coordinates = cloud.points.T.copy()
    position_sum = coordinates.copy()
    estimates = np.ones(count)
    views: dict[int, _PairView] = {}
    for other_index, other in enumerate(clouds):
        if other_index == index:
            continue
        agrees = np.zeros(count, dtype=bool)
        sees_through = np.zeros(count, dtype=bool)
        faced_through = np.zeros(count, dtype=bool)
        for camera_index in (other.left_index, other.right_index):
            camera = cameras[camera_index]
            if camera_index not in views:
                views[camera_index] = _PairView(cloud, camera, stride)
            view = views[camera_index]
            reference = maps[other_index, camera_index][view.cells]
            close = np.abs(reference - view.depth) <= relative_tolerance * view.depth
            where = view.index[close]
            # The other pair's estimate: the same ray from this camera, at the other pair's depth.
            ratio = reference[close] / view.depth[close]
            for axis, centre in enumerate(camera.centre_world):
                position_sum[axis, where] += centre + (coordinates[axis, where] - centre) * ratio
            estimates[where] += 1
            agrees[where] = True
            beyond = view.index[np.isfinite(reference) & (reference > (1.0 + relative_tolerance) * view.depth)]
            sees_through[beyond] = True
            faced_through[beyond[faces_camera(cloud.points[beyond], cloud.normals[beyond], camera)]] = True
        support += agrees
        violations += sees_through & ~agrees
        facing_violations += faced_through & ~agrees
    return support, violations, facing_violations, (position_sum / estimates).T


def faces_camera(points: np.ndarray, normals: np.ndarray, camera: Camera, min_facing: float = MIN_FACING) -> np.ndarray:
    """``(n,) bool``: the surface at ``(n, 3)`` points with ``(n, 3)`` unit normals faces ``camera``."""
    to_camera = camera.centre_world - points
    cosine = np.einsum("ij,ij->i", normals, to_camera) / np.maximum(np.linalg.norm(to_camera, axis=1), 1e-12)
    return cosine >= min_facing


def triangulation_angle(cloud: PairCloud, cameras: list[Camera]) -> np.ndarray:
    """``(n,) float64`` angle (radians) between the rays of the pair's two cameras at each point."""
    to_left = cameras[cloud.left_index].centre_world - cloud.points
    to_right = cameras[cloud.right_index].centre_world - cloud.points
    cosine = np.einsum("ij,ij->i", to_left, to_right) / np.maximum(
        np.linalg.norm(to_left, axis=1) * np.linalg.norm(to_right, axis=1), 1e-12)
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def fuse_pair_clouds(clouds: list[PairCloud], cameras: list[Camera], min_support: int = 1, max_violations: int = 1,
                     min_texture: float = MIN_EPIPOLAR_TEXTURE, min_kept_texture: float = MIN_KEPT_TEXTURE,
                     outvoting: bool = True,
                     relative_tolerance: float = RELATIVE_TOLERANCE, stride: int = DEPTH_MAP_STRIDE,
                     merge_voxel: float | None = None, drop_isolated: bool = False,
                     progress: ProgressCallback | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keep the points other pairs agree with or whose match was well-posed; refine and merge them per voxel.

    Parameters
    ----------
    clouds : list[PairCloud]
    cameras : list[Camera]
        The cameras the clouds' indices refer to.
    min_support : int
        Other pairs that must agree; lowered to what is possible when there are few pairs.
    max_violations : int
        Other pairs that may see through a point (SGBM's foreground fattening at silhouettes
        puts points where other views see the background); for a point kept without support,
        through a camera facing its surface.
    min_texture : float
        Epipolar texture (:attr:`PairCloud.epipolar_texture`) above which a point is kept
        without support (where its pair's rays meet at :data:`MIN_UNSUPPORTED_ANGLE` or more).
    min_kept_texture : float
        Epipolar texture below which no point is kept (:data:`MIN_KEPT_TEXTURE`).
    outvoting : bool
        A supported point may be seen through by as many other pairs as support it, when that is
        more than ``max_violations`` (for known poses).
    relative_tolerance : float
        Depth agreement, as a fraction of the depth.
    stride : int
        Depth maps for the check are this many times coarser than the images.
    merge_voxel : float, optional
        Points within one voxel of this size are averaged into one; default 0.0013 times the
        median depth (4 mm at 3 m), so that it also suits SfM models of unknown scale.
    drop_isolated : bool
        Drop the merged points :func:`isolated_points` finds.

    Returns
    -------
    points : (n, 3) float64
    colors : (n, 3) float64
    normals : (n, 3) float64
        Unit normals facing the cameras.
    """
    min_support = min(min_support, len(clouds) - 1)
    checked = consistent_points(clouds, cameras, relative_tolerance, stride, progress)
    points, colors, normals = [], [], []
    for cloud, (support, violations, facing_violations, refined) in zip(clouds, checked):
        well_posed = ((cloud.epipolar_texture >= min_texture)
                      & (triangulation_angle(cloud, cameras) >= np.radians(MIN_UNSUPPORTED_ANGLE)))
        supported = support >= min_support
        allowed = np.maximum(support, max_violations) if outvoting else max_violations
        keep = (((supported & (violations <= allowed))
                 | (~supported & well_posed & (facing_violations <= max_violations)))
                & (cloud.epipolar_texture >= min_kept_texture))
        points.append(refined[keep])
        colors.append(cloud.colors[keep])
        normals.append(cloud.normals[keep])
    if not points:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))
    points = np.concatenate(points)
    if merge_voxel is None:
        merge_voxel = MERGE_VOXEL_PER_DEPTH * _median_depth(clouds, cameras)
    points, colors, normals = voxel_average(points, merge_voxel,
                                            np.concatenate(colors), np.concatenate(normals))
    if drop_isolated:
        kept = ~isolated_points(points, cameras)
        points, colors, normals = points[kept], colors[kept], normals[kept]
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    return points, colors, normals / np.where(lengths > 0, lengths, 1.0)


def isolated_points(points: np.ndarray, cameras: list[Camera], radius_px: float = ISOLATION_RADIUS_PX,
                    min_neighbours: int = ISOLATION_NEIGHBOURS) -> np.ndarray:
    """``(n,) bool``: the ``(n, 3)`` points with fewer than ``min_neighbours`` others within ``radius_px`` pixels.

    A point's pixel is its footprint in the nearest camera at the sharpest focal length (its
    distance from that camera's centre over the focal length), so the radius suits every image
    size and depth.
    """
    from scipy.spatial import cKDTree

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    distance = np.full(len(points), np.inf)
    for camera in cameras:
        distance = np.minimum(distance, np.linalg.norm(points - camera.centre_world, axis=1))
    focal = max(max(camera.focal_lengths) for camera in cameras)
    # The counts include the point itself.
    counts = cKDTree(points).query_ball_point(points, radius_px * distance / focal, return_length=True, workers=-1)
    return counts <= min_neighbours


def _median_depth(clouds: list[PairCloud], cameras: list[Camera]) -> float:
    depths = [cameras[c.left_index].project(c.points[::97])[1] for c in clouds if len(c.points)]
    return float(np.median(np.concatenate(depths))) if depths else 1.0


def voxel_average(points: np.ndarray, voxel: float, *attributes: np.ndarray) -> tuple[np.ndarray, ...]:
    """Average ``(n, 3)`` points (and each ``(n, k)`` attribute) over the cells of a grid of size ``voxel``."""
    if len(points) == 0:
        return (points, *attributes)
    cells = np.floor(points / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    extent = cells.max(axis=0) + 1
    # One integer key per cell: sorting a 1-D array is far faster than np.unique(axis=0).
    keys = (cells[:, 0] * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)

    def mean(values: np.ndarray) -> np.ndarray:
        return np.column_stack([np.bincount(inverse, weights=column, minlength=len(counts))
                                for column in values.T]) / counts[:, None]

    return (mean(points), *(mean(a) for a in attributes))


def oriented_normals_from_cameras(points: np.ndarray, cameras: list[Camera], neighbours: int = 12) -> np.ndarray:
    """``(n, 3)`` unit normals of a sparse cloud from its nearest neighbours, facing the nearest camera."""
    import open3d as o3d

    if len(points) == 0:
        return np.zeros((0, 3))
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(neighbours))
    normals = np.asarray(cloud.normals).copy()
    centres = np.array([camera.centre_world for camera in cameras])
    nearest = centres[np.argmin(((points[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)]
    flip = np.einsum("ij,ij->i", normals, nearest - points) < 0
    normals[flip] *= -1
    return normals
