"""Nearest-surface attribution: an as-built point is evidence only for the placed element whose surface it lies on."""

import dataclasses

import numpy as np
import pytest
from detection_scenes import box, random_scene
from paper_transcription import transcribe_board

from workface.core.cameras.camera import Camera, cam_from_world_look_at
from workface.core.detection.pipeline import EMPTY, OCCUPIED, DetectionParameters, detect_progress
from workface.core.detection.point_attribution import SURFACE_TOLERANCE, supported_intervals
from workface.core.detection.surface_sampling import sample_meshes


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.slow
def test_nearest_surface_board_equals_its_per_step_transcription(seed):
    elements, cameras, cloud, parameters = random_scene(seed)
    parameters = dataclasses.replace(parameters, nearest_surface=True)
    board = detect_progress(elements, cameras, cloud, parameters)
    assert transcribe_board(elements, cameras, cloud, parameters).differences(board) == []


def test_the_random_scenes_have_points_beyond_the_tolerance_and_points_that_change_element():
    elements, _, cloud, parameters = random_scene(0)
    samples, sample_element = sample_meshes([(e.vertices, e.faces) for e in elements], parameters.density)
    steps, element_column = np.unique([e.step for e in elements], return_inverse=True)
    point, _, _, end = supported_intervals(cloud, samples, sample_element, element_column,
                                           SURFACE_TOLERANCE * parameters.voxel_size, len(steps))
    assert len(np.unique(point)) < len(cloud)
    assert np.any(end < len(steps))


def stacked_bricks():
    """A brick to be laid on a brick, 10 mm joint, seen from in front and above.

    The bounds put the joint inside one layer of 1 in voxels, as the foundation's courses are
    (its grid starts at the ground): that layer's voxels belong to the upper brick.
    """
    lower = box("lower", (0.0, 0.0, 0.0), (0.194, 0.092, 0.057), 1)
    upper = box("upper", (0.0, 0.0, 0.067), (0.194, 0.092, 0.124), 2)
    cam_from_world = cam_from_world_look_at(np.array([0.6, -0.8, 0.6]), np.array([0.1, 0.05, 0.06]))
    camera = Camera("i", "PINHOLE", 640, 480, np.array([500.0, 500.0, 320.0, 240.0]), cam_from_world)
    bounds = np.array([[-0.0254, -0.0254, 0.0555 - 3 * 0.0254], [0.3, 0.2, 0.3]])
    return [lower, upper], [camera], DetectionParameters(bounds=bounds)


def built_cloud(elements, seed=0):
    """The elements' surfaces as built, densely, with SGBM-like noise of 2 mm."""
    cloud = sample_meshes([(element.vertices, element.faces) for element in elements], 40000.0)[0]
    return cloud + np.random.default_rng(seed).normal(0.0, 0.002, cloud.shape)


def test_a_built_bricks_edge_does_not_make_the_unbuilt_brick_above_occupied():
    elements, cameras, paper = stacked_bricks()
    cloud = built_cloud(elements[:1])
    by_paper = detect_progress(elements, cameras, cloud, paper)
    nearest = detect_progress(elements, cameras, cloud, dataclasses.replace(paper, nearest_surface=True))
    assert by_paper.probability[1, 1] > 0.15  # the lower brick's edge, in the joint's voxels
    assert nearest.probability[1, 1] < 0.05
    assert nearest.probability[0, 0] == by_paper.probability[0, 0] == 1.0


def test_a_built_brick_under_a_built_brick_is_still_detected():
    elements, cameras, paper = stacked_bricks()
    board = detect_progress(elements, cameras, built_cloud(elements), dataclasses.replace(paper, nearest_surface=True))
    assert board.probability[:, 1].min() > 0.9
    assert board.current_step == 3


def test_a_point_supports_the_nearest_placed_element_and_the_nearer_one_once_it_joins():
    first = box("first", (0.02, 0.02, 0.02), (0.08, 0.08, 0.08), 1)
    second = box("second", (0.12, 0.02, 0.02), (0.18, 0.08, 0.08), 2)
    cam_from_world = cam_from_world_look_at(np.array([0.1, -1.0, 0.05]), np.array([0.1, 0.05, 0.05]))
    camera = Camera("i", "PINHOLE", 200, 100, np.array([150.0, 150.0, 100.0, 50.0]), cam_from_world)
    parameters = DetectionParameters(voxel_size=0.1, density=2000.0, bounds=np.array([[0, 0, 0], [0.3, 0.3, 0.3]]),
                                     nearest_surface=True)
    on_second = np.array([[0.121, 0.05, 0.05]])  # 41 mm from the first element, within its 50 mm tolerance
    board = detect_progress([first, second], [camera], on_second, parameters)
    first_voxel, second_voxel = (int(np.argmin(np.linalg.norm(board.voxel_centres - centre, axis=1)))
                                 for centre in ([0.05, 0.05, 0.05], [0.15, 0.05, 0.05]))
    assert board.labels_at_step(1)[first_voxel] == OCCUPIED
    assert board.labels_at_step(2)[first_voxel] == EMPTY
    assert board.labels_at_step(2)[second_voxel] == OCCUPIED


def test_points_farther_than_the_tolerance_from_every_surface_are_no_evidence():
    first = box("first", (0.02, 0.02, 0.02), (0.08, 0.08, 0.08), 1)
    cam_from_world = cam_from_world_look_at(np.array([0.05, -1.0, 0.05]), np.array([0.05, 0.05, 0.05]))
    camera = Camera("i", "PINHOLE", 200, 100, np.array([150.0, 150.0, 100.0, 50.0]), cam_from_world)
    floating = np.array([[0.05, -0.04, 0.05]])  # in the face neighbour outside V_1, 60 mm in front of the face
    paper = DetectionParameters(voxel_size=0.1, density=2000.0, bounds=np.array([[0, -0.1, 0], [0.1, 0.1, 0.1]]))
    assert detect_progress([first], [camera], floating, paper).probability[0, 0] == 1.0
    nearest = dataclasses.replace(paper, nearest_surface=True)
    assert detect_progress([first], [camera], floating, nearest).probability[0, 0] == 0.0
