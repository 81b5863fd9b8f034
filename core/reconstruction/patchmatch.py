"""COLMAP's own dense stereo: patch-match + stereo fusion, where pycolmap was built with CUDA.

The pycolmap wheels are CPU-only (``pycolmap.has_cuda`` is False) and this path is untested
here; :mod:`workface.core.reconstruction.sgbm` is the CPU method. The steps are COLMAP's standard dense
workflow: undistort the images into a dense workspace, run ``patch_match_stereo`` (photometric
and geometric), then ``stereo_fusion`` of the geometric depth and normal maps.
"""

from pathlib import Path

import numpy as np
import pycolmap

from workface.core.progress import ProgressCallback, report
from workface.errors import WorkfaceError

MAX_IMAGE_SIZE = {"low": 1600, "high": -1}


def patchmatch_available() -> bool:
    """Whether this pycolmap can run patch-match stereo (it needs CUDA)."""
    return bool(pycolmap.has_cuda)


def patchmatch_dense(sparse_dir: Path, photo_dir: Path, workspace: Path, quality: str = "low",
                     progress: ProgressCallback | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense points from COLMAP's patch-match stereo and fusion.

    Parameters
    ----------
    sparse_dir : Path
        A COLMAP sparse model (cameras, images, points3D).
    photo_dir : Path
        The images the model refers to.
    workspace : Path
        Empty folder for COLMAP's dense workspace.

    Returns
    -------
    points : (n, 3) float64
    colors : (n, 3) float64
        RGB in [0, 1].
    normals : (n, 3) float64
    """
    import open3d as o3d

    if not patchmatch_available():
        raise WorkfaceError("--dense patchmatch needs a pycolmap built with CUDA, and this one has none; "
                            "use --dense sgbm")
    report(progress, 0.0, "patch-match: undistorting images")
    pycolmap.undistort_images(workspace, sparse_dir, photo_dir)
    report(progress, 0.1, "patch-match: stereo (CUDA)")
    options = pycolmap.PatchMatchOptions()
    options.max_image_size = MAX_IMAGE_SIZE[quality]
    options.geom_consistency = True
    pycolmap.patch_match_stereo(workspace, options=options)
    report(progress, 0.8, "patch-match: fusion")
    fused_path = workspace / "fused.ply"
    fusion = pycolmap.StereoFusionOptions()
    fusion.max_image_size = MAX_IMAGE_SIZE[quality]
    pycolmap.stereo_fusion(fused_path, workspace, input_type="geometric", options=fusion, output_type="PLY")
    fused = o3d.io.read_point_cloud(str(fused_path))
    report(progress, 1.0, "patch-match: done")
    points = np.asarray(fused.points, dtype=np.float64)
    colors = np.asarray(fused.colors, dtype=np.float64) if fused.has_colors() else np.zeros_like(points)
    normals = np.asarray(fused.normals, dtype=np.float64) if fused.has_normals() else np.zeros_like(points)
    return points, colors, normals
