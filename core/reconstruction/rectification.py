"""Stereo rectification of an image pair from its known camera poses.

OpenCV's ``stereoRectify`` keeps the whole image plane and, for converged cameras (18 degrees
apart, say), pushes the scene off the canvas. Here the rectified frame is built from the
poses directly and the canvas is cropped to a region of interest: 3D points of the scene
(sparse SfM points or the corners of the BIM's bounding box). The same points bound the
disparity search, widened by the rest of the scene seen on the canvas.

Frames: ``rect`` is the shared rectified camera frame. Its +X runs along the baseline from the
left camera's centre to the right camera's, +Z is the mean viewing direction made orthogonal to
the baseline, +Y = Z x X points down in the images. Rectified pixel coordinates follow OpenCV
(centre of the top-left pixel at (0, 0)), because the rectified images only live inside OpenCV.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from workface.core.cameras.camera import Camera
from workface.errors import WorkfaceError

#: Pixels of slack around the region of interest on the rectified canvas and in disparity.
MARGIN_PX = 16
#: Where the region of interest is a part of the scene (``scene_points`` given), the canvas reaches
#: this share of its longer side beyond it: the fusion can only see through a phantom (a wall's
#: end face carried into the background) where the other pairs' canvases reach past the region.
CANVAS_MARGIN_RATIO = 0.125
#: Rectified canvases larger than this many times the original image side are cropped.
MAX_CANVAS_RATIO = 2.0


@dataclass(frozen=True)
class RectifiedPair:
    """Two cameras rectified onto a shared frame.

    Attributes
    ----------
    left, right : Camera
        The original cameras; ``left`` is the one whose centre has the smaller rectified X.
    rect_from_world : (3, 3) float64
        Rotation from the world frame to the rectified frame.
    focal : float
        Focal length of both rectified views along the rows (the disparity direction), pixels.
    focal_y : float
        Focal length down the columns: larger than ``focal`` where the rows are upsampled.
    cx_left, cx_right, cy : float
        Rectified principal points (OpenCV pixel convention).
    width, height : int
        Size of both rectified canvases.
    baseline : float
        Distance between the camera centres, world units.
    min_disparity, num_disparities : int
        Disparity search range for the region of interest; ``num_disparities`` is a multiple of 16.
    """

    left: Camera
    right: Camera
    rect_from_world: np.ndarray
    focal: float
    focal_y: float
    cx_left: float
    cx_right: float
    cy: float
    width: int
    height: int
    baseline: float
    min_disparity: int
    num_disparities: int

    def K_rect(self, side: str) -> np.ndarray:
        """(3, 3) float64 calibration matrix of the rectified ``"left"`` or ``"right"`` view."""
        cx = self.cx_left if side == "left" else self.cx_right
        return np.array([[self.focal, 0.0, cx], [0.0, self.focal_y, self.cy], [0.0, 0.0, 1.0]])

    def rect_from_cam(self, side: str) -> np.ndarray:
        """(3, 3) float64 rotation from the original camera frame of ``side`` to the rectified frame."""
        camera = self.left if side == "left" else self.right
        return self.rect_from_world @ camera.cam_from_world.rotation.T

    def warp_maps(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """``cv2.remap`` maps (two ``(height, width) float32``) from the original image to the rectified one.

        Lens distortion is removed in the same step.
        """
        camera = self.left if side == "left" else self.right
        return cv2.initUndistortRectifyMap(
            _opencv_K(camera), camera.distortion, self.rect_from_cam(side), self.K_rect(side),
            (self.width, self.height), cv2.CV_32FC1)

    def rectify(self, image: np.ndarray, side: str, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
        """Warp an original image of ``side`` onto its rectified canvas."""
        map_x, map_y = self.warp_maps(side)
        return cv2.remap(image, map_x, map_y, interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def depth_rect_from_disparity(self, disparity: np.ndarray) -> np.ndarray:
        """Depth along rectified +Z for a left-view disparity map (same shape; NaN where invalid)."""
        offset = self.cx_left - self.cx_right
        with np.errstate(divide="ignore", invalid="ignore"):
            depth = self.focal * self.baseline / (disparity - offset)
        depth[~(depth > 0)] = np.nan
        return depth


def rectify_pair(left: Camera, right: Camera, points_of_interest: np.ndarray,
                 resolution_scale: float = 1.0, scene_points: np.ndarray | None = None,
                 row_scale: float = 1.0) -> RectifiedPair:
    """Build the rectified frame of a pair and crop it to the points of interest.

    Parameters
    ----------
    left, right : Camera
        The pair. The rectified X axis runs from ``left``'s centre to ``right``'s, so scene
        disparities ``u_left - u_right`` are positive whichever way the cameras are arranged.
    points_of_interest : (n, 3) float64
        World points that bound the scene to reconstruct (sparse points, BIM box corners).
        Only those in front of and inside both original images are used.
    resolution_scale : float
        Rectified focal length relative to the sharper camera's (below 1 for faster, coarser stereo).
    scene_points : (m, 3) float64, optional
        The rest of the scene (all sparse points): those that fall on the canvas widen the
        disparity search, so what is seen past the region of interest (the ground behind a wall,
        or before it) is matched at its own depth. Forced into the region's depths, its
        mismatches put phantom points around the elements (8.9 % of the occupied voxels around
        the bench's brick wall, against 1.4 %).
    row_scale : float
        Rows per row of the sharper camera's resolution (``focal_y / focal``): above 1 the
        canvases are upsampled down the columns only, so the disparity range stays as it is.

    Raises
    ------
    WorkfaceError
        If the cameras share a centre or no point of interest is seen by both.
    """
    baseline_vector = right.centre_world - left.centre_world
    baseline = float(np.linalg.norm(baseline_vector))
    if baseline < 1e-9:
        raise WorkfaceError(f"{left.image_name} and {right.image_name} share a camera centre; no stereo possible")
    x_axis = baseline_vector / baseline
    mean_view = left.viewing_direction_world + right.viewing_direction_world
    z_axis = mean_view - (mean_view @ x_axis) * x_axis
    if np.linalg.norm(z_axis) < 1e-6:
        raise WorkfaceError(f"{left.image_name} and {right.image_name} look along their baseline; no stereo possible")
    z_axis /= np.linalg.norm(z_axis)
    y_axis = np.cross(z_axis, x_axis)
    rect_from_world = np.vstack([x_axis, y_axis, z_axis])

    points = _points_seen_by_both(left, right, np.asarray(points_of_interest, dtype=np.float64).reshape(-1, 3))
    if len(points) == 0:
        raise WorkfaceError(f"{left.image_name} and {right.image_name} see no common part of the scene")
    focal = resolution_scale * max(*left.focal_lengths, *right.focal_lengths)

    def rect_normalized(camera: Camera, world: np.ndarray) -> np.ndarray:
        local = (world - camera.centre_world) @ rect_from_world.T
        return focal * local[:, :2] / local[:, 2:3]

    uv_left, uv_right = rect_normalized(left, points), rect_normalized(right, points)
    max_width = int(MAX_CANVAS_RATIO * resolution_scale * max(left.width, right.width))
    max_height = int(MAX_CANVAS_RATIO * resolution_scale * max(left.height, right.height))
    v_low, v_high = np.percentile(np.concatenate([uv_left[:, 1], uv_right[:, 1]]), [0.5, 99.5])
    u_low, u_high = np.percentile(uv_left[:, 0], [0.5, 99.5])
    margin = MARGIN_PX
    shifts = uv_left[:, 0] - uv_right[:, 0]
    if scene_points is not None:
        margin = max(MARGIN_PX, int(np.ceil(CANVAS_MARGIN_RATIO * max(u_high - u_low, v_high - v_low))))
        scene = _points_seen_by_both(left, right, np.asarray(scene_points, dtype=np.float64).reshape(-1, 3))
        scene_left, scene_right = rect_normalized(left, scene), rect_normalized(right, scene)
        on_canvas = ((np.abs(scene_left[:, 0] - (u_low + u_high) / 2) <= (u_high - u_low) / 2 + margin)
                     & (np.abs(scene_left[:, 1] - (v_low + v_high) / 2) <= (v_high - v_low) / 2 + margin))
        shifts = np.concatenate([shifts, scene_left[on_canvas, 0] - scene_right[on_canvas, 0]])
    shift_low, shift_high = np.percentile(shifts, [0.5, 99.5])
    num_disparities = max(int(np.ceil((shift_high - shift_low + 2 * MARGIN_PX) / 16.0)) * 16, 16)
    # SGBM finds no match in the left canvas' first min_disparity + num_disparities columns, and
    # none whose partner would fall off the right canvas. So disparities start at 0 (the right
    # view is shifted left by shift_low - margin) and the left view's content starts after that band.
    roi_width = min(int(np.ceil(u_high - u_low)) + 2 * margin, max_width)
    width = num_disparities + roi_width
    height = min(int(np.ceil(v_high - v_low)) + 2 * margin, max_height)
    # A region of interest larger than the cap is cropped symmetrically.
    cx_left = num_disparities + roi_width / 2 - (u_low + u_high) / 2
    cx_right = cx_left + shift_low - MARGIN_PX
    cy = height / 2 - (v_low + v_high) / 2
    # The canvas laid out, its rows are upsampled (pixel centres at integers, as OpenCV has them).
    return RectifiedPair(left=left, right=right, rect_from_world=rect_from_world, focal=focal,
                         focal_y=row_scale * focal,
                         cx_left=float(cx_left), cx_right=float(cx_right), cy=float(row_scale * (cy + 0.5) - 0.5),
                         width=width, height=int(np.ceil(row_scale * height)), baseline=baseline,
                         min_disparity=0, num_disparities=num_disparities)


def seen_by(camera: Camera, points_world: np.ndarray) -> np.ndarray:
    """``(n,) bool``: which ``(n, 3)`` world points lie in front of ``camera`` and inside its image."""
    pixels, depth = camera.project(points_world)
    return (depth > 0) & camera.in_image(pixels)


def _points_seen_by_both(left: Camera, right: Camera, points: np.ndarray) -> np.ndarray:
    return points[seen_by(left, points) & seen_by(right, points)]


def _opencv_K(camera: Camera) -> np.ndarray:
    """Calibration matrix in OpenCV's pixel convention (top-left pixel centre at (0, 0))."""
    K = camera.K.copy()
    K[0, 2] -= 0.5
    K[1, 2] -= 0.5
    return K
