"""Blocked voxels, per image, for every step at once (paper §3.4.1).

The paper traverses the voxels of ``V_k`` by increasing distance ``d_ij`` from the camera
centre of image i (eq. 2) and labels a voxel blocked when the pixels it reprojects to are
already taken by nearer voxels, when it is farther than the distance threshold, and (as for
the ZED set-up) when it is too near. Definitions used here, by the fast path and by the
per-step transcription in the tests alike:

Footprint
    The footprint ``F_i(v)`` of voxel v in image i is the set of image pixels whose viewing
    ray (through the pixel centre, lens distortion removed as COLMAP does) meets the closed
    cube of v. For a camera without distortion this is exactly the set of pixel centres inside
    the convex hull of the 8 projected cube corners, i.e. the reference implementation's
    convex-hull fill. Pixels are searched in the bounding box of the projected corners, grown
    by one pixel when the camera has distortion (distortion bends the cube's edges). A voxel
    with a corner at or behind the camera plane has no footprint (it is behind the camera).
Covered
    v is covered in image i at step k if every pixel of ``F_i(v)`` is in the footprint of a
    voxel u of ``V_k`` that comes earlier in the traversal (``d_iu < d_iv``, equal distances
    ordered by voxel index). Equivalently: v is the first voxel of ``V_k`` along none of its
    pixel rays (for the disjoint equal cubes of one grid, a ray meets them in the order of
    their centre distances). A voxel with an empty footprint (outside the image, or behind the
    camera) is covered. With ``pixel_stride`` s > 1 only the pixels whose column and row are
    ``s // 2`` modulo s take part.
Blocked
    v is blocked in image i at step k if it is covered, or ``d_iv > max_distance``, or
    ``d_iv < min_distance``. Voxels blocked by distance still hide what lies behind them.
    A voxel is visible at step k if it is not blocked in at least one image.

The fast path. ``V_k`` only grows with k, so a voxel, once covered, stays covered: it is
visible in image i exactly for the step columns ``birth(v) <= j < c_i(v)``. One distance-
ordered pass finds every ``c_i(v)``: visiting the voxels nearest first, each pixel keeps the
earliest birth among the voxels met so far on its ray; that tells from which column the voxel
stops being first on that ray, and ``c_i(v)`` is the latest such column over the voxel's pixels
(a compiled loop, :mod:`workface.core.detection.footprint_raster`). Exact shortcuts keep the work down:
voxels beyond ``max_distance``, behind the camera or outside the image cannot hide the others
and are skipped (whole chunks of them first, then single voxels by a frustum test on their
bounding spheres, before their corners are projected), as are voxels whose pixel range holds no
pixel, and a voxel that every ray reaches only through nearer voxels born no later than itself
(found by a sweep over the grid cells, :func:`shielded_from`, where :func:`shield_worthwhile`)
is covered from birth and is not rasterised. The voxels left by the frustum test are sorted
first, then their corners are projected once, in traversal order, by a compiled loop that keeps
those with pixels for the pass to read in sequence. Memory grows with the voxels an image can
see, not with the volume of their bounding block.
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from workface.core.cameras.camera import Camera
from workface.core.detection.footprint_raster import raster_footprints, silhouette_case
from workface.core.detection.voxel_grid import pack_cells, unpack_keys
from workface.core.transforms import Rigid3


@lru_cache(maxsize=2)
def _pixel_rays_cam(model: str, width: int, height: int, params: tuple[float, ...]) -> np.ndarray:
    """``(height * width, 3) float64`` unit rays in the camera frame through every pixel centre (row-major)."""
    camera = Camera(image_name="", model=model, width=width, height=height, params=np.array(params),
                    cam_from_world=Rigid3.identity())
    columns, rows = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    rays = camera.rays_world(np.column_stack([columns.ravel(), rows.ravel()]))
    rays.flags.writeable = False
    return rays


class ImageView:
    """One image's camera, ready for footprint tests.

    Attributes
    ----------
    camera : Camera
    centre : (3,) float64
        Camera centre in world coordinates.
    margin : int
        Pixels added around the projected corners' bounding box (1 with distortion, else 0).
    stride : int
        Footprints use the pixels whose column and row are ``stride // 2`` modulo ``stride``
        (1: every pixel, the paper's reprojection).
    """

    def __init__(self, camera: Camera, stride: int = 1):
        self.camera = camera
        self.centre = camera.centre_world
        self.margin = 1 if np.any(camera.distortion) else 0
        self.stride = int(stride)
        self._inverse_rays = None

    @classmethod
    def of(cls, camera: Camera, stride: int = 1) -> "ImageView":
        """The view of ``camera``, footprints on every ``stride``-th pixel."""
        return cls(camera, stride)

    @property
    def inverse_rays(self) -> np.ndarray:
        """``(height * width, 3) float64`` component-wise inverse of each pixel's world ray (row-major).

        Pixel rays are cached per set of intrinsics; only the ray test needs them.
        """
        if self._inverse_rays is None:
            camera = self.camera
            rays_cam = _pixel_rays_cam(camera.model, camera.width, camera.height, tuple(camera.params.tolist()))
            with np.errstate(divide="ignore"):
                self._inverse_rays = 1.0 / (rays_cam @ camera.cam_from_world.rotation)
        return self._inverse_rays

    def in_front(self, box_min: np.ndarray, voxel_size: float) -> np.ndarray:
        """``(n,) bool``: cubes ``[box_min, box_min + voxel_size]`` with every corner in front of the camera."""
        centre_depth = self.camera.cam_from_world.apply(box_min + 0.5 * voxel_size)[:, 2]
        return self._centre_depth_in_front(centre_depth, voxel_size)

    def _centre_depth_in_front(self, centre_depth: np.ndarray, voxel_size: float) -> np.ndarray:
        """``(n,) bool``: cubes whose centres are at ``(n,)`` camera depths have every corner in front."""
        return centre_depth - 0.5 * voxel_size * np.abs(self.camera.cam_from_world.rotation[2]).sum() > 0

    def may_reach_image(self, box_min: np.ndarray, voxel_size: float) -> np.ndarray:
        """``(n,) bool``: cubes that may have a footprint; False only for cubes that have none.

        A cube has none when a corner is at or behind the camera plane, or, without distortion,
        when its bounding sphere lies wholly outside one of the four planes through the camera
        centre and the image's edges. With distortion only the first test is made.
        """
        centre_cam = self.camera.cam_from_world.apply(box_min + 0.5 * voxel_size)
        reach = self._centre_depth_in_front(centre_cam[:, 2], voxel_size)
        if self.margin == 0:
            reach &= self._in_frustum(centre_cam, 0.5 * np.sqrt(3.0) * voxel_size)
        return reach

    def spheres_may_reach_image(self, centres: np.ndarray, radius: float) -> np.ndarray:
        """``(n,) bool``: spheres of ``radius`` around ``(n, 3)`` world centres that may meet the camera's view.

        False only for spheres wholly behind the camera plane or (without distortion) wholly
        outside one of the planes through the camera centre and the image's edges.
        """
        centre_cam = self.camera.cam_from_world.apply(centres)
        reach = centre_cam[:, 2] + radius * (1.0 + 1e-6) > 0
        if self.margin == 0:
            reach &= self._in_frustum(centre_cam, radius)
        return reach

    def _in_frustum(self, centre_cam: np.ndarray, radius: float) -> np.ndarray:
        """``(n,) bool``: spheres around ``(n, 3)`` camera-frame centres not wholly outside a side of the view."""
        # Grown by a part in a million so that rounding cannot drop a sphere touching the view.
        radius = radius * (1.0 + 1e-6)
        inside = np.ones(len(centre_cam), dtype=bool)
        (fx, fy), (cx, cy) = self.camera.focal_lengths, self.camera.principal_point
        for focal, principal, size, coordinate in ((fx, cx, self.camera.width, centre_cam[:, 0]),
                                                   (fy, cy, self.camera.height, centre_cam[:, 1])):
            # Planes ``focal * x + (principal - edge) * z = 0`` for the image edges 0 and size.
            for edge, sign in ((0.0, 1.0), (float(size), -1.0)):
                normal_length = np.hypot(focal, principal - edge)
                signed = sign * (focal * coordinate + (principal - edge) * centre_cam[:, 2]) / normal_length
                inside &= signed >= -radius
        return inside

    def projected_corners(self, box_min: np.ndarray, voxel_size: float) -> np.ndarray:
        """``(n, 8, 2) float64`` pixel coordinates (with distortion) of the cubes' corners.

        The same numbers as ``camera.project`` of the corners, without its ``(8n, 3)`` temporaries.
        """
        box_min = np.ascontiguousarray(box_min, dtype=np.float64).reshape(-1, 3)
        camera = self.camera
        pixels = np.empty((len(box_min), 8, 2))
        # In slices, so that the temporaries of the distortion on a large site stay small.
        for start in range(0, len(box_min), _CUBES_PER_SLICE):
            part = box_min[start:start + _CUBES_PER_SLICE]
            corners_cam = np.empty((len(part), 8, 3))
            _cam_corners(part, voxel_size, camera.cam_from_world.rotation, camera.cam_from_world.translation,
                         corners_cam)
            pixels[start:start + len(part)] = camera.img_from_cam(corners_cam.reshape(-1, 3)).reshape(-1, 8, 2)
        return pixels

    def pixel_ranges(self, box_min: np.ndarray, voxel_size: float) -> np.ndarray:
        """``(n, 4) int64`` the cubes' sampled pixel ranges (:func:`_pixel_ranges`), as in :meth:`drawn_cubes`."""
        return _pixel_ranges(self.projected_corners(box_min, voxel_size), self.margin, self.camera.width,
                             self.camera.height, self.stride)

    def near_cubes(self, box_min: np.ndarray, voxel_size: float, max_distance: float = np.inf,
                   frustum: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The cubes within ``max_distance`` that :meth:`may_reach_image` (with ``frustum``; else those
        :meth:`in_front`).

        Returns
        -------
        distance : (n,) float64
            :func:`distances` of every cube's centre.
        near : (m,) int64
            Ascending indices of the cubes.
        """
        box_min = np.ascontiguousarray(box_min, dtype=np.float64).reshape(-1, 3)
        if self.margin > 0:
            distance = distances(box_min + 0.5 * voxel_size, self.camera)
            reach = self.may_reach_image(box_min, voxel_size) if frustum else self.in_front(box_min, voxel_size)
            return distance, np.flatnonzero(reach & (distance <= max_distance))
        camera = self.camera
        (fx, fy), (cx, cy) = camera.focal_lengths, camera.principal_point
        # The planes of _in_frustum, each as: axis, focal length, principal - edge, sign, normal length.
        planes = np.array([(axis, focal, principal - edge, sign, np.hypot(focal, principal - edge))
                           for axis, focal, principal, size in ((0, fx, cx, camera.width), (1, fy, cy, camera.height))
                           for edge, sign in ((0.0, 1.0), (float(size), -1.0))])
        rotation = camera.cam_from_world.rotation
        distance, near = np.empty(len(box_min)), np.empty(len(box_min), dtype=np.int64)
        # Depth margin and sphere radius as _centre_depth_in_front and _in_frustum round them.
        count = _near_pinhole_cubes(box_min, voxel_size, self.centre, rotation, camera.cam_from_world.translation,
                                    0.5 * voxel_size * np.abs(rotation[2]).sum(), planes if frustum else planes[:0],
                                    0.5 * np.sqrt(3.0) * voxel_size * (1.0 + 1e-6), max_distance, distance, near)
        return distance, near[:count]

    def drawn_cubes(self, box_min: np.ndarray, cubes: np.ndarray,
                    voxel_size: float) -> tuple["RasterInput", np.ndarray]:
        """The cubes ``box_min[cubes]`` (in front of the camera) with sampled pixels in the image, in that order.

        Without distortion their corners are projected once, for the pixel ranges and the hull rows alike.

        Returns
        -------
        raster : RasterInput
            The m cubes with pixels.
        drawn : (m,) int64
            Their positions in ``cubes``.
        """
        box_min = np.ascontiguousarray(box_min, dtype=np.float64).reshape(-1, 3)
        if self.margin > 0:
            chosen = np.take(box_min, cubes, axis=0)
            boxes = self.pixel_ranges(chosen, voxel_size)
            drawn = np.flatnonzero(_samples(boxes, self.stride) > 0)
            return RasterInput(np.zeros((0, 8, 2)), np.zeros(0, dtype=np.int64),
                               np.take(chosen, drawn, axis=0) - self.centre, np.take(boxes, drawn, axis=0),
                               self.inverse_rays), drawn
        camera = self.camera
        (fx, fy), (cx, cy) = camera.focal_lengths, camera.principal_point
        # Sized for every cube; only the rows of the drawn ones are written (and take memory).
        corners, boxes = np.empty((len(cubes), 8, 2)), np.empty((len(cubes), 4), dtype=np.int64)
        cases, drawn = np.empty(len(cubes), dtype=np.int64), np.empty(len(cubes), dtype=np.int64)
        count = _project_drawn_pinhole_cubes(box_min, cubes, voxel_size, self.centre, camera.cam_from_world.rotation,
                                             camera.cam_from_world.translation, fx, fy, cx, cy, camera.width,
                                             camera.height, self.stride, corners, cases, boxes, drawn)
        return RasterInput(corners[:count], cases[:count], np.zeros((0, 3)), boxes[:count],
                           np.zeros((0, 3))), drawn[:count]

    def footprints(self, box_min: np.ndarray, voxel_size: float) -> tuple[np.ndarray, np.ndarray]:
        """All (pixel, cube) pairs of the cubes' footprints.

        Without distortion the footprint is filled row by row from the convex hull of the
        projected corners (every pixel centre inside it is a hit, no per-pixel test); with
        distortion each candidate pixel's ray is tested against the cube (slab test).

        Parameters
        ----------
        box_min : (n, 3) float64
            Minimum corners of the cubes.
        voxel_size : float

        Returns
        -------
        pixel : (p,) int64
            Row-major pixel id ``row * width + col``.
        cube : (p,) int64
            Index into ``box_min``; pairs come grouped by cube, cubes in increasing order.
        """
        _, front = self.near_cubes(box_min, voxel_size, frustum=False)
        raster, drawn = self.drawn_cubes(box_min, front, voxel_size)
        # At least 1: empty pair outputs would select the kernel's traversal pass instead.
        capacity = max(int(_samples(raster.boxes, self.stride).sum()), 1)
        pixel, cube = np.empty(capacity, dtype=np.int64), np.empty(capacity, dtype=np.int64)
        none = np.zeros(len(drawn), dtype=np.int32)
        count = raster_footprints(raster.corners, raster.cases, raster.low, raster.boxes, raster.inverse_rays,
                                  np.arange(len(drawn)), self.camera.width, self.stride, voxel_size, none,
                                  np.zeros(0, dtype=np.int32), none, pixel, cube)
        return pixel[:count], front[drawn[cube[:count]]]


@dataclass(frozen=True)
class RasterInput:
    """Cubes ready for :func:`~workface.core.detection.footprint_raster.raster_footprints` (m cubes in front of a
    camera).

    Attributes
    ----------
    corners : (m, 8, 2) float64
        Projected corners without distortion; shape (0, 8, 2) with distortion, where the ray test is used.
    cases : (m,) int64
        The cubes' silhouette cases (:func:`~workface.core.detection.footprint_raster.silhouette_case`) without
        distortion; shape (0,) with distortion.
    low : (m, 3) float64
        Minimum corners relative to the camera centre, for the ray test; shape (0, 3) without distortion.
    boxes : (m, 4) int64
        Sampled pixel ranges to search (:func:`_pixel_ranges`).
    inverse_rays : (height * width, 3) float64
        Component-wise inverse pixel rays for the ray test; shape (0, 3) without distortion.
    """

    corners: np.ndarray
    cases: np.ndarray
    low: np.ndarray
    boxes: np.ndarray
    inverse_rays: np.ndarray


def _pixel_ranges(pixels: np.ndarray, margin: int, width: int, height: int, stride: int = 1) -> np.ndarray:
    """``(n, 4) int64`` inclusive ``(col_low, row_low, col_high, row_high)`` of the sampled pixel centres
    within ``margin`` pixels of the bounding box of ``(n, 8, 2)`` projected corners, clipped to the image.

    Sampled pixels are those whose column and row are ``stride // 2`` modulo ``stride``; the
    ranges start and end on them. A cube with a corner that rounding put on the camera plane
    (projected to NaN) gets an empty range, as behind the camera.
    """
    boxes = np.empty((len(pixels), 4), dtype=np.int64)
    _fill_pixel_ranges(np.ascontiguousarray(pixels, dtype=np.float64), margin, width, height, stride, boxes)
    return boxes


@njit(cache=True, nogil=True)
def _fill_pixel_ranges(pixels, margin, width, height, stride, boxes):
    """Fill ``boxes`` as :func:`_pixel_ranges` describes (a compiled loop: about 10 numpy passes otherwise)."""
    for cube in range(pixels.shape[0]):
        _cube_pixel_range(pixels, cube, margin, width, height, stride, boxes, cube)


@njit(cache=True, nogil=True)
def _cube_pixel_range(pixels, source, margin, width, height, stride, boxes, cube):
    """Write row ``cube`` of ``boxes``: the range of :func:`_pixel_ranges` of the corners ``pixels[source]``."""
    offset = stride // 2
    sizes = (width - 1, height - 1)
    on_plane = False
    for corner in range(pixels.shape[1]):
        on_plane |= np.isnan(pixels[source, corner, 0]) or np.isnan(pixels[source, corner, 1])
    for axis in range(2):
        low, high = pixels[source, 0, axis], pixels[source, 0, axis]
        for corner in range(1, pixels.shape[1]):
            low = min(low, pixels[source, corner, axis])
            high = max(high, pixels[source, corner, axis])
        size = sizes[axis]
        if on_plane:
            first, last = np.int64(size + 1), np.int64(-1)
        else:
            first = np.int64(min(max(np.ceil(low - 0.5 - margin), 0.0), size + 1.0))
            last = np.int64(min(max(np.floor(high - 0.5 + margin), -1.0), float(size)))
        if stride == 1:
            # Every pixel is sampled: integer divisions spared.
            boxes[cube, axis], boxes[cube, 2 + axis] = first, last
        else:
            boxes[cube, axis] = first + (offset - first) % stride
            boxes[cube, 2 + axis] = last - (last - offset) % stride


def _samples(boxes: np.ndarray, stride: int) -> np.ndarray:
    """``(n,) int64`` number of sampled pixels in each inclusive range of :func:`_pixel_ranges`."""
    columns = np.maximum((boxes[:, 2] - boxes[:, 0]) // stride + 1, 0)
    rows = np.maximum((boxes[:, 3] - boxes[:, 1]) // stride + 1, 0)
    return np.where((boxes[:, 2] >= boxes[:, 0]) & (boxes[:, 3] >= boxes[:, 1]), columns * rows, 0)


#: Cubes whose corners are distorted at a time.
_CUBES_PER_SLICE = 65_536
#: Corners of the unit cube; corner index = 4x + 2y + z.
_UNIT_CORNERS = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])


@intrinsic
def _fused_multiply_add(typing_context, factor, other, addend):
    """``factor * other + addend`` rounded once (LLVM's ``fma``, in software where the CPU has none)."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, arguments):
        return builder.fma(*arguments)

    return signature, codegen


@njit(cache=True, nogil=True)
def _corner_cam(box_min, cube, corner, voxel_size, rotation, translation, axis):
    """Camera-frame coordinate ``axis`` of corner ``corner`` of cube ``cube`` (:func:`_point_cam`).

    The corners are Camera.project's to the bit, and footprints agree with any drawn from
    Camera.project's corners.
    """
    x = box_min[cube, 0] + voxel_size * _UNIT_CORNERS[corner, 0]
    y = box_min[cube, 1] + voxel_size * _UNIT_CORNERS[corner, 1]
    z = box_min[cube, 2] + voxel_size * _UNIT_CORNERS[corner, 2]
    return _point_cam(x, y, z, rotation, translation, axis)


@njit(cache=True, nogil=True)
def _cam_corners(box_min, voxel_size, rotation, translation, corners_cam):
    """Fill ``(n, 8, 3)`` ``corners_cam`` with the camera-frame corners of the ``(n, 3)`` cubes."""
    for cube in range(box_min.shape[0]):
        for corner in range(8):
            for axis in range(3):
                corners_cam[cube, corner, axis] = _corner_cam(box_min, cube, corner, voxel_size, rotation,
                                                              translation, axis)


@njit(cache=True, nogil=True)
def _near_pinhole_cubes(box_min, voxel_size, centre, rotation, translation, half_depth, planes, radius, max_distance,
                        distance, near):
    """:meth:`ImageView.near_cubes` without distortion: fills ``(n,)`` ``distance`` and the first rows of ``(n,)``
    ``near``; returns the number of cubes near.

    The tests round as their numpy forms do (:func:`distances`, :meth:`ImageView.may_reach_image`).
    """
    count = 0
    for cube in range(box_min.shape[0]):
        x = box_min[cube, 0] + 0.5 * voxel_size
        y = box_min[cube, 1] + 0.5 * voxel_size
        z = box_min[cube, 2] + 0.5 * voxel_size
        offset_x, offset_y, offset_z = x - centre[0], y - centre[1], z - centre[2]
        distance[cube] = np.sqrt((offset_x * offset_x + offset_y * offset_y) + offset_z * offset_z)
        if distance[cube] <= max_distance and _sphere_may_reach(x, y, z, rotation, translation, half_depth, planes,
                                                                radius):
            near[count] = cube
            count += 1
    return count


@njit(cache=True, nogil=True)
def _project_drawn_pinhole_cubes(box_min, cubes, voxel_size, centre, rotation, translation, fx, fy, cx, cy, width,
                                 height, stride, corners, cases, boxes, drawn):
    """Project cubes ``box_min[cubes]`` (no distortion) seen from ``centre``; keep those with sampled pixels,
    return their number.

    Their corners, silhouette cases, :func:`_pixel_ranges` and positions in ``cubes`` go to the first rows of
    ``(n, 8, 2)`` ``corners``, ``(n,)`` ``cases``, ``(n, 4)`` ``boxes`` and ``(n,)`` ``drawn``, in the order of
    ``cubes``.
    """
    count = 0
    for position in range(cubes.shape[0]):
        _project_pinhole_cube(box_min, cubes[position], voxel_size, rotation, translation, fx, fy, cx, cy,
                              corners, count)
        _cube_pixel_range(corners, count, 0, width, height, stride, boxes, count)
        if boxes[count, 2] >= boxes[count, 0] and boxes[count, 3] >= boxes[count, 1]:
            cases[count] = silhouette_case(centre, box_min, cubes[position], voxel_size)
            drawn[count] = position
            count += 1
    return count


@njit(cache=True, nogil=True)
def _sphere_may_reach(x, y, z, rotation, translation, half_depth, planes, radius):
    """Whether the cube centred on world point (x, y, z) has every corner in front and its bounding sphere of
    ``radius`` is not wholly outside one of the ``planes`` (rows: axis, focal, principal - edge, sign, norm)."""
    depth = _point_cam(x, y, z, rotation, translation, 2)
    if not depth - half_depth > 0:
        return False
    for plane in range(planes.shape[0]):
        coordinate = _point_cam(x, y, z, rotation, translation, np.int64(planes[plane, 0]))
        signed = planes[plane, 3] * (planes[plane, 1] * coordinate + planes[plane, 2] * depth) / planes[plane, 4]
        if not signed >= -radius:
            return False
    return True


@njit(cache=True, nogil=True)
def _point_cam(x, y, z, rotation, translation, axis):
    """Camera-frame coordinate ``axis`` of world point (x, y, z).

    ``rotation @ point + translation`` rounded as OpenBLAS's matrix product (on x86-64 with FMA)
    rounds the ``points @ rotation.T`` of :meth:`Rigid3.apply`: fused multiply-adds over x, y, z,
    then the translation.
    """
    partial = _fused_multiply_add(y, rotation[axis, 1], x * rotation[axis, 0])
    return _fused_multiply_add(z, rotation[axis, 2], partial) + translation[axis]


@njit(cache=True, nogil=True)
def _project_pinhole_cube(box_min, cube, voxel_size, rotation, translation, fx, fy, cx, cy, pixels, target):
    """Write ``pixels[target]``: the 8 corners' pixels of cube ``cube`` (no distortion; NaN at z <= 0)."""
    for corner in range(8):
        x = _corner_cam(box_min, cube, corner, voxel_size, rotation, translation, 0)
        y = _corner_cam(box_min, cube, corner, voxel_size, rotation, translation, 1)
        z = _corner_cam(box_min, cube, corner, voxel_size, rotation, translation, 2)
        if z > 0:
            pixels[target, corner, 0] = fx * (x / z) + cx
            pixels[target, corner, 1] = fy * (y / z) + cy
        else:
            pixels[target, corner, 0] = np.nan
            pixels[target, corner, 1] = np.nan


class NearbyVoxels:
    """Voxels grouped into cubic chunks, to find those near a camera without touching the others.

    On a large site most voxels are beyond an image's distance threshold; they can neither be
    seen nor hide anything that could be (whatever they hide is farther still), so each image's
    pass needs only the voxels of the chunks that reach within the threshold.

    Parameters
    ----------
    centres : (V, 3) float64
        Voxel centres.
    chunk_size : float
        Chunk edge in metres.
    """

    def __init__(self, centres: np.ndarray, chunk_size: float):
        chunk_keys = pack_cells(np.floor(np.asarray(centres, dtype=np.float64) / chunk_size).astype(np.int64))
        self._order = np.argsort(chunk_keys, kind="stable")
        sorted_keys = chunk_keys[self._order]
        self._starts = np.flatnonzero(np.r_[True, sorted_keys[1:] != sorted_keys[:-1], True])
        self._chunk_centres = (unpack_keys(sorted_keys[self._starts[:-1]]) + 0.5) * chunk_size
        self._chunk_radius = 0.5 * np.sqrt(3.0) * chunk_size

    def within(self, point: np.ndarray, distance: float, view: "ImageView | None" = None,
               voxel_size: float = 0.0) -> np.ndarray:
        """``(m,) int64`` ascending indices of the voxels whose centres may lie within ``distance`` of ``point``.

        Every voxel within ``distance`` is included; some a little farther may be too. With a
        ``view``, chunks whose voxels (cubes of ``voxel_size``) cannot reach its image are left out.
        """
        reach = np.linalg.norm(self._chunk_centres - point, axis=1) - self._chunk_radius <= distance
        if view is not None:
            reach[reach] = view.spheres_may_reach_image(self._chunk_centres[reach],
                                                        self._chunk_radius + 0.5 * np.sqrt(3.0) * voxel_size)
        parts = [self._order[start:stop] for start, stop in zip(self._starts[:-1][reach], self._starts[1:][reach])]
        if not parts:
            return np.zeros(0, dtype=np.int64)
        # A mask over all voxels sorts the indices in linear time.
        selected = np.zeros(len(self._order), dtype=bool)
        selected[np.concatenate(parts)] = True
        return np.flatnonzero(selected)


def nearest_first(distance: np.ndarray) -> np.ndarray:
    """``(n,) int64`` the order of a stable sort of ``(n,) float64`` ``distance``: ascending, equal ones by index.

    NumPy's quicksort (vectorised where the CPU allows) is several times faster than its stable
    sort. Equal distances, common for a camera at round coordinates over a grid, end up side by
    side in its order; only those are then put in index order.
    """
    order = np.argsort(distance)
    ordered = distance[order]
    tied = np.flatnonzero(ordered[1:] == ordered[:-1])
    if len(tied):
        runs = np.union1d(tied, tied + 1)
        order[runs] = order[runs][np.lexsort((order[runs], ordered[runs]))]
    return order


def distances(centres: np.ndarray, camera: Camera) -> np.ndarray:
    """``(V,) float64`` eq. 2: distance of each voxel centre from the camera centre."""
    return np.linalg.norm(centres - camera.centre_world, axis=1)


def shielded_from(cells: np.ndarray, voxel_size: float, origin: np.ndarray, centre: np.ndarray,
                  birth: np.ndarray, occluder: np.ndarray, n_columns: int) -> np.ndarray:
    """An upper bound, per voxel, on the first column from which the voxel is covered.

    A ray entering a cell crosses one of the cell's camera-facing faces, coming from the face
    neighbour on that side, which is nearer to the camera. So the earliest column at which every
    ray into cell x has already met a voxel satisfies, over x's camera-facing neighbours y,

        G(x) <= max_y min(birth(y) if y is an occluding voxel else K, G(y)),

    computed in one compiled sweep over the cells of the voxels' bounding block, each axis
    visited outward from the camera's cell so that every cell comes after its camera-facing
    neighbours (cells outside the block count as open air, G = K). A voxel with ``G <= birth``
    is covered at every step it exists. The sweep holds two ``int32`` arrays over the block:
    :func:`shield_worthwhile` says when that pays.

    Parameters
    ----------
    cells : (V, 3) int64
    voxel_size : float
    origin : (3,) float64
    centre : (3,) float64
        Camera centre.
    birth : (V,) int64
    occluder : (V,) bool
        Voxels that hide what lies behind them (in front of the camera).
    n_columns : int

    Returns
    -------
    (V,) int64
        G of each voxel (``n_columns`` where nothing is known).
    """
    if len(cells) == 0:
        return np.zeros(0, dtype=np.int64)
    low, high = _cell_bounds(cells)
    shape = high - low + 1
    camera_cell = np.floor((centre - origin) / voxel_size).astype(np.int64) - low
    dense_birth = np.full(int(np.prod(shape)), n_columns, dtype=np.int32)
    flat = np.ravel_multi_index((cells - low).T, shape)
    dense_birth[flat[occluder]] = birth[occluder]
    strides = (int(shape[1] * shape[2]), int(shape[2]), 1)
    orders, steps, kinds = zip(*(_camera_faces(int(shape[axis]), int(camera_cell[axis]), strides[axis])
                                 for axis in range(3)))
    shield = np.empty(len(dense_birth), dtype=np.int32)
    _shield_sweep(orders, steps, kinds, strides, dense_birth, n_columns, shield)
    return shield[flat].astype(np.int64)


def shield_worthwhile(cells: np.ndarray, pixel_visits: int) -> bool:
    """Whether :func:`shielded_from` over the bounding block of ``(n, 3) int64`` cells costs less than it saves.

    The sweep visits every cell of the block; rasterising visits at most ``pixel_visits``
    pixels. A block much larger than the voxels (a thin shell seen from afar, a large site) is
    not swept: its memory would grow with the block's volume instead of the voxels' surface.
    """
    if len(cells) == 0:
        return False
    low, high = _cell_bounds(cells)
    block = int(np.prod(high - low + 1))
    return block <= _SHIELD_CELLS_PER_VOXEL * len(cells) and block * _SWEEP_COST_PER_CELL <= pixel_visits


def _cell_bounds(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(3,) int64`` lowest and highest index on each axis of ``(n, 3) int64`` cells (n > 0)."""
    # Column by column: a reduction along the first axis of an (n, 3) array is ten times slower.
    return (np.array([cells[:, axis].min() for axis in range(3)]),
            np.array([cells[:, axis].max() for axis in range(3)]))


#: Largest bounding block swept, in cells per voxel (two int32 arrays over the block).
_SHIELD_CELLS_PER_VOXEL = 32
#: Cost of sweeping one cell, in pixel visits of the rasteriser.
_SWEEP_COST_PER_CELL = 2


def _camera_faces(size: int, camera: int, stride: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The layers ``0..size-1`` of the block along one axis, for :func:`_shield_sweep`.

    Returns
    -------
    order : (size,) int64
        The layers by non-decreasing distance from the camera's layer on each side.
    steps : (size,) int64
        Per layer, the flat-index step to the camera-facing neighbour.
    kinds : (size,) int64
        Per layer, that face's kind: ``_NO_FACE`` (the camera's layer), ``_FACE_IN_BLOCK`` or ``_FACE_OUTSIDE``.
    """
    first = min(max(camera, 0), size - 1)
    order = np.concatenate([np.arange(first, -1, -1), np.arange(first + 1, size)])
    layer = np.arange(size)
    step = np.where(layer > camera, -1, 1)
    kinds = np.where((layer + step >= 0) & (layer + step < size), _FACE_IN_BLOCK, _FACE_OUTSIDE)
    kinds[layer == camera] = _NO_FACE
    return order, step * stride, kinds


#: Kinds of a cell's camera-facing face on one axis: none (the camera's layer), a neighbour in the block, outside.
_NO_FACE, _FACE_IN_BLOCK, _FACE_OUTSIDE = 0, 1, 2


@njit(cache=True, nogil=True)
def _shield_sweep(orders, steps, kinds, strides, dense_birth, n_columns, shield):
    """Fill ``(prod(shape),) int32`` ``shield`` with G of every cell of the block (see :func:`shielded_from`).

    ``orders``, ``steps`` and ``kinds`` hold :func:`_camera_faces` of the three axes; which face a
    layer has towards the camera depends on that layer alone.
    """
    for a in orders[0]:
        for b in orders[1]:
            row = a * strides[0] + b * strides[1]
            for c in orders[2]:
                index = row + c
                value = max(max(_through_face(kinds[0][a], steps[0][a], index, dense_birth, shield, n_columns),
                                _through_face(kinds[1][b], steps[1][b], index, dense_birth, shield, n_columns)),
                            _through_face(kinds[2][c], steps[2][c], index, dense_birth, shield, n_columns))
                any_face = kinds[0][a] != _NO_FACE or kinds[1][b] != _NO_FACE or kinds[2][c] != _NO_FACE
                shield[index] = value if any_face else n_columns


@njit(cache=True, nogil=True)
def _through_face(kind, step, index, dense_birth, shield, n_columns):
    """The recurrence's term for one face of cell ``index`` (-1 where there is no face, so ``max`` ignores it)."""
    if kind == _FACE_IN_BLOCK:
        return min(dense_birth[index + step], shield[index + step])
    if kind == _FACE_OUTSIDE:
        return n_columns
    return -1


def visible_until(view: ImageView, origin: np.ndarray, box_min: np.ndarray, voxel_size: float,
                  birth: np.ndarray, n_columns: int, max_distance: float, min_distance: float,
                  covered_pixels: np.ndarray | None = None) -> np.ndarray:
    """For one image, the column from which each voxel is blocked.

    Parameters
    ----------
    view : ImageView
    origin : (3,) float64
        Grid origin.
    box_min : (V, 3) float64
        Minimum corners of the voxels.
    voxel_size : float
    birth : (V,) int64
        First step column of each voxel in ``V_k``.
    n_columns : int
        Number of step columns K.
    max_distance, min_distance : float
    covered_pixels : (p,) int64, optional
        Row-major ids of pixels already covered at every step, by something that is not in the
        plan (:mod:`workface.core.detection.occlusion`); no voxel is first along their rays.

    Returns
    -------
    (V,) int64
        ``c``: the voxel is not blocked in this image exactly for columns ``birth <= j < c``
        (``c == birth`` means always blocked).
    """
    # Only voxels in front, within range and with pixels in the image can be seen or hide others;
    # the frustum test on centres spares projecting the corners of most of the others.
    distance, candidate = view.near_cubes(box_min, voxel_size, max_distance)
    # Traversal order (nearest first; candidates ascend, so ties go by index), before the corners are projected:
    # they are then kept in the order the pass reads them.
    candidate = candidate[nearest_first(distance[candidate])]
    # Cubes without pixels in the image can neither be seen nor hide others: only the rest is drawn.
    raster, drawn = view.drawn_cubes(box_min, candidate, voxel_size)
    drawn_voxel = candidate[drawn]
    drawn_birth = birth[drawn_voxel]
    visit = np.arange(len(drawn))
    cells = np.rint((np.take(box_min, drawn_voxel, axis=0) - origin) / voxel_size).astype(np.int64)
    if shield_worthwhile(cells, int(_samples(raster.boxes, view.stride).sum())):
        shield = shielded_from(cells, voxel_size, origin, view.centre, drawn_birth, np.ones(len(drawn), dtype=bool),
                               n_columns)
        visit = np.flatnonzero(shield > drawn_birth)
    until = birth.copy()
    visited = drawn_voxel[visit]
    until[visited] = np.maximum(birth[visited], _columns_first_on_ray(
        view, raster, visit, voxel_size, drawn_birth, n_columns, covered_pixels)[visit])
    too_near = distance < min_distance
    until[too_near] = birth[too_near]
    return until


def _columns_first_on_ray(view: ImageView, raster: RasterInput, visit: np.ndarray, voxel_size: float,
                          birth: np.ndarray, n_columns: int, covered_pixels: np.ndarray | None = None) -> np.ndarray:
    """Per voxel (given in traversal order), the column until which it is first along one of its pixel rays.

    One compiled pass visits the voxels ``visit``, nearest first; ``nearest_birth`` holds, per
    pixel, the earliest birth among the voxels visited so far on that pixel's ray.

    Parameters
    ----------
    view : ImageView
    raster : RasterInput
        The n voxels, nearest first.
    visit : (m,) int64
        Ascending positions of the voxels to visit.
    voxel_size : float
    birth : (n,) int64
    n_columns : int
    covered_pixels : (p,) int64, optional
        Pixels taken at every step before any voxel (see :func:`visible_until`).

    Returns
    -------
    (n,) int64
        For each voxel visited, the maximum over its pixels of the earliest birth among the nearer
        voxels on that pixel (``n_columns`` if none is nearer); 0 for voxels without pixels.
    """
    nearest_birth = np.full(view.camera.width * view.camera.height, n_columns, dtype=np.int32)
    if covered_pixels is not None:
        # As if a voxel present from the first column stood nearest on these rays.
        nearest_birth[covered_pixels] = 0
    until = np.zeros(len(birth), dtype=np.int32)
    no_pairs = np.zeros(0, dtype=np.int64)
    raster_footprints(raster.corners, raster.cases, raster.low, raster.boxes, raster.inverse_rays, visit,
                      view.camera.width, view.stride, voxel_size, birth.astype(np.int32), nearest_birth, until,
                      no_pairs, no_pairs)
    return until.astype(np.int64)
