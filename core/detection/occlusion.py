"""Pixels hidden by unplanned objects: the paper's failure case, handled (beyond §3.4.2).

The paper assumes no unplanned occlusion: every voxel that the as-planned model does not
block is expected to hold as-built points. A spotlight leg standing in front of the bricks
breaks that assumption (Table 2, step 19 found instead of 23): the bricks behind it get no
points and their voxels are labelled empty.

An unplanned occluder shows itself in the as-built cloud. Its points are far from every
planned surface and, seen from an image's camera, nearer than the first planned surface
along their line of sight (nothing planned lies in front of them there). For each image,
such points are projected and splatted as discs of ``splat_radius`` metres, which closes the
gaps between sparse points and covers the occluder's silhouette. The engine then treats the
masked pixels as already covered in that image: a voxel whose footprint lies entirely in the
mask is blocked for that image and may still be visible in another one.

Points of built elements lie on the plan and are never unplanned, whatever the step; ground
and props behind the plan are not in front of it and mask nothing; isolated outliers are
dropped by a neighbour count.

Frames: points and cameras are world (model) coordinates; ray casting runs in a frame shifted
to the plan's centre because Open3D casts rays in float32.
"""

from collections.abc import Sequence

import cv2
import numpy as np
import open3d as o3d

from workface.core.cameras.camera import Camera
from workface.core.planned import PlannedElement, merged_surface
from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError

#: Default margin, in voxel widths, by which an occluder point must clear the plan.
MARGIN_VOXELS = 2.0
#: Default number of other unplanned points within ``2 * margin`` that an occluder point needs.
MIN_NEIGHBOURS = 8
#: Default disc radius, in voxel widths, splatted around each occluder point. More than one
#: voxel so that a voxel half hidden at the silhouette's edge is hidden entirely.
SPLAT_VOXELS = 1.5
#: Images in which an occlusion-aware voxel must be unblocked to count as visible: multi-view
#: stereo reconstructs a surface only from two views or more, so a voxel that one image alone
#: sees (the others being hidden by an occluder) gets no points and would be labelled empty.
MIN_VIEWS = 2


class PlannedSurface:
    """Every element of the plan (all steps) in one ray-casting scene."""

    def __init__(self, elements: Sequence[PlannedElement]):
        with_faces = [element for element in elements if len(element.faces)]
        if not with_faces:
            raise WorkfaceError("the plan has no element geometry to test occlusions against")
        vertices, faces = merged_surface(with_faces)
        self.origin = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor((vertices - self.origin).astype(np.float32)),
                                 o3d.core.Tensor(faces.astype(np.uint32)))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """``(n,) float64`` unsigned distance of ``(n, 3)`` world points to the nearest planned surface."""
        query = o3d.core.Tensor((np.asarray(points, dtype=np.float64) - self.origin).astype(np.float32))
        return self.scene.compute_distance(query).numpy().astype(np.float64)

    def first_hit(self, eye: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """``(n,) float64`` distance from ``eye`` (3,) to the first planned surface along ``(n, 3)``
        unit world directions; inf where the ray meets nothing planned."""
        rays = np.hstack([np.broadcast_to(eye - self.origin, directions.shape), directions]).astype(np.float32)
        return self.scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)


def unplanned_points(surface: PlannedSurface, cloud: np.ndarray, margin: float,
                     min_neighbours: int = MIN_NEIGHBOURS) -> np.ndarray:
    """``(n,) bool``: which cloud points belong to something unplanned.

    A point is unplanned when it is farther than ``margin`` from every planned surface and
    has at least ``min_neighbours`` other such points within ``2 * margin`` (an object's
    surface is dense, uniform outliers are not).

    Parameters
    ----------
    surface : PlannedSurface
    cloud : (n, 3) float64
    margin : float
    min_neighbours : int
    """
    # SciPy's spatial package takes a quarter of a second to load: only the occlusion-aware option needs it.
    from scipy.spatial import cKDTree

    unplanned = np.zeros(len(cloud), dtype=bool)
    far = np.flatnonzero(surface.distance(cloud) > margin)
    if len(far) <= min_neighbours:
        return unplanned
    # The k-th neighbour's distance, not a ball count: dense ground patches would make balls slow.
    distance, _ = cKDTree(cloud[far]).query(cloud[far], k=min_neighbours + 1, distance_upper_bound=2.0 * margin)
    unplanned[far[np.isfinite(distance[:, -1])]] = True
    return unplanned


def in_front_of_plan(camera: Camera, surface: PlannedSurface, points: np.ndarray, margin: float) -> np.ndarray:
    """``(n,) bool``: points seen by ``camera`` nearer than the first planned surface on their line of
    sight by more than ``margin`` (rays that meet nothing planned have nothing to hide).

    Parameters
    ----------
    camera : Camera
    surface : PlannedSurface
    points : (n, 3) float64
    margin : float
    """
    pixels, depth = camera.project(points)
    result = (depth > 0) & camera.in_image(pixels)
    offset = points[result] - camera.centre_world
    reach = np.linalg.norm(offset, axis=1)
    planned_reach = surface.first_hit(camera.centre_world, offset / reach[:, None])
    result[result] = np.isfinite(planned_reach) & (reach < planned_reach - margin)
    return result


def views_seeing(cameras: Sequence[Camera], surface: PlannedSurface, points: np.ndarray,
                 tolerance: float) -> np.ndarray:
    """``(n,) int64``: how many cameras see each point, unhidden by ``surface`` (within ``tolerance`` metres).

    Multi-view stereo only reconstructs surfaces seen from at least two images; this count
    lets a synthetic cloud imitate that.

    Parameters
    ----------
    cameras : sequence of Camera
    surface : PlannedSurface
        What hides points (e.g. the built elements and the occluders).
    points : (n, 3) float64
    tolerance : float
    """
    count = np.zeros(len(points), dtype=np.int64)
    for camera in cameras:
        pixels, depth = camera.project(points)
        seen = (depth > 0) & camera.in_image(pixels)
        offset = points[seen] - camera.centre_world
        reach = np.linalg.norm(offset, axis=1)
        seen[seen] = surface.first_hit(camera.centre_world, offset / reach[:, None]) > reach - tolerance
        count += seen
    return count


def sampled_shape(camera: Camera, stride: int) -> tuple[int, int]:
    """``(H', W')``: rows and columns of the pixels a stride samples (index ``stride // 2`` modulo ``stride``),
    as in :mod:`workface.core.detection.visibility`."""
    offset = stride // 2
    return (camera.height - offset + stride - 1) // stride, (camera.width - offset + stride - 1) // stride


def occlusion_mask(camera: Camera, points: np.ndarray, splat_radius: float, stride: int = 1) -> np.ndarray:
    """The sampled pixels of one image covered by discs around occluder points.

    Parameters
    ----------
    camera : Camera
    points : (m, 3) float64
        Unplanned points in front of the plan in this image (see :func:`unplanned_points`,
        :func:`in_front_of_plan`).
    splat_radius : float
        Radius in metres of the disc each point covers.
    stride : int

    Returns
    -------
    (H', W') bool
        ``mask[r, c]`` is pixel ``(row, col) = (stride * r + stride // 2, stride * c + stride // 2)``.
    """
    shape = sampled_shape(camera, stride)
    mask = np.zeros(shape, dtype=np.uint8)
    pixels, depth = camera.project(points)
    inside = (depth > 0) & camera.in_image(pixels)
    pixels, depth = pixels[inside], depth[inside]
    centre_offset = stride // 2 + 0.5
    column = np.clip(np.rint((pixels[:, 0] - centre_offset) / stride).astype(np.int64), 0, shape[1] - 1)
    row = np.clip(np.rint((pixels[:, 1] - centre_offset) / stride).astype(np.int64), 0, shape[0] - 1)
    # Disc radius in sampled pixels; points are grouped by rounded radius, one dilation per group.
    radius = np.rint(float(np.mean(camera.focal_lengths)) * splat_radius / (depth * stride)).astype(np.int64)
    for value in np.unique(radius):
        group = radius == value
        seeds = np.zeros(shape, dtype=np.uint8)
        seeds[row[group], column[group]] = 1
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(value) + 1, 2 * int(value) + 1))
        mask |= cv2.dilate(seeds, disc)
    return mask.astype(bool)


def unplanned_occlusion_masks(elements: Sequence[PlannedElement], cameras: Sequence[Camera], cloud: np.ndarray,
                              voxel_size: float, margin: float | None = None, splat_radius: float | None = None,
                              pixel_stride: int = 1, min_neighbours: int = MIN_NEIGHBOURS,
                              progress: ProgressCallback | None = None) -> list[np.ndarray]:
    """Per image, the pixels where something unplanned stands in front of the plan.

    Parameters
    ----------
    elements : sequence of PlannedElement
        The whole plan (all steps).
    cameras : sequence of Camera
    cloud : (n, 3) float64
        As-built points in the model frame.
    voxel_size : float
        Voxel width; sets the defaults of ``margin`` and ``splat_radius``.
    margin : float, optional
        Metres by which an occluder point must clear the plan (default ``MARGIN_VOXELS * voxel_size``).
    splat_radius : float, optional
        Metres of disc per point (default ``SPLAT_VOXELS * voxel_size``), at least the
        cloud's point spacing so the discs join up over the occluder.
    pixel_stride : int
        Masks are given on the pixels the visibility pass samples with this stride.
    min_neighbours : int
    progress : ProgressCallback, optional

    Returns
    -------
    list of (H', W') bool
        One mask per camera (see :func:`occlusion_mask` for the pixel layout).
    """
    margin = MARGIN_VOXELS * voxel_size if margin is None else float(margin)
    splat_radius = SPLAT_VOXELS * voxel_size if splat_radius is None else float(splat_radius)
    if margin <= 0 or splat_radius <= 0:
        raise WorkfaceError(f"occlusion margin and splat radius must be positive, got {margin} and {splat_radius}")
    report(progress, 0.0, "finding unplanned points")
    surface = PlannedSurface(elements)
    cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
    # Ray casting is cheap: the costlier plan-distance and neighbour tests only see points in front somewhere.
    in_front = np.zeros((len(cameras), len(cloud)), dtype=bool)
    for index, camera in enumerate(cameras):
        in_front[index] = in_front_of_plan(camera, surface, cloud, margin)
    candidates = np.flatnonzero(in_front.any(axis=0))
    unplanned = candidates[unplanned_points(surface, cloud[candidates], margin, min_neighbours)]
    masks = []
    for index, camera in enumerate(cameras):
        report(progress, (index + 1) / (len(cameras) + 1), f"occlusion mask of image {index + 1}/{len(cameras)}")
        seen = unplanned[in_front[index, unplanned]]
        masks.append(occlusion_mask(camera, cloud[seen], splat_radius, pixel_stride))
    return masks


def covered_pixel_ids(mask: np.ndarray, camera: Camera, stride: int) -> np.ndarray:
    """``(p,) int64`` row-major full-image pixel ids ``row * width + col`` of the masked sampled pixels.

    Parameters
    ----------
    mask : (H', W') bool
        From :func:`occlusion_mask` with the same ``stride``.
    camera : Camera
    stride : int
    """
    rows, columns = np.nonzero(mask)
    offset = stride // 2
    return (stride * rows + offset) * camera.width + stride * columns + offset
