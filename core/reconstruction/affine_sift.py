"""Affine SIFT (ASIFT): features that match photos too far apart for SIFT alone.

SIFT is invariant to scale and rotation but not to the change of perspective between photos taken
45 degrees apart around a work face: the ground at a grazing view and the block faces foreshorten
differently in each. ASIFT (Morel and Yu, 2009; OpenCV's ``AffineFeature``) detects SIFT on the
photo seen under simulated tilts and turns, so that some simulated view of each photo resembles
some simulated view of its neighbour. On 8 photos of cmu_corner 45 degrees apart at 640 x 480,
neighbouring pairs share 10 to 18 SIFT matches that pass RANSAC and 180 to 375 ASIFT ones.

The features replace SIFT's in the COLMAP database, in COLMAP's own layout (keypoints as x, y,
scale and orientation in pixels of the photo; descriptors as RootSIFT scaled to bytes), and are
matched by COLMAP with the ratio test but without cross-checking: a point detected in several
simulated views has near-twin descriptors, and the true match of one twin is often the other
twin's best match too.

In a low sun the photos facing away from it hold the work in a narrow band of grey levels, and
SIFT's detection threshold is on absolute contrast: 8 photos of cmu_corner 45 degrees apart in the
evening light at 640 x 480 gave 50 to 140 SIFT keypoints each, and 1,250 to 2,970 once equalised
(:func:`equalized`). Equalisation is local (CLAHE), so the sky and the sunlit ground do not use up
the grey levels that the shadowed work needs.
"""

from pathlib import Path

import cv2
import numpy as np
import pycolmap

from workface.core.progress import ProgressCallback, report

#: Longest side (pixels) the photos are simulated at: ASIFT costs about 13 SIFTs of the photo, and the
#: views it needs to match are those of the whole work face, not of fine texture.
MAX_IMAGE_SIZE = 1024
#: Lowe's ratio for matching ASIFT descriptors: a little looser than COLMAP's 0.8 for SIFT, because a
#: point's twins from neighbouring simulated views crowd its second-nearest neighbour.
MAX_RATIO = 0.85
#: CLAHE's contrast limit and tiles a side for :func:`equalized`: OpenCV's customary values, which keep
#: sensor noise in flat regions from being stretched into features.
EQUALIZATION_CLIP_LIMIT = 2.0
EQUALIZATION_TILES = 8


def affine_sift(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ASIFT keypoints and descriptors of a grey photo, in COLMAP's layout.

    Parameters
    ----------
    image : (h, w) uint8
        The photo in grey levels.

    Returns
    -------
    keypoints : (n, 4) float32
        x, y (COLMAP's pixel convention: the first pixel's centre at 0.5, 0.5), scale and orientation
        (radians), in pixels of ``image``.
    descriptors : (n, 128) uint8
        RootSIFT descriptors scaled as COLMAP stores SIFT's.
    """
    scale = min(1.0, MAX_IMAGE_SIZE / max(image.shape))
    simulated = image if scale == 1.0 else cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    detector = cv2.AffineFeature_create(cv2.SIFT_create())
    found, descriptors = detector.detectAndCompute(simulated, None)
    if not found:
        return np.zeros((0, 4), np.float32), np.zeros((0, 128), np.uint8)
    keypoints = np.array([[point.pt[0], point.pt[1], point.size / 2, np.deg2rad(point.angle)] for point in found])
    # OpenCV's keypoints are at pixel centres from 0; COLMAP's from 0.5.
    keypoints[:, :2] = (keypoints[:, :2] + 0.5) / scale
    keypoints[:, 2] /= scale
    # A tilted view's keypoints map back through its inverse warp, a pixel or so past the photo's edge.
    height, width = image.shape
    inside = ((keypoints[:, 0] >= 0) & (keypoints[:, 0] <= width) & (keypoints[:, 1] >= 0)
              & (keypoints[:, 1] <= height))
    return keypoints[inside].astype(np.float32), colmap_descriptors(descriptors[inside])


def equalized(image: np.ndarray) -> np.ndarray:
    """``(h, w) uint8`` the grey photo ``image`` with its contrast equalised tile by tile (CLAHE)."""
    tiles = (EQUALIZATION_TILES, EQUALIZATION_TILES)
    return cv2.createCLAHE(clipLimit=EQUALIZATION_CLIP_LIMIT, tileGridSize=tiles).apply(image)


def colmap_descriptors(descriptors: np.ndarray) -> np.ndarray:
    """``(n, 128) float32`` SIFT descriptors as COLMAP stores its own: L1-normalised, square-rooted
    (RootSIFT, unit length) and scaled by 512 into ``(n, 128) uint8``."""
    root = np.sqrt(descriptors / np.maximum(descriptors.sum(axis=1, keepdims=True), 1e-12))
    return np.minimum(np.round(512 * root), 255).astype(np.uint8)


def write_affine_sift(database_path: Path, photo_dir: Path, progress: ProgressCallback | None = None,
                      equalize: bool = False) -> None:
    """Replace the features of every image in a COLMAP database with ASIFT's: of the photos, or with
    ``equalize`` of the photos equalised (:func:`equalized`).

    The database's cameras, frames and images (and so a rig's shots) are kept; keypoints and
    descriptors are replaced, and matches and verified geometries, which index the old keypoints,
    are cleared.
    """
    with pycolmap.Database.open(database_path) as database:
        database.clear_two_view_geometries()
        database.clear_matches()
        database.clear_descriptors()
        database.clear_keypoints()
        images = database.read_all_images()
        for number, image in enumerate(images):
            report(progress, number / len(images), f"features: affine SIFT, image {number + 1} of {len(images)}")
            grey = cv2.imread(str(photo_dir / image.name), cv2.IMREAD_GRAYSCALE)
            keypoints, descriptors = affine_sift(equalized(grey) if equalize else grey)
            database.write_keypoints(image.image_id, keypoints)
            database.write_descriptors(image.image_id,
                                       pycolmap.FeatureDescriptors(pycolmap.FeatureExtractorType.SIFT, descriptors))
    report(progress, 1.0, "features: affine SIFT done")


def affine_sift_matching() -> pycolmap.FeatureMatchingOptions:
    """COLMAP's matching options for ASIFT features: the ratio test, no cross-check, no distance cap."""
    matching = pycolmap.FeatureMatchingOptions()
    matching.sift.cross_check = False
    matching.sift.max_distance = 1.0
    matching.sift.max_ratio = MAX_RATIO
    return matching
