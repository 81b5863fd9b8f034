"""RGB-D frames with known poses (a ZED-like depth camera) fused into one cloud, with a consistency filter.

A depth camera's noise grows with depth (1.2 cm at 2 m in a probe here), and unfiltered it puts
phantom points into a quarter of the voxels next to real surfaces. Each frame's points are
therefore kept only where at least ``min_agreeing`` other frames that see the point measured the
same depth within a tolerance that grows with depth (the sensor's noise model), and then
averaged with those measurements, as in :mod:`workface.core.depth_fusion`.
"""

from dataclasses import dataclass

import numpy as np

from workface.core.camera import Camera
from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError


@dataclass(frozen=True)
class RgbdFrame:
    """One depth frame.

    Attributes
    ----------
    camera : Camera
        Intrinsics and ``cam_from_world`` pose of the depth image.
    depth : (height, width) float64
        Depth along the optical axis, metres; 0 or NaN where the sensor has none.
    color : (height, width, 3) float64 or None
        RGB in [0, 1], registered to the depth image.
    """

    camera: Camera
    depth: np.ndarray
    color: np.ndarray | None = None


def frame_points(frame: RgbdFrame, stride: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points of a frame's valid depths, every ``stride``-th pixel.

    Returns
    -------
    points : (n, 3) float64
    colors : (n, 3) float64 (grey 0.5 without colour)
    depths : (n,) float64
    """
    camera = frame.camera
    depth = np.asarray(frame.depth, dtype=np.float64)
    if depth.shape != (camera.height, camera.width):
        raise WorkfaceError(f"depth frame {camera.image_name} is {depth.shape[1]}x{depth.shape[0]} "
                            f"but its camera says {camera.width}x{camera.height}")
    rows, cols = np.mgrid[0:camera.height:stride, 0:camera.width:stride]
    values = depth[rows, cols]
    valid = np.isfinite(values) & (values > 0)
    rows, cols, values = rows[valid], cols[valid], values[valid]
    rays = camera.rays_world(np.column_stack([cols + 0.5, rows + 0.5]))
    points = camera.center_world + rays * (values / (rays @ camera.viewing_direction_world))[:, None]
    colors = (np.full((len(points), 3), 0.5) if frame.color is None
              else np.asarray(frame.color, dtype=np.float64)[rows, cols])
    return points, colors, values


def depth_tolerance(depth: np.ndarray, noise_at_2m: float = 0.012) -> np.ndarray:
    """Agreement tolerance (m) at ``depth``: three sigmas of a noise growing with depth squared."""
    return 3.0 * noise_at_2m * (np.asarray(depth) / 2.0) ** 2 + 0.002


def fuse_rgbd_frames(frames: list[RgbdFrame], min_agreeing: int = 1, stride: int = 1,
                     noise_at_2m: float = 0.012, progress: ProgressCallback | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Fuse posed depth frames into one filtered cloud.

    Parameters
    ----------
    frames : list[RgbdFrame]
    min_agreeing : int
        Other frames that must measure a point's depth within the tolerance for it to stay.
    stride : int
        Use every ``stride``-th pixel of each frame.
    noise_at_2m : float
        Depth noise (one sigma, metres) at 2 m; it scales with depth squared.

    Returns
    -------
    points : (n, 3) float64
    colors : (n, 3) float64
    """
    if len(frames) < min_agreeing + 1:
        raise WorkfaceError(f"fusing depth frames with {min_agreeing} agreeing frame(s) needs at least "
                            f"{min_agreeing + 1} frames, got {len(frames)}")
    kept_points, kept_colors = [], []
    for index, frame in enumerate(frames):
        report(progress, index / len(frames), f"RGB-D: filtering frame {index + 1} of {len(frames)}")
        points, colors, _ = frame_points(frame, stride)
        agreeing = np.zeros(len(points), dtype=np.int64)
        total = points.copy()
        for other_index, other in enumerate(frames):
            if other_index == index:
                continue
            measured, predicted, where = _lookup(other, points)
            close = np.abs(measured - predicted) <= depth_tolerance(predicted, noise_at_2m)
            hits = where[close]
            centre = other.camera.center_world
            total[hits] += centre + (points[hits] - centre) * (measured[close] / predicted[close])[:, None]
            agreeing[hits] += 1
        keep = agreeing >= min_agreeing
        kept_points.append(total[keep] / (1 + agreeing[keep])[:, None])
        kept_colors.append(colors[keep])
    report(progress, 1.0, "RGB-D: fused")
    return np.concatenate(kept_points), np.concatenate(kept_colors)


def _lookup(frame: RgbdFrame, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth ``frame`` measured where the points project, their predicted depth, and which points."""
    camera = frame.camera
    pixels, predicted = camera.project(points_world)
    inside = (predicted > 0) & camera.in_image(pixels)
    where = np.flatnonzero(inside)
    rows = pixels[inside, 1].astype(np.int64)
    cols = pixels[inside, 0].astype(np.int64)
    measured = np.asarray(frame.depth, dtype=np.float64)[rows, cols]
    valid = np.isfinite(measured) & (measured > 0)
    return measured[valid], predicted[inside][valid], where[valid]
