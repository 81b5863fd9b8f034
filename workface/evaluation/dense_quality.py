"""How good a dense cloud is, measured against the simulator's truth as the reference probe of a brick wall measures it.

The voxels are 1 inch. A placed element's voxel is *visible* when at least two cameras see it,
at least :data:`MIN_PIXELS_PER_VOXEL` of their pixels landing in it (from the renders' depth and
object-index passes). Coverage is the share of visible voxels the cloud occupies; the median
error is the cloud's median distance to the true element meshes; a *false* occupied voxel holds
no true surface, a *stray* one has none within one voxel either. Only evaluation and tests read
the truth.
"""

from pathlib import Path

import numpy as np

from workface.core.cameras.camera import Camera
from workface.core.detection.voxel_grid import pack_cells, unpack_keys

VOXEL = 0.0254
#: A voxel counts as seen by a camera when at least this many of its pixels land in it.
MIN_PIXELS_PER_VOXEL = 3
#: A voxel and its 26 neighbours, as cell offsets.
NEIGHBOURHOOD = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])


def placed_meshes(photos: Path, model_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(v, 3)`` and faces ``(m, 3)`` of the elements the renders in ``photos`` show, in the BIM frame."""
    from workface.addon.simulator.truth import read_truth
    from workface.core.planned import merged_surface
    from workface.ifc_tools.elements import load_elements

    shown = {o["global_id"] for o in read_truth(photos)["objects"].values() if o["kind"] == "element"}
    return merged_surface([e for e in load_elements(model_path) if e.global_id in shown and e.has_geometry])


def true_surface_points(photos: Path, camera: Camera, elements_only: bool) -> np.ndarray:
    """``(n, 3) float64`` world points of the render's depth pass: all pixels, or only the placed elements' pixels."""
    from workface.addon.simulator.truth import read_depth, read_mask, read_truth

    truth = read_truth(photos)
    depth = read_depth(photos, camera.image_name)
    index = read_mask(photos, camera.image_name)
    keep = np.isfinite(depth) & (depth > 0) & (depth < 1e4)
    if elements_only:
        elements = [int(k) for k, o in truth["objects"].items() if o["kind"] == "element"]
        keep &= np.isin(index, elements)
    rows, cols = np.nonzero(keep)
    rays = camera.rays_world(np.column_stack([cols + 0.5, rows + 0.5]))
    along_axis = rays @ camera.viewing_direction_world
    return camera.centre_world + rays * (depth[rows, cols] / along_axis)[:, None]


def voxel_keys(points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """``(n,) int64`` keys of the 1-inch voxels holding ``(n, 3)`` points."""
    return pack_cells(np.floor((points - origin) / VOXEL).astype(np.int64))


def dense_quality(points: np.ndarray, photos: Path, cameras: list[Camera], vertices: np.ndarray,
                  faces: np.ndarray, within: np.ndarray | None = None) -> dict:
    """Coverage of the placed elements' visible voxels, median error (m), false and stray occupied shares.

    ``coverage_seen_by_3`` is the coverage of the voxels that at least three cameras see: there
    a pair's points can be confirmed by another pair; where only two cameras see, they cannot.

    Parameters
    ----------
    points : (n, 3) float64
        The cloud, in the BIM frame.
    photos : Path
        The renders, with their truth (depth and object-index passes).
    cameras : list of Camera
    vertices : (v, 3) float64, faces : (m, 3) int64
        The placed elements' meshes (:func:`placed_meshes`).
    within : (2, 3) float64, optional
        (min, max) corners of a box: only the visible voxels whose centres lie in it count for the
        coverages (a wall's front face, say, without the joints behind it).
    """
    from workface.core.registration.alignment import mesh_distances

    box = np.stack([vertices.min(axis=0) - VOXEL, vertices.max(axis=0) + VOXEL])
    # Half a voxel off the element corners: block faces sit on whole inches, not on voxel walls.
    origin = vertices.min(axis=0) - 0.5 * VOXEL
    seen_by = []
    for camera in cameras:
        keys, pixels = np.unique(voxel_keys(true_surface_points(photos, camera, True), origin), return_counts=True)
        seen_by.append(keys[pixels >= MIN_PIXELS_PER_VOXEL])
    keys, cameras_seeing = np.unique(np.concatenate(seen_by), return_counts=True)
    if within is not None:
        centres = origin + (unpack_keys(keys) + 0.5) * VOXEL
        counted = np.all((centres >= within[0]) & (centres <= within[1]), axis=1)
        keys, cameras_seeing = keys[counted], cameras_seeing[counted]
    visible = keys[cameras_seeing >= 2]
    seen_by_3 = keys[cameras_seeing >= 3]
    inside = np.all((points >= box[0]) & (points <= box[1]), axis=1)
    occupied = np.unique(voxel_keys(points[inside], origin))
    surface = np.unique(np.concatenate([voxel_keys(true_surface_points(photos, c, False), origin) for c in cameras]))
    near_surface = np.unique(np.concatenate([pack_cells(unpack_keys(surface) + offset) for offset in NEIGHBOURHOOD]))
    return {
        "coverage": len(np.intersect1d(visible, occupied)) / len(visible),
        "coverage_seen_by_3": len(np.intersect1d(seen_by_3, occupied)) / max(len(seen_by_3), 1),
        "median_error": float(np.median(mesh_distances(points[inside], vertices, faces))),
        "false_occupied": len(np.setdiff1d(occupied, surface)) / len(occupied),
        "stray_occupied": len(np.setdiff1d(occupied, near_surface)) / len(occupied),
        "n_visible": len(visible),
    }
