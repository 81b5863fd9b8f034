"""Dense stereo on the CPU: OpenCV's semi-global block matching on pose-rectified image pairs.

Each pair is rectified from its poses (:mod:`workface.core.reconstruction.rectification`), matched with
``cv2.StereoSGBM`` (block size 3: the small block keeps brick edges and joints sharp), and every
valid disparity becomes a world point, with a measure of how well-posed its match was (the
texture along the epipolar line). :mod:`workface.core.reconstruction.fusion` then keeps the points other
pairs agree with, and the well-posed ones no other pair can check.
"""

from dataclasses import dataclass
from itertools import combinations

import cv2
import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.reconstruction.rectification import RectifiedPair, rectify_pair, seen_by

#: Triangulation angles (degrees) between the viewing directions a stereo pair may have.
MIN_PAIR_ANGLE = 3.0
MAX_PAIR_ANGLE = 45.0
#: A pair must see at least this many points of interest in common.
MIN_COMMON_POINTS = 20
#: SGBM's uniqueness margin (percent). OpenCV's usual 10 leaves more of the surfaces seen at
#: grazing angles (wall end faces, the back edge of a top) empty; the fusion's consistency check
#: removes the extra mismatches that 5 lets through.
UNIQUENESS_RATIO = 5
#: Side (pixels) of the window over which :func:`epipolar_texture` averages.
TEXTURE_WINDOW = 5
#: How much larger (nearer) than the 3-way disparity the two-pass one may be and still be taken:
#: its carry past a top edge into the background is larger than that.
TWO_PASS_NEARER_PX = 1.0
#: How much smaller (farther) it may be: the 3-way mode's lag on a face seen from above reaches
#: 1-2 px (where the modes differ by more than 1 px on the bench's flush wall, the 3-way
#: disparities are 1.0 px too large, the two-pass ones 0.35-0.65 px too small).
TWO_PASS_FARTHER_PX = 3.0
#: Rows of the stereo canvases per row of the images' resolution, for known poses. Upsampling
#: down the columns costs time in proportion and leaves the disparity range as it is (upsampling
#: along the rows too widens it, so SGBM's cost grows with the square). More rows give the
#: aggregation paths more pixels on faces foreshortened in the views: a wall's top seen from
#: just above it, whose back edge is half a pixel high, a block's end face at a grazing angle.
#: Down the columns alone covers the bench's flush wall as well as upsampling both ways, at a
#: third of its dense time.
ROW_UPSAMPLING = 1.5
#: Largest cost volume (canvas pixels times disparities) SGBM's two-pass mode is given at once:
#: it takes about 3.5 bytes a cell (1.9 GB for 2048 x 1024 x 256), so about 500 MB. Larger
#: canvases are matched in horizontal strips.
STRIP_MAX_CELLS = 140_000_000
#: Rows each strip shares with its neighbours, so that the paths reaching a strip's kept rows
#: from above and below have run long enough for the cut not to show.
STRIP_OVERLAP = 32


@dataclass(frozen=True)
class PairCloud:
    """The world points one rectified pair produced.

    Attributes
    ----------
    left_index, right_index : int
        Indices of the pair's cameras in the camera list.
    points : (n, 3) float64
        World points.
    colors : (n, 3) float64
        RGB in [0, 1], from the left image.
    normals : (n, 3) float64
        Unit surface normals from the disparity map's neighbours, facing the left camera.
    epipolar_texture : (n,) float64
        :func:`epipolar_texture` at each point's pixel of the rectified left image.
    """

    left_index: int
    right_index: int
    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray
    epipolar_texture: np.ndarray


def select_pairs(cameras: list[Camera], points_of_interest: np.ndarray,
                 max_pairs_per_image: int = 3) -> list[tuple[int, int]]:
    """Stereo pairs worth matching, best first.

    A pair qualifies when its cameras see enough points of interest in common and their
    triangulation angle at those points lies in [MIN_PAIR_ANGLE, MAX_PAIR_ANGLE]. Pairs near 15
    degrees rank first; each image joins at most ``max_pairs_per_image`` pairs.

    Parameters
    ----------
    cameras : list[Camera]
    points_of_interest : (n, 3) float64
        Scene points (sparse SfM points, BIM box corners).

    Returns
    -------
    list of (i, j) index pairs into ``cameras``.
    """
    points = np.asarray(points_of_interest, dtype=np.float64).reshape(-1, 3)
    visible = np.array([seen_by(camera, points) for camera in cameras])
    candidates = []
    for i, j in combinations(range(len(cameras)), 2):
        common = points[visible[i] & visible[j]]
        if len(common) < min(MIN_COMMON_POINTS, len(points)):
            continue
        centre = np.median(common, axis=0)
        ray_i = centre - cameras[i].centre_world
        ray_j = centre - cameras[j].centre_world
        cosine = ray_i @ ray_j / (np.linalg.norm(ray_i) * np.linalg.norm(ray_j))
        angle = float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
        if MIN_PAIR_ANGLE <= angle <= MAX_PAIR_ANGLE:
            candidates.append((abs(angle - 15.0), i, j))
    pairs, uses = [], np.zeros(len(cameras), dtype=int)
    for _, i, j in sorted(candidates):
        if uses[i] < max_pairs_per_image and uses[j] < max_pairs_per_image:
            pairs.append((i, j))
            uses[i] += 1
            uses[j] += 1
    return pairs


def rectify_for_stereo(left: Camera, right: Camera, points_of_interest: np.ndarray,
                       max_side: int | None, scene_points: np.ndarray | None = None,
                       row_scale: float = 1.0) -> RectifiedPair:
    """Rectify a pair, scaled down so the longer original side is at most ``max_side`` pixels
    (``points_of_interest``, ``scene_points``, ``row_scale``: see
    :func:`~workface.core.reconstruction.rectification.rectify_pair`)."""
    longest = max(left.width, left.height, right.width, right.height)
    scale = 1.0 if max_side is None else min(1.0, max_side / longest)
    return rectify_pair(left, right, points_of_interest, resolution_scale=scale, scene_points=scene_points,
                        row_scale=row_scale)


def sgbm_disparity(pair: RectifiedPair, left_gray: np.ndarray, right_gray: np.ndarray,
                   block_size: int = 3, two_pass: bool = True) -> np.ndarray:
    """Left-view disparity of a rectified pair: which pixels match from SGBM's 3-way mode, how far from its 4-path one.

    OpenCV's 3-way mode aggregates the costs along paths that run top to bottom only. On a
    surface whose disparity changes down the image (a wall face seen from above its top) the
    penalties along those one-sided paths pull every disparity towards the rows above: on the
    rendered 42-brick wall its disparities are 0.29-0.49 px too large, the face 3 mm too near.
    The full two-pass mode on 4 paths (``MODE_HH4``) is within 0.04-0.18 px there, but its paths
    from below carry a surface's disparity up past its top edge into the background: used alone,
    it puts phantom points into the unbuilt course above and misreads foundation scenes of the
    evaluation that the 3-way mode reads right. So a pixel matches where the 3-way mode finds a
    match, and takes the two-pass disparity where it is at most :data:`TWO_PASS_NEARER_PX` nearer
    or :data:`TWO_PASS_FARTHER_PX` farther (elsewhere its own). With ``two_pass`` False the 3-way
    disparities are kept as they are.

    Parameters
    ----------
    left_gray, right_gray : (height, width) uint8
        Rectified grey images.
    two_pass : bool
        Refine the disparities with the two-pass mode.

    Returns
    -------
    (height, width) float32 disparity in pixels, NaN where SGBM found none.
    """
    one_way = _sgbm_matcher(pair, block_size, cv2.STEREO_SGBM_MODE_SGBM_3WAY).compute(left_gray, right_gray)
    refined = two_pass_sgbm(pair, left_gray, right_gray, block_size) if two_pass else None
    return merge_sgbm_modes(one_way, refined, pair.min_disparity)


def merge_sgbm_modes(one_way: np.ndarray, refined: np.ndarray | None, min_disparity: int) -> np.ndarray:
    """The disparity map of :func:`sgbm_disparity` from SGBM's two modes.

    Parameters
    ----------
    one_way, refined : (height, width) int16
        Fixed-point (1/16 px) disparities of the 3-way and the two-pass mode (``refined`` None: the
        3-way ones alone); values below ``min_disparity`` mark pixels without a match.

    Returns
    -------
    (height, width) float32 disparity in pixels, NaN where the 3-way mode found none.
    """
    invalid = (min_disparity - 1) * 16
    disparity = one_way
    if refined is not None:
        nearer_by = refined.astype(np.int32) - one_way
        taken = (refined > invalid) & (nearer_by <= 16 * TWO_PASS_NEARER_PX) & (nearer_by >= -16 * TWO_PASS_FARTHER_PX)
        disparity = np.where(taken, refined, one_way)
    disparity = disparity.astype(np.float32) / 16.0
    disparity[one_way <= invalid] = np.nan
    return disparity


def two_pass_sgbm(pair: RectifiedPair, left_gray: np.ndarray, right_gray: np.ndarray, block_size: int = 3,
                  strip_max_cells: int = STRIP_MAX_CELLS) -> np.ndarray:
    """``(height, width) int16`` fixed-point (1/16 px) disparities of SGBM's two-pass 4-path mode.

    Canvases whose cost volume (pixels times disparities) exceeds ``strip_max_cells`` are matched
    in overlapping horizontal strips, which bounds the mode's memory.
    """
    height = left_gray.shape[0]
    kept_rows = max(strip_max_cells // (left_gray.shape[1] * pair.num_disparities) - 2 * STRIP_OVERLAP,
                    STRIP_OVERLAP)
    matcher = _sgbm_matcher(pair, block_size, cv2.STEREO_SGBM_MODE_HH4)
    raw = np.empty(left_gray.shape, dtype=np.int16)
    for top in range(0, height, kept_rows):
        bottom = min(top + kept_rows, height)
        low, high = max(top - STRIP_OVERLAP, 0), min(bottom + STRIP_OVERLAP, height)
        raw[top:bottom] = matcher.compute(left_gray[low:high], right_gray[low:high])[top - low:bottom - low]
    return raw


def _sgbm_matcher(pair: RectifiedPair, block_size: int, mode: int) -> cv2.StereoSGBM:
    """OpenCV's SGBM in ``mode`` for the pair's disparity range; ``compute`` gives 1/16 px fixed point."""
    channels = 1
    return cv2.StereoSGBM_create(
        minDisparity=pair.min_disparity, numDisparities=pair.num_disparities, blockSize=block_size,
        P1=8 * channels * block_size ** 2, P2=32 * channels * block_size ** 2,
        disp12MaxDiff=1, preFilterCap=63, uniquenessRatio=UNIQUENESS_RATIO,
        speckleWindowSize=100, speckleRange=2, mode=mode)


def epipolar_texture(gray_rect: np.ndarray, window: int = TEXTURE_WINDOW) -> np.ndarray:
    """Mean squared intensity gradient along the rows of a rectified image, per pixel.

    Rows of a rectified image are epipolar lines, and a match is only well-posed where the
    image changes along them. On an edge parallel to the baseline (the horizon, the top edge of
    a course seen from the cameras' height) it is near zero and any disparity fits the costs.

    Parameters
    ----------
    gray_rect : (height, width) uint8
    window : int
        Side of the square window the squared gradients are averaged over.

    Returns
    -------
    (height, width) float32, in (grey levels per pixel)^2.
    """
    gradient = cv2.Sobel(gray_rect.astype(np.float32), cv2.CV_32F, 1, 0, ksize=3) / 8.0
    return cv2.blur(gradient * gradient, (window, window))


def _valid_mask(pair: RectifiedPair, side: str, erode: int) -> np.ndarray:
    """(height, width) bool: rectified pixels that come from inside the original image."""
    camera = pair.left if side == "left" else pair.right
    ones = np.full((camera.height, camera.width), 255, dtype=np.uint8)
    mask = pair.rectify(ones, side, interpolation=cv2.INTER_NEAREST)
    if erode > 0:
        mask = cv2.erode(mask, np.ones((2 * erode + 1, 2 * erode + 1), np.uint8))
    return mask > 0


def disparity_to_world(pair: RectifiedPair, disparity: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points and normals of the valid disparities.

    Returns
    -------
    points : (n, 3) float64
    normals : (n, 3) float64
        From the cross product of the neighbouring points along rows and columns, facing the
        left camera; points with no neighbour along a row or a column are dropped.
    pixel_indices : (n, 2) int64
        (row, column) of each point on the rectified canvas.
    """
    depth = pair.depth_rect_from_disparity(disparity.astype(np.float64))
    rows, cols = np.mgrid[0:pair.height, 0:pair.width]
    points_rect = np.stack([(cols - pair.cx_left) * depth / pair.focal,
                            (rows - pair.cy) * depth / pair.focal_y, depth], axis=-1)
    normals_rect = np.cross(_tangent(points_rect, axis=1), _tangent(points_rect, axis=0))
    length = np.linalg.norm(normals_rect, axis=-1)
    valid = np.isfinite(depth) & np.isfinite(length) & (length > 0)
    rows, cols = np.nonzero(valid)
    normals_rect = normals_rect[rows, cols] / length[rows, cols, None]
    points_rect = points_rect[rows, cols]
    flip = np.einsum("ij,ij->i", normals_rect, points_rect) > 0
    normals_rect[flip] *= -1
    points_world = points_rect @ pair.rect_from_world + pair.left.centre_world
    return points_world, normals_rect @ pair.rect_from_world, np.column_stack([rows, cols])


def _tangent(points_rect: np.ndarray, axis: int) -> np.ndarray:
    """``(height, width, 3)`` differences of neighbouring points along ``axis`` of the canvas.

    Central where both neighbours exist, one-sided where only one does: the outermost pixels of
    a surface (the back edge of a block's top, one pixel wide at 640 x 480) keep a normal.
    """
    def shifted(offset: int) -> np.ndarray:
        result = np.full_like(points_rect, np.nan)
        source = [slice(None)] * 2
        target = [slice(None)] * 2
        source[axis] = slice(max(offset, 0), points_rect.shape[axis] + min(offset, 0))
        target[axis] = slice(max(-offset, 0), points_rect.shape[axis] + min(-offset, 0))
        result[tuple(target)] = points_rect[tuple(source)]
        return result

    after, before = shifted(1), shifted(-1)
    central = after - before
    forward = after - points_rect
    backward = points_rect - before
    tangent = np.where(np.isfinite(central), central, forward)
    return np.where(np.isfinite(tangent), tangent, backward)


def match_pair(pair: RectifiedPair, left_rgb: np.ndarray, right_rgb: np.ndarray,
               left_index: int, right_index: int, block_size: int = 3, two_pass: bool = True) -> PairCloud:
    """Rectify, match and triangulate one pair.

    Parameters
    ----------
    left_rgb, right_rgb : (H, W, 3) uint8
        The original images of ``pair.left`` and ``pair.right``.
    two_pass : bool
        As for :func:`sgbm_disparity`.
    """
    left_rect = pair.rectify(left_rgb, "left")
    right_rect = pair.rectify(right_rgb, "right")
    left_gray = cv2.cvtColor(left_rect, cv2.COLOR_RGB2GRAY)
    disparity = sgbm_disparity(pair, left_gray, cv2.cvtColor(right_rect, cv2.COLOR_RGB2GRAY), block_size, two_pass)
    # Matches next to either canvas' empty border compare image content with black.
    disparity[~_valid_mask(pair, "left", block_size)] = np.nan
    right_valid = _valid_mask(pair, "right", block_size)
    rows, cols = np.nonzero(np.isfinite(disparity))
    right_cols = np.round(cols - disparity[rows, cols]).astype(np.int64)
    inside_right = (right_cols >= 0) & (right_cols < pair.width)
    inside_right[inside_right] = right_valid[rows[inside_right], right_cols[inside_right]]
    disparity[rows[~inside_right], cols[~inside_right]] = np.nan
    points, normals, pixels = disparity_to_world(pair, disparity)
    colors = left_rect[pixels[:, 0], pixels[:, 1]].astype(np.float64) / 255.0
    texture = epipolar_texture(left_gray)[pixels[:, 0], pixels[:, 1]].astype(np.float64)
    return PairCloud(left_index, right_index, points, colors, normals, texture)
