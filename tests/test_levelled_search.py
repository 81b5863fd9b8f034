"""The levelled search: coarse poses that stand the cloud's ground on a level of the plan."""

import numpy as np
import pytest
from plan_meshes import corner_site
from scipy import fft, ndimage
from scipy.spatial.transform import Rotation

from workface.core.registration.alignment import surface_samples
from workface.core.registration.automatic import _grown, feature_voxel_size
from workface.core.registration.levelled_search import (
    YAW_STEP_DEG,
    _cells_in_box,
    ground_level,
    ground_plane,
    ground_tilt_deg,
    levelled_hypotheses,
)
from workface.core.transforms import Similarity


def site_cloud(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The slab's top and everything on it, as photos would see them (no underside)."""
    cloud = surface_samples(vertices, faces, spacing=0.03)
    return cloud[cloud[:, 2] > -0.01]


def tilted_turned_scaled(scale: float) -> Similarity:
    """An SfM frame: up is 20 degrees off, the site turned 130 degrees, moved and scaled."""
    rotation = Rotation.from_euler("zx", [130, 20], degrees=True).as_matrix()
    return Similarity(scale, rotation, np.array([3.0, -1.5, 0.7]))


def search(cloud: np.ndarray, vertices: np.ndarray, faces: np.ndarray, estimate_scale: bool):
    return levelled_hypotheses(cloud, vertices, faces, surface_samples(vertices, faces),
                               feature_voxel_size(vertices, faces), estimate_scale, seed=0, progress=None)


@pytest.mark.slow
def test_a_tilted_scaled_sfm_cloud_is_stood_on_its_slab_within_icps_reach():
    vertices, faces = corner_site()
    cloud = site_cloud(vertices, faces)
    frame = tilted_turned_scaled(0.37)
    hypotheses = search(frame.apply(cloud), vertices, faces, estimate_scale=True)
    best, ground = hypotheses[0]
    recovered = best @ frame
    assert ground == 0.0
    assert abs(recovered.scale - 1.0) < 0.05
    assert recovered.rotation_angle_deg() < YAW_STEP_DEG
    # ICP's first round pairs points up to three feature voxels apart.
    assert np.linalg.norm(recovered.apply(cloud) - cloud, axis=1).max() < 2 * feature_voxel_size(vertices, faces)


def test_a_metric_cloud_keeps_its_scale():
    vertices, faces = corner_site()
    cloud = site_cloud(vertices, faces)
    hypotheses = search(tilted_turned_scaled(1.0).apply(cloud), vertices, faces, estimate_scale=False)
    assert hypotheses
    assert all(abs(transform.scale - 1.0) < 1e-9 for transform, _ in hypotheses)


def test_a_cloud_without_a_dominant_plane_gives_no_hypotheses():
    vertices, faces = corner_site()
    rng = np.random.default_rng(0)
    ball = rng.normal(size=(20_000, 3))
    assert search(ball, vertices, faces, estimate_scale=True) == []


def test_a_pose_that_stands_the_ground_on_its_edge_is_measured_as_tilted_by_a_right_angle():
    vertices, faces = corner_site()
    cloud = site_cloud(vertices, faces)
    frame = tilted_turned_scaled(1.0)
    plane = ground_plane(frame.apply(cloud))
    assert ground_tilt_deg(frame.inverse(), plane) < 0.5
    on_edge = Similarity(1.0, Rotation.from_euler("x", 90, degrees=True).as_matrix(), np.zeros(3))
    assert abs(ground_tilt_deg(on_edge @ frame.inverse(), plane) - 90.0) < 0.5


def test_a_cloud_without_a_dominant_plane_has_no_ground():
    assert ground_plane(np.random.default_rng(0).normal(size=(20_000, 3))) is None


def test_a_pose_settled_a_few_centimetres_off_the_slab_has_its_ground_on_the_slab():
    vertices, faces = corner_site()
    cloud = site_cloud(vertices, faces)
    frame = tilted_turned_scaled(1.0)
    plane = ground_plane(frame.apply(cloud))

    def lowered(depth: float) -> Similarity:
        return Similarity(1.0, np.eye(3), np.array([0.3, -0.2, -depth])) @ frame.inverse()

    # The slab's top is at 0, its bottom (the plan's) at -0.2.
    assert ground_level(lowered(0.04), plane, vertices, faces) == 0.0
    assert ground_level(lowered(0.17), plane, vertices, faces) == -0.2


def test_a_grid_grown_by_two_cells_is_the_five_cell_maximum_filter():
    rng = np.random.default_rng(3)
    for shape in ((40, 31, 9), (5, 5, 5), (64, 3, 12)):
        occupied = rng.random(shape) < 0.03
        expected = ndimage.maximum_filter(occupied.astype(np.float32), size=5) > 0
        assert np.array_equal(_grown(occupied, 2), expected)


def test_the_cells_in_the_plans_box_are_the_correlation_of_the_grid_with_the_box():
    rng = np.random.default_rng(4)
    side, box, depth = 37, np.array([11, 8]), 5
    source = (rng.random((depth, side, side)) < 0.1).astype(np.float32)
    shape = (fft.next_fast_len(side + box[0], real=True), fft.next_fast_len(side + box[1], real=True))
    ones = np.ones((depth, *box), dtype=np.float64)
    spectrum = fft.rfft2(ones, s=shape, axes=(1, 2)) * fft.rfft2(source[:, ::-1, ::-1].astype(np.float64), s=shape,
                                                                 axes=(1, 2))
    expected = np.rint(fft.irfft2(spectrum.sum(axis=0), s=shape))
    assert np.array_equal(_cells_in_box(source.sum(axis=0), box, shape), expected)
